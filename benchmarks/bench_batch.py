"""Batches of the paper's hopper against ``mujoco.rollout``, and how their cost grows.

1. **256 hoppers with the paper's controller** (``BatchSimulator(hopper,
   [cfg.build_controller(hopper) for ...], cfg.ground, sim=cfg.sim,
   dynamics="parallel")`` on the paper scenario, one thread per core), alternated
   with ``mujoco.rollout`` of 256 trajectories of the same hopper (the peer model of
   :mod:`benchmarks.mujoco_peer`) on 2 threads, per hopper-step (per
   trajectory-step). The rollout takes open-loop controls: the peer's own, the torques
   of every step of the MuJoCo peer hopping the paper's gait from the paper's initial
   state under hopperpin's Python hopping controller, recorded once. Replayed from the
   same state they reproduce the peer's trajectory (checked: its final configuration,
   printed), so both sides hop the paper's gait from the same drop. In the full suite
   the rollout also runs on 1 thread, and, as timed before, with constant torques
   holding the initial pose against gravity (in flight they spin the free joints, and
   the hopper lands late and tumbles).

   * The first 0.4 s, drop, touchdown and stance; hopperpin's side timed as a user
     runs it, ``run(q0s)`` (the log every 10 steps, the hop records and the 256 results
     with their derived channels), and as ``run(q0s, derived=False)``.
   * A longer run (2 s, 0.8 s in the quick suite), hopperpin logging nearly off
     (``log_every`` huge, as in a sweep), against the rollout over as many steps, in
     pieces of 4000 steps that each continue from the last state (the rollout's state
     output for 256 x 4000 steps is 106 MB, written into one preallocated array).

   Target: ``run(q0s)`` over the first 0.4 s at most 1.0x the rollout on 2 threads.

2. **How the cost grows**: per hopper-step against N (1 to 4096 hoppers) and threads
   (1, 2), with :class:`hopperpin.engine.compiled.CompiledBatch` and logging nearly off. The
   hoppers start from states of the paper's gait spread over 2 s of it (hop 5 on),
   so that at every N the batch averages over the gait's phases; each case runs about
   the same number of hopper-steps. All cases alternate in the same rounds, and every
   ratio is to N = 1 on 1 thread.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from hopperpin import load_model
from hopperpin.engine.batch import BatchSimulator
from hopperpin.engine.compiled import CompiledBatch
from hopperpin.engine.recording import HopperState, allocate_log
from hopperpin.robot.model import HopperModel

from .common import (
    Settings,
    Stats,
    compare_callables,
    format_table,
    median_ratio_text,
    paper_config,
    us_text,
)
from .mujoco_peer import MujocoPeer, import_mujoco

DT = 1.0e-4
N_HOPPERS = 256
FIRST = 0.4
#: Steps per rollout call (its state output is N x PIECE x 13 doubles).
PIECE = 4000
SIZES = (1, 4, 16, 64, 256, 1024, 4096)
THREADS = (1, 2)
#: The side every ratio of part 1 is taken against.
BASELINE = "mujoco.rollout, the peer's gait, 2 threads"
#: Logging nearly off: sample 0 and the final state only.
NO_LOG = 10**9


def peer_gait(hopper: HopperModel, duration: float) -> dict[str, Any]:
    """The MuJoCo peer hopping the paper's gait under hopperpin's Python controller: its
    initial state, the torques of every step, its contact share and its final state."""
    mujoco = import_mujoco()
    cfg = paper_config(duration)
    peer = MujocoPeer(hopper, cfg.ground, DT)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    q0 = np.array(cfg.initial.q)
    peer.reset(q0)
    initial = np.empty(mujoco.mj_stateSize(peer.model, spec))
    mujoco.mj_getState(peer.model, peer.data, initial, spec)
    controls: list[np.ndarray] = []
    touching: list[bool] = []

    def grab(p: MujocoPeer) -> None:
        controls.append(p.data.ctrl.copy())
        touching.append(p.data.ncon > 0)

    peer.run(cfg.build_controller(hopper), q0, duration=duration, log_every=1, on_sample=grab)
    return {
        "initial": initial,
        "controls": np.array(controls),
        "contact_share": float(np.mean(touching)),
        "final_qpos": peer.data.qpos.copy(),
        "x_travelled": float(peer.data.qpos[0] - q0[0]),
    }


class Rollout:
    """Self-timing ``mujoco.rollout`` of n identical open-loop trajectories.

    Args:
        hopper: The robot (the peer model is built from it).
        n: Trajectories.
        initial: The initial full physics state.
        controls: The torques of every step, shape (steps, 3), or one row for all.
        steps: Steps per trajectory.
        nthread: Rollout threads.
    """

    def __init__(
        self,
        hopper: HopperModel,
        n: int,
        initial: np.ndarray,
        controls: np.ndarray,
        steps: int,
        nthread: int,
    ) -> None:
        mujoco = import_mujoco()
        from mujoco import rollout

        self.model = MujocoPeer(hopper, paper_config(FIRST).ground, DT).model
        self.initial = np.tile(initial, (n, 1))
        piece = min(PIECE, steps)
        if steps % piece:
            raise ValueError(f"{steps} steps are not whole pieces of {piece}")
        controls = np.broadcast_to(controls, (steps, 3))
        # Each piece's controls tiled to every trajectory beforehand (none in the timing).
        self.controls = [
            np.ascontiguousarray(np.broadcast_to(controls[k : k + piece], (n, piece, 3)))
            for k in range(0, steps, piece)
        ]
        self.out = np.empty((n, piece, initial.size))
        self.datas = [mujoco.MjData(self.model) for _ in range(nthread)]
        self.roller = rollout.Rollout(nthread=nthread)
        self.roller.rollout(self.model, self.datas, self.initial[:2], self.controls[0][:2, :10])
        self.hopper_steps = n * steps

    def __call__(self) -> float:
        """Seconds per trajectory-step."""
        start = self.initial
        t0 = time.perf_counter()
        for control in self.controls:
            self.roller.rollout(self.model, self.datas, start, control, state=self.out)
            start = self.out[:, -1].copy()
        wall = time.perf_counter() - t0
        if not np.all(np.isfinite(self.out)):
            raise RuntimeError("mujoco.rollout went non-finite")
        return wall / self.hopper_steps

    def final_qpos(self) -> np.ndarray:
        """The first trajectory's last configuration (after a call)."""
        return self.out[0, -1, 1:7].copy()  # full physics state: time, qpos, qvel

    def close(self) -> None:
        """Stop its threads."""
        self.roller.close()


