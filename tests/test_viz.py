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


@pytest.fixture(scope="module")
def paper_result() -> SimResult:
    """The paper's run for 2.3 s: the drop, then four hops forward."""
    cfg = get_scenario("paper")
    return replace(cfg, sim=replace(cfg.sim, duration=2.3)).run()


@pytest.fixture
def scene(drop_result: SimResult, hopper: HopperModel) -> viz.HopperScene:
    return viz.HopperScene(viz.offline_visualizer(), drop_result, hopper)


@pytest.fixture(scope="module")
def paper_scene(paper_result: SimResult) -> viz.HopperScene:
    return viz.HopperScene(viz.offline_visualizer(), paper_result)


def _commands(vis: object) -> list[dict]:
    return [umsgpack.unpackb(c) for c in vis.window.commands()]  # type: ignore[attr-defined]


def _line_points(command: dict) -> np.ndarray:
    """The points of a meshcat Line in a set_object command, shape (n, 3)."""
    packed = command["object"]["geometries"][0]["data"]["attributes"]["position"]["array"]
    return np.frombuffer(packed.data, dtype=np.float32).reshape(-1, 3)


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
        "trails/hip",
        "trails/com",
        "trails/ankle",
        "contacts/heel",
        "contacts/toe",
        "forces/heel/shaft",
        "forces/heel/head",
        "forces/toe/shaft",
        "forces/toe/head",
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
    # The scene root shifts and scales the world uniformly.
    T_root, zoom = poses[viz.SCENE_ROOT]
    np.testing.assert_array_equal(T_root[:3, :3], np.eye(3))
    assert zoom[0] == zoom[1] == zoom[2] > 0


def _matrix(pose: tuple[np.ndarray, tuple[float, float, float] | None]) -> np.ndarray:
    T, scale = pose
    return T if scale is None else T @ np.diag([*scale, 1.0])


def test_force_arrows_and_zmp_marker(
    scene: viz.HopperScene, drop_result: SimResult, hopper: HopperModel
) -> None:
    fz = drop_result.contact_force[:, :, 1]
    k = int(np.argmax(fz.sum(axis=1)))
    poses = scene.poses(k)
    for i, point in enumerate(("heel", "toe")):
        base = f"{viz.SCENE_ROOT}/forces/{point}"
        T, scale = poses[base]
        assert scale == (1.0, 1.0, 1.0)
        f = drop_result.contact_force[k, i]
        direction = T[:3, 1]  # the arrow runs along the node's y axis
        np.testing.assert_allclose(direction[[0, 2]], f / np.hypot(*f), atol=1e-9)
        length = math.hypot(*f) * scene.force_scale
        shaft, shaft_scale = poses[f"{base}/shaft"]
        assert shaft_scale == (1.0, pytest.approx(length), 1.0)
        assert shaft[1, 3] == pytest.approx(0.5 * length)  # the unit shaft is centred
        head, head_scale = poses[f"{base}/head"]
        assert head_scale is None
        assert head[1, 3] == pytest.approx(length + 0.5 * viz.scene.ARROW_HEAD_LENGTH)
        # The arrow starts at the contact point's marker.
        marker, _ = poses[f"{viz.SCENE_ROOT}/contacts/{point}"]
        np.testing.assert_allclose(marker[:3, 3], T[:3, 3])
        np.testing.assert_allclose(marker[[0, 2], 3], drop_result.contact_points[k, i], atol=1e-9)
    T, scale = poses[f"{viz.SCENE_ROOT}/zmp"]
    assert scale == (1.0, 1.0, 1.0)
    assert T[0, 3] == pytest.approx(drop_result.zmp_cop[k])
    # In flight (sample 0: the sole is 2 cm up) the arrows and the marker are hidden.
    poses = scene.poses(0)
    assert max(poses[f"{viz.SCENE_ROOT}/zmp"][1]) < 1e-3
    assert max(poses[f"{viz.SCENE_ROOT}/forces/heel"][1]) < 1e-3


