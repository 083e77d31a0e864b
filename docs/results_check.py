"""Every figure the README's "Results: the paper's scenario" and docs/control.md quote of
the shipped paper run, measured again from the current code.

Each section prints the figures of one part of the text, labelled by the claim they
belong to:

* ``paper``: the paper's run (``get_scenario("paper")``, every step logged): the speed,
  the foot angle at touchdown, the centre of pressure, the ground's load after lift-off,
  both ZMPs' travel, eq. (22) at every stance step, the landing, the torques, the CoM;
  and, for docs/control.md, eq. (22) against the commanded force's line, the
  decompression stiffness, the body's pitch and the friction the gait uses;
* ``speeds``: the same gains at 0, 0.25, 0.5 and 1.5 m/s (20 s each, every step
  logged): the speeds table and eq. (22) stance by stance;
* ``literal``: the paper's literal stance law (``zmp_control = false``,
  ``spring_preload = 0``), 8 s: tau_1 and the centre of pressure's travel;
* ``landing``: the paper's run with no landing match (``flight_plan.landing_match = 0``);
* ``sensitivity``: eq. (22) at the impact steps with one setting changed (friction,
  start height, step, the linearly implicit integrator at coarse steps).

Stance is the controller's phase (``phase != 0``); eq. (22) is recomputed from the logged
hip kinematics at every stance step, with no load gate, and its margin is taken against
the logged heel and toe. Hop figures (travel, margins while both points bear, speeds)
come from the engine's record of every step (``result.hops``, read by
:func:`hopperpin.analysis.metrics.hop_metrics`).

Usage (from the repository root; about 10 s, one 20 s run takes about 1 s)::

    .venv/bin/python docs/results_check.py
    .venv/bin/python docs/results_check.py --only paper,speeds
"""

from __future__ import annotations

import argparse
import sys
import textwrap
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

if __package__ in (None, ""):  # run as a script: make the repository importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hopperpin import get_scenario
from hopperpin.analysis.metrics import HopMetrics, hop_metrics
from hopperpin.engine.results import SimResult

#: tests/control/test_control.py's bound on |beta| at touchdown [rad].
BETA_TEST_BOUND = 0.005
#: Stances listed one by one where eq. (22) leaves the foot; the rest are summarised.
MAX_LISTED = 8


def run(overrides: dict[str, Any] | None = None) -> tuple[SimResult, HopMetrics]:
    """The paper's scenario with every step logged and the given dotted-name overrides."""
    cfg = get_scenario("paper").with_overrides({"sim.log_every": 1, **(overrides or {})})
    result = cfg.run()
    return result, hop_metrics(result)


@dataclass
class Stances:
    """The stances of a run (controller phase != flight), step by step.

    Attributes:
        start: Sample index of each touchdown (the first step of the stance).
        label: For every sample, the number (from 1) of the stance or the flight after it
            that it belongs to; 0 before the first touchdown.
        stance: For every sample, True in stance.
        since: For every sample, the time since the last touchdown [s] (NaN before it).
        pm: Eq. (22) recomputed from the logged hip kinematics, world x [m].
        pm_margin: Its distance inside [heel, toe] of the logged contact points [m]
            (< 0: off the foot).
        cop_margin: The same for the centre of pressure (NaN where the foot is unloaded).
    """

    start: np.ndarray
    label: np.ndarray
    stance: np.ndarray
    since: np.ndarray
    pm: np.ndarray
    pm_margin: np.ndarray
    cop_margin: np.ndarray

    def of(self, number: int) -> np.ndarray:
        """Sample indices of stance ``number`` (from 1)."""
        return np.flatnonzero(self.stance & (self.label == number))


def stances(result: SimResult) -> Stances:
    """Split a run into its stances (see :class:`Stances`)."""
    g = result.record.gravity
    stance = result.phase != 0
    start = np.flatnonzero(stance[1:] & ~stance[:-1]) + 1
    label = np.zeros(len(result.t), dtype=int)
    since = np.full(len(result.t), np.nan)
    for i, a in enumerate(start):
        label[a:] = i + 1
        since[a:] = result.t[a:] - result.t[a]
    hip, acc = result.hip, result.hip_acceleration
    with np.errstate(divide="ignore", invalid="ignore"):
        pm = hip[:, 0] - acc[:, 0] * hip[:, 1] / (acc[:, 1] + g)
    heel, toe = result.contact_points[:, 0, 0], result.contact_points[:, 1, 0]
    cop = result.zmp_cop
    return Stances(
        start=start,
        label=label,
        stance=stance,
        since=since,
        pm=pm,
        pm_margin=np.minimum(pm - heel, toe - pm),
        cop_margin=np.minimum(cop - heel, toe - cop),
    )


