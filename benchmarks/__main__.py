"""Run the benchmark suite, print its tables and write them as JSON.

python -m benchmarks                 # full suite (~5 min)
python -m benchmarks --quick         # ~30 s version
python -m benchmarks --only sim,mujoco --out /tmp/bench.json
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .common import Settings, environment, jsonable, print_flush

SECTIONS = ("dynamics", "sim", "mujoco", "memory", "batch", "sweep")


def _runner(name: str, settings: Settings, results: dict[str, Any]) -> Callable[[], Any]:
    if name == "dynamics":
        from . import bench_dynamics

        return lambda: bench_dynamics.run(settings)
    if name == "sim":
        from . import bench_sim

        return lambda: bench_sim.run(settings)
    if name == "mujoco":
        from . import bench_mujoco

        def run_mujoco() -> Any:
            wp = results.get("sim", {}).get("work_precision", {}).get("integrators", {})
            dt = wp.get("semi_implicit_euler", {}).get("largest_dt_within_1mm")
            return bench_mujoco.run(settings, dt_within_1mm=dt)

        return run_mujoco
    if name == "batch":
        from . import bench_batch

        return lambda: bench_batch.run(settings)
    if name == "sweep":
        from . import bench_sweep

        return lambda: bench_sweep.run(settings)
    from . import bench_memory

    return lambda: bench_memory.run(settings)


def main(argv: list[str] | None = None) -> int:
    """Run the chosen sections; return the exit code."""
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--quick", action="store_true", help="the ~30 s version")
    parser.add_argument(
        "--out",
        type=Path,
        default=Path(__file__).with_name("results.json"),
        help="JSON file to write (default: benchmarks/results.json)",
    )
    parser.add_argument(
        "--only",
        default=",".join(SECTIONS),
        help=f"comma-separated sections among {', '.join(SECTIONS)}",
    )
    parser.add_argument("--seed", type=int, default=20240611)
    args = parser.parse_args(argv)
    chosen = [s.strip() for s in args.only.split(",") if s.strip()]
    unknown = sorted(set(chosen) - set(SECTIONS))
    if unknown:
        parser.error(f"unknown sections: {', '.join(unknown)}")
    settings = Settings.make(args.quick, args.seed)
    env = environment()
    print_flush(
        f"hopperpin benchmarks ({'quick' if args.quick else 'full'}) on "
        f"{env.get('cpu', env['machine'])}, {env['cpu_count']} CPUs, load "
        f"{env.get('load_average', '?')}; pinocchio {env['pinocchio']}, "
        f"mujoco {env['mujoco']}, numpy {env['numpy']}"
    )
    results: dict[str, Any] = {}
    timings: dict[str, float] = {}
    t_all = time.perf_counter()
    for name in SECTIONS:
        if name not in chosen:
            continue
        if name in ("mujoco", "batch") and env["mujoco"] is None:
            print_flush(
                f"\n== {name}: skipped, mujoco is not installed (pip install 'hopperpin[mujoco]')"
            )
            continue
        t0 = time.perf_counter()
        results[name] = _runner(name, settings, results)()
        timings[name] = time.perf_counter() - t0
        print_flush(f"\n== {name} ({timings[name]:.0f} s)\n")
        print_flush(results[name]["table"])
    total = time.perf_counter() - t_all
    document = {
        "settings": settings,
        "environment": env,
        "seconds": timings,
        "total_seconds": total,
        "results": results,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(jsonable(_plain(document)), indent=1) + "\n")
    print_flush(f"\nwrote {args.out} ({total:.0f} s in all)")
    return 0


def _plain(obj: Any) -> Any:
    """Dataclass settings to dicts (Stats are handled by ``jsonable``)."""
    from dataclasses import asdict, is_dataclass

    from .common import Stats

    if is_dataclass(obj) and not isinstance(obj, Stats) and not isinstance(obj, type):
        return asdict(obj)
    if isinstance(obj, dict):
        return {k: _plain(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_plain(v) for v in obj]
    return obj


if __name__ == "__main__":
    raise SystemExit(main())
