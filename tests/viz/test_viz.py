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
from hopperpin.engine.results import SimResult
from hopperpin.params import GroundProfile
from hopperpin.run.scenarios import get_scenario
from hopperpin.world.terrain import Terrain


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

    from hopperpin.figures.paper import fig6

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
    from hopperpin.figures.paper import TRAJECTORY_COLORS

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


# --------------------------------------------------------------------------- the world
def _with_profile(result: SimResult, profile: GroundProfile) -> SimResult:
    """The same samples, recorded as run on ``profile`` (the scene draws the record's)."""
    record = replace(result.record, ground=replace(result.record.ground, profile=profile))
    return replace(result, record=record)


def _objects(vis: object, path: str) -> list[dict]:
    """Every set_object command sent for the node ``path`` (below the scene root)."""
    full = f"/meshcat/{viz.SCENE_ROOT}/{path}"
    return [c for c in _commands(vis) if c["type"] == "set_object" and c["path"] == full]


def _buffer(geometry: dict, name: str, dtype: type) -> np.ndarray:
    data = geometry["data"]
    packed = data["index"] if name == "index" else data["attributes"][name]
    return np.frombuffer(packed["array"].data, dtype=dtype).reshape(-1, 3)


def _expected_span(result: SimResult) -> tuple[float, float]:
    """The ground the view covers: the hip's and ankle's x range, whole metres, 3 m more."""
    xs = np.concatenate([result.hip[:, 0], result.ankle[:, 0]])
    return math.floor(xs.min()) - 3.0, math.ceil(xs.max()) + 3.0


def _slope_height(x: np.ndarray, angle: float, start: float) -> np.ndarray:
    return np.maximum(np.asarray(x) - start, 0.0) * math.tan(angle)


def test_a_flat_run_without_pushes_draws_what_it_drew_before(
    scene: viz.HopperScene, drop_result: SimResult, hopper: HopperModel
) -> None:
    """The flat floor stays the slab with its ticks, no push arrow, the same legend and the
    same animated nodes; a profile that is flat (a level slope, steps without steps) is
    drawn as the flat floor, command for command."""
    from hopperpin.viz.ground import GROUND_THICKNESS, GROUND_WIDTH, TICK_SPACING

    vis = scene.viewer
    x_lo, x_hi = _expected_span(drop_result)
    (ground,) = _objects(vis, "ground")
    assert ground["object"]["geometries"][0]["type"] == "BoxGeometry"
    box = ground["object"]["geometries"][0]
    assert (box["width"], box["height"], box["depth"]) == pytest.approx(
        (x_hi - x_lo, GROUND_WIDTH, GROUND_THICKNESS)
    )
    transforms = {c["path"]: c["matrix"] for c in _commands(vis) if c["type"] == "set_transform"}
    T = np.asarray(transforms[f"/meshcat/{viz.SCENE_ROOT}/ground"]).reshape(4, 4).T
    np.testing.assert_allclose(T, _translation_matrix(0.5 * (x_lo + x_hi), 0.0, -0.0101))
    ticks = np.arange(x_lo, x_hi + 1e-9, TICK_SPACING)
    for i, x in enumerate(ticks):
        T = np.asarray(transforms[f"/meshcat/{viz.SCENE_ROOT}/ticks/{i}"]).reshape(4, 4).T
        np.testing.assert_allclose(T, _translation_matrix(x, 0.0, 0.0))
    parts = {
        c["path"].split(f"/{viz.SCENE_ROOT}/", 1)[1]
        for c in _commands(vis)
        if c["type"] == "set_object" and not c["path"].startswith(f"/meshcat/{viz.ROBOT_NODE}/")
    }
    assert parts == {
        "ground",
        *(f"ticks/{i}" for i in range(len(ticks))),
        "zmp",
        *(f"trails/{name}" for name in viz.scene.TRAILS),
        *(f"contacts/{p}" for p in ("heel", "toe")),
        *(f"forces/{p}/{part}" for p in ("heel", "toe") for part in ("shaft", "head")),
    }
    assert [e.label for e in scene.legend()] == [e.label for e in viz.scene.legend_entries(hopper)]
    assert len(scene.legend()) == 6
    animated = {path.lower().split(f"/{viz.SCENE_ROOT}", 1)[1] for path in scene.record(10).clips}
    assert not any("push" in p for p in animated)

    def normalised(result: SimResult) -> list[dict]:
        vis = viz.offline_visualizer()
        s = viz.HopperScene(vis, result, hopper)
        vis.set_animation(s.record(10), play=False)
        return [_without_uuids(umsgpack.unpackb(c)) for c in vis.window.commands()]

    flat = normalised(drop_result)
    for profile in (GroundProfile(kind="slope", angle=0.0), GroundProfile(kind="steps")):
        assert normalised(_with_profile(drop_result, profile)) == flat