def test_arrow_heads_have_one_size_whatever_the_force(
    paper_scene: viz.HopperScene, paper_result: SimResult
) -> None:
    """Only the shaft stretches: the head's matrix, within its arrow, is the same rigid
    motion along the shaft at every force, and the head is never scaled (no cap)."""
    norms = np.hypot(paper_result.contact_force[..., 0], paper_result.contact_force[..., 1])
    shown = np.flatnonzero(norms[:, 1] >= viz.scene.MIN_FORCE)
    weak, strong = shown[np.argmin(norms[shown, 1])], shown[np.argmax(norms[shown, 1])]
    assert norms[strong, 1] > 20 * norms[weak, 1]
    base = f"{viz.SCENE_ROOT}/forces/toe"
    heads = []
    for k in (weak, strong):
        poses = paper_scene.poses(int(k))
        head = _matrix(poses[base]) @ _matrix(poses[f"{base}/head"])
        # The head's own axes keep unit length: it is moved and turned, never scaled.
        np.testing.assert_allclose(np.linalg.svd(head[:3, :3])[1], 1.0, atol=1e-12)
        heads.append(head)
        shaft = _matrix(poses[base]) @ _matrix(poses[f"{base}/shaft"])
        # The shaft is stretched along the force to |f| times the scale.
        assert np.linalg.norm(shaft[:3, 1]) == pytest.approx(norms[k, 1] * paper_scene.force_scale)
    assert np.linalg.norm(heads[0][:3, 3] - heads[1][:3, 3]) > 0.1  # the heads did move
    # Below MIN_FORCE the whole arrow is hidden, not drawn as a lone head.
    forces = paper_result.contact_force.copy()
    forces[strong, 1] = (0.3, 0.8 * viz.scene.MIN_FORCE)
    weakened = SimResult(
        paper_result.status,
        paper_result.message,
        {**paper_result.arrays, "contact_force": forces},
        paper_result.record,
        paper_result.events,
    )
    poses = viz.HopperScene(viz.offline_visualizer(), weakened).poses(int(strong))
    assert max(poses[base][1]) < 1e-3
    assert poses[f"{viz.SCENE_ROOT}/forces/heel"][1] == (1.0, 1.0, 1.0)


