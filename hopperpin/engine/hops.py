"""The hop cycles of a run, recorded from every physics step, whatever the logging rate.

:class:`HopRecorder` watches each step of a run (both engines call it after every
step) and keeps, for every complete hop cycle (a touchdown to the next, as the
controller's phase marks them), the figures of :data:`HOP_FIELDS`: timing, the apex
(its time and forward speed located inside the step by interpolation), stride and mean
speed, the foot angle at touchdown, both ZMPs' range, margin and travel, and the peak
torques. The compiled engine (``src/engine/hops.hpp``) performs the same operations in the
same order, so the two records are equal bit for bit; :func:`hopperpin.analysis.metrics.hop_metrics`
computes the same figures from a run's logged samples, independently (equal at
``log_every = 1`` to rounding).

What the ZMP figures count. The ZMP is only meaningful while the foot carries load: at
the first and last instants of a stance the normal force goes to zero, and eq. (22)
divides by zddot + g, which vanishes when the leg carries no force. So:

* the centre of pressure counts the *loaded* samples of the stance: total normal force
  at least ``load_fraction`` of the weight; its margin counts those where both foot
  points bear (while one alone bears, the support is that point and the centre of
  pressure is on it: its margin there is 0 by construction, not a measure);
* eq. (22) counts the loaded samples where the point mass carries at least
  ``load_fraction`` of its weight, zddot + g >= load_fraction g.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from hopperpin import seam
from hopperpin.control.base import Phase
from hopperpin.robot.chain import Chain, hip_acceleration
from hopperpin.robot.model import HopperModel
from hopperpin.robot.zmp import center_of_pressure_at, point_mass_zmp_at


@dataclass(frozen=True)
class Hop:
    """One hop cycle, from a touchdown to the next (see the module docstring): the fields
    of :data:`HOP_FIELDS`, in order, where each one's unit and meaning are."""

    index: int
    touchdown_time: float
    liftoff_time: float
    next_touchdown_time: float
    stance_duration: float
    flight_duration: float
    apex_time: float
    apex_height: float
    apex_speed: float
    stride_length: float
    mean_speed: float
    beta_at_touchdown: float
    zmp_cop_min: float
    zmp_cop_max: float
    zmp_point_mass_min: float
    zmp_point_mass_max: float
    cop_margin: float
    point_mass_margin: float
    point_mass_inside_after: float
    zmp_travel: float
    point_mass_travel: float
    peak_torque_ankle: float
    peak_torque_knee: float
    peak_torque_hip: float


#: The fields of a hop record, in order, as (name, unit, description)
#: (:data:`hopperpin.seam.HOP_FIELDS`, which the compiled engine records by too).
HOP_FIELDS: tuple[tuple[str, str, str], ...] = seam.HOP_FIELDS
if tuple(f.name for f in fields(Hop)) != tuple(name for name, _, _ in HOP_FIELDS):
    raise RuntimeError("hopperpin.engine.hops.Hop's fields differ from hopperpin/seam.py's")
#: A hop record as a numpy structured dtype (how results store them).
HOP_DTYPE = np.dtype([(name, "i8" if name == "index" else "f8") for name, _, _ in HOP_FIELDS])


#: The hop figures' default load fraction (see the module docstring; :mod:`hopperpin.seam`).
LOAD_FRACTION = seam.LOAD_FRACTION


class _LineFit:
    """Running sums of a least-squares line x(t), with t from an origin (conditioning)."""

    def __init__(self, origin: float) -> None:
        self.origin = origin
        self.n = 0
        self.st = self.sx = self.stt = self.stx = 0.0
        self.first = self.last = math.nan

    def add(self, t: float, x: float) -> None:
        u = t - self.origin
        self.n += 1
        self.st += u
        self.sx += x
        self.stt += u * u
        self.stx += u * x
        if self.n == 1:
            self.first = u
        self.last = u

    def travel(self) -> float:
        """Slope times the time spanned; NaN with fewer than 3 points."""
        if self.n <= 2:
            return math.nan
        n = float(self.n)
        denominator = n * self.stt - self.st * self.st
        if not denominator > 0.0:
            return math.nan
        return (n * self.stx - self.st * self.sx) / denominator * (self.last - self.first)


class _Cycle:
    """The accumulators of the hop cycle under way."""

    def __init__(self, t: float, x_hip: float, beta: float) -> None:
        self.t = t
        self.x_hip = x_hip
        self.beta = beta
        self.liftoff = math.nan
        self.apex_time = self.apex_speed = math.nan
        self.apex_height = -math.inf
        self.peak = [0.0, 0.0, 0.0]
        self.cop_min, self.cop_max, self.cop_margin = math.inf, -math.inf, math.inf
        self.cop_fit = _LineFit(t)
        self.pm_min, self.pm_max, self.pm_margin = math.inf, -math.inf, math.inf
        self.pm_count = 0
        self.pm_outside = False
        self.pm_inside_since = math.nan
        self.pm_fit = _LineFit(t)


def _finite_or_nan(x: float) -> float:
    return x if math.isfinite(x) else math.nan