class Batch:
    """Self-timing ``BatchSimulator.run`` of 256 paper controllers: seconds per hopper-step."""

    def __init__(self, hopper: HopperModel, duration: float, **overrides: Any) -> None:
        cfg = paper_config(duration, **overrides)
        controllers = [cfg.build_controller(hopper) for _ in range(N_HOPPERS)]
        self.batch = BatchSimulator(
            hopper, controllers, cfg.ground, sim=cfg.sim, dynamics="parallel"
        )
        self.q0s = np.tile(np.array(cfg.initial.q), (N_HOPPERS, 1))
        self.hopper_steps = N_HOPPERS * cfg.sim.n_steps
        self.statuses: set[str] = set()
        self.hops: set[int] = set()

    def timer(self, derived: bool) -> Any:
        """The run with or without the derived channels."""

        def go() -> float:
            t0 = time.perf_counter()
            results = self.batch.run(self.q0s, derived=derived)
            wall = time.perf_counter() - t0
            self.statuses.update(r.status for r in results)
            self.hops.update(len(r.hops) for r in results)
            return wall / self.hopper_steps

        return go


def _against(
    settings: Settings, hopper: HopperModel, name: str, duration: float, rounds: int
) -> tuple[dict[str, Any], str]:
    overrides = {} if name == "first" else {"sim.log_every": NO_LOG}
    side = Batch(hopper, duration, **overrides)
    steps = round(duration / DT)
    cases: dict[str, Any] = {}
    if name == "first":
        cases["BatchSimulator.run"] = side.timer(True)
    cases["BatchSimulator.run, derived=False"] = side.timer(False)
    gait = peer_gait(hopper, duration)
    context = name == "first" and not settings.quick
    rollouts = {BASELINE: Rollout(hopper, N_HOPPERS, gait["initial"], gait["controls"], steps, 2)}
    if context:
        rollouts["mujoco.rollout, the peer's gait, 1 thread"] = Rollout(
            hopper, N_HOPPERS, gait["initial"], gait["controls"], steps, 1
        )
        # The rollout as timed before: constant torques holding the joints against gravity
        # at the start; in flight they spin the free joints, and the hopper lands late.
        holding = _holding_torques(hopper)
        rollouts["mujoco.rollout, holding torques, 2 threads"] = Rollout(
            hopper, N_HOPPERS, gait["initial"], holding, steps, 2
        )
    cases.update(rollouts)
    try:
        comp = compare_callables(cases, rounds, baseline=BASELINE)
        replay_error = float(np.abs(rollouts[BASELINE].final_qpos() - gait["final_qpos"]).max())
    finally:
        for r in rollouts.values():
            r.close()
    entry = {
        "duration": duration,
        "steps": steps,
        "rounds": rounds,
        "threads": side.batch.num_threads,
        "log_every": side.batch.params.log_every,
        "statuses": sorted(side.statuses),
        "hops": sorted(side.hops),
        "peer_contact_share": gait["contact_share"],
        "peer_x_travelled_m": gait["x_travelled"],
        "replay_final_qpos_difference": replay_error,
        "s_per_hopper_step": {k: comp.stats(k) for k in cases},
        "ratio_to_rollout_2": {k: comp.ratio(k) for k in cases},
    }
    table = format_table(
        ("side", "us per hopper-step, median [IQR]", f"/ {BASELINE}"),
        [
            (k, us_text(entry["s_per_hopper_step"][k]), median_ratio_text(v))
            for k, v in entry["ratio_to_rollout_2"].items()
        ],
        title=(
            f"{N_HOPPERS} hoppers, paper controller, {duration:g} s at dt = {DT:g} s "
            f"({', '.join(map(str, entry['hops']))} complete hops each; hopperpin on "
            f"{entry['threads']} threads, log every {entry['log_every']} steps; {rounds} "
            f"alternated rounds; statuses {', '.join(entry['statuses'])}); the rollout replays "
            f"the MuJoCo peer's gait (contact in {gait['contact_share']:.0%} of its steps, "
            f"{gait['x_travelled']:.2f} m travelled; its final configuration reproduced to "
            f"{replay_error:.1e})"
        ),
    )
    return entry, table


