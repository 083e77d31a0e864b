"""Sweeps (:mod:`hopperpin.sweeps.run`): 1,000 runs of the paper's controller, and Dask's scaling.

1. **1,000 runs.** A 40 x 25 grid of the paper's scenario, 5 s each at its default step
   (dt = 1e-4 s, the controller at 10 kHz): desired speed 0 to 1.5 m/s against the
   decompression stiffness bound 6,000 to 8,500 N/m, all inside the region where it hops
   steadily (so nearly every run goes the whole 5 s). The sweep is run as the command
   line runs it, with its default executor (one worker process per core) and its journal
   in a temporary folder, spawning the workers included; the wall time of each round is
   reported against the target, 2 minutes. Alternated with it, each round times the
   engine's floor: the first 100 of the same runs as one :class:`~hopperpin.engine.batch.
   BatchSimulator` batch in this process on every core, without the sweep around it; the
   ratio of the two per-run costs is the sweep's overhead.
2. **Dask.** The same kind of runs (64 of them, 5 s each) on a Dask cluster on this
   machine with 1 worker process against one with 2 (``LocalCluster(processes=True)``,
   one thread per worker), both started before the timing and alternated round by round
   (1, 2, 2, 1, ...). The ratio of the wall times of each pair is the speed-up; the
   target is at least 1.7x on 2 cores.

The machine is shared and has 2 cores: every figure is a median with its spread over
rounds, and the load average before and after is stored with them. So that what the
other jobs on the machine took can be told from what the sweep costs, the CPU time the
workers spent is measured too (the worker processes' own accounting: ``getrusage`` of the
pool's processes once they have ended, of each Dask worker before and after the round):
the CPU time over the cores is what the wall time would be with the cores to the sweep
alone, and the CPU time per worker over the wall time is the share of a core each worker
got; the machine's idle share over the round (``/proc/stat``) says whether a core was
left free (near 0: the machine was saturated, and what the sweep did not get went to the
other jobs).
"""

from __future__ import annotations

import logging
import os
import resource
import tempfile
import time
from typing import Any

import numpy as np

from .common import Settings, Stats, format_table, median_ratio_text

#: The 1,000-run sweep's grid.
SPEEDS = {"start": 0.0, "stop": 1.5, "num": 40}
STIFFNESSES = {"start": 6000.0, "stop": 8500.0, "num": 25}
DURATION = 5.0
#: How many of its runs the engine's floor runs.
FLOOR_RUNS = 100
TARGET_SECONDS = 120.0
DASK_RUNS = 64
DASK_TARGET = 1.7


def _spec(speeds: dict[str, Any], stiffnesses: dict[str, Any]) -> Any:
    from hopperpin.sweeps.spec import sweep_spec_from_dict

    return sweep_spec_from_dict(
        {
            "name": "bench",
            "scenario": "paper",
            "set": {"sim.duration": DURATION},
            "grid": {
                "controller.desired_speed": speeds,
                "controller.decompression_stiffness": stiffnesses,
            },
        },
        source="benchmarks/bench_sweep.py",
    )


def _children_cpu() -> float:
    """CPU seconds of this process's children that have ended (the pool's workers, once
    the sweep has shut them down)."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _machine_jiffies() -> tuple[int, int]:
    """The machine's CPU time so far, all and idle (``/proc/stat``, in clock ticks)."""
    try:
        with open("/proc/stat", encoding="ascii") as handle:
            values = [int(x) for x in handle.readline().split()[1:]]
    except OSError:
        return 0, 0
    return sum(values), values[3] + values[4]


def _idle_since(start: tuple[int, int]) -> float:
    """Share of the machine's CPU time left idle since ``start`` (NaN if unknown)."""
    total, idle = _machine_jiffies()
    elapsed = total - start[0]
    return (idle - start[1]) / elapsed if elapsed > 0 else float("nan")


def _own_cpu() -> float:
    """CPU seconds of the calling process (run on each Dask worker)."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def _sweep_seconds(spec: Any, **executor: Any) -> tuple[float, float, Any]:
    """Wall time, the workers' CPU time (worker processes only) and the result."""
    from hopperpin.sweeps.run import run_sweep

    with tempfile.TemporaryDirectory() as folder:
        cpu0 = _children_cpu()
        jiffies = _machine_jiffies()
        t0 = time.perf_counter()
        result = run_sweep(spec, out=folder, **executor)
        seconds = time.perf_counter() - t0
        cpu = _children_cpu() - cpu0
        _IDLE.append(_idle_since(jiffies))
    assert result.success, result.message
    return seconds, cpu, result