def first_to_land(result: SimResult, s: Stances, number: int) -> tuple[str, int]:
    """Which foot point bears first in stance ``number`` and how many steps later the
    other follows (0: the same step)."""
    k = s.of(number)
    fz = result.contact_force[k, :, 1]
    first = [int(np.argmax(fz[:, i] > 0.0)) if (fz[:, i] > 0.0).any() else len(k) for i in (0, 1)]
    if first[0] == first[1]:
        return "both", 0
    return ("heel" if first[0] < first[1] else "toe"), abs(first[1] - first[0])


def excursions(result: SimResult, s: Stances) -> list[dict[str, Any]]:
    """The stances in which eq. (22) leaves the foot at some step: the stance's number,
    the steps off the foot, the largest distance off [m], the latest of those steps'
    time after touchdown [s], the side, and which point landed first."""
    out = []
    for number in range(1, len(s.start) + 1):
        k = s.of(number)
        off = k[s.pm_margin[k] < 0.0]
        if not off.size:
            continue
        worst = off[np.argmin(s.pm_margin[off])]
        heel = result.contact_points[worst, 0, 0]
        out.append(
            {
                "stance": number,
                "steps": int(off.size),
                "off_by": float(-s.pm_margin[worst]),
                "latest_after_touchdown": float(s.since[off].max()),
                "side": "heel" if s.pm[worst] < heel else "toe",
                "landing": first_to_land(result, s, number),
            }
        )
    return out


def _mm(x: float) -> str:
    return f"{1e3 * x:.1f} mm"


def _line(label: str, value: str) -> None:
    print(f"  {label}: {value}")


def _range(x: np.ndarray, fmt: str = "{:+.3f}") -> str:
    return f"{fmt.format(float(np.min(x)))} to {fmt.format(float(np.max(x)))}"


