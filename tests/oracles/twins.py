"""What the twin tests share: the bit-for-bit comparison of two results, and a controller
that turns non-finite after a given time (to drive both engines into the same stop)."""

from __future__ import annotations

import math

import numpy as np

from hopperpin.control.passive import JointHold
from hopperpin.engine.results import SimResult


def assert_identical(a: SimResult, b: SimResult) -> None:
    """Every channel, the events, the status and the message equal bit for bit."""
    assert a.status == b.status, (a.message, b.message)
    assert a.message == b.message
    assert a.record.steps == b.record.steps
    np.testing.assert_array_equal(a.events, b.events)
    assert set(a.arrays) == set(b.arrays)
    for name in a.arrays:
        x, y = a.arrays[name], b.arrays[name]
        assert x.shape == y.shape, name
        # NaN where the ZMP is undefined, in the same places.
        assert np.array_equal(x, y, equal_nan=True), f"{name} differs"


class NaNAfter(JointHold):
    def __init__(self, after: float) -> None:
        super().__init__(kp=600.0, kd=4.0)
        self.after = after

    def compute(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        tau = super().compute(t, q, v)
        return tau * math.nan if t >= self.after else tau
