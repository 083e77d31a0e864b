"""The simulator of one hopper: the compiled engine by default, the readable one on request.

:class:`Simulator` steps the hopper on the soft ground under a controller and returns a
:class:`~hopperpin.engine.results.SimResult`. It runs on the compiled engine
(:mod:`hopperpin.engine.compiled`, ``engine="compiled"``) or on the readable reference
(:mod:`hopperpin.engine.reference`, ``engine="reference"``); the two are the same law, equal bit
for bit (the tests run both), and the result's ``record.engine`` says which ran. The step
itself is documented in :mod:`hopperpin.engine.integrators`, the rules of what a run records and
when it stops in :mod:`hopperpin.engine.recording`.

The forces, torques and accelerations are held over the step, so a logged sample k holds
the state at its end, t_k, and what acted over the step that ended there (see
:data:`hopperpin.engine.results.CHANNELS`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from hopperpin.control.base import Controller
from hopperpin.engine.recording import HopperState, allocate_log, make_result
from hopperpin.engine.reference_batch import check_engine, open_engine
from hopperpin.engine.results import SimResult
from hopperpin.exceptions import ParameterError
from hopperpin.params import GroundParams, Push, SimParams
from hopperpin.robot.model import HopperModel


def check_pushes(name: str, pushes: Sequence[Push]) -> tuple[Push, ...]:
    """``pushes`` as a tuple of Push, or a ParameterError naming the bad one."""
    if isinstance(pushes, Push) or not isinstance(pushes, (list, tuple)):
        raise ParameterError(
            f"{name} must be a list of Push, got {pushes!r}", field=name, value=pushes
        )
    for i, p in enumerate(pushes):
        if not isinstance(p, Push):
            raise ParameterError(f"{name}[{i}] is not a Push: {p!r}", field=name, value=p)
    return tuple(pushes)


def check_state(name: str, x: np.ndarray | None) -> np.ndarray:
    """A state vector as a fresh float array of shape (6,), finite; ``None`` is rest."""
    arr = np.zeros(6) if x is None else np.asarray(x, dtype=float)
    if arr.shape != (6,):
        raise ParameterError(
            f"{name} must have shape (6,) (x, z, beta, theta1, theta2, theta3), got {arr.shape}",
            field=name,
            value=x,
        )
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be finite, got {arr.tolist()}", field=name, value=x)
    return arr.copy()


class Simulator:
    """Steps the hopper on the soft ground under a controller.

    Args:
        hopper: The robot model.
        controller: Gives the joint torques at the control period.
        ground: The ground law's parameters.
        sim: Step, control period, duration, logging, integrator, fall thresholds.
        pushes: External force pulses on the body (:class:`~hopperpin.params.Push`).
        engine: ``"compiled"`` (the default) or ``"reference"``.

    Step by step (:meth:`reset`, then :meth:`step`), the state is read from ``t``,
    ``step_index``, ``q``, ``v``, ``a``, ``tau`` (applied over the last step), ``forces``
    (``[f_x heel, f_z heel, f_x toe, f_z toe]`` [N]), ``ground_displacement``
    (``[x_g heel, z_g heel, x_g toe, z_g toe]`` [m]), ``modes`` (ContactMode of heel and
    toe), ``impulse`` [N s], ``work_actuator`` and ``work_contact`` [J].

    With the compiled engine a shipped controller (see :mod:`hopperpin.control.base`)
    runs inside the engine, with the parameters it was built with: the Python object
    passed in is its description, and its own attributes are not stepped.
    """

    def __init__(
        self,
        hopper: HopperModel,
        controller: Controller,
        ground: GroundParams | None = None,
        sim: SimParams | None = None,
        *,
        pushes: Sequence[Push] = (),
        engine: str = "compiled",
    ) -> None:
        self.hopper = hopper
        self.controller = controller
        self.ground_params = ground or GroundParams()
        self.params = sim or SimParams()
        self.engine = check_engine(engine)
        self.pushes = check_pushes("pushes", pushes)
        # One hopper on either engine, which have one shape (N hoppers).
        self._batch = open_engine(engine, hopper, self.params)
        self._batch.add(controller, self.ground_params, self.pushes)
        self._state: dict[str, Any] | None = None

    # ------------------------------------------------------------------ stepping
    def reset(self, q0: np.ndarray, v0: np.ndarray | None = None, t0: float = 0.0) -> None:
        """Start from state (q0, v0) at time t0 with the ground at rest."""
        q, v = check_state("q0", q0), check_state("v0", v0)
        self._batch.reset(0, q, v, t0)
        self._state = None

    def step(self) -> bool:
        """Advance one physics step; False (nothing changed) if it would be non-finite."""
        self._state = None
        return self._batch.step(0)

    def _snapshot(self) -> dict[str, Any]:
        if self._state is None:
            self._state = self._batch.snapshot(0)
        return self._state

    t = property(lambda self: self._snapshot()["t"], doc="Simulated time [s].")
    step_index = property(
        lambda self: self._snapshot()["step_index"], doc="Steps taken since reset."
    )
    q = property(lambda self: np.array(self._snapshot()["q"]), doc="Configuration, (6,).")
    v = property(lambda self: np.array(self._snapshot()["v"]), doc="Velocity, (6,).")
    a = property(
        lambda self: np.array(self._snapshot()["a"]), doc="Acceleration over the last step."
    )
    tau = property(
        lambda self: np.array(self._snapshot()["tau"]),
        doc="Torques applied over the last step [N m].",
    )
    forces = property(
        lambda self: np.array(self._snapshot()["forces"]),
        doc="[f_x heel, f_z heel, f_x toe, f_z toe] over the last step [N].",
    )
    ground_displacement = property(
        lambda self: np.array(self._snapshot()["ground"]),
        doc="[x_g heel, z_g heel, x_g toe, z_g toe] after the last step [m].",
    )
    modes = property(
        lambda self: np.array(self._snapshot()["modes"]), doc="ContactMode of heel and toe."
    )
    impulse = property(
        lambda self: np.array(self._snapshot()["impulse"]),
        doc="Time integral of the forces since reset [N s].",
    )
    work_actuator = property(
        lambda self: self._snapshot()["work_actuator"], doc="Work of the torques [J]."
    )
    work_contact = property(
        lambda self: self._snapshot()["work_contact"], doc="Work of the contact forces [J]."
    )

    def state(self) -> HopperState:
        """The state now, with the controller's memory: what :meth:`set_state` continues
        from (in this simulator or another one of the same controller kind)."""
        snap = self._snapshot()
        memory = self._batch.memory(0)
        return HopperState(
            t=float(snap["t"]),
            q=tuple(map(float, snap["q"])),
            v=tuple(map(float, snap["v"])),
            a=tuple(map(float, snap["a"])),
            ground=tuple(map(float, snap["ground"])),
            controller=memory,
        )

    def set_state(self, state: HopperState) -> None:
        """Continue from ``state`` (from :meth:`state`, or an apex of a batch): the robot,
        the ground and the controller's memory as given, the controller called once there
        (not reset); the step count afresh.

        Raises:
            ParameterError: The memory does not fit the controller (missing fields, or a
                controller that keeps no memory given some).
        """
        self._batch.set_state(0, state)
        self._state = None

    # ------------------------------------------------------------------ running
    def run(
        self,
        q0: np.ndarray,
        v0: np.ndarray | None = None,
        *,
        progress: Callable[[float], None] | None = None,
        info: dict[str, Any] | None = None,
    ) -> SimResult:
        """Simulate ``sim.duration`` seconds from (q0, v0) and return the results.

        Sample 0 is the initial state; sample k is the state after ``k * log_every``
        steps; the final state is always the last sample. A run that diverges, falls or
        is interrupted (Ctrl-C) returns what it recorded, with its status and a message
        that names the time and step (the rules: :mod:`hopperpin.engine.recording`).

        Args:
            progress: Called now and then with the fraction done (0 to 1).
            info: Further fields of the results' :class:`~hopperpin.engine.results.RunRecord`
                (``scenario``, ``config``, ``extra``).
        """
        sim = self.params
        log = allocate_log(sim)
        wall0 = time.perf_counter()
        self.reset(q0, v0)
        batch = self._batch
        ((stop, recorded, events),) = batch.run(log, num_threads=1, progress=progress)
        hops, located = batch.hops(0), batch.events_located(0)
        wall = time.perf_counter() - wall0
        self._state = None
        return make_result(
            self.hopper,
            log,
            0,
            recorded,
            stop,
            events,
            controller=self.controller,
            sim=sim,
            ground=self.ground_params,
            engine=self.engine,
            wall_time=wall,
            hops=hops,
            pushes=self.pushes,
            events_located=located,
            info=info,
        )


def simulate(
    hopper: HopperModel,
    controller: Controller,
    q0: np.ndarray,
    v0: np.ndarray | None = None,
    *,
    ground: GroundParams | None = None,
    sim: SimParams | None = None,
    pushes: Sequence[Push] = (),
    engine: str = "compiled",
    progress: Callable[[float], None] | None = None,
    info: dict[str, Any] | None = None,
) -> SimResult:
    """Run one simulation; see :class:`Simulator`."""
    return Simulator(hopper, controller, ground, sim, pushes=pushes, engine=engine).run(
        q0, v0, progress=progress, info=info
    )