# --------------------------------------------------------------------------- paper
def section_paper() -> None:
    """The paper's run."""
    result, metrics = run()
    s = stances(result)
    dt = result.record.dt
    g = result.record.gravity
    hops = metrics.hops
    speeds = metrics.mean_speeds
    desired = 1.0
    print(f"paper: {result.status} ({result.message}), {len(hops)} hops, {len(s.start)} stances")

    # -- speed (Fig. 11)
    reach = metrics.hops_to_reach(desired, 0.1)
    err = np.abs(speeds - desired)
    worst = reach - 1 + int(np.argmax(err[reach - 1 :]))
    _line("every hop within 0.1 m/s of 1 m/s from hop", str(reach))
    _line("largest error from then on", f"{err[worst]:.3f} m/s, in hop {worst + 1}")
    _line("within 0.01 m/s from hop", str(metrics.hops_to_reach(desired, 0.01)))
    _line("mean speed of the last 30 hops", f"{speeds[-30:].mean():.3f} m/s")

    # -- foot angle at touchdown
    beta = np.array([abs(h.beta_at_touchdown) for h in hops])
    _line(
        "largest |beta| at touchdown",
        f"{beta.max():.6f} rad (hop {int(np.argmax(beta)) + 1}; test bound {BETA_TEST_BOUND})",
    )

    # -- centre of pressure, every stance step
    st = s.stance
    cop_rel = result.zmp_cop - result.ankle[:, 0]
    _line("CoP defined at every stance step", str(bool(np.isfinite(cop_rel[st]).all())))
    _line("CoP about the ankle, every stance step", _range(cop_rel[st], "{:+.6f}") + " m")
    _line("CoP least margin against the logged points", f"{np.nanmin(s.cop_margin[st]):.2e} m")
    fz = result.contact_force[:, :, 1]
    at_end = st & (s.cop_margin <= 1e-6)
    one_point = (fz[:, 0] > 0.0) != (fz[:, 1] > 0.0)
    steps_in = sorted({int(x) + 1 for x in np.rint(s.since[at_end] / dt)})
    _line(
        "CoP at an end of the foot (within 1 um): steps",
        f"{int(at_end.sum())}, all while one point alone bears: "
        f"{bool(one_point[at_end].all())}, at steps {steps_in} of contact",
    )
    landings = [first_to_land(result, s, n) for n in range(1, len(s.start) + 1)]
    kinds: dict[str, list[int]] = {}
    for first, later in landings:
        kinds.setdefault(first, []).append(later)
    for first, later in sorted(kinds.items()):
        _line(
            f"stances landing {first} first",
            f"{len(later)}, the other point {min(later)}-{max(later)} steps later",
        )
    both = st & (fz[:, 0] > 0.0) & (fz[:, 1] > 0.0)
    from_hop4 = both & (s.label >= 4)
    _line(
        "CoP least margin once both points bear, every step",
        f"{_mm(np.min(s.cop_margin[both]))} (from hop 4: {_mm(np.min(s.cop_margin[from_hop4]))})",
    )
    record = np.array([h.cop_margin for h in hops])
    _line(
        "  the same from the hop record (loaded steps)",
        f"{_mm(record.min())} in hop {int(np.argmin(record)) + 1} "
        f"(from hop 4: {_mm(record[3:].min())})",
    )

    # -- the ground's load after the controller's lift-off
    loaded = fz.sum(axis=1) > 0.0
    after = ~st & loaded & (s.label > 0)
    # The steps after each complete stance's last that the ground still loads; the first
    # of them holds the lift-off inside it.
    counts = [
        int(np.count_nonzero(after[s.of(n)[-1] + 1 : s.start[n]])) for n in range(1, len(s.start))
    ]
    _line(
        "load after lift-off",
        f"up to {fz.sum(axis=1)[after].max():.1f} N, on {min(counts)} to {max(counts)} steps "
        f"(the lift-off inside the first: under {max(counts) * dt * 1e3:.1f} ms)",
    )
    cop_after = np.nanmin(s.cop_margin[after])
    load_after = (result.hip_acceleration[after, 1] + g) / g
    off_after = -np.min(s.pm_margin[after])
    _line("  CoP least margin there", f"{_mm(cop_after)}")
    _line("  (zddot + g) / g there, lowest", f"{load_after.min():.2f}")
    _line("  eq. (22) there, furthest off the foot", f"{off_after * 100:.1f} cm")

    # -- travel (Fig. 10)
    pm_travel = np.array([h.point_mass_travel for h in hops])
    cop_travel = np.array([h.zmp_travel for h in hops])
    _line(
        "eq. (22) travel heel to toe",
        f"{_range(pm_travel, '{:.3f}')} m; from hop 4 {_range(pm_travel[3:], '{:.3f}')} m; "
        f"least in hop {int(np.argmin(pm_travel)) + 1}",
    )
    _line(
        "CoP travel heel to toe",
        f"{_range(cop_travel, '{:.3f}')} m; from hop 4 {_range(cop_travel[3:], '{:.3f}')} m; "
        f"median {np.median(cop_travel):.4f} m; least in hop {int(np.argmin(cop_travel)) + 1}",
    )

    # -- eq. (22), every stance step
    pm_rel = s.pm - result.ankle[:, 0]
    _line("eq. (22) about the ankle, every stance step", _range(pm_rel[st]) + " m")
    per_stance = np.array([s.pm_margin[s.of(n)].min() for n in range(1, len(s.start) + 1)])
    worst = int(np.argmin(per_stance)) + 1
    k = s.of(worst)
    kk = k[np.argmin(s.pm_margin[k])]
    heel_side = (
        s.pm[kk] - result.contact_points[kk, 0, 0] < result.contact_points[kk, 1, 0] - s.pm[kk]
    )
    first, later = first_to_land(result, s, worst)
    _line(
        f"hop {worst}'s landing",
        f"{first} first, the other point {later} steps later (step {later + 1} of contact)",
    )
    _line(
        "eq. (22) smallest margin",
        f"{_mm(per_stance.min())} in hop {worst}, step {round(s.since[kk] / dt) + 1} of "
        f"contact, {'heel' if heel_side else 'toe'} side; hop 1 {_mm(per_stance[0])}, "
        f"hop 2 {_mm(per_stance[1])}, hop 3 on {_mm(per_stance[2:].min())}",
    )
    at_slap = 0
    for n in range(1, len(s.start) + 1):
        k = s.of(n)
        step = int(np.argmin(s.pm_margin[k]))
        at_slap += step == first_to_land(result, s, n)[1] and landings[n - 1][0] != "both"
    _line(
        "stances whose smallest eq. (22) margin is at the step the second point lands",
        f"{at_slap} of {len(s.start)}",
    )
    late = st & (s.since >= 0.02)
    _line(
        "eq. (22) from 20 ms after touchdown",
        f"{_range(pm_rel[late])} m, smallest margin {_mm(s.pm_margin[late].min())}",
    )
    carried = (result.hip_acceleration[st, 1] + g) / g
    _line("point mass's load (zddot + g) / g, lowest in stance", f"{carried.min():.3f}")
    first_contact = np.flatnonzero(loaded[1:] & ~loaded[:-1])  # the sample before each contact
    foot = np.hypot(result.v[first_contact, 0], result.v[first_contact, 1])
    hip = np.hypot(result.hip_velocity[first_contact, 0], result.hip_velocity[first_contact, 1])
    ratio = foot / hip
    _line(
        "foot speed / hip speed before contact",
        f"{_range(ratio[1:], '{:.3f}')} from hop 2 (hop 1: {ratio[0]:.3f})",
    )

    # -- torques (Fig. 7), CoM (Fig. 6)
    peak = np.abs(result.tau).max(axis=0)
    knee_later = np.abs(result.tau[result.t > hops[0].liftoff_time, 1]).max()
    t_knee = result.t[int(np.argmax(np.abs(result.tau[:, 1])))]
    _line(
        "peak torques ankle / knee / hip",
        f"{peak[0]:.1f} / {peak[1]:.1f} / {peak[2]:.1f} N m (knee's at t = {t_knee:.4f} s, "
        f"hop 1's stance; after hop 1's lift-off {knee_later:.1f} N m)",
    )
    gap = np.linalg.norm(result.com - result.hip, axis=1)
    _line("CoM to hip, largest distance", f"{gap.max() * 100:.2f} cm")

    # -- docs/control.md
    weight = result.record.total_mass * g
    sel = (s.label >= 2) & (s.since >= 0.02) & (result.spring_force[:, 1] >= 0.3 * weight)
    sel &= np.isfinite(result.zmp_point_mass)
    f = result.spring_force[sel]
    commanded = result.hip[sel, 0] - f[:, 0] * result.hip[sel, 1] / f[:, 1]
    off = np.abs(result.zmp_point_mass[sel] - commanded)
    _line(
        "eq. (22) to the commanded p, from hop 2, 20 ms after touchdown, spring >= 0.3 W",
        f"median {_mm(np.median(off))}, largest {off.max() * 100:.2f} cm",
    )
    dec = result.phase == 2
    stiffness = [result.spring_stiffness[s.of(n)][dec[s.of(n)]] for n in range(1, len(s.start) + 1)]
    last = np.concatenate(stiffness[-10:])
    _line(
        "decompression stiffness, first hops / last 10 stances",
        " ".join(f"{x[0]:.0f}" for x in stiffness[:5] if x.size)
        + f" N/m / {_range(last, '{:.0f}')} N/m",
    )
    q = result.q
    pitch = q[:, 2] + q[:, 3] + q[:, 4] + q[:, 5]
    _line(
        "body pitch",
        f"{_range(pitch, '{:+.3f}')} rad; from hop 4 {_range(pitch[s.label >= 4], '{:+.3f}')} rad",
    )
    fx = result.contact_force[:, :, 0]
    slipping = np.count_nonzero(result.contact_mode[st] == 2)

    def friction_used(away: float) -> str:
        """Largest |f_x| / f_z at a point bearing 0.1 W, ``away`` from touchdown and lift-off."""
        keep = st & (s.since >= away)
        for n in range(1, len(s.start) + 1):
            k = s.of(n)
            keep[k[result.t[k] > result.t[k[-1]] - away]] = False
        worst = []
        for i, name in enumerate(("heel", "toe")):
            ok = keep & (fz[:, i] >= 0.1 * weight)
            used = np.abs(fx[ok, i]) / fz[ok, i]
            j = int(np.argmax(used))
            worst.append(
                f"{name} {used[j]:.2f} (hop {s.label[ok][j]}, {s.since[ok][j] * 1e3:.0f} ms in)"
            )
        return ", ".join(worst)

    _line("|f_x| / f_z at a point, 10 ms or more from touchdown and lift-off", friction_used(0.01))
    _line("  20 ms or more", friction_used(0.02))
    _line("  steps with a point slipping in stance", str(slipping))


