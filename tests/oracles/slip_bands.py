"""The spring-mass runner's band of self-stable angles of attack, and independent checks.

Functions for ``tests/analysis/test_stability.py`` that apply :mod:`hopperpin.analysis.stability` to
the apex map of :mod:`slip_reference`, plus two estimates of the multiplier that
do not use it (a tight-tolerance Richardson difference and the decay of a small
perturbation over many strides) and a test for the existence of a fixed point
that does not use Newton. Run as a script, it prints the validation figures of
``docs/stability.md``::

    .venv/bin/python -m tests.oracles.slip_bands
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from hopperpin.analysis.fixed_point import FixedPointResult, find_fixed_point
from hopperpin.analysis.floquet import FloquetResult, floquet_multipliers
from tests.oracles.slip_reference import SpringMassRunner, reference_energy

#: Tolerance on |F(y) - y| [m] for the fixed point; the map at the runner's
#: default rtol = 1e-10 is smooth to about 1e-15 m, far below it.
FIXED_POINT_TOLERANCE = 1e-12


@dataclass(frozen=True)
class Gait:
    """One (stiffness, angle, speed): the runner, its map and what the module found."""

    runner: SpringMassRunner
    energy: float
    fixed_point: FixedPointResult
    floquet: FloquetResult | None

    @property
    def stable(self) -> bool:
        """A fixed point was found and every multiplier has |lambda| < 1."""
        return self.floquet is not None and self.floquet.stable

    @property
    def multiplier(self) -> float:
        """The (real) multiplier of the 1-D apex map, NaN without a fixed point."""
        return math.nan if self.floquet is None else float(self.floquet.multipliers[0].real)


def runner_at(stiffness: float, angle_deg: float, **kwargs) -> SpringMassRunner:
    """The paper's runner with leg stiffness [N/m] and angle of attack [deg]."""
    return SpringMassRunner(stiffness=stiffness, angle_of_attack=math.radians(angle_deg), **kwargs)


def analyse(stiffness: float, angle_deg: float, speed: float = 5.0, *, rtol: float = 1e-10) -> Gait:
    """Fixed point and multiplier of the apex map at the energy of ``speed`` at a 1 m apex."""
    runner = runner_at(stiffness, angle_deg, rtol=rtol, atol=rtol * 1e-2)
    energy = reference_energy(runner, speed)
    apex_map = runner.apex_height_map(energy)
    # Start just above the touchdown height: the stable fixed point is the lower of the two.
    fp = find_fixed_point(
        apex_map, [runner.touchdown_height + 0.05], tolerance=FIXED_POINT_TOLERANCE
    )
    fl = floquet_multipliers(apex_map, fp.x) if fp.success else None
    return Gait(runner, energy, fp, fl)


def band_edge(stiffness: float, inside: float, outside: float, speed: float = 5.0) -> float:
    """Bisect on 'stable' between a stable and an unstable angle [deg] to 0.01 deg."""
    if not analyse(stiffness, inside, speed).stable or analyse(stiffness, outside, speed).stable:
        raise ValueError(f"[{inside}, {outside}] deg does not bracket an edge at k = {stiffness}")
    while abs(inside - outside) > 0.01:
        mid = 0.5 * (inside + outside)
        if analyse(stiffness, mid, speed).stable:
            inside = mid
        else:
            outside = mid
    return 0.5 * (inside + outside)


def smallest_residual(runner: SpringMassRunner, energy: float) -> float:
    """min over apex heights of F(y) - y [m]: > 0 means no fixed point (the fold's side).

    A grid over (touchdown height, 1.3 m), refined by a bounded scalar
    minimisation around the grid's minimum; independent of Newton.
    """
    apex_map = runner.apex_height_map(energy)

    def g(y: float) -> float:
        value = apex_map(np.array([y]))[0] - y
        return value if np.isfinite(value) else math.inf

    ys = np.linspace(runner.touchdown_height + 1e-6, 1.3, 81)
    values = np.array([g(y) for y in ys])
    i = int(np.argmin(values))
    lo, hi = ys[max(i - 1, 0)], ys[min(i + 1, ys.size - 1)]
    best = minimize_scalar(g, bounds=(lo, hi), method="bounded", options={"xatol": 1e-10})
    return float(min(values[i], best.fun))


def independent_fixed_point(runner: SpringMassRunner, energy: float, guess: float) -> float:
    """The fixed point by bracketing (brentq) around ``guess`` [m], without Newton."""
    apex_map = runner.apex_height_map(energy)
    lo = max(guess - 2e-3, runner.touchdown_height + 1e-9)
    return float(
        brentq(lambda y: apex_map(np.array([y]))[0] - y, lo, guess + 2e-3, xtol=1e-15, rtol=1e-15)
    )


