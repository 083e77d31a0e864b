"""What every benchmark shares: alternated timing, robust statistics, tables and JSON.

The machine the suite runs on is shared and noisy. Every comparison is
therefore a *ratio measured in the same run*, the two sides alternated over
many rounds (A B A B ..., the order flipped every other round so that neither
side always runs first), and summarised by its median and interquartile
range. Absolute times are reported the same way, median and IQR over rounds.
"""

from __future__ import annotations

import contextlib
import gc
import math
import os
import platform
import sys
import timeit
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np


@dataclass(frozen=True)
class Settings:
    """How long the suite spends on each measurement.

    Attributes:
        quick: The ~30 s version of the suite.
        rounds: Alternation rounds per comparison.
        target_seconds: Wall time each side of a round aims at [s].
        seed: Seed for the random states.
    """

    quick: bool = False
    rounds: int = 31
    target_seconds: float = 4.0e-3
    seed: int = 20240611

    @classmethod
    def make(cls, quick: bool, seed: int = 20240611) -> Settings:
        """Full or quick settings."""
        if quick:
            return cls(quick=True, rounds=11, target_seconds=2.0e-3, seed=seed)
        return cls(quick=False, seed=seed)


@dataclass(frozen=True)
class Stats:
    """Median and spread of a sample.

    Attributes:
        median, q1, q3: Median and quartiles.
        minimum, maximum: Extremes.
        n: Sample size.
    """

    median: float
    q1: float
    q3: float
    minimum: float
    maximum: float
    n: int

    @classmethod
    def of(cls, samples: Sequence[float]) -> Stats:
        """Statistics of a non-empty sample."""
        x = np.asarray(samples, dtype=float)
        q1, med, q3 = np.percentile(x, [25.0, 50.0, 75.0])
        return cls(float(med), float(q1), float(q3), float(x.min()), float(x.max()), int(x.size))

    @property
    def iqr(self) -> float:
        """Interquartile range q3 - q1."""
        return self.q3 - self.q1

    def scaled(self, factor: float) -> Stats:
        """The same statistics in other units (multiplied by ``factor`` > 0)."""
        return Stats(
            self.median * factor,
            self.q1 * factor,
            self.q3 * factor,
            self.minimum * factor,
            self.maximum * factor,
            self.n,
        )

    def to_dict(self) -> dict[str, float]:
        """JSON-able form."""
        return asdict(self)

    def fmt(self, digits: int = 3) -> str:
        """``median [q1, q3]`` with ``digits`` significant digits."""
        return f"{_sig(self.median, digits)} [{_sig(self.q1, digits)}, {_sig(self.q3, digits)}]"


def _sig(x: float, digits: int) -> str:
    if x == 0.0 or not math.isfinite(x):
        return f"{x:g}"
    return f"{x:.{digits}g}" if abs(x) < 10**digits else f"{x:.0f}"


@dataclass
class Comparison:
    """Alternated timings of several cases and their ratios to a baseline.

    Attributes:
        per_call: Seconds per call of each case, one value per round.
        baseline: The case the ratios are taken against.
    """

    per_call: dict[str, list[float]] = field(default_factory=dict)
    baseline: str = ""

    def stats(self, case: str) -> Stats:
        """Seconds per call of ``case`` over the rounds."""
        return Stats.of(self.per_call[case])

    def ratio(self, case: str, baseline: str | None = None) -> Stats:
        """Per-round ratio ``case / baseline`` (both measured in the same round)."""
        base = self.per_call[baseline or self.baseline]
        return Stats.of([a / b for a, b in zip(self.per_call[case], base, strict=True)])


def calibrate(fn: Callable[[int], float], target: float, start: int = 1) -> int:
    """Smallest power-of-two count n with ``fn(n)`` (a timing in seconds) above ``target``."""
    n = start
    while fn(n) < target and n < 1 << 24:
        n *= 2
    return n


