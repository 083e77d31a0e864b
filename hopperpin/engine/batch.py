"""Batched runs: N hoppers with their own controllers and grounds, run together.

:class:`BatchSimulator` runs N hoppers on the compiled engine (:mod:`hopperpin.engine.compiled`),
on threads that release the GIL: each thread takes the next hopper not yet run and runs
it to its end, so a hopper that stops early (``fell``, ``diverged``) costs nothing
further. Each hopper's result is exactly its single run's
(:class:`hopperpin.engine.sim.Simulator`): the same engine steps it, and the tests check the
equality bit for bit, for hoppers with different gains, speeds and grounds.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from hopperpin.control.base import Controller
from hopperpin.engine.compiled import default_num_threads
from hopperpin.engine.recording import allocate_log, make_result
from hopperpin.engine.reference_batch import check_engine, open_engine
from hopperpin.engine.results import SimResult
from hopperpin.engine.sim import check_pushes, check_state
from hopperpin.exceptions import ParameterError
from hopperpin.params import GroundParams, Push, SimParams
from hopperpin.robot.model import HopperModel

#: Accepted values of ``dynamics``: ``"parallel"`` runs on every core, ``"loop"`` on one
#: thread (unless ``num_threads`` says otherwise).
DYNAMICS = ("loop", "parallel")


class BatchSimulator:
    """Runs N hoppers together, each as :class:`hopperpin.engine.sim.Simulator` would.

    Args:
        hopper: The robot model, shared by all hoppers.
        controllers: One :class:`~hopperpin.control.base.Controller` per hopper
            (distinct objects: a controller keeps its own state).
        grounds: One GroundParams per hopper, or one for all.
        sim: Step, control period, duration and logging, shared.
        num_threads: Threads; ``None``: one per core (``"parallel"``) or one (``"loop"``).
        pushes: Each hopper's pushes (a list per hopper); ``None``: none.
        dynamics: ``"parallel"`` (the default) or ``"loop"``.
        engine: ``"compiled"`` (the default) or ``"reference"`` (each hopper in turn,
            in Python).

    Raises:
        ParameterError: Mismatched lengths, a repeated controller object, a bad
            ``dynamics``, ``engine`` or ``num_threads``.
    """

    def __init__(
        self,
        hopper: HopperModel,
        controllers: Sequence[Controller],
        grounds: Sequence[GroundParams] | GroundParams,
        sim: SimParams | None = None,
        num_threads: int | None = None,
        *,
        pushes: Sequence[Sequence[Push]] | None = None,
        dynamics: str = "parallel",
        engine: str = "compiled",
    ) -> None:
        self.hopper = hopper
        self.params = sim or SimParams()
        self.engine = check_engine(engine)
        if dynamics not in DYNAMICS:
            raise ParameterError(
                f"dynamics must be one of {list(DYNAMICS)}, got {dynamics!r}",
                field="dynamics",
                value=dynamics,
            )
        if not isinstance(controllers, (list, tuple)):
            raise ParameterError(
                f"controllers must be a list of Controllers, got {controllers!r}",
                field="controllers",
                value=controllers,
            )
        self.controllers = list(controllers)
        if not self.controllers:
            raise ParameterError("the batch is empty", field="controllers", value=controllers)
        if len({id(c) for c in self.controllers}) != len(self.controllers):
            raise ParameterError(
                "controllers must be distinct objects (a controller keeps its own state)",
                field="controllers",
                value=controllers,
            )
        for i, c in enumerate(self.controllers):
            if not isinstance(c, Controller):
                raise ParameterError(
                    f"controllers[{i}] is not a Controller: {c!r}", field="controllers", value=c
                )
        n = len(self.controllers)
        if isinstance(grounds, GroundParams):
            self.ground_params = [grounds] * n
        else:
            self.ground_params = list(grounds)
            for i, g in enumerate(self.ground_params):
                if not isinstance(g, GroundParams):
                    raise ParameterError(
                        f"grounds[{i}] is not a GroundParams: {g!r}", field="grounds", value=g
                    )
            if len(self.ground_params) != n:
                raise ParameterError(
                    f"{len(self.ground_params)} grounds for {n} controllers",
                    field="grounds",
                    value=len(self.ground_params),
                )
        self.n = n
        if pushes is None:
            self.pushes: list[tuple[Push, ...]] = [()] * n
        else:
            if not isinstance(pushes, (list, tuple)) or len(pushes) != n:
                raise ParameterError(
                    f"pushes must be a list of {n} lists of Push (one per hopper)",
                    field="pushes",
                    value=pushes,
                )
            self.pushes = [check_pushes(f"pushes[{i}]", p) for i, p in enumerate(pushes)]
        if num_threads is None:
            num_threads = default_num_threads(n) if dynamics == "parallel" else 1
        if isinstance(num_threads, bool) or not isinstance(num_threads, int) or num_threads < 1:
            raise ParameterError(
                f"num_threads must be a positive integer, got {num_threads!r}",
                field="num_threads",
                value=num_threads,
            )
        self.num_threads = num_threads
        # Either engine, one shape: N hoppers added in order.
        self._batch = open_engine(self.engine, hopper, self.params)
        for c, g, p in zip(self.controllers, self.ground_params, self.pushes, strict=True):
            self._batch.add(c, g, p)

    def _states(self, name: str, x: np.ndarray | None) -> np.ndarray:
        if x is None:
            return np.zeros((self.n, 6))
        arr = np.asarray(x, dtype=float)
        if arr.shape != (self.n, 6):
            raise ParameterError(
                f"{name} must have shape ({self.n}, 6), got {arr.shape}", field=name, value=x
            )
        return np.array([check_state(f"{name}[{i}]", row) for i, row in enumerate(arr)])

    def run(
        self,
        q0s: np.ndarray,
        v0s: np.ndarray | None = None,
        *,
        derived: bool = True,
        progress: Callable[[float], None] | None = None,
        info: dict[str, Any] | None = None,
    ) -> list[SimResult]:
        """Simulate ``sim.duration`` seconds of every hopper; one SimResult each.

        Each hopper's result is what :meth:`hopperpin.engine.sim.Simulator.run` returns for it;
        its record adds ``batch_size`` and ``batch_index``, and ``wall_time`` is the batch's.

        Args:
            q0s: Initial configurations, shape (N, 6).
            v0s: Initial velocities, shape (N, 6); ``None`` for rest.
            derived: Also compute the derived channels (as the single run does).
            progress: Called now and then with the fraction done (0 to 1).
            info: Further fields of every result's :class:`~hopperpin.engine.results.RunRecord`.
        """
        q0, v0 = self._states("q0s", q0s), self._states("v0s", v0s)
        sim, n = self.params, self.n
        log = allocate_log(sim, n)
        wall0 = time.perf_counter()
        batch = self._batch
        for i in range(n):
            batch.reset(i, q0[i], v0[i])
        outcomes = [
            (*o, batch.hops(i), batch.events_located(i))
            for i, o in enumerate(batch.run(log, num_threads=self.num_threads, progress=progress))
        ]
        wall = time.perf_counter() - wall0
        results = []
        for i, (stop, recorded, events, hops, located) in enumerate(outcomes):
            fields = {"batch_size": n, "batch_index": i, **(info or {})}
            results.append(
                make_result(
                    self.hopper,
                    log,
                    i,
                    recorded,
                    stop,
                    events,
                    controller=self.controllers[i],
                    sim=sim,
                    ground=self.ground_params[i],
                    engine=self.engine,
                    wall_time=wall,
                    hops=hops,
                    pushes=self.pushes[i],
                    events_located=located,
                    info=fields,
                    derived=derived,
                    copy=True,
                )
            )
        return results
