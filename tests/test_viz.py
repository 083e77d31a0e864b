"""The meshcat views: scene content, recorded animation, HTML export, live server."""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

pytest.importorskip("meshcat")

import umsgpack

from hopperpin import HopperModel, MissingOptionalDependency, ParameterError, viz
from hopperpin.results import SimResult
from hopperpin.scenarios import get_scenario


@pytest.fixture(scope="module")
def drop_result(tmp_path_factory: pytest.TempPathFactory) -> SimResult:
    """A short passive drop, saved and loaded back (as the CLI would replay it)."""
    cfg = get_scenario("drop")
    result = replace(cfg, sim=replace(cfg.sim, duration=0.3)).run()
    path = tmp_path_factory.mktemp("viz") / "results.npz"
    result.save(path)
    return SimResult.load(path)


@pytest.fixture
def scene(drop_result: SimResult, hopper: HopperModel) -> viz.HopperScene:
    return viz.HopperScene(viz.offline_visualizer(), drop_result, hopper)


def _commands(vis: object) -> list[dict]:
    return [umsgpack.unpackb(c) for c in vis.window.commands()]  # type: ignore[attr-defined]


def test_scene_draws_robot_ground_markers_and_trails(scene: viz.HopperScene) -> None:
    objects = {c["path"] for c in _commands(scene.viewer) if c["type"] == "set_object"}
    robot = {p for p in objects if p.startswith(f"/meshcat/{viz.ROBOT_NODE}/visuals/")}
    assert {p.rsplit("/", 1)[1] for p in robot} == {
        "foot_0",
        "shank_0",
        "shank_1",
        "thigh_0",
        "thigh_1",
        "body_0",
        "heel_0",
        "toe_0",
    }
    for part in (
        "ground",
        "zmp",
        "trails/com",
        "trails/hip",
        "forces/heel/shaft",
        "forces/toe/shaft",
    ):
        assert f"/meshcat/{viz.SCENE_ROOT}/{part}" in objects
    kinds = {
        c["object"]["object"]["type"]
        for c in _commands(scene.viewer)
        if c["type"] == "set_object" and "trails" in c["path"]
    }
    assert kinds == {"Line"}


def test_robot_poses_are_pinocchio_placements(
    scene: viz.HopperScene, drop_result: SimResult, hopper: HopperModel
) -> None:
    k = len(drop_result) // 2
    poses = scene.poses(k)
    gmodel = pin.buildGeomFromUrdf(hopper.model, str(hopper.urdf_path), pin.GeometryType.VISUAL)
    gdata = pin.GeometryData(gmodel)
    data = hopper.create_data()
    pin.forwardKinematics(hopper.model, data, drop_result.q[k])
    pin.updateGeometryPlacements(hopper.model, data, gmodel, gdata)
    for i, obj in enumerate(gmodel.geometryObjects):
        T, scale = poses[f"{viz.ROBOT_NODE}/visuals/{obj.name}"]
        assert scale is None
        np.testing.assert_allclose(T, gdata.oMg[i].homogeneous, atol=1e-12)
    # The view follows the hip.
    pin.framesForwardKinematics(hopper.model, data, drop_result.q[k])
    T_root, _ = poses[viz.SCENE_ROOT]
    assert T_root[0, 3] == pytest.approx(-data.oMf[hopper.hip_frame].translation[0])


def test_force_arrows_and_zmp_marker(
    scene: viz.HopperScene, drop_result: SimResult, hopper: HopperModel
) -> None:
    fz = drop_result.contact_force[:, :, 1]
    k = int(np.argmax(fz.sum(axis=1)))
    poses = scene.poses(k)
    for i, point in enumerate(("heel", "toe")):
        T, scale = poses[f"{viz.SCENE_ROOT}/forces/{point}"]
        f = drop_result.contact_force[k, i]
        assert scale[1] == pytest.approx(math.hypot(*f) * scene.force_scale)
        direction = T[:3, 1]  # the arrow runs along the node's y axis
        np.testing.assert_allclose(direction[[0, 2]], f / np.hypot(*f), atol=1e-9)
    T, scale = poses[f"{viz.SCENE_ROOT}/zmp"]
    assert scale == (1.0, 1.0, 1.0)
    assert T[0, 3] == pytest.approx(drop_result.zmp_cop[k])
    # In flight (sample 0: the sole is 2 cm up) the arrows and the marker are hidden.
    poses = scene.poses(0)
    assert max(poses[f"{viz.SCENE_ROOT}/zmp"][1]) < 1e-3
    assert max(poses[f"{viz.SCENE_ROOT}/forces/heel"][1]) < 1e-3