def compare_statements(
    cases: dict[str, str],
    namespace: dict[str, Any],
    settings: Settings,
    *,
    baseline: str,
    setup: str = "pass",
) -> Comparison:
    """Time small statements against each other, alternated round by round.

    Each statement is compiled into a :mod:`timeit` loop (no extra call layer),
    its repeat count calibrated once so that a round takes about
    ``settings.target_seconds`` per case.

    Args:
        cases: Name -> statement.
        namespace: Globals the statements run in.
        settings: Rounds and target time.
        baseline: The case ratios are taken against.
        setup: Statement run once before each timing.

    Returns:
        Seconds per execution, one value per round and case.
    """
    timers = {
        name: timeit.Timer(stmt, setup=setup, globals=namespace) for name, stmt in cases.items()
    }
    numbers = {name: calibrate(t.timeit, settings.target_seconds) for name, t in timers.items()}
    return _alternate(
        {name: (lambda t=t, n=numbers[name]: t.timeit(n) / n) for name, t in timers.items()},
        settings.rounds,
        baseline,
    )


def compare_callables(
    cases: dict[str, Callable[[], float]], rounds: int, *, baseline: str
) -> Comparison:
    """Alternate callables that each time themselves and return seconds per unit of work."""
    return _alternate(cases, rounds, baseline)


def _alternate(cases: dict[str, Callable[[], float]], rounds: int, baseline: str) -> Comparison:
    names = list(cases)
    out = Comparison({name: [] for name in names}, baseline)
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        for name in names:  # one unrecorded warm-up round
            cases[name]()
        for r in range(rounds):
            order = names if r % 2 == 0 else names[::-1]
            for name in order:
                out.per_call[name].append(cases[name]())
    finally:
        if gc_was_enabled:
            gc.enable()
    return out


def environment() -> dict[str, Any]:
    """Versions and machine facts stored with the results."""
    import pinocchio as pin

    info: dict[str, Any] = {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu_count": os.cpu_count(),
        "numpy": np.__version__,
        "pinocchio": pin.__version__,
    }
    try:
        import mujoco

        info["mujoco"] = mujoco.__version__
    except ImportError:
        info["mujoco"] = None
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as handle:
            for line in handle:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    with contextlib.suppress(OSError):
        info["load_average"] = os.getloadavg()
    return info


def format_table(headers: Sequence[str], rows: Sequence[Sequence[Any]], title: str = "") -> str:
    """A plain-text table, columns left-aligned, with an optional title line."""
    cells = [[str(h) for h in headers]] + [[str(c) for c in row] for row in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    lines = [title] if title else []
    lines.append("  ".join(h.ljust(w) for h, w in zip(cells[0], widths, strict=True)))
    lines.append("  ".join("-" * w for w in widths))
    for row in cells[1:]:
        lines.append("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)))
    return "\n".join(lines)


def jsonable(obj: Any) -> Any:
    """Convert numpy scalars, arrays, tuples and Stats to JSON types, recursively."""
    if isinstance(obj, Stats):
        return obj.to_dict()
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def us(seconds: float) -> str:
    """Seconds as microseconds with 3 significant digits."""
    return _sig(seconds * 1e6, 3)


def us_text(stats: Stats) -> str:
    """Median [q1, q3] of seconds, in microseconds."""
    return f"{us(stats.median)} [{us(stats.q1)}, {us(stats.q3)}]"


def paper_config(duration: float, **overrides: Any) -> Any:
    """The paper scenario for ``duration`` seconds, with further dotted-name overrides."""
    from hopperpin.run.scenarios import get_scenario

    return get_scenario("paper").with_overrides({"sim.duration": duration, **overrides})


def median_ratio_text(stats: Stats) -> str:
    """``1.23x [1.20, 1.26]``."""
    return f"{stats.median:.2f}x [{stats.q1:.2f}, {stats.q3:.2f}]"


def print_flush(text: str) -> None:
    """Print and flush, so that progress shows while the suite runs."""
    print(text, flush=True)