# --------------------------------------------------------------------------- speeds
def describe_excursions(result: SimResult, s: Stances, indent: str = "    ") -> None:
    """Print where eq. (22) leaves the foot, stance by stance, and its margin elsewhere."""
    out = excursions(result, s)
    n = len(s.start)
    margins = np.array([s.pm_margin[s.of(k)].min() for k in range(1, n + 1)])
    heel_first = [k for k in range(1, n + 1) if first_to_land(result, s, k)[0] == "heel"]
    off_first = [k for k in heel_first if s.pm_margin[s.of(k)[0]] < 0.0]
    print(
        f"{indent}stances landing heel first: {len(heel_first)}, of which eq. (22) is off the "
        f"foot at the first step of contact in {len(off_first)}"
    )
    if not out:
        print(f"{indent}eq. (22) inside at every stance step, smallest margin {_mm(margins.min())}")
        return
    print(f"{indent}eq. (22) off the foot in {len(out)} of {n} stances (stance: steps off,")
    print(f"{indent}  the latest after touchdown, furthest off, which point landed first):")
    tokens = []
    for e in out:
        first, later = e["landing"]
        tokens.append(
            f"{e['stance']}: {e['steps']}, {e['latest_after_touchdown'] * 1e3:.1f} ms, "
            f"{_mm(e['off_by'])} past the {e['side']}, {first} (+{later} steps)"
        )
    shown = tokens if len(tokens) <= MAX_LISTED else [*tokens[:MAX_LISTED], "..."]
    print(textwrap.indent("\n".join(shown), indent + "    "))
    landed = [e["landing"][0] for e in out]
    print(
        f"{indent}landed first: "
        + ", ".join(f"{kind} in {landed.count(kind)}" for kind in sorted(set(landed)))
    )
    worst = max(out, key=lambda e: e["off_by"])
    print(
        f"{indent}furthest off: {_mm(worst['off_by'])} in stance {worst['stance']}; at most "
        f"{max(e['steps'] for e in out)} steps in a stance, the latest "
        f"{max(e['latest_after_touchdown'] for e in out) * 1e3:.1f} ms after touchdown"
    )
    for since in (2, 3, 8):
        later = [e for e in out if e["stance"] >= since]
        if later:
            w = max(later, key=lambda e: e["off_by"])
            print(
                f"{indent}from stance {since}: off in {len(later)} of {n - since + 1} stances, "
                f"by up to {_mm(w['off_by'])} (stance {w['stance']})"
            )
        else:
            print(
                f"{indent}from stance {since}: inside at every step, smallest margin "
                f"{_mm(margins[since - 1 :].min())}"
            )


