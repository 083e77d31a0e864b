"""Convergence and stability of the simulator's time step.

1. The accuracy target: the hip over the paper's 10 s at the default step, against
   a run at an eighth of it, within 1 mm (:func:`paper_accuracy`). The scenario fixes
   the controller's rate at 10 kHz (``sim.control_period = 1e-4`` s), so the finer run
   refines the physics of the same sampled-data system. Printed for every integrator,
   the default (``SimParams().integrator``) marked.
2. The drop-and-bounce (the robot, joints held by the PD of eq. (21) with
   K_p = 600 N m/rad and the paper's K_d = 4 N m s/rad, the controller called every
   step, dropped flat from an ankle height of 0.1 m onto the paper's ground; it
   lands, bounces clear of the ground and lands again within 0.5 s) at several step
   sizes, with the default integrator: for each, the hip trajectory's error against
   a run at a much finer step, the observed order of convergence and the cost in
   microseconds per step.
3. The largest stable step: from the linearised stance dynamics (for the
   semi-implicit Euler step, whose amplification matrix is written out here) and by
   bisection on the full simulation (default integrator).

Usage (from the repository root)::

    python -m benchmarks.convergence_study          # the full tables
    python benchmarks/convergence_study.py --quick  # fewer step sizes

The numbers are recorded in docs/convergence.md; ``python -m benchmarks`` prints
part 1 as its ``accuracy`` section.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

if __package__ in (None, ""):  # run as a script: make the repository importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hopperpin import HopperModel, load_model
from hopperpin.control.passive import JointHold
from hopperpin.engine.results import SimResult
from hopperpin.engine.sim import simulate
from hopperpin.params import INTEGRATORS, GroundParams, SimParams
from hopperpin.run.scenarios import get_scenario

#: The drop-and-bounce: initial configuration (x, z, beta, theta1, theta2, theta3).
Q0 = np.array([0.0, 0.1, 0.0, math.pi / 6, -math.pi / 3, math.pi / 6])
KP, KD = 600.0, 4.0
DURATION = 0.5
#: Samples are compared every SAMPLE seconds; every dt below divides it.
SAMPLE = 8.0e-4
DTS = (8.0e-4, 4.0e-4, 8.0e-4 / 3, 2.0e-4, 1.6e-4, 1.0e-4, 5.0e-5, 2.5e-5)
QUICK_DTS = (4.0e-4, 2.0e-4, 1.0e-4, 5.0e-5)
DT_REF = 1.25e-5

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

#: The accuracy target: the paper's 10 s, default step against an eighth of it [m].
PAPER_DURATION = 10.0
PAPER_REFINEMENT = 8
PAPER_TOLERANCE = 1.0e-3
#: Both runs are compared at the samples they share, every PAPER_SAMPLE seconds.
PAPER_SAMPLE = 1.0e-3


def paper_accuracy(
    hopper: HopperModel,
    integrator: str,
    *,
    duration: float = PAPER_DURATION,
    refinement: int = PAPER_REFINEMENT,
) -> dict[str, float | str | bool]:
    """Hip of the paper scenario at the default step against a run at ``dt / refinement``.

    Both runs log every PAPER_SAMPLE seconds; the error is the largest distance of the
    hip from the finer run's over those samples (and at the end).

    Returns:
        ``dt``, ``fine_dt``, ``max_hip_error_m``, ``final_hip_error_m``, both runs'
        statuses and wall times [s], and ``within_tolerance``.
    """
    dt = SimParams().dt
    runs = {}
    for label, step in (("default", dt), ("fine", dt / refinement)):
        cfg = get_scenario("paper").with_overrides(
            {
                "sim.duration": duration,
                "sim.dt": step,
                "sim.integrator": integrator,
                "sim.log_every": round(PAPER_SAMPLE / step),
            }
        )
        runs[label] = cfg.run(hopper)
    coarse, fine = runs["default"], runs["fine"]
    n = min(len(coarse), len(fine))
    if not np.allclose(coarse.t[:n], fine.t[:n], rtol=0.0, atol=1e-9):
        raise ValueError("the two runs are not sampled at the same times")
    distance = np.linalg.norm(coarse.hip[:n] - fine.hip[:n], axis=1)
    worst = float(distance.max())
    return {
        "integrator": integrator,
        "dt": dt,
        "fine_dt": dt / refinement,
        "duration": duration,
        "max_hip_error_m": worst,
        "final_hip_error_m": float(distance[-1]),
        "status": coarse.status,
        "fine_status": fine.status,
        "wall_s": coarse.record.wall_time,
        "fine_wall_s": fine.record.wall_time,
        "within_tolerance": bool(
            worst <= PAPER_TOLERANCE and coarse.status == fine.status == "completed"
        ),
    }


def paper_accuracy_table(hopper: HopperModel) -> tuple[str, list[dict[str, float | str | bool]]]:
    """:func:`paper_accuracy` for every integrator, and its printed table."""
    default = SimParams().integrator
    entries = [paper_accuracy(hopper, name) for name in INTEGRATORS]
    lines = [
        f"hip over the paper's {PAPER_DURATION:g} s at dt = {SimParams().dt:g} s against "
        f"dt / {PAPER_REFINEMENT} (controller at 10 kHz); target: within "
        f"{PAPER_TOLERANCE * 1e3:g} mm",
        "",
        f"{'integrator':>26} {'max [mm]':>9} {'final [mm]':>10} {'within':>6}"
        f" {'status':>18} {'wall [s]':>8} {'fine wall [s]':>13}",
    ]
    lines.append("-" * len(lines[-1]))
    for e in entries:
        name = str(e["integrator"]) + (" (default)" if e["integrator"] == default else "")
        lines.append(
            f"{name:>26} {float(e['max_hip_error_m']) * 1e3:9.3f}"
            f" {float(e['final_hip_error_m']) * 1e3:10.3f}"
            f" {'yes' if e['within_tolerance'] else 'NO':>6}"
            f" {str(e['status']) + '/' + str(e['fine_status']):>18}"
            f" {float(e['wall_s']):8.2f} {float(e['fine_wall_s']):13.2f}"
        )
    return "\n".join(lines), entries


def drop_and_bounce(
    hopper: HopperModel, dt: float, *, log_every: int | None = None, kp: float = KP, kd: float = KD
) -> SimResult:
    """The drop-and-bounce at step ``dt`` (default integrator, the controller called every
    step), sampled every SAMPLE s by default."""
    if log_every is None:
        log_every = round(SAMPLE / dt)
        if not math.isclose(log_every * dt, SAMPLE, rel_tol=1e-9):
            raise ValueError(f"dt = {dt:g} does not divide the sample period {SAMPLE:g}")
    return simulate(
        hopper,
        JointHold(kp=kp, kd=kd),
        Q0,
        sim=SimParams(dt=dt, duration=DURATION, log_every=log_every),
    )


def hip_error(run: SimResult, ref: SimResult) -> tuple[float, float]:
    """Max and RMS over the samples of the hip position error against ``ref`` [m]."""
    n = len(run)
    if not np.allclose(run.t, ref.t[:n], rtol=0, atol=1e-9):
        raise ValueError("runs are not sampled at the same times")
    d = np.linalg.norm(run.hip - ref.hip[:n], axis=1)
    return float(d.max()), float(np.sqrt(np.mean(d**2)))


def observed_order(e1: float, e2: float, dt1: float, dt2: float) -> float:
    """log(e1/e2)/log(dt1/dt2)."""
    return math.log(e1 / e2) / math.log(dt1 / dt2)


# ---------------------------------------------------------------- linear stability
def _stance_rhs(
    hopper: HopperModel,
    kp: float,
    kd: float,
    ground: GroundParams,
    anchor: np.ndarray,
    angles: np.ndarray,
    dt: float,
):
    """Continuous dynamics with both points stuck at ``anchor`` (x) on the ground.

    In stick the discrete law of hopperpin.world.contact is the spring-damper
    f_x = -K_t (x_H - anchor) - (D_t + dt K_t) xdot_H, f_z = -K_n z_H - D_n zdot_H.
    """
    model, data = hopper.model, hopper.create_data()
    K_n, D_n = ground.normal_stiffness, ground.normal_damping
    K_t = ground.tangential_stiffness
    D_t = ground.tangential_damping + dt * K_t

    def rhs(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        Q = np.zeros(6)
        Q[3:] = kp * (angles - q[3:]) - kd * v[3:]
        for i, fid in enumerate(hopper.contact_frames):
            J = pin.getFrameJacobian(model, data, fid, _LWA)
            p = data.oMf[fid].translation
            f_z = -K_n * p[2] - D_n * float(J[2] @ v)
            f_x = -K_t * (p[0] - anchor[i]) - D_t * float(J[0] @ v)
            Q += f_x * J[0] + f_z * J[2]
        return pin.aba(model, data, q, v, Q)

    return rhs


def _linearise(rhs, q: np.ndarray, v: np.ndarray, eps: float = 1e-7):
    """(K, C) = (d a/d q, d a/d v) by central differences."""
    K = np.empty((6, 6))
    C = np.empty((6, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = eps
        K[:, j] = (rhs(q + e, v) - rhs(q - e, v)) / (2 * eps)
        C[:, j] = (rhs(q, v + e) - rhs(q, v - e)) / (2 * eps)
    return K, C


def stance_equilibrium(hopper: HopperModel, kp: float, kd: float, ground: GroundParams, dt: float):
    """Static stance with the foot's points stuck where the flat foot first touched."""
    angles = Q0[3:].copy()
    q = np.concatenate([[0.0, hopper.sole_depth, 0.0], angles])
    data = hopper.create_data()
    pin.framesForwardKinematics(hopper.model, data, q)
    anchor = np.array([data.oMf[f].translation[0] for f in hopper.contact_frames])
    rhs = _stance_rhs(hopper, kp, kd, ground, anchor, angles, dt)
    v0 = np.zeros(6)
    for _ in range(20):  # Newton on a(q, 0) = 0
        K, _ = _linearise(rhs, q, v0)
        step = np.linalg.solve(K, rhs(q, v0))
        q = q - step
        if np.abs(step).max() < 1e-13:
            break
    return q, rhs


