"""Per-hop metrics of a run: timing, height, stride, speed, ZMP range, peak torques.

A hop cycle runs from one touchdown to the next, as the controller's phase
channel records them (flight -> stance). Everything here is computed from a
:class:`~hopperpin.results.SimResult` alone, so it works on saved results.

The ZMP is only meaningful while the foot carries load: at the first and last
instants of a stance the normal force goes to zero and both estimates, the
centre of pressure and eq. (22), are dominated by noise (eq. (22) divides by
zddot + g, which vanishes when the leg carries no force). The ZMP figures are
therefore taken over the *loaded* stance, where the total normal force is at
least ``load_fraction`` of the robot's weight, and for eq. (22) where the point
mass's support, m (zddot_c + g), is at least that fraction of its weight; the
fraction is a parameter and is reported with the figures.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from .files import atomic_write
from .results import SimResult
from .zmp import point_mass_carries


@dataclass(frozen=True)
class Hop:
    """One hop cycle, touchdown to the next touchdown."""

    index: int
    touchdown_time: float
    liftoff_time: float
    next_touchdown_time: float
    stance_duration: float
    flight_duration: float
    apex_height: float
    """Highest hip height during the following flight [m]."""
    stride_length: float
    """Hip advance from this touchdown to the next [m]."""
    mean_speed: float
    """The mean forward hip velocity over the cycle, stride_length / cycle time [m/s]."""
    beta_at_touchdown: float
    """Foot angle beta at touchdown [rad]."""
    zmp_cop_min: float
    zmp_cop_max: float
    zmp_point_mass_min: float
    zmp_point_mass_max: float
    """ZMP ranges over the loaded stance, relative to the ankle (foot centre) [m]."""
    cop_margin: float
    """Smallest distance from the centre of pressure to the heel or toe over the loaded
    stance [m] (negative: outside the foot)."""
    point_mass_margin: float
    """The same for the ZMP of eq. (22) [m]."""
    point_mass_inside_after: float
    """Time after touchdown from which the ZMP of eq. (22) stays inside [heel, toe] over the
    rest of the loaded stance [s]: 0 if it never leaves the foot. Before it, the landing's
    impact on the leg and foot, which the point-mass model leaves out, dominates eq. (22)."""
    zmp_travel: float
    """How far the CoP travels over the loaded stance [m], from a least-squares line through
    it (robust to the one-point contacts of the first and last instants); positive: heel to
    toe."""
    point_mass_travel: float
    """The same for the ZMP of eq. (22), over the loaded stance after
    ``point_mass_inside_after`` [m]."""
    peak_torque: tuple[float, float, float]
    """Largest ``|tau|`` of ankle, knee and hip over the cycle [N m]."""


@dataclass
class HopMetrics:
    """All hop cycles of a run and the settings used to measure them."""

    hops: list[Hop]
    load_fraction: float
    support: tuple[float, float]
    desired_speed: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form."""
        return {
            "load_fraction": self.load_fraction,
            "support": list(self.support),
            "desired_speed": self.desired_speed,
            "hops": [asdict(h) for h in self.hops],
            "summary": self.summary(),
        }

    def save_json(self, path: str) -> None:
        """Write :meth:`to_dict` as JSON (atomically)."""
        with atomic_write(path, "w") as handle:
            json.dump(self.to_dict(), handle, indent=2, allow_nan=True)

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
        out: dict[str, Any] = {
            "hops": len(self.hops),
            "final_mean_speed": float(s[-1]),
            "smallest_cop_margin": float(min(h.cop_margin for h in self.hops)),
            "smallest_point_mass_margin": float(min(h.point_mass_margin for h in self.hops)),
            "latest_point_mass_inside_after": float(
                max(h.point_mass_inside_after for h in self.hops)
            ),
            "largest_abs_beta_at_touchdown": float(
                max(abs(h.beta_at_touchdown) for h in self.hops)
            ),
            "peak_torque": [float(max(h.peak_torque[j] for h in self.hops)) for j in range(3)],
        }
        if self.desired_speed is not None:
            out["hops_to_within_0.1"] = self.hops_to_reach(self.desired_speed)
        return out

    def table(self) -> str:
        """A printable table, one hop a row."""
        head = (
            f"{'hop':>4} {'t_td':>7} {'stance':>7} {'flight':>7} {'apex':>6} {'stride':>7} "
            f"{'speed':>6} {'beta_td':>8} {'cop range':>15} {'cop_mg':>7} {'peak |tau| (N m)':>20}"
        )
        rows = [head]
        for h in self.hops:
            rows.append(
                f"{h.index:4d} {h.touchdown_time:7.3f} {h.stance_duration:7.3f} "
                f"{h.flight_duration:7.3f} {h.apex_height:6.3f} {h.stride_length:7.3f} "
                f"{h.mean_speed:6.3f} {h.beta_at_touchdown:+8.4f} "
                f"[{h.zmp_cop_min:+.3f},{h.zmp_cop_max:+.3f}] {h.cop_margin:7.3f} "
                f"{h.peak_torque[0]:6.1f} {h.peak_torque[1]:6.1f} {h.peak_torque[2]:6.1f}"
            )
        return "\n".join(rows)


