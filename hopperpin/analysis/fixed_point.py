r"""A fixed point :math:`x^* = F(x^*)` of a return map, by damped Newton.

:func:`find_fixed_point` solves :math:`F(x) - x = 0` from a starting point, with the
Jacobian by central differences at the step of
:func:`~hopperpin.analysis.difference.difference_step` and a backtracking line search;
:class:`FixedPointResult` is what it found, with one of :data:`FIXED_POINT_STATUSES`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hopperpin.analysis.difference import _difference, _jacobian, _stencil
from hopperpin.analysis.stability import (
    ReturnMap,
    _as_state,
    _check_map,
    _describe_bad,
    _Evaluator,
    _positive,
    _readonly,
)

#: Outcomes of :func:`find_fixed_point`.
FIXED_POINT_STATUSES = (
    "converged",
    "max_iterations",
    "noise_floor",
    "stalled",
    "singular",
    "failed",
)

#: Armijo constant of the backtracking line search (sufficient decrease).
_ARMIJO = 1e-4

#: A line search that fails with a Newton step of at most this many difference
#: steps (per coordinate) has reached the noise floor; a longer one has stalled.
_NOISE_FLOOR_REACH = 10.0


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
    :func:`~hopperpin.analysis.difference.difference_step`, one call when
    ``batch=True``), then backtracks,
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
            (see :func:`~hopperpin.analysis.difference.difference_step`).
        scale: Scale of each coordinate, for the difference step.
        step: An explicit difference step (scalar or (n,)); overrides the rule.
        singular_tolerance: Relative threshold on the singular values of
            :math:`DF - I`, > 0; ``None``: ten times the Jacobian's expected
            relative error, :math:`10\, r^{2/3}` with :math:`r` the relative
            noise of :func:`~hopperpin.analysis.difference.difference_step`.

    Returns:
        A :class:`FixedPointResult`.

    Raises:
        ParameterError: a bad argument, or a map that returns the wrong shape or
            a non-real value (the message names which and the value).
    """
    _check_map(return_map, batch)
    x = _as_state(x0, "x0")
    tolerance = _positive(tolerance, "tolerance")
    max_iterations = _positive(max_iterations, "max_iterations", integer=True, minimum=1)
    max_backtracks = _positive(max_backtracks, "max_backtracks", integer=True, minimum=0)
    if singular_tolerance is not None:
        singular_tolerance = _positive(singular_tolerance, "singular_tolerance")
    # Validate the step options once, at the start.
    _difference(x, noise, scale, step)
    options = _NewtonOptions(
        tolerance, max_iterations, max_backtracks, singular_tolerance, noise, scale, step
    )
    evaluate = _Evaluator(return_map, x.size, batch)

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
    return _NewtonSearch(evaluate, options, x, values - x).run()


@dataclass(frozen=True)
class _NewtonOptions:
    """The options of :func:`find_fixed_point`, checked."""

    tolerance: float
    max_iterations: int
    max_backtracks: int
    singular_tolerance: float | None
    noise: Any
    scale: Any
    step: Any


class _Stop(Exception):
    """The end of a search, with its status and message (caught by ``_NewtonSearch.run``)."""

    def __init__(self, status: str, message: str) -> None:
        super().__init__(message)
        self.status = status
        self.message = message


