"""The paper's 10 s against MuJoCo on the same hopper, and a physics step against the ABA.

1. **The paper's run.** The paper scenario (``get_scenario("paper")``, 10 s, the
   default step, the hopping controller at 10 kHz), alternated round by round with:

   * ``RunConfig.run`` as a user calls it (logging every 10 steps, the hop record,
     the derived channels and the result);
   * the engine alone: :class:`hopperpin.engine.compiled.CompiledBatch`'s ``run`` into a log
     allocated beforehand, no derived channels;
   * MuJoCo's whole loop in C at dt = 1e-4 s, ``mujoco.mj_step(model, data, nstep)``
     with the PD of eq. (21) (the paper's flight gains, holding the initial joint
     angles) as position actuators (:func:`~benchmarks.mujoco_peer.servo_model`),
     from the paper's initial state. Without the hopping controller the hopper falls
     over after landing and lies on its heel and toe: MuJoCo then steps with contacts
     almost all the time, against about 40 % of the steps for the gait, and a step
     with contacts costs it more than one without. So a second MuJoCo side,
   * MuJoCo's C loop over the gait: 10 ms pieces (``mj_step(model, data, 100)``, the
     servo holding the joint angles of the start) from the states of the MuJoCo peer
     hopping the paper's gait under hopperpin's Python hopping controller, one every
     10 ms of its 10 s, which has the gait's share of contact steps (printed);
   * for context, MuJoCo stepped from a Python loop with the PD in numpy.

   Target: ``RunConfig.run`` at most 1.0x MuJoCo's C loop (stretch: 0.5x).

2. **A physics step against Pinocchio's ABA.** The engine's cost per physics step
   in the paper's run (its wall time over its 100 000 steps: the step, the hopping
   controller, the hop record and the logging) against ``pin.aba`` (the engine's
   convention, ``WORLD``) called from Python on a state of the gait, timed in the
   same rounds, and the Python binding's per-call cost, estimated by the same call on
   a model with no joint (the same conversions, an algorithm with nothing to do). Target: at
   most 2x Pinocchio's C++ ``aba`` alone; the C++ call is measured by the engine if it
   offers ``time_aba`` (see ``docs/benchmarks.md``), otherwise estimated as the Python
   call less the binding's cost, and labelled so.
"""

from __future__ import annotations

import time
import timeit
from typing import Any

import numpy as np
import pinocchio as pin

from hopperpin import load_model
from hopperpin.engine.compiled import CompiledBatch, load_engine, robot_description
from hopperpin.engine.recording import allocate_log
from hopperpin.robot.model import HopperModel

from .common import (
    Settings,
    compare_callables,
    format_table,
    median_ratio_text,
    paper_config,
    us_text,
)
from .mujoco_peer import MujocoPeer, gait_states, import_mujoco, servo_model

PEER_DT = 1.0e-4
DURATION = 10.0
#: Steps of each MuJoCo C-loop piece over the gait (10 ms).
PIECE = 100
#: Targets of the paper's run against MuJoCo's C loop.
TARGET, STRETCH = 1.0, 0.5
#: Target of a physics step against Pinocchio's C++ ABA.
STEP_TARGET = 2.0


def empty_model() -> pin.Model:
    """A model with no joint (the universe alone): a Pinocchio call on it makes the same
    argument conversions as on a robot and its algorithm has nothing to do, so its time
    estimates the Python binding's cost per call."""
    return pin.Model()


