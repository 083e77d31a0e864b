"""A sweep's figures: line plots of a 1-D sweep, heat maps of a 2-D one.

:func:`sweep_figures` draws a :class:`~hopperpin.sweeps.run.SweepResult`:

* one swept field (a grid, a list or random samples): ``sweep_lines``, the mean
  speed of the last hops against the desired speed, the worst speed error
  against the tolerance, the smallest ZMP margins and, with multipliers, the
  spectral radius, each run marked by its outcome;
* two swept fields on a grid: heat maps over the grid, ``sweep_outcome`` (stable,
  completed but not stable, fell, diverged: the region of stable hopping),
  ``sweep_speed_error`` (the worst speed error of the last hops) and, with
  multipliers, ``sweep_spectral_radius``; from a list or random samples, the
  same as scatter plots;
* three or more fields: nothing (a table is the way to read them).

The figures are :class:`matplotlib.figure.Figure` objects made without pyplot,
as in :mod:`hopperpin.figures.paper`; matplotlib is imported only here, when a figure
is made.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hopperpin.control.registry import get_controller_kind
from hopperpin.exceptions import MissingOptionalDependency, counted
from hopperpin.figures.paper import save_figure

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from hopperpin.sweeps.run import SweepResult

#: The figures a sweep may draw, by file stem.
FIGURE_STEMS = ("sweep_lines", "sweep_outcome", "sweep_speed_error", "sweep_spectral_radius")

#: The outcomes of runs as the figures colour them, (label, colour) pairs.
OUTCOMES: tuple[tuple[str, str], ...] = (
    ("stable", "#2ca02c"),
    ("completed, not stable", "#f2b705"),
    ("fell", "#d62728"),
    ("diverged", "#000000"),
)


def outcome_codes(result: SweepResult) -> np.ndarray:
    """Each run's outcome as an index into :data:`OUTCOMES` (-1: another status)."""
    status = result.column("status")
    stable = result.column("stable")
    codes = np.full(len(status), -1)
    codes[(status == "completed") & stable] = 0
    codes[(status == "completed") & ~stable] = 1
    codes[status == "fell"] = 2
    codes[status == "diverged"] = 3
    return codes


def _figure(nrows: int = 1, figsize: tuple[float, float] = (6.4, 4.8)) -> tuple[Figure, Any]:
    try:
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise MissingOptionalDependency("matplotlib", "viz") from exc
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.subplots(nrows, 1, sharex=True, squeeze=False)[:, 0]


def _desired(result: SweepResult) -> np.ndarray | None:
    """Each run's desired speed [m/s], NaN for a run whose controller regulates none; None
    when no run's does (:meth:`hopperpin.control.registry.ControllerKind.desired_speed`)."""
    speeds = [
        get_controller_kind(cfg.controller_kind).desired_speed(cfg.controller)
        for cfg in (result.spec.configs[i] for i in result.column("run"))
    ]
    if all(s is None for s in speeds):
        return None
    return np.array([np.nan if s is None else s for s in speeds])


def _mark_outcomes(ax: Axes, x: np.ndarray, y: np.ndarray, codes: np.ndarray) -> None:
    for code, (label, color) in enumerate(OUTCOMES):
        sel = codes == code
        if sel.any():
            marker = "o" if code < 2 else "x"
            ax.plot(x[sel], y[sel], marker, color=color, ms=5, ls="none", label=label)


def _is_numeric(values: Sequence[Any]) -> bool:
    return all(isinstance(v, (int, float)) for v in values)


def _coordinates(result: SweepResult, field: str) -> tuple[np.ndarray, list[str] | None]:
    """A swept field's values as plot coordinates; text values (or booleans) at 0, 1, ...
    in the spec's order, with their labels."""
    axis = next(a for a in result.spec.axes if a.field == field)
    values = result.column(field)
    if _is_numeric(axis.values) and not any(isinstance(v, bool) for v in axis.values):
        return values.astype(float), None
    labels = list(dict.fromkeys(str(v) for v in axis.values))
    return np.array([labels.index(str(v)) for v in values], dtype=float), labels


