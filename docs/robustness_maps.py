"""The robustness maps of the README and docs/terrain.md, made again from the current code.

Runs the six sweeps of ``configs/sweeps/`` (``push``, ``steps``, ``steps_foothold``,
``slope``, ``slope_foothold``, ``rough``; 558 runs, about two minutes on two cores) with
:func:`hopperpin.sweeps.run.run_sweep` into ``out/sweeps/<name>/`` (resumed if already there),
prints what each shows (:mod:`hopperpin.sweeps.robustness`) and draws them as one figure
(:func:`hopperpin.figures.robustness.robustness_figure`) into ``docs/figures/robustness.png``.
Each sweep's own heat maps are in its folder (``sweep_outcome.png``).

Usage (from the repository root)::

    .venv/bin/python docs/robustness_maps.py
    .venv/bin/python docs/robustness_maps.py --scheduler tcp://HOST:8786   # on a Dask cluster
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from hopperpin.figures.paper import save_figure
from hopperpin.figures.robustness import PANELS, robustness_figure
from hopperpin.sweeps.robustness import survival_rate, survived_range
from hopperpin.sweeps.run import run_sweep
from hopperpin.sweeps.spec import load_sweep_spec

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "sweeps")
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--scheduler", default=None)
    parser.add_argument("--figure", type=Path, default=ROOT / "docs" / "figures" / "robustness.png")
    args = parser.parse_args()
    results = {}
    for name in PANELS:
        spec = load_sweep_spec(ROOT / "configs" / "sweeps" / f"{name}.toml")
        results[name] = run_sweep(
            spec, out=args.out / name, workers=args.workers, scheduler=args.scheduler
        )
        print(f"{name}: {results[name].message}")
    units = {
        "push": (1.0, "N"),
        "steps": (100.0, "cm"),
        "slope": (180.0 / math.pi, "deg"),
    }
    print("\nsurvived, around 0 (every run from 0 to the edge completed; next value: fell)")
    for name, (size, group) in PANELS.items():
        if group is None:
            continue
        scale, unit = units[name.removesuffix("_foothold")]
        for key, r in survived_range(results[name], size, group).items():
            print(
                f"  {name:<15} {key!s:<14} {r.lowest * scale:+8.3g} to {r.highest * scale:+8.3g} "
                f"{unit}   (fell at {r.first_fall_below * scale:+.3g} / "
                f"{r.first_fall_above * scale:+.3g})"
            )
    amplitude, share, counts = survival_rate(results["rough"], PANELS["rough"][0])
    print("\nrough ground: amplitude [cm] -> share of seeds crossed")
    for a, s, n in zip(amplitude, share, counts, strict=True):
        print(f"  {a * 100:5.1f}  {s * 100:5.0f} %  of {n}")
    save_figure(robustness_figure(results), args.figure, dpi=110)
    print(f"\nwrote {args.figure}")


if __name__ == "__main__":
    main()