class PaperSides:
    """The self-timing sides of the paper's-run comparison, built once."""

    def __init__(self, hopper: HopperModel, duration: float) -> None:
        self.hopper = hopper
        self.cfg = paper_config(duration)
        self.q0 = np.array(self.cfg.initial.q)
        self.v0 = np.array(self.cfg.initial.v)
        self.n_steps = self.cfg.sim.n_steps
        self.statuses: dict[str, str] = {}
        # The engine alone.
        self.batch = CompiledBatch(hopper, self.cfg.sim)
        self.batch.add(self.cfg.build_controller(hopper), self.cfg.ground)
        self.log = allocate_log(self.cfg.sim, 1)
        # MuJoCo.
        self.mj = import_mujoco()
        self.peer = MujocoPeer(hopper, self.cfg.ground, PEER_DT)
        c = self.cfg.controller
        self.kp, self.kd = c.flight_kp, c.flight_kd
        self.servo = servo_model(self.peer, self.kp, self.kd)
        self.servo_data = self.mj.MjData(self.servo)
        self.mj_steps = round(duration / PEER_DT)
        states, touching = gait_states(
            self.peer,
            self.cfg.build_controller(hopper),
            self.q0,
            duration=duration,
            every=PIECE,
        )
        self.gait = states
        self.gait_contact_share = float(np.mean(touching))
        self.spec = self.mj.mjtState.mjSTATE_FULLPHYSICS
        targets = []
        for state in states:  # each piece's servo holds the joint angles it starts with
            self.mj.mj_setState(self.servo, self.servo_data, state, self.spec)
            targets.append(self.servo_data.qpos[3:].copy())
        self.gait_targets = np.array(targets)

    def run_config(self) -> float:
        """``RunConfig.run``, wall time [s]."""
        t0 = time.perf_counter()
        res = self.cfg.run(self.hopper)
        wall = time.perf_counter() - t0
        self.statuses["RunConfig.run"] = res.status
        return wall

    def engine(self) -> float:
        """The engine's run alone into a preallocated log, wall time [s]."""
        self.batch.reset(0, self.q0, self.v0)
        t0 = time.perf_counter()
        ((stop, _, _),) = self.batch.run(self.log, num_threads=1)
        wall = time.perf_counter() - t0
        self.statuses["engine"] = stop.status
        return wall

    def mujoco_servo(self) -> float:
        """MuJoCo's C loop with the servo, from the initial state, wall time [s]."""
        mj, m, d = self.mj, self.servo, self.servo_data
        mj.mj_resetData(m, d)
        d.qpos[:] = self.q0
        d.ctrl[:] = self.q0[3:]
        mj.mj_forward(m, d)
        t0 = time.perf_counter()
        mj.mj_step(m, d, self.mj_steps)
        return time.perf_counter() - t0

    def mujoco_gait(self) -> float:
        """MuJoCo's C loop in 10 ms pieces from the gait's states, wall time [s]."""
        mj, m, d, spec = self.mj, self.servo, self.servo_data, self.spec
        set_state, step, ctrl = mj.mj_setState, mj.mj_step, d.ctrl
        t0 = time.perf_counter()
        for state, target in zip(self.gait, self.gait_targets, strict=True):
            set_state(m, d, state, spec)
            ctrl[:] = target
            step(m, d, PIECE)
        return time.perf_counter() - t0

    def servo_contact_share(self) -> float:
        """Share of the servo loop's steps with a contact (stepped once, untimed)."""
        mj, m, d = self.mj, self.servo, self.servo_data
        mj.mj_resetData(m, d)
        d.qpos[:] = self.q0
        d.ctrl[:] = self.q0[3:]
        mj.mj_forward(m, d)
        touching = 0
        for _ in range(self.mj_steps):
            mj.mj_step(m, d)
            touching += d.ncon > 0
        return touching / self.mj_steps

    def gait_piece_contact_share(self) -> float:
        """Share of the gait pieces' steps with a contact (stepped once, untimed)."""
        mj, m, d, spec = self.mj, self.servo, self.servo_data, self.spec
        touching = 0
        for state, target in zip(self.gait, self.gait_targets, strict=True):
            mj.mj_setState(m, d, state, spec)
            d.ctrl[:] = target
            for _ in range(PIECE):
                mj.mj_step(m, d)
                touching += d.ncon > 0
        return touching / (PIECE * len(self.gait))

    def mujoco_python(self) -> float:
        """MuJoCo stepped from Python with the PD in numpy, wall time [s]."""
        mj, m, d = self.mj, self.peer.model, self.peer.data
        self.peer.reset(self.q0)
        qpos, qvel, ctrl = d.qpos, d.qvel, d.ctrl
        ref, kp, kd, step = self.q0[3:].copy(), self.kp, self.kd, mj.mj_step
        t0 = time.perf_counter()
        for _ in range(self.mj_steps):
            ctrl[:] = kp * (ref - qpos[3:]) - kd * qvel[3:]
            step(m, d)
        return time.perf_counter() - t0


