"""The hop record of a run, from every step, and the engine's apexes and restarts.

References: the hop figures computed again from the logged samples alone
(:func:`hopperpin.analysis.metrics.hops_from_samples`, vectorised, independent of the step-by-step
recorder); the readable reference engine, for the compiled one's record, apexes and
restarts (equal bit for bit); the hip's vertical velocity at a located apex (zero, to the
interpolation's O(dt^2)).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from hopperpin import HopperModel
from hopperpin.analysis.metrics import hop_metrics, hops_from_samples
from hopperpin.control.hopping import HoppingController
from hopperpin.engine.compiled import CompiledBatch
from hopperpin.engine.hops import HOP_DTYPE
from hopperpin.engine.recording import Cause, allocate_log
from hopperpin.engine.reference import ReferenceHopper
from hopperpin.robot.chain import Chain
from hopperpin.run.scenarios import get_scenario

CFG = get_scenario("paper")


def _run(hopper: HopperModel, duration: float, log_every: int, engine: str = "compiled"):
    cfg = CFG.with_changes(sim=replace(CFG.sim, duration=duration, log_every=log_every))
    from hopperpin.engine.sim import Simulator

    sim = Simulator(hopper, cfg.build_controller(hopper), cfg.ground, cfg.sim, engine=engine)
    return sim.run(np.array(cfg.initial.q))


@pytest.fixture(scope="module")
def full_rate(hopper: HopperModel):
    return _run(hopper, 6.0, 1)


def test_record_equals_the_figures_from_every_logged_sample(full_rate) -> None:
    record, samples = full_rate.hops, hops_from_samples(full_rate)
    assert len(record) == len(samples) >= 12
    for name in HOP_DTYPE.names:
        a, b = record[name].astype(float), samples[name].astype(float)
        assert np.array_equal(np.isnan(a), np.isnan(b)), name
        # The least-squares travel is summed another way in each (1e-15 observed).
        tol = 1e-12 if name.endswith("travel") else 0.0
        np.testing.assert_allclose(a, b, rtol=0, atol=tol, err_msg=name)
    assert np.isfinite(record["apex_time"]).all() and np.isfinite(record["cop_margin"]).all()


def test_record_does_not_depend_on_the_logging(hopper: HopperModel, full_rate) -> None:
    """Logging every 500 steps: the same hops, the same figures, bit for bit."""
    coarse = _run(hopper, 6.0, 500)
    assert len(coarse) < len(full_rate) / 400
    assert coarse.hops.tobytes() == full_rate.hops.tobytes()
    # What the samples alone can say is coarser: the margins see fewer samples.
    seen = hops_from_samples(coarse)
    assert len(seen) <= len(coarse.hops)
    assert hop_metrics(coarse).hops[3] == hop_metrics(full_rate).hops[3]


def test_cop_margin_measures_the_two_point_support(full_rate) -> None:
    """The CoP sits on the toe at the instant only the toe bears (margin 0 there by
    construction); the margin over the two-point support is a distance, a few cm."""
    margins = full_rate.hops["cop_margin"]
    assert np.all(margins > 0.02), margins


def test_engines_record_the_same_hops(hopper: HopperModel) -> None:
    compiled = _run(hopper, 3.0, 50)
    reference = _run(hopper, 3.0, 50, engine="reference")
    assert len(compiled.hops) >= 5
    assert compiled.hops.tobytes() == reference.hops.tobytes()


def test_apex_is_located_inside_the_step(hopper: HopperModel) -> None:
    batch = CompiledBatch(hopper, CFG.sim)
    batch.add(CFG.build_controller(hopper), CFG.ground)
    batch.reset(0, np.array(CFG.initial.q), np.zeros(6))
    batch.set_stop_at_apexes(4)
    ((stop, _, _),) = batch.run(None)
    assert stop.status == "completed" and stop.cause is Cause.APEX and stop.values[0] == 4
    apexes = batch.apexes(0)
    assert len(apexes) == 4
    chain = Chain(hopper)
    hops = batch.hops(0)
    assert len(hops) == 3  # the fourth cycle is not complete: its next touchdown is to come
    dt = CFG.sim.dt
    for apex in apexes:
        s = chain.evaluate(list(apex.q), list(apex.v))
        # Linear in zdot between two steps: zero at the located time to O(dt^2 zdddot).
        assert abs(s.hip_velocity[1]) < 1e-6
        assert 1e-9 < apex.t % dt < dt - 1e-9  # between steps
        assert set(apex.controller) >= {"phase", "stance_duration", "placement_offset"}
    # The hop record's apex is the same located one. (The first flight, the drop from rest,
    # belongs to no cycle and has no apex: it starts at rest.)
    np.testing.assert_array_equal(hops["apex_time"], [a.t for a in apexes[:3]])


def _reference(hopper: HopperModel) -> ReferenceHopper:
    return ReferenceHopper(hopper, CFG.build_controller(hopper), CFG.ground, CFG.sim)


def test_restart_from_an_apex_agrees_across_engines(hopper: HopperModel) -> None:
    """From the same apex, both engines run the next hop identically; and it is the hop the
    uninterrupted run made, to the restart's own change: the controller's ticks now fall
    at the apex time plus whole periods, up to a period (1e-4 s) off the first run's
    (observed: the next apex 8e-6 s apart, 5e-5 m in q and 1.4e-3 in v)."""
    batch = CompiledBatch(hopper, CFG.sim)
    batch.add(CFG.build_controller(hopper), CFG.ground)
    batch.reset(0, np.array(CFG.initial.q), np.zeros(6))
    batch.set_stop_at_apexes(3)
    batch.run(None)
    apex2, apex3 = batch.apexes(0)[1:3]
    restarted = CompiledBatch(hopper, CFG.sim)
    restarted.add(CFG.build_controller(hopper), CFG.ground)
    restarted.set_state(0, apex2)
    restarted.set_stop_at_apexes(1)
    restarted.run(None)
    (next_compiled,) = restarted.apexes(0)
    ref = _reference(hopper)
    ref.set_state(apex2)
    ref.stop_at_apexes = 1
    ref.run(None)
    (next_reference,) = ref.apexes
    assert next_compiled == next_reference
    assert next_compiled.t == pytest.approx(apex3.t, abs=1e-4)
    np.testing.assert_allclose(next_compiled.q, apex3.q, atol=5e-4)
    np.testing.assert_allclose(next_compiled.v, apex3.v, atol=1e-2)


def test_advance_continues_the_same_run(hopper: HopperModel) -> None:
    """Advancing in pieces takes exactly the steps of one run: the same state, bit for bit."""
    runs = []
    for pieces in ((1500,), (600, 1, 899)):
        batch = CompiledBatch(hopper, CFG.sim)
        batch.add(CFG.build_controller(hopper), CFG.ground)
        batch.reset(0, np.array(CFG.initial.q), np.zeros(6))
        for steps in pieces:
            (stop,) = batch.advance(steps)
            assert stop.status == "running"
        runs.append(batch.snapshot(0))
    assert runs[0] == runs[1]
    assert runs[0]["step_index"] == 1500


def test_new_controller_parameters_act_from_then_on(hopper: HopperModel) -> None:
    batch = CompiledBatch(hopper, CFG.sim)
    for _ in range(2):
        batch.add(HoppingController(hopper, CFG.controller, CFG.flight_plan), CFG.ground)
        batch.reset(len(batch) - 1, np.array(CFG.initial.q), np.zeros(6))
    batch.advance(20000)
    memory = batch.memory(1)
    batch.set_controller_params(1, replace(CFG.controller, desired_speed=0.3))
    assert batch.memory(1) == memory  # the memory is kept
    batch.advance(80000)
    fast, slow = batch.hops(0)["mean_speed"][-3:], batch.hops(1)["mean_speed"][-3:]
    assert np.all(np.abs(fast - 1.0) < 0.05) and np.all(np.abs(slow - 0.3) < 0.01), (fast, slow)


def test_engines_log_the_same_samples_with_a_hop_record(hopper: HopperModel) -> None:
    """The reference's run loop against the compiled engine's, logging into the same arrays."""
    sim = replace(CFG.sim, duration=1.0, log_every=7)
    logs = []
    for engine in ("compiled", "reference"):
        log = allocate_log(sim)
        controller = CFG.build_controller(hopper)
        if engine == "compiled":
            batch = CompiledBatch(hopper, sim)
            batch.add(controller, CFG.ground)
            batch.reset(0, np.array(CFG.initial.q), np.zeros(6))
            ((_, n, _),) = batch.run(log)
        else:
            ref = ReferenceHopper(hopper, controller, CFG.ground, sim)
            ref.reset(np.array(CFG.initial.q), np.zeros(6))
            n = ref.run(log)
        logs.append({k: v[0, :n] for k, v in log.items()})
    for name in logs[0]:
        assert np.array_equal(logs[0][name], logs[1][name]), name
    assert math.isclose(logs[0]["t"][-1], 1.0)
