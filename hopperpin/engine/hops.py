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
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from hopperpin.control.base import Phase
from hopperpin.robot.chain import Chain, hip_acceleration
from hopperpin.robot.model import HopperModel
from hopperpin.robot.zmp import center_of_pressure_at, point_mass_zmp_at


def _field(unit: str, doc: str) -> Any:
    return field(metadata={"unit": unit, "doc": doc})


@dataclass(frozen=True)
class Hop:
    """One hop cycle, from a touchdown to the next (see the module docstring); every
    field's unit and meaning are in its metadata (``dataclasses.fields``)."""

    index: int = _field("", "hop number, from 1")
    touchdown_time: float = _field("s", "time of the touchdown that starts the cycle")
    liftoff_time: float = _field("s", "time of the lift-off")
    next_touchdown_time: float = _field("s", "time of the touchdown that ends the cycle")
    stance_duration: float = _field("s", "lift-off - touchdown")
    flight_duration: float = _field("s", "next touchdown - lift-off")
    apex_time: float = _field("s", "time of the flight's apex, hip zdot = 0, in the step")
    apex_height: float = _field("m", "highest hip height over the flight")
    apex_speed: float = _field("m/s", "forward speed of the hip at the apex")
    stride_length: float = _field("m", "hip advance from this touchdown to the next")
    mean_speed: float = _field("m/s", "stride_length / cycle time")
    beta_at_touchdown: float = _field("rad", "foot angle at touchdown")
    zmp_cop_min: float = _field("m", "lowest centre of pressure, from the ankle")
    zmp_cop_max: float = _field("m", "highest centre of pressure, from the ankle")
    zmp_point_mass_min: float = _field("m", "lowest eq. (22) ZMP, from the ankle")
    zmp_point_mass_max: float = _field("m", "highest eq. (22) ZMP, from the ankle")
    cop_margin: float = _field(
        "m", "least distance of the CoP inside the foot, both points bearing"
    )
    point_mass_margin: float = _field("m", "least distance of eq. (22) inside the foot, < 0 off")
    point_mass_inside_after: float = _field(
        "s", "time after touchdown from which eq. (22) stays inside the foot (0: always)"
    )
    zmp_travel: float = _field("m", "CoP travel, least squares line, > 0 heel to toe")
    point_mass_travel: float = _field("m", "eq. (22) travel from point_mass_inside_after")
    peak_torque_ankle: float = _field("N m", "largest |tau| of the ankle over the cycle")
    peak_torque_knee: float = _field("N m", "largest |tau| of the knee over the cycle")
    peak_torque_hip: float = _field("N m", "largest |tau| of the hip over the cycle")


#: The fields of a hop record, in order, as (name, unit, description).
HOP_FIELDS: tuple[tuple[str, str, str], ...] = tuple(
    (f.name, f.metadata["unit"], f.metadata["doc"]) for f in fields(Hop)
)
#: A hop record as a numpy structured dtype (how results store them).
HOP_DTYPE = np.dtype([(name, "i8" if name == "index" else "f8") for name, _, _ in HOP_FIELDS])


#: The hop figures' default load fraction (see the module docstring).
LOAD_FRACTION = 0.1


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
        self.chain = Chain(hopper)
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
        self.hops.append(
            (
                len(self.hops) + 1,
                c.t,
                c.liftoff,
                t,
                c.liftoff - c.t,
                t - c.liftoff,
                c.apex_time,
                _finite_or_nan(c.apex_height),
                c.apex_speed,
                stride,
                stride / (t - c.t),
                c.beta,
                _finite_or_nan(c.cop_min),
                _finite_or_nan(c.cop_max),
                _finite_or_nan(c.pm_min),
                _finite_or_nan(c.pm_max),
                _finite_or_nan(c.cop_margin),
                _finite_or_nan(c.pm_margin),
                inside_after,
                c.cop_fit.travel(),
                c.pm_fit.travel(),
                *c.peak,
            )
        )

    def record(self) -> np.ndarray:
        """The complete hop cycles so far, as an array of :data:`HOP_DTYPE`."""
        return np.array(self.hops, dtype=HOP_DTYPE)