def _translation_matrix(x: float, y: float, z: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def _without_uuids(item: object) -> object:
    """A meshcat command with its random ids (and the references to them) left out."""
    if isinstance(item, dict):
        return {
            k: _without_uuids(v)
            for k, v in item.items()
            if not (k == "uuid" or (k in ("geometry", "material") and isinstance(v, str)))
        }
    if isinstance(item, list):
        return [_without_uuids(v) for v in item]
    return item


def _surface_and_solid(vis: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The drawn ground mesh: its vertices, its triangles and its vertex colours."""
    (ground,) = _objects(vis, "ground")
    geometry = ground["object"]["geometries"][0]
    assert geometry["type"] == "BufferGeometry"
    vertices = _buffer(geometry, "position", np.float32).astype(float)
    faces = _buffer(geometry, "index", np.uint32)
    colors = _buffer(geometry, "color", np.float32)
    return vertices, faces, colors


def _check_solid(vertices: np.ndarray, faces: np.ndarray, height, span) -> None:
    """The mesh is the solid below ``height`` over ``span``, across the ground's width,
    closed and wound outwards: its volume by the divergence theorem is the width times
    the area between the surface and the bottom, integrated independently."""
    from hopperpin.viz.ground import GROUND_THICKNESS, GROUND_WIDTH, SURFACE_DROP

    x_lo, x_hi = span
    assert vertices[:, 0].min() == pytest.approx(x_lo) and vertices[:, 0].max() == pytest.approx(
        x_hi
    )
    np.testing.assert_allclose(np.abs(vertices[:, 1]), 0.5 * GROUND_WIDTH, atol=1e-6)
    grid = np.linspace(x_lo, x_hi, 200_001)
    surface = height(grid) - SURFACE_DROP
    bottom = vertices[:, 2].min()
    assert bottom == pytest.approx(surface.min() - GROUND_THICKNESS, abs=1e-6)
    tri = vertices[faces]
    volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0
    area = np.trapezoid(surface - bottom, grid)
    assert volume == pytest.approx(GROUND_WIDTH * area, rel=1e-5)


def test_the_slope_is_drawn_at_tan_angle(drop_result: SimResult) -> None:
    """Every vertex of the drawn ground that is not on its bottom is on the slope's
    surface z = (x - start) tan(angle) (0 before start), to a tenth of a millimetre, and
    the ticks lie on it, turned to it."""
    angle, start = math.radians(4.0), 0.5
    result = _with_profile(drop_result, GroundProfile(kind="slope", angle=angle, start=start))
    vis = viz.offline_visualizer()
    viz.HopperScene(vis, result)
    vertices, faces, _ = _surface_and_solid(vis)
    top = vertices[vertices[:, 2] > vertices[:, 2].min() + 1e-6]
    np.testing.assert_allclose(top[:, 2], _slope_height(top[:, 0], angle, start), atol=2e-4)
    span = _expected_span(result)
    assert {span[0], start, span[1]} <= set(np.round(top[:, 0], 6))  # the ends and the kink
    _check_solid(vertices, faces, lambda x: _slope_height(x, angle, start), span)
    _check_ticks(vis, span, lambda x: _slope_height(x, angle, start), lambda x: angle * (x > start))


def _check_ticks(vis: object, span, height, slope) -> None:
    """Ticks every half metre over the span, each at the surface's height [m], its x axis
    along the surface (slope angle [rad]); kinks are checked for height only."""
    transforms = {c["path"]: c["matrix"] for c in _commands(vis) if c["type"] == "set_transform"}
    xs = np.arange(span[0], span[1] + 1e-9, 0.5)
    for i, x in enumerate(xs):
        T = np.asarray(transforms[f"/meshcat/{viz.SCENE_ROOT}/ticks/{i}"]).reshape(4, 4).T
        assert T[0, 3] == pytest.approx(x) and T[1, 3] == 0.0
        assert T[2, 3] == pytest.approx(float(height(x)), abs=1e-9)
        left, right = slope(x - 1e-6), slope(x + 1e-6)
        if left == right:
            a = float(right)
            np.testing.assert_allclose(T[:3, 0], (math.cos(a), 0.0, math.sin(a)), atol=1e-12)
            np.testing.assert_allclose(T[:3, 1], (0.0, 1.0, 0.0), atol=1e-12)


def test_steps_are_drawn_with_vertical_faces(drop_result: SimResult) -> None:
    """A step up and a step down: the top at each level, both levels at each step's x (its
    vertical face), the face and the sides darker than the top, and the ticks on the
    higher side of a face."""
    steps = ((0.5, 0.04), (2.0, -0.03))
    result = _with_profile(drop_result, GroundProfile(kind="steps", steps=steps))

    def height(x):
        x = np.asarray(x, dtype=float)
        return np.where(x < 0.5, 0.0, np.where(x < 2.0, 0.04, -0.03))

    vis = viz.offline_visualizer()
    viz.HopperScene(vis, result)
    vertices, faces, colors = _surface_and_solid(vis)
    bottom = vertices[:, 2].min()
    top = vertices[vertices[:, 2] > bottom + 1e-6]
    for x, z in top[:, [0, 2]]:
        if x in (0.5, 2.0):
            assert min(abs(z - 0.0), abs(z - 0.04), abs(z + 0.03)) < 2e-4
        else:
            assert z == pytest.approx(float(height(x)), abs=2e-4)
    for x, (before, after) in ((0.5, (0.0, 0.04)), (2.0, (0.04, -0.03))):
        at = top[np.isclose(top[:, 0], x), 2]
        assert np.isclose(at, before, atol=2e-4).any() and np.isclose(at, after, atol=2e-4).any()
    span = _expected_span(result)
    _check_solid(vertices, faces, height, span)
    # The walkable top in the ground's colour, the faces and sides darker.
    lit = colors.sum(axis=1)
    tri = vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normal /= np.linalg.norm(normal, axis=1)[:, None]
    upward = normal[:, 2] > 0.5
    assert np.all(lit[faces[upward]] > lit[faces[~upward]].max())

    def upper(x):  # a tick on a face lies on its top
        return np.maximum(height(x), height(np.asarray(x) - 1e-9))

    _check_ticks(vis, span, upper, lambda x: 0.0)


def test_rough_ground_is_drawn_at_its_knots(drop_result: SimResult) -> None:
    """Rough ground (knots every 5 cm): the drawn surface has a vertex at every knot in the
    span, at the knot's height, uniform in [-amplitude, amplitude] (seeded), 0 at both ends,
    and is piecewise linear between them."""
    amplitude, wavelength, length, start, seed = 0.03, 0.05, 50.0, -1.0, 7
    profile = GroundProfile(
        kind="rough",
        amplitude=amplitude,
        wavelength=wavelength,
        length=length,
        start=start,
        seed=seed,
    )
    n = round(length / wavelength)
    knots_x = start + wavelength * np.arange(n + 1)
    knots_z = np.random.default_rng(seed).uniform(-amplitude, amplitude, n + 1)
    knots_z[[0, -1]] = 0.0

    def height(x):
        return np.interp(x, knots_x, knots_z)

    result = _with_profile(drop_result, profile)
    vis = viz.offline_visualizer()
    viz.HopperScene(vis, result)
    vertices, faces, _ = _surface_and_solid(vis)
    span = _expected_span(result)
    front_top = vertices[(vertices[:, 1] < 0) & (vertices[:, 2] > vertices[:, 2].min() + 1e-6)]
    inside = knots_x[(knots_x >= span[0]) & (knots_x <= span[1])]
    drawn_x = front_top[:, 0]
    for x in np.r_[span[0], inside, span[1]]:  # a vertex at every knot (between: on the line)
        assert np.min(np.abs(drawn_x - x)) < 1e-5, x
    np.testing.assert_allclose(front_top[:, 2], height(front_top[:, 0]), atol=2e-4)
    assert np.all(np.abs(knots_z) <= amplitude)
    _check_solid(vertices, faces, height, span)


def test_the_ground_grows_with_a_run_that_goes_further(paper_result: SimResult) -> None:
    """A live view of a run on a slope: extended with the longer run, the ground is drawn
    again over the new span, still on the slope; another run's ground replaces it."""
    angle, start = math.radians(4.0), 0.5
    sloped = _with_profile(paper_result, GroundProfile(kind="slope", angle=angle, start=start))
    first = replace(sloped, arrays={k: v[:20] for k, v in sloped.arrays.items()})
    vis = viz.offline_visualizer()
    scene = viz.HopperScene(vis, first)
    scene.extend(sloped)
    vertices, _, _ = _surface_and_solid(vis)
    span = _expected_span(sloped)
    assert span[1] > _expected_span(first)[1]
    assert vertices[:, 0].max() == pytest.approx(span[1])
    top = vertices[vertices[:, 2] > vertices[:, 2].min() + 1e-6]
    np.testing.assert_allclose(top[:, 2], _slope_height(top[:, 0], angle, start), atol=2e-4)
    scene.extend(paper_result)  # the flat floor again
    ground = _objects(vis, "ground")[-1]
    assert ground["object"]["geometries"][0]["type"] == "BoxGeometry"


@pytest.fixture(scope="module")
def push_result() -> SimResult:
    """The paper's run for 1.2 s, pushed twice: down and forward, then back and up."""
    pushes = [
        {"force": [30.0, -40.0], "start": 0.7, "duration": 0.05},
        {"force": [-60.0, 25.0], "start": 0.95, "duration": 0.1},
    ]
    cfg = get_scenario("paper").with_overrides({"sim.duration": 1.2, "pushes": pushes})
    return cfg.run()


def _body_centre(hopper: HopperModel, q: np.ndarray) -> np.ndarray:
    """The body's centre of mass (x, z) [m] from the planar chain: the hip, plus the body's
    centre in its frame turned by the body's pitch beta + theta1 + theta2 + theta3."""
    data = hopper.create_data()
    pin.forwardKinematics(hopper.model, data, q)
    pin.updateFramePlacements(hopper.model, data)
    hip = data.oMf[hopper.hip_frame].translation[[0, 2]]
    _, (cx, cz) = hopper.link_centres()[3]
    pitch = float(q[2] + q[3] + q[4] + q[5])
    # A rotation about world y by pitch takes the link's (x, z) to (x c + z s, -x s + z c).
    c, s = math.cos(pitch), math.sin(pitch)
    return hip + np.array([cx * c + cz * s, -cx * s + cz * c])


def test_the_push_arrow_is_on_the_body_while_a_push_acts(
    push_result: SimResult, hopper: HopperModel
) -> None:
    """At every sample the arrow is shown exactly where push_force is non-zero, from the
    body's centre of mass (in front of the body), along the force, its shaft force_scale
    long per newton; the legend lists it."""
    scene = viz.HopperScene(viz.offline_visualizer(), push_result, hopper)
    base = viz.scene.PUSH_NODE
    f = push_result.push_force
    acting = np.any(f != 0.0, axis=1)
    assert 0 < acting.sum() < len(push_result)
    body = next(g for g in scene.visual_model.geometryObjects if g.name == "body_0")
    front = -float(body.geometry.halfSide[1])
    for k in range(len(push_result)):
        poses = scene.poses(k)
        T, scale = poses[base]
        if not acting[k]:
            assert max(scale) < 1e-3, push_result.t[k]
            continue
        assert scale == (1.0, 1.0, 1.0)
        np.testing.assert_allclose(T[[0, 2], 3], _body_centre(hopper, push_result.q[k]), atol=1e-9)
        assert T[1, 3] < front  # drawn in front of the body
        norm = math.hypot(*f[k])
        np.testing.assert_allclose(T[[0, 2], 1], f[k] / norm, atol=1e-9)
        assert T[1, 1] == pytest.approx(0.0, abs=1e-12)
        _, (_, length, _) = poses[f"{base}/shaft"]
        assert length == pytest.approx(norm * scene.force_scale)
    legend = {e.label: e for e in scene.legend()}
    (label,) = [name for name in legend if name.startswith("push")]
    assert legend[label].color == viz.scene.PUSH_COLOR and legend[label].symbol == "arrow"
    assert viz.scene.has_pushes(push_result)


def test_the_recorded_push_arrow_shows_in_the_frames_of_the_push(push_result: SimResult) -> None:
    scene = viz.HopperScene(viz.offline_visualizer(), push_result)
    anim = scene.record(fps=100)
    frames = scene.sample_indices(100)
    clips = {path.lower(): clip for path, clip in anim.clips.items()}
    clip = clips[f"/meshcat/{viz.scene.PUSH_NODE}"]
    (scales,) = [track.values for track in clip.tracks.values() if track.name == "scale"]
    shown = np.array([min(s) == 1.0 for s in scales])
    acting = np.any(push_result.push_force[frames] != 0.0, axis=1)
    np.testing.assert_array_equal(shown, acting)
    assert acting.any() and not acting.all()


def _shifted_ground_run(height: float) -> SimResult:
    """The paper's 2.3 s on ground raised everywhere by ``height`` (a step far behind the
    start), dropped from as high above it; measured from its footholds, the controller
    hops as on the floor, raised (docs/terrain.md). The fall check's hip height is world
    z, so it is lowered with the ground."""
    base = get_scenario("paper")
    q = list(base.initial.q)
    q[1] += height
    return base.with_overrides(
        {
            "sim.duration": 2.3,
            "ground.profile.kind": "steps",
            "ground.profile.steps": [[-5.0, height]],
            "initial.q": q,
            "controller.heights_from_foothold": True,
            "sim.fall_hip_height": min(0.25, 0.25 + height),
        }
    ).run()


def _check_framing(scene: viz.HopperScene, result: SimResult, recent: float = 0.5) -> None:
    """At every frame, in a 4:3 view: the whole robot; the ground under the hip and under
    the ankle, in the bottom third; the hip's, CoM's and ankle's path over the last
    ``recent`` seconds between the top and bottom edges (across, the view follows the
    hip as on the floor: at 1 m/s half a second of path is wider than the view)."""
    terrain = Terrain(result.record.ground.profile)
    gmodel = scene.visual_model
    corners = {}
    for obj in gmodel.geometryObjects:
        half = getattr(obj.geometry, "halfSide", None)
        if half is not None:
            signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
            corners[obj.name] = signs * np.asarray(half)
    t = result.t
    for k in scene.sample_indices(10):
        poses = scene.poses(int(k))
        root = _matrix(poses[viz.SCENE_ROOT])

        def ndc(points: np.ndarray, root: np.ndarray = root) -> np.ndarray:
            return _project((root @ np.c_[points, np.ones(len(points))].T)[:3].T, 4 / 3)

        world = [
            (poses[f"{viz.ROBOT_NODE}/visuals/{name}"][0] @ np.c_[c, np.ones(8)].T)[:3].T
            for name, c in corners.items()
        ]
        assert np.all(np.abs(ndc(np.vstack(world))) < 1.0), t[k]
        for x in (result.hip[k, 0], result.ankle[k, 0]):
            y = ndc(np.array([[x, 0.0, terrain.height(x)]]))[0, 1]
            assert -1.0 < y < -1 / 3, (t[k], x, y)
        past = (t >= t[k] - recent) & (t <= t[k])
        for name in viz.scene.TRAILS:
            xz = getattr(result, name)[past]
            path = ndc(np.c_[xz[:, 0], np.zeros(len(xz)), xz[:, 1]])
            assert np.all(np.abs(path[:, 1]) < 1.0), (t[k], name)


@pytest.mark.parametrize("height", [-0.5, 0.5])
def test_the_view_follows_ground_raised_or_lowered(height: float) -> None:
    """Ground half a metre below or above the floor: the robot, its ground and its recent
    path are framed as on the floor (the floor's framing kept z = 0 in view and would cut
    the lowered ground off, and leave the raised one high in the frame)."""
    result = _shifted_ground_run(height)
    assert result.status == "completed" and len(result.hops) >= 3
    _check_framing(viz.HopperScene(viz.offline_visualizer(), result), result)


@pytest.mark.parametrize(
    ("scenario", "duration"), [("slope", 9.0), ("step_up", 4.0), ("step_down", 4.0)]
)
def test_the_view_frames_the_shipped_terrain_scenarios(scenario: str, duration: float) -> None:
    """The shipped slope (4 degrees, 0.5 m/s: climbs 0.25 m in 9 s) and steps (+-4 cm at
    2.5 m): robot, ground and recent path in the frame throughout."""
    cfg = get_scenario(scenario).with_overrides({"sim.duration": duration, "sim.log_every": 50})
    result = cfg.run()
    assert result.status == "completed"
    _check_framing(viz.HopperScene(viz.offline_visualizer(), result), result)
    if scenario == "slope":
        assert terrain_rise(result) > 0.2


def terrain_rise(result: SimResult) -> float:
    """How far the ground under the hip rose over the run [m]."""
    terrain = Terrain(result.record.ground.profile)
    return terrain.height(result.hip[-1, 0]) - terrain.height(result.hip[0, 0])


def _page_commands(page: str) -> list[dict]:
    """The meshcat commands an exported page replays, decoded."""
    import base64
    import re

    return [
        umsgpack.unpackb(base64.b64decode(b64))
        for b64 in re.findall(r'handle_command_bytearray\(_b64\("([^"]+)"\)\)', page)
    ]


def test_html_export_of_the_shipped_slope_scenario(tmp_path: Path) -> None:
    """The slope scenario's replay draws the slope (tan(4 deg) from x = 1 m) under the run."""
    cfg = get_scenario("slope").with_overrides({"sim.duration": 3.0, "sim.log_every": 20})
    result = cfg.run()
    profile = result.record.ground.profile
    path = viz.export_html(result, tmp_path / "animation.html", fps=10)
    commands = _page_commands(path.read_text(encoding="utf-8"))
    (ground,) = [
        c
        for c in commands
        if c["type"] == "set_object" and c["path"] == f"/meshcat/{viz.SCENE_ROOT}/ground"
    ]
    vertices = _buffer(ground["object"]["geometries"][0], "position", np.float32).astype(float)
    top = vertices[vertices[:, 2] > vertices[:, 2].min() + 1e-6]
    expected = _slope_height(top[:, 0], profile.angle, profile.start)
    np.testing.assert_allclose(top[:, 2], expected, atol=2e-4)
    assert top[:, 2].max() == pytest.approx(
        (_expected_span(result)[1] - 1.0) * math.tan(math.radians(4.0)), abs=2e-4
    )
    assert commands[-1]["type"] == "set_animation"


def test_html_export_of_the_shipped_push_scenario(tmp_path: Path) -> None:
    """The push scenario's first push (50 N forward, 0.1 s, as hop 6's flight begins): the
    replay's push arrow is shown in the frames of the push and hidden in the others, and
    its legend lists it."""
    cfg = get_scenario("push").with_overrides({"sim.duration": 2.8, "sim.log_every": 10})
    result = cfg.run()
    acting = np.any(result.push_force != 0.0, axis=1)
    assert acting.any()
    fx, fz = result.push_force[acting].T  # (a step split by an event logs a share of it)
    assert np.all((fx > 0.0) & (fx <= 50.0)) and np.all(fz == 0.0) and fx.max() == 50.0
    fps = 30
    path = viz.export_html(result, tmp_path / "animation.html", fps=fps)
    page = path.read_text(encoding="utf-8")
    legend = page.split(f'<div id="{viz.html.LEGEND_ID}"', 1)[1].split("<script>", 1)[0]
    assert "push on the body" in legend and viz.scene.PUSH_COLOR in legend
    commands = _page_commands(page)
    objects = {c["path"] for c in commands if c["type"] == "set_object"}
    node = f"/meshcat/{viz.scene.PUSH_NODE}"
    assert {f"{node}/shaft", f"{node}/head"} <= objects
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    (clip,) = [a["clip"] for a in animation["animations"] if a["path"] == node]
    (scale,) = [tr for tr in clip["tracks"] if tr["name"] == ".scale"]
    shown = np.array([min(key["value"]) == 1.0 for key in scale["keys"]])
    frames = viz.HopperScene(viz.offline_visualizer(), result).sample_indices(fps)
    np.testing.assert_array_equal(shown, acting[frames])
    assert 1 <= shown.sum() <= math.ceil(0.1 * fps) + 1


def test_results_that_log_no_push_force_draw_no_push(push_result: SimResult) -> None:
    """An environment's episode logs no push_force: nothing to show, even if its record
    names pushes."""
    unlogged = replace(
        push_result, arrays={k: v for k, v in push_result.arrays.items() if k != "push_force"}
    )
    assert unlogged.record.pushes and not viz.scene.has_pushes(unlogged)
    scene = viz.HopperScene(viz.offline_visualizer(), unlogged)
    assert viz.scene.PUSH_NODE not in scene.poses(len(unlogged) // 2)
    assert not any(e.label.startswith("push") for e in scene.legend())
