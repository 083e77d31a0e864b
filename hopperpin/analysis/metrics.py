"""Per-hop metrics of a run: timing, apex, stride, speed, ZMP range and margin, peak torques.

A hop cycle runs from one touchdown to the next, as the controller's phase marks them
(flight -> stance). The engines record every cycle from every physics step, whatever the
logging rate (:mod:`hopperpin.engine.hops`, where each figure is defined, and ``SimResult.hops``);
:func:`hop_metrics` reads that record. :func:`hops_from_samples` computes the same
figures again from the logged samples alone, independently: at ``log_every = 1`` it
agrees with the record to rounding (tests/engine/test_hops.py), at coarser logging it sees only
the samples, and says so.
"""

from __future__ import annotations

import itertools
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np

from hopperpin.control.base import Phase
from hopperpin.engine.hops import HOP_DTYPE, HOP_FIELDS, LOAD_FRACTION, Hop
from hopperpin.engine.results import SimResult
from hopperpin.robot.zmp import point_mass_carries


@dataclass
class HopMetrics:
    """All hop cycles of a run and the settings used to measure them.

    Attributes:
        hops: One :class:`~hopperpin.engine.hops.Hop` per complete cycle.
        load_fraction: The load a ZMP sample needs, as a share of the weight.
        support: Heel and toe x from the ankle [m].
        desired_speed: The hopping controller's desired speed [m/s], if any.
        from_samples: True if computed from logged samples (:func:`hops_from_samples`),
            False if from the engine's record of every step.
    """

    hops: list[Hop]
    load_fraction: float
    support: tuple[float, float]
    desired_speed: float | None = None
    from_samples: bool = False
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form, with the unit of every hop field."""
        return {
            "load_fraction": self.load_fraction,
            "support": list(self.support),
            "desired_speed": self.desired_speed,
            "from_samples": self.from_samples,
            "units": {name: unit for name, unit, _ in HOP_FIELDS},
            "hops": [asdict(h) for h in self.hops],
            "summary": self.summary(),
        }

    @property
    def mean_speeds(self) -> np.ndarray:
        """Mean forward speed of each hop [m/s]."""
        return np.array([h.mean_speed for h in self.hops])

    def hops_to_reach(self, speed: float, tolerance: float = 0.1) -> int | None:
        """Index (1-based count) of the first hop from which every later hop is within tolerance."""
        s = self.mean_speeds
        ok = np.abs(s - speed) <= tolerance
        for i in range(len(s)):
            if ok[i:].all():
                return i + 1
        return None

    def summary(self) -> dict[str, Any]:
        """Headline figures of the run."""
        if not self.hops:
            return {"hops": 0}
        s = self.mean_speeds

        def extreme(fn: Any, name: str) -> float:
            values = [getattr(h, name) for h in self.hops]
            finite = [x for x in values if np.isfinite(x)]
            return float(fn(finite)) if finite else float("nan")

        out: dict[str, Any] = {
            "hops": len(self.hops),
            "final_mean_speed": float(s[-1]),
            "smallest_cop_margin": extreme(min, "cop_margin"),
            "smallest_point_mass_margin": extreme(min, "point_mass_margin"),
            "latest_point_mass_inside_after": extreme(max, "point_mass_inside_after"),
            "largest_abs_beta_at_touchdown": float(
                max(abs(h.beta_at_touchdown) for h in self.hops)
            ),
            "peak_torque": [
                extreme(max, "peak_torque_ankle"),
                extreme(max, "peak_torque_knee"),
                extreme(max, "peak_torque_hip"),
            ],
        }
        if self.desired_speed is not None:
            out["hops_to_within_0.1"] = self.hops_to_reach(self.desired_speed)
        return out

    def table(self) -> str:
        """A printable table, one hop a row, with the columns' units and a legend."""
        head = (
            f"{'hop':>4} {'t_td':>7} {'stance':>7} {'flight':>7} {'apex':>6} {'stride':>7} "
            f"{'speed':>6} {'beta_td':>8} {'CoP range':>15} {'CoP mg':>7} {'22 mg':>7} "
            f"{'|tau| ankle':>11} {'knee':>6} {'hip':>6}"
        )
        units = (
            f"{'':>4} {'[s]':>7} {'[s]':>7} {'[s]':>7} {'[m]':>6} {'[m]':>7} "
            f"{'[m/s]':>6} {'[rad]':>8} {'[m]':>15} {'[m]':>7} {'[m]':>7} "
            f"{'[N m]':>11} {'[N m]':>6} {'[N m]':>6}"
        )
        rows = [head, units]
        for h in self.hops:
            rows.append(
                f"{h.index:4d} {h.touchdown_time:7.3f} {h.stance_duration:7.3f} "
                f"{h.flight_duration:7.3f} {h.apex_height:6.3f} {h.stride_length:7.3f} "
                f"{h.mean_speed:6.3f} {h.beta_at_touchdown:+8.4f} "
                f"[{h.zmp_cop_min:+.3f},{h.zmp_cop_max:+.3f}] {h.cop_margin:7.3f} "
                f"{h.point_mass_margin:7.3f} {h.peak_torque_ankle:11.1f} "
                f"{h.peak_torque_knee:6.1f} {h.peak_torque_hip:6.1f}"
            )
        source = (
            "the logged samples"
            if self.from_samples
            else "every physics step, whatever the logging rate"
        )
        rows += [
            "",
            "t_td: touchdown time; stance, flight: their durations; apex: highest hip height;",
            "stride: hip advance to the next touchdown; speed: stride / cycle time; beta_td:",
            "foot angle at touchdown; CoP range: centre of pressure from the ankle over the",
            f"loaded stance (>= {self.load_fraction:g} of the weight); CoP mg: its least",
            "distance inside the foot while both points bear; 22 mg: the same for eq. (22)'s",
            "ZMP (< 0: off the foot); |tau|: peak joint torques. From " + source + ".",
        ]
        return "\n".join(rows)