#: The machine's idle share over each sweep timed, in order.
_IDLE: list[float] = []


def _dask_round(spec: Any, client: Any) -> tuple[float, float]:
    """Wall time of a sweep on a cluster, and the CPU seconds its workers spent."""
    before = client.run(_own_cpu)
    seconds = _sweep_seconds(spec, scheduler=client.scheduler.address)[0]
    after = client.run(_own_cpu)
    return seconds, sum(after[w] - before[w] for w in after)


def _floor_seconds(spec: Any, hopper: Any, n: int) -> float:
    """The engine alone: the first n runs of ``spec`` as one batch, unlogged, every core."""
    from dataclasses import replace

    from hopperpin.engine.batch import BatchSimulator

    configs = spec.configs[:n]
    sim = replace(configs[0].sim, log_every=configs[0].sim.n_steps)
    t0 = time.perf_counter()
    batch = BatchSimulator(
        hopper,
        [c.build_controller(hopper) for c in configs],
        [c.ground for c in configs],
        sim,
    )
    batch.run(np.array([c.initial.q for c in configs]), derived=False)
    return time.perf_counter() - t0


def _thousand(settings: Settings) -> dict[str, Any]:
    from hopperpin import load_model

    if settings.quick:
        spec = _spec({**SPEEDS, "num": 8}, STIFFNESSES)  # 200 runs
        rounds, floor_runs = 1, 50
    else:
        spec = _spec(SPEEDS, STIFFNESSES)
        rounds, floor_runs = 3, FLOOR_RUNS
    hopper = load_model()
    _floor_seconds(spec, hopper, 4)  # warm-up
    sweep_s, cpu_s, floor_s, ratios, idle, outcome = [], [], [], [], [], ""
    for r in range(rounds):
        for side in ("sweep", "floor") if r % 2 == 0 else ("floor", "sweep"):
            if side == "sweep":
                seconds, cpu, result = _sweep_seconds(spec)
                sweep_s.append(seconds)
                cpu_s.append(cpu)
                idle.append(_IDLE[-1])
                outcome = result.message
                executor = result.executor
            else:
                floor_s.append(_floor_seconds(spec, hopper, floor_runs))
        ratios.append((sweep_s[-1] / len(spec)) / (floor_s[-1] / floor_runs))
    total = Stats.of(sweep_s)
    cores = os.cpu_count() or 1
    return {
        "worker_cpu_seconds": Stats.of(cpu_s),
        "cpu_share": Stats.of([c / (w * cores) for c, w in zip(cpu_s, sweep_s, strict=True)]),
        "machine_idle": Stats.of(idle),
        "cores": cores,
        "runs": len(spec),
        "duration": DURATION,
        "rounds": rounds,
        "executor": executor,
        "outcome": outcome,
        "sweep_seconds": total,
        "sweep_s_per_run": total.scaled(1.0 / len(spec)),
        "floor_runs": floor_runs,
        "floor_s_per_run": Stats.of(floor_s).scaled(1.0 / floor_runs),
        "overhead_ratio": Stats.of(ratios),
        "target_seconds": TARGET_SECONDS,
        "extrapolated_1000_seconds": total.scaled(1000.0 / len(spec)),
    }


