"""The batched simulator against single runs, hopper by hopper.

Reference: :class:`hopperpin.engine.sim.Simulator` run alone with the same controller
parameters, ground and initial state, and the readable reference engine for the same
batch. The batch steps each hopper with the same engine, on its own thread or not, so
every channel must be equal bit for bit: the tolerance is zero.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from hopperpin import HopperModel, ParameterError
from hopperpin.control.hopping import HoppingController
from hopperpin.control.passive import JointHold, ZeroTorque
from hopperpin.engine.batch import BatchSimulator
from hopperpin.engine.compiled import default_num_threads
from hopperpin.engine.results import CHANNELS, SimResult
from hopperpin.engine.sim import Simulator
from hopperpin.params import GroundParams, SimParams
from hopperpin.run.scenarios import get_scenario
from tests.oracles.twins import NaNAfter, assert_identical

SPEEDS = (1.0, 0.0, 0.5, 1.5)
NORMAL_STIFFNESS = (5.0e4, 3.0e4, 8.0e4, 5.0e4)
FRICTION = (0.8, 0.8, 0.5, 1.2)
FOOT_PLACEMENT_GAIN = (0.08, 0.05, 0.12, 0.08)


def _paper_batch(duration: float) -> tuple:
    cfg = get_scenario("paper")
    sim = replace(cfg.sim, duration=duration, log_every=1)
    grounds = [
        replace(cfg.ground, normal_stiffness=k, friction_coefficient=mu)
        for k, mu in zip(NORMAL_STIFFNESS, FRICTION, strict=True)
    ]
    params = [
        replace(cfg.controller, desired_speed=s, foot_placement_gain=k)
        for s, k in zip(SPEEDS, FOOT_PLACEMENT_GAIN, strict=True)
    ]
    q0s = np.tile(np.array(cfg.initial.q), (len(SPEEDS), 1))
    return cfg, sim, grounds, params, q0s


@pytest.fixture(scope="module")
def paper_runs(hopper: HopperModel) -> tuple[list[SimResult], list[SimResult]]:
    """1.2 s of the paper scenario, N = 4 with different speeds, gains and grounds."""
    cfg, sim, grounds, params, q0s = _paper_batch(1.2)
    controllers = [HoppingController(hopper, p, cfg.flight_plan) for p in params]
    batch = BatchSimulator(hopper, controllers, grounds, sim, num_threads=2).run(q0s)
    singles = [
        Simulator(hopper, HoppingController(hopper, p, cfg.flight_plan), g, sim).run(q0s[i])
        for i, (p, g) in enumerate(zip(params, grounds, strict=True))
    ]
    return batch, singles


def test_batch_equals_single_runs(paper_runs: tuple) -> None:
    batch, singles = paper_runs
    for i, (b, s) in enumerate(zip(batch, singles, strict=True)):
        # The run must exercise the phase logic: touchdowns and lift-offs.
        assert set(s.events["kind"].tolist()) == {0, 1}
        assert set(s.arrays["phase"].tolist()) == {0, 1, 2}
        assert set(b.arrays) == set(CHANNELS)
        assert b.record.batch_index == i and b.record.batch_size == 4
        assert_identical(b, s)


def test_hoppers_differ(paper_runs: tuple) -> None:
    """The four hoppers are not the same run (the batch does not mix them up)."""
    batch, _ = paper_runs
    x_end = [float(r.arrays["q"][-1, 0]) for r in batch]
    assert len({round(x, 6) for x in x_end}) == len(x_end)


def test_batch_equals_reference_engine(hopper: HopperModel) -> None:
    cfg, sim, grounds, params, q0s = _paper_batch(0.5)
    runs = [
        BatchSimulator(
            hopper,
            [HoppingController(hopper, p, cfg.flight_plan) for p in params],
            grounds,
            sim,
            engine=engine,
        ).run(q0s)
        for engine in ("compiled", "reference")
    ]
    for a, b in zip(*runs, strict=True):
        assert_identical(a, b)


def test_stopped_hoppers_match_single_runs(hopper: HopperModel) -> None:
    """A limp hopper falls and one given NaN torques diverges, as alone; the others go on."""
    cfg = get_scenario("paper")
    sim = SimParams(duration=0.6, log_every=7)
    makers = [
        lambda: HoppingController(hopper, cfg.controller, cfg.flight_plan),
        ZeroTorque,
        lambda: NaNAfter(0.1234),
    ]
    q0s = np.tile(np.array(cfg.initial.q), (3, 1))
    batch = BatchSimulator(hopper, [m() for m in makers], cfg.ground, sim).run(q0s)
    singles = [Simulator(hopper, m(), cfg.ground, sim).run(q0s[i]) for i, m in enumerate(makers)]
    assert [r.status for r in batch] == ["completed", "fell", "diverged"]
    assert batch[1].record.steps < sim.n_steps  # stopped hoppers are not stepped on
    for b, s in zip(batch, singles, strict=True):
        assert_identical(b, s)


def test_threads_do_not_change_results(hopper: HopperModel) -> None:
    cfg = get_scenario("drop")
    sim = replace(cfg.sim, duration=0.3, log_every=3)
    n = 7
    q0s = np.tile(np.array(cfg.initial.q), (n, 1))
    q0s[:, 1] += np.linspace(0.0, 0.02, n)
    grounds = [replace(cfg.ground, tangential_stiffness=k) for k in np.linspace(5e4, 2e5, n)]
    gains = np.linspace(300.0, 1000.0, n)
    runs = [
        BatchSimulator(
            hopper, [JointHold(kp=k, kd=8.0) for k in gains], grounds, sim, num_threads=t
        ).run(q0s)
        for t in (1, 2, 3)
    ]
    for i in range(n):
        assert_identical(runs[0][i], runs[1][i])
        assert_identical(runs[0][i], runs[2][i])


def test_bad_input(hopper: HopperModel) -> None:
    g = GroundParams()
    two = [ZeroTorque(), ZeroTorque()]

    def field_of(fn) -> str | None:
        with pytest.raises(ParameterError) as info:
            fn()
        return info.value.field

    assert field_of(lambda: BatchSimulator(hopper, two, [g, g, g], SimParams())) == "grounds"
    shared = ZeroTorque()
    assert field_of(lambda: BatchSimulator(hopper, [shared, shared], g)) == "controllers"
    assert field_of(lambda: BatchSimulator(hopper, [ZeroTorque(), object()], g)) == "controllers"
    assert field_of(lambda: BatchSimulator(hopper, two, [g, "soft"])) == "grounds"
    assert field_of(lambda: BatchSimulator(hopper, [], g)) == "controllers"
    assert field_of(lambda: BatchSimulator(hopper, two, g, dynamics="gpu")) == "dynamics"
    assert field_of(lambda: BatchSimulator(hopper, two, g, num_threads=0)) == "num_threads"
    assert field_of(lambda: BatchSimulator(hopper, two, g, engine="gpu")) == "engine"
    b = BatchSimulator(hopper, two, g, SimParams(duration=0.01))
    assert field_of(lambda: b.run(np.zeros((3, 6)))) == "q0s"
    assert field_of(lambda: b.run(np.zeros(6))) == "q0s"
    assert field_of(lambda: b.run(np.zeros((2, 6)), np.zeros((2, 5)))) == "v0s"
    bad = np.zeros((2, 6))
    bad[1, 3] = math.nan
    assert field_of(lambda: b.run(bad)) == "q0s[1]"


def test_default_num_threads() -> None:
    """One thread per hopper, at least 1, at most the cores."""
    import os

    cores = os.cpu_count() or 1
    assert default_num_threads(1) == 1
    assert default_num_threads(2) == min(2, cores)
    assert default_num_threads(100_000) == cores
