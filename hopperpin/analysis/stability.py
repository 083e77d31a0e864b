r"""Fixed points and Floquet multipliers of a return map.

A return map :math:`F: \mathbb{R}^n \to \mathbb{R}^n` takes the state on a
Poincaré section (for a hopper: at the apex of one flight) to the state on the
same section one cycle later. A periodic gait is a fixed point
:math:`x^* = F(x^*)`; its Floquet multipliers are the eigenvalues
:math:`\lambda_i` of the Jacobian :math:`DF(x^*)`, and a small perturbation
decays cycle by cycle as :math:`\delta x_{k+1} = DF(x^*)\,\delta x_k` when every
:math:`|\lambda_i| < 1`.

This module is plain numpy and scipy and knows nothing of the robot: it works
for any callable, evaluated point by point or, with ``batch=True``, on a stack
of points at once (one call with every perturbed point of a Jacobian, so that a
caller can run them as one batch of simulations).

* :func:`find_fixed_point`: damped Newton on :math:`F(x) - x = 0`;
* :func:`floquet_multipliers`: the eigenvalues of a central-difference Jacobian,
  with their accuracy from the change under a halved step;
* :func:`match_spectra`: the one-to-one pairing of two spectra that comparison uses;
* :func:`multiplier_noise`: the spread a map's noise, given as a covariance, puts on
  each multiplier;
* :func:`stencil_noise`: the noise of a map's values that the stencil shows itself;
* :func:`difference_step`: the step rule both use.

Errors. Bad arguments (a wrong shape, a non-finite start, an option out of
range, a map that is not callable) and a map that breaks its contract (returns
the wrong shape, a complex or non-numeric value) raise
:class:`~hopperpin.exceptions.ParameterError` naming the argument and the value.
A map that returns non-finite values at some point (a runner that falls, a
simulation that diverges) is not a programming error: the functions then return
a result with status ``"failed"`` whose message names the point, and keep what
was computed before. Exceptions raised by the map itself propagate unchanged.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import linear_sum_assignment

from hopperpin.exceptions import ParameterError

#: A return map, (n,) -> (n,), or with ``batch=True`` (m, n) -> (m, n).
ReturnMap = Callable[[np.ndarray], Any]

#: Outcomes of :func:`find_fixed_point`.
FIXED_POINT_STATUSES = (
    "converged",
    "max_iterations",
    "noise_floor",
    "stalled",
    "singular",
    "failed",
)

#: Outcomes of :func:`floquet_multipliers`.
FLOQUET_STATUSES = ("ok", "inaccurate", "failed")

#: Armijo constant of the backtracking line search (sufficient decrease).
_ARMIJO = 1e-4

#: A line search that fails with a Newton step of at most this many difference
#: steps (per coordinate) has reached the noise floor; a longer one has stalled.
_NOISE_FLOOR_REACH = 10.0

#: Safety factor from the halved-step change to the reported accuracy (see
#: :func:`floquet_multipliers`).
_ACCURACY_FACTOR = 2.0

_EPS = float(np.finfo(float).eps)


# ----------------------------------------------------------------------------- checks


def _as_state(value: Any, name: str) -> np.ndarray:
    """A finite 1-D float array of length >= 1, or ParameterError naming ``name``."""
    if callable(value) or isinstance(value, (str, bytes, dict)):
        raise ParameterError(
            f"{name} must be a 1-D array of shape (n,), got {value!r}", field=name, value=value
        )
    arr = np.asarray(value)
    if arr.dtype == object or not (
        np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)
    ):
        raise ParameterError(
            f"{name} must be a real array, got dtype {arr.dtype} ({value!r})",
            field=name,
            value=value,
        )
    if arr.ndim != 1 or arr.size == 0:
        raise ParameterError(
            f"{name} must be a 1-D array of shape (n,) with n >= 1, got shape {arr.shape}",
            field=name,
            value=value,
        )
    arr = arr.astype(float)
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be finite, got {arr!r}", field=name, value=value)
    return arr


def _per_coordinate(
    value: Any, n: int, name: str, *, positive: bool, allow_zero: bool = False
) -> np.ndarray | None:
    """None, or a scalar / (n,) array of finite values > 0 (>= 0), broadcast to (n,)."""
    if value is None:
        return None
    if isinstance(value, bool):
        raise ParameterError(f"{name} must be a number or an array, got {value!r}", field=name)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(
            f"{name} must be a number or an array of shape ({n},), got {value!r}",
            field=name,
            value=value,
        ) from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        raise ParameterError(
            f"{name} must be a scalar or of shape ({n},), got shape {arr.shape}",
            field=name,
            value=value,
        )
    bad = ~np.isfinite(arr)
    if positive:
        bad |= arr < 0 if allow_zero else arr <= 0
    if np.any(bad):
        op = ">= 0" if allow_zero else "> 0"
        raise ParameterError(
            f"{name} must be finite and {op}, got {value!r}", field=name, value=value
        )
    return arr


def _positive(value: Any, name: str, *, integer: bool = False, minimum: float = 0.0) -> Any:
    if isinstance(value, bool):
        raise ParameterError(f"{name} must be a number, got {value!r}", field=name, value=value)
    if integer:
        if not isinstance(value, (int, np.integer)) or value < minimum:
            raise ParameterError(
                f"{name} must be an integer >= {int(minimum)}, got {value!r}",
                field=name,
                value=value,
            )
        return int(value)
    if not isinstance(value, (int, float, np.integer, np.floating)):
        raise ParameterError(f"{name} must be a number, got {value!r}", field=name, value=value)
    value = float(value)
    if not np.isfinite(value) or value <= minimum:
        raise ParameterError(
            f"{name} must be finite and > {minimum}, got {value!r}", field=name, value=value
        )
    return value


def _check_map(return_map: Any, batch: Any) -> None:
    if not callable(return_map):
        raise ParameterError(
            f"return_map must be callable, got {return_map!r}", field="return_map", value=return_map
        )
    if not isinstance(batch, (bool, np.bool_)):
        raise ParameterError(
            f"batch must be True or False, got {batch!r}", field="batch", value=batch
        )


def _readonly(arr: np.ndarray | None) -> np.ndarray | None:
    if arr is not None:
        arr.setflags(write=False)
    return arr


# ----------------------------------------------------------------------------- evaluation


class _Evaluator:
    """Calls the map on a stack of points, checks its contract, counts evaluations."""

    def __init__(self, return_map: ReturnMap, n: int, batch: bool) -> None:
        self.return_map = return_map
        self.n = n
        self.batch = bool(batch)
        self.evaluations = 0
        self.calls = 0

    def _check(self, out: Any, shape: tuple[int, ...], where: np.ndarray) -> np.ndarray:
        arr = np.asarray(out)
        if arr.dtype == object or np.iscomplexobj(arr) or not np.issubdtype(arr.dtype, np.number):
            raise ParameterError(
                f"return_map must return real numbers, got dtype {arr.dtype} at x = {where!r}",
                field="return_map",
                value=out,
            )
        if arr.shape != shape:
            mode = "with batch=True, an (m, n) stack" if self.batch else "a point of shape (n,)"
            raise ParameterError(
                f"return_map returned shape {arr.shape} for {mode}; expected {shape} "
                f"(n = {self.n}) at x = {where!r}",
                field="return_map",
                value=arr.shape,
            )
        return arr.astype(float)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Map values at ``points`` (m, n), shape (m, n); rows may be non-finite."""
        points = np.atleast_2d(np.asarray(points, dtype=float))
        m = points.shape[0]
        if self.batch:
            out = self.return_map(points.copy())
            self.calls += 1
            values = self._check(out, (m, self.n), points)
        else:
            values = np.empty((m, self.n))
            for i in range(m):
                out = self.return_map(points[i].copy())
                self.calls += 1
                values[i] = self._check(out, (self.n,), points[i])
        self.evaluations += m
        return values


