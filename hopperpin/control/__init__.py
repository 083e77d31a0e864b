"""Controllers: the paper's hopping controller (Section III) and passive ones."""

from __future__ import annotations

from ..params import FlightPlan
from .base import Controller, Phase
from .hopping import HoppingController
from .kinematics import LegSensor, leg_inverse_kinematics
from .passive import HeldTorque, JointHold, ZeroTorque

__all__ = [
    "Controller",
    "FlightPlan",
    "HeldTorque",
    "HoppingController",
    "JointHold",
    "LegSensor",
    "Phase",
    "ZeroTorque",
    "leg_inverse_kinematics",
]