class HopRecorder:
    """Records the hop cycles of one run, step by step.

    Args:
        hopper: The robot model (foot points, mass, gravity).
        load_fraction: See the module docstring.
    """

    def __init__(self, hopper: HopperModel, load_fraction: float = LOAD_FRACTION) -> None:
        self.chain = Chain.of(hopper)
        points = hopper.contact_points_in_foot()
        self.heel, self.toe = float(points[0, 0]), float(points[1, 0])
        self.gravity = hopper.gravity
        self.load = load_fraction * hopper.total_mass * hopper.gravity
        self.load_fraction = load_fraction
        self.hops: list[tuple[Any, ...]] = []
        self._cycle: _Cycle | None = None
        self._phase = -1  # no call yet
        # The previous step's t, hip zdot, hip xdot and phase.
        self._previous: tuple[float, float, float, int] | None = None

    def observe(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        a: np.ndarray,
        tau: np.ndarray,
        forces: list[float],
        phase: int,
    ) -> float | None:
        """Take one step's end: the state, the acceleration, torques and forces over the
        step and the controller's phase. If the flight's apex was passed in this step, the
        fraction of the step at which it falls (linear in the hip's zdot), else None."""
        s = self.chain.evaluate(q.tolist(), v.tolist())
        x, z = float(q[0]), float(q[1])
        hip_x, hip_z = x + s.leg[0], z + s.leg[1]
        hip_vx, hip_vz = s.hip_velocity
        flight = Phase.FLIGHT
        started = phase != flight and self._phase == flight
        if started:
            self._close(t, hip_x)
            self._cycle = _Cycle(t, hip_x, float(q[2]))
        elif (
            phase == flight
            and self._phase in (Phase.COMPRESSION, Phase.DECOMPRESSION)
            and self._cycle is not None
            and math.isnan(self._cycle.liftoff)
        ):
            self._cycle.liftoff = t
        self._phase = phase
        c = self._cycle
        apex = None
        previous = self._previous
        self._previous = (t, hip_vz, hip_vx, phase)
        if c is None:
            return None
        for j in range(3):
            c.peak[j] = max(c.peak[j], abs(float(tau[j])))
        if phase == flight:
            if not math.isnan(c.liftoff):
                c.apex_height = max(c.apex_height, hip_z)
                if math.isnan(c.apex_time) and previous is not None:
                    t0, vz0, vx0, phase0 = previous
                    if phase0 == 0 and vz0 > 0.0 and hip_vz <= 0.0:
                        theta = vz0 / (vz0 - hip_vz)
                        c.apex_time = t0 + theta * (t - t0)
                        c.apex_speed = vx0 + theta * (hip_vx - vx0)
                        apex = theta
            return apex
        # Stance: the ZMPs, from the ankle.
        total = forces[1] + forces[3]
        if not total >= self.load:
            return None
        (hx, hz), (tx, tz) = s.soles
        cop = center_of_pressure_at((x + hx, z + hz), (x + tx, z + tz), forces) - x
        c.cop_min, c.cop_max = min(c.cop_min, cop), max(c.cop_max, cop)
        c.cop_fit.add(t, cop)
        if forces[1] > 0.0 and forces[3] > 0.0:
            c.cop_margin = min(c.cop_margin, cop - self.heel, self.toe - cop)
        ax, az = hip_acceleration(s, a.tolist())
        if not az + self.gravity >= self.load_fraction * self.gravity:
            return None
        pm = point_mass_zmp_at(hip_x, hip_z, ax, az, self.gravity) - x
        if not math.isfinite(pm):
            return None
        c.pm_count += 1
        c.pm_min, c.pm_max = min(c.pm_min, pm), max(c.pm_max, pm)
        c.pm_margin = min(c.pm_margin, pm - self.heel, self.toe - pm)
        if pm < self.heel or pm > self.toe:
            c.pm_outside = True
            c.pm_inside_since = math.nan
            c.pm_fit = _LineFit(c.t)
        else:
            if math.isnan(c.pm_inside_since):
                c.pm_inside_since = t
            c.pm_fit.add(t, pm)
        return None

    def _close(self, t: float, hip_x: float) -> None:
        """End the cycle under way at a touchdown at t, if it had its lift-off."""
        c = self._cycle
        if c is None or math.isnan(c.liftoff):
            return
        stride = hip_x - c.x_hip
        if c.pm_count == 0:
            inside_after = math.nan
        elif not c.pm_outside:
            inside_after = 0.0
        else:
            inside_after = c.pm_inside_since - c.t
        peak = c.peak
        row = {
            "index": len(self.hops) + 1,
            "touchdown_time": c.t,
            "liftoff_time": c.liftoff,
            "next_touchdown_time": t,
            "stance_duration": c.liftoff - c.t,
            "flight_duration": t - c.liftoff,
            "apex_time": c.apex_time,
            "apex_height": _finite_or_nan(c.apex_height),
            "apex_speed": c.apex_speed,
            "stride_length": stride,
            "mean_speed": stride / (t - c.t),
            "beta_at_touchdown": c.beta,
            "zmp_cop_min": _finite_or_nan(c.cop_min),
            "zmp_cop_max": _finite_or_nan(c.cop_max),
            "zmp_point_mass_min": _finite_or_nan(c.pm_min),
            "zmp_point_mass_max": _finite_or_nan(c.pm_max),
            "cop_margin": _finite_or_nan(c.cop_margin),
            "point_mass_margin": _finite_or_nan(c.pm_margin),
            "point_mass_inside_after": inside_after,
            "zmp_travel": c.cop_fit.travel(),
            "point_mass_travel": c.pm_fit.travel(),
            "peak_torque_ankle": peak[0],
            "peak_torque_knee": peak[1],
            "peak_torque_hip": peak[2],
        }
        self.hops.append(tuple(row[name] for name, _, _ in HOP_FIELDS))

    def record(self) -> np.ndarray:
        """The complete hop cycles so far, as an array of :data:`HOP_DTYPE`."""
        return np.array(self.hops, dtype=HOP_DTYPE)
