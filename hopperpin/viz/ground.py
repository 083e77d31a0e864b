"""The ground as the 3-D view draws it: the profile's solid, and the ticks on its surface.

The run's ground profile (:class:`hopperpin.world.terrain.Terrain`) is a polyline in the x-z
plane with the solid below it. The view draws that solid over a span of x, extruded
across the view's depth (world y) to :data:`GROUND_WIDTH`: one triangle mesh
(:func:`solid_mesh`) whose top is the polyline, a vertical face where a step is, and
whose front, back, ends and bottom close it, so that it looks right from any side the
mouse turns the view to. The top faces have vertices of their own, so that each
segment is shaded flat, as the polyline is; the front and back faces, each one plane,
share theirs.

A tick every :data:`TICK_SPACING` lies on the surface, turned to its slope
(:func:`tick_placements`), so that forward motion shows. This module is plain numpy;
:mod:`hopperpin.viz.scene` hands the mesh and the ticks to meshcat.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from hopperpin.world.terrain import Terrain

#: Extent of the ground across the view, along world y [m].
GROUND_WIDTH = 0.8
#: Thickness of the flat floor, and of the solid below the lowest point of a profile [m].
GROUND_THICKNESS = 0.02
#: The drawn surface lies this far below the profile, so that the ticks on it show [m].
SURFACE_DROP = 1.0e-4
#: Distance between two ticks [m].
TICK_SPACING = 0.5
#: At most this many ticks are drawn.
MAX_TICKS = 400
#: Colour of the ground's walkable top, as 0xRRGGBB (also the MJCF export's ground).
GROUND_COLOR = 0xBDBDBD
#: Colour of a ground profile's vertical faces, sides and bottom, as 0xRRGGBB.
GROUND_SIDE_COLOR = 0x8C8C8C
#: Colour of the ticks, as 0xRRGGBB.
TICK_COLOR = 0x606060


class GroundMesh(NamedTuple):
    """A triangle mesh of the ground's solid."""

    #: Vertex positions, shape (m, 3) [m].
    vertices: np.ndarray
    #: Triangles as vertex indices, shape (k, 3), counter-clockwise seen from outside (the
    #: normal points out of the solid).
    faces: np.ndarray
    #: Per vertex, True on the top's sloped segments, False on its vertical faces and on the
    #: sides, ends and bottom, shape (m,).
    walkable: np.ndarray


def solid_mesh(xs: np.ndarray, zs: np.ndarray) -> GroundMesh:
    """The solid below the polyline (xs, zs), extruded over y in +- GROUND_WIDTH / 2.

    Its top is the polyline, :data:`SURFACE_DROP` lower; its bottom is
    :data:`GROUND_THICKNESS` below the lowest vertex.

    Args:
        xs: Vertex x [m], non-decreasing (a vertical face: two vertices at one x), n >= 2.
        zs: Vertex z [m].
    """
    xs = np.asarray(xs, dtype=float)
    zs = np.asarray(zs, dtype=float) - SURFACE_DROP
    n = xs.size
    w = 0.5 * GROUND_WIDTH
    bottom = float(zs.min()) - GROUND_THICKNESS
    vertices: list[np.ndarray] = []
    faces: list[np.ndarray] = []
    walkable: list[np.ndarray] = []
    count = 0

    def add(points: np.ndarray, triangles: np.ndarray, walk: np.ndarray | bool = False) -> None:
        nonlocal count
        vertices.append(points)
        faces.append(triangles + count)
        walkable.append(np.broadcast_to(walk, len(points)))
        count += len(points)

    # The top: per segment a quad (x0, -w) (x1, -w) (x1, w) (x0, w) with its own vertices.
    seg = np.arange(n - 1)
    top = np.empty((n - 1, 4, 3))
    top[:, :, 0] = np.stack([xs[:-1], xs[1:], xs[1:], xs[:-1]], axis=1)
    top[:, :, 1] = (-w, -w, w, w)
    top[:, :, 2] = np.stack([zs[:-1], zs[1:], zs[1:], zs[:-1]], axis=1)
    quads = 4 * seg[:, None] + np.arange(4)
    add(
        top.reshape(-1, 3),
        np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]]),
        np.repeat(xs[1:] > xs[:-1], 4),
    )

    # Front (y = -w) and back (y = +w): vertex i on the surface, n + i below it at the bottom.
    sloped = seg[xs[1:] > xs[:-1]]  # a vertical face bounds no area in these planes
    for y, front in ((-w, True), (w, False)):
        side = np.concatenate(
            [np.c_[xs, np.full(n, y), zs], np.c_[xs, np.full(n, y), np.full(n, bottom)]]
        )
        a, b, c, d = sloped, sloped + n, sloped + 1 + n, sloped + 1
        tris = [np.c_[a, b, c], np.c_[a, c, d]] if front else [np.c_[a, c, b], np.c_[a, d, c]]
        add(side, np.concatenate(tris))

    # Bottom (normal -z) and the two ends (normals -x and +x).
    x0, x1, z0, z1 = xs[0], xs[-1], zs[0], zs[-1]
    quad = np.array([[0, 1, 2], [0, 2, 3]])
    add(np.array([[x0, -w, bottom], [x0, w, bottom], [x1, w, bottom], [x1, -w, bottom]]), quad)
    add(np.array([[x0, -w, bottom], [x0, -w, z0], [x0, w, z0], [x0, w, bottom]]), quad)
    add(np.array([[x1, -w, bottom], [x1, w, bottom], [x1, w, z1], [x1, -w, z1]]), quad)
    return GroundMesh(np.concatenate(vertices), np.concatenate(faces), np.concatenate(walkable))