# ----------------------------------------------------------------------------- step rule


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


def _describe_bad(points: np.ndarray, values: np.ndarray) -> str:
    bad = np.flatnonzero(~np.all(np.isfinite(values), axis=1))
    i = int(bad[0])
    return f"return_map is not finite at x = {points[i]!r} (value {values[i]!r})" + (
        f", and at {bad.size - 1} more point(s)" if bad.size > 1 else ""
    )


# ----------------------------------------------------------------------------- fixed point


def _noise_note(norm: float, noise: Any, n: int) -> str:
    """How a stalled residual compares with the noise the caller gave."""
    if noise is None:
        return ""
    sigma = float(np.max(np.broadcast_to(np.asarray(noise, dtype=float), (n,))))
    if sigma <= 0.0:
        return ""
    ratio = norm / sigma
    far = " (far above it: more likely a local minimum of |F(x) - x|)" if ratio > 100 else ""
    return f"; that is {ratio:.3g} times the noise given{far}"


@dataclass(frozen=True)
class FixedPointResult:
    r"""What :func:`find_fixed_point` found.

    Attributes:
        x: The best point found, shape (n,) (the fixed point when converged).
        residual: :math:`F(x) - x` at ``x``, shape (n,).
        residual_norm: Its Euclidean norm.
        iterations: Newton steps taken (each one accepted by the line search).
        evaluations: Points at which the map was evaluated.
        calls: Calls made to the map (equal to ``evaluations`` unless batched).
        status: One of :data:`FIXED_POINT_STATUSES`: ``"converged"`` (the
            residual norm is at most the tolerance); ``"max_iterations"``;
            ``"noise_floor"`` (the residual stopped decreasing above the
            tolerance, with a Newton correction below the map's resolution at
            the difference step); ``"stalled"`` (it stopped decreasing with a
            longer Newton step: no fixed point nearby); ``"singular"``
            (:math:`DF - I` is singular to within the Jacobian's accuracy: a
            multiplier at 1, a fixed point that is not isolated, or none);
            ``"failed"`` (the map was not finite where it had to be).
        message: What happened, in words, with the figures.
        jacobian: The last Jacobian :math:`DF` computed, shape (n, n), at the
            point ``jacobian_point``; ``None`` if none was needed.
        jacobian_point: Where ``jacobian`` was taken, shape (n,), or ``None``.
        step: The difference step of that Jacobian, shape (n,), or ``None``.
        residual_history: The residual norm at the start and after each
            iteration.
    """

    x: np.ndarray
    residual: np.ndarray
    residual_norm: float
    iterations: int
    evaluations: int
    calls: int
    status: str
    message: str
    jacobian: np.ndarray | None = None
    jacobian_point: np.ndarray | None = None
    step: np.ndarray | None = None
    residual_history: tuple[float, ...] = ()

    @property
    def success(self) -> bool:
        """True when the status is ``"converged"``."""
        return self.status == "converged"

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (arrays as lists)."""

        def arr(a: np.ndarray | None) -> Any:
            return None if a is None else np.asarray(a).tolist()

        return {
            "x": arr(self.x),
            "residual": arr(self.residual),
            "residual_norm": self.residual_norm,
            "iterations": self.iterations,
            "evaluations": self.evaluations,
            "calls": self.calls,
            "status": self.status,
            "success": self.success,
            "message": self.message,
            "jacobian": arr(self.jacobian),
            "jacobian_point": arr(self.jacobian_point),
            "step": arr(self.step),
            "residual_history": list(self.residual_history),
        }


def find_fixed_point(
    return_map: ReturnMap,
    x0: Any,
    *,
    batch: bool = False,
    tolerance: float = 1e-10,
    max_iterations: int = 50,
    max_backtracks: int = 10,
    noise: Any = None,
    scale: Any = None,
    step: Any = None,
    singular_tolerance: float | None = None,
) -> FixedPointResult:
    r"""A fixed point :math:`x^* = F(x^*)` of a return map, by damped Newton.

    Each iteration solves the Newton equation of :math:`G(x) = F(x) - x = 0`,

    .. math::

        \bigl(DF(x_k) - I\bigr)\,\Delta x = -\bigl(F(x_k) - x_k\bigr),

    with :math:`DF` by central differences (2n evaluations at the step of
    :func:`difference_step`, one call when ``batch=True``), then backtracks,
    :math:`t = 1, \tfrac12, \tfrac14, \dots`, until the residual decreases
    enough (Armijo, on the Euclidean norm):

    .. math::

        \| G(x_k + t\,\Delta x) \| \le (1 - 10^{-4}\, t)\, \| G(x_k) \|.

    It stops with status

    * ``"converged"`` when :math:`\|G(x)\| \le` ``tolerance``;
    * ``"noise_floor"`` when no :math:`t \ge 2^{-\text{max\_backtracks}}`
      decreases the residual and the Newton step is at most ten difference
      steps long in every coordinate, :math:`|\Delta x_j| \le 10\, h_j`: the
      correction is below what the map resolves at the step it is probed with,
      which is its noise (or non-smoothness) floor; the residual reached is
      reported, not called convergence;
    * ``"stalled"`` when no damping decreases the residual but the Newton step
      is longer than that: a local minimum of :math:`\|G\|` that is no fixed
      point (none nearby), or a Jacobian too inaccurate at this step;
    * ``"singular"`` when the smallest singular value of :math:`DF - I` is below
      ``singular_tolerance`` times the largest (or 1): a multiplier
      indistinguishable from 1, so that no isolated fixed point can be located
      (a conserved quantity left in the state, or a fold);
    * ``"max_iterations"`` or ``"failed"`` (the map not finite at the start, at
      a Jacobian's stencil point, or at every trial point of a line search).

    A trial point where the map is not finite counts as no decrease (the step
    is halved), so that a map undefined beyond some boundary (a runner that
    falls) is approached from inside.

    Args:
        return_map: The map :math:`F`; shape (n,) -> (n,), or with
            ``batch=True`` (m, n) -> (m, n).
        x0: Starting point, shape (n,), finite.
        batch: Whether ``return_map`` takes a stack of points.
        tolerance: Residual norm at which to stop, > 0 (in the map's units).
        max_iterations: Newton iterations allowed, >= 1.
        max_backtracks: Halvings of the step allowed per line search, >= 0.
        noise: Absolute noise of the map's values, for the difference step
            (see :func:`difference_step`).
        scale: Scale of each coordinate, for the difference step.
        step: An explicit difference step (scalar or (n,)); overrides the rule.
        singular_tolerance: Relative threshold on the singular values of
            :math:`DF - I`, > 0; ``None``: ten times the Jacobian's expected
            relative error, :math:`10\, r^{2/3}` with :math:`r` the relative
            noise of :func:`difference_step`.

    Returns:
        A :class:`FixedPointResult`.

    Raises:
        ParameterError: a bad argument, or a map that returns the wrong shape or
            a non-real value (the message names which and the value).
    """
    _check_map(return_map, batch)
    x = _as_state(x0, "x0")
    n = x.size
    tolerance = _positive(tolerance, "tolerance")
    max_iterations = _positive(max_iterations, "max_iterations", integer=True, minimum=1)
    max_backtracks = _positive(max_backtracks, "max_backtracks", integer=True, minimum=0)
    if singular_tolerance is not None:
        singular_tolerance = _positive(singular_tolerance, "singular_tolerance")
    # Validate the step options once, at the start.
    _difference(x, noise, scale, step)
    evaluate = _Evaluator(return_map, n, batch)

    values = evaluate(x[None, :])[0]
    if not np.all(np.isfinite(values)):
        return FixedPointResult(
            x=_readonly(x.copy()),
            residual=_readonly(values - x),
            residual_norm=float("nan"),
            iterations=0,
            evaluations=evaluate.evaluations,
            calls=evaluate.calls,
            status="failed",
            message=f"return_map is not finite at the start x0 = {x!r} (value {values!r})",
        )
    r = values - x
    norm = float(np.linalg.norm(r))
    history = [norm]
    jac = jac_point = h = None
    iterations = 0

    while True:
        if norm <= tolerance:
            status = "converged"
            message = (
                f"converged: |F(x) - x| = {norm:.3e} <= tolerance {tolerance:.1e} "
                f"after {iterations} iteration(s)"
            )
            break
        if iterations >= max_iterations:
            status = "max_iterations"
            message = (
                f"stopped after max_iterations = {max_iterations}: "
                f"|F(x) - x| = {norm:.3e} > tolerance {tolerance:.1e}"
            )
            break
        where = f"iteration {iterations + 1}"
        rule = _difference(x, noise, scale, step)
        h = rule.step
        points, half_width = _stencil(x, h)
        stencil_values = evaluate(points)
        if not np.all(np.isfinite(stencil_values)):
            status = "failed"
            message = (
                f"{where}: Jacobian stencil around x = {x!r}: "
                + _describe_bad(points, stencil_values)
                + "; a smaller step may stay inside the map's domain"
            )
            break
        jac = _jacobian(stencil_values, half_width)
        jac_point = x.copy()
        a = jac - np.eye(n)
        sv = np.linalg.svd(a, compute_uv=False)
        threshold = 10.0 * rule.relative_error if singular_tolerance is None else singular_tolerance
        if sv[-1] <= threshold * max(sv[0], 1.0):
            status = "singular"
            message = (
                f"{where}: DF - I is singular at x = {x!r} (singular values "
                f"{sv.min():.3e} .. {sv.max():.3e}, threshold {threshold:.1e} relative): a "
                "multiplier indistinguishable from 1, so no isolated fixed point here; "
                f"|F(x) - x| = {norm:.3e}"
            )
            break
        dx = np.linalg.solve(a, -r)
        t = 1.0
        accepted = False
        finite_trials = 0
        for _ in range(max_backtracks + 1):
            trial = x + t * dx
            trial_values = evaluate(trial[None, :])[0]
            if np.all(np.isfinite(trial_values)):
                finite_trials += 1
                trial_r = trial_values - trial
                trial_norm = float(np.linalg.norm(trial_r))
                if trial_norm <= (1.0 - _ARMIJO * t) * norm:
                    accepted = True
                    break
            t *= 0.5
        smallest = 2.0**-max_backtracks
        if not accepted and finite_trials == 0:
            status = "failed"
            message = (
                f"{where}: return_map is not finite at any trial point along the Newton "
                f"step from x = {x!r} (damping down to {smallest:.1e}); "
                f"|F(x) - x| = {norm:.3e}"
            )
            break
        if not accepted:
            reach = float(np.max(np.abs(dx) / h))
            stop = (
                f"the residual stopped decreasing at |F(x) - x| = {norm:.3e} (tolerance "
                f"{tolerance:.1e}) after {iterations} step(s): no damping down to "
                f"{smallest:.1e} of the Newton step decreased it"
            )
            if reach <= _NOISE_FLOOR_REACH:
                status = "noise_floor"
                message = (
                    f"{stop}, and that step is within {reach:.2g} times the difference "
                    "step: the map's noise floor (or non-smoothness) at this scale"
                    f"{_noise_note(norm, noise, n)}; x is the best point found"
                )
            else:
                status = "stalled"
                message = (
                    f"{stop}, a step {reach:.3g} times the difference step: a local "
                    "minimum of |F(x) - x| that is no fixed point (none nearby), or a "
                    f"Jacobian too inaccurate at this step{_noise_note(norm, noise, n)}; "
                    "x is the best point found"
                )
            break
        x, r, norm = trial, trial_r, trial_norm
        iterations += 1
        history.append(norm)

    return FixedPointResult(
        x=_readonly(x.copy()),
        residual=_readonly(r.copy()),
        residual_norm=norm,
        iterations=iterations,
        evaluations=evaluate.evaluations,
        calls=evaluate.calls,
        status=status,
        message=message,
        jacobian=_readonly(jac),
        jacobian_point=_readonly(jac_point),
        step=_readonly(None if h is None else h.copy()),
        residual_history=tuple(history),
    )


# ----------------------------------------------------------------------------- multipliers


@dataclass(frozen=True)
class FloquetResult:
    r"""The Floquet multipliers of a return map at a point.

    Attributes:
        multipliers: Eigenvalues of ``jacobian``, complex, shape (n,), sorted by
            modulus, largest first (a complex pair: positive imaginary part
            first).
        eigenvectors: The matching eigenvectors, columns, shape (n, n), complex.
        jacobian: Central-difference Jacobian :math:`DF(x^*)` at ``step``,
            shape (n, n).
        jacobian_halved: The same at ``step / 2``, shape (n, n).
        multipliers_halved: Eigenvalues of ``jacobian_halved``, matched one to
            one with ``multipliers`` (same order), shape (n,).
        step: Difference step of each coordinate, shape (n,).
        halved_step_change: :math:`\max_i |\lambda_i(h) - \lambda_i(h/2)|` over
            the matched pairs.
        noise_error: The error the map's noise alone can cause (Bauer-Fike;
            see :func:`floquet_multipliers`).
        accuracy: The accuracy estimate of ``multipliers``: twice
            ``halved_step_change`` plus ``noise_error``.
        dominant: The multiplier of largest modulus.
        spectral_radius: Its modulus.
        stable: True when every :math:`|\lambda_i| < 1`.
        fixed_point_residual: :math:`\|F(x^*) - x^*\|` at the point given.
        x: The point, shape (n,).
        evaluations: Points at which the map was evaluated (4n + 1).
        calls: Calls made to the map.
        status: One of :data:`FLOQUET_STATUSES`: ``"ok"`` (accuracy at most
            the tolerance), ``"inaccurate"`` (above it; the values are still
            reported), ``"failed"`` (the map was not finite at some point of
            the stencil; the arrays are NaN).
        message: What was found, in words, with the figures.
    """

    multipliers: np.ndarray
    eigenvectors: np.ndarray
    jacobian: np.ndarray
    jacobian_halved: np.ndarray
    multipliers_halved: np.ndarray
    step: np.ndarray
    halved_step_change: float
    noise_error: float
    accuracy: float
    dominant: complex
    spectral_radius: float
    stable: bool
    fixed_point_residual: float
    x: np.ndarray
    evaluations: int
    calls: int
    status: str
    message: str

    @property
    def success(self) -> bool:
        """True when the status is ``"ok"``."""
        return self.status == "ok"

    @property
    def stability_decided(self) -> bool:
        """True when the spectral radius is farther from 1 than ``accuracy``."""
        return bool(abs(self.spectral_radius - 1.0) > self.accuracy)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (complex numbers as [real, imag] pairs)."""

        def cplx(a: np.ndarray) -> list[list[float]]:
            return [[float(v.real), float(v.imag)] for v in np.asarray(a, dtype=complex).ravel()]

        return {
            "x": self.x.tolist(),
            "multipliers": cplx(self.multipliers),
            "multipliers_halved": cplx(self.multipliers_halved),
            "moduli": np.abs(self.multipliers).tolist(),
            "jacobian": self.jacobian.tolist(),
            "jacobian_halved": self.jacobian_halved.tolist(),
            "step": self.step.tolist(),
            "halved_step_change": self.halved_step_change,
            "noise_error": self.noise_error,
            "accuracy": self.accuracy,
            "dominant": [float(self.dominant.real), float(self.dominant.imag)],
            "spectral_radius": self.spectral_radius,
            "stable": self.stable,
            "stability_decided": self.stability_decided,
            "fixed_point_residual": self.fixed_point_residual,
            "evaluations": self.evaluations,
            "calls": self.calls,
            "status": self.status,
            "success": self.success,
            "message": self.message,
        }


def _sorted_spectrum(jac: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    values, vectors = np.linalg.eig(jac)
    values = values.astype(complex)
    order = np.lexsort((-values.imag, -np.abs(values)))
    return values[order], vectors[:, order].astype(complex)


def match_spectra(a: Any, b: Any) -> tuple[np.ndarray, float]:
    r"""Pair two spectra one to one so that the pairs are as close as possible.

    Solves the assignment problem :math:`\min_\pi \sum_i |a_i - b_{\pi(i)}|`
    (``scipy.optimize.linear_sum_assignment``), so that a reordering, or a
    complex pair listed the other way round, does not count as a change.

    Args:
        a: Eigenvalues, shape (n,), complex or real.
        b: Eigenvalues, shape (n,).

    Returns:
        ``b`` reordered to match ``a``, shape (n,), and
        :math:`\max_i |a_i - b_{\pi(i)}|`.

    Raises:
        ParameterError: ``a`` and ``b`` of different shapes, or not 1-D.
    """
    a = np.asarray(a, dtype=complex)
    b = np.asarray(b, dtype=complex)
    if a.ndim != 1 or a.shape != b.shape:
        raise ParameterError(
            f"the spectra must be 1-D and of the same length, got shapes {a.shape} and {b.shape}",
            field="b",
            value=b.shape,
        )
    cost = np.abs(a[:, None] - b[None, :])
    rows, cols = linear_sum_assignment(cost)
    matched = np.empty_like(b)
    matched[rows] = b[cols]
    return matched, float(np.max(np.abs(a - matched))) if a.size else 0.0


def floquet_multipliers(
    return_map: ReturnMap,
    x_star: Any,
    *,
    step: Any = None,
    noise: Any = None,
    scale: Any = None,
    batch: bool = False,
    tolerance: float = 1e-3,
) -> FloquetResult:
    r"""The Floquet multipliers at a fixed point, with their accuracy.

    The multipliers are the eigenvalues of the central-difference Jacobian

    .. math::

        DF(x^*)_{ij} \approx
        \frac{F_i(x^* + h_j e_j) - F_i(x^* - h_j e_j)}{2 h_j},

    at the step :math:`h` of :func:`difference_step` (from ``noise`` and
    ``scale``) or the ``step`` given; the step is reported per coordinate. The
    same Jacobian at :math:`h/2` gives a second spectrum, paired one to one
    with the first by :func:`match_spectra`, and

    .. math::

        \Delta = \max_i |\lambda_i(h) - \lambda_i(h/2)|, \qquad
        \text{accuracy} = 2\,\Delta
        + \kappa(V)\, \Bigl\| \Bigl[\frac{\sigma_i}{h_j}\Bigr]_{ij} \Bigr\|_F .

    The first term covers both error regimes of :math:`\lambda(h)`: where the
    :math:`O(h^2)` truncation dominates, the error of :math:`\lambda(h)` is
    :math:`\tfrac43 \Delta` (Richardson); where the map's noise dominates, the
    noise of :math:`\Delta` is :math:`\sqrt{5}` times that of
    :math:`\lambda(h)` (the halved step doubles it). The second term is the
    Bauer-Fike bound on what the noise :math:`\sigma_i` of :math:`F_i` (the
    ``noise`` given, at least its rounding,
    :math:`\varepsilon \max(|F_i(x^*)|, s_i)`, and at least the noise the
    stencil's own fourth differences show, :func:`stencil_noise`) can do through the Jacobian's
    entries, :math:`\kappa(V)` being the condition number of the eigenvector
    matrix; it keeps the estimate from vanishing where the two steps happen to
    agree. The accuracy is an estimate, not a bound: a map that is not smooth
    at the scale of the step (a kink between the two steps) can defeat it. It
    is the accuracy of :math:`DF` at ``x_star`` as given: an error
    :math:`\delta x` in the fixed point moves the multipliers by about
    :math:`|D^2F|\,|\delta x|` on top of it, so solve the fixed point to well
    below the step (``fixed_point_residual`` is reported).

    All 4n perturbed points, and :math:`x^*` itself (to report the fixed-point
    residual), are evaluated in one call when ``batch=True``.

    Args:
        return_map: The map :math:`F`; shape (n,) -> (n,), or with
            ``batch=True`` (m, n) -> (m, n).
        x_star: The fixed point, shape (n,), finite.
        step: An explicit difference step, a scalar or shape (n,), > 0.
        noise: Absolute noise of the map's values, a scalar or shape (n,),
            >= 0, for the step rule.
        scale: Scale of each coordinate, a scalar or shape (n,), > 0, for the
            step rule.
        batch: Whether ``return_map`` takes a stack of points.
        tolerance: Accuracy above which the status is ``"inaccurate"``, > 0.

    Returns:
        A :class:`FloquetResult`.

    Raises:
        ParameterError: a bad argument, or a map that returns the wrong shape or
            a non-real value.
    """
    _check_map(return_map, batch)
    x = _as_state(x_star, "x_star")
    n = x.size
    tolerance = _positive(tolerance, "tolerance")
    rule = _difference(x, noise, scale, step)
    h = rule.step
    evaluate = _Evaluator(return_map, n, batch)
    full, half_width_full = _stencil(x, h)
    halved, half_width_halved = _stencil(x, h / 2.0)
    points = np.vstack([x[None, :], full, halved])
    values = evaluate(points)
    residual = float(np.linalg.norm(values[0] - x))

    if not np.all(np.isfinite(values)):
        nan_n = np.full(n, np.nan + 0j)
        nan_nn = np.full((n, n), np.nan)
        return FloquetResult(
            multipliers=_readonly(nan_n.copy()),
            eigenvectors=_readonly(np.full((n, n), np.nan + 0j)),
            jacobian=_readonly(nan_nn.copy()),
            jacobian_halved=_readonly(nan_nn.copy()),
            multipliers_halved=_readonly(nan_n.copy()),
            step=_readonly(h.copy()),
            halved_step_change=float("nan"),
            noise_error=float("nan"),
            accuracy=float("nan"),
            dominant=complex(np.nan, np.nan),
            spectral_radius=float("nan"),
            stable=False,
            fixed_point_residual=residual,
            x=_readonly(x.copy()),
            evaluations=evaluate.evaluations,
            calls=evaluate.calls,
            status="failed",
            message=(
                f"difference stencil around x_star = {x!r} with step {h!r}: "
                + _describe_bad(points, values)
                + ("" if np.all(np.isfinite(values[0])) else " (x_star itself)")
            ),
        )

    jac = _jacobian(values[1 : 2 * n + 1], half_width_full)
    jac_halved = _jacobian(values[2 * n + 1 :], half_width_halved)
    multipliers, vectors = _sorted_spectrum(jac)
    multipliers_halved, change = match_spectra(multipliers, np.linalg.eigvals(jac_halved))
    # Bauer-Fike: the noise sigma_i on F_i puts an error of about sigma_i / h_j on
    # J_ij, which moves the eigenvalues by at most cond(V) times its norm. The noise is
    # the largest of the one given, the rounding and the one the stencil shows itself.
    sigma = np.maximum(rule.noise, _EPS * np.maximum(np.abs(values[0]), rule.scale))
    sigma = np.maximum(sigma, stencil_noise(values, n))
    with np.errstate(over="ignore", invalid="ignore"):
        kappa = float(np.linalg.cond(vectors))
        noise_error = kappa * float(np.linalg.norm(sigma[:, None] / h[None, :]))
    if not np.isfinite(noise_error):
        noise_error = float("inf")
    accuracy = _ACCURACY_FACTOR * change + noise_error
    moduli = np.abs(multipliers)
    dominant = complex(multipliers[0])
    radius = float(moduli[0])
    stable = bool(np.all(moduli < 1.0))
    status = "ok" if accuracy <= tolerance else "inaccurate"

    words = "stable" if stable else "unstable"
    if abs(radius - 1.0) <= accuracy:
        words = f"undecided ({words} by the values, but |lambda| is within the accuracy of 1)"
    message = (
        f"{words}: dominant multiplier {dominant:.6g} (|lambda| = {radius:.6g}), "
        f"accuracy {accuracy:.2e} (twice the change {change:.2e} under the halved step, "
        f"plus {noise_error:.1e} from the map's noise), "
        f"step {np.array2string(h, precision=3)}"
    )
    if status == "inaccurate":
        message += (
            f"; the accuracy exceeds the tolerance {tolerance:.1e}: the map's noise, its "
            "curvature or a kink at this step dominates (give its noise level, or another "
            "step or scale)"
        )
    if residual > float(np.max(h)):
        message += (
            f"; note: |F(x) - x| = {residual:.3e} at x_star exceeds the step, so x_star "
            "is not a fixed point at this scale and these are not its multipliers"
        )
    return FloquetResult(
        multipliers=_readonly(multipliers),
        eigenvectors=_readonly(vectors),
        jacobian=_readonly(jac),
        jacobian_halved=_readonly(jac_halved),
        multipliers_halved=_readonly(multipliers_halved),
        step=_readonly(h.copy()),
        halved_step_change=change,
        noise_error=noise_error,
        accuracy=accuracy,
        dominant=dominant,
        spectral_radius=radius,
        stable=stable,
        fixed_point_residual=residual,
        x=_readonly(x.copy()),
        evaluations=evaluate.evaluations,
        calls=evaluate.calls,
        status=status,
        message=message,
    )


def multiplier_noise(floquet: FloquetResult, covariance: np.ndarray) -> np.ndarray:
    r"""The standard deviation that a map's noise gives each multiplier of ``floquet``.

    To first order a change E of the Jacobian moves the multiplier
    :math:`\lambda_i` by :math:`w_i E v_i` (:math:`v_i` its right eigenvector,
    :math:`w_i` the matching row of :math:`V^{-1}`). A central difference at step
    :math:`h_j` carries :math:`E_{kj} = (\eta_k^+ - \eta_k^-) / (2 h_j)`, the noise
    :math:`\eta` of two evaluations a distance :math:`2 h_j` apart, independent, with
    covariance C between the outputs, so

    .. math:: \operatorname{Var}(\delta\lambda_i) = (w_i C w_i^H)
        \sum_j \frac{|v_{ij}|^2}{2 h_j^2}.

    It is a standard deviation, not a bound (the Bauer-Fike term of
    :func:`floquet_multipliers` is a bound, over every multiplier at once, and with the
    noise of each output alone). The covariance matters: a map whose noise lies along a
    few directions (a hopper whose events shift against a clock moves its next apex
    along one) hardly touches a multiplier whose left eigenvector is nearly orthogonal
    to them.

    Args:
        floquet: The multipliers, in the coordinates of ``covariance``.
        covariance: The noise's covariance between the map's outputs, shape (n, n),
            symmetric positive semi-definite, finite.

    Returns:
        Shape (n,), one per multiplier (NaN if the eigenvectors are singular).

    Raises:
        ParameterError: ``covariance`` of the wrong shape or not finite.
    """
    n = len(floquet.multipliers)
    cov = np.asarray(covariance, dtype=float)
    if cov.shape != (n, n) or not np.all(np.isfinite(cov)):
        raise ParameterError(
            f"covariance must be a finite array of shape ({n}, {n}), got shape {cov.shape}",
            field="covariance",
            value=cov.shape,
        )
    vectors = np.asarray(floquet.eigenvectors)
    try:
        left = np.linalg.inv(vectors)
    except np.linalg.LinAlgError:
        return np.full(len(floquet.multipliers), np.nan)
    h = np.asarray(floquet.step)
    spread = np.real(np.einsum("ik,kl,il->i", left, cov, np.conj(left)))
    reach = np.sum(np.abs(vectors) ** 2 / (2.0 * h[:, None] ** 2), axis=0)
    return np.sqrt(np.maximum(spread, 0.0) * reach)
