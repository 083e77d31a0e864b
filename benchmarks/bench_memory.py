"""Memory of a long run logged every step: is the log preallocated, what does a sample cost?

The stepping loop writes into the arrays :func:`hopperpin.engine.recording.allocate_log`
allocates for the whole run before the first step; the engine's threads step while
the Python side polls them and calls the progress callback about every 50 ms. Each
run happens in a fresh subprocess (``python -m benchmarks.bench_memory --child
DURATION LOG_EVERY``), so that peaks do not mix. The child reports:

* the peak resident set after the run (``VmHWM`` of ``/proc/self/status``:
  unlike ``getrusage().ru_maxrss``, Linux does not carry it over from the
  parent across fork and exec), and the resident set before it (model
  loaded, nothing run);
* ``VmData`` (the allocated heap) and ``VmRSS`` (the part of it in use) read
  from ``/proc/self/status`` at the progress callbacks during the stepping
  loop. A preallocated log shows as ``VmData`` holding the log's size (computed
  from :data:`hopperpin.engine.recording.LOOP_CHANNELS`) at the first callback and staying
  flat, while ``VmRSS`` climbs as the zeroed pages of the log are first written; a
  log that grew would make ``VmData`` grow as well. A run too short for two
  callbacks inside its loop has no such reading (``n/a``).

Bytes per logged sample = (peak of the long run - peak of the short run) /
(difference in samples), against the sum of the item sizes of every channel
in :data:`hopperpin.engine.results.CHANNELS` (the stepped and the derived ones).
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
from dataclasses import replace
from typing import Any

import numpy as np

from .common import Settings, format_table


def _status_kib(field: str) -> int:
    """A ``/proc/self/status`` field in KiB (0 where there is no /proc)."""
    try:
        with open("/proc/self/status", encoding="ascii") as handle:
            for line in handle:
                if line.startswith(field + ":"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0


def bytes_per_sample_expected() -> int:
    """Sum over all result channels of one sample's bytes."""
    from hopperpin.engine.results import CHANNELS

    return int(
        sum(
            np.dtype(dtype).itemsize * int(np.prod(shape, dtype=int))
            for shape, dtype, *_ in CHANNELS.values()
        )
    )


def log_bytes(duration: float, log_every: int) -> int:
    """Bytes :func:`hopperpin.engine.recording.allocate_log` allocates for one such run."""
    from hopperpin.engine.recording import LOOP_CHANNELS, log_capacity
    from hopperpin.engine.results import CHANNELS
    from hopperpin.run.scenarios import get_scenario

    sim = (
        get_scenario("paper")
        .with_overrides({"sim.duration": duration, "sim.log_every": log_every})
        .sim
    )
    per_sample = sum(
        np.dtype(CHANNELS[name][1]).itemsize * int(np.prod(CHANNELS[name][0], dtype=int))
        for name in LOOP_CHANNELS
    )
    return per_sample * log_capacity(sim)


def child(duration: float, log_every: int) -> dict[str, Any]:
    """Run the paper scenario in this process and measure its memory."""
    from hopperpin import load_model
    from hopperpin.run.scenarios import get_scenario

    hopper = load_model()
    base = get_scenario("paper")
    cfg = base.with_changes(
        sim=replace(
            base.sim,
            duration=duration,
            log_every=log_every,
            fall_hip_height=-1.0e9,
            fall_body_tilt=1.0e9,
        )
    )
    rss_before = _status_kib("VmRSS")
    data_before = _status_kib("VmData")
    # The trace is preallocated too: a list growing by a tuple per callback (about 150 B
    # each, 20 a second) would be heap growth of the measurement's own.
    trace_rows = np.zeros((int(duration / 0.01) + 100, 3))
    count = [0]

    def progress(fraction: float) -> None:
        k = count[0]
        if k < len(trace_rows):
            trace_rows[k, 0] = fraction
            trace_rows[k, 1] = _status_kib("VmRSS")
            trace_rows[k, 2] = _status_kib("VmData")
            count[0] = k + 1

    res = cfg.run(hopper, progress=progress)
    trace = [(float(f), int(r), int(d)) for f, r, d in trace_rows[: count[0]]]
    peak_kib = _status_kib("VmHWM") or resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    samples = len(res.arrays["t"])
    logged_bytes = int(sum(a.nbytes for a in res.arrays.values()))
    return {
        "duration": duration,
        "log_every": log_every,
        "samples": samples,
        "status": res.status,
        "rss_before_kib": rss_before,
        "vmdata_before_kib": data_before,
        "peak_rss_kib": peak_kib,
        "result_array_bytes": logged_bytes,
        "trace": trace,
    }


