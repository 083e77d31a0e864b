"""The simulator: cost per step, work-precision, a profile of the step, and alternatives.

1. Cost per physics step and simulated seconds per wall second for the paper
   scenario at the default step (:func:`step_cost`).
2. A work-precision table over dt: the hip trajectory's error against a
   converged reference at a small dt, for each integrator hopperpin has
   (:func:`work_precision`).
3. Where the time of :meth:`hopperpin.sim.Simulator.step` goes: a cProfile of
   a run and the cost of each part of the step alone (:func:`profile_step`).
4. What the alternatives cost, each timed against what the step does now in
   the same rounds (:func:`alternatives`): contact kinematics from the base
   coordinates in plain floats instead of Pinocchio frame Jacobians, numpy
   small-array updates, ``pin.aba`` against CRBA and a Cholesky solve, and a
   linearised backward-Euler (implicit) treatment of the contact springs and
   dampers and of the joint PD damping. :class:`PrototypeStepper` puts them
   together into a whole step, checked against the simulator's trajectory,
   to measure the whole-step gain and how far the implicit step lets dt grow.

The paper scenario's fall detection is switched off here (a benchmark times
the same work whatever the gait does); its status is reported as found.
"""

from __future__ import annotations

import cProfile
import io
import math
import pstats
import time
from dataclasses import replace
from typing import Any

import numpy as np
import pinocchio as pin

from hopperpin.contact import GroundContact
from hopperpin.control.base import Phase
from hopperpin.model import HopperModel
from hopperpin.params import INTEGRATORS
from hopperpin.scenarios import RunConfig, get_scenario
from hopperpin.sim import Simulator

from .common import (
    Settings,
    Stats,
    compare_callables,
    compare_statements,
    format_table,
    median_ratio_text,
    us,
)

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

#: The hip error a step must stay within to count as accurate [m].
ACCURACY = 1.0e-3


def paper_config(duration: float, dt: float | None = None, **sim_changes: Any) -> RunConfig:
    """The paper scenario for ``duration`` s, fall detection off, optionally at another dt."""
    cfg = get_scenario("paper")
    changes: dict[str, Any] = {
        "duration": duration,
        "fall_hip_height": -1.0e9,
        "fall_body_tilt": 1.0e9,
    }
    if dt is not None:
        changes["dt"] = dt
    changes.update(sim_changes)
    return cfg.with_changes(sim=replace(cfg.sim, **changes))


def make_simulator(cfg: RunConfig, hopper: HopperModel) -> Simulator:
    """A Simulator for a RunConfig, reset to its initial state."""
    sim = Simulator(hopper, cfg.build_controller(hopper), cfg.ground, cfg.sim)
    sim.reset(np.array(cfg.initial.q), np.array(cfg.initial.v))
    return sim


