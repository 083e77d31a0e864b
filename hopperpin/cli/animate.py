"""``hopperpin animate``: replay saved results in a live viewer, or write the offline replay."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from hopperpin.cli.common import (
    EXIT_OK,
    InputError,
    check_output_file,
    load_results,
    para,
    report_warning,
    writing,
)
from hopperpin.exceptions import ParameterError
from hopperpin.params import INT_MAX


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """The command's parser and its options, added to ``subparsers``."""
    anim = subparsers.add_parser(
        "animate",
        help="replay saved results in a 3-D viewer (meshcat)",
        description=para(
            "Replay a results.npz in a live meshcat viewer, served on 127.0.0.1 only: open "
            "the address printed in a web browser. With --html, write the offline replay "
            "instead (one HTML file with play, pause and speed controls)."
        ),
        epilog=(
            "examples:\n"
            "  hopperpin animate out/paper/results.npz --speed 0.25 --open\n"
            "  hopperpin animate out/paper/results.npz --html replay.html"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    anim.add_argument("results", metavar="RESULTS.npz", type=Path, help="saved results")
    anim.add_argument(
        "--speed",
        metavar="FACTOR",
        type=float,
        default=1.0,
        help="playback speed, simulated seconds per second (default: 1, real time)",
    )
    anim.add_argument("--fps", type=float, default=30.0, help="frames per second (default: 30)")
    anim.add_argument(
        "--open",
        action="store_true",
        help="open the viewer (or, with --html, the file written) in a web browser",
    )
    anim.add_argument(
        "--no-wait", action="store_true", help="play at once, without waiting for a browser"
    )
    anim.add_argument(
        "--keep-open",
        action="store_true",
        help="after the replay, keep the viewer open until Ctrl-C",
    )
    anim.add_argument(
        "--html", metavar="FILE", type=Path, help="write the offline HTML replay to FILE"
    )
    return anim


def run(args: argparse.Namespace) -> int:
    """``hopperpin animate``: a live replay, or the offline HTML replay with --html."""
    if not (args.speed > 0 and math.isfinite(args.speed)):
        raise InputError(f"--speed {args.speed!r}: must be a positive number")
    if not (0 < args.fps <= INT_MAX):  # the replay holds it as a 64-bit integer
        raise InputError(f"--fps {args.fps!r}: must be a positive number up to 2**63 - 1")
    from hopperpin import viz

    if args.html is not None:
        check_output_file("--html", args.html)
    result = load_results(args.results, "to replay")
    _check_replay_memory(result, args)
    if args.html is not None:
        with writing("--html", args.html):
            path = viz.export_html(result, args.html, fps=args.fps)
        print(f"wrote {path}")
        if args.open and not _open_in_browser(Path(path).resolve().as_uri()):
            report_warning(
                f"--open: no web browser could be opened here; open {path} in one yourself"
            )
        return EXIT_OK
    open_browser = args.open
    if open_browser and not _browser_available():
        report_warning(
            "--open: no web browser can be opened here; open the viewer's address yourself"
        )
        open_browser = False
    viz.replay(
        result,
        speed=args.speed,
        fps=args.fps,
        open_browser=open_browser,
        wait_for_browser=not args.no_wait,
        keep_open=args.keep_open,
    )
    return EXIT_OK


#: Memory per frame of a replay [bytes], for the live replay's frame schedule (48 measured) and
#: the HTML export's recorded animation (13-16 kB measured with tracemalloc at 400-1600 fps
#: on the drop scenario, 19 kB on a pushed run, whose push arrow adds three animated
#: nodes), with a margin; tests/cli/test_cli.py holds them above the measurement.
LIVE_FRAME_BYTES = 64
HTML_FRAME_BYTES = 24_000


def _check_replay_memory(result: Any, args: argparse.Namespace) -> None:
    """Refuse a frame rate (or a slow speed) whose frames would not fit in memory.

    Raises:
        InputError: One line naming the option and the memory it would need.
    """
    from hopperpin.memory import check_fits

    t = result.t
    span = float(t[-1] - t[0]) if len(t) else 0.0
    if args.html is not None:
        frames = span * max(1, round(args.fps))
        frames = float(math.floor(frames)) + 1 if math.isfinite(frames) else frames
        per_frame, what, option = HTML_FRAME_BYTES, "the HTML replay", f"--fps {args.fps:g}"
        advice = "lower --fps"
    else:
        frames = span * args.fps / args.speed + 1
        frames = float(math.floor(frames)) if math.isfinite(frames) else frames
        per_frame, what = LIVE_FRAME_BYTES, "the replay"
        option = f"--fps {args.fps:g}" + (f" at --speed {args.speed:g}" if args.speed != 1 else "")
        advice = "lower --fps or raise --speed"
    try:
        check_fits(
            frames * per_frame, field=option, value=args.fps, what=f"{frames:.4g} frames of {what}"
        )
    except ParameterError as exc:
        raise InputError(f"{option}: {exc.reason}; {advice}") from exc


def _browser_available() -> bool:
    """True if Python's :mod:`webbrowser` finds a browser to open a page in."""
    import webbrowser

    try:
        webbrowser.get()
    except webbrowser.Error:
        return False
    return True


def _open_in_browser(url: str) -> bool:
    """Open ``url`` in a web browser; False if none could be opened."""
    import webbrowser

    if not _browser_available():
        return False
    try:
        return bool(webbrowser.open(url))
    except webbrowser.Error:
        return False
