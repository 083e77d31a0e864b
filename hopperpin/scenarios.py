"""Named runs: a whole description of a simulation, and the shipped scenarios.

A :class:`RunConfig` holds everything a run needs (model, ground, controller,
simulation settings, initial state); :meth:`RunConfig.run` performs it. The
scenarios are RunConfigs under a name; configuration files (TOML, see
:mod:`hopperpin.config`) produce the same object.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np

from .control.base import Controller
from .control.hopping import HoppingController
from .control.passive import JointHold, ZeroTorque
from .exceptions import ParameterError
from .model import HopperModel, load_model
from .params import ControllerParams, FlightPlan, GroundParams, SimParams
from .results import SimResult
from .sim import simulate

#: The paper's initial configuration (Section IV), as x, z, beta, theta1, theta2, theta3.
PAPER_INITIAL_Q: tuple[float, ...] = (0.0, 0.5, 0.0, math.pi / 6, -math.pi / 3, math.pi / 6)

#: Controller kinds a RunConfig can name.
CONTROLLERS: tuple[str, ...] = ("hopping", "hold", "zero")


@dataclass(frozen=True)
class InitialState:
    """Initial configuration and velocity (paper's order) [m, rad, m/s, rad/s]."""

    q: tuple[float, ...] = PAPER_INITIAL_Q
    v: tuple[float, ...] = (0.0,) * 6

    def __post_init__(self) -> None:
        for name in ("q", "v"):
            value = getattr(self, name)
            if len(value) != 6 or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
                for x in value
            ):
                raise ParameterError(
                    f"InitialState.{name} must be 6 finite numbers, got {value!r}",
                    field=name,
                    value=value,
                )
        object.__setattr__(self, "q", tuple(float(x) for x in self.q))
        object.__setattr__(self, "v", tuple(float(x) for x in self.v))


@dataclass(frozen=True)
class RunConfig:
    """Everything a run needs.

    Attributes:
        name: Scenario name, stored with the results.
        controller_kind: ``"hopping"`` (Section III), ``"hold"`` (joints held by
            the PD of eq. (21) at their initial angles) or ``"zero"`` (limp).
        model_path: URDF path; ``None`` for the shipped model.
    """

    name: str = "paper"
    controller_kind: str = "hopping"
    model_path: str | None = None
    ground: GroundParams = field(default_factory=GroundParams)
    controller: ControllerParams = field(default_factory=ControllerParams)
    flight_plan: FlightPlan = field(default_factory=FlightPlan)
    sim: SimParams = field(default_factory=SimParams)
    initial: InitialState = field(default_factory=InitialState)

    def __post_init__(self) -> None:
        if self.controller_kind not in CONTROLLERS:
            raise ParameterError(
                f"RunConfig.controller_kind must be one of {list(CONTROLLERS)}, "
                f"got {self.controller_kind!r}",
                field="controller_kind",
                value=self.controller_kind,
            )

    def load_model(self) -> HopperModel:
        """The robot model this run uses."""
        return load_model(self.model_path)

    def build_controller(self, hopper: HopperModel) -> Controller:
        """A fresh controller of the configured kind."""
        if self.controller_kind == "hopping":
            return HoppingController(hopper, self.controller, self.flight_plan)
        if self.controller_kind == "hold":
            c = self.controller
            return JointHold(np.array(self.initial.q[3:]), kp=c.flight_kp, kd=c.flight_kd)
        return ZeroTorque()

    def to_dict(self) -> dict[str, Any]:
        """JSON-able description (stored in the results' meta)."""
        return asdict(self)

    def run(
        self, hopper: HopperModel | None = None, progress: Callable[[float], None] | None = None
    ) -> SimResult:
        """Perform the run and return its results."""
        hopper = hopper or self.load_model()
        return simulate(
            hopper,
            self.build_controller(hopper),
            np.array(self.initial.q),
            np.array(self.initial.v),
            ground=self.ground,
            sim=self.sim,
            progress=progress,
            meta={"scenario": self.name, "config": self.to_dict()},
        )

    def with_changes(self, **changes: Any) -> RunConfig:
        """A copy with some top-level fields replaced."""
        return replace(self, **changes)


def _paper() -> RunConfig:
    return RunConfig(name="paper")


def _in_place() -> RunConfig:
    return RunConfig(name="in_place", controller=ControllerParams(desired_speed=0.0))


def _drop() -> RunConfig:
    # A passive drop: the joints held stiffly, the sole 2 cm above the ground.
    return RunConfig(
        name="drop",
        controller_kind="hold",
        controller=ControllerParams(flight_kp=1000.0, flight_kd=10.0),
        sim=SimParams(duration=3.0),
        initial=InitialState(q=(0.0, 0.07, 0.0, math.pi / 6, -math.pi / 3, math.pi / 6)),
    )


SCENARIOS: dict[str, Callable[[], RunConfig]] = {
    "paper": _paper,
    "in_place": _in_place,
    "drop": _drop,
}
"""The shipped scenarios, ``paper`` (Section IV, 1 m/s), ``in_place`` (desired speed 0) and
``drop`` (passive: joints held, dropped 2 cm onto the ground)."""


def get_scenario(name: str) -> RunConfig:
    """The RunConfig of a shipped scenario.

    Raises:
        ParameterError: No scenario has that name.
    """
    try:
        return SCENARIOS[name]()
    except KeyError:
        raise ParameterError(
            f"unknown scenario {name!r}; available: {', '.join(SCENARIOS)}",
            field="scenario",
            value=name,
        ) from None