def _dask(settings: Settings) -> dict[str, Any]:
    try:
        from distributed import LocalCluster
    except ImportError:
        return {"skipped": "dask.distributed is not installed (pip install 'hopperpin[cluster]')"}
    n = DASK_RUNS // 2 if settings.quick else DASK_RUNS
    spec = _spec({"start": 0.0, "stop": 1.5, "num": n // 4}, {**STIFFNESSES, "num": 4})
    rounds = 2 if settings.quick else 5
    options = {
        "threads_per_worker": 1,
        "processes": True,
        "host": "127.0.0.1",
        "dashboard_address": ":0",
        "silence_logs": logging.ERROR,
    }
    from distributed import Client

    with (
        LocalCluster(n_workers=1, **options) as one,
        LocalCluster(n_workers=2, **options) as two,
        Client(one.scheduler_address) as c1,
        Client(two.scheduler_address) as c2,
    ):
        clients = {1: c1, 2: c2}
        for workers in (1, 2):  # warm-up: the workers import hopperpin and load the model
            _dask_round(spec, clients[workers])
        seconds: dict[int, list[float]] = {1: [], 2: []}
        busy: dict[int, list[float]] = {1: [], 2: []}
        idle: dict[int, list[float]] = {1: [], 2: []}
        for r in range(rounds):
            for workers in (1, 2) if r % 2 == 0 else (2, 1):
                wall, cpu = _dask_round(spec, clients[workers])
                seconds[workers].append(wall)
                busy[workers].append(cpu / (wall * workers))
                idle[workers].append(_IDLE[-1])
    speedup = [a / b for a, b in zip(seconds[1], seconds[2], strict=True)]
    return {
        "runs": len(spec),
        "duration": DURATION,
        "rounds": rounds,
        "seconds_1_worker": Stats.of(seconds[1]),
        "seconds_2_workers": Stats.of(seconds[2]),
        "cpu_per_worker_1": Stats.of(busy[1]),
        "cpu_per_worker_2": Stats.of(busy[2]),
        "machine_idle_1": Stats.of(idle[1]),
        "machine_idle_2": Stats.of(idle[2]),
        "speedup": Stats.of(speedup),
        "target_speedup": DASK_TARGET,
    }


def run(settings: Settings) -> dict[str, Any]:
    """Both measurements; their table."""
    load_before = os.getloadavg()
    thousand = _thousand(settings)
    dask = _dask(settings)
    load_after = os.getloadavg()
    t = thousand
    rows = [
        (
            f"sweep of {t['runs']} runs x {t['duration']:g} s, {t['executor']}",
            f"{t['sweep_seconds'].fmt()} s (min {t['sweep_seconds'].minimum:.1f}, "
            f"max {t['sweep_seconds'].maximum:.1f}; rounds: {t['rounds']})",
            f"< {TARGET_SECONDS:g} s for 1,000",
        ),
        ("  per run", f"{t['sweep_s_per_run'].fmt()} s", ""),
        (
            "  CPU time of the worker processes",
            f"{t['worker_cpu_seconds'].fmt()} s: {t['cpu_share'].fmt(2)} of "
            f"{t['cores']} cores over the wall time; machine idle {t['machine_idle'].fmt(2)}",
            "",
        ),
        (
            f"  that CPU time over {t['cores']} cores (the wall time on free cores)",
            f"{t['worker_cpu_seconds'].scaled(1.0 / t['cores']).fmt()} s",
            "",
        ),
        (
            f"  engine floor ({t['floor_runs']} runs, one batch, every core)",
            f"{t['floor_s_per_run'].fmt()} s per run",
            "",
        ),
        ("  sweep / floor, per run", median_ratio_text(t["overhead_ratio"]), ""),
    ]
    if "skipped" in dask:
        rows.append(("Dask, 2 workers against 1", dask["skipped"], f">= {DASK_TARGET}x"))
    else:
        rows += [
            (
                f"Dask, {dask['runs']} runs x {dask['duration']:g} s, 1 worker",
                f"{dask['seconds_1_worker'].fmt()} s; CPU per worker "
                f"{dask['cpu_per_worker_1'].fmt(2)} of the wall time; machine idle "
                f"{dask['machine_idle_1'].fmt(2)}",
                "",
            ),
            (
                "Dask, 2 workers",
                f"{dask['seconds_2_workers'].fmt()} s; CPU per worker "
                f"{dask['cpu_per_worker_2'].fmt(2)} of the wall time; machine idle "
                f"{dask['machine_idle_2'].fmt(2)}",
                "",
            ),
            (
                f"  speed-up, 2 workers / 1 (rounds: {dask['rounds']})",
                median_ratio_text(dask["speedup"]),
                f">= {DASK_TARGET}x",
            ),
        ]
    table = format_table(
        ("what", "measured, median [IQR]", "target"),
        rows,
        title=(
            f"Sweeps ({t['outcome']}); load average {load_before[0]:.2f} before, "
            f"{load_after[0]:.2f} after"
        ),
    )
    return {
        "table": table,
        "thousand": thousand,
        "dask": dask,
        "load_before": load_before,
        "load_after": load_after,
    }
