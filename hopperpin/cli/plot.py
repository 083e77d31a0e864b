"""``hopperpin plot``: the paper's Figs. 6-11 from saved results."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from hopperpin.cli.common import (
    EXIT_OK,
    InputError,
    load_results,
    para,
)


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """The command's parser and its options, added to ``subparsers``."""
    plot = subparsers.add_parser(
        "plot",
        help="draw the paper's Figs. 6-11 from saved results",
        description=para("Draw Figs. 6-11 of the paper from a results.npz written by 'simulate'."),
        epilog="example:\n  hopperpin plot out/paper/results.npz --out figures/ --format png",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    plot.add_argument("results", metavar="RESULTS.npz", type=Path, help="saved results")
    plot.add_argument(
        "--out", metavar="DIR", type=Path, help="output folder (default: the results' folder)"
    )
    plot.add_argument(
        "--format",
        dest="formats",
        action="append",
        choices=["png", "svg", "pdf"],
        help="file format; repeat for several (default: png and svg)",
    )
    return plot


def run(args: argparse.Namespace) -> int:
    """``hopperpin plot``: Figs. 6-11 from saved results."""
    from hopperpin.figures.paper import save_figures
    from hopperpin.io.outputs import check_replaceable, check_writable

    result = load_results(args.results, "to plot")
    out_dir = args.out if args.out is not None else args.results.parent
    try:
        check_writable(out_dir)
        check_replaceable(out_dir)
    except OSError as exc:
        raise InputError(f"--out {out_dir}: {exc.filename}: {exc.strerror}") from exc
    formats = tuple(dict.fromkeys(args.formats)) if args.formats else ("png", "svg")
    written = save_figures(result, out_dir, formats=formats)
    print(f"wrote {len(written)} figures to {out_dir}")
    return EXIT_OK