def _lines(result: SweepResult) -> Figure:
    axis = result.spec.axes[0]
    x, labels = _coordinates(result, axis.field)
    order = np.argsort(x, kind="stable")
    codes = outcome_codes(result)[order]
    x = x[order]
    multipliers = "spectral_radius" in {c.name for c in result.columns}
    fig, axes = _figure(4 if multipliers else 3, (7.0, 8.5 if multipliers else 7.0))
    speed = result.column("mean_speed")[order]
    desired = _desired(result)
    ax = axes[0]
    if desired is not None:
        ax.plot(x, desired[order], "-", color="0.5", lw=1.0, label="desired speed")
    ax.plot(x, speed, "-", color="0.8", lw=0.8)
    _mark_outcomes(ax, x, speed, codes)
    ax.set_ylabel("mean speed, last hops [m/s]")
    ax.legend(fontsize="small")
    ax = axes[1]
    error = result.column("worst_speed_error")[order]
    ax.plot(x, error, "-", color="0.8", lw=0.8)
    _mark_outcomes(ax, x, error, codes)
    ax.axhline(result.spec.speed_tolerance, color="0.5", lw=1.0, ls="--", label="tolerance")
    ax.set_ylabel("worst speed error [m/s]")
    ax.legend(fontsize="small")
    ax = axes[2]
    for name, style, label in (
        ("min_cop_margin", "-", "centre of pressure"),
        ("min_point_mass_margin", "--", "eq. (22)"),
    ):
        ax.plot(x, 100 * result.column(name)[order], style, color="#1f77b4", lw=1.0, label=label)
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_ylabel("smallest ZMP margin [cm]")
    ax.legend(fontsize="small")
    if multipliers:
        ax = axes[3]
        radius = result.column("spectral_radius")[order]
        ax.plot(x, radius, "-", color="0.8", lw=0.8)
        _mark_outcomes(ax, x, radius, codes)
        ax.axhline(1.0, color="0.5", lw=1.0, ls="--")
        ax.set_ylabel("spectral radius")
    for ax in axes:
        ax.grid(True, lw=0.4, alpha=0.6)
        if axis.scale == "log":
            ax.set_xscale("log")
    if labels is not None:
        axes[-1].set_xticks(np.arange(len(labels)), labels)
    axes[-1].set_xlabel(axis.field)
    fig.suptitle(f"sweep {result.spec.name}: {counted(len(x), 'run')}")
    return fig


def _grid_shape(result: SweepResult) -> tuple[list[Any], list[Any], tuple[int, int]]:
    ya, xa = result.spec.axes
    return list(ya.values), list(xa.values), (len(ya.values), len(xa.values))


def _grid_values(result: SweepResult, values: np.ndarray, fill: float) -> np.ndarray:
    """A column laid on the grid (first field down, second across); missing runs ``fill``."""
    _, _, shape = _grid_shape(result)
    grid = np.full(shape[0] * shape[1], fill, dtype=float)
    grid[result.column("run")] = values
    return grid.reshape(shape)


