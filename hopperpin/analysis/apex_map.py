r"""The hopper's return map at the apex of the hip (:class:`ApexMap`), and the run it
starts from (:func:`settle`, :func:`return_map`).

The map F takes the state on the section
(:data:`~hopperpin.analysis.apex_state.STATE_COORDINATES`) to the state at the next apex.
It is batch-capable: a stack of m states runs as one engine batch of m hoppers, each
stopped at its next apex. What the state leaves out is taken from a template apex.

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
from dataclasses import replace
from typing import Any

import numpy as np

from hopperpin.analysis.apex_state import STATE_COORDINATES
from hopperpin.analysis.stability import ReturnMap
from hopperpin.control.hopping import MEMORY_POSITIONS, MEMORY_TIMES
from hopperpin.engine.recording import HopperState
from hopperpin.engine.reference_batch import check_engine, open_engine
from hopperpin.exceptions import ParameterError
from hopperpin.robot.chain import Chain
from hopperpin.robot.model import HopperModel
from hopperpin.run.scenarios import RunConfig

#: Tick phases over which
#: :func:`~hopperpin.analysis.gait.gait_stability` measures the map's noise.
NOISE_PHASES = 8
#: Longest time from one apex to the next before a map evaluation counts as failed [s].
MAX_HOP_TIME = 2.0


class ApexMap:
    """The return map F of the hopper at the apex of the hip, in SI units.

    ``F(x)`` takes the state on the section
    (:data:`~hopperpin.analysis.apex_state.STATE_COORDINATES`, shape (n,)) to the state at
    the next apex; a stack of shape (m, n) is run as one batch of m hoppers and gives
    (m, n). A point from which the hopper does not reach its next apex within
    ``max_hop_time`` (it fell, or diverged) gives NaN.

    Args:
        cfg: The run (a hopping controller); its ground, controller, flight plan and
            simulation settings are used, its initial state not.
        hopper: The robot model.
        template: An apex (from a run of ``cfg``) whose values are used for what the
            state leaves out (see the module docstring).
        max_hop_time: See above [s].
        num_threads: Engine threads; ``None``: one per core.
        engine: ``"compiled"`` or ``"reference"`` (the readable one, for the twin tests).
    """

    def __init__(
        self,
        cfg: RunConfig,
        hopper: HopperModel,
        template: HopperState,
        *,
        max_hop_time: float = MAX_HOP_TIME,
        num_threads: int | None = None,
        engine: str = "compiled",
    ) -> None:
        _check_hopping(cfg)
        self.engine = check_engine(engine)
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
        self._chain = Chain.of(hopper)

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
        batch = open_engine(self.engine, self.hopper, sim)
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
        batch = open_engine(self.engine, self.hopper, sim)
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


def settle(
    cfg: RunConfig, hopper: HopperModel, duration: float | None = None, engine: str = "compiled"
) -> list[HopperState]:
    """The apexes of a run of ``cfg`` from its initial state for ``duration`` (default
    ``sim.duration``) seconds, on the named engine.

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
    batch = open_engine(engine, hopper, cfg.sim)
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