def section_speeds() -> None:
    """The same gains at other desired speeds."""
    print("speeds (20 s each, every step logged):")
    for speed in (0.0, 0.25, 0.5, 1.0, 1.5):
        result, metrics = run({"controller.desired_speed": speed})
        s = stances(result)
        v = metrics.mean_speeds
        last = v[-10:]
        cop_inside = bool(np.all(s.cop_margin[s.stance] >= 0.0))
        print(
            f"  {speed:.2f} m/s: last 10 hops {last.mean():+.4f} (range {last.min():+.4f} to "
            f"{last.max():+.4f}); all within 0.1 from hop {metrics.hops_to_reach(speed, 0.1)}, "
            f"0.05 from hop {metrics.hops_to_reach(speed, 0.05)}; {len(v)} hops "
            f"({result.status}); {len(s.start)} stances; CoP inside at every step: {cop_inside}"
        )
        describe_excursions(result, s)


# --------------------------------------------------------------------------- literal
def section_literal() -> None:
    """The paper's literal stance law."""
    result, metrics = run(
        {"controller.zmp_control": False, "controller.spring_preload": 0.0, "sim.duration": 8.0}
    )
    st = result.phase != 0
    travel = np.array([h.zmp_travel for h in metrics.hops])
    cop = result.zmp_cop - result.ankle[:, 0]
    print(f"literal stance law (8 s): {result.status}, {len(metrics.hops)} hops")
    _line("|tau_1| in stance, largest", f"{np.abs(result.tau[st, 0]).max():.1e} N m")
    _line(
        "CoP travel per stance",
        f"{_range(travel, '{:+.4f}')} m (from hop 4 {_range(travel[3:], '{:+.4f}')} m)",
    )
    weight = result.record.total_mass * result.record.gravity
    loaded = st & (result.contact_force[:, :, 1].sum(axis=1) >= 0.1 * weight)
    _line("CoP about the ankle, loaded stance", _range(cop[loaded], "{:+.4f}") + " m")