# ---------------------------------------------------------------------------- 1. cost per step
def step_cost(settings: Settings, hopper: HopperModel) -> dict[str, Any]:
    """Microseconds per step and simulated seconds per wall second, paper scenario."""
    duration = 0.5 if settings.quick else 3.0
    rounds = 2 if settings.quick else 3
    cfg = paper_config(duration)
    status = (
        get_scenario("paper")
        .with_changes(sim=replace(get_scenario("paper").sim, duration=duration))
        .run(hopper)
    )
    loop_us, total_rate, loop_rate = [], [], []
    for _ in range(rounds):
        t0 = time.perf_counter()
        res = cfg.run(hopper)
        total = time.perf_counter() - t0
        steps = res.meta["steps"]
        loop_us.append(res.meta["wall_time"] / steps * 1e6)
        loop_rate.append(duration / res.meta["wall_time"])
        total_rate.append(duration / total)
    # step() alone, over the trajectory, in chunks (phases differ in cost).
    sim = make_simulator(cfg, hopper)
    chunk = 500
    chunks = []
    for _ in range(round(duration / cfg.sim.dt) // chunk):
        t0 = time.perf_counter()
        for _ in range(chunk):
            sim.step()
        chunks.append((time.perf_counter() - t0) / chunk * 1e6)

    # The flight feedforward (ControllerParams.flight_feedforward), on against off.
    def loop_seconds_per_step(feedforward: bool) -> float:
        c = cfg.with_changes(controller=replace(cfg.controller, flight_feedforward=feedforward))
        res = c.run(hopper)
        return res.meta["wall_time"] / res.meta["steps"]

    feedforward = compare_callables(
        {"on": lambda: loop_seconds_per_step(True), "off": lambda: loop_seconds_per_step(False)},
        rounds,
        baseline="off",
    )
    out = {
        "dt": cfg.sim.dt,
        "duration": duration,
        "flight_feedforward_on_over_off": feedforward.ratio("on"),
        "run_loop_us_per_step": Stats.of(loop_us),
        "run_sim_seconds_per_wall_second": Stats.of(total_rate),
        "run_loop_sim_seconds_per_wall_second": Stats.of(loop_rate),
        "step_only_us_per_step_over_chunks": Stats.of(chunks),
        "step_only_mean_us": float(np.mean(chunks)),
        "paper_status_with_fall_detection": f"{status.status}: {status.message}",
    }
    rows = [
        ("run(): loop us/step", Stats.of(loop_us).fmt()),
        ("run(): simulated s per wall s (incl. derived channels)", Stats.of(total_rate).fmt()),
        ("step() alone: us/step over 500-step chunks", Stats.of(chunks).fmt()),
        ("step() alone: mean us/step", f"{np.mean(chunks):.3g}"),
        ("run() loop with the flight feedforward / without", feedforward.ratio("on").fmt()),
    ]
    shipped = out["paper_status_with_fall_detection"]
    out["table"] = format_table(
        (f"paper scenario, dt = {cfg.sim.dt:g} s, {duration:g} s simulated", "median [IQR]"),
        rows,
        title=f"Simulator cost per step (the paper scenario as shipped: {shipped})",
    )
    return out


# ---------------------------------------------------------------------------- 2. work-precision
def _hip_run(cfg: RunConfig, hopper: HopperModel) -> tuple[np.ndarray, float, str]:
    t0 = time.perf_counter()
    res = cfg.run(hopper)
    return res.arrays["hip"], time.perf_counter() - t0, res.status


def work_precision(settings: Settings, hopper: HopperModel) -> dict[str, Any]:
    """Hip error against a converged reference, over dt, for each integrator.

    Every run logs one sample per millisecond (all the dt divide 1 ms), so the
    samples are at the same times. The error is the largest Euclidean distance
    of the hip from the reference's over the run. For a first-order method the
    error against the true solution is about ``err * dt / (dt - dt_ref)``; the
    ``corrected`` column applies that.
    """
    if settings.quick:
        duration, dts, dt_ref = 1.0, (2.0e-4, 1.0e-4, 5.0e-5), 2.5e-5
    else:
        duration = 10.0
        dts = (5.0e-4, 2.5e-4, 1.0e-4, 5.0e-5, 2.5e-5)
        dt_ref = 1.25e-5
    out: dict[str, Any] = {"duration": duration, "reference_dt": dt_ref, "integrators": {}}
    lines = []
    for integrator in INTEGRATORS:

        def cfg_at(dt: float, integrator: str = integrator) -> RunConfig:
            return paper_config(duration, dt, log_every=round(1.0e-3 / dt), integrator=integrator)

        ref, ref_wall, ref_status = _hip_run(cfg_at(dt_ref), hopper)
        rows, entries = [], []
        prev = None
        for dt in dts:
            hip, wall, status = _hip_run(cfg_at(dt), hopper)
            n = min(len(hip), len(ref))
            err = np.linalg.norm(hip[:n] - ref[:n], axis=1)
            e_max = float(err.max()) if np.all(np.isfinite(err)) else math.inf
            corrected = e_max * dt / (dt - dt_ref)
            order = (
                math.log(prev[1] / e_max) / math.log(prev[0] / dt)
                if prev and 0 < e_max < math.inf and prev[1] < math.inf
                else math.nan
            )
            prev = (dt, e_max)
            entry = {
                "dt": dt,
                "steps": round(duration / dt),
                "wall_s": wall,
                "status": status,
                "max_hip_error_m": e_max,
                "corrected_max_hip_error_m": corrected,
                "rms_hip_error_m": float(np.sqrt(np.mean(err**2))),
                "final_hip_error_m": float(err[-1]),
                "observed_order": order,
                "sim_seconds_per_wall_second": duration / wall,
            }
            entries.append(entry)
            rows.append(
                (
                    f"{dt:g}",
                    entry["steps"],
                    f"{wall:.2f}",
                    f"{duration / wall:.2f}",
                    f"{e_max * 1e3:.3g}",
                    f"{corrected * 1e3:.3g}",
                    f"{entry['rms_hip_error_m'] * 1e3:.3g}",
                    "" if math.isnan(order) else f"{order:.2f}",
                    status,
                )
            )
        accurate = [e["dt"] for e in entries if e["corrected_max_hip_error_m"] <= ACCURACY]
        out["integrators"][integrator] = {
            "runs": entries,
            "reference_wall_s": ref_wall,
            "reference_status": ref_status,
            "largest_dt_within_1mm": max(accurate) if accurate else None,
        }
        lines.append(
            format_table(
                (
                    "dt [s]",
                    "steps",
                    "wall [s]",
                    "sim s/wall s",
                    "max hip err [mm]",
                    "corrected [mm]",
                    "rms [mm]",
                    "order",
                    "status",
                ),
                rows,
                title=(
                    f"Work-precision, {integrator}, paper scenario {duration:g} s, reference "
                    f"dt = {dt_ref:g} s ({ref_wall:.1f} s wall); largest dt within 1 mm: "
                    f"{max(accurate) if accurate else 'none of these'}"
                ),
            )
        )
    out["table"] = "\n\n".join(lines)
    return out


# ---------------------------------------------------------------------------- 3. profile
_STATE_CACHE: dict[int, dict[str, tuple[np.ndarray, np.ndarray]]] = {}


def _states(hopper: HopperModel) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """A flight state and a state with both heel and toe pressing, from the paper gait."""
    if id(hopper) in _STATE_CACHE:
        return _STATE_CACHE[id(hopper)]
    res = paper_config(1.2, log_every=1).run(hopper)
    modes = res.arrays["contact_mode"]
    stance = np.flatnonzero((modes[:, 0] != 0) & (modes[:, 1] != 0))
    flight = np.flatnonzero((modes[:, 0] == 0) & (modes[:, 1] == 0))
    k_s = int(stance[len(stance) // 2])
    k_f = int(flight[len(flight) // 2])
    q, v = res.arrays["q"], res.arrays["v"]
    out = {"stance": (q[k_s].copy(), v[k_s].copy()), "flight": (q[k_f].copy(), v[k_f].copy())}
    _STATE_CACHE[id(hopper)] = out
    return out


def _cprofile(hopper: HopperModel, duration: float, top: int = 14) -> tuple[str, list[dict]]:
    cfg = paper_config(duration)
    prof = cProfile.Profile()
    prof.enable()
    cfg.run(hopper)
    prof.disable()
    stream = io.StringIO()
    stats = pstats.Stats(prof, stream=stream)
    stats.sort_stats("tottime").print_stats(top)
    rows = []
    n_steps = round(duration / cfg.sim.dt)
    for (filename, line, func), (_cc, nc, tt, ct, _callers) in sorted(
        stats.stats.items(), key=lambda kv: -kv[1][2]
    )[:top]:
        rows.append(
            {
                "function": f"{filename.split('/')[-1]}:{line}({func})",
                "calls": nc,
                "tottime_us_per_step": tt / n_steps * 1e6,
                "cumtime_us_per_step": ct / n_steps * 1e6,
            }
        )
    text = format_table(
        ("function", "calls", "own us/step", "cumulative us/step"),
        [
            (
                r["function"],
                r["calls"],
                f"{r['tottime_us_per_step']:.2f}",
                f"{r['cumtime_us_per_step']:.2f}",
            )
            for r in rows
        ],
        title=(
            f"cProfile of Simulator.run, paper scenario {duration:g} s (times include the "
            "profiler's overhead; Pinocchio's calls are counted in their caller's own time)"
        ),
    )
    return text, rows


def profile_step(settings: Settings, hopper: HopperModel) -> dict[str, Any]:
    """Where a step's time goes: a cProfile of a run and the cost of each part alone."""
    text, rows = _cprofile(hopper, 0.5 if settings.quick else 1.0)
    states = _states(hopper)
    cfg = paper_config(1.0)
    sim = make_simulator(cfg, hopper)
    ns: dict[str, Any] = {
        "pin": pin,
        "np": np,
        "model": hopper.model,
        "data": sim.data,
        "contact": sim.contact,
        "LWA": _LWA,
        "hopper": hopper,
        "heel": hopper.heel_frame,
        "toe": hopper.toe_frame,
        "dt": cfg.sim.dt,
    }
    parts: dict[str, Any] = {}
    for label in ("stance", "flight"):
        q, v = states[label]
        ctrl = cfg.build_controller(hopper)
        ctrl.reset(0.0, q, v)
        if label == "stance":
            ctrl.phase = Phase.COMPRESSION
        ns.update(
            {
                "q": q.copy(),
                "v": v.copy(),
                "ctrl": ctrl,
                "tau": ctrl.compute(0.0, q, v),
                "Q": np.zeros(6),
                "a": np.zeros(6),
                "sensor": ctrl.sensor,
                "QE": q.copy(),
                "VE": v.copy(),
            }
        )
        ns["QQ"] = ns["Q"]
        pin.computeJointJacobians(hopper.model, sim.data, q)
        pin.updateFramePlacement(hopper.model, sim.data, hopper.heel_frame)
        J = pin.getFrameJacobian(hopper.model, sim.data, hopper.heel_frame, _LWA)
        ns.update(
            {"Jx": J[0], "Jz": J[2], "zH": float(sim.data.oMf[hopper.heel_frame].translation[2])}
        )
        ns["xdH"], ns["zdH"] = float(J[0] @ v), float(J[2] @ v)
        cases = {
            "controller.compute (HoppingController)": "ctrl.compute(0.0, q, v)",
            "  of which LegSensor.update": "sensor.update(q, v)",
            "computeJointJacobians": "pin.computeJointJacobians(model, data, q)",
            "contact kinematics, per point (frame update, Jacobian, z, 2 dots)": (
                "pin.updateFramePlacement(model, data, heel); "
                "J = pin.getFrameJacobian(model, data, heel, LWA); Jx, Jz = J[0], J[2]; "
                "z = data.oMf[heel].translation[2]; float(Jx @ v); float(Jz @ v)"
            ),
            "ground law GroundContact.evaluate, per point": (
                "contact.evaluate(zH, xdH, zdH, 0.0, 0.0)"
            ),
            "Q += f_x Jx + f_z Jz, per point": "Q += 3.0 * Jx + 200.0 * Jz",
            "pin.aba": "pin.aba(model, data, q, v, Q)",
            "v += dt a; q += dt v": "ve += dt * a; qe += dt * ve",
            "work bookkeeping (2 dots tau @ v[3:])": "float(tau @ v[3:]); float(tau @ v[3:])",
        }
        comp = compare_statements(
            cases, ns, settings, baseline="pin.aba", setup="qe = QE; ve = VE; Q = QQ"
        )
        parts[label] = {name: comp.stats(name) for name in cases}
    step_rows = [
        (name, us(parts["stance"][name].median), us(parts["flight"][name].median))
        for name in parts["stance"]
    ]
    parts_table = format_table(
        ("part of Simulator.step (timed alone)", "stance [us]", "flight [us]"),
        step_rows,
        title=(
            "Cost of each part of a step, median over alternated rounds (per point: the "
            "step does it for the heel and the toe)"
        ),
    )
    return {"cprofile": rows, "parts": parts, "table": text + "\n\n" + parts_table}


# ---------------------------------------------------------------------------- 4. alternatives
class FloatContactKinematics:
    """Heel and toe kinematics from the base coordinates, in plain floats.

    H1 and H2 are fixed on the foot, which only the base joints (x, z, beta)
    move, so with (d_i, s_i) their coordinates in the foot frame (eq. (6)):
    ``x_H = x + d c + s s_b``, ``z_H = z - d s_b + s c``, and the Jacobian rows
    are ``[1, 0, -d s_b + s c, 0, 0, 0]`` and ``[0, 1, -d c - s s_b, 0, 0, 0]``,
    so that ``Q = J^T f`` is eq. (18). Valid only for that structure, which
    :meth:`check` verifies against the model.
    """

    def __init__(self, hopper: HopperModel) -> None:
        self.points = [tuple(p) for p in hopper.contact_points_in_foot().tolist()]
        self.check(hopper)

    def check(self, hopper: HopperModel) -> None:
        """Raise if the contact frames are not on the pitch joint with unrotated base joints."""
        model = hopper.model
        for fid in hopper.contact_frames:
            frame = model.frames[fid]
            if frame.parentJoint != hopper.foot_joint or abs(frame.placement.translation[1]) > 0:
                raise ValueError("contact frames are not on the foot's pitch joint")
        for jid in range(1, hopper.foot_joint + 1):
            if not np.allclose(model.jointPlacements[jid].rotation, np.eye(3)):
                raise ValueError("a base joint placement is rotated")

    def evaluate(self, q: Any, v: Any) -> list[tuple[float, float, float, float, float]]:
        """Per point: (z_H, xdot_H, zdot_H, dx_H/dbeta, dz_H/dbeta)."""
        z, beta, xd, zd, bd = q[1], q[2], v[0], v[1], v[2]
        c, s = math.cos(beta), math.sin(beta)
        out = []
        for d_i, s_i in self.points:
            jx = -d_i * s + s_i * c
            jz = -d_i * c - s_i * s
            out.append((z - d_i * s + s_i * c, xd + bd * jx, zd + bd * jz, jx, jz))
        return out


class FloatLegSensor:
    """The hopping controller's leg measurements (``LegSensor.update``) in plain floats.

    All rotations are about y, so with psi_1 = beta + theta1 and psi_2 = psi_1
    + theta2 the ankle-to-hip vector is ``R(psi_1) p_knee + R(psi_2) p_hip``
    (``p`` the joint placements read from the model, ``R(psi) (p_x, p_z) =
    (p_x c + p_z s, -p_x s + p_z c)``, eq. (9)); its derivatives in psi give
    the hip velocity and the 2 x 2 Jacobian of eq. (23). The soles' heights
    come from :class:`FloatContactKinematics`, the centre of mass velocity
    from ``pin.centerOfMass`` as in ``LegSensor``.
    """

    def __init__(self, hopper: HopperModel) -> None:
        model = hopper.model
        self.hopper = hopper
        self.data = hopper.create_data()
        ankle, knee, hip = (int(model.getJointId(n)) for n in ("ankle", "knee", "hip"))
        for jid in (ankle, knee, hip):
            if not np.allclose(model.jointPlacements[jid].rotation, np.eye(3)):
                raise ValueError("a leg joint placement is rotated")
        if np.any(model.jointPlacements[ankle].translation != 0.0):
            raise ValueError("the ankle is not at the foot frame's origin")
        self.p_knee = tuple(model.jointPlacements[knee].translation[::2].tolist())
        self.p_hip = tuple(model.jointPlacements[hip].translation[::2].tolist())
        self.kin = FloatContactKinematics(hopper)
        self.leg = np.zeros(2)
        self.hip_velocity = np.zeros(2)
        self.jacobian = np.zeros((2, 2))
        self.sole_heights = (0.0, 0.0)
        self.com_velocity_x = 0.0

    def update(self, q: np.ndarray, v: np.ndarray) -> None:
        """Recompute the leg quantities at state (q, v)."""
        ql, vl = q.tolist(), v.tolist()
        psi1 = ql[2] + ql[3]
        psi2 = psi1 + ql[4]
        w1 = vl[2] + vl[3]
        w2 = w1 + vl[4]
        (ax, az), (bx, bz) = self.p_knee, self.p_hip
        c1, s1, c2, s2 = math.cos(psi1), math.sin(psi1), math.cos(psi2), math.sin(psi2)
        # R(psi) p and its derivative in psi, for the shank and the thigh.
        kx, kz = ax * c1 + az * s1, -ax * s1 + az * c1
        hx, hz = bx * c2 + bz * s2, -bx * s2 + bz * c2
        dkx, dkz = -ax * s1 + az * c1, -ax * c1 - az * s1
        dhx, dhz = -bx * s2 + bz * c2, -bx * c2 - bz * s2
        self.leg[0] = kx + hx
        self.leg[1] = kz + hz
        self.hip_velocity[0] = vl[0] + dkx * w1 + dhx * w2
        self.hip_velocity[1] = vl[1] + dkz * w1 + dhz * w2
        J = self.jacobian
        J[0, 0] = dkx + dhx
        J[0, 1] = dhx
        J[1, 0] = dkz + dhz
        J[1, 1] = dhz
        (z1, *_), (z2, *_) = self.kin.evaluate(ql, vl)
        self.sole_heights = (z1, z2)
        pin.centerOfMass(self.hopper.model, self.data, q, v)
        self.com_velocity_x = float(self.data.vcom[0][0])


class PrototypeStepper:
    """A stepping loop with the proposed changes, to measure what they would buy.

    Same physics as :class:`hopperpin.sim.Simulator` (same ground law object,
    same controller, ABA, semi-implicit Euler), with the contact kinematics of
    :class:`FloatContactKinematics` and the per-step bookkeeping (impulse,
    work) in floats. With ``implicit=True`` the step is a linearised backward
    Euler step in the stiff terms instead:

    .. math:: (M + dt\\,D + dt^2 K)\\,\\Delta v = dt\\,(\\tau + J^T f - h - dt\\,K v),

    with D and K the generalized damping and stiffness of the pressing contact
    points (normal K_n, D_n; tangential sticking K_t dt + D_t; slipping mu times
    the normal row) and of the joint PD damping of the hopping controller's
    current phase (flight: K_d on each joint; stance: the hip's K_d).

    The controller (``controller``, or the RunConfig's) is called every
    ``cfg.sim.control_decimation`` steps, its torques held in between.
    Logged: the hip (x, z) every ``log_every`` steps.
    """

    def __init__(
        self, cfg: RunConfig, hopper: HopperModel, *, implicit: bool = False, controller: Any = None
    ) -> None:
        self.cfg = cfg
        self.hopper = hopper
        self.implicit = implicit
        self.controller = controller if controller is not None else cfg.build_controller(hopper)
        self.contact = GroundContact(cfg.ground, cfg.sim.dt)
        self.kin = FloatContactKinematics(hopper)
        self.data = hopper.create_data()
        self.q = np.array(cfg.initial.q, dtype=float)
        self.v = np.array(cfg.initial.v, dtype=float)

    def run(self, n_steps: int, log_every: int) -> np.ndarray:
        """Step ``n_steps`` times from the initial state; return the hip samples (n, 2)."""
        model, data, hopper = self.hopper.model, self.data, self.hopper
        dt = self.cfg.sim.dt
        gp = self.cfg.ground
        K_n, D_n = gp.normal_stiffness, gp.normal_damping
        K_t, D_t, mu = gp.tangential_stiffness, gp.tangential_damping, gp.friction_coefficient
        cp = self.cfg.controller
        controller, evaluate, kin = self.controller, self.contact.evaluate, self.kin.evaluate
        q, v = self.q, self.v
        controller.reset(0.0, q, v)
        ground = [0.0, 0.0, 0.0, 0.0]
        impulse = [0.0, 0.0, 0.0, 0.0]
        work = 0.0
        hip = np.zeros((n_steps // log_every + 1, 2))
        fid = hopper.hip_frame
        pin.forwardKinematics(model, data, q)
        hip[0] = pin.updateFramePlacement(model, data, fid).translation[::2]
        Q = np.zeros(6)
        implicit = self.implicit
        every = self.cfg.sim.control_decimation
        for k in range(n_steps):
            if k % every == 0:
                tau = controller.compute(k * dt, q, v)
                t0, t1, t2 = tau[0], tau[1], tau[2]
            Qx = Qz = Qb = 0.0
            rows = []
            for i, (z_H, xd_H, zd_H, jx, jz) in enumerate(kin(q, v)):
                f_x, f_z, ground[2 * i], ground[2 * i + 1], mode = evaluate(
                    z_H, xd_H, zd_H, ground[2 * i], ground[2 * i + 1]
                )
                impulse[2 * i] += dt * f_x
                impulse[2 * i + 1] += dt * f_z
                if f_z != 0.0 or f_x != 0.0:
                    Qx += f_x
                    Qz += f_z
                    Qb += f_x * jx + f_z * jz
                    if implicit and f_z > 0.0:
                        rows.append((mode, f_x, jx, jz))
            Q[0], Q[1], Q[2], Q[3], Q[4], Q[5] = Qx, Qz, Qb, t0, t1, t2
            if implicit:
                a = self._implicit_acceleration(q, v, Q, rows, dt, K_n, D_n, K_t, D_t, mu, cp)
            else:
                a = pin.aba(model, data, q, v, Q)
            work += dt * (t0 * v[3] + t1 * v[4] + t2 * v[5])
            v += dt * a
            q += dt * v
            if (k + 1) % log_every == 0:
                pin.forwardKinematics(model, data, q)
                hip[(k + 1) // log_every] = pin.updateFramePlacement(model, data, fid).translation[
                    ::2
                ]
        self.impulse, self.work = impulse, work
        return hip

    def _implicit_acceleration(
        self,
        q: np.ndarray,
        v: np.ndarray,
        Q: np.ndarray,
        rows: list,
        dt: float,
        K_n: float,
        D_n: float,
        K_t: float,
        D_t: float,
        mu: float,
        cp: Any,
    ) -> np.ndarray:
        """Delta v / dt of the linearised backward-Euler step (see the class docstring).

        The contact rows only touch the (x, z, beta) block, and the PD terms the
        diagonal, so ``M + dt D + dt^2 K`` keeps the tree sparsity of M and is
        factored by Pinocchio's sparse Cholesky in place of ``data.M``. Only the
        symmetric terms are implicit: a slipping point's friction (mu times the
        normal row) and the stance hip's damping of the other joints' rates stay
        explicit.
        """
        model, data = self.hopper.model, self.data
        pin.crba(model, data, q)
        b = Q - pin.nonLinearEffects(model, data, q, v)
        v1, v2 = v[1], v[2]
        m00 = m02 = m11 = m12 = m22 = b1 = b2 = 0.0
        for mode, _f_x, jx, jz in rows:
            # Normal row Jz = (0, 1, jz): f_z = -K_n z_H - D_n zdot_H.
            cz = dt * (dt * K_n + D_n)
            m11 += cz
            m12 += cz * jz
            m22 += cz * jz * jz
            dz = dt * K_n * (v1 + jz * v2)
            b1 -= dz
            b2 -= dz * jz
            if mode == 1:  # sticking, Jx = (1, 0, jx): f_x = -K_t (x_g + dt xdot_H) - D_t xdot_H
                ct = dt * (dt * K_t + D_t)
                m00 += ct
                m02 += ct * jx
                m22 += ct * jx * jx
        if self.controller.phase is Phase.FLIGHT:
            kd3 = kd4 = kd5 = dt * cp.flight_kd
        else:
            kd3 = kd4 = 0.0
            kd5 = dt * cp.stance_kd
        data.M += np.array(
            (
                (m00, 0.0, m02, 0.0, 0.0, 0.0),
                (0.0, m11, m12, 0.0, 0.0, 0.0),
                (m02, m12, m22, 0.0, 0.0, 0.0),
                (0.0, 0.0, 0.0, kd3, 0.0, 0.0),
                (0.0, 0.0, 0.0, 0.0, kd4, 0.0),
                (0.0, 0.0, 0.0, 0.0, 0.0, kd5),
            )
        )
        b[1] += b1
        b[2] += b2
        pin.cholesky.decompose(model, data)
        return pin.cholesky.solve(model, data, b)


def alternatives(settings: Settings, hopper: HopperModel) -> dict[str, Any]:
    """Each proposed change timed against what the step does now, in the same rounds."""
    from hopperpin.control.kinematics import LegSensor

    states = _states(hopper)
    q, v = states["stance"]
    data = hopper.create_data()
    kin = FloatContactKinematics(hopper)
    model = hopper.model
    # Agreement of the float kinematics with Pinocchio's at the stance state.
    pin.computeJointJacobians(model, data, q)
    worst = 0.0
    for (z_H, xd_H, zd_H, jx, jz), fid in zip(
        kin.evaluate(q, v), hopper.contact_frames, strict=True
    ):
        pin.updateFramePlacement(model, data, fid)
        J = pin.getFrameJacobian(model, data, fid, _LWA)
        worst = max(
            worst,
            abs(z_H - data.oMf[fid].translation[2]),
            abs(xd_H - J[0] @ v),
            abs(zd_H - J[2] @ v),
            abs(jx - J[0, 2]),
            abs(jz - J[2, 2]),
        )
    sensor, fsensor = LegSensor(hopper), FloatLegSensor(hopper)
    sensor.update(q, v)
    fsensor.update(q, v)
    sensor_diff = max(
        float(
            np.max(
                np.abs(
                    np.asarray(getattr(sensor, name), dtype=float)
                    - np.asarray(getattr(fsensor, name), dtype=float)
                )
            )
        )
        for name in ("leg", "hip_velocity", "jacobian", "sole_heights", "com_velocity_x")
        if hasattr(sensor, name)
    )
    Q = np.array((3.0, 200.0, 5.0, 1.0, 2.0, 3.0))
    ns: dict[str, Any] = {
        "pin": pin,
        "np": np,
        "math": math,
        "model": model,
        "data": data,
        "q": q.copy(),
        "v": v.copy(),
        "Q": Q,
        "LWA": _LWA,
        "frames": hopper.contact_frames,
        "kin": kin,
        "dt": 1e-4,
        "a": np.zeros(6),
        "tmp": np.zeros(6),
        "QE": q.copy(),
        "VE": v.copy(),
        "tau": np.array((1.0, 2.0, 3.0)),
        "cho": pin.cholesky,
        "Jz": np.array((0.0, 1.0, 0.1, 0.0, 0.0, 0.0)),
        "sensor": sensor,
        "fsensor": fsensor,
    }
    groups = {
        "the controller's leg measurements (LegSensor.update)": {
            "now: Pinocchio (computeJointJacobians, updateFramePlacements, ...)": (
                "sensor.update(q, v)"
            ),
            "floats from q, eq. (9) (FloatLegSensor)": "fsensor.update(q, v)",
        },
        "contact kinematics of both points": {
            "now: Pinocchio frame Jacobians": (
                "pin.computeJointJacobians(model, data, q)\n"
                "for fid in frames:\n"
                "    pin.updateFramePlacement(model, data, fid)\n"
                "    J = pin.getFrameJacobian(model, data, fid, LWA)\n"
                "    Jx, Jz = J[0], J[2]\n"
                "    z = data.oMf[fid].translation[2]\n"
                "    xd = float(Jx @ v); zd = float(Jz @ v)"
            ),
            "floats from (x, z, beta), eq. (6)": "kin.evaluate(q, v)",
            "floats, q and v as lists first": "kin.evaluate(q.tolist(), v.tolist())",
        },
        "forward dynamics": {
            "now: pin.aba": "pin.aba(model, data, q, v, Q)",
            "crba + nle + np.linalg.solve": (
                "np.linalg.solve(pin.crba(model, data, q), "
                "Q - pin.nonLinearEffects(model, data, q, v))"
            ),
            "crba + nle + pin.cholesky": (
                "pin.crba(model, data, q); cho.decompose(model, data); "
                "cho.solve(model, data, Q - pin.nonLinearEffects(model, data, q, v))"
            ),
        },
        "implicit step's linear algebra (2 pressing points, PD damping)": {
            "now: pin.aba": "pin.aba(model, data, q, v, Q)",
            "crba + nle + 2 rank-1 updates + np.linalg.solve": (
                "M = pin.crba(model, data, q); h = pin.nonLinearEffects(model, data, q, v)\n"
                "A = M + 1e-4 * np.outer(Jz, Jz); A += 1e-4 * np.outer(Jz, Jz)\n"
                "A[3, 3] += 4e-4; A[4, 4] += 4e-4; A[5, 5] += 4e-4\n"
                "np.linalg.solve(A, Q - h)"
            ),
            "crba + nle + one update of data.M + pin.cholesky (the prototype's)": (
                "pin.crba(model, data, q); b = Q - pin.nonLinearEffects(model, data, q, v)\n"
                "data.M += np.array(((0.0, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 1e-4, 1e-5, 0.0, 0.0,"
                " 0.0), (0.0, 1e-5, 1e-6, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 4e-4, 0.0, 0.0), (0.0,"
                " 0.0, 0.0, 0.0, 4e-4, 0.0), (0.0, 0.0, 0.0, 0.0, 0.0, 4e-4)))\n"
                "b[1] += 1e-3; b[2] += 1e-4\n"
                "cho.decompose(model, data); cho.solve(model, data, b)"
            ),
        },
        "Euler update and work": {
            "now: v += dt*a; q += dt*v; tau @ v[3:]": (
                "ve += dt * a; qe += dt * ve; float(tau @ ve[3:])"
            ),
            "no temporaries: np.multiply(out=), add": (
                "np.multiply(a, dt, out=tmp); ve += tmp; np.multiply(ve, dt, out=tmp); "
                "qe += tmp; t = tau.tolist(); t[0] * ve[3] + t[1] * ve[4] + t[2] * ve[5]"
            ),
        },
    }
    out: dict[str, Any] = {
        "float_kinematics_max_abs_difference": worst,
        "float_leg_sensor_max_abs_difference": sensor_diff,
        "groups": {},
    }
    lines = []
    for group, cases in groups.items():
        baseline = next(iter(cases))
        comp = compare_statements(cases, ns, settings, baseline=baseline, setup="qe = QE; ve = VE")
        entries = {
            name: {"s": comp.stats(name), "ratio_to_now": comp.ratio(name)} for name in cases
        }
        out["groups"][group] = entries
        lines.append(
            format_table(
                ("alternative", "us", "ratio to now, median [IQR]"),
                [
                    (name, us(e["s"].median), median_ratio_text(e["ratio_to_now"]))
                    for name, e in entries.items()
                ],
                title=group,
            )
        )
    whole = whole_step(settings, hopper)
    out["whole_step"] = whole
    text = (
        f"Alternatives (float contact kinematics agree with Pinocchio to {worst:.1e}, "
        f"the float leg sensor to {sensor_diff:.1e})\n\n"
        + "\n\n".join(lines)
        + "\n\n"
        + whole["table"]
    )
    out["table"] = text
    return out


def whole_step(settings: Settings, hopper: HopperModel) -> dict[str, Any]:
    """Simulator.step against the prototype loop, alternated, and the implicit step's reach."""
    duration = 0.5 if settings.quick else 1.0
    rounds = 3 if settings.quick else 9
    cfg = paper_config(duration)
    n = round(duration / cfg.sim.dt)

    def sim_side() -> float:
        sim = make_simulator(cfg, hopper)
        t0 = time.perf_counter()
        for _ in range(n):
            sim.step()
        return (time.perf_counter() - t0) / n

    def proto_side(implicit: bool) -> float:
        proto = PrototypeStepper(cfg, hopper, implicit=implicit)
        t0 = time.perf_counter()
        proto.run(n, log_every=10)
        return (time.perf_counter() - t0) / n

    comp = compare_callables(
        {
            "Simulator.step": sim_side,
            "prototype, explicit": lambda: proto_side(False),
            "prototype, implicit": lambda: proto_side(True),
        },
        rounds,
        baseline="Simulator.step",
    )
    # Same trajectory? The prototype against the simulator's run, hip every 1 ms.
    ref = paper_config(duration, log_every=10).run(hopper).arrays["hip"]
    proto_hip = PrototypeStepper(cfg, hopper).run(n, log_every=10)
    agreement = float(np.abs(proto_hip - ref[: len(proto_hip)]).max())
    # How large a dt each scheme survives, and its error, over a short hopping run.
    reach = implicit_reach(settings, hopper)
    rows = [
        (name, us(comp.stats(name).median), median_ratio_text(comp.ratio(name)))
        for name in comp.per_call
    ]
    table = format_table(
        ("whole step, paper scenario", "us/step", "ratio to Simulator.step"),
        rows,
        title=(
            f"Whole step: Simulator.step vs the prototype loop "
            f"({rounds} alternated rounds of {n} steps; explicit "
            f"prototype's hip agrees to {agreement:.1e} m)"
        ),
    )
    table += "\n\n" + reach["table"]
    return {
        "per_step": {k: comp.stats(k) for k in comp.per_call},
        "ratio": {k: comp.ratio(k) for k in comp.per_call},
        "explicit_prototype_hip_agreement_m": agreement,
        "reach": reach,
        "table": table,
    }


def implicit_reach(settings: Settings, hopper: HopperModel) -> dict[str, Any]:
    """Hip error of the explicit and implicit prototype steps as dt grows."""
    duration = 1.0 if settings.quick else 2.0
    dt_ref = 2.5e-5
    ref_cfg = paper_config(duration, dt_ref)
    ref = PrototypeStepper(ref_cfg, hopper).run(
        round(duration / dt_ref), log_every=round(1e-3 / dt_ref)
    )
    dts = (1e-4, 2e-4, 2.5e-4, 5e-4, 1e-3) if not settings.quick else (1e-4, 5e-4, 1e-3)
    rows, entries = [], []
    for dt in dts:
        cfg = paper_config(duration, dt)
        row: list[Any] = [f"{dt:g}"]
        entry: dict[str, Any] = {"dt": dt}
        for implicit in (False, True):
            with np.errstate(all="ignore"):
                hip = PrototypeStepper(cfg, hopper, implicit=implicit).run(
                    round(duration / dt), log_every=round(1e-3 / dt)
                )
            err = np.linalg.norm(hip - ref[: len(hip)], axis=1)
            e = float(err.max()) if np.all(np.isfinite(err)) else math.inf
            label = "implicit" if implicit else "explicit"
            entry[label + "_max_hip_error_m"] = e
            row.append(
                "diverged" if not math.isfinite(e) else ("blew up" if e > 1.0 else f"{e * 1e3:.3g}")
            )
        entries.append(entry)
        rows.append(row)
    table = format_table(
        ("dt [s]", "explicit: max hip err [mm]", "implicit: max hip err [mm]"),
        rows,
        title=(
            f"How far dt can grow: prototype steps, paper scenario "
            f"{duration:g} s, against the explicit prototype at "
            f"dt = {dt_ref:g} s"
        ),
    )
    return {"duration": duration, "reference_dt": dt_ref, "runs": entries, "table": table}


def error_split(settings: Settings, hopper: HopperModel) -> dict[str, Any]:
    """Which part of the step's error is the physics and which the control sampling.

    With the controller called every step, refining dt refines two things at
    once: the integration of the physics and the sampling of the controller
    (its torques are held over each control period). Two studies separate
    them, with the prototype stepper (the simulator's trajectory to 1e-14 m)
    on the paper scenario: the physics alone (the control period held at
    1e-4 s, dt refined under it) and the control sampling alone (dt held at
    ``dt_fine``, the control period refined).
    """
    if settings.quick:
        return {
            "skipped": "not in the quick suite",
            "table": "Where the error comes from: not in the quick suite",
        }
    duration, dt_fine, periods = 3.0, 1.25e-5, (1e-4, 5e-5)

    def hip(dt: float, decimation: int) -> np.ndarray:
        cfg = paper_config(duration, dt, control_decimation=decimation)
        return PrototypeStepper(cfg, hopper).run(round(duration / dt), round(1e-3 / dt))

    def err(a: np.ndarray, ref: np.ndarray) -> float:
        return float(np.linalg.norm(a - ref[: len(a)], axis=1).max())

    ref_physics = hip(dt_fine, round(1e-4 / dt_fine))
    ref_control = hip(dt_fine, 1)
    rows, entries = [], []
    for step in periods:
        physics = err(hip(step, round(1e-4 / step)), ref_physics)
        control = err(hip(dt_fine, round(step / dt_fine)), ref_control)
        both = err(hip(step, 1), ref_control)
        entries.append(
            {"step": step, "physics_only_m": physics, "control_only_m": control, "both_m": both}
        )
        rows.append(
            (f"{step:g}", f"{physics * 1e3:.3g}", f"{control * 1e3:.3g}", f"{both * 1e3:.3g}")
        )
    table = format_table(
        (
            "dt or control period [s]",
            "physics only [mm]",
            "control sampling only [mm]",
            "both (control every step) [mm]",
        ),
        rows,
        title=(
            f"Where the error comes from: max hip error over {duration:g} s against "
            f"dt = {dt_fine:g} s (physics: control period 1e-4 s; control: dt = {dt_fine:g} s)"
        ),
    )
    return {"duration": duration, "dt_fine": dt_fine, "runs": entries, "table": table}


def run(settings: Settings) -> dict[str, Any]:
    """Everything in this module; returns the results and the printed tables."""
    from hopperpin import load_model

    hopper = load_model()
    parts = {
        "step_cost": step_cost(settings, hopper),
        "work_precision": work_precision(settings, hopper),
        "error_split": error_split(settings, hopper),
        "profile": profile_step(settings, hopper),
        "alternatives": alternatives(settings, hopper),
    }
    parts["table"] = "\n\n".join(p["table"] for p in parts.values())
    return parts