def surface_point(xs: np.ndarray, zs: np.ndarray, x: float) -> tuple[float, float]:
    """Height [m] and slope angle [rad] of the polyline (xs, zs) at x.

    On a vertical face, its top and the slope of the segment there; at a kink, the
    segment's on the left. Beyond the ends, the end segment's line.
    """
    xs, zs = np.asarray(xs, dtype=float), np.asarray(zs, dtype=float)
    last = xs.size - 2
    lo = min(max(int(np.searchsorted(xs, x, side="left")) - 1, 0), last)
    hi = min(max(int(np.searchsorted(xs, x, side="right")) - 1, 0), last)
    best: tuple[float, float] | None = None
    for i in range(lo, hi + 1):
        dx = xs[i + 1] - xs[i]
        if dx <= 0.0:
            continue
        z = float(zs[i] + (zs[i + 1] - zs[i]) * (x - xs[i]) / dx)
        if best is None or z > best[0]:
            best = (z, math.atan2(float(zs[i + 1] - zs[i]), float(dx)))
    if best is None:  # beyond an end, past a face: the nearest sloped segment's line
        sloped = np.flatnonzero(np.diff(xs) > 0)
        i = int(sloped[0] if x < xs[0] else sloped[-1])
        dx = xs[i + 1] - xs[i]
        z = float(zs[i] + (zs[i + 1] - zs[i]) * (x - xs[i]) / dx)
        best = (z, math.atan2(float(zs[i + 1] - zs[i]), float(dx)))
    return best


def tick_placements(terrain: Terrain, x_lo: float, x_hi: float) -> list[tuple[float, float, float]]:
    """Where the ticks lie: (x [m], z [m], slope angle [rad]) of each, on the surface.

    One every :data:`TICK_SPACING` from x_lo (at most :data:`MAX_TICKS`).
    """
    xs, zs = terrain.section(x_lo, x_hi)
    x_hi = min(x_hi, x_lo + MAX_TICKS * TICK_SPACING)  # a span of 1e300 m: no 1e301 ticks
    ticks = np.arange(x_lo, x_hi + 1e-9, TICK_SPACING)[:MAX_TICKS]
    return [(float(x), *surface_point(xs, zs, float(x))) for x in ticks]


def lowest_ground(terrain: Terrain, x_lo: np.ndarray, x_hi: np.ndarray) -> np.ndarray:
    """The lowest point of the surface over each span [x_lo[i], x_hi[i]] [m].

    A span that is not finite, or empty (x_hi < x_lo), gives NaN.
    """
    lo, hi = np.broadcast_arrays(np.asarray(x_lo, dtype=float), np.asarray(x_hi, dtype=float))
    out = np.full(lo.shape, np.nan)
    for i, (a, b) in enumerate(zip(lo.flat, hi.flat, strict=True)):
        if not (math.isfinite(a) and math.isfinite(b)) or b < a:
            continue
        out.flat[i] = terrain.section(a, b)[1].min() if b > a else terrain.height(a)
    return out