class _NewtonSearch:
    """Damped Newton on F(x) - x = 0 from a point where the map is finite, step by step.

    It holds the current point ``x``, its residual ``r`` = F(x) - x and the residual's
    norm, the norms so far, the iterations taken, and the last Jacobian with the point and
    the difference step it was taken at. Each step either moves the search on or raises
    :class:`_Stop`, which :meth:`run` turns into the result.
    """

    def __init__(
        self, evaluate: _Evaluator, options: _NewtonOptions, x: np.ndarray, r: np.ndarray
    ) -> None:
        self.evaluate = evaluate
        self.options = options
        self.n = x.size
        self.x = x
        self.r = r
        self.norm = float(np.linalg.norm(r))
        self.history = [self.norm]
        self.iterations = 0
        self.jacobian: np.ndarray | None = None
        self.jacobian_point: np.ndarray | None = None
        self.step: np.ndarray | None = None

    def run(self) -> FixedPointResult:
        """Iterate until a step stops the search; the result."""
        try:
            while True:
                self._check_done()
                self._iterate(f"iteration {self.iterations + 1}")
        except _Stop as stop:
            return self._result(stop.status, stop.message)

    def _check_done(self) -> None:
        """Stop when the residual is within the tolerance, or no iteration is left."""
        tolerance = self.options.tolerance
        if self.norm <= tolerance:
            raise _Stop(
                "converged",
                f"converged: |F(x) - x| = {self.norm:.3e} <= tolerance {tolerance:.1e} "
                f"after {self.iterations} iteration(s)",
            )
        if self.iterations >= self.options.max_iterations:
            raise _Stop(
                "max_iterations",
                f"stopped after max_iterations = {self.options.max_iterations}: "
                f"|F(x) - x| = {self.norm:.3e} > tolerance {tolerance:.1e}",
            )

    def _iterate(self, where: str) -> None:
        """One Newton iteration: the Jacobian at x, the Newton step, the line search."""
        opts = self.options
        rule = _difference(self.x, opts.noise, opts.scale, opts.step)
        self.step = rule.step
        a = self._take_jacobian(where, rule.step) - np.eye(self.n)
        self._check_singular(where, a, rule.relative_error)
        dx = np.linalg.solve(a, -self.r)
        self._line_search(where, dx, rule.step)

    def _take_jacobian(self, where: str, h: np.ndarray) -> np.ndarray:
        """DF at x by central differences at the step h; stop if the stencil is not finite."""
        points, half_width = _stencil(self.x, h)
        values = self.evaluate(points)
        if not np.all(np.isfinite(values)):
            raise _Stop(
                "failed",
                f"{where}: Jacobian stencil around x = {self.x!r}: "
                + _describe_bad(points, values)
                + "; a smaller step may stay inside the map's domain",
            )
        self.jacobian = _jacobian(values, half_width)
        self.jacobian_point = self.x.copy()
        return self.jacobian

    def _check_singular(self, where: str, a: np.ndarray, relative_error: float) -> None:
        """Stop if DF - I is singular to within the Jacobian's accuracy."""
        sv = np.linalg.svd(a, compute_uv=False)
        given = self.options.singular_tolerance
        threshold = 10.0 * relative_error if given is None else given
        if sv[-1] <= threshold * max(sv[0], 1.0):
            raise _Stop(
                "singular",
                f"{where}: DF - I is singular at x = {self.x!r} (singular values "
                f"{sv.min():.3e} .. {sv.max():.3e}, threshold {threshold:.1e} relative): a "
                "multiplier indistinguishable from 1, so no isolated fixed point here; "
                f"|F(x) - x| = {self.norm:.3e}",
            )

    def _line_search(self, where: str, dx: np.ndarray, h: np.ndarray) -> None:
        """Move to x + t dx for the first t = 1, 1/2, 1/4, ... that decreases the residual
        enough (Armijo); a trial point where the map is not finite counts as no decrease."""
        t = 1.0
        finite_trials = 0
        for _ in range(self.options.max_backtracks + 1):
            trial = self.x + t * dx
            trial_values = self.evaluate(trial[None, :])[0]
            if np.all(np.isfinite(trial_values)):
                finite_trials += 1
                trial_r = trial_values - trial
                trial_norm = float(np.linalg.norm(trial_r))
                if trial_norm <= (1.0 - _ARMIJO * t) * self.norm:
                    self.x, self.r, self.norm = trial, trial_r, trial_norm
                    self.iterations += 1
                    self.history.append(self.norm)
                    return
            t *= 0.5
        raise self._no_decrease(where, dx, h, finite_trials)

    def _no_decrease(self, where: str, dx: np.ndarray, h: np.ndarray, finite_trials: int) -> _Stop:
        """Why no damping of the Newton step dx decreased the residual: the map was not
        finite at any trial point, its noise floor (dx within a few difference steps h),
        or a stall (a longer dx)."""
        norm, n, noise = self.norm, self.n, self.options.noise
        smallest = 2.0**-self.options.max_backtracks
        if finite_trials == 0:
            return _Stop(
                "failed",
                f"{where}: return_map is not finite at any trial point along the Newton "
                f"step from x = {self.x!r} (damping down to {smallest:.1e}); "
                f"|F(x) - x| = {norm:.3e}",
            )
        reach = float(np.max(np.abs(dx) / h))
        stop = (
            f"the residual stopped decreasing at |F(x) - x| = {norm:.3e} (tolerance "
            f"{self.options.tolerance:.1e}) after {self.iterations} step(s): no damping down "
            f"to {smallest:.1e} of the Newton step decreased it"
        )
        if reach <= _NOISE_FLOOR_REACH:
            return _Stop(
                "noise_floor",
                f"{stop}, and that step is within {reach:.2g} times the difference "
                "step: the map's noise floor (or non-smoothness) at this scale"
                f"{_noise_note(norm, noise, n)}; x is the best point found",
            )
        return _Stop(
            "stalled",
            f"{stop}, a step {reach:.3g} times the difference step: a local "
            "minimum of |F(x) - x| that is no fixed point (none nearby), or a "
            f"Jacobian too inaccurate at this step{_noise_note(norm, noise, n)}; "
            "x is the best point found",
        )

    def _result(self, status: str, message: str) -> FixedPointResult:
        return FixedPointResult(
            x=_readonly(self.x.copy()),
            residual=_readonly(self.r.copy()),
            residual_norm=self.norm,
            iterations=self.iterations,
            evaluations=self.evaluate.evaluations,
            calls=self.evaluate.calls,
            status=status,
            message=message,
            jacobian=_readonly(self.jacobian),
            jacobian_point=_readonly(self.jacobian_point),
            step=_readonly(None if self.step is None else self.step.copy()),
            residual_history=tuple(self.history),
        )