def test_trail_shows_the_past_only(paper_scene: viz.HopperScene, paper_result: SimResult) -> None:
    n = len(paper_result)
    for name in viz.scene.TRAILS:
        channel = getattr(paper_result, name)
        for k in (0, 1, n // 3, n // 2, n - 1):
            samples, xyz = paper_scene.trail(name, k)
            assert samples.max() == k  # up to the robot, not beyond
            assert np.all(np.diff(samples) > 0)
            np.testing.assert_array_equal(xyz[[0, 2]], channel[samples].T)
    # The live view draws what trail() gives.
    vis = paper_scene.viewer
    k = n // 2
    paper_scene.show(k)
    last = [
        c for c in _commands(vis) if c["type"] == "set_object" and c["path"].endswith("/trails/hip")
    ][-1]
    drawn = _line_points(last)
    samples, xyz = paper_scene.trail("hip", k)
    np.testing.assert_allclose(drawn, xyz.T.astype(np.float32))
    assert drawn[:, 0].max() <= paper_result.hip[: k + 1, 0].max() + 1e-6


def test_recorded_trails_draw_up_to_each_frame(paper_result: SimResult) -> None:
    vis = viz.offline_visualizer()
    scene = viz.HopperScene(vis, paper_result)
    anim = scene.record(fps=30)
    frames = scene.sample_indices(30)
    lowered = {a["path"]: a["clip"] for a in anim.lower()}
    objects = {
        c["path"]: c for c in _commands(vis) if c["type"] == "set_object" and "trails" in c["path"]
    }
    for name in viz.scene.TRAILS:
        path = f"/meshcat/{viz.SCENE_ROOT}/trails/{name}"
        points = _line_points(objects[path])
        samples = scene.recorded_trails[name]
        channel = getattr(paper_result, name)
        np.testing.assert_array_equal(points[:, [0, 2]], channel[samples].astype(np.float32))
        (track,) = lowered[f"{path}/<object>"]["tracks"]
        assert track["name"] == "." + viz.scene.TRAIL_COUNT_PROPERTY
        counts = [key["value"] for key in track["keys"]]
        assert [key["time"] for key in track["keys"]] == list(range(len(frames)))
        for f, k in enumerate(frames):
            # Frame f draws the points of the samples up to k, the last of them k itself.
            assert samples[counts[f] - 1] == k
            assert counts[f] == len(samples) or samples[counts[f]] > k
        assert counts == sorted(counts) and counts[-1] == len(points)


def test_trail_colours_are_fig6s(paper_scene: viz.HopperScene, paper_result: SimResult) -> None:
    pytest.importorskip("matplotlib")
    from matplotlib.colors import to_hex

    from hopperpin.plots import fig6

    fig = fig6(paper_result)
    fig6_colors = {line.get_label(): to_hex(line.get_color()) for line in fig.axes[0].get_lines()}
    materials = {
        c["path"].rsplit("/", 1)[1]: c["object"]["materials"][0]["color"]
        for c in _commands(paper_scene.viewer)
        if c["type"] == "set_object" and "/trails/" in c["path"]
    }
    labels = {"hip": "hip", "com": "CoM", "ankle": "ankle"}
    assert set(materials) == set(labels)
    for name, label in labels.items():
        assert f"#{materials[name]:06x}" == fig6_colors[label], name


def test_every_animated_node_is_keyed_in_every_frame(paper_result: SimResult) -> None:
    scene = viz.HopperScene(viz.offline_visualizer(), paper_result)
    anim = scene.record(fps=20)
    n_frames = len(scene.sample_indices(20))
    for path, clip in anim.clips.items():
        for track in clip.tracks.values():
            assert track.frames == list(range(n_frames)), (path.lower(), track.name)
        names = set(clip.tracks)
        if path.lower().endswith("/head"):
            assert "scale" not in names  # a head is never scaled


def _project(points: np.ndarray, aspect: float) -> np.ndarray:
    """Normalised device coordinates (x, y) of scene points seen by the view's camera."""
    s = viz.framing
    e, d = s.CAMERA_ELEVATION, s.CAMERA_DISTANCE
    camera = np.array([0.0, -d * math.cos(e), d * math.sin(e)])  # world frame
    forward = -camera / np.linalg.norm(camera)
    right = np.array([1.0, 0.0, 0.0])
    up = np.cross(right, forward)
    rel = points - camera
    depth = rel @ forward
    half = math.tan(math.radians(s.CAMERA_FOV) / 2)
    return np.stack([(rel @ right) / (depth * half * aspect), (rel @ up) / (depth * half)], axis=1)


def test_the_view_frames_the_robot(paper_scene: viz.HopperScene, paper_result: SimResult) -> None:
    """At every frame the whole robot is in a 4:3 view and the ground line in its bottom
    third; from the first landing's crouch on (0.6 s), the robot's top is in the top third."""
    gmodel = paper_scene.visual_model
    corners = {}
    for obj in gmodel.geometryObjects:
        half = getattr(obj.geometry, "halfSide", None)
        if half is not None:
            signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
            corners[obj.name] = signs * np.asarray(half)
    assert {"body_0", "foot_0"} <= set(corners)
    tops = []
    for k in paper_scene.sample_indices(10):
        poses = paper_scene.poses(int(k))
        root = _matrix(poses[viz.SCENE_ROOT])
        world = [
            (poses[f"{viz.ROBOT_NODE}/visuals/{name}"][0] @ np.c_[c, np.ones(8)].T)[:3].T
            for name, c in corners.items()
        ]
        pts = np.vstack(world)
        ndc = _project((root @ np.c_[pts, np.ones(len(pts))].T)[:3].T, 4 / 3)
        assert np.all(np.abs(ndc) < 1.0), paper_result.t[k]
        ground = root @ np.array([paper_result.hip[k, 0], 0.0, 0.0, 1.0])
        assert _project(ground[None, :3], 4 / 3)[0, 1] < -1 / 3, paper_result.t[k]
        tops.append((paper_result.t[k], ndc[:, 1].max()))
    assert all(top > 1 / 3 for t, top in tops if t >= 0.6), tops


def test_the_hip_sits_ahead_of_the_centre_when_moving(
    paper_scene: viz.HopperScene, paper_result: SimResult
) -> None:
    k0, k = 0, len(paper_result) - 1
    for j, ahead in ((k0, False), (k, True)):
        poses = paper_scene.poses(j)
        root = _matrix(poses[viz.SCENE_ROOT])
        hip = root @ np.array([paper_result.hip[j, 0], 0.0, paper_result.hip[j, 1], 1.0])
        x = _project(hip[None, :3], 4 / 3)[0, 0]
        assert (x > 0.15) if ahead else (abs(x) < 1e-9), (j, x)


def test_legend_in_the_html(paper_result: SimResult, tmp_path: Path) -> None:
    path = viz.export_html(paper_result, tmp_path / "animation.html", fps=10)
    page = path.read_text()
    assert f'<div id="{viz.html.LEGEND_ID}"' in page
    legend = page.split(f'<div id="{viz.html.LEGEND_ID}"', 1)[1].split("<script>", 1)[0]
    entries = viz.scene.legend_entries(paper_result.record.load_model())
    assert len(entries) == 6
    for entry in entries:
        assert entry.label in legend
        assert f'data-color="{entry.color}"' in legend
    # The legend's colours are those drawn.
    from hopperpin.plots import TRAJECTORY_COLORS

    assert [e.color for e in entries[:3]] == [TRAJECTORY_COLORS[n] for n in ("hip", "com", "ankle")]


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


def test_a_scene_extended_with_a_longer_run_shows_its_samples(paper_result: SimResult) -> None:
    """A live view: the scene made on the first samples of a run takes the whole run
    later; the trails and framing are the new samples', and the ground is drawn again
    under the ground covered since (the paper's run goes 1.6 m in 2.3 s)."""
    first = SimResult(
        status=paper_result.status,
        message=paper_result.message,
        arrays={k: v[:20] for k, v in paper_result.arrays.items()},
        record=paper_result.record,
    )
    scene = viz.HopperScene(viz.offline_visualizer(), first)
    drawn = scene._ground
    scene.extend(first)
    assert scene._ground == drawn  # nothing new to cover
    scene.extend(paper_result)
    last = len(paper_result) - 1
    samples, xyz = scene.trail("hip", last)
    assert samples[-1] == last
    assert xyz[0, -1] == paper_result.hip[last, 0]
    assert scene._ground[1] > drawn[1]
    scene.show(last)
    with pytest.raises(ValueError):
        scene.extend(replace(first, arrays={k: v[:0] for k, v in first.arrays.items()}))
