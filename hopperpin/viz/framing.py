"""Where the 3-D view looks: the camera, and how the scene is framed at each time.

The camera stays put, looking at the scene's origin; the scene is shifted and
scaled (uniformly) so that what matters fills the frame:

* vertically, from just below the ground to just above the robot's highest
  point over a window around the time shown ([t - 0.6 s, t + 0.5 s]), averaged
  over t +- 0.4 s so that the view zooms gently (the average window lies inside
  the first, so nothing of the robot is ever cut off). The ground is the lowest
  point of the run's ground profile within half a metre of the hip over the same
  window, averaged the same way, so that where the ground rises or falls (a
  slope, a step) the view rises and falls with it and never cuts it off: the
  flat floor's ground line is z = 0;
* horizontally, the centre follows the hip, which sits ahead of it by up to
  a fifth of the view's height when the robot moves, so that the path it has
  come along shows behind it.
"""

from __future__ import annotations

import math

import numpy as np

from hopperpin.engine.results import SimResult
from hopperpin.viz.ground import lowest_ground
from hopperpin.world.terrain import Terrain

#: The camera's vertical field of view [deg].
CAMERA_FOV = 30.0
#: The camera's distance from the scene's origin [m]; it is in front of the robot
#: (negative world y).
CAMERA_DISTANCE = 3.0
#: The camera's elevation above the scene's origin, seen from it [rad].
CAMERA_ELEVATION = math.radians(7.0)
#: Height the camera sees at the depth of the scene's origin [m].
VISIBLE_HEIGHT = 2.0 * CAMERA_DISTANCE * math.tan(math.radians(CAMERA_FOV) / 2.0)
# The framing: what the view keeps in, in world metres and seconds.
_GROUND_MARGIN = 0.12  # shown below the ground line (the ground's near edge)
_ROBOT_TOP = 0.26  # above the higher of hip and CoM: the body's top edge and a margin
_MIN_VIEW_HEIGHT = 0.9
_TOP_MARGIN = 0.12
_FRAMING_STEP = 0.05  # time grid of the framing
_FRAMING_PAST = 0.6  # the highest point over [t - past, t + future] ...
_FRAMING_FUTURE = 0.5
_FRAMING_SMOOTH = 0.4  # ... averaged over t +- smooth (<= future, so nothing is cut off)
_LEAD = 0.22  # the hip sits this share of the view height ahead of the centre ...
_LEAD_SPEED = 0.3  # ... when it moves at this speed or faster [m/s] ...
_LEAD_WINDOW = 1.0  # ... on average over the seconds before
_GROUND_REACH = 0.5  # the ground within this distance of the hip is kept in view [m]


class Framing:
    """Where the view is centred, and how much the scene is scaled, at each time of a run.

    Args:
        result: The run.
    """

    def __init__(self, result: SimResult) -> None:
        t = np.asarray(result.t, dtype=float)
        top = np.fmax(result.hip[:, 1], result.com[:, 1]) + _ROBOT_TOP
        hip_x = np.asarray(result.hip[:, 0], dtype=float)
        ok = np.isfinite(t) & np.isfinite(top) & np.isfinite(hip_x)
        t, top, hip_x = t[ok], top[ok], hip_x[ok]
        if t.size == 0:
            t, top, hip_x = np.zeros(1), np.full(1, _MIN_VIEW_HEIGHT), np.zeros(1)
        n_bins = int((t[-1] - t[0]) / _FRAMING_STEP) + 1
        self.grid = t[0] + _FRAMING_STEP * np.arange(n_bins)
        bins = np.minimum(((t - t[0]) / _FRAMING_STEP).astype(int), n_bins - 1)
        highest = np.full(n_bins, -np.inf)
        np.maximum.at(highest, bins, top)
        highest = _fill(highest)
        past = round(_FRAMING_PAST / _FRAMING_STEP)
        future = round(_FRAMING_FUTURE / _FRAMING_STEP)
        window = np.array([highest[max(0, j - past) : j + future + 1].max() for j in range(n_bins)])
        smooth = round(_FRAMING_SMOOTH / _FRAMING_STEP)
        terrain = Terrain(result.record.ground.profile)
        if terrain.is_flat:
            ground = np.zeros(n_bins)
        else:
            # The hip's x range in each bin, then over each bin's window, widened by the reach.
            x_lo = np.full(n_bins, np.inf)
            x_hi = np.full(n_bins, -np.inf)
            np.minimum.at(x_lo, bins, hip_x)
            np.maximum.at(x_hi, bins, hip_x)
            x_lo, x_hi = -_fill(-x_lo), _fill(x_hi)
            span = [slice(max(0, j - past), j + future + 1) for j in range(n_bins)]
            lowest = lowest_ground(
                terrain,
                np.array([x_lo[w].min() for w in span]) - _GROUND_REACH,
                np.array([x_hi[w].max() for w in span]) + _GROUND_REACH,
            )
            ground = _moving_mean(lowest, smooth)
        top_of_view = np.maximum(_moving_mean(window, smooth), ground)
        self.height = np.maximum(
            top_of_view - ground + _TOP_MARGIN + _GROUND_MARGIN, _MIN_VIEW_HEIGHT
        )
        self.centre_z = ground - _GROUND_MARGIN + 0.5 * self.height
        # Mean forward speed of the hip over the time before, for where the hip sits:
        # ahead of the centre, so that the path it has come along shows behind it.
        x_grid = np.interp(self.grid, t, hip_x)
        j = np.arange(n_bins)
        before = np.maximum(j - max(1, round(_LEAD_WINDOW / _FRAMING_STEP)), 0)
        span = _FRAMING_STEP * (j - before)
        speed = np.divide(x_grid - x_grid[before], span, out=np.zeros(n_bins), where=span > 0)
        self.lead = _LEAD * self.height * np.clip(speed / _LEAD_SPEED, -1.0, 1.0)

    def at(self, time: float, hip_x: float) -> tuple[float, float, float]:
        """(centre x, centre z, scale) of the view at ``time`` with the hip at ``hip_x``."""
        height = float(np.interp(time, self.grid, self.height))
        centre_x = hip_x - float(np.interp(time, self.grid, self.lead))
        centre_z = float(np.interp(time, self.grid, self.centre_z))
        return centre_x, centre_z, VISIBLE_HEIGHT / height


def _fill(x: np.ndarray) -> np.ndarray:
    """x with each -inf (an empty bin) replaced by the last value before it (or the first)."""
    good = np.isfinite(x)
    if not good.any():
        return np.full_like(x, _MIN_VIEW_HEIGHT)
    idx = np.where(good, np.arange(x.size), 0)
    np.maximum.accumulate(idx, out=idx)
    filled = x[idx]
    filled[: np.argmax(good)] = x[np.argmax(good)]
    return filled


def _moving_mean(x: np.ndarray, half: int) -> np.ndarray:
    """Mean of x over [i - half, i + half], the window cut at the ends."""
    c = np.concatenate([[0.0], np.cumsum(x)])
    i = np.arange(x.size)
    lo, hi = np.maximum(i - half, 0), np.minimum(i + half + 1, x.size)
    return (c[hi] - c[lo]) / (hi - lo)