def _holding_torques(hopper: HopperModel) -> np.ndarray:
    """The joint torques that hold the paper's initial pose against gravity (its bias forces)."""
    mujoco = import_mujoco()
    cfg = paper_config(FIRST)
    peer = MujocoPeer(hopper, cfg.ground, DT)
    peer.reset(np.array(cfg.initial.q))
    mujoco.mj_forward(peer.model, peer.data)
    return peer.data.qfrc_bias[3:].copy()


def against_rollout(settings: Settings, hopper: HopperModel) -> dict[str, Any]:
    """Part 1: 256 hoppers against ``mujoco.rollout``, the first 0.4 s and a longer run."""
    out: dict[str, Any] = {"n": N_HOPPERS, "dt": DT, "runs": {}}
    plans = (
        ("first", FIRST, 2 if settings.quick else 5),
        ("longer", 0.8 if settings.quick else 2.0, 2 if settings.quick else 3),
    )
    tables = []
    for name, duration, rounds in plans:
        out["runs"][name], table = _against(settings, hopper, name, duration, rounds)
        tables.append(table)
    first = out["runs"]["first"]["ratio_to_rollout_2"]["BatchSimulator.run"]
    out["meets_target"] = first.median <= 1.0
    tables.append(
        f"target: BatchSimulator.run at most 1.0x {BASELINE} over the first {FIRST:g} s: "
        f"{median_ratio_text(first)}, " + ("met" if out["meets_target"] else "NOT met")
    )
    out["table"] = "\n\n".join(tables)
    return out


def gait_pool(hopper: HopperModel, count: int) -> list[HopperState]:
    """``count`` states of one hopper's paper gait, evenly over 2 s from t = 2 s."""
    cfg = paper_config(100.0, **{"sim.log_every": NO_LOG})
    batch = CompiledBatch(hopper, cfg.sim)
    batch.add(cfg.build_controller(hopper), cfg.ground)
    batch.reset(0, np.array(cfg.initial.q), np.array(cfg.initial.v))
    batch.advance(round(2.0 / DT))
    spacing = round(2.0 / DT / count)
    pool = []
    for _ in range(count):
        batch.advance(spacing)
        s = batch.snapshot(0)
        pool.append(
            HopperState(
                t=s["t"],
                q=tuple(s["q"]),
                v=tuple(s["v"]),
                a=tuple(s["a"]),
                ground=tuple(s["ground"]),
                controller=batch.memory(0),
            )
        )
    return pool