# --------------------------------------------------------------------------- landing
def section_landing() -> None:
    """The paper's run with no landing match."""
    result, _ = run({"flight_plan.landing_match": 0.0})
    loaded = result.contact_force[:, :, 1].sum(axis=1) > 0.0
    first = np.flatnonzero(loaded[1:] & ~loaded[:-1])
    foot = np.hypot(result.v[first, 0], result.v[first, 1])
    hip = np.hypot(result.hip_velocity[first, 0], result.hip_velocity[first, 1])
    ratio = foot[1:] / hip[1:]
    print(f"no landing match: {result.status}")
    _line("foot speed / hip speed before contact, from hop 2", _range(ratio, "{:.3f}"))


# --------------------------------------------------------------------------- sensitivity
def section_sensitivity() -> None:
    """Eq. (22) at the impact steps with one setting changed."""
    z0 = list(get_scenario("paper").initial.q)
    variants: list[tuple[str, dict[str, Any]]] = [
        ("mu = 0.6", {"ground.friction_coefficient": 0.6}),
        ("z = 0.45 m", {"initial.q": [*z0[:1], 0.45, *z0[2:]]}),
        ("z = 0.55 m", {"initial.q": [*z0[:1], 0.55, *z0[2:]]}),
        ("dt = 5e-5 s", {"sim.dt": 5e-5}),
        (
            "linearly implicit, dt = 5e-4 s",
            {
                "sim.integrator": "linearly_implicit_euler",
                "sim.dt": 5e-4,
                "sim.control_period": 5e-4,
            },
        ),
        (
            "linearly implicit, dt = 1e-3 s",
            {
                "sim.integrator": "linearly_implicit_euler",
                "sim.dt": 1e-3,
                "sim.control_period": 1e-3,
            },
        ),
    ]
    print("sensitivity (the paper's run, one setting changed):")
    for name, overrides in variants:
        result, metrics = run(overrides)
        s = stances(result)
        print(
            f"  {name}: {result.status}; within 0.1 m/s from hop "
            f"{metrics.hops_to_reach(1.0, 0.1)}; {len(s.start)} stances"
        )
        describe_excursions(result, s)


SECTIONS: dict[str, Callable[[], None]] = {
    "paper": section_paper,
    "speeds": section_speeds,
    "literal": section_literal,
    "landing": section_landing,
    "sensitivity": section_sensitivity,
}


def main(argv: list[str] | None = None) -> int:
    """Print the figures of the sections asked for (all by default)."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--only",
        default=",".join(SECTIONS),
        help="comma-separated sections: " + ", ".join(SECTIONS),
    )
    args = parser.parse_args(argv)
    names = [n.strip() for n in args.only.split(",") if n.strip()]
    unknown = [n for n in names if n not in SECTIONS]
    if unknown:
        parser.error(
            f"--only: unknown section(s) {', '.join(unknown)}; known: {', '.join(SECTIONS)}"
        )
    for name in names:
        SECTIONS[name]()
    return 0


if __name__ == "__main__":
    sys.exit(main())
