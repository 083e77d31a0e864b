"""The exported HTML replay in a real browser: headless Chromium draws the robot, without errors.

Chromium opens the file from ``file://`` with software WebGL (SwiftShader) and
takes a screenshot. The same scene without the robot is the reference: the
pixels must differ in the middle of the view, where the robot stands, and the
robot's orange body must be there. A script hooked in front of the page turns
``console.error``, ``console.warn``, uncaught exceptions and unhandled promise
rejections into tagged log lines that are looked for in Chromium's log.

Without Chromium the tests fail when ``CI`` is set and are skipped otherwise.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hopperpin import viz
from hopperpin.engine.results import SimResult
from hopperpin.run.scenarios import get_scenario

pytestmark = pytest.mark.browser

pytest.importorskip("meshcat")
Image = pytest.importorskip("PIL.Image")

_WIDTH, _HEIGHT = 800, 600
_TAG = "HOPPERPIN_JS_PROBLEM"
_HOOK = (
    "<script>\n(function () {\n"
    f'  function tag(kind, args) {{ console.log("{_TAG} " + kind + ": "'
    ' + Array.prototype.join.call(args, " ")); }\n'
    "  var error = console.error, warn = console.warn;\n"
    '  console.error = function () { tag("console.error", arguments);'
    " return error.apply(console, arguments); };\n"
    '  console.warn = function () { tag("console.warn", arguments);'
    " return warn.apply(console, arguments); };\n"
    '  window.addEventListener("error", function (ev) { tag("uncaught", [ev.message]); });\n'
    '  window.addEventListener("unhandledrejection",'
    ' function (ev) { tag("unhandled rejection", [ev.reason]); });\n'
    "})();\n</script>"
)
#: The body's colour in the URDF (0.95, 0.55, 0.15), as 8-bit RGB.
_BODY_RGB = np.array([242, 140, 38])


def _in_ci() -> bool:
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


@pytest.fixture(scope="module")
def chromium() -> str:
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    message = (
        "headless Chromium is needed for the browser tests but `chromium` is not on PATH; "
        "install it (Debian/Ubuntu: apt-get install -y chromium)"
    )
    if _in_ci():
        pytest.fail(message)
    pytest.skip(message)


def _with_hook(page: str, seek: float | None = None) -> str:
    """The page with the error hook, and paused at ``seek`` seconds of its animation."""
    assert "<head>" in page
    page = page.replace("<head>", "<head>\n" + _HOOK, 1)
    if seek is not None:
        pause = (
            "<script>window.addEventListener('load', function () {"
            f" viewer.animator.pause(); viewer.animator.seek({seek}); viewer.set_dirty(); }});"
            "</script>\n</body>"
        )
        page = page.replace("</body>", pause, 1)
    return page


def _screenshot(chromium: str, html: Path, png: Path, tmp: Path) -> str:
    """Render ``html`` to ``png``; returns Chromium's log."""
    profile = tmp / f"profile-{png.stem}"
    cmd = [
        chromium,
        "--headless",
        "--no-sandbox",
        "--use-gl=angle",
        "--use-angle=swiftshader",
        "--enable-unsafe-swiftshader",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--no-first-run",
        f"--user-data-dir={profile}",
        "--enable-logging=stderr",
        "--v=0",
        f"--screenshot={png}",
        f"--window-size={_WIDTH},{_HEIGHT}",
        "--virtual-time-budget=5000",
        html.resolve().as_uri(),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert png.is_file(), f"Chromium wrote no screenshot (exit {proc.returncode}):\n{proc.stderr}"
    return proc.stderr


def _problems(log: str) -> list[str]:
    return [line for line in log.splitlines() if _TAG in line or "Uncaught" in line]


def _rgb(png: Path) -> np.ndarray:
    with Image.open(png) as img:
        return np.asarray(img.convert("RGB"), dtype=np.int16)


@pytest.fixture(scope="module")
def drop_result() -> SimResult:
    cfg = get_scenario("drop")
    return replace(cfg, sim=replace(cfg.sim, duration=0.3)).run()


@pytest.fixture(scope="module")
def paper_result() -> SimResult:
    cfg = get_scenario("paper")
    return replace(cfg, sim=replace(cfg.sim, duration=2.3)).run()


def test_error_hook_catches_errors(chromium: str, tmp_path: Path) -> None:
    page = tmp_path / "broken.html"
    page.write_text(
        _with_hook(
            "<html><head></head><body><script>console.error('bad'); throw new Error('boom');"
            "</script></body></html>"
        )
    )
    problems = _problems(_screenshot(chromium, page, tmp_path / "broken.png", tmp_path))
    assert any("console.error: bad" in p for p in problems)
    assert any("boom" in p for p in problems)


def test_exported_replay_draws_the_robot(
    chromium: str, drop_result: SimResult, tmp_path: Path
) -> None:
    exported = viz.export_html(drop_result, tmp_path / "animation.html")
    with_robot = tmp_path / "with_robot.html"
    with_robot.write_text(_with_hook(exported.read_text(encoding="utf-8")))

    vis = viz.offline_visualizer()
    scene = viz.HopperScene(vis, drop_result)
    vis[viz.ROBOT_NODE].delete()
    vis.set_animation(scene.record(30), play=True)
    without_robot = tmp_path / "without_robot.html"
    without_robot.write_text(_with_hook(vis.static_html()))

    log = _screenshot(chromium, with_robot, tmp_path / "with_robot.png", tmp_path)
    assert _problems(log) == []
    log_empty = _screenshot(chromium, without_robot, tmp_path / "without_robot.png", tmp_path)
    assert _problems(log_empty) == []

    robot = _rgb(tmp_path / "with_robot.png")
    empty = _rgb(tmp_path / "without_robot.png")
    assert robot.shape == empty.shape == (_HEIGHT, _WIDTH, 3)
    # The scene itself is drawn (WebGL works): the ground makes the reference non-uniform.
    assert empty.reshape(-1, 3).std(axis=0).max() > 10

    differs = np.abs(robot - empty).max(axis=2) > 40
    share = differs.mean()
    assert share > 0.02, f"only {share:.2%} of the pixels show the robot"
    rows, cols = np.nonzero(differs)
    assert 0.3 * _WIDTH < cols.mean() < 0.7 * _WIDTH
    assert 0.15 * _HEIGHT < rows.mean() < 0.85 * _HEIGHT
    middle = differs[:, int(0.4 * _WIDTH) : int(0.6 * _WIDTH)]
    assert middle.mean() > 0.05

    def orange(img: np.ndarray) -> float:
        return float((np.abs(img - _BODY_RGB).max(axis=2) < 45).mean())

    assert orange(robot) > 0.01
    assert orange(empty) < 1e-4


def test_the_view_fills_every_third_of_the_frame(
    chromium: str, paper_result: SimResult, tmp_path: Path
) -> None:
    """In a stance of the fourth hop (t = 2.1 s), what hopperpin draws over the ground
    (robot, trails, arrows, markers) shows in each third of the frame, across and down,
    and the legend is there; the reference is the same page with those hidden."""
    exported = viz.export_html(paper_result, tmp_path / "animation.html")
    page = tmp_path / "page.html"
    page.write_text(_with_hook(exported.read_text(encoding="utf-8"), seek=2.1))

    vis = viz.offline_visualizer()
    scene = viz.HopperScene(vis, paper_result)
    vis.window.overlay = viz.html.legend_html(scene.legend(), title="hopperpin: paper")
    for part in ("robot", "trails", "forces", "contacts", "zmp"):
        vis[f"{viz.SCENE_ROOT}/{part}"].set_property("visible", False)
    vis.set_animation(scene.record(30), play=True)
    reference = tmp_path / "reference.html"
    reference.write_text(_with_hook(vis.static_html(), seek=2.1))

    assert _problems(_screenshot(chromium, page, tmp_path / "page.png", tmp_path)) == []
    _screenshot(chromium, reference, tmp_path / "reference.png", tmp_path)
    drawn = np.abs(_rgb(tmp_path / "page.png") - _rgb(tmp_path / "reference.png")).max(axis=2) > 40
    rows = np.array_split(drawn, 3, axis=0)
    cols = np.array_split(drawn, 3, axis=1)
    shares = [float(part.mean()) for part in (*rows, *cols)]
    assert min(shares) > 0.004, shares
    assert drawn.mean() > 0.08, drawn.mean()


#: The push arrow's colour (hopperpin.figures.paper.PUSH_COLOR), as 8-bit RGB.
_PUSH_RGB = np.array([0xC5, 0x1B, 0x7D])


def _without_legend(page: str) -> str:
    """The exported page with its legend hidden (its swatches have the view's colours)."""
    tag = f'id="{viz.html.LEGEND_ID}" style="'
    assert tag in page
    return page.replace(tag, tag + "display: none; ", 1)


def test_the_push_arrow_shows_while_the_push_acts(chromium: str, tmp_path: Path) -> None:
    """The push scenario up to its first push (50 N forward for 0.1 s from hop 6's flight):
    the arrow's colour is drawn in the middle of the push and gone 0.1 s after it, and the
    page runs without errors."""
    from hopperpin.figures.paper import PUSH_COLOR, push_intervals

    assert "#" + "".join(f"{c:02x}" for c in _PUSH_RGB) == PUSH_COLOR
    cfg = get_scenario("push").with_overrides({"sim.duration": 2.9, "sim.log_every": 10})
    result = cfg.run()
    ((start, end, _),) = push_intervals(result)
    exported = viz.export_html(result, tmp_path / "animation.html")
    page = _without_legend(exported.read_text(encoding="utf-8"))

    def share(seek: float, name: str) -> float:
        html = tmp_path / f"{name}.html"
        html.write_text(_with_hook(page, seek=seek))
        log = _screenshot(chromium, html, tmp_path / f"{name}.png", tmp_path)
        assert _problems(log) == []
        img = _rgb(tmp_path / f"{name}.png")
        return float((np.abs(img - _PUSH_RGB).max(axis=2) < 40).mean())

    during, after = share(0.5 * (start + end), "during"), share(end + 0.1, "after")
    assert during > 5e-4, during
    assert after < 1e-5, after


def test_the_slope_rises_across_the_view(chromium: str, tmp_path: Path) -> None:
    """On the slope scenario, on the slope: the ground's far edge (the top of what the
    ground draws, against the same scene without it, both on a black background) climbs
    from the left of the view to the right."""
    cfg = get_scenario("slope").with_overrides({"sim.duration": 8.0, "sim.log_every": 50})
    result = cfg.run()
    seek = 7.5
    pages = {}
    for name, hidden in (("page", ()), ("reference", ("ground", "ticks"))):
        vis = viz.offline_visualizer()
        scene = viz.HopperScene(vis, result)
        for side in ("top_color", "bottom_color"):
            vis["/Background"].set_property(side, [0.0, 0.0, 0.0])
        for part in hidden:
            vis[f"{viz.SCENE_ROOT}/{part}"].set_property("visible", False)
        vis.set_animation(scene.record(30), play=True)
        pages[name] = tmp_path / f"{name}.html"
        pages[name].write_text(_with_hook(vis.static_html(), seek=seek))
        log = _screenshot(chromium, pages[name], tmp_path / f"{name}.png", tmp_path)
        assert _problems(log) == []
    drawn = np.abs(_rgb(tmp_path / "page.png") - _rgb(tmp_path / "reference.png")).max(axis=2)
    ground = drawn > 40
    assert (
        ground[:, : _WIDTH // 4].any(axis=0).all() and ground[:, -_WIDTH // 4 :].any(axis=0).all()
    )
    top = np.argmax(ground, axis=0)  # the first ground row from the top, per column
    left, right = np.median(top[: _WIDTH // 4]), np.median(top[-_WIDTH // 4 :])
    # The view spans about 1.3 m of a 4-degree slope at about 500 px per m: the quarters'
    # far edges are some 30 px apart, the right one higher (a flat floor: 0).
    assert left - right > 15, (left, right)