class Scaled:
    """N hoppers of the paper's controller in the compiled engine, started on the gait."""

    def __init__(self, hopper: HopperModel, n: int, steps: int, pool: list[HopperState]):
        cfg = paper_config(100.0, **{"sim.log_every": NO_LOG})
        self.batch = CompiledBatch(hopper, cfg.sim)
        for _ in range(n):
            self.batch.add(cfg.build_controller(hopper), cfg.ground)
        self.log = allocate_log(cfg.sim, n)
        self.starts = [pool[i * len(pool) // n] for i in range(n)]
        self.n, self.steps = n, steps
        self.stopped_early = 0

    def timer(self, threads: int) -> Any:
        """A self-timing run on ``threads`` threads: seconds per hopper-step."""

        def go() -> float:
            for i, state in enumerate(self.starts):
                self.batch.set_state(i, state)
            t0 = time.perf_counter()
            outcomes = self.batch.run(self.log, num_threads=threads, steps=self.steps)
            wall = time.perf_counter() - t0
            taken = sum(stop.step for stop, _, _ in outcomes)
            self.stopped_early += sum(stop.step < self.steps for stop, _, _ in outcomes)
            return wall / taken

        return go


def scaling(settings: Settings, hopper: HopperModel) -> dict[str, Any]:
    """Part 2: per hopper-step against N and threads."""
    budget = 2**16 if settings.quick else 2**18
    rounds = 3 if settings.quick else 5
    pool = gait_pool(hopper, 256)
    cases: dict[str, Any] = {}
    built: dict[int, Scaled] = {}
    for n in SIZES:
        built[n] = Scaled(hopper, n, max(16, budget // n), pool)
        for threads in THREADS:
            cases[f"N={n}, {threads} thread{'s' if threads > 1 else ''}"] = built[n].timer(threads)
    baseline = "N=1, 1 thread"
    comp = compare_callables(cases, rounds, baseline=baseline)
    out: dict[str, Any] = {
        "hopper_steps_per_case": budget,
        "rounds": rounds,
        "steps_per_hopper": {str(n): s.steps for n, s in built.items()},
        "stopped_early": {str(n): s.stopped_early for n, s in built.items()},
        "s_per_hopper_step": {},
        "ratio_to_n1_t1": {},
        "two_over_one_thread": {},
    }
    rows = []
    for n in SIZES:
        per: dict[str, Stats] = {}
        for threads in THREADS:
            key = f"N={n}, {threads} thread{'s' if threads > 1 else ''}"
            per[str(threads)] = comp.stats(key)
            out["ratio_to_n1_t1"][key] = comp.ratio(key)
        two = comp.ratio(f"N={n}, 2 threads", f"N={n}, 1 thread")
        out["s_per_hopper_step"][str(n)] = per
        out["two_over_one_thread"][str(n)] = two
        rows.append(
            (
                n,
                built[n].steps,
                us_text(per["1"]),
                median_ratio_text(out["ratio_to_n1_t1"][f"N={n}, 1 thread"]),
                us_text(per["2"]),
                median_ratio_text(out["ratio_to_n1_t1"][f"N={n}, 2 threads"]),
                median_ratio_text(two),
            )
        )
    early = sum(out["stopped_early"].values())
    out["table"] = format_table(
        (
            "N",
            "steps each",
            "1 thread [us/hopper-step]",
            "/ N=1, 1 thread",
            "2 threads [us/hopper-step]",
            "/ N=1, 1 thread",
            "2 threads / 1",
        ),
        rows,
        title=(
            f"Cost per hopper-step against N and threads (paper controller, started on "
            f"the gait, logging nearly off; about {budget} hopper-steps per case, "
            f"{rounds} alternated rounds; hoppers that stopped early: {early})"
        ),
    )
    return out


def run(settings: Settings) -> dict[str, Any]:
    """Both parts; returns the results and the printed tables."""
    hopper = load_model()
    parts = {
        "against_rollout": against_rollout(settings, hopper),
        "scaling": scaling(settings, hopper),
    }
    parts["table"] = "\n\n".join(p["table"] for p in parts.values())
    return parts