def map_noise(apex_map, y: float, spacing: float = 1e-6, points: int = 17) -> float:
    """The standard deviation of the map's values about a quartic fitted over
    ``points`` heights ``spacing`` [m] apart around ``y``: its noise, measured
    without :mod:`hopperpin.analysis.stability` (the fit's own smooth error is below 1e-20 m).
    """
    offsets = spacing * (np.arange(points) - points // 2)
    values = np.array([apex_map(np.array([y + d]))[0] for d in offsets])
    residual = values - np.polyval(np.polyfit(offsets, values, 4), offsets)
    return float(np.sqrt(np.sum(residual**2) / (points - 5)))


def richardson_multiplier(
    stiffness: float,
    angle_deg: float,
    guess: float,
    speed: float = 5.0,
    *,
    rtol: float = 1e-13,
    atol: float = 1e-15,
):
    """The multiplier by Richardson on central differences at 1e-5 and 2e-5 m, with
    its uncertainty, at a brentq fixed point of the map integrated at ``rtol``.

    The uncertainty is twice the change against the same extrapolation at 5e-6 and
    1e-5 m (its truncation) plus two standard deviations of what the map's measured
    noise sigma does to it: (4 d(h) - d(2h)) / 3 with d(h) = (F(y + h) - F(y - h)) / 2h
    has a standard deviation of sigma / h * sqrt(8/9 + 1/72).

    Returns (multiplier, its uncertainty, the fixed point).
    """
    runner = runner_at(stiffness, angle_deg, rtol=rtol, atol=atol)
    energy = reference_energy(runner, speed)
    y_star = independent_fixed_point(runner, energy, guess)
    apex_map = runner.apex_height_map(energy)

    def d(h: float) -> float:
        return (apex_map(np.array([y_star + h]))[0] - apex_map(np.array([y_star - h]))[0]) / (
            2.0 * h
        )

    coarse = (4.0 * d(1e-5) - d(2e-5)) / 3.0
    fine = (4.0 * d(5e-6) - d(1e-5)) / 3.0
    noise = map_noise(apex_map, y_star) / 1e-5 * math.sqrt(8.0 / 9.0 + 1.0 / 72.0)
    return coarse, 2.0 * abs(coarse - fine) + 2.0 * noise, y_star


def decay_multiplier(gait: Gait, delta: float = 1e-6, max_strides: int = 30) -> tuple[float, int]:
    """The multiplier from the decay (or growth) of a perturbation over many strides.

    The map is iterated from y* + delta and from y* - delta (y* by brentq); over
    N strides each deviation is multiplied by about lambda^N, and the geometric
    mean of the two ratios cancels the map's curvature at first order:
    |lambda| = |rho_+ rho_-|^(1 / 2N), with the sign of the first stride's ratio.
    N is the number of strides that keeps |lambda|^N >= 1e-3 (so that the final
    deviation, >= 1e-9 m, stays far above the map's 1e-15 m noise), at most
    ``max_strides``. Returns (multiplier, N).
    """
    runner, energy = gait.runner, gait.energy
    y_star = independent_fixed_point(runner, energy, float(gait.fixed_point.x[0]))
    apex_map = runner.apex_height_map(energy)
    lam = abs(gait.multiplier)
    strides = (
        max_strides if lam >= 1.0 else int(min(max_strides, max(1, math.log(1e-3) / math.log(lam))))
    )
    ratios, first = [], []
    for sign in (1.0, -1.0):
        y = y_star + sign * delta
        for k in range(strides):
            y = float(apex_map(np.array([y]))[0])
            if k == 0:
                first.append((y - y_star) / (sign * delta))
        ratios.append((y - y_star) / (sign * delta))
    magnitude = abs(ratios[0] * ratios[1]) ** (1.0 / (2 * strides))
    return math.copysign(magnitude, first[0]), strides


def main() -> None:
    """Print the band edges, the peak forces and the multiplier comparisons."""
    t0 = time.perf_counter()
    brackets = {
        10e3: (57.5, 59.0),
        15e3: (64.0, 65.0),
        20e3: (67.5, 68.5),
        25e3: (70.0, 70.5),
        30e3: (71.5, 72.5),
    }
    print("Band of stable angles of attack at 5 m/s (m = 80 kg, l0 = 1 m), to 0.01 deg")
    print(" k [kN/m] | lower [deg] | upper [deg] | width | y* mid [m] | peak force mid [N]")
    for k, (a_lo, a_hi) in brackets.items():
        lo = band_edge(k, a_lo, a_lo - 3.0)
        hi = band_edge(k, a_hi, a_hi + 3.0)
        mid = analyse(k, 0.5 * (lo + hi))
        y = float(mid.fixed_point.x[0])
        force = mid.runner.stride(y, mid.runner.apex_speed(y, mid.energy)).peak_force
        print(
            f" {k / 1e3:8.0f} | {lo:11.2f} | {hi:11.2f} | {hi - lo:5.2f} |"
            f" {y:10.4f} | {force:10.0f}"
        )
    print("\nBand at 20 kN/m against speed (0.25 deg scan over 40..85 deg)")
    for speed in (3.0, 4.0, 5.0, 7.0):
        grid = np.arange(40.0, 85.001, 0.25)
        stable = [a for a in grid if analyse(20e3, a, speed).stable]
        text = f"{stable[0]:.2f} .. {stable[-1]:.2f} deg" if stable else "none"
        print(f" {speed:.0f} m/s: {text}")
    print("\nMultiplier at 20 kN/m: module vs Richardson (both rtol 1e-12) vs decay")
    for k, a in ((20e3, 66.5), (20e3, 67.5), (20e3, 68.6), (15e3, 64.0), (30e3, 72.5)):
        gait = analyse(k, a, rtol=1e-12)
        ref, ref_change, _ = richardson_multiplier(
            k, a, float(gait.fixed_point.x[0]), rtol=1e-12, atol=1e-14
        )
        dec, strides = decay_multiplier(gait)
        fl = gait.floquet
        scaled = floquet_multipliers(
            gait.runner.apex_height_map(gait.energy), gait.fixed_point.x, scale=0.05
        )
        scaled_err = abs(float(scaled.multipliers[0].real) - ref)
        print(
            f" k={k / 1e3:.0f} a={a:5.2f}: lambda={gait.multiplier:+.10f}"
            f" accuracy={fl.accuracy:.1e}"
            f" | ref {ref:+.10f} (+-{ref_change:.0e}) err {abs(gait.multiplier - ref):.1e}"
            f" | decay {dec:+.10f} (N={strides}) diff {abs(dec - gait.multiplier):.1e}"
            f" | scale 0.05 m: err {scaled_err:.1e} accuracy {scaled.accuracy:.1e}"
        )
    print(f"\n({time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