def _stance_state(sides: PaperSides) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q, v and the generalised force of a step in the gait's stance (from the engine's log)."""
    sides.engine()
    log = sides.log
    stance = np.flatnonzero(np.any(log["contact_mode"][0] != 0, axis=1))
    k = int(stance[len(stance) // 2])
    q, v = log["q"][0, k].copy(), log["v"][0, k].copy()
    tau = np.concatenate([[1.0, 200.0, 5.0], log["tau"][0, k]])
    return q, v, tau


def aba_timers(sides: PaperSides, n: int) -> dict[str, Any]:
    """Self-timing callables, seconds per call: ``pin.aba`` on the hopper and on no joint,
    and the engine's C++ timer if it has one."""
    q, v, tau = _stance_state(sides)
    model, data = sides.hopper.model, sides.hopper.create_data()
    empty = empty_model()
    nothing = np.zeros(0)
    ns = {
        "pin": pin,
        "model": model,
        "data": data,
        "q": q,
        "v": v,
        "tau": tau,
        "W": pin.Convention.WORLD,
        "model0": empty,
        "data0": empty.createData(),
        "e": nothing,
    }
    hopper_timer = timeit.Timer("pin.aba(model, data, q, v, tau, W)", globals=ns)
    empty_timer = timeit.Timer("pin.aba(model0, data0, e, e, e, W)", globals=ns)
    out: dict[str, Any] = {
        "pin.aba, Python": lambda: hopper_timer.timeit(n) / n,
        "pin.aba on no joint, Python": lambda: empty_timer.timeit(n) / n,
    }
    cpp = getattr(load_engine(), "time_aba", None)
    if cpp is not None:
        description = robot_description(sides.hopper)
        out["aba, C++ (engine timer)"] = lambda: cpp(description, q, v, tau, n) / n
    return out


def measure(settings: Settings, hopper: HopperModel) -> dict[str, Any]:
    """Rows 1 and 2, alternated in the same rounds."""
    rounds = 3 if settings.quick else 9
    sides = PaperSides(hopper, DURATION)
    aba_calls = 20_000 if settings.quick else 100_000
    timers = aba_timers(sides, aba_calls)
    cases = {
        "RunConfig.run": sides.run_config,
        "engine": sides.engine,
        "MuJoCo C loop, servo": sides.mujoco_servo,
        "MuJoCo C loop, gait pieces": sides.mujoco_gait,
        "MuJoCo Python loop, numpy PD": sides.mujoco_python,
        **timers,
    }
    comp = compare_callables(cases, rounds, baseline="MuJoCo C loop, servo")
    # Per-step quantities, round by round: the engine's seconds per step.
    comp.per_call["engine per step"] = [w / sides.n_steps for w in comp.per_call["engine"]]
    out: dict[str, Any] = {
        "duration": DURATION,
        "hopperpin_dt": sides.cfg.sim.dt,
        "mujoco_dt": PEER_DT,
        "rounds": rounds,
        "statuses": dict(sides.statuses),
        "gait_contact_share_at_piece_starts": sides.gait_contact_share,
        "servo_contact_share": sides.servo_contact_share(),
        "gait_pieces_contact_share": sides.gait_piece_contact_share(),
        "wall_s": {k: comp.stats(k) for k in cases if not k.startswith(("pin.", "aba"))},
        "ratios": {},
    }
    for side in ("RunConfig.run", "engine"):
        for peer in (
            "MuJoCo C loop, servo",
            "MuJoCo C loop, gait pieces",
            "MuJoCo Python loop, numpy PD",
        ):
            out["ratios"][f"{side} / {peer}"] = comp.ratio(side, peer)
    headline = out["ratios"]["RunConfig.run / MuJoCo C loop, servo"]
    out["meets_target"] = headline.median <= TARGET
    out["meets_stretch"] = headline.median <= STRETCH
    # Row 2.
    step = comp.stats("engine per step")
    py_aba = comp.stats("pin.aba, Python")
    empty = comp.stats("pin.aba on no joint, Python")
    row2: dict[str, Any] = {
        "engine_s_per_step": step,
        "pin_aba_python_s": py_aba,
        "pin_aba_no_joint_python_s": empty,
        "step_over_python_aba": comp.ratio("engine per step", "pin.aba, Python"),
        "aba_calls_per_round": aba_calls,
    }
    estimated = [
        a - b
        for a, b in zip(
            comp.per_call["pin.aba, Python"],
            comp.per_call["pin.aba on no joint, Python"],
            strict=True,
        )
    ]
    comp.per_call["aba, C++ (estimated)"] = estimated
    row2["cpp_aba_estimated_s"] = comp.stats("aba, C++ (estimated)")
    row2["step_over_cpp_aba_estimated"] = comp.ratio("engine per step", "aba, C++ (estimated)")
    if "aba, C++ (engine timer)" in comp.per_call:
        row2["cpp_aba_measured_s"] = comp.stats("aba, C++ (engine timer)")
        row2["step_over_cpp_aba"] = comp.ratio("engine per step", "aba, C++ (engine timer)")
        basis = "step_over_cpp_aba"
    else:
        basis = "step_over_cpp_aba_estimated"
    row2["target_basis"] = basis
    row2["meets_target"] = row2[basis].median <= STEP_TARGET
    out["step_vs_aba"] = row2
    out["table"] = _tables(out, sides)
    return out


