"""``hopperpin sweep``: many runs of a sweep spec into one table, resumed if interrupted."""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path
from typing import Any

from hopperpin.cli.common import (
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_RUN_FAILED,
    InputError,
    check_optional,
    para,
    report_error,
    report_warning,
)
from hopperpin.exceptions import StiffnessWarning, format_value

#: The most worker processes ``--workers`` asks for (beyond any machine's cores; a count the
#: process pool's queues cannot hold was a traceback).
MAX_WORKERS = 4096


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """The command's parser and its options, added to ``subparsers``."""
    sweep = subparsers.add_parser(
        "sweep",
        help="run many runs of a sweep spec (grid, list or random samples) into one table",
        description=para(
            "Run every run of a sweep specification (a TOML file: fields of a scenario or "
            "configuration by dotted name, as a grid, a list or seeded random samples) and "
            "write into DIR: sweep.csv (one row per run: status, hop figures and, if the spec "
            "asks, Floquet multipliers), sweep.json (the spec, the columns' units and "
            "meanings) and the figures of a 1-D or 2-D sweep. The runs go in batches to "
            "worker processes on this machine (default), to this process (--workers 0) or "
            "to a Dask cluster (--scheduler). Finished runs are kept in DIR/journal.jsonl as "
            "they finish: a killed sweep, run again, does only the runs it had not finished."
        ),
        epilog=(
            "examples:\n"
            "  hopperpin sweep configs/sweeps/speed_stiffness.toml\n"
            "  hopperpin sweep my_sweep.toml --out out/s1 --workers 2\n"
            "  hopperpin sweep my_sweep.toml --scheduler tcp://10.0.0.5:8786\n\n"
            "exit codes: 0 every run done (whatever its outcome), 1 the workers failed, "
            "2 bad input, 130 interrupted (run the same command again to resume)"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sweep.add_argument("spec", metavar="SPEC.toml", type=Path, help="the sweep specification")
    sweep.add_argument(
        "--out", metavar="DIR", type=Path, help="output folder (default: out/<the sweep's name>)"
    )
    sweep.add_argument(
        "--workers",
        metavar="N",
        type=int,
        help="worker processes on this machine (default: one per core; 0: this process)",
    )
    sweep.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="run on a Dask cluster (needs the cluster extra: pip install 'hopperpin[cluster]')",
    )
    sweep.add_argument(
        "--restart",
        action="store_true",
        help="discard the runs a previous sweep left in DIR and start over (default: resume)",
    )
    sweep.add_argument("--no-figures", action="store_true", help="do not draw the figures")
    sweep.add_argument(
        "--quiet", "-q", action="store_true", help="no progress bar and no report; errors only"
    )
    return sweep


def run(args: argparse.Namespace) -> int:
    """``hopperpin sweep``: the runs of a spec into one table, resumed if interrupted."""
    from hopperpin.files import check_regular
    from hopperpin.io.outputs import check_writable, safe_name
    from hopperpin.sweeps.run import (
        DESCRIPTION_NAME,
        JOURNAL_NAME,
        TABLE_NAME,
        SweepError,
        run_sweep,
    )
    from hopperpin.sweeps.spec import load_sweep_spec
    from hopperpin.sweeps.table import FolderInUse, JournalMismatch

    if args.workers is not None and args.scheduler is not None:
        raise InputError("--workers and --scheduler: give one (a cluster's workers run the runs)")
    if args.workers is not None and not 0 <= args.workers <= MAX_WORKERS:
        raise InputError(
            f"--workers {format_value(args.workers)}: must be >= 0 (0: in this process) and "
            f"at most {MAX_WORKERS}"
        )
    if not args.no_figures:
        check_optional(figures=True, animation=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", StiffnessWarning)
        spec = load_sweep_spec(args.spec)
    for warning in caught:
        report_warning(" ".join(str(warning.message).split()))
    out_dir = args.out if args.out is not None else Path("out") / safe_name(spec.name)
    try:
        check_writable(out_dir)
        for name in (JOURNAL_NAME, TABLE_NAME, DESCRIPTION_NAME):
            check_regular(out_dir / name)
    except OSError as exc:
        raise InputError(f"--out {out_dir}: {exc.filename}: {exc.strerror}") from exc
    try:
        result = run_sweep(
            spec,
            out=out_dir,
            workers=args.workers,
            scheduler=args.scheduler,
            restart=args.restart,
            progress=not args.quiet and sys.stderr.isatty(),
        )
    except (JournalMismatch, FolderInUse) as exc:
        raise InputError(str(exc)) from exc
    except SweepError as exc:
        report_error(f"{exc}; the finished runs are kept in {out_dir}")
        return EXIT_RUN_FAILED
    if not result.success:
        report_error(result.message)
        return EXIT_INTERRUPTED
    written = list(result.files)
    if not args.no_figures:
        from hopperpin.figures.sweeps import save_sweep_figures

        written += save_sweep_figures(result, out_dir)
    if not args.quiet:
        print(result.message)
        print(f"wrote {', '.join(p.name for p in written)} to {out_dir}")
    return EXIT_OK
