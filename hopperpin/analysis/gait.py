r"""The hopper's return map at the apex of the hip, its periodic gait and its Floquet multipliers.

The Poincaré section is the apex of the hip in flight: its vertical velocity crossing zero
downward, located inside the physics step by the engine (``CompiledBatch.apexes``). The
state on the section (:data:`STATE_COORDINATES`, 27 numbers) is

* the robot's configuration without its horizontal position x (the gait is the same
  anywhere along the ground), z, beta, theta1, theta2, theta3;
* its velocity without zdot, which the section fixes (the hip's vertical velocity is zero:
  zdot follows from the other rates), xdot, betadot, theta1dot, theta2dot, theta3dot;
* the controller's memory that a hop carries into the next one: the last stance duration
  and touchdown (the mean speed of the next cycle is measured from it), the learned
  placement offset, and the flight plan fixed at lift-off (the swing is still under way at
  the apex, and the landing is timed from the predicted hip path). Its times are taken
  relative to the apex time (``MEMORY_TIMES``), its x positions relative to x
  (``MEMORY_POSITIONS``), so that a state shifted along the ground or in time maps to the
  same reduced state.

What is left out, each measured (``docs/stability.md``): the memory fields of
:data:`IGNORED_MEMORY`, which the controller overwrites before it next reads them (their
Jacobian columns are exactly zero); the ground displacements, relaxed to about 1e-18 m by
the apex; the last step's acceleration (the midpoint scheme's predictor): another apex's
moves the next apex by 2e-7 of the scales, 1/3000 of the map's noise; and the discrete
memory (phase, armed, hop count), the same at every apex. They are taken from a template
apex.

:class:`ApexMap` is the map F (batch-capable: a stack of m states runs as one
``CompiledBatch`` of m hoppers, each stopped at its next apex);
:func:`gait_stability` finds the periodic gait
(:func:`hopperpin.analysis.fixed_point.find_fixed_point` from the apex that ends a long
run of the scenario) and its Floquet multipliers
(:func:`hopperpin.analysis.floquet.floquet_multipliers`). Both work in the scaled coordinates
x_j / s_j (:attr:`Coordinate.scale`), so that the residual norm, the difference step and
the singularity test are dimensionless and balanced across metres, radians and seconds.

The map's noise. Each evaluation restarts the physics step and the controller's tick at
the apex; the long run meets the section at any phase of its 10 kHz tick. Ground contact
begins at a step's end and the controller samples the state at its ticks, so the next apex
depends on that phase, by up to 8e-4 of the scales (refining the physics step alone to
1e-5 s divides it by 7, refining the controller's period too by 66).
:meth:`ApexMap.phase_samples` measures it, as the spread of F(x) over shifted tick phases;
the difference step is kept well above it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from hopperpin.analysis.fixed_point import FixedPointResult, find_fixed_point
from hopperpin.analysis.floquet import FloquetResult, floquet_multipliers, multiplier_noise
from hopperpin.analysis.stability import ReturnMap
from hopperpin.control.hopping import MEMORY_POSITIONS, MEMORY_TIMES
from hopperpin.engine.compiled import CompiledBatch
from hopperpin.engine.recording import HopperState
from hopperpin.exceptions import ParameterError
from hopperpin.robot.chain import Chain
from hopperpin.robot.model import HopperModel
from hopperpin.run.scenarios import RunConfig


@dataclass(frozen=True)
class Coordinate:
    """One coordinate of the state on the section.

    Attributes:
        name: Its name (a memory field keeps the field's name).
        unit: SI unit.
        scale: The size s over which the map bends appreciably along it; the map is
            handed to the stability functions in x / s [the unit].
        source: ``"q"``, ``"v"`` or ``"memory"``.
        key: Index into q or v, or the memory field.
        relative_to: ``"t"`` (a time, taken relative to the apex), ``"x"`` (a world x
            position, taken relative to the robot's x) or ``None``.
    """

    name: str
    unit: str
    scale: float
    source: str
    key: int | str
    relative_to: str | None = None


#: Scales by kind. Gravity makes the vertical motion the curved one (the flight is a
#: parabola, the time to touchdown a square root of the height): a centimetre, 0.1 m/s
#: and 10 ms move it as much as a decimetre, 1 m/s and 0.1 rad do in the horizontal and
#: the angles, which enter through the leg's geometry. The step (:data:`DEFAULT_STEP`) is
#: a fraction of these.
_VERTICAL, _HORIZONTAL, _ANGLE, _TIME = 0.01, 0.1, 0.1, 0.01
_SPEED, _VERTICAL_SPEED, _RATE = 1.0, 0.1, 1.0


def _memory(name: str, unit: str, scale: float) -> Coordinate:
    relative = "t" if name in MEMORY_TIMES else "x" if name in MEMORY_POSITIONS else None
    return Coordinate(name, unit, scale, "memory", name, relative)


#: The state on the section, in order (see the module docstring).
STATE_COORDINATES: tuple[Coordinate, ...] = (
    Coordinate("z", "m", _VERTICAL, "q", 1),
    Coordinate("beta", "rad", _ANGLE, "q", 2),
    Coordinate("theta1", "rad", _ANGLE, "q", 3),
    Coordinate("theta2", "rad", _ANGLE, "q", 4),
    Coordinate("theta3", "rad", _ANGLE, "q", 5),
    Coordinate("xdot", "m/s", _SPEED, "v", 0),
    Coordinate("betadot", "rad/s", _RATE, "v", 2),
    Coordinate("theta1dot", "rad/s", _RATE, "v", 3),
    Coordinate("theta2dot", "rad/s", _RATE, "v", 4),
    Coordinate("theta3dot", "rad/s", _RATE, "v", 5),
    _memory("stance_duration", "s", _TIME),
    _memory("touchdown_time", "s", _TIME),
    _memory("touchdown_x", "m", _HORIZONTAL),
    _memory("placement_offset", "m", _HORIZONTAL),
    _memory("flight_start", "s", _TIME),
    _memory("angle0", "rad", _ANGLE),
    _memory("length0", "m", _VERTICAL),
    _memory("com0_x", "m", _HORIZONTAL),
    _memory("com0_z", "m", _VERTICAL),
    _memory("com_velocity0_x", "m/s", _SPEED),
    _memory("com_velocity0_z", "m/s", _VERTICAL_SPEED),
    _memory("hip_offset_x", "m", _HORIZONTAL),
    _memory("hip_offset_z", "m", _VERTICAL),
    _memory("touchdown_eta", "s", _TIME),
    _memory("touchdown_hip_x", "m", _HORIZONTAL),
    _memory("touchdown_hip_z", "m", _VERTICAL),
    _memory("swing_time", "s", _TIME),
)

#: Memory fields left out of the state, each with the reason why. The controller sets each
#: before it next reads it, so the next apex does not depend on its value at this one.
IGNORED_MEMORY: dict[str, str] = {
    "phase": "flight at every apex (discrete)",
    "hops": "read only to tell the first touchdown from the others (discrete)",
    "armed": "re-armed before every apex (discrete)",
    "last_mean_speed": "written at touchdown, never read by the controller",
    "decompression_stiffness": "chosen afresh at the bottom of each stance",
    "stance_impulse": "reset at touchdown",
    "impulse_target": "set afresh at touchdown",
    "last_time": "the time of the controller's last call, set by its call at the apex",
    "foothold_z": "set at touchdown before it is next read (0 unless heights_from_foothold)",
}

#: Default difference step, in units of each coordinate's scale. At the paper's gait the
#: dominant multiplier is within 0.007 of -0.90 at steps 0.03 to 0.05; at 0.01 the map's
#: noise dominates it (-0.81), from 0.06 on its curvature (-0.907); see docs/stability.md.
DEFAULT_STEP = 0.04
#: Tick phases over which :func:`gait_stability` measures the map's noise.
NOISE_PHASES = 8
#: Longest time from one apex to the next before a map evaluation counts as failed [s].
MAX_HOP_TIME = 2.0


class ApexMap:
    """The return map F of the hopper at the apex of the hip, in SI units.

    ``F(x)`` takes the state on the section (:data:`STATE_COORDINATES`, shape (n,)) to
    the state at the next apex; a stack of shape (m, n) is run as one batch of m hoppers
    and gives (m, n). A point from which the hopper does not reach its next apex within
    ``max_hop_time`` (it fell, or diverged) gives NaN.

    Args:
        cfg: The run (a hopping controller); its ground, controller, flight plan and
            simulation settings are used, its initial state not.
        hopper: The robot model.
        template: An apex (from a run of ``cfg``) whose values are used for what the
            state leaves out (see the module docstring).
        max_hop_time: See above [s].
        num_threads: Engine threads; ``None``: one per core.
    """

    def __init__(
        self,
        cfg: RunConfig,
        hopper: HopperModel,
        template: HopperState,
        *,
        max_hop_time: float = MAX_HOP_TIME,
        num_threads: int | None = None,
    ) -> None:
        _check_hopping(cfg)
        if not (isinstance(max_hop_time, (int, float)) and max_hop_time > 0):
            raise ParameterError(
                f"max_hop_time must be a positive time [s], got {max_hop_time!r}",
                field="max_hop_time",
                value=max_hop_time,
            )
        self.cfg = cfg
        self.hopper = hopper
        self.template = template
        self.max_hop_time = float(max_hop_time)
        self.num_threads = num_threads
        self.coordinates = STATE_COORDINATES
        self.names = tuple(c.name for c in STATE_COORDINATES)
        self.units = tuple(c.unit for c in STATE_COORDINATES)
        self.scales = np.array([c.scale for c in STATE_COORDINATES])
        self.n = len(STATE_COORDINATES)
        self.evaluations = 0
        self._chain = Chain(hopper)

    def reduce(self, state: HopperState) -> np.ndarray:
        """The state on the section of an apex state, shape (n,)."""
        out = np.empty(self.n)
        for j, c in enumerate(self.coordinates):
            if c.source == "memory":
                value = state.controller[str(c.key)]
            else:
                value = (state.q if c.source == "q" else state.v)[int(c.key)]
            if c.relative_to == "t":
                value -= state.t
            elif c.relative_to == "x":
                value -= state.q[0]
            out[j] = value
        return out

    def state(self, x: Any, t: float = 0.0, x_position: float = 0.0) -> HopperState:
        """The apex state at time ``t`` and position ``x_position`` whose state on the
        section is ``x``; zdot is set so that the hip's vertical velocity is zero."""
        x = np.asarray(x, dtype=float)
        tpl = self.template
        q, v = list(tpl.q), list(tpl.v)
        q[0] = x_position
        memory = dict(tpl.controller)
        # The shifted fields left out of the state keep their offsets from the template.
        for name in MEMORY_TIMES:
            memory[name] = tpl.controller[name] - tpl.t + t
        for name in MEMORY_POSITIONS:
            memory[name] = tpl.controller[name] - tpl.q[0] + x_position
        for c, value in zip(self.coordinates, x.tolist(), strict=True):
            if c.relative_to == "t":
                value += t
            elif c.relative_to == "x":
                value += x_position
            if c.source == "memory":
                memory[str(c.key)] = value
            elif c.source == "q":
                q[int(c.key)] = value
            else:
                v[int(c.key)] = value
        # The hip's vertical velocity is zdot plus a term without zdot: remove it.
        v[1] -= self._chain.evaluate(q, v).hip_velocity[1]
        return HopperState(
            t=float(t), q=tuple(q), v=tuple(v), a=tpl.a, ground=tpl.ground, controller=memory
        )

    def next_apexes(
        self,
        points: Any,
        *,
        tick_phase: float = 0.0,
        t: float = 0.0,
        x_position: float = 0.0,
    ) -> list[HopperState | None]:
        """The next apex from each state on the section (rows of ``points``), all in one
        batch; ``None`` where there is none within ``max_hop_time``.

        Args:
            points: Shape (n,) or (m, n).
            tick_phase: Delay of the physics step's and the controller's tick grid after
                the apex, in [0, sim.dt) [s]: the robot is first advanced by one step of
                that length (the controller called at the apex, its torques held), then
                the grid runs from there. 0: the grid starts at the apex.
            t, x_position: Where the apexes are put in time and along the ground.
        """
        pts = np.atleast_2d(np.asarray(points, dtype=float))
        if pts.ndim != 2 or pts.shape[1] != self.n:
            raise ParameterError(
                f"points must have shape (n,) or (m, n) with n = {self.n}, got {pts.shape}",
                field="points",
                value=pts.shape,
            )
        sim = self.cfg.sim
        if not (isinstance(tick_phase, (int, float)) and 0.0 <= tick_phase < sim.dt):
            raise ParameterError(
                f"tick_phase must be in [0, sim.dt = {sim.dt!r}) s, got {tick_phase!r}",
                field="tick_phase",
                value=tick_phase,
            )
        starts = [self.state(p, t, x_position) for p in pts]
        if tick_phase > 0.0:
            starts = self._advanced(starts, float(tick_phase))
        batch = CompiledBatch(self.hopper, sim)
        for s in starts:
            index = batch.add(self.cfg.build_controller(self.hopper), self.cfg.ground)
            batch.set_state(index, s)
        batch.set_stop_at_apexes(1)
        steps = math.ceil(self.max_hop_time / sim.dt)
        outcomes = batch.run(None, num_threads=self.num_threads, steps=steps, finish=False)
        self.evaluations += len(starts)
        found: list[HopperState | None] = []
        for i, (stop, _, _) in enumerate(outcomes):
            apexes = batch.apexes(i)
            found.append(apexes[0] if stop.status == "completed" and apexes else None)
        return found

    def _advanced(self, states: list[HopperState], h: float) -> list[HopperState]:
        """Each state advanced by one step of length h (controller called at its start)."""
        sim = replace(self.cfg.sim, dt=h, control_period=h, duration=h)
        batch = CompiledBatch(self.hopper, sim)
        for s in states:
            index = batch.add(self.cfg.build_controller(self.hopper), self.cfg.ground)
            batch.set_state(index, s)
        batch.advance(1, num_threads=self.num_threads)
        out = []
        for i in range(len(states)):
            snap = batch.snapshot(i)
            out.append(
                HopperState(
                    t=float(snap["t"]),
                    q=tuple(snap["q"]),
                    v=tuple(snap["v"]),
                    a=tuple(snap["a"]),
                    ground=tuple(snap["ground"]),
                    controller=batch.memory(i),
                )
            )
        return out

    def evaluate(self, points: Any, *, tick_phase: float = 0.0) -> np.ndarray:
        """F at each row of ``points`` (shape (m, n) -> (m, n); (n,) -> (n,))."""
        single = np.ndim(points) == 1
        apexes = self.next_apexes(points, tick_phase=tick_phase)
        values = np.array(
            [np.full(self.n, np.nan) if a is None else self.reduce(a) for a in apexes]
        )
        return values[0] if single else values

    def __call__(self, points: Any) -> np.ndarray:
        return self.evaluate(points)

    def phase_samples(self, x: Any, phases: int = NOISE_PHASES) -> np.ndarray:
        """F(x) at the tick phases k dt / ``phases`` (k = 0 .. phases - 1), shape
        (phases, n): how much the map depends on where its tick falls."""
        if isinstance(phases, bool) or not isinstance(phases, int) or phases < 2:
            raise ParameterError(
                f"phases must be an integer >= 2, got {phases!r}", field="phases", value=phases
            )
        dt = self.cfg.sim.dt
        return np.array([self.evaluate(x, tick_phase=k * dt / phases) for k in range(phases)])

    def noise(self, x: Any, phases: int = NOISE_PHASES) -> np.ndarray:
        """The map's noise at ``x``: the standard deviation of :meth:`phase_samples` per
        coordinate, shape (n,)."""
        return np.std(self.phase_samples(x, phases), axis=0, ddof=1)

    def scaled(self) -> ReturnMap:
        """The same map in the coordinates x_j / s_j, batch-capable."""
        return _ScaledMap(self)


class _ScaledMap:
    """G(y) = F(y s) / s: the map in scaled coordinates."""

    def __init__(self, apex_map: ApexMap) -> None:
        self.map = apex_map
        self.scales = apex_map.scales

    def __call__(self, points: np.ndarray) -> np.ndarray:
        return self.map.evaluate(np.asarray(points) * self.scales) / self.scales


def _check_hopping(cfg: Any) -> None:
    if not isinstance(cfg, RunConfig):
        raise ParameterError(
            f"cfg must be a RunConfig, got {type(cfg).__name__}", field="cfg", value=cfg
        )
    if cfg.controller_kind != "hopping":
        raise ParameterError(
            f"controller_kind = {cfg.controller_kind!r}: the return map at the apex needs "
            "the hopping controller (controller_kind = 'hopping')",
            field="controller_kind",
            value=cfg.controller_kind,
        )
    kind = cfg.ground.profile.kind
    if kind != "flat":
        raise ParameterError(
            f"ground.profile.kind = {kind!r}: the return map takes the gait to be the same "
            "wherever it is (x is left out of the state), which needs flat ground",
            field="ground.profile.kind",
            value=kind,
        )
    if cfg.pushes:
        raise ParameterError(
            "pushes: a periodic gait has no pushes; the return map is of the unpushed gait",
            field="pushes",
            value=cfg.pushes,
        )


def settle(cfg: RunConfig, hopper: HopperModel, duration: float | None = None) -> list[HopperState]:
    """The apexes of a run of ``cfg`` from its initial state for ``duration`` (default
    ``sim.duration``) seconds.

    Returns:
        The apexes, in order; empty if the run fell or diverged.

    Raises:
        ParameterError: Not a hopping controller, or a bad duration.
    """
    _check_hopping(cfg)
    duration = cfg.sim.duration if duration is None else duration
    if not (isinstance(duration, (int, float)) and duration > 0):
        raise ParameterError(
            f"duration must be a positive time [s], got {duration!r}",
            field="duration",
            value=duration,
        )
    batch = CompiledBatch(hopper, cfg.sim)
    batch.add(cfg.build_controller(hopper), cfg.ground)
    batch.reset(0, np.array(cfg.initial.q), np.array(cfg.initial.v))
    ((stop, _, _),) = batch.run(None, steps=round(duration / cfg.sim.dt))
    apexes = batch.apexes(0)
    if stop.status != "completed":
        return []
    return apexes


def return_map(
    cfg: RunConfig,
    hopper: HopperModel | None = None,
    template: HopperState | None = None,
    **options: Any,
) -> ApexMap:
    """The return map at the apex of ``cfg``'s gait (see :class:`ApexMap`).

    Args:
        cfg: The run.
        hopper: Its model (loaded from ``cfg`` if ``None``).
        template: An apex state of the gait; ``None``: the last apex of a run of ``cfg``
            for ``sim.duration`` seconds.
        options: ``max_hop_time``, ``num_threads`` of :class:`ApexMap`.

    Raises:
        ParameterError: Not a hopping controller, or a run that reaches no apex.
    """
    _check_hopping(cfg)
    hopper = hopper or cfg.load_model()
    if template is None:
        apexes = settle(cfg, hopper)
        if not apexes:
            raise ParameterError(
                f"scenario {cfg.name!r}: the run of {cfg.sim.duration:g} s fell or diverged "
                "before it passed an apex, so there is no gait to take a return map of",
                field="cfg",
                value=cfg.name,
            )
        template = apexes[-1]
    return ApexMap(cfg, hopper, template, **options)


# ----------------------------------------------------------------------------- the analysis


@dataclass(frozen=True)
class GaitStability:
    r"""The periodic gait of a run and its Floquet multipliers (:func:`gait_stability`).

    Vectors are in the order of ``coordinates`` and in SI units, unless they say
    "scaled" (divided by ``scales``).

    Attributes:
        status: ``"ok"`` (the dominant multiplier's accuracy is at most the tolerance),
            ``"inaccurate"`` (above it; the values are reported) or ``"failed"`` (no
            gait, no fixed point, or the map failed on the stencil; see ``message``).
        message: What was found, in words, with the figures.
        scenario: The run's name.
        coordinates, units: Names and units of the state on the section.
        scales: The scale s_j of each coordinate.
        fixed_point: The periodic gait's state at the apex x*.
        residual: F(x*) - x*.
        residual_norm: :math:`\|(F(x^*) - x^*)/s\|`, scaled.
        noise: The map's noise at the start point, per coordinate: the standard
            deviation of F over :data:`NOISE_PHASES` tick phases.
        noise_norm: :math:`\|\sigma / s\|`, scaled; the fixed point's tolerance.
        step: The difference step of each coordinate.
        multipliers: Eigenvalues of DF(x*), sorted by modulus (complex).
        multipliers_halved: The same at the halved step, matched one to one.
        multiplier_accuracy: Accuracy of each multiplier: twice its change under the
            halved step plus twice the standard deviation the map's noise gives it
            (from the noise's covariance over the tick phases and the multiplier's left
            and right eigenvectors).
        dominant: The multiplier of largest modulus; ``dominant_accuracy`` its accuracy.
        spectral_radius: Its modulus; ``stable``: every modulus below 1;
            ``stability_decided``: the radius is farther from 1 than its accuracy.
        jacobian: DF(x*) at ``step``.
        eigenvectors: Right eigenvectors of ``jacobian``, columns, SI units.
        left_eigenvectors: The rows of the inverse of ``eigenvectors``: the amplitude of
            mode i in a deviation d from x* is ``left_eigenvectors[i] @ d``.
        period: Time from the apex of x* to the next [s]; ``speed``: the robot's mean
            forward speed over that cycle [m/s].
        evaluations: Map evaluations (hops simulated) in all; ``wall_time`` [s].
        fixed_point_search: The Newton search
            (:class:`~hopperpin.analysis.fixed_point.FixedPointResult`, scaled coordinates).
        floquet: The multipliers' computation (:class:`~hopperpin.analysis.floquet.FloquetResult`,
            scaled coordinates; its ``accuracy`` is the largest over every multiplier,
            with the rounding only as noise).
    """

    status: str
    message: str
    scenario: str
    coordinates: tuple[str, ...]
    units: tuple[str, ...]
    scales: np.ndarray
    fixed_point: np.ndarray
    residual: np.ndarray
    residual_norm: float
    noise: np.ndarray
    noise_norm: float
    step: np.ndarray
    multipliers: np.ndarray
    multipliers_halved: np.ndarray
    multiplier_accuracy: np.ndarray
    dominant: complex
    dominant_accuracy: float
    spectral_radius: float
    stable: bool
    stability_decided: bool
    jacobian: np.ndarray
    eigenvectors: np.ndarray
    left_eigenvectors: np.ndarray
    period: float
    speed: float
    evaluations: int
    wall_time: float
    fixed_point_search: FixedPointResult | None
    floquet: FloquetResult | None

    @property
    def success(self) -> bool:
        """True when the status is ``"ok"``."""
        return self.status == "ok"

    @property
    def accuracy(self) -> float:
        """The largest of ``multiplier_accuracy``, as
        :attr:`FloquetResult.accuracy <hopperpin.analysis.floquet.FloquetResult>` is (what a
        sweep's stability function returns, :mod:`hopperpin.sweeps.run`)."""
        return (
            float(np.max(self.multiplier_accuracy)) if len(self.multiplier_accuracy) else math.nan
        )

    def table(self, smallest: float = 0.05) -> str:
        """A printable account: the outcome, the gait, the fixed point (with the map's
        noise and the step per coordinate) and the multipliers of modulus at least
        ``smallest`` with their accuracy."""
        lines = [f"{self.scenario}: {self.status}: {self.message}"]
        if self.status == "failed":
            return "\n".join(lines)
        lines += [
            f"periodic gait: {self.period:.4f} s from apex to apex, mean forward speed "
            f"{self.speed:.4f} m/s",
            "",
            f"state at the apex x*       {'value':>13}  {'unit':<5}  {'noise':>8}  "
            f"{'step':>8}  {'residual':>9}",
        ]
        for j, name in enumerate(self.coordinates):
            lines.append(
                f"  {name:<24} {self.fixed_point[j]:>13.6g}  {self.units[j]:<5}  "
                f"{self.noise[j]:>8.1e}  {self.step[j]:>8.1e}  {self.residual[j]:>9.1e}"
            )
        lines += ["", "Floquet multipliers (largest first)  |lambda|  accuracy"]
        shown = 0
        for k, (lam, acc) in enumerate(
            zip(self.multipliers, self.multiplier_accuracy, strict=True)
        ):
            if abs(lam) < smallest and k > 0:
                break
            lines.append(f"  {k + 1:>2}  {_fmt(complex(lam)):<22} {abs(lam):>8.4f}  +- {acc:.2g}")
            shown += 1
        rest = len(self.multipliers) - shown
        if rest:
            lines.append(f"  and {rest} more of modulus below {smallest:g}")
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form: complex numbers as [real, imag] pairs, NaN as None."""

        def cplx(a: Any) -> list[list[float | None]]:
            return [[_num(v.real), _num(v.imag)] for v in np.asarray(a, dtype=complex).ravel()]

        def real(a: Any) -> Any:
            return _jsonable(np.asarray(a, dtype=float).tolist())

        return {
            "status": self.status,
            "message": self.message,
            "scenario": self.scenario,
            "coordinates": list(self.coordinates),
            "units": list(self.units),
            "scales": real(self.scales),
            "fixed_point": real(self.fixed_point),
            "residual": real(self.residual),
            "residual_norm": _num(self.residual_norm),
            "noise": real(self.noise),
            "noise_norm": _num(self.noise_norm),
            "step": real(self.step),
            "multipliers": cplx(self.multipliers),
            "moduli": real(np.abs(self.multipliers)),
            "multipliers_halved": cplx(self.multipliers_halved),
            "multiplier_accuracy": real(self.multiplier_accuracy),
            "dominant": cplx([self.dominant])[0],
            "dominant_accuracy": _num(self.dominant_accuracy),
            "spectral_radius": _num(self.spectral_radius),
            "stable": self.stable,
            "stability_decided": self.stability_decided,
            "jacobian": real(self.jacobian),
            "eigenvectors": [cplx(col) for col in np.asarray(self.eigenvectors).T],
            "left_eigenvectors": [cplx(row) for row in np.asarray(self.left_eigenvectors)],
            "period": _num(self.period),
            "speed": _num(self.speed),
            "evaluations": self.evaluations,
            "wall_time": self.wall_time,
            "fixed_point_search": _jsonable(
                None if self.fixed_point_search is None else self.fixed_point_search.to_dict()
            ),
            "floquet": _jsonable(None if self.floquet is None else self.floquet.to_dict()),
        }


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, float):
        return _num(value)
    return value


def gait_stability(
    cfg: RunConfig,
    hopper: HopperModel | None = None,
    *,
    step: float = DEFAULT_STEP,
    tolerance: float = 0.05,
    noise_phases: int = NOISE_PHASES,
    settle_time: float | None = None,
    max_iterations: int = 10,
    num_threads: int | None = None,
) -> GaitStability:
    """The periodic gait of ``cfg`` at the apex of the hip and its Floquet multipliers.

    1. Run ``cfg`` for ``settle_time`` (default ``sim.duration``) seconds; the mean of
       its last two apex states (in which a period-2 alternation cancels) is the start.
    2. Measure the map's noise there (:meth:`ApexMap.noise`, its covariance over
       ``noise_phases`` tick phases).
    3. :func:`~hopperpin.analysis.fixed_point.find_fixed_point` in the scaled coordinates, at
       the difference step ``step``, to a residual no larger than the noise's norm.
    4. :func:`~hopperpin.analysis.floquet.floquet_multipliers` there, at ``step`` and its
       half, each multiplier with its accuracy (:attr:`GaitStability.multiplier_accuracy`).

    Args:
        cfg: The run; its controller must be the hopping controller.
        hopper: Its model (loaded from ``cfg`` if ``None``).
        step: Difference step, in units of each coordinate's scale, > 0.
        tolerance: Accuracy of the dominant multiplier above which the status is
            ``"inaccurate"``, > 0.
        noise_phases: Tick phases for the noise, >= 2.
        settle_time: Length of the first run [s].
        max_iterations: Newton iterations allowed.
        num_threads: Engine threads; ``None``: one per core.

    Raises:
        ParameterError: A bad argument, or not a hopping controller.
    """
    wall0 = time.perf_counter()
    _check_hopping(cfg)
    for name, value in (("step", step), ("tolerance", tolerance)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value > 0:
            raise ParameterError(
                f"{name} must be a positive number, got {value!r}", field=name, value=value
            )
    hopper = hopper or cfg.load_model()
    apexes = settle(cfg, hopper, settle_time)
    if len(apexes) < 2:
        return _failure(
            cfg,
            f"the run of {cfg.name!r} from its initial state fell or diverged within "
            f"{settle_time or cfg.sim.duration:g} s: no gait to analyse",
            wall0,
        )
    apex_map = ApexMap(cfg, hopper, apexes[-1], num_threads=num_threads)
    s = apex_map.scales
    start = 0.5 * (apex_map.reduce(apexes[-1]) + apex_map.reduce(apexes[-2]))
    samples = apex_map.phase_samples(start, noise_phases)
    if not np.all(np.isfinite(samples)):
        return _failure(cfg, "the map is not finite at the start point", wall0, apex_map)
    covariance = np.cov((samples / s).T)
    noise_scaled = np.sqrt(np.diag(covariance))
    noise_norm = float(np.linalg.norm(noise_scaled))
    scaled = apex_map.scaled()
    # DF - I is far from normal (the flight plan's redundant coordinates), so its smallest
    # singular value is small although no multiplier is near 1: the test is left to the
    # spectrum, and singular_tolerance only catches an exact singularity.
    search = find_fixed_point(
        scaled,
        start / s,
        batch=True,
        tolerance=max(noise_norm, 1e-12),
        step=step,
        noise=noise_scaled,
        scale=1.0,
        max_iterations=max_iterations,
        singular_tolerance=1e-9,
    )
    if search.status not in ("converged", "noise_floor"):
        return _failure(cfg, _no_fixed_point(search, noise_norm), wall0, apex_map, search)
    x_star = np.asarray(search.x)
    floquet = floquet_multipliers(scaled, x_star, batch=True, step=step, scale=1.0)
    if floquet.status == "failed":
        return _failure(cfg, floquet.message, wall0, apex_map, search, floquet)
    (next_apex,) = apex_map.next_apexes(x_star * s)
    accuracy = 2.0 * np.abs(floquet.multipliers - floquet.multipliers_halved)
    accuracy += 2.0 * multiplier_noise(floquet, covariance)
    accuracy = _paired(np.asarray(floquet.multipliers), accuracy)
    vectors = np.asarray(floquet.eigenvectors) * s[:, None]
    try:
        left = np.linalg.inv(vectors)
    except np.linalg.LinAlgError:
        left = np.full_like(vectors, np.nan)
    dominant = complex(floquet.multipliers[0])
    radius = float(abs(dominant))
    dominant_accuracy = float(accuracy[0])
    status = "ok" if dominant_accuracy <= tolerance else "inaccurate"
    decided = abs(radius - 1.0) > dominant_accuracy
    words = ("stable" if floquet.stable else "unstable") if decided else "undecided"
    second = (
        f", next {_fmt(complex(floquet.multipliers[1]))} +- {accuracy[1]:.2g}"
        if len(accuracy) > 1
        else ""
    )
    message = (
        f"{words}: dominant multiplier {_fmt(dominant)} +- {dominant_accuracy:.2g} "
        f"(|lambda| = {radius:.4f}){second}; fixed point residual "
        f"{search.residual_norm:.2g} (scaled; the map's noise {noise_norm:.2g}), "
        f"step {step:g} of the scales"
    )
    if status == "inaccurate":
        message += f"; the dominant multiplier's accuracy exceeds the tolerance {tolerance:g}"
    period = math.nan if next_apex is None else next_apex.t
    return GaitStability(
        status=status,
        message=message,
        scenario=cfg.name,
        coordinates=apex_map.names,
        units=apex_map.units,
        scales=s,
        fixed_point=x_star * s,
        residual=np.asarray(search.residual) * s,
        residual_norm=float(search.residual_norm),
        noise=noise_scaled * s,
        noise_norm=noise_norm,
        step=np.asarray(floquet.step) * s,
        multipliers=np.asarray(floquet.multipliers),
        multipliers_halved=np.asarray(floquet.multipliers_halved),
        multiplier_accuracy=accuracy,
        dominant=dominant,
        dominant_accuracy=dominant_accuracy,
        spectral_radius=radius,
        stable=bool(floquet.stable),
        stability_decided=bool(decided),
        jacobian=np.asarray(floquet.jacobian) * s[:, None] / s[None, :],
        eigenvectors=vectors,
        left_eigenvectors=left,
        period=period,
        speed=math.nan if next_apex is None else next_apex.q[0] / period,
        evaluations=apex_map.evaluations,
        wall_time=time.perf_counter() - wall0,
        fixed_point_search=search,
        floquet=floquet,
    )


def _no_fixed_point(search: FixedPointResult, noise_norm: float) -> str:
    """Why Newton found no fixed point, in the terms of the gait."""
    reasons = {
        "singular": "DF - I is singular: a multiplier at 1, so the gaits form a family "
        "(a quantity the hops keep, e.g. the placement offset when "
        "controller.foot_placement_integral_gain = 0) and none is isolated",
        "stalled": "the residual stopped decreasing far from the noise: no periodic gait "
        "near the end of the run",
        "max_iterations": "Newton did not reach the noise in the iterations allowed",
        "failed": "the hopper fell or diverged from a point of the search",
    }
    return (
        f"no periodic gait found ({search.status} after {search.iterations} Newton "
        f"step(s), residual {search.residual_norm:.2g} against the map's noise "
        f"{noise_norm:.2g}, scaled): {reasons.get(search.status, search.status)}"
    )


def _paired(multipliers: np.ndarray, accuracy: np.ndarray) -> np.ndarray:
    """The accuracy with each complex pair given the larger of its two (the halved step's
    spectrum may be matched to the two members differently)."""
    out = accuracy.copy()
    for i, lam in enumerate(multipliers):
        if lam.imag != 0.0:
            mate = np.flatnonzero(multipliers == np.conj(lam))
            if mate.size:
                out[i] = max(out[i], float(np.max(accuracy[mate])))
    return out


def _fmt(z: complex) -> str:
    if z.imag == 0.0:
        return f"{z.real:+.4f}"
    return f"{z.real:+.4f}{z.imag:+.4f}i"


def _failure(
    cfg: RunConfig,
    message: str,
    wall0: float,
    apex_map: ApexMap | None = None,
    search: FixedPointResult | None = None,
    floquet: FloquetResult | None = None,
) -> GaitStability:
    n = len(STATE_COORDINATES)
    nan_n, nan_nn = np.full(n, np.nan), np.full((n, n), np.nan)
    return GaitStability(
        status="failed",
        message=message,
        scenario=cfg.name,
        coordinates=tuple(c.name for c in STATE_COORDINATES),
        units=tuple(c.unit for c in STATE_COORDINATES),
        scales=np.array([c.scale for c in STATE_COORDINATES]),
        fixed_point=nan_n if search is None else np.asarray(search.x) * _scales(),
        residual=nan_n,
        residual_norm=math.nan if search is None else float(search.residual_norm),
        noise=nan_n,
        noise_norm=math.nan,
        step=nan_n,
        multipliers=nan_n.astype(complex),
        multipliers_halved=nan_n.astype(complex),
        multiplier_accuracy=nan_n,
        dominant=complex(math.nan, math.nan),
        dominant_accuracy=math.nan,
        spectral_radius=math.nan,
        stable=False,
        stability_decided=False,
        jacobian=nan_nn,
        eigenvectors=nan_nn.astype(complex),
        left_eigenvectors=nan_nn.astype(complex),
        period=math.nan,
        speed=math.nan,
        evaluations=0 if apex_map is None else apex_map.evaluations,
        wall_time=time.perf_counter() - wall0,
        fixed_point_search=search,
        floquet=floquet,
    )


def _scales() -> np.ndarray:
    return np.array([c.scale for c in STATE_COORDINATES])
