"""Controllers written in Python, plugged into the compiled engine: their cost per step.

A controller the engine does not run itself (any class but the shipped ones, a
subclass included) is called back in Python at the control period. Timed here, each
against the engine's native counterpart in the same rounds, the cost per physics step
of a run (``Simulator.run``'s stepping loop, ``record.wall_time`` over its steps) with
the controller called at every step (the shipped scenarios' 10 kHz at the default
step):

* on the ``drop`` scenario (joints held by eq. (21)): the native
  :class:`~hopperpin.control.passive.JointHold`; :class:`PythonJointHold`, a subclass
  that changes nothing, so that JointHold's own ``compute`` runs in Python with numpy;
  :class:`FloatJointHold`, the same law written for a callback (floats, no
  temporaries); and :class:`StoredTorque`, which returns a stored array, so that its
  time is the callback's own (the engine's conversions both ways and the call);
* on the ``paper`` scenario: the native hopping controller and
  :class:`PythonHoppingController`, a subclass that changes nothing, so that the
  readable Python controller (with its event function) runs as a callback.

The cost of a callback is the difference; controllers called at a longer control
period cost that much per call, not per step.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hopperpin import load_model
from hopperpin.control.hopping import HoppingController
from hopperpin.control.passive import JointHold
from hopperpin.engine.sim import Simulator
from hopperpin.robot.model import HopperModel
from hopperpin.run.scenarios import get_scenario

from .common import Settings, compare_callables, format_table, median_ratio_text, us, us_text


class PythonJointHold(JointHold):
    """JointHold as a Python callback: a subclass, which the engine does not run itself."""


class FloatJointHold(JointHold):
    """The joint hold of eq. (21) written for a callback: plain floats, one result array."""

    def compute(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """tau_i = K_p (theta_ref_i - theta_i) - K_d thetadot_i [N m]."""
        kp, kd = self.kp, self.kd
        a0, a1, a2 = self.angles.tolist()
        _, _, _, q3, q4, q5 = q.tolist()
        _, _, _, v3, v4, v5 = v.tolist()
        return np.array(
            (kp * (a0 - q3) - kd * v3, kp * (a1 - q4) - kd * v4, kp * (a2 - q5) - kd * v5)
        )


class StoredTorque:
    """Returns the same stored torques at every call: what a callback costs by itself."""

    def __init__(self) -> None:
        self.torque = np.zeros(3)

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Nothing to reset."""

    def compute(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The stored torques (zero) [N m]."""
        return self.torque


class PythonHoppingController(HoppingController):
    """The paper's hopping controller as a Python callback (a subclass, run in Python)."""


class Side:
    """A self-timing run of one controller: seconds per physics step of the stepping loop."""

    def __init__(self, hopper: HopperModel, cfg: Any, make: Any) -> None:
        self.hopper, self.cfg, self.make = hopper, cfg, make
        self.q0, self.v0 = np.array(cfg.initial.q), np.array(cfg.initial.v)
        self.statuses: set[str] = set()

    def __call__(self) -> float:
        cfg = self.cfg
        res = Simulator(self.hopper, self.make(), cfg.ground, cfg.sim).run(self.q0, self.v0)
        self.statuses.add(res.status)
        return res.record.wall_time / res.record.steps


def run(settings: Settings) -> dict[str, Any]:
    """Both comparisons; returns the results and the printed table."""
    hopper = load_model()
    rounds = 5 if settings.quick else 11
    duration = 0.3 if settings.quick else 1.0
    drop = get_scenario("drop").with_overrides({"sim.duration": duration})
    paper = get_scenario("paper").with_overrides({"sim.duration": duration})
    c = drop.controller
    angles = np.array(drop.initial.q[3:])

    def hold(kind: type) -> Any:
        return lambda: kind(angles, kp=c.flight_kp, kd=c.flight_kd)

    groups = {
        "drop": (
            drop,
            {
                "JointHold (native)": hold(JointHold),
                "PythonJointHold (JointHold.compute in Python)": hold(PythonJointHold),
                "FloatJointHold (floats, in Python)": hold(FloatJointHold),
                "StoredTorque (the callback alone, in Python)": StoredTorque,
            },
        ),
        "paper": (
            paper,
            {
                "HoppingController (native)": lambda: paper.build_controller(hopper),
                "PythonHoppingController (in Python)": lambda: PythonHoppingController(
                    hopper, paper.controller, paper.flight_plan
                ),
            },
        ),
    }
    out: dict[str, Any] = {"duration": duration, "rounds": rounds, "scenarios": {}}
    rows = []
    for scenario, (cfg, makers) in groups.items():
        cases = {name: Side(hopper, cfg, make) for name, make in makers.items()}
        native = next(iter(cases))
        comp = compare_callables(cases, rounds, baseline=native)
        entry: dict[str, Any] = {
            "control_period": cfg.sim.control_period,
            "dt": cfg.sim.dt,
            "s_per_step": {k: comp.stats(k) for k in cases},
            "ratio_to_native": {k: comp.ratio(k) for k in cases},
            "callback_s_per_call": {},
            "statuses": {k: sorted(side.statuses) for k, side in cases.items()},
        }
        for name in cases:
            extra = [a - b for a, b in zip(comp.per_call[name], comp.per_call[native], strict=True)]
            comp.per_call[name + " - native"] = extra
            entry["callback_s_per_call"][name] = comp.stats(name + " - native")
            rows.append(
                (
                    scenario,
                    name,
                    us_text(entry["s_per_step"][name]),
                    median_ratio_text(entry["ratio_to_native"][name]),
                    "" if name == native else us(entry["callback_s_per_call"][name].median),
                )
            )
        out["scenarios"][scenario] = entry
    out["table"] = format_table(
        (
            "scenario",
            "controller",
            "us per step, median [IQR]",
            "/ native",
            "extra us per call",
        ),
        rows,
        title=(
            f"Python controllers in the compiled engine, called every step "
            f"({duration:g} s runs, {rounds} alternated rounds)"
        ),
    )
    return out