def _travel(t: np.ndarray, x: np.ndarray) -> float:
    """Change of x over t along a least-squares line, NaN if fewer than 3 finite samples."""
    ok = np.isfinite(x)
    if ok.sum() <= 2:
        return float("nan")
    slope = np.polyfit(t[ok], x[ok], 1)[0]
    return float(slope * (t[ok][-1] - t[ok][0]))


def _nanrange(x: np.ndarray) -> tuple[float, float]:
    x = x[np.isfinite(x)]
    return (float(x.min()), float(x.max())) if x.size else (float("nan"), float("nan"))


def hop_metrics(
    result: SimResult,
    *,
    load_fraction: float = 0.1,
    support: tuple[float, float] | None = None,
    total_mass: float | None = None,
    gravity: float = 9.81,
) -> HopMetrics:
    """Measure every complete hop cycle of a run.

    Args:
        result: The run.
        load_fraction: ZMP figures use samples whose total normal force is at least
            this fraction of the weight.
        support: Heel and toe x relative to the ankle [m]; by default read from the
            logged contact points at the first stance sample.
        total_mass: Robot mass [kg]; by default from the results' meta, else 10.9.
        gravity: g [m/s^2].
    """
    t = result.t
    phase = result.phase
    stance = phase != 0
    td = np.flatnonzero(stance[1:] & ~stance[:-1]) + 1
    lo = np.flatnonzero(~stance[1:] & stance[:-1]) + 1
    mass = total_mass or float(result.meta.get("total_mass", 10.9))
    if support is None and "support" in result.meta:
        support = (float(result.meta["support"][0]), float(result.meta["support"][1]))
    if support is None:
        if "contact_points" in result.arrays and td.size:
            k = td[0]
            rel = result.contact_points[k, :, 0] - result.ankle[k, 0]
            support = (float(rel[0]), float(rel[1]))
        else:
            support = (-0.1, 0.1)
    heel, toe = support
    fz = result.contact_force[:, :, 1].sum(axis=1)
    loaded = stance & (fz >= load_fraction * mass * gravity)
    # Eq. (22) divides by zddot_c + g: the point mass must carry load too.
    hip_loaded = stance & point_mass_carries(result, load_fraction, gravity)
    ankle_x = result.ankle[:, 0]
    cop = result.zmp_cop - ankle_x
    pm = result.zmp_point_mass - ankle_x
    hops: list[Hop] = []
    for i in range(len(td) - 1):
        a, b = td[i], td[i + 1]
        lift = lo[(lo > a) & (lo < b)]
        if not lift.size:
            continue
        c = lift[0]
        sel = slice(a, b)
        load = loaded[sel]
        cop_h, pm_h = cop[sel][load], pm[sel][load & hip_loaded[sel]]

        def margin(x: np.ndarray) -> float:
            x = x[np.isfinite(x)]
            return float(np.min(np.minimum(x - heel, toe - x))) if x.size else float("nan")

        t_load = t[sel][load]
        travel = _travel(t_load, cop_h)
        # Eq. (22) after the landing's transient: from the first loaded sample
        # after its last excursion off the foot.
        t_pm = t[sel][load & hip_loaded[sel]]
        finite = np.isfinite(pm_h)
        outside = np.flatnonzero(finite & ((pm_h < heel) | (pm_h > toe)))
        if not outside.size:
            start, inside_after = 0, 0.0 if t_pm.size else float("nan")
        else:
            start = outside[-1] + 1
            inside_after = float(t_pm[start] - t[a]) if start < t_pm.size else float("nan")
        pm_after = pm_h[start:]
        stride = float(result.hip[b, 0] - result.hip[a, 0])
        hops.append(
            Hop(
                index=i + 1,
                touchdown_time=float(t[a]),
                liftoff_time=float(t[c]),
                next_touchdown_time=float(t[b]),
                stance_duration=float(t[c] - t[a]),
                flight_duration=float(t[b] - t[c]),
                apex_height=float(result.hip[c:b, 1].max()),
                stride_length=stride,
                mean_speed=stride / float(t[b] - t[a]),
                beta_at_touchdown=float(result.q[a, 2]),
                zmp_cop_min=_nanrange(cop_h)[0],
                zmp_cop_max=_nanrange(cop_h)[1],
                zmp_point_mass_min=_nanrange(pm_h)[0],
                zmp_point_mass_max=_nanrange(pm_h)[1],
                cop_margin=margin(cop_h),
                point_mass_margin=margin(pm_h),
                point_mass_inside_after=inside_after,
                zmp_travel=travel,
                point_mass_travel=_travel(t_pm[start:], pm_after),
                peak_torque=tuple(float(x) for x in np.abs(result.tau[sel]).max(axis=0)),
            )
        )
    desired = None
    cfg = result.meta.get("config")
    if isinstance(cfg, dict):
        desired = cfg.get("controller", {}).get("desired_speed")
    return HopMetrics(
        hops=hops, load_fraction=load_fraction, support=(heel, toe), desired_speed=desired
    )