def _tables(out: dict[str, Any], sides: PaperSides) -> str:
    walls = out["wall_s"]
    rows = [
        (
            f"RunConfig.run, dt = {sides.cfg.sim.dt:g} s "
            f"(status {out['statuses'].get('RunConfig.run')})",
            walls["RunConfig.run"].fmt(),
        ),
        (
            f"engine alone, no derived channels (status {out['statuses'].get('engine')})",
            walls["engine"].fmt(),
        ),
        (
            f"MuJoCo C loop, servo, dt = {PEER_DT:g} s "
            f"({out['servo_contact_share']:.0%} of steps in contact)",
            walls["MuJoCo C loop, servo"].fmt(),
        ),
        (
            f"MuJoCo C loop, gait pieces ({out['gait_pieces_contact_share']:.0%} in contact)",
            walls["MuJoCo C loop, gait pieces"].fmt(),
        ),
        ("MuJoCo Python loop, numpy PD", walls["MuJoCo Python loop, numpy PD"].fmt()),
    ]
    t1 = format_table(
        (f"paper scenario, {out['duration']:g} s simulated", "wall [s], median [IQR]"),
        rows,
        title=(
            f"The paper's run against MuJoCo on the same hopper ({out['rounds']} alternated rounds)"
        ),
    )
    ratio_rows = [(k, median_ratio_text(v)) for k, v in out["ratios"].items()]
    headline = out["ratios"]["RunConfig.run / MuJoCo C loop, servo"]
    t2 = format_table(
        ("ratio", "median [IQR]"),
        ratio_rows,
        title=(
            f"target RunConfig.run / MuJoCo C loop <= {TARGET:g}x (stretch {STRETCH:g}x): "
            f"{median_ratio_text(headline)}, "
            + ("met" if out["meets_target"] else "NOT met")
            + (", stretch met" if out["meets_stretch"] else "")
        ),
    )
    r = out["step_vs_aba"]
    rows3 = [
        ("engine, per physics step of the paper's run", us_text(r["engine_s_per_step"]), ""),
        ("pin.aba (WORLD) from Python, hopper", us_text(r["pin_aba_python_s"]), ""),
        (
            "pin.aba (WORLD) from Python, model with no joint",
            us_text(r["pin_aba_no_joint_python_s"]),
            "binding's per-call cost, estimated",
        ),
        ("step / pin.aba from Python", median_ratio_text(r["step_over_python_aba"]), ""),
        (
            "C++ aba, estimated (Python call less the binding's cost)",
            us_text(r["cpp_aba_estimated_s"]),
            "estimate",
        ),
        (
            "step / C++ aba (estimated)",
            median_ratio_text(r["step_over_cpp_aba_estimated"]),
            "estimate",
        ),
    ]
    if "cpp_aba_measured_s" in r:
        rows3.append(("C++ aba, measured by the engine", us_text(r["cpp_aba_measured_s"]), ""))
        rows3.append(("step / C++ aba", median_ratio_text(r["step_over_cpp_aba"]), ""))
    basis = r[r["target_basis"]]
    t3 = format_table(
        ("per call", "us, median [IQR]", "note"),
        rows3,
        title=(
            f"A physics step against Pinocchio's ABA; target <= {STEP_TARGET:g}x the C++ aba: "
            f"{median_ratio_text(basis)}"
            + (" (estimated)" if r["target_basis"].endswith("estimated") else "")
            + (", met" if r["meets_target"] else ", NOT met")
        ),
    )
    return "\n\n".join((t1, t2, t3))


def run(settings: Settings) -> dict[str, Any]:
    """Rows 1 and 2; returns the results and the printed tables."""
    return measure(settings, load_model())