def _ticks(ax: Axes, values: list[Any], which: str) -> None:
    step = max(1, len(values) // 10)
    positions = np.arange(0, len(values), step)
    labels = [
        f"{values[k]:.4g}"
        if isinstance(values[k], (int, float)) and not isinstance(values[k], bool)
        else str(values[k])
        for k in positions
    ]
    if which == "x":
        ax.set_xticks(positions, labels, rotation=45 if len(positions) > 6 else 0)
    else:
        ax.set_yticks(positions, labels)


#: The colour map of a value's heat map; a cell without a value is grey.
_VALUES = "viridis"


def _value_map() -> Any:
    from matplotlib import colormaps

    return colormaps[_VALUES].with_extremes(bad="0.85")


def _norm(values: np.ndarray) -> Any:
    """A log colour scale for positive values over more than two decades, else linear."""
    from matplotlib.colors import LogNorm, Normalize

    finite = values[np.isfinite(values)]
    if finite.size and finite.min() > 0 and finite.max() > 100 * finite.min():
        return LogNorm(finite.min(), finite.max())
    return Normalize()


def _completed_only(result: SweepResult, values: np.ndarray) -> np.ndarray:
    """``values`` with NaN for the runs that did not complete (their figures are of a
    truncated run)."""
    return np.where(result.column("status") == "completed", values, np.nan)


def _heat(
    result: SweepResult, values: np.ndarray, title: str, label: str, *, outcome: bool = False
) -> Figure:
    fig, (ax,) = _figure(1, (7.0, 5.2))
    ys, xs, _ = _grid_shape(result)
    grid = _grid_values(result, values, -1.0 if outcome else np.nan)
    if outcome:
        from matplotlib.colors import BoundaryNorm, ListedColormap
        from matplotlib.patches import Patch

        cmap = ListedColormap(["#ffffff"] + [c for _, c in OUTCOMES])
        norm = BoundaryNorm(np.arange(-1.5, len(OUTCOMES)), cmap.N)
        ax.imshow(grid, origin="lower", aspect="auto", cmap=cmap, norm=norm)
        shown = sorted(set(grid.ravel().astype(int)) - {-1})
        ax.legend(
            handles=[Patch(color=OUTCOMES[k][1], label=OUTCOMES[k][0]) for k in shown],
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            fontsize="small",
        )
    else:
        masked = np.ma.masked_invalid(grid)
        image = ax.imshow(
            masked, origin="lower", aspect="auto", cmap=_value_map(), norm=_norm(grid)
        )
        fig.colorbar(image, ax=ax, label=label)
    ya, xa = result.spec.axes
    _ticks(ax, xs, "x")
    _ticks(ax, ys, "y")
    ax.set_xlabel(xa.field + (" (log spaced)" if xa.scale == "log" else ""))
    ax.set_ylabel(ya.field + (" (log spaced)" if ya.scale == "log" else ""))
    ax.set_title(title)
    return fig


def _scatter(
    result: SweepResult, values: np.ndarray, title: str, label: str, *, outcome: bool = False
) -> Figure:
    fig, (ax,) = _figure(1, (7.0, 5.2))
    ya, xa = result.spec.axes
    x, xlabels = _coordinates(result, xa.field)
    y, ylabels = _coordinates(result, ya.field)
    if outcome:
        codes = values.astype(int)
        for code, (name, color) in enumerate(OUTCOMES):
            sel = codes == code
            if sel.any():
                ax.scatter(x[sel], y[sel], s=18, color=color, label=name)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")
    else:
        ok = np.isfinite(values)
        ax.scatter(x[~ok], y[~ok], s=18, color="0.75", marker="x", label="no value")
        points = ax.scatter(x[ok], y[ok], s=18, c=values[ok], cmap=_value_map(), norm=_norm(values))
        fig.colorbar(points, ax=ax, label=label)
    for axis, set_scale in ((xa, ax.set_xscale), (ya, ax.set_yscale)):
        if axis.scale == "log":
            set_scale("log")
    if xlabels is not None:
        ax.set_xticks(np.arange(len(xlabels)), xlabels)
    if ylabels is not None:
        ax.set_yticks(np.arange(len(ylabels)), ylabels)
    ax.set_xlabel(xa.field)
    ax.set_ylabel(ya.field)
    ax.set_title(title)
    ax.grid(True, lw=0.4, alpha=0.6)
    return fig


def sweep_figures(result: SweepResult) -> dict[str, Figure]:
    """The figures of a sweep (see the module docstring), by file stem; empty for a sweep
    of three or more fields.

    Raises:
        MissingOptionalDependency: matplotlib is not installed.
    """
    axes = result.spec.axes
    if not result.rows:
        return {}
    if len(axes) == 1:
        return {"sweep_lines": _lines(result)}
    if len(axes) != 2:
        return {}
    draw = _heat if result.spec.mode == "grid" else _scatter
    name = result.spec.name
    tol = result.spec.speed_tolerance
    last = result.spec.last_hops
    figures = {
        "sweep_outcome": draw(
            result,
            outcome_codes(result).astype(float),
            f"{name}: outcome\nstable: each of the last {counted(last, 'hop')} within "
            f"{tol:g} m/s of the desired speed",
            "",
            outcome=True,
        ),
        "sweep_speed_error": draw(
            result,
            _completed_only(result, result.column("worst_speed_error")),
            f"{name}: worst speed error of the last {counted(last, 'hop')}\n"
            "(grey: the run did not complete)",
            "|hop mean speed - desired speed| [m/s]",
        ),
    }
    if "spectral_radius" in {c.name for c in result.columns}:
        figures["sweep_spectral_radius"] = draw(
            result,
            _completed_only(result, result.column("spectral_radius")),
            f"{name}: spectral radius of the gait's return map\n(< 1: stable; grey: none)",
            "largest |Floquet multiplier|",
        )
    return figures


def save_sweep_figures(
    result: SweepResult,
    out_dir: str | os.PathLike[str],
    formats: Sequence[str] = ("png",),
    dpi: int = 150,
) -> list[Path]:
    """Write :func:`sweep_figures` into ``out_dir`` (``sweep_outcome.png`` ...), atomically,
    and remove the figures of :data:`FIGURE_STEMS` in those formats that this sweep does
    not draw (left by another sweep in the folder), so that the folder shows this one's.

    Returns:
        The files written (none for a sweep of three or more fields).
    """
    out = Path(out_dir)
    written = []
    figures = sweep_figures(result)
    for stem, fig in figures.items():
        for fmt in formats:
            written.append(save_figure(fig, out / f"{stem}.{fmt}", dpi=dpi))
    for stem in set(FIGURE_STEMS) - set(figures):
        for fmt in formats:
            (out / f"{stem}.{fmt}").unlink(missing_ok=True)
    return written
