"""The robustness maps as one figure (:mod:`hopperpin.sweeps.robustness`).

:func:`robustness_figure` draws four panels from the sweeps of ``configs/sweeps/``: the
push survived against the gait phase it lands in, the step and the slope survived at each
speed (the paper's controller and, where given, the one with heights from its foothold),
and the share of runs that cross rough ground against its amplitude. matplotlib is
imported only when the figure is made.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from hopperpin.sweeps.robustness import survival_rate, survived_range

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from hopperpin.sweeps.run import SweepResult

#: For each sweep the figure reads, by key, the swept size and the grouping field.
PANELS: dict[str, tuple[str, str | None]] = {
    "push": ("pushes[0].force[0]", "pushes[0].phase"),
    "steps": ("ground.profile.steps[0][1]", "controller.desired_speed"),
    "steps_foothold": ("ground.profile.steps[0][1]", "controller.desired_speed"),
    "slope": ("ground.profile.angle", "controller.desired_speed"),
    "slope_foothold": ("ground.profile.angle", "controller.desired_speed"),
    "rough": ("ground.profile.amplitude", None),
}
_PAPER, _FOOTHOLD = "#1f77b4", "#ff7f0e"


def _ranges(
    ax: Axes,
    results: Mapping[str, SweepResult],
    key: str,
    scale: float,
    unit: str,
    title: str,
) -> None:
    """Horizontal bars, one per group (and per variant), from the lowest to the highest
    size survived."""
    variants = [(key, "paper's controller", _PAPER)]
    if f"{key}_foothold" in results:
        variants.append((f"{key}_foothold", "heights from the foothold", _FOOTHOLD))
    labels: list[str] = []
    edges: list[float] = [0.0]
    height = 0.8 / len(variants)
    for j, (name, label, colour) in enumerate(variants):
        size, group = PANELS[name]
        ranges = survived_range(results[name], size, group)
        for i, (g, r) in enumerate(ranges.items()):
            if j == 0:
                labels.append(f"{g:g} m/s" if isinstance(g, float) else str(g))
            y = i + (j - (len(variants) - 1) / 2) * height
            ax.barh(
                y,
                (r.highest - r.lowest) * scale,
                left=r.lowest * scale,
                height=height * 0.9,
                color=colour,
                label=label if i == 0 else None,
            )
            edges += [r.lowest * scale, r.highest * scale]
            for edge in (r.lowest, r.highest):
                ax.annotate(
                    f"{edge * scale:+.3g}",
                    (edge * scale, y),
                    xytext=(3 if edge > 0 else -3, 0),
                    textcoords="offset points",
                    ha="left" if edge > 0 else "right",
                    va="center",
                    fontsize=7,
                )
    ax.set_yticks(range(len(labels)), labels)
    ax.axvline(0.0, color="0.3", lw=0.8)
    ax.set_xlabel(unit)
    ax.set_title(title, fontsize=10)
    span = max(edges) - min(edges) or 1.0
    ax.set_xlim(min(edges) - 0.2 * span, max(edges) + 0.2 * span)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=2, frameon=False)


def robustness_figure(results: Mapping[str, SweepResult]) -> Figure:
    """The robustness maps of the sweeps in ``results`` (keys of :data:`PANELS`; each
    panel drawn whose sweeps are there)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10.0, 7.0), layout="constrained")
    axes = fig.subplots(2, 2).ravel()
    if "push" in results:
        _ranges(
            axes[0],
            results,
            "push",
            1.0,
            "horizontal push f_x for 0.1 s [N]",
            "push survived, by the gait phase it starts in (1 m/s)",
        )
    if "steps" in results:
        _ranges(axes[1], results, "steps", 100.0, "step height [cm]", "step survived, by speed")
    if "slope" in results:
        _ranges(
            axes[2],
            results,
            "slope",
            180.0 / math.pi,
            "slope angle [deg], uphill > 0",
            "slope survived, by speed",
        )
    if "rough" in results:
        ax: Any = axes[3]
        amplitude, share, counts = survival_rate(results["rough"], PANELS["rough"][0])
        ax.plot(amplitude * 100.0, share * 100.0, "o-", color=_PAPER)
        ax.set_ylim(-5.0, 105.0)
        ax.set_xlabel("rough ground amplitude [cm] (knots every 0.2 m)")
        ax.set_ylabel(f"runs that survive [%] (of {int(np.max(counts))} seeds)")
        ax.set_title("rough ground crossed, by amplitude (1 m/s)", fontsize=10)
        ax.grid(alpha=0.3)
    for ax in axes:
        if not ax.has_data():
            ax.set_axis_off()
    return fig