def amplification_radius(K: np.ndarray, C: np.ndarray, h: float) -> float:
    """Spectral radius of one semi-implicit Euler step of qdd = K q + C qd.

    v+ = v + h (K q + C v), q+ = q + h v+.
    """
    eye = np.eye(6)
    phi = np.block([[eye + h * h * K, h * (eye + h * C)], [h * K, eye + h * C]])
    return float(np.abs(np.linalg.eigvals(phi)).max())


def linear_stability(
    hopper: HopperModel,
    kp: float,
    kd: float,
    ground: GroundParams | None = None,
    dt_guess: float = 1e-4,
):
    """Eigenvalues of the linearised stance and the largest stable semi-implicit Euler step."""
    ground = ground or GroundParams()
    q, rhs = stance_equilibrium(hopper, kp, kd, ground, dt_guess)
    K, C = _linearise(rhs, q, np.zeros(6))
    A = np.block([[np.zeros((6, 6)), np.eye(6)], [K, C]])
    lam = np.linalg.eigvals(A)
    lo, hi = 1e-6, 1e-2  # radius <= 1 at lo, > 1 at hi
    for _ in range(60):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if amplification_radius(K, C, mid) <= 1.0 + 1e-12 else (lo, mid)
    return lam, lo


def empirical_stability_limit(
    hopper: HopperModel,
    n_events: int,
    lo: float,
    hi: float,
    kp: float = KP,
    kd: float = KD,
    iterations: int = 7,
) -> float:
    """Largest dt in [lo, hi] at which the drop-and-bounce has the reference's events.

    An unstable stiff mode shows as the foot chattering: hundreds of touchdowns
    and liftoffs instead of the handful of the converged run.
    """

    def stable(dt: float) -> bool:
        r = simulate(
            hopper,
            JointHold(kp=kp, kd=kd),
            Q0,
            sim=SimParams(dt=dt, duration=DURATION, log_every=1000),
        )
        return r.status == "completed" and len(r.events) == n_events

    if not stable(lo):
        return float("nan")
    for _ in range(iterations):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


