r"""The central-difference step of a return map's Jacobian, and the stencil it probes.

* :func:`difference_step`: the step of each coordinate, from the map's noise and the
  coordinates' scales (the rule :func:`~hopperpin.analysis.fixed_point.find_fixed_point`
  and :func:`~hopperpin.analysis.floquet.floquet_multipliers` both use);
* :func:`stencil_noise`: the noise of a map's values that the Floquet stencil shows by
  itself.

The stencil of a step h is the 2n points :math:`x \pm h_j e_j`; the Jacobian is the
quotient of their values by the distance actually taken between them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hopperpin.analysis.stability import _as_state, _per_coordinate

_EPS = float(np.finfo(float).eps)


def difference_step(
    x: Any, *, noise: Any = None, scale: Any = None, step: Any = None
) -> np.ndarray:
    r"""The central-difference step of each coordinate, shape (n,).

    A central difference of a map whose values carry an absolute noise
    :math:`\sigma` (rounding, or the jitter of events timed to an integration
    step) errs by about

    .. math::

        \underbrace{\tfrac{1}{6} h^2 |F'''|}_{\text{truncation}}
        + \underbrace{\sigma / h}_{\text{noise}},

    which is smallest near :math:`h \propto \sigma^{1/3}`. With :math:`s_j` the
    scale of coordinate :math:`j` (its typical size, so that
    :math:`|F'''| \sim 1/s^2` for a map of order one) the rule is

    .. math::

        r = \max\Bigl(\varepsilon,\ \max_i \frac{\sigma_i}{s_i}\Bigr), \qquad
        h_j = s_j\, r^{1/3},

    with :math:`\varepsilon` the float64 machine epsilon, so that with no noise
    given :math:`h_j \approx 6 \times 10^{-6} s_j` (the rule of
    ``scipy.optimize.approx_derivative``). The relative error of the Jacobian is
    then about :math:`r^{2/3}`.

    Args:
        x: The point, shape (n,).
        noise: Absolute noise :math:`\sigma` of the map's values, a scalar or
            shape (n,), >= 0; ``None``: rounding only.
        scale: Scale :math:`s_j` of each coordinate, a scalar or shape (n,),
            > 0; ``None``: :math:`\max(|x_j|, 1)`.
        step: An explicit step, a scalar or shape (n,), > 0; when given it is
            returned as is (broadcast) and ``noise``/``scale`` are not used.

    Returns:
        The step :math:`h_j` of each coordinate, shape (n,).

    Raises:
        ParameterError: a bad shape or value of any argument.
    """
    return _difference(_as_state(x, "x"), noise, scale, step).step


@dataclass(frozen=True)
class _Difference:
    """A difference step and what the step rule assumed about the map."""

    step: np.ndarray
    """h_j, shape (n,)."""
    scale: np.ndarray
    """s_j, shape (n,)."""
    noise: np.ndarray
    """The absolute noise given, shape (n,) (zeros when none)."""
    relative_error: float
    """Expected relative error of the central-difference Jacobian."""


def _difference(x: np.ndarray, noise: Any, scale: Any, step: Any) -> _Difference:
    """The step of :func:`difference_step`, with the scale and noise it used."""
    n = x.size
    explicit = _per_coordinate(step, n, "step", positive=True)
    sigma = _per_coordinate(noise, n, "noise", positive=True, allow_zero=True)
    s = _per_coordinate(scale, n, "scale", positive=True)
    if s is None:
        s = np.maximum(np.abs(x), 1.0)
    if sigma is None:
        sigma = np.zeros(n)
    r = max(_EPS, float(np.max(sigma / s)))
    if explicit is not None:
        ratio = explicit / s
        return _Difference(explicit, s, sigma, float(np.max(ratio**2 + r / ratio)))
    return _Difference(s * r ** (1.0 / 3.0), s, sigma, r ** (2.0 / 3.0))


def _stencil(x: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The 2n points x + h_j e_j, x - h_j e_j (rows) and the exact half-widths."""
    n = x.size
    plus = x + np.diag(h)
    minus = x - np.diag(h)
    # The representable distance between the two points, so that the quotient
    # divides by the step actually taken.
    half_width = (plus[np.arange(n), np.arange(n)] - minus[np.arange(n), np.arange(n)]) / 2.0
    return np.vstack([plus, minus]), half_width


def _jacobian(values: np.ndarray, half_width: np.ndarray) -> np.ndarray:
    """Central-difference Jacobian from the stencil's values (2n, n): J[i, j] = dF_i/dx_j."""
    n = half_width.size
    return ((values[:n] - values[n:]) / (2.0 * half_width[:, None])).T


def stencil_noise(values: np.ndarray, n: int) -> np.ndarray:
    r"""The noise of each output that the Floquet stencil shows by itself, shape (n,).

    Along coordinate :math:`j` the stencil holds five equally spaced points
    :math:`x + k\,(h_j/2)\,e_j`, :math:`k = -2, \dots, 2`. Their fourth difference

    .. math::

        D_{ij} = F_i^{(-2)} - 4 F_i^{(-1)} + 6 F_i^{(0)} - 4 F_i^{(+1)} + F_i^{(+2)}

    is :math:`\partial_j^4 F_i \, (h_j/2)^4` for a smooth map, negligible at a
    difference step, and has variance :math:`70\,\sigma_i^2` for independent noise
    of standard deviation :math:`\sigma_i` on the values (the coefficients' squares
    sum to 70). So :math:`\sigma_i \approx (\tfrac{1}{70 n} \sum_j D_{ij}^2)^{1/2}`;
    the smooth part can only raise it. This is the difference-table estimate of
    computational noise (More and Wild, SIAM J. Sci. Comput. 33, 2011) at order
    four, made from the points the multipliers need anyway.

    Args:
        values: The map at :math:`x^*`, then the stencils at :math:`h` and
            :math:`h/2` (plus rows, minus rows), shape (4n + 1, n).
        n: The state's dimension.
    """
    centre = values[0]
    plus_full, minus_full = values[1 : n + 1], values[n + 1 : 2 * n + 1]
    plus_half, minus_half = values[2 * n + 1 : 3 * n + 1], values[3 * n + 1 :]
    # Row j of each block is the point displaced along coordinate j.
    fourth = minus_full - 4.0 * minus_half + 6.0 * centre[None, :] - 4.0 * plus_half + plus_full
    return np.sqrt(np.mean(fourth**2, axis=0) / 70.0)