def _hops_list(record: np.ndarray) -> list[Hop]:
    names = [f.name for f in fields(Hop)]
    return [
        Hop(**{n: (int(row[n]) if n == "index" else float(row[n])) for n in names})
        for row in record
    ]


def hop_metrics(result: SimResult, *, from_samples: bool = False) -> HopMetrics:
    """The hop cycles of a run.

    Args:
        result: The run.
        from_samples: Compute them from the logged samples (:func:`hops_from_samples`)
            instead of reading the engine's record of every step.
    """
    record = result.record
    heel, toe = record.support
    desired = None if record.controller_params is None else record.controller_params.desired_speed
    hops = hops_from_samples(result) if from_samples else result.hops
    return HopMetrics(
        hops=_hops_list(hops),
        load_fraction=LOAD_FRACTION,
        support=(heel, toe),
        desired_speed=desired,
        from_samples=from_samples,
    )


def _travel(t: np.ndarray, x: np.ndarray) -> float:
    """Change of x over t along a least-squares line, NaN if fewer than 3 finite samples."""
    ok = np.isfinite(x)
    if ok.sum() <= 2:
        return float("nan")
    slope = np.polyfit(t[ok], x[ok], 1)[0]
    return float(slope * (t[ok][-1] - t[ok][0]))


def _range(x: np.ndarray) -> tuple[float, float]:
    x = x[np.isfinite(x)]
    return (float(x.min()), float(x.max())) if x.size else (float("nan"), float("nan"))


def hops_from_samples(result: SimResult, load_fraction: float = LOAD_FRACTION) -> np.ndarray:
    """The hop figures of :mod:`hopperpin.engine.hops`, from the logged samples alone.

    The same definitions, vectorised over the samples; with every step logged the result
    equals the engine's record to rounding (the least-squares travel is computed another
    way here). With coarser logging, events and extremes are seen at the samples only.

    Returns:
        One row of :data:`hopperpin.engine.hops.HOP_DTYPE` per complete cycle.
    """
    rec = result.record
    heel, toe = rec.support
    g = rec.gravity
    t, phase = result.t, result.phase
    stance = phase != Phase.FLIGHT
    td = np.flatnonzero(stance[1:] & ~stance[:-1]) + 1
    lo = np.flatnonzero(~stance[1:] & stance[:-1]) + 1
    f = result.contact_force
    loaded = stance & (f[:, :, 1].sum(axis=1) >= load_fraction * rec.total_mass * g)
    both = (f[:, 0, 1] > 0.0) & (f[:, 1, 1] > 0.0)
    hip_loaded = loaded & point_mass_carries(result.hip_acceleration, load_fraction, g)
    ankle_x = result.ankle[:, 0]
    cop = result.zmp_cop - ankle_x
    pm = result.zmp_point_mass - ankle_x
    hip_vx, hip_vz = result.hip_velocity[:, 0], result.hip_velocity[:, 1]
    rows = []
    for a, b in itertools.pairwise(td):
        lift = lo[(lo > a) & (lo < b)]
        if not lift.size:
            continue
        c = int(lift[0])
        sel = slice(a, b)
        load = loaded[sel]
        cop_h, t_load = cop[sel][load], t[sel][load]
        cop_both = cop[sel][load & both[sel]]
        use = hip_loaded[sel] & np.isfinite(pm[sel])
        pm_h, t_pm = pm[sel][use], t[sel][use]
        outside = np.flatnonzero((pm_h < heel) | (pm_h > toe))
        if not pm_h.size:
            inside_after, start = float("nan"), 0
        elif not outside.size:
            inside_after, start = 0.0, 0
        else:
            start = int(outside[-1]) + 1
            inside_after = float(t_pm[start] - t[a]) if start < pm_h.size else float("nan")
        # The apex: hip zdot from > 0 to <= 0 between two flight samples after lift-off.
        apex_time = apex_speed = float("nan")
        for k in range(c + 1, b):
            if hip_vz[k - 1] > 0.0 and hip_vz[k] <= 0.0:
                theta = hip_vz[k - 1] / (hip_vz[k - 1] - hip_vz[k])
                apex_time = float(t[k - 1] + theta * (t[k] - t[k - 1]))
                apex_speed = float(hip_vx[k - 1] + theta * (hip_vx[k] - hip_vx[k - 1]))
                break
        stride = float(result.hip[b, 0] - result.hip[a, 0])
        peak = np.abs(result.tau[sel]).max(axis=0)

        def margin(x: np.ndarray) -> float:
            return float(np.min(np.minimum(x - heel, toe - x))) if x.size else float("nan")

        rows.append(
            (
                len(rows) + 1,
                t[a],
                t[c],
                t[b],
                t[c] - t[a],
                t[b] - t[c],
                apex_time,
                float(result.hip[c:b, 1].max()),
                apex_speed,
                stride,
                stride / float(t[b] - t[a]),
                float(result.q[a, 2]),
                *_range(cop_h),
                *_range(pm_h),
                margin(cop_both),
                margin(pm_h),
                inside_after,
                _travel(t_load, cop_h),
                _travel(t_pm[start:], pm_h[start:]),
                *map(float, peak),
            )
        )
    return np.array(rows, dtype=HOP_DTYPE)
