"""The paper's figures (Figs. 6-11 of Section IV) from a run's results.

Each ``figN`` function takes a :class:`~hopperpin.engine.results.SimResult` and
returns a :class:`matplotlib.figure.Figure`; none of them calls ``show()``.
Figures are built with :class:`matplotlib.figure.Figure` directly, not through
``pyplot``, so no window system is needed (rendering uses the Agg backend) and
no figure is kept alive behind the caller's back. In a notebook, a returned
figure displays as the cell's value.

Time plots shade the stance intervals (controller phase not flight), and mark in
:data:`PUSH_COLOR` each window in which a push acts on the body (``push_force``
non-zero), with its force written at the top. Fig. 6 draws the run's ground profile
(the flat floor as the line z = 0) and the hip's path while a push acts.

matplotlib is an optional dependency (``pip install 'hopperpin[viz]'``),
imported only when a figure is made.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from hopperpin.control.base import Phase
from hopperpin.engine.results import SimResult
from hopperpin.exceptions import MissingOptionalDependency
from hopperpin.files import atomic_write
from hopperpin.robot.zmp import point_mass_carries
from hopperpin.world.terrain import Terrain

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from hopperpin.robot.model import HopperModel

#: Fig. 6's colour of each trajectory; the 3-D view's trails use them (the CoM is black, as
#: the robot's body is orange).
TRAJECTORY_COLORS = {"hip": "#1f77b4", "com": "#000000", "ankle": "#2ca02c"}
#: Fig. 6's label of each trajectory.
TRAJECTORY_LABELS = {"hip": "hip", "com": "CoM", "ankle": "ankle"}
#: The pushes' colour, for their windows in the figures and their arrow in the 3-D view.
PUSH_COLOR = "#c51b7d"

_TIME_FIGSIZE = (8.5, 3.6)
_STANCE_COLOR = "0.9"


def _figure(figsize: tuple[float, float] = _TIME_FIGSIZE, nrows: int = 1) -> tuple[Figure, Any]:
    """A new Figure (not registered with pyplot) and its axes."""
    try:
        from matplotlib.figure import Figure
    except ImportError as exc:
        raise MissingOptionalDependency("matplotlib", "viz") from exc
    fig = Figure(figsize=figsize, layout="constrained")
    axes = fig.subplots(nrows, 1, sharex=True, squeeze=False)[:, 0]
    return fig, axes


def stance_intervals(result: SimResult) -> list[tuple[float, float]]:
    """Start and end times [s] of the stance intervals (controller phase != flight)."""
    t = np.asarray(result.t, dtype=float)
    stance = np.asarray(result.phase) != Phase.FLIGHT
    if t.size == 0:
        return []
    edges = np.flatnonzero(np.diff(stance.astype(np.int8)))
    starts = list(edges[~stance[edges]] + 1)
    ends = list(edges[stance[edges]] + 1)
    if stance[0]:
        starts.insert(0, 0)
    if stance[-1]:
        ends.append(len(t) - 1)
    return [(float(t[a]), float(t[b])) for a, b in zip(starts, ends, strict=True)]


def _shade_stance(ax: Axes, result: SimResult) -> None:
    for i, (a, b) in enumerate(stance_intervals(result)):
        ax.axvspan(a, b, color=_STANCE_COLOR, lw=0, zorder=0, label="stance" if i == 0 else None)


def _pushed(result: SimResult) -> np.ndarray:
    """Per sample, True where a push acts (``push_force`` finite and non-zero); all False
    for results that log no ``push_force`` (an environment's episode)."""
    if "push_force" not in result.arrays:
        return np.zeros(len(result.t), dtype=bool)
    f = np.asarray(result.push_force, dtype=float)
    return np.all(np.isfinite(f), axis=1) & np.any(f != 0.0, axis=1)


def push_intervals(result: SimResult) -> list[tuple[float, float, tuple[float, float]]]:
    """The windows in which a push acts, from the ``push_force`` channel.

    A sample's ``push_force`` is the force over the physics step that ends at it, so a
    window runs from one step (``record.dt``) before the first sample of a run of non-zero
    samples to the last one: with every step logged, the push's own window. With sparser
    logging it spans the logged steps the push acted in. Pushes that overlap make one
    window.

    Returns:
        Per window: start and end time [s], and the logged force of largest magnitude in
        it, (f_x, f_z) [N].
    """
    pushed = _pushed(result)
    if not pushed.any():
        return []
    t = np.asarray(result.t, dtype=float)
    f = np.asarray(result.push_force, dtype=float)
    edges = np.flatnonzero(np.diff(pushed.astype(np.int8))) + 1
    bounds = np.concatenate([[0], edges, [pushed.size]])
    windows = []
    for a, b in itertools.pairwise(bounds.tolist()):
        if not pushed[a]:
            continue
        peak = a + int(np.argmax(np.hypot(f[a:b, 0], f[a:b, 1])))
        force = (float(f[peak, 0]), float(f[peak, 1]))
        windows.append((float(t[a] - result.record.dt), float(t[b - 1]), force))
    return windows


def _mark_pushes(ax: Axes, result: SimResult, annotate: bool) -> None:
    """Shade each push window, and (``annotate``) write its force at the top."""
    for i, (a, b, (fx, fz)) in enumerate(push_intervals(result)):
        label = "push on the body, $(f_x, f_z)$" if i == 0 else None
        ax.axvspan(a, b, color=PUSH_COLOR, alpha=0.35, lw=0, zorder=0.5, label=label)
        if annotate:
            ax.annotate(
                f"({fx:.3g}, {fz:.3g}) N",
                xy=(b, 1.0),
                xycoords=("data", "axes fraction"),
                xytext=(2, -2),
                textcoords="offset points",
                ha="left",
                va="top",
                fontsize="x-small",
                color=PUSH_COLOR,
            )


def _time_axes(axes: Sequence[Axes], result: SimResult) -> None:
    for i, ax in enumerate(axes):
        _shade_stance(ax, result)
        _mark_pushes(ax, result, annotate=i == 0)
        ax.grid(True, lw=0.4, alpha=0.6)
        _legend(ax)
    t = np.asarray(result.t)
    if t.size > 1:
        axes[-1].set_xlim(float(t[0]), float(t[-1]))
    axes[-1].set_xlabel("time [s]")


def _legend(ax: Axes) -> None:
    """The axes' legend, outside on the right so it hides no data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small", borderaxespad=0.0)


def _desired_speed(result: SimResult) -> float | None:
    params = result.record.controller_params
    return None if params is None else params.desired_speed


# --------------------------------------------------------------------------- figures
def fig6(result: SimResult) -> Figure:
    """Fig. 6: hip, ankle and centre-of-mass trajectories in the x-z plane [m].

    The ground is the run's profile under the paths (the flat floor: z = 0); the hip's
    path is drawn over in :data:`PUSH_COLOR` where a push acts.
    """
    fig, (ax,) = _figure((8.5, 3.4))
    for name, style in (("hip", {"lw": 1.2}), ("com", {"lw": 1.0, "ls": "--"}), ("ankle", {})):
        xz = getattr(result, name)
        ax.plot(
            xz[:, 0],
            xz[:, 1],
            color=TRAJECTORY_COLORS[name],
            label=TRAJECTORY_LABELS[name],
            **{"lw": 1.2, **style},
        )
    _draw_ground(ax, result)
    pushed = _pushed(result)
    if pushed.any():
        hip = np.asarray(result.hip, dtype=float)
        ax.plot(
            np.where(pushed, hip[:, 0], np.nan),
            np.where(pushed, hip[:, 1], np.nan),
            color=PUSH_COLOR,
            lw=4.0,
            alpha=0.6,
            solid_capstyle="butt",
            zorder=1.5,
            label="hip while pushed",
        )
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.set_title("Fig. 6  Hip, ankle and CoM trajectories")
    ax.grid(True, lw=0.4, alpha=0.6)
    _legend(ax)
    return fig


def _draw_ground(ax: Axes, result: SimResult) -> None:
    """The ground under Fig. 6's paths: z = 0, or the run's profile over their x range."""
    terrain = Terrain(result.record.ground.profile)
    if terrain.is_flat:
        ax.axhline(0.0, color="0.4", lw=0.8)
        return
    xs = np.concatenate(
        [np.asarray(getattr(result, n), dtype=float)[:, 0] for n in TRAJECTORY_COLORS]
    )
    xs = xs[np.isfinite(xs)]
    if xs.size == 0 or not xs.max() > xs.min():
        return
    x, z = terrain.section(float(xs.min()), float(xs.max()))
    ax.plot(x, z, color="0.4", lw=0.8, label="ground")


def fig7(result: SimResult) -> Figure:
    """Fig. 7: joint torques tau_1 (ankle), tau_2 (knee), tau_3 (hip) [N m] vs time."""
    fig, (ax,) = _figure()
    for j, name in enumerate(("ankle", "knee", "hip")):
        ax.plot(result.t, result.tau[:, j], lw=0.9, label=f"$\\tau_{j + 1}$ ({name})")
    ax.set_ylabel("torque [N m]")
    ax.set_title("Fig. 7  Joint torques")
    _time_axes([ax], result)
    return fig


def fig8(result: SimResult) -> Figure:
    """Fig. 8: virtual spring force, x and z components and magnitude [N] vs time."""
    fig, (ax,) = _figure()
    f = np.asarray(result.spring_force, dtype=float)
    ax.plot(result.t, f[:, 0], lw=0.9, label="$F_x$")
    ax.plot(result.t, f[:, 1], lw=0.9, label="$F_z$")
    ax.plot(result.t, np.hypot(f[:, 0], f[:, 1]), lw=0.9, ls="--", label="$|F|$")
    ax.set_ylabel("spring force [N]")
    ax.set_title("Fig. 8  Virtual spring force")
    _time_axes([ax], result)
    return fig


def fig9(result: SimResult) -> Figure:
    """Fig. 9: contact forces f_cx1, f_cx2 (friction) and f_cz1, f_cz2 (normal) [N] vs time.

    Point 1 is the heel (H1), point 2 the toe (H2).
    """
    fig, (ax_x, ax_z) = _figure((8.5, 5.0), nrows=2)
    f = np.asarray(result.contact_force, dtype=float)
    for i, name in enumerate(("heel", "toe")):
        ax_x.plot(result.t, f[:, i, 0], lw=0.9, label=f"$f_{{cx{i + 1}}}$ ({name})")
        ax_z.plot(result.t, f[:, i, 1], lw=0.9, label=f"$f_{{cz{i + 1}}}$ ({name})")
    ax_x.set_ylabel("friction [N]")
    ax_z.set_ylabel("normal [N]")
    ax_x.set_title("Fig. 9  Contact forces")
    _time_axes([ax_x, ax_z], result)
    return fig


def fig10(
    result: SimResult, hopper: HopperModel | None = None, load_fraction: float = 0.1
) -> Figure:
    """Fig. 10: ZMP relative to the foot centre (ankle x) [m] vs time.

    Both estimates are shown: the centre of pressure of the contact forces and
    the point-mass ZMP of eq. (22). They are NaN in flight, hence the gaps.
    Eq. (22) divides by zddot_c + g, which is 0 in free fall: it is drawn where
    the point mass carries at least ``load_fraction`` of its weight
    (:func:`hopperpin.robot.zmp.point_mass_carries`, as the hop metrics count it).
    The heel and toe positions bound the support.

    Args:
        result: The run.
        hopper: The robot model, for the heel and toe positions (default: the
            URDF recorded in the results, or the shipped one).
        load_fraction: Share of the weight below which eq. (22) is not drawn.
    """
    hopper = hopper or result.record.load_model()
    fig, (ax,) = _figure()
    ankle_x = np.asarray(result.ankle[:, 0], dtype=float)
    carried = point_mass_carries(result.hip_acceleration, load_fraction, hopper.gravity)
    ax.plot(
        result.t,
        np.where(carried, np.asarray(result.zmp_point_mass) - ankle_x, np.nan),
        lw=0.8,
        ls="--",
        color="tab:orange",
        alpha=0.7,
        label=f"ZMP (point mass, eq. 22; load >= {load_fraction:.0%})",
    )
    # The centre of pressure, the multibody robot's ZMP, drawn on top.
    ax.plot(
        result.t,
        np.asarray(result.zmp_cop) - ankle_x,
        lw=1.4,
        color="tab:blue",
        zorder=3,
        label="ZMP (centre of pressure)",
    )
    d_heel, d_toe = hopper.contact_points_in_foot()[:, 0]
    ax.axhline(d_heel, color="k", lw=0.8, ls=":", label="heel / toe")
    ax.axhline(d_toe, color="k", lw=0.8, ls=":")
    ax.set_ylabel("ZMP - ankle x [m]")
    ax.set_title("Fig. 10  ZMP relative to the foot centre")
    span = max(abs(d_heel), abs(d_toe))
    ax.set_ylim(-1.6 * span, 1.6 * span)
    _time_axes([ax], result)
    return fig


def fig11(result: SimResult) -> Figure:
    """Fig. 11: forward velocity of the hip [m/s] vs time, with the desired speed."""
    fig, (ax,) = _figure()
    ax.plot(result.t, result.hip_velocity[:, 0], lw=1.0, label="hip $\\dot x$")
    desired = _desired_speed(result)
    if desired is not None:
        ax.axhline(desired, color="k", lw=0.9, ls="--", label=f"desired ({desired:g} m/s)")
    ax.set_ylabel("forward velocity [m/s]")
    ax.set_title("Fig. 11  Forward velocity")
    _time_axes([ax], result)
    return fig


#: File stem -> figure function, in the paper's order.
FIGURES: dict[str, Callable[[SimResult], Figure]] = {
    "fig06_trajectories": fig6,
    "fig07_joint_torques": fig7,
    "fig08_spring_force": fig8,
    "fig09_contact_forces": fig9,
    "fig10_zmp": fig10,
    "fig11_forward_velocity": fig11,
}


def paper_figures(result: SimResult) -> dict[str, Figure]:
    """Figs. 6-11 of the run, keyed by file stem (see ``FIGURES``)."""
    return {stem: make(result) for stem, make in FIGURES.items()}


def save_figure(fig: Figure, path: str | os.PathLike[str], dpi: int = 150) -> Path:
    """Save ``fig`` to ``path`` atomically; the format follows the suffix."""
    target = Path(path)
    fmt = target.suffix.lstrip(".").lower() or "png"
    with atomic_write(target, "wb") as handle:
        fig.savefig(handle, format=fmt, dpi=dpi)
    return target


def save_figures(
    result: SimResult,
    out_dir: str | os.PathLike[str],
    formats: Sequence[str] = ("png", "svg"),
    dpi: int = 150,
) -> list[Path]:
    """Write Figs. 6-11 to ``out_dir`` as ``fig06_trajectories.png`` etc.

    Each file is written atomically (a temporary file in ``out_dir``, then
    renamed).

    Args:
        result: The run.
        out_dir: Folder to write into (created if needed).
        formats: File formats, as matplotlib names them.
        dpi: Resolution of raster formats.

    Returns:
        The files written.

    Raises:
        MissingOptionalDependency: matplotlib is not installed.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    for stem, make in FIGURES.items():
        fig = make(result)
        for fmt in formats:
            written.append(save_figure(fig, out / f"{stem}.{fmt}", dpi=dpi))
    return written