def test_sample_indices(scene: viz.HopperScene, drop_result: SimResult) -> None:
    idx = scene.sample_indices(30.0)
    t = drop_result.t
    assert idx[0] == 0 and len(idx) == math.floor(t[-1] * 30 + 1e-9) + 1
    assert np.all(np.diff(idx) > 0)
    np.testing.assert_allclose(t[idx], np.arange(len(idx)) / 30.0, atol=0.5e-3 + 1e-12)
    assert len(scene.sample_indices(30.0, speed=2.0)) == math.floor(t[-1] * 15 + 1e-9) + 1


def test_recorded_animation(scene: viz.HopperScene) -> None:
    anim = scene.record(fps=30)
    scene.viewer.set_animation(anim, play=False)
    cmd = _commands(scene.viewer)[-1]
    assert cmd["type"] == "set_animation"  # last, after the objects it moves
    assert cmd["options"]["play"] is False
    by_path = {a["path"]: a["clip"] for a in cmd["animations"]}
    body = by_path[f"/meshcat/{viz.ROBOT_NODE}/visuals/body_0"]
    assert body["fps"] == 30
    tracks = {tr["name"]: tr["keys"] for tr in body["tracks"]}
    assert set(tracks) == {".position", ".quaternion"}
    n_frames = len(scene.sample_indices(30))
    assert [key["time"] for key in tracks[".position"]] == list(range(n_frames))
    arrow = {tr["name"] for tr in by_path[f"/meshcat/{viz.SCENE_ROOT}/forces/toe"]["tracks"]}
    assert arrow == {".position", ".quaternion", ".scale"}


def test_export_html(drop_result: SimResult, tmp_path: Path) -> None:
    path = viz.export_html(drop_result, tmp_path / "sub" / "animation.html", fps=20)
    text = path.read_text()
    assert text.startswith("<!DOCTYPE html>")
    assert "MeshCat.Viewer" in text and "handle_command_bytearray" in text
    assert "fetch(" not in text.split("var viewer", 1)[1]  # commands replay synchronously
    assert [p.name for p in path.parent.iterdir()] == ["animation.html"]


def test_notebook_view(drop_result: SimResult) -> None:
    view = viz.notebook_view(drop_result, fps=10)
    assert '<iframe srcdoc="' in view.data
    assert "&lt;!DOCTYPE html&gt;" in view.data


def test_missing_meshcat(
    drop_result: SimResult, monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setitem(sys.modules, "meshcat", None)
    with pytest.raises(MissingOptionalDependency, match="meshcat"):
        viz.export_html(drop_result, tmp_path / "a.html")
    assert not list(tmp_path.iterdir())


def test_replay_into_a_viewer(drop_result: SimResult) -> None:
    vis = viz.offline_visualizer()
    viz.replay(drop_result, speed=30.0, viewer=vis, wait_for_browser=False)
    transforms = [c for c in _commands(vis) if c["type"] == "set_transform"]
    body = [c for c in transforms if c["path"].endswith("/visuals/body_0")]
    assert len(body) == 1  # the node keeps its last placement
    with pytest.raises(ParameterError):
        viz.replay(drop_result, speed=0.0, viewer=vis)


def test_replay_keeps_the_viewer_open_until_ctrl_c(
    drop_result: SimResult, monkeypatch: pytest.MonkeyPatch
) -> None:
    naps: list[float] = []

    def nap(seconds: float) -> None:
        naps.append(seconds)
        if seconds == 0.5:  # holding the viewer open
            raise KeyboardInterrupt

    monkeypatch.setattr(viz.server.time, "sleep", nap)
    messages: list[str] = []
    viz.replay(
        drop_result,
        speed=30.0,
        viewer=viz.offline_visualizer(),
        keep_open=True,
        announce=messages.append,
    )
    assert naps[-1] == 0.5
    assert any("Ctrl-C" in m for m in messages)


def _listening_addresses(port: int) -> set[str]:
    """Local addresses with a listening TCP socket on ``port`` (from /proc/net)."""
    found: set[str] = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            rows = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            local, _, state = row.split()[1:4]
            address, hex_port = local.split(":")
            if int(hex_port, 16) == port and state == "0A":  # LISTEN
                found.add(address)
    return found


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc/net")
def test_live_server_listens_on_loopback_only() -> None:
    proc, zmq_url, web_url = viz.start_viewer_server()
    try:
        assert zmq_url.startswith("tcp://127.0.0.1:")
        assert web_url.startswith("http://127.0.0.1:")
        for url in (zmq_url, web_url):
            port = int(url.rsplit(":", 1)[1].split("/")[0])
            addresses = _listening_addresses(port)
            assert addresses, f"nothing listens on port {port}"
            assert addresses == {"0100007F"}, addresses  # 127.0.0.1, and no IPv6 socket
    finally:
        proc.kill()
        proc.wait()
