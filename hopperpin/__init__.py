"""hopperpin: a planar one-legged hopping robot with a foot, on Pinocchio.

Models, simulates, controls and shows the mechanism of *Modeling and Control of
a One-Legged Hopping Mechanism* ([Paper]); equation numbers in docstrings refer
to it. The main entry points:

* :func:`load_model` -> :class:`HopperModel` (the URDF in Pinocchio);
* :mod:`hopperpin.dynamics` (M, h, G, Jacobians, energies, eqs. (14)-(20));
* :class:`Simulator` / :func:`simulate` -> :class:`SimResult`;
* :class:`HoppingController` (Section III) and the parameter objects
  :class:`GroundParams`, :class:`ControllerParams`, :class:`SimParams`;
* :func:`get_scenario` -> :class:`RunConfig` (changed by dotted field name with
  :meth:`RunConfig.with_overrides`), :func:`load_config` (TOML);
* :func:`hop_metrics` (per-hop figures); :mod:`hopperpin.plots` and
  :mod:`hopperpin.viz` (matplotlib and meshcat, imported only when used).
"""

from __future__ import annotations

from .config import dump_config, load_config
from .control import FlightPlan, HoppingController, JointHold, Phase, ZeroTorque
from .exceptions import (
    ConfigError,
    FrameNotFound,
    HopperpinError,
    MissingOptionalDependency,
    ModelError,
    ParameterError,
    ResultsFormatError,
    SimulationDiverged,
    SimulationError,
    StiffnessWarning,
)
from .metrics import HopMetrics, hop_metrics
from .model import COORDINATE_NAMES, HopperModel, default_urdf_path, load_model
from .params import ControllerParams, GroundParams, SimParams
from .results import SimResult
from .scenarios import SCENARIOS, InitialState, RunConfig, check_step_size, get_scenario
from .sim import Simulator, simulate

__version__ = "0.1.0"

__all__ = [
    "COORDINATE_NAMES",
    "SCENARIOS",
    "ConfigError",
    "ControllerParams",
    "FlightPlan",
    "FrameNotFound",
    "GroundParams",
    "HopMetrics",
    "HopperModel",
    "HopperpinError",
    "HoppingController",
    "InitialState",
    "JointHold",
    "MissingOptionalDependency",
    "ModelError",
    "ParameterError",
    "Phase",
    "ResultsFormatError",
    "RunConfig",
    "SimParams",
    "SimResult",
    "SimulationDiverged",
    "SimulationError",
    "Simulator",
    "StiffnessWarning",
    "ZeroTorque",
    "__version__",
    "check_step_size",
    "default_urdf_path",
    "dump_config",
    "get_scenario",
    "hop_metrics",
    "load_config",
    "load_model",
    "simulate",
]
