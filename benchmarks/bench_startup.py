"""Start-up: ``import hopperpin`` and ``hopperpin info``, each in a fresh process.

Each side is a new interpreter, timed from outside (``subprocess.run`` wall time),
alternated round by round with a bare interpreter (``python -c pass``), whose time is
the floor any command pays. Target: under 0.5 s each.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from .common import Settings, compare_callables, format_table, median_ratio_text

TARGET = 0.5
ROOT = Path(__file__).resolve().parents[1]


def _process(args: list[str]) -> Any:
    def go() -> float:
        t0 = time.perf_counter()
        subprocess.run(args, check=True, cwd=ROOT, stdout=subprocess.DEVNULL)
        return time.perf_counter() - t0

    return go


def run(settings: Settings) -> dict[str, Any]:
    """Both commands against a bare interpreter; returns the results and the table."""
    rounds = 5 if settings.quick else 11
    python = sys.executable
    cases = {
        "python -c pass": _process([python, "-c", "pass"]),
        "import hopperpin": _process([python, "-c", "import hopperpin"]),
        "hopperpin info": _process([python, "-m", "hopperpin", "info"]),
    }
    comp = compare_callables(cases, rounds, baseline="python -c pass")
    out: dict[str, Any] = {
        "rounds": rounds,
        "wall_s": {k: comp.stats(k) for k in cases},
        "over_bare_interpreter": {k: comp.ratio(k) for k in cases},
        "target_s": TARGET,
    }
    out["meets_target"] = all(
        out["wall_s"][k].median < TARGET for k in ("import hopperpin", "hopperpin info")
    )
    out["table"] = format_table(
        ("command, fresh process", "wall [s], median [IQR]", "/ python -c pass"),
        [
            (k, out["wall_s"][k].fmt(), median_ratio_text(out["over_bare_interpreter"][k]))
            for k in cases
        ],
        title=(
            f"Start-up ({rounds} alternated rounds; target under {TARGET:g} s: "
            + ("met" if out["meets_target"] else "NOT met")
            + ")"
        ),
    )
    return out
