"""The paper's figures: content, stance shading, atomic saving, missing matplotlib."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from matplotlib.figure import Figure

from hopperpin import MissingOptionalDependency
from hopperpin.engine.results import SimResult
from hopperpin.figures import paper as plots
from hopperpin.run.scenarios import get_scenario


@pytest.fixture(scope="module")
def hop_result() -> SimResult:
    """The paper's run up to just after the first stance (about 0.6 s)."""
    cfg = get_scenario("paper")
    return replace(cfg, sim=replace(cfg.sim, duration=0.6)).run()


@pytest.fixture(scope="module")
def drop_result() -> SimResult:
    cfg = get_scenario("drop")
    return replace(cfg, sim=replace(cfg.sim, duration=0.1)).run()


def _lines(fig: Figure) -> dict[str, np.ndarray]:
    """Every labelled line of the figure: label -> y data."""
    return {
        line.get_label(): np.asarray(line.get_ydata(), dtype=float)
        for ax in fig.axes
        for line in ax.get_lines()
        if not line.get_label().startswith("_")
    }


def test_every_figure_is_a_figure_with_titles(hop_result: SimResult) -> None:
    figs = plots.paper_figures(hop_result)
    assert list(figs) == list(plots.FIGURES)
    for stem, fig in figs.items():
        assert isinstance(fig, Figure)
        number = int(stem[3:5])
        assert fig.axes[0].get_title().startswith(f"Fig. {number}")
        for ax in fig.axes:
            assert ax.get_ylabel()
        assert "[" in fig.axes[-1].get_xlabel()


def test_fig6_trajectories(hop_result: SimResult) -> None:
    lines = _lines(plots.fig6(hop_result))
    assert set(lines) == {"hip", "CoM", "ankle"}
    np.testing.assert_array_equal(lines["hip"], hop_result.hip[:, 1])
    np.testing.assert_array_equal(lines["ankle"], hop_result.ankle[:, 1])


def test_fig7_torques(hop_result: SimResult) -> None:
    lines = _lines(plots.fig7(hop_result))
    assert len(lines) == 3
    for j, y in enumerate(lines.values()):
        np.testing.assert_array_equal(y, hop_result.tau[:, j])


def test_fig8_spring_force_magnitude(hop_result: SimResult) -> None:
    lines = _lines(plots.fig8(hop_result))
    f = hop_result.spring_force
    np.testing.assert_allclose(lines["$|F|$"], np.hypot(f[:, 0], f[:, 1]))
    assert np.max(lines["$|F|$"]) > 0


def test_fig9_contact_forces(hop_result: SimResult) -> None:
    fig = plots.fig9(hop_result)
    lines = _lines(fig)
    assert len(fig.axes) == 2
    np.testing.assert_array_equal(lines["$f_{cz1}$ (heel)"], hop_result.contact_force[:, 0, 1])
    np.testing.assert_array_equal(lines["$f_{cx2}$ (toe)"], hop_result.contact_force[:, 1, 0])


def test_fig10_zmp_is_relative_to_the_ankle_with_gaps(hop_result: SimResult) -> None:
    fig = plots.fig10(hop_result)
    lines = _lines(fig)
    cop = lines["ZMP (centre of pressure)"]
    np.testing.assert_array_equal(cop, hop_result.zmp_cop - hop_result.ankle[:, 0])
    assert np.isnan(cop[0])  # flight at the start: a gap
    assert np.isfinite(cop).any()
    dotted = [line for line in fig.axes[0].get_lines() if line.get_linestyle() == ":"]
    bounds = sorted(float(line.get_ydata()[0]) for line in dotted)
    assert bounds == pytest.approx([-0.1, 0.1])


def test_fig11_desired_speed(hop_result: SimResult, drop_result: SimResult) -> None:
    lines = _lines(plots.fig11(hop_result))
    np.testing.assert_array_equal(lines["hip $\\dot x$"], hop_result.hip_velocity[:, 0])
    desired = [k for k in lines if k.startswith("desired")]
    assert desired and lines[desired[0]][0] == pytest.approx(1.0)
    assert not any(k.startswith("desired") for k in _lines(plots.fig11(drop_result)))


def test_stance_is_shaded(hop_result: SimResult) -> None:
    intervals = plots.stance_intervals(hop_result)
    assert len(intervals) >= 1
    a, _ = intervals[0]
    t, phase = hop_result.t, hop_result.phase
    assert phase[np.searchsorted(t, a)] != 0 and phase[np.searchsorted(t, a) - 1] == 0
    ax = plots.fig7(hop_result).axes[0]
    assert len(ax.patches) == len(intervals)


def test_stance_intervals_edges() -> None:
    t = np.arange(8.0)

    class Fake:
        pass

    r = Fake()
    r.t = t  # type: ignore[attr-defined]
    r.phase = np.array([1, 1, 0, 0, 2, 1, 0, 1])  # type: ignore[attr-defined]
    assert plots.stance_intervals(r) == [(0.0, 2.0), (4.0, 6.0), (7.0, 7.0)]  # type: ignore[arg-type]
    r.phase = np.zeros(8)  # type: ignore[attr-defined]
    assert plots.stance_intervals(r) == []  # type: ignore[arg-type]


def test_save_figures_writes_png_and_svg_atomically(drop_result: SimResult, tmp_path: Path) -> None:
    out = tmp_path / "figs"
    written = plots.save_figures(drop_result, out)
    assert len(written) == 12
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in written)
    for p in written:
        head = p.read_bytes()[:8]
        if p.suffix == ".png":
            assert head.startswith(b"\x89PNG")
        else:
            assert b"<?xml" in head or b"<svg" in p.read_bytes()[:400]


