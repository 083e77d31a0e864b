"""The ground's shape: a profile as a polyline, and where a foot point meets it.

A :class:`~hopperpin.params.GroundProfile` becomes a polyline (:func:`polyline`): vertices
in non-decreasing x, with vertical faces where steps are, the solid below; beyond its ends
the first and last segments go on as straight lines.

:meth:`Terrain.locate` gives, for a point, the surface feature the contact law of eqs.
(1)-(5) acts along (docs/terrain.md):

* the point's signed distance to the surface along the feature's outward normal n (the
  law's height), and the tangent t = (n_z, -n_x) (the law's x);
* above the surface, the feature is the nearest point of the polyline: inside a segment
  its normal is the segment's; at a vertex (the edge of a step) it is the direction from
  the vertex to the point, a rounded corner of zero radius;
* below the surface (pressing into the ground), it is the face the point is least deep
  behind among those whose span it lies in: the one it most likely came through; at a
  concave corner (the foot of a step) that is the shallower penetration.

For the flat profile this is n = (0, 1), t = (1, 0) and the distance is the point's height,
so the law is the paper's, bit for bit. The compiled engine's ``src/world/terrain.hpp`` performs
the same operations.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from hopperpin import seam
from hopperpin.exceptions import ParameterError
from hopperpin.params import PROFILE_KINDS, GroundProfile

#: Segments within this x distance of a point are searched for its feature [m] (declared
#: in :mod:`hopperpin.seam`).
SEARCH_MARGIN = seam.SEARCH_MARGIN


def _flat(profile: GroundProfile) -> tuple[list[float], list[float]]:
    return [-1.0, 1.0], [0.0, 0.0]


def _slope(profile: GroundProfile) -> tuple[list[float], list[float]]:
    s = profile.start
    return [s - 1.0, s, s + 1.0], [0.0, 0.0, math.tan(profile.angle)]


def _steps(profile: GroundProfile) -> tuple[list[float], list[float]]:
    if not profile.steps:
        return _flat(profile)
    xs, zs = [profile.steps[0][0] - 1.0], [0.0]
    height = 0.0
    for x, h in profile.steps:
        xs += [x, x]
        zs += [height, h]
        height = h
    xs.append(profile.steps[-1][0] + 1.0)
    zs.append(height)
    return xs, zs


def _rough(profile: GroundProfile) -> tuple[list[float], list[float]]:
    # Knots every wavelength from start over length, 0 at both ends.
    n = max(1, round(profile.length / profile.wavelength))
    rng = np.random.default_rng(profile.seed)
    heights = rng.uniform(-profile.amplitude, profile.amplitude, n + 1)
    heights[0] = heights[-1] = 0.0
    xs = [profile.start - 1.0] + [profile.start + k * profile.wavelength for k in range(n + 1)]
    xs.append(xs[-1] + 1.0)
    return xs, [0.0, *heights.tolist(), 0.0]


#: Each profile kind of :data:`hopperpin.params.PROFILE_KINDS` -> its polyline's builder.
#: A new kind is its builder here and its name (with its fields) in ``GroundProfile``.
PROFILE_BUILDERS: dict[str, Callable[[GroundProfile], tuple[list[float], list[float]]]] = {
    "flat": _flat,
    "slope": _slope,
    "steps": _steps,
    "rough": _rough,
}


def polyline(profile: GroundProfile) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The profile's vertices (x, z) [m], in non-decreasing x.

    Raises:
        ParameterError: A profile kind that has no builder in :data:`PROFILE_BUILDERS`.
    """
    builder = PROFILE_BUILDERS.get(profile.kind)
    if builder is None:
        raise ParameterError(
            f"GroundProfile.kind = {profile.kind!r}: no polyline is built for this kind "
            f"(built: {', '.join(PROFILE_BUILDERS)})",
            field="ground.profile.kind",
            value=profile.kind,
        )
    xs, zs = builder(profile)
    return tuple(xs), tuple(zs)


class Contact(NamedTuple):
    """Where a point meets the ground: its signed distance [m] along the outward normal
    (n_x, n_z) from the point (c_x, c_z) of the surface."""

    distance: float
    n_x: float
    n_z: float
    c_x: float
    c_z: float


