"""``hopperpin simulate``: run a scenario or a configuration file and write its outputs."""

from __future__ import annotations

import argparse
import re
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hopperpin.cli.common import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_RUN_FAILED,
    PROG,
    InputError,
    Progress,
    add_run_options,
    attributed,
    check_optional,
    jsonable,
    para,
    report_error,
    report_warning,
    run_config_from_args,
    write_json,
)
from hopperpin.exceptions import ParameterError

_STATUS_EXIT = {
    "completed": EXIT_OK,
    "fell": EXIT_RUN_FAILED,
    "diverged": EXIT_RUN_FAILED,
    "interrupted": EXIT_INTERRUPTED,
}


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """The command's parser and its options, added to ``subparsers``."""
    from hopperpin.run.scenarios import SCENARIO_DESCRIPTIONS, SCENARIOS

    sim = subparsers.add_parser(
        "simulate",
        help="run a scenario or a configuration file and write results, figures, animation",
        description=para(
            "Run a simulation and write into DIR: results.npz (every channel; with --csv also "
            "results.csv), summary.json (status, message, wall time, hop metrics), the "
            "paper's Figs. 6-11 "
            "as PNG and SVG, and animation.html (a 3-D replay that plays offline in a web "
            "browser). Options given here override the scenario's or the file's values, "
            "field by field, as the file overrides the scenario's."
        ),
        epilog=(
            "scenarios:\n"
            + "".join(f"  {name:<10} {SCENARIO_DESCRIPTIONS[name]}\n" for name in SCENARIOS)
            + "\nexamples:\n"
            "  hopperpin simulate --scenario paper --duration 6\n"
            "  hopperpin simulate --config run.toml --out out/run1 --no-animation\n"
            "  hopperpin simulate --set ground.normal_stiffness=2e4 --set sim.duration=5\n\n"
            "exit codes: 0 completed, 1 fell or diverged, 2 bad input, 130 interrupted"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_run_options(sim)
    sim.add_argument(
        "--out",
        metavar="DIR",
        type=Path,
        help="output folder (default: out/<the run's name>); a run's outputs replace the "
        "previous run's there as a set",
    )
    sim.add_argument(
        "--csv",
        action="store_true",
        help="also write results.csv, every channel as a column, one row per logged sample "
        "(about 1.2 kB a row: 0.23 GB for the paper's 20 s at --log-every 1); from saved "
        "results, in Python: SimResult.load('results.npz').to_csv('results.csv')",
    )
    sim.add_argument("--no-figures", action="store_true", help="do not write Figs. 6-11")
    sim.add_argument("--no-animation", action="store_true", help="do not write animation.html")
    sim.add_argument(
        "--quiet", "-q", action="store_true", help="no progress bar and no report; errors only"
    )
    return sim


def run(args: argparse.Namespace) -> int:
    """``hopperpin simulate``: run, then write results, summary, figures and animation."""
    wall0 = time.perf_counter()
    cfg = run_config_from_args(args)
    figures = not args.no_figures
    animation = not args.no_animation
    check_optional(figures, animation)
    from hopperpin.files import sigint_deferred
    from hopperpin.io.outputs import OutputFolder, check_replaceable, check_writable, safe_name

    out_dir = args.out if args.out is not None else Path("out") / safe_name(cfg.name)
    try:
        check_writable(out_dir)
        check_replaceable(out_dir)
    except OSError as exc:
        raise InputError(f"--out {out_dir}: {exc.filename}: {exc.strerror}") from exc
    hopper = cfg.load_model()
    from hopperpin.run.step_size import step_size_warning

    advice = step_size_warning(cfg, hopper)
    if advice is not None:
        report_warning(advice)
    say: Callable[[str], None] = (lambda _msg: None) if args.quiet else print

    progress = Progress(cfg.sim.duration, enabled=not args.quiet and sys.stderr.isatty())
    try:
        result = cfg.run(hopper, progress=progress)
    except ParameterError as exc:  # a size the run checks (its samples' memory)
        raise attributed(args, exc) from exc
    finally:
        progress.close()
    code = _STATUS_EXIT.get(result.status, EXIT_RUN_FAILED)
    outcome = status_line(result)
    if code == EXIT_OK:
        say(outcome)

    # Written into a staging folder, then published as a set over the previous run's outputs.
    folder = OutputFolder(out_dir)
    stage = folder.staging
    table = ""
    try:
        # The results first, and finished even on a Ctrl-C (a second one stops at once).
        with sigint_deferred(second_stops=True, notice=_finishing_results):
            result.save(stage / "results.npz")
        if args.csv:
            result.to_csv(stage / "results.csv")
        summary, table = _summary(result, cfg, wall0, out_dir)
        write_json(stage / "summary.json", summary)
        if figures:
            from hopperpin.figures.paper import save_figures

            save_figures(result, stage)
        if animation:
            from hopperpin.viz import export_html

            export_html(result, stage / "animation.html", hopper=hopper)
    except BaseException as exc:
        written = folder.publish()  # what is complete replaces the previous run's outputs
        if not isinstance(exc, KeyboardInterrupt):
            raise
        report_error(
            f"interrupted while writing the outputs; complete files in {out_dir}: "
            f"{', '.join(p.name for p in written) or 'none'}"
        )
        return EXIT_INTERRUPTED
    written = folder.publish()
    if table:
        say(table)
    say(f"wrote {len(written)} files to {out_dir}")
    if code != EXIT_OK:
        print(f"{PROG}: {outcome}; results saved in {out_dir}", file=sys.stderr)
    return code


def _finishing_results() -> None:
    print(f"{PROG}: finishing results.npz (Ctrl-C again to stop at once)", file=sys.stderr)


def status_line(result: Any) -> str:
    """How a run ended, in one line: its message, led by its status unless it says it.

    ``completed: simulated 20 s in 200000 steps``, ``diverged: the state became
    non-finite at ...``, but ``the robot fell at ...`` and ``interrupted at ...``
    as they are.
    """
    message = " ".join(str(result.message).split())
    if re.search(rf"\b{re.escape(result.status)}\b", message):
        return message
    return f"{result.status}: {message}" if message else result.status


def _summary(result: Any, cfg: Any, wall0: float, out_dir: Path) -> tuple[dict[str, Any], str]:
    """The summary.json contents and the printable hop table."""
    from hopperpin import __version__
    from hopperpin.analysis.metrics import hop_metrics

    metrics = hop_metrics(result)
    t = result.t
    summary = {
        "status": result.status,
        "message": result.message,
        "scenario": cfg.name,
        "simulated_time": float(t[-1]) if len(t) else 0.0,
        "samples": len(result),
        "steps": result.record.steps,
        "engine": result.record.engine,
        "simulation_wall_time": result.record.wall_time,
        "wall_time": time.perf_counter() - wall0,
        "hop_metrics": jsonable(metrics.to_dict()),
        "output_dir": str(out_dir),
        "hopperpin_version": __version__,
    }
    return summary, metrics.table() if metrics.hops else ""