def _spawn(duration: float, log_every: int) -> dict[str, Any]:
    cmd = [
        sys.executable,
        "-m",
        "benchmarks.bench_memory",
        "--child",
        str(duration),
        str(log_every),
    ]
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=root)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _flatness(run: dict[str, Any]) -> dict[str, float] | None:
    """Heap added by the first callback in the loop, and heap and RSS growth over the loop
    [KiB]; None if fewer than two callbacks came inside the loop.

    The last callback (fraction 1) comes after the loop and is left out.
    """
    trace = run["trace"]
    if len(trace) < 3:
        return None
    return {
        "vmdata_at_start_kib": float(trace[0][2] - run["vmdata_before_kib"]),
        "vmdata_growth_kib": float(trace[-2][2] - trace[0][2]),
        "rss_growth_kib": float(trace[-2][1] - trace[0][1]),
    }


def run(settings: Settings) -> dict[str, Any]:
    """A long run logged every step against a 1 s run; returns results and the table."""
    long_s = 10.0 if settings.quick else 60.0
    runs = {"short": _spawn(1.0, 1), "long": _spawn(long_s, 1)}
    short, long_ = runs["short"], runs["long"]
    d_samples = long_["samples"] - short["samples"]
    d_peak = (long_["peak_rss_kib"] - short["peak_rss_kib"]) * 1024
    per_sample = d_peak / d_samples
    expected = bytes_per_sample_expected()
    flat = {k: _flatness(v) for k, v in runs.items()}
    out = {
        "runs": runs,
        "bytes_per_sample_measured": per_sample,
        "bytes_per_sample_channels": expected,
        "result_bytes_per_sample": long_["result_array_bytes"] / long_["samples"],
        "stepping_loop_growth": flat,
        "log_bytes": {k: log_bytes(r["duration"], r["log_every"]) for k, r in runs.items()},
    }
    long_flat = flat["long"]
    out["heap_flat"] = long_flat is not None and long_flat["vmdata_growth_kib"] == 0.0
    rows = []
    for name, r in runs.items():
        f = flat[name]

        def mib(key: str, digits: int, f: dict[str, float] | None = f) -> str:
            return "n/a" if f is None else f"{f[key] / 1024:.{digits}f}"

        rows.append(
            (
                f"{r['duration']:g} s, log_every=1 ({r['samples']} samples)",
                f"{r['rss_before_kib'] / 1024:.1f}",
                f"{r['peak_rss_kib'] / 1024:.1f}",
                f"{out['log_bytes'][name] / 2**20:.1f}",
                mib("vmdata_at_start_kib", 1),
                mib("vmdata_growth_kib", 2),
                mib("rss_growth_kib", 1),
                f"{r['result_array_bytes'] / 2**20:.1f}",
            )
        )
    table = format_table(
        (
            "run (paper scenario)",
            "RSS before [MiB]",
            "peak RSS [MiB]",
            "log allocated [MiB]",
            "heap added by the first callback [MiB]",
            "heap growth in loop [MiB]",
            "RSS growth in loop [MiB]",
            "result arrays [MiB]",
        ),
        rows,
        title=(
            "Memory of a run logged every step (each run in its own process; heap flat over "
            f"the long run's loop: {'yes' if out['heap_flat'] else 'NO'})"
        ),
    )
    table += (
        f"\nbytes per logged sample: {per_sample:.0f} measured (peak difference), "
        f"{out['result_bytes_per_sample']:.0f} in the result arrays, {expected} from "
        "the channel table"
    )
    out["table"] = table
    return out


def main(argv: list[str] | None = None) -> int:
    """Entry point of the child process."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) == 3 and args[0] == "--child":
        print(json.dumps(child(float(args[1]), int(args[2]))))
        return 0
    print("usage: python -m benchmarks.bench_memory --child DURATION LOG_EVERY", file=sys.stderr)
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