# ---------------------------------------------------------------- report
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="only dt = 4e-4 ... 5e-5")
    args = parser.parse_args(argv)
    hopper = load_model()
    dts = QUICK_DTS if args.quick else DTS

    print(paper_accuracy_table(hopper)[0])
    print()
    t0 = time.perf_counter()
    ref = drop_and_bounce(hopper, DT_REF)
    print(
        f"drop-and-bounce ({SimParams().integrator}): JointHold(kp={KP:g}, kd={KD:g}), ankle"
        f" dropped from z = {Q0[1]:g} m, {DURATION:g} s; reference dt = {DT_REF:g} s"
        f" ({ref.status}, {len(ref.events)} events, {time.perf_counter() - t0:.1f} s)"
    )
    print(
        "hip position error against the reference, sampled every "
        f"{SAMPLE * 1e3:g} ms; orders between consecutive rows"
    )
    print()
    header = (
        f"{'dt [s]':>9} {'status':>9} {'events':>6} {'max err [m]':>12} {'rms err [m]':>12}"
        f" {'order':>6} {'us/step':>8}"
    )
    print(header)
    print("-" * len(header))
    prev = None
    fit: list[tuple[float, float]] = []
    for dt in dts:
        r = drop_and_bounce(hopper, dt)
        us = 1e6 * r.record.wall_time / max(r.record.steps, 1)
        if r.status != "completed":
            print(
                f"{dt:9.3g} {r.status:>9} {len(r.events):6d} {'-':>12} {'-':>12} {'':>6}"
                f" {us:8.1f}  <- {r.message}"
            )
            prev = None
            continue
        emax, erms = hip_error(r, ref)
        converged = len(r.events) == len(ref.events)
        order = ""
        if prev is not None and converged:
            order = f"{observed_order(prev[1], emax, prev[0], dt):6.2f}"
        note = "" if converged else "  <- unstable: the foot chatters"
        print(
            f"{dt:9.3g} {r.status:>9} {len(r.events):6d} {emax:12.3e} {erms:12.3e}"
            f" {order:>6} {us:8.1f}{note}"
        )
        prev = (dt, emax) if converged else None
        if converged and dt > 2 * DT_REF:
            fit.append((dt, emax))
    if len(fit) >= 2:
        slope = np.polyfit(np.log([d for d, _ in fit]), np.log([e for _, e in fit]), 1)[0]
        print(
            f"least-squares order over the converged rows with dt >= {4 * DT_REF:g} s: {slope:.2f}"
        )
    print()
    print("order: log(e1/e2)/log(dt1/dt2) between consecutive converged rows; the reference's")
    print("own error (of the same sign) bends the last rows upwards, and contact instants")
    print("quantised to the step scatter it.")
    print()
    print(
        "stability of the stance, linearised about the static state (both points stuck),"
        " for the semi-implicit Euler step:"
    )
    for kp, kd in ((KP, KD), (100.0, 4.0), (1000.0, 4.0), (1000.0, 10.0)):
        lam, h_max = linear_stability(hopper, kp, kd)
        fast = lam[np.argmin(lam.real)]
        slow = lam[np.argmax(lam.real)]
        print(
            f"  kp = {kp:6g}, kd = {kd:4g}: fastest eigenvalue {fast.real:9.0f}"
            f"{fast.imag:+8.0f}j 1/s, slowest decay {slow.real:7.3f}{abs(slow.imag):+7.2f}j 1/s;"
            f" largest stable dt {h_max:.3g} s"
        )
    h_emp = empirical_stability_limit(hopper, len(ref.events), 1.0e-4, 4.0e-4)
    reach = (
        "not chatter-free at 1e-4 s already"
        if math.isnan(h_emp)
        else f"chatter-free up to dt = {h_emp:.3g} s"
    )
    print(f"  full simulation, drop-and-bounce ({SimParams().integrator}, kd = {KD:g}): {reach}")
    print()
    print(
        f"cost at the default dt = {SimParams().dt:g} s: {step_cost(hopper):.1f} us/step "
        "(best of 5 drop-and-bounce runs, log_every = 10, derived channels excluded)"
    )
    return 0


def step_cost(hopper: HopperModel, repeats: int = 5) -> float:
    """Wall time of the stepping loop per physics step at the default dt [us], best of repeats.

    The us/step column of the table is from single runs and moves with the
    machine's load; the best of several runs is the figure to quote.
    """
    dt = SimParams().dt
    best = math.inf
    for _ in range(repeats):
        r = drop_and_bounce(hopper, dt, log_every=10)
        best = min(best, r.record.wall_time / r.record.steps)
    return 1e6 * best


if __name__ == "__main__":
    raise SystemExit(main())