class Terrain:
    """A profile ready to be queried.

    Args:
        profile: The ground's shape.
    """

    def __init__(self, profile: GroundProfile) -> None:
        self.profile = profile
        self.xs, self.zs = polyline(profile)
        n = len(self.xs) - 1
        # Per segment: its unit tangent and outward normal, length, x span.
        self._segments = []
        for i in range(n):
            dx, dz = self.xs[i + 1] - self.xs[i], self.zs[i + 1] - self.zs[i]
            length = math.sqrt(dx * dx + dz * dz)
            tx, tz = dx / length, dz / length
            self._segments.append((tx, tz, -tz, tx, length))
        self._upper = [max(self.xs[i], self.xs[i + 1]) for i in range(n)]

    @property
    def is_flat(self) -> bool:
        """True if the surface is z = 0 everywhere (the paper's floor)."""
        return not any(self.zs)

    def section(self, x_lo: float, x_hi: float) -> tuple[np.ndarray, np.ndarray]:
        """The surface over [x_lo, x_hi], as the polyline's vertices there and its two ends.

        The vertices are in non-decreasing x, a vertical face as two vertices at one x;
        beyond the polyline's ends its end segments go on (:meth:`height`). A face at an
        end of the span keeps both of its vertices.

        Returns:
            x and z of the vertices [m], shape (n,) each, n >= 2.

        Raises:
            ValueError: x_hi is not above x_lo, or either is not finite.
        """
        if not (math.isfinite(x_lo) and math.isfinite(x_hi) and x_hi > x_lo):
            raise ValueError(f"the span [{x_lo!r}, {x_hi!r}] is not a finite interval")
        i = bisect.bisect_left(self.xs, x_lo)
        j = bisect.bisect_right(self.xs, x_hi)
        xs, zs = list(self.xs[i:j]), list(self.zs[i:j])
        if not xs or xs[0] > x_lo:
            xs.insert(0, x_lo)
            zs.insert(0, self.height(x_lo))
        if xs[-1] < x_hi:
            xs.append(x_hi)
            zs.append(self.height(x_hi))
        return np.array(xs, dtype=float), np.array(zs, dtype=float)

    def height(self, x: float) -> float:
        """The surface's height at x [m] (at a vertical face: the lower side's)."""
        xs, zs = self.xs, self.zs
        i = min(max(bisect.bisect_right(xs, x) - 1, 0), len(xs) - 2)
        while xs[i + 1] == xs[i] and i + 1 < len(xs) - 1:
            i += 1
        return zs[i] + (zs[i + 1] - zs[i]) * (x - xs[i]) / (xs[i + 1] - xs[i])

    def locate(self, x: float, z: float) -> Contact:
        """The feature the contact law acts along at point (x, z) (see the module docstring)."""
        xs, zs, segs = self.xs, self.zs, self._segments
        last = len(segs) - 1
        first = bisect.bisect_left(self._upper, x - SEARCH_MARGIN)
        first = min(first, last)
        inside = z < self.height(x)
        best: Contact | None = None
        best_key = -math.inf
        i = first
        while i <= last and xs[i] <= x + SEARCH_MARGIN:
            tx, tz, nx, nz, length = segs[i]
            ax, az = xs[i], zs[i]
            px, pz = x - ax, z - az
            s = px * tx + pz * tz
            lo = -math.inf if i == 0 else 0.0
            hi = math.inf if i == last else length
            if inside:
                if lo <= s <= hi:
                    h = px * nx + pz * nz
                    if h > best_key:
                        best_key = h
                        best = Contact(h, nx, nz, ax + s * tx, az + s * tz)
            else:
                s = min(max(s, lo), hi)
                cx, cz = ax + s * tx, az + s * tz
                dx, dz = x - cx, z - cz
                d = math.sqrt(dx * dx + dz * dz)
                if -d > best_key:
                    best_key = -d
                    if lo < s < hi or d == 0.0:
                        best = Contact(dx * nx + dz * nz, nx, nz, cx, cz)
                    else:
                        best = Contact(d, dx / d, dz / d, cx, cz)
            i += 1
        if best is None:  # deep in a corner: the surface below the point
            h = self.height(x)
            return Contact(z - h, 0.0, 1.0, x, h)
        return best


if set(PROFILE_BUILDERS) != set(PROFILE_KINDS):  # pragma: no cover - a broken build
    raise ImportError(
        "hopperpin.world.terrain builds the profile kinds "
        f"{sorted(PROFILE_BUILDERS)} but GroundProfile declares {sorted(PROFILE_KINDS)}"
    )