def test_no_pyplot_figures_are_left_open(drop_result: SimResult) -> None:
    plots.paper_figures(drop_result)
    if "matplotlib.pyplot" in sys.modules:
        assert sys.modules["matplotlib.pyplot"].get_fignums() == []


def test_missing_matplotlib(drop_result: SimResult, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)
    with pytest.raises(MissingOptionalDependency, match="matplotlib"):
        plots.fig7(drop_result)


# --------------------------------------------------------------------------- the world
_PUSHES = [
    {"force": [30.0, -40.0], "start": 0.7, "duration": 0.05},
    {"force": [-60.0, 25.0], "start": 0.95, "duration": 0.1},
]


@pytest.fixture(scope="module")
def push_result() -> SimResult:
    """The paper's run for 1.2 s with every step logged, pushed twice."""
    cfg = get_scenario("paper").with_overrides(
        {"sim.duration": 1.2, "sim.log_every": 1, "pushes": _PUSHES}
    )
    return cfg.run()


def _push_patches(ax) -> list:
    from matplotlib.colors import to_hex

    return [p for p in ax.patches if to_hex(p.get_facecolor()) == plots.PUSH_COLOR]


def test_push_windows_are_the_pushes(push_result: SimResult) -> None:
    """With every step logged, each window is its push's [start, start + duration] (the
    steps whose midpoint falls in it), with its force; the samples inside are exactly the
    non-zero ones of push_force."""
    windows = plots.push_intervals(push_result)
    assert len(windows) == len(_PUSHES)
    for (a, b, force), push in zip(windows, _PUSHES, strict=True):
        assert a == pytest.approx(push["start"], abs=1e-9)
        assert b == pytest.approx(push["start"] + push["duration"], abs=1e-9)
        assert force == pytest.approx(tuple(push["force"]))
    t = push_result.t
    inside = np.zeros(len(t), dtype=bool)
    for a, b, _ in windows:
        inside |= (t > a + 1e-12) & (t <= b + 1e-12)
    np.testing.assert_array_equal(inside, np.any(push_result.push_force != 0.0, axis=1))


def test_time_figures_mark_each_push_and_say_so(push_result: SimResult) -> None:
    windows = plots.push_intervals(push_result)
    for stem, make in plots.FIGURES.items():
        if stem.startswith("fig06"):
            continue
        fig = make(push_result)
        for i, ax in enumerate(fig.axes):
            patches = _push_patches(ax)
            assert len(patches) == len(windows), stem
            for patch, (a, b, _) in zip(patches, windows, strict=True):
                box = patch.get_bbox()  # in data x
                assert (box.x0, box.x1) == pytest.approx((a, b))
            labels = ax.get_legend_handles_labels()[1]
            assert sum(label.startswith("push on the body") for label in labels) == 1, stem
            texts = [t.get_text() for t in ax.texts]
            if i == 0:  # each push's force written at the top of the first axes
                assert texts == ["(30, -40) N", "(-60, 25) N"], stem
            else:
                assert texts == []


def test_a_run_without_pushes_has_no_push_marks(hop_result: SimResult) -> None:
    assert plots.push_intervals(hop_result) == []
    for fig in plots.paper_figures(hop_result).values():
        for ax in fig.axes:
            assert _push_patches(ax) == [] and len(ax.texts) == 0
            assert not any("push" in label for label in ax.get_legend_handles_labels()[1])
    lines = plots.fig6(hop_result).axes[0].get_lines()
    assert [line.get_label() for line in lines[:3]] == ["hip", "CoM", "ankle"]
    (floor,) = lines[3:]  # the floor, z = 0, unlabelled as before
    assert floor.get_label().startswith("_") and list(floor.get_ydata()) == [0.0, 0.0]


def test_fig6_marks_the_hip_while_pushed(push_result: SimResult) -> None:
    (line,) = [
        line
        for line in plots.fig6(push_result).axes[0].get_lines()
        if line.get_label() == "hip while pushed"
    ]
    acting = np.any(push_result.push_force != 0.0, axis=1)
    x, z = (np.asarray(d, dtype=float) for d in line.get_data())
    np.testing.assert_array_equal(np.isfinite(x), acting)
    np.testing.assert_array_equal(z[acting], push_result.hip[acting, 1])


def test_fig6_draws_the_ground_profile() -> None:
    """On the slope scenario's ground, Fig. 6's ground is z = (x - start) tan(angle) from
    the slope's start, over the paths' x range."""
    cfg = get_scenario("slope").with_overrides({"sim.duration": 4.0, "sim.log_every": 50})
    result = cfg.run()
    profile = result.record.ground.profile
    (line,) = [
        line for line in plots.fig6(result).axes[0].get_lines() if line.get_label() == "ground"
    ]
    x, z = (np.asarray(d, dtype=float) for d in line.get_data())
    np.testing.assert_allclose(
        z, np.maximum(x - profile.start, 0.0) * np.tan(profile.angle), atol=1e-12
    )
    paths = np.concatenate([result.hip[:, 0], result.com[:, 0], result.ankle[:, 0]])
    assert (x.min(), x.max()) == (paths.min(), paths.max())
    assert z.max() > 0.05


def test_results_that_log_no_push_force_have_no_push_marks(push_result: SimResult) -> None:
    unlogged = replace(
        push_result, arrays={k: v for k, v in push_result.arrays.items() if k != "push_force"}
    )
    assert plots.push_intervals(unlogged) == []
    for fig in plots.paper_figures(unlogged).values():
        assert all(_push_patches(ax) == [] for ax in fig.axes)
