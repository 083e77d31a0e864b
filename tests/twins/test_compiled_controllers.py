"""Controllers in the compiled engine: which ones it runs itself (``compiled_spec``), their
memory across the seam and the restarts it allows, in both engines alike.

Reference: the readable reference engine, bit for bit, and a Python subclass of a shipped
controller (the same law, called back from the compiled loop instead of compiled).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from hopperpin import HopperModel
from hopperpin.control.base import compiled_spec, controller_memory, restore_memory
from hopperpin.control.hopping import MEMORY_FIELDS, HoppingController
from hopperpin.control.passive import HeldTorque, JointHold, ZeroTorque
from hopperpin.engine.compiled import CompiledBatch, is_native, load_engine
from hopperpin.engine.recording import HopperState
from hopperpin.engine.reference import ReferenceHopper
from hopperpin.exceptions import ParameterError
from hopperpin.run.scenarios import get_scenario

CFG = get_scenario("paper")


class PythonHopping(HoppingController):
    """The hopping controller as a subclass: the compiled engine calls it back in Python."""


class Forgetful:
    """A Python controller that keeps a count but cannot tell it (no memory())."""

    def __init__(self) -> None:
        self.calls = 0

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        self.calls = 0

    def compute(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        self.calls += 1
        return np.zeros(3)


def test_the_shipped_controllers_say_what_runs_them(hopper: HopperModel) -> None:
    hopping = HoppingController(hopper, CFG.controller, CFG.flight_plan)
    kind, params = compiled_spec(hopping)
    assert kind == "hopping" and params["params"]["desired_speed"] == CFG.controller.desired_speed
    assert set(params["plan"]) == {"swing_fraction", "retraction", "min_swing_time",
                                   "rearm_height", "landing_match", "landing_time"}  # fmt: skip
    assert compiled_spec(JointHold(kp=7.0)) == (
        "joint_hold",
        {"angles": None, "kp": 7.0, "kd": 4.0},
    )
    assert compiled_spec(JointHold([0.1, 0.2, 0.3]))[1]["angles"] == [0.1, 0.2, 0.3]
    assert compiled_spec(HeldTorque(np.array([1.0, 2.0, 3.0]))) == (
        "held_torque",
        {"torque": [1.0, 2.0, 3.0]},
    )
    assert compiled_spec(ZeroTorque()) == ("held_torque", {"torque": [0.0, 0.0, 0.0]})
    # A subclass may override compute: it runs as a Python callback.
    assert compiled_spec(PythonHopping(hopper)) is None and not is_native(PythonHopping(hopper))
    assert compiled_spec(Forgetful()) is None
    assert is_native(hopping) and is_native(ZeroTorque())


def test_the_bindings_add_a_hopper_by_kind_only() -> None:
    batch = load_engine().Batch
    assert hasattr(batch, "add_native") and hasattr(batch, "add_callback")
    for gone in ("add_hopping", "add_joint_hold", "add_held_torque"):
        assert not hasattr(batch, gone), gone


def test_a_kind_or_parameter_the_engine_lacks_is_refused(hopper: HopperModel) -> None:
    class Elsewhere(ZeroTorque):
        def compiled_spec(self):
            return "rocket", {}

    batch = CompiledBatch(hopper, CFG.sim)
    with pytest.raises(ParameterError, match=r"^Elsewhere.compiled_spec\(\) names the compiled"):
        batch.add(Elsewhere(), CFG.ground)

    class Misspelt(ZeroTorque):
        def compiled_spec(self):
            return "held_torque", {"torque": [0.0, 0.0, 0.0], "torgue": 1.0}

    with pytest.raises(ValueError, match=r"^held_torque: the engine has no field torgue$"):
        batch.add(Misspelt(), CFG.ground)

    class Short(ZeroTorque):
        def compiled_spec(self):
            return "held_torque", {"torque": [0.0, 0.0]}

    with pytest.raises(ValueError, match=r"^held_torque.torque must hold 3 numbers, not 2$"):
        batch.add(Short(), CFG.ground)
    raw = CompiledBatch(hopper, CFG.sim)._batch
    world = {"ground": {}, "xs": [0.0, 1.0], "zs": [0.0, 0.0], "pushes": []}
    with pytest.raises(ValueError, match=r"unknown name 'rocket' \(one of hopping, joint_hold, "):
        raw.add_native(world, "rocket", {})
    assert len(batch) == 0


def test_every_shipped_controller_keeps_its_declared_memory(hopper: HopperModel) -> None:
    q, v = np.array(CFG.initial.q), np.zeros(6)
    hold = JointHold()
    hold.reset(0.0, q, v)
    assert controller_memory(hold) == {"angle1": q[3], "angle2": q[4], "angle3": q[5]}
    restore_memory(hold, {"angle1": 0.1, "angle2": 0.2, "angle3": 0.3})
    np.testing.assert_array_equal(hold.angles, [0.1, 0.2, 0.3])
    for passive in (HeldTorque(), ZeroTorque()):
        assert controller_memory(passive) == {}
        restore_memory(passive, {})
    hopping = HoppingController(hopper)
    assert list(controller_memory(hopping)) == list(MEMORY_FIELDS)


@pytest.mark.parametrize(
    ("controller", "memory", "message"),
    [
        (JointHold(), {"angle1": 0.0, "angle2": 0.0}, r"^JointHold memory lacks 'angle3'$"),
        (
            JointHold(),
            {"angle1": 0.0, "angle2": 0.0, "angle3": 0.0, "angle4": 0.0},
            r"^JointHold memory has no fields 'angle4'$",
        ),
        (HeldTorque(), {"torque1": 1.0}, r"^HeldTorque keeps no memory, but was given 'torque1'$"),
        (ZeroTorque(), {"a": 1.0}, r"^ZeroTorque keeps no memory, but was given 'a'$"),
        (
            Forgetful(),
            {},
            r"^Forgetful cannot restart from a saved state: it has no memory\(\) and set_memory",
        ),
    ],
)
def test_a_memory_a_controller_cannot_take_is_refused_naming_it(
    controller: object, memory: dict[str, float], message: str
) -> None:
    with pytest.raises(ParameterError, match=message) as info:
        restore_memory(controller, memory)
    assert len(str(info.value)) < 200


def test_a_hopping_memory_short_of_fields_is_named_briefly(hopper: HopperModel) -> None:
    with pytest.raises(ParameterError) as info:
        HoppingController(hopper).set_memory({"phase": 0.0})
    assert str(info.value) == (
        "HoppingController memory lacks 'hops', 'armed', 'stance_duration', 'touchdown_time'"
        " and 21 more"
    )


def _apex(hopper: HopperModel, controller: object, number: int) -> HopperState:
    batch = CompiledBatch(hopper, CFG.sim)
    batch.add(controller, CFG.ground)
    batch.reset(0, np.array(CFG.initial.q), np.zeros(6))
    batch.set_stop_at_apexes(number)
    batch.run(None)
    return batch.apexes(0)[number - 1]


def _next_apex_compiled(hopper: HopperModel, controller: object, start: HopperState):
    batch = CompiledBatch(hopper, CFG.sim)
    batch.add(controller, CFG.ground)
    batch.set_state(0, start)
    batch.set_stop_at_apexes(1)
    batch.run(None)
    return batch.apexes(0)[0]


def _next_apex_reference(hopper: HopperModel, controller: object, start: HopperState):
    ref = ReferenceHopper(hopper, controller, CFG.ground, CFG.sim)
    ref.set_state(start)
    ref.stop_at_apexes = 1
    ref.run(None)
    return ref.apexes[0]


@pytest.mark.slow
def test_a_python_controller_restarts_from_an_apex_in_both_engines(hopper: HopperModel) -> None:
    """A Python controller with memory() and set_memory() carries its memory through the
    compiled engine's apexes and restarts from one: the same next apex as the compiled
    controller's and the reference's, bit for bit."""
    native = _apex(hopper, CFG.build_controller(hopper), 2)
    python = _apex(hopper, PythonHopping(hopper, CFG.controller, CFG.flight_plan), 2)
    assert python == native
    assert list(python.controller) == list(MEMORY_FIELDS)

    def subclass() -> PythonHopping:
        return PythonHopping(hopper, CFG.controller, CFG.flight_plan)

    results = [
        _next_apex_compiled(hopper, CFG.build_controller(hopper), python),
        _next_apex_compiled(hopper, subclass(), python),
        _next_apex_reference(hopper, subclass(), python),
    ]
    assert results[0] == results[1] == results[2]
    assert results[0].t > python.t


def test_a_python_controller_without_memory_is_not_restarted(hopper: HopperModel) -> None:
    start = HopperState(t=0.0, q=tuple(CFG.initial.q), v=(0.0,) * 6)
    batch = CompiledBatch(hopper, CFG.sim)
    batch.add(Forgetful(), CFG.ground)
    with pytest.raises(ParameterError, match=r"^Forgetful cannot restart from a saved state"):
        batch.set_state(0, start)
    ref = ReferenceHopper(hopper, Forgetful(), CFG.ground, CFG.sim)
    with pytest.raises(ParameterError, match=r"^Forgetful cannot restart from a saved state"):
        ref.set_state(start)


def test_a_joint_hold_restarts_with_its_angles_in_both_engines(hopper: HopperModel) -> None:
    sim = replace(CFG.sim, duration=0.05)
    angles = {"angle1": 0.4, "angle2": -0.8, "angle3": 0.3}
    start = HopperState(t=0.5, q=tuple(CFG.initial.q), v=(0.0,) * 6, controller=angles)
    batch = CompiledBatch(hopper, sim)
    batch.add(JointHold(kp=50.0), CFG.ground)
    batch.set_state(0, start)
    assert batch.memory(0) == angles
    batch.advance(200)
    ref = ReferenceHopper(hopper, JointHold(kp=50.0), CFG.ground, sim)
    ref.set_state(start)
    ref.run(None, steps=200, finish=False)
    assert batch.snapshot(0) == ref.snapshot()
    assert batch.snapshot(0)["tau"] != [0.0, 0.0, 0.0]
    with pytest.raises(ParameterError, match=r"^JointHold memory lacks 'angle1', 'angle2'"):
        batch.set_state(0, replace(start, controller={}))


def test_the_engine_refuses_a_memory_vector_of_another_size(hopper: HopperModel) -> None:
    batch = CompiledBatch(hopper, CFG.sim)
    batch.add(CFG.build_controller(hopper), CFG.ground)
    batch.add(ZeroTorque(), CFG.ground)
    batch.reset(0, np.array(CFG.initial.q), np.zeros(6))
    before = batch.snapshot(0)
    state = {"t": 1.0, "q": list(CFG.initial.q), "v": [0.0] * 6, "a": [0.0] * 6}
    state["ground"] = [0.0] * 4
    raw = batch._batch
    expected = r"^HoppingController memory: 26 values expected, 25 given$"
    with pytest.raises(ValueError, match=expected):
        raw.set_state(0, {**state, "memory": [0.0] * 25})
    with pytest.raises(ValueError, match=r"^HeldTorque memory: 0 values expected, 1 given$"):
        raw.set_state(1, {**state, "memory": [1.0]})
    memory = [0.0] * 26
    memory[0] = 7.0
    with pytest.raises(ValueError, match=r"^HoppingController memory phase = 7: not a phase code"):
        raw.set_state(0, {**state, "memory": memory})
    assert batch.snapshot(0) == before  # a memory refused leaves the hopper as it was


class Sevenfold(ZeroTorque):
    """A Python controller (a subclass) that reports a phase beyond the table."""

    phase = 7


def test_a_phase_beyond_the_table_is_refused_in_both_engines(hopper: HopperModel) -> None:
    message = (
        r"^Sevenfold phase = 7: not a phase code \(0 flight, 1 compression, 2 decompression\)$"
    )
    q0 = np.array(CFG.initial.q)
    batch = CompiledBatch(hopper, CFG.sim)
    batch.add(Sevenfold(), CFG.ground)
    with pytest.raises(ParameterError, match=message):
        batch.reset(0, q0, np.zeros(6))
    ref = ReferenceHopper(hopper, Sevenfold(), CFG.ground, CFG.sim)
    with pytest.raises(ParameterError, match=message):
        ref.reset(q0, np.zeros(6))
    memory = controller_memory(HoppingController(hopper))
    for phase in (1.5, 3.0, -1.0, math.nan):
        with pytest.raises(ParameterError, match=r"^HoppingController memory phase = "):
            HoppingController(hopper).set_memory({**memory, "phase": phase})
