"""The hopper's return map at the apex: its noise, the step, the decay, the alternation.

Prints the figures of the "hopper's return map" part of docs/stability.md:

* ``noise``: the map's noise at the periodic gait, per coordinate: the spread of F over
  8 tick phases, and the roughness of F along random lines through it (the residual of a
  quartic fit); the rank of the noise; what the acceleration carried in the template
  does; the roughness along z with the physics step, and then also the controller's
  period, refined to 1e-5 s (where the noise comes from);
* ``steps``: the multipliers at difference steps from 0.01 to 0.08 of the scales;
* ``decay``: a perturbation of 0.1 of the scales along the dominant mode, and one in a
  random direction, run for 25 hops by the ordinary engine (both signs);
* ``alternation``: the paper's run for 60 s from its initial state: the per-hop mean
  speed's alternation and the dominant mode's amplitude, their decay, the level at which
  the decay stops;
* ``gains``: the dominant multiplier at other placement gains, speeds and apex heights,
  and which coordinates its mode moves.

Usage (from the repository root; about 2 minutes)::

    python -m benchmarks.gait_study
    python -m benchmarks.gait_study --only noise,steps
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

if __package__ in (None, ""):  # run as a script: make the repository importable
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hopperpin import get_scenario, load_model
from hopperpin.analysis.apex_map import ApexMap, settle
from hopperpin.analysis.floquet import floquet_multipliers
from hopperpin.analysis.gait import DEFAULT_STEP, gait_stability
from hopperpin.engine.compiled import CompiledBatch

SECTIONS = ("noise", "steps", "decay", "alternation", "gains")


def _setup() -> dict[str, Any]:
    hopper = load_model()
    cfg = get_scenario("paper")
    gait = gait_stability(cfg, hopper)
    apexes = settle(cfg, hopper)
    apex_map = ApexMap(cfg, hopper, apexes[-1])
    return {"hopper": hopper, "cfg": cfg, "gait": gait, "apexes": apexes, "map": apex_map}


def _roughness(apex_map: ApexMap, x: np.ndarray, direction: np.ndarray, reach: float) -> Any:
    """Residual standard deviation of a quartic fit of F along x + s direction, |s| <= reach,
    41 points, per coordinate."""
    s = np.linspace(-1.0, 1.0, 41)
    values = apex_map(x + reach * s[:, None] * direction[None, :])
    basis = np.vander(s, 5)
    coef, *_ = np.linalg.lstsq(basis, values, rcond=None)
    residual = values - basis @ coef
    return np.std(residual, axis=0) * math.sqrt(41 / 36)


def noise(ctx: dict[str, Any]) -> None:
    gait, apex_map, cfg, hopper = ctx["gait"], ctx["map"], ctx["cfg"], ctx["hopper"]
    s, x = apex_map.scales, gait.fixed_point
    samples = apex_map.phase_samples(x, 8)
    phase = np.std(samples, axis=0, ddof=1)
    rng = np.random.default_rng(2)
    rough = np.zeros(s.size)
    for _ in range(4):
        d = rng.standard_normal(s.size)
        rough = np.maximum(rough, _roughness(apex_map, x, d / np.linalg.norm(d) * s, 0.01))
    print("The map's noise at the periodic gait (8 tick phases; 4 random lines of +-0.01 of")
    print("the scales, 41 points, quartic fit):")
    print(
        f"  {'coordinate':<18} {'scale':>7} {'phase sd':>10} {'rel':>9} {'line sd':>10} {'rel':>9}"
    )
    for j, name in enumerate(apex_map.names):
        print(
            f"  {name:<18} {s[j]:>7.2g} {phase[j]:>10.2e} {phase[j] / s[j]:>9.1e} "
            f"{rough[j]:>10.2e} {rough[j] / s[j]:>9.1e}"
        )
    print(f"  largest relative: phases {np.max(phase / s):.2e}, lines {np.max(rough / s):.2e}")
    sv = np.linalg.svd((samples - samples.mean(axis=0)) / s, compute_uv=False)
    print(f"  singular values of the phase spread (scaled): {np.array2string(sv, precision=2)}")
    other = ApexMap(cfg, hopper, replace(apex_map.template, a=ctx["apexes"][-5].a))
    moved = np.max(np.abs(other(x) - apex_map(x)) / s)
    print(f"  acceleration of another apex in the template: F moves by {moved:.1e} of the scales")
    direction = np.zeros(s.size)
    direction[0] = 1e-4  # z, +-0.1 mm
    print("  roughness along z (+-0.1 mm), largest relative to the scales:")
    for dt, period in ((1e-4, 1e-4), (1e-5, 1e-4), (1e-5, 1e-5)):
        fine = cfg.with_overrides({"sim.dt": dt, "sim.control_period": period})
        fine_map = ApexMap(fine, hopper, apex_map.template)
        r = _roughness(fine_map, x, direction, 1.0)
        print(f"    dt = {dt:g} s, control period {period:g} s: {np.max(r / s):.2e}")


def steps(ctx: dict[str, Any]) -> None:
    gait, apex_map = ctx["gait"], ctx["map"]
    y = gait.fixed_point / apex_map.scales
    print("Multipliers at the periodic gait against the difference step (units of the scales):")
    print(
        f"  {'step':>6} {'lambda_1':>9} {'change':>8} {'lambda_2':>18} "
        f"{'|lambda_2|':>10} {'change':>8}"
    )
    for h in (0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.08):
        fl = floquet_multipliers(apex_map.scaled(), y, batch=True, step=h)
        change = np.abs(fl.multipliers - fl.multipliers_halved)
        lam2 = complex(fl.multipliers[1])
        print(
            f"  {h:>6.2f} {fl.multipliers[0].real:>+9.4f} {change[0]:>8.1e} "
            f"{lam2.real:>+9.4f}{lam2.imag:>+8.4f}i {abs(lam2):>10.4f} {change[1]:>8.1e}"
        )
    print(f"  reported at the default step {DEFAULT_STEP:g}: {gait.message}")


def _continuous(ctx: dict[str, Any], starts: list[np.ndarray], seconds: float) -> np.ndarray:
    cfg, hopper, apex_map = ctx["cfg"], ctx["hopper"], ctx["map"]
    batch = CompiledBatch(hopper, cfg.sim)
    for x in starts:
        batch.set_state(batch.add(cfg.build_controller(hopper), cfg.ground), apex_map.state(x))
    batch.run(None, steps=round(seconds / cfg.sim.dt))
    runs = [np.array([apex_map.reduce(a) for a in batch.apexes(i)]) for i in range(len(starts))]
    hops = min(len(r) for r in runs)
    return np.array([r[:hops] for r in runs])


def decay(ctx: dict[str, Any]) -> None:
    gait, s = ctx["gait"], ctx["map"].scales
    mode = np.real(gait.eigenvectors[:, 0])
    mode = mode / np.linalg.norm(mode / s)
    left = np.real(gait.left_eigenvectors[0])
    d = np.random.default_rng(3).standard_normal(s.size)
    d = d / np.linalg.norm(d) * s
    x, eps = gait.fixed_point, 0.1
    runs = _continuous(ctx, [x + eps * mode, x - eps * mode, x + eps * d, x - eps * d], 10.0)
    print(f"A perturbation of {eps:g} of the scales, both signs, 25 hops of the ordinary engine;")
    print(f"lambda_1 = {gait.dominant.real:+.4f} +- {gait.dominant_accuracy:.2g}:")
    for label, first in (("along the dominant mode", 0), ("in a random direction", 2)):
        odd = 0.5 * (runs[first] - runs[first + 1])
        amplitude = odd @ left
        k = np.arange(1, 21)
        fit = math.exp(np.polyfit(k, np.log(np.abs(amplitude[k])), 1)[0])
        ratios = amplitude[1:21] / amplitude[:20]
        norms = np.linalg.norm(odd / s, axis=1)
        nfit = math.exp(np.polyfit(np.arange(8, 25), np.log(norms[8:25]), 1)[0])
        print(f"  {label}: amplitude on the mode, hop 1 / start {amplitude[0] / eps:+.4f}")
        print(
            f"    successive ratios, hops 1-20: {ratios.min():+.4f} .. {ratios.max():+.4f}; "
            f"fitted decay {fit:.4f}; the whole deviation's norm, hops 8-24: {nfit:.4f}"
        )


def alternation(ctx: dict[str, Any]) -> None:
    gait, hopper, apex_map = ctx["gait"], ctx["hopper"], ctx["map"]
    cfg = get_scenario("paper").with_overrides({"sim.duration": 60.0, "sim.log_every": 10**9})
    speeds = cfg.run(hopper).hops["mean_speed"]
    apexes = settle(cfg, hopper)
    left = np.real(gait.left_eigenvectors[0])
    p = (np.array([apex_map.reduce(a) for a in apexes]) - gait.fixed_point) @ left
    lam = abs(gait.dominant)
    print(f"The paper's run, 60 s from its initial state ({len(speeds)} hops):")
    print("  hop  mean speed [m/s]  mode amplitude")
    for k in (5, 10, 20, 30, 39, 40, 41, 50, 60, 80, 100, 150):
        print(f"  {k:>3}  {speeds[k - 1]:.6f}          {p[k - 1]:+.2e}")
    alt = np.abs(np.diff(speeds))
    for a, b in ((10, 40), (20, 50)):
        k = np.arange(a, b)
        fit_v = math.exp(np.polyfit(k, np.log(alt[k]), 1)[0])
        fit_p = math.exp(np.polyfit(k, np.log(np.abs(p[k])), 1)[0])
        flips = np.mean(np.sign(p[k[1:]]) == -np.sign(p[k[:-1]]))
        print(
            f"  hops {a}-{b}: |v_(k+1) - v_k| decays by {fit_v:.4f} per hop, the mode's "
            f"amplitude by {fit_p:.4f}, its sign flips at {flips:.0%} of the hops "
            f"(|lambda_1| = {lam:.4f} +- {gait.dominant_accuracy:.2g})"
        )
    print(
        f"  hop 40: v = {speeds[39]:.4f}, hop 41: {speeds[40]:.4f}; half the alternation "
        f"{0.5 * alt[39]:.1e} m/s; |lambda_1|^30 = {lam**30:.3f} of its size at hop 10 "
        f"({0.5 * alt[9]:.1e} m/s)"
    )
    samples = apex_map.phase_samples(gait.fixed_point, 8)
    per_hop = float(np.sqrt(left @ np.cov(samples.T) @ left))
    print(
        f"  the decay stops at the noise: mode amplitude sd over hops 80-150 "
        f"{np.std(p[80:150]):.1e} (noise per hop on the mode {per_hop:.1e}, "
        f"{per_hop / math.sqrt(1 - lam**2):.1e} if it were independent from hop to hop); "
        f"half the speed alternation there {0.5 * np.mean(alt[80:150]):.1e} m/s"
    )


def gains(ctx: dict[str, Any]) -> None:
    gait, hopper, s = ctx["gait"], ctx["hopper"], ctx["map"].scales
    mode = np.real(gait.eigenvectors[:, 0]) / s
    mode = mode / np.max(np.abs(mode))
    top = np.argsort(-np.abs(mode))[:8]
    print("The dominant mode, in units of the scales (largest components):")
    print("  " + ", ".join(f"{gait.coordinates[j]} {mode[j]:+.2f}" for j in top))
    print("The dominant multipliers at other settings:")
    base = get_scenario("paper")
    for field, values in (
        ("controller.foot_placement_gain", (0.04, 0.08, 0.12)),
        ("controller.desired_speed", (0.5, 1.5)),
        ("controller.apex_height", (0.62, 0.66)),
    ):
        for value in values:
            r = gait_stability(base.with_overrides({field: value}), hopper)
            shown = ", ".join(
                f"{complex(m).real:+.3f}{complex(m).imag:+.3f}i +- {a:.2g}"
                if complex(m).imag
                else f"{complex(m).real:+.3f} +- {a:.2g}"
                for m, a in zip(r.multipliers[:3], r.multiplier_accuracy[:3], strict=True)
            )
            print(f"  {field} = {value:g}: {r.status}: {shown}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default=",".join(SECTIONS), help="comma-separated sections")
    args = parser.parse_args(argv)
    chosen = [c.strip() for c in args.only.split(",") if c.strip()]
    unknown = sorted(set(chosen) - set(SECTIONS))
    if unknown:
        parser.error(f"unknown sections: {', '.join(unknown)}")
    ctx = _setup()
    print(ctx["gait"].message, "\n")
    for name in SECTIONS:
        if name in chosen:
            globals()[name](ctx)
            print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
