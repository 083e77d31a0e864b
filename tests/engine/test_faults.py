"""Things going wrong: bad robot models, runs that fall or diverge, failed writes, bad results."""

from __future__ import annotations

import dataclasses
import os
import re
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from hopperpin import (
    ConfigError,
    FrameNotFound,
    ModelError,
    ResultsFormatError,
    StiffnessWarning,
    load_model,
)
from hopperpin.control.base import Phase
from hopperpin.control.passive import JointHold
from hopperpin.engine.results import FORMAT_VERSION, SimResult
from hopperpin.engine.sim import simulate
from hopperpin.files import atomic_write
from hopperpin.robot.model import HopperModel, default_urdf_path
from hopperpin.run.config import load_config
from hopperpin.run.fields import InitialState
from hopperpin.run.scenarios import get_scenario

URDF = default_urdf_path().read_text(encoding="utf-8")


# --------------------------------------------------------------------------- bad models
def _rename_link(text: str, old: str, new: str) -> str:
    out = text.replace(f'<link name="{old}"', f'<link name="{new}"')
    out = out.replace(f'link="{old}"/>', f'link="{new}"/>')
    assert out != text
    return out


def _sub(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new)


def _planar_base(text: str) -> str:
    """The three base joints and their two massless links replaced by one planar joint."""
    out, n = re.subn(
        r'<link name="base_x_link"/>\s*<link name="base_z_link"/>.*?'
        r'<joint name="base_pitch".*?</joint>',
        '<joint name="base" type="planar">\n    <parent link="world"/>\n'
        '    <child link="foot"/>\n    <axis xyz="0 1 0"/>\n  </joint>',
        text,
        flags=re.S,
    )
    assert n == 1
    return out


#: name -> (URDF text, expected error type, words the message must contain).
BAD_MODELS: dict[str, tuple[str, type[ModelError], tuple[str, ...]]] = {
    "truncated XML": (URDF[: len(URDF) // 2], ModelError, ("malformed XML", "line")),
    "not XML": ("this is not <xml", ModelError, ("malformed XML", "line")),
    "empty file": ("", ModelError, ("malformed XML", "line")),
    "no heel": (_rename_link(URDF, "heel", "heel_pad"), FrameNotFound, ("'heel'", "heel_pad")),
    "no toe": (_rename_link(URDF, "toe", "toe_tip"), FrameNotFound, ("'toe'",)),
    "no body": (_rename_link(URDF, "body", "trunk"), FrameNotFound, ("'body'",)),
    "no hip": (
        _sub(URDF, '<joint name="hip"', '<joint name="hip_joint"'),
        ModelError,
        ("not the planar hopper", "'hip_joint'"),
    ),
    "base_x revolute": (
        _sub(
            URDF, '<joint name="base_x" type="prismatic">', '<joint name="base_x" type="revolute">'
        ),
        ModelError,
        ("not the planar hopper", "JointModelRX"),
    ),
    "planar base joint": (_planar_base(URDF), ModelError, ("not the planar hopper", "'base'")),
    "massless shank": (
        _sub(
            URDF,
            '<mass value="0.3"/>\n      <inertia ixx="2.28e-3"',
            '<mass value="0.0"/>\n      <inertia ixx="2.28e-3"',
        ),
        ModelError,
        ("'ankle'", "mass 0.0"),
    ),
}


@pytest.fixture(params=sorted(BAD_MODELS))
def bad_model(request, tmp_path: Path) -> tuple[Path, type[ModelError], tuple[str, ...]]:
    """A broken URDF in tmp_path, the error it must raise and words of its message."""
    text, error, words = BAD_MODELS[request.param]
    path = tmp_path / "bad.urdf"
    path.write_text(text, encoding="utf-8")
    return path, error, words


def test_bad_model_raises_the_documented_error(bad_model) -> None:
    path, error, words = bad_model
    with pytest.raises(error) as info:
        load_model(path)
    assert type(info.value) is error
    for word in words:
        assert word in str(info.value)
    if error is FrameNotFound:
        assert info.value.frame == words[0].strip("'")
        assert isinstance(info.value, KeyError)
    else:
        assert str(path) in str(info.value)


def test_bad_model_in_a_config_is_a_config_error(bad_model) -> None:
    path, error, words = bad_model
    cfg = path.parent / "run.toml"
    cfg.write_text(f'[model]\npath = "{path.name}"\n', encoding="utf-8")
    with pytest.raises(ConfigError) as info:
        load_config(cfg)
    err = info.value
    assert err.field == "model.path"
    assert err.path == str(cfg)
    assert str(err).startswith(f"{cfg}: model.path = ")
    assert type(err.__cause__) is error
    for word in words:
        assert word in str(err)


def test_missing_model_file(tmp_path: Path) -> None:
    with pytest.raises(ModelError, match="URDF file not found"):
        load_model(tmp_path / "absent.urdf")
    with pytest.raises(ModelError, match="URDF file not found"):
        load_model(tmp_path)  # a directory
    cfg = tmp_path / "run.toml"
    cfg.write_text('[model]\npath = "absent.urdf"\n', encoding="utf-8")
    with pytest.raises(ConfigError, match="URDF file not found") as info:
        load_config(cfg)
    assert info.value.field == "model.path"
    assert info.value.value == str(tmp_path / "absent.urdf")


def test_renamed_shank_is_refused_at_load(tmp_path: Path) -> None:
    path = tmp_path / "bad.urdf"
    path.write_text(_rename_link(URDF, "shank", "lower_leg"), encoding="utf-8")
    with pytest.raises(FrameNotFound, match="shank"):
        load_model(path)


# --------------------------------------------------------------------------- faults in a run
def _assert_round_trip(result: SimResult, path: Path) -> None:
    result.save(path)
    back = SimResult.load(path)
    assert back.status == result.status
    assert back.message == result.message
    assert back.arrays.keys() == result.arrays.keys()
    for name, arr in result.arrays.items():
        np.testing.assert_array_equal(back.arrays[name], arr, err_msg=name)
        assert back.arrays[name].dtype == arr.dtype
    np.testing.assert_array_equal(back.events, result.events)


def _assert_fell(result: SimResult, duration: float) -> None:
    assert result.status == "fell"
    assert not result.success
    t_end = result.t[-1]
    assert 0.0 < t_end < duration
    found = re.search(r"fell at t = ([0-9.]+) s", result.message)
    assert found, result.message
    assert float(found.group(1)) == pytest.approx(t_end, abs=1e-4)
    n = len(result)
    assert all(arr.shape[0] == n for arr in result.arrays.values())
    np.testing.assert_array_less(0.0, np.diff(result.t))


def test_limp_robot_falls_and_keeps_its_results(hopper: HopperModel, tmp_path: Path) -> None:
    cfg = get_scenario("drop").with_changes(controller_kind="zero")
    result = cfg.run(hopper)
    _assert_fell(result, cfg.sim.duration)
    assert "hip height" in result.message
    assert result.hip[-1, 1] < cfg.sim.fall_hip_height <= result.hip[-2, 1]
    assert len(result.events) > 0  # it had touched down before collapsing
    _assert_round_trip(result, tmp_path / "fell.npz")


def test_pushed_robot_falls(hopper: HopperModel, tmp_path: Path) -> None:
    base = get_scenario("in_place")
    cfg = base.with_changes(
        initial=InitialState(q=base.initial.q, v=(0.0, 0.0, 0.0, 0.0, 0.0, 20.0)),
        sim=dataclasses.replace(base.sim, duration=2.0),
    )
    result = cfg.run(hopper)
    _assert_fell(result, 2.0)
    pitch = result.q[:, 2:].sum(axis=1)
    assert abs(pitch[-1]) > cfg.sim.fall_body_tilt >= abs(pitch[-2])
    _assert_round_trip(result, tmp_path / "pushed.npz")


class _NaNAfter:
    """Holds the joints, then returns NaN torques from time ``t_bad`` on."""

    def __init__(self, t_bad: float, bad: float = np.nan) -> None:
        self.inner = JointHold(kp=1000.0, kd=10.0)
        self.t_bad = t_bad
        self.bad = bad
        self.phase = Phase.FLIGHT
        self.spring_force = np.zeros(2)
        self.spring_stiffness = 0.0

    def reset(self, t: float, q: np.ndarray, v: np.ndarray) -> None:
        self.inner.reset(t, q, v)

    def compute(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        if t >= self.t_bad:
            return np.full(3, self.bad)
        return self.inner.compute(t, q, v)


#: Channels that are NaN by definition (the ZMP in flight).
_NAN_BY_DESIGN = ("zmp_cop", "zmp_point_mass")


def _assert_all_finite(result: SimResult) -> None:
    for name, arr in result.arrays.items():
        if name not in _NAN_BY_DESIGN and arr.dtype.kind == "f":
            assert np.all(np.isfinite(arr)), name
    assert np.all(np.isfinite(result.events["t"]))


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_torques_diverge_keeping_finite_samples(
    hopper: HopperModel, tmp_path: Path, bad: float
) -> None:
    cfg = get_scenario("drop")
    sim = dataclasses.replace(cfg.sim, duration=0.5)
    result = simulate(
        hopper,
        _NaNAfter(0.1, bad),
        np.array(cfg.initial.q),
        np.array(cfg.initial.v),
        ground=cfg.ground,
        sim=sim,
    )
    assert result.status == "diverged"
    assert not result.success
    assert "non-finite" in result.message
    assert 0.09 < result.t[-1] <= 0.1 + sim.dt
    _assert_all_finite(result)
    _assert_round_trip(result, tmp_path / "diverged.npz")
    _assert_all_finite(SimResult.load(tmp_path / "diverged.npz"))


def test_too_large_a_step_warns_then_diverges(hopper: HopperModel, tmp_path: Path) -> None:
    path = tmp_path / "stiff.toml"
    path.write_text(
        'scenario = "drop"\n[ground]\nnormal_stiffness = 1e7\n'
        "[sim]\ndt = 1e-3\ncontrol_period = 1e-3\nduration = 1.0\nlog_every = 1\n",
        encoding="utf-8",
    )
    with pytest.warns(StiffnessWarning, match="K_n"):
        cfg = load_config(path)
    result = cfg.run(hopper)
    assert result.status == "diverged"
    assert result.t[-1] < 1.0
    _assert_all_finite(result)
    _assert_round_trip(result, tmp_path / "stiff.npz")


# --------------------------------------------------------------------------- atomic saving
@pytest.fixture(scope="module")
def small_result(hopper: HopperModel) -> SimResult:
    """A short real run."""
    cfg = get_scenario("drop")
    return cfg.with_changes(sim=dataclasses.replace(cfg.sim, duration=0.02)).run(hopper)


def _failing_savez(exc: BaseException) -> Callable[..., None]:
    def savez(handle, **arrays) -> None:
        handle.write(b"PK\x03\x04 half of a zip file")
        raise exc

    return savez


@pytest.mark.parametrize("exc", [OSError(28, "No space left on device"), KeyboardInterrupt()])
def test_failed_save_leaves_no_file(
    small_result: SimResult, tmp_path: Path, monkeypatch, exc: BaseException
) -> None:
    for writer in ("savez", "savez_compressed"):
        monkeypatch.setattr(np, writer, _failing_savez(exc))
    target = tmp_path / "out" / "run.npz"
    with pytest.raises(type(exc)):
        small_result.save(target)
    assert list((tmp_path / "out").iterdir()) == []


def test_save_failing_before_the_rename_leaves_no_file(
    small_result: SimResult, tmp_path: Path, monkeypatch
) -> None:
    def fsync(fd: int) -> None:
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(os, "fsync", fsync)
    with pytest.raises(OSError, match="Input/output"):
        small_result.save(tmp_path / "run.npz")
    assert list(tmp_path.iterdir()) == []


def test_failed_save_keeps_the_previous_file(
    small_result: SimResult, tmp_path: Path, monkeypatch
) -> None:
    target = tmp_path / "run.npz"
    small_result.save(target)
    before = target.read_bytes()
    for writer in ("savez", "savez_compressed"):
        monkeypatch.setattr(np, writer, _failing_savez(OSError("disk full")))
    with pytest.raises(OSError, match="disk full"):
        small_result.save(target)
    assert target.read_bytes() == before
    assert os.listdir(tmp_path) == ["run.npz"]
    assert len(SimResult.load(target)) == len(small_result)


def test_failed_csv_export_leaves_no_file(
    small_result: SimResult, tmp_path: Path, monkeypatch
) -> None:
    def boom(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(np, "column_stack", boom)
    with pytest.raises(RuntimeError):
        small_result.to_csv(tmp_path / "run.csv")
    assert list(tmp_path.iterdir()) == []


def test_atomic_write_cleans_up_on_error(tmp_path: Path) -> None:
    target = tmp_path / "file.bin"
    with pytest.raises(ValueError), atomic_write(target) as handle:
        handle.write(b"partial")
        raise ValueError("mid-write")
    assert list(tmp_path.iterdir()) == []
    with atomic_write(target) as handle:
        handle.write(b"whole")
    assert target.read_bytes() == b"whole"
    assert list(tmp_path.iterdir()) == [target]


# --------------------------------------------------------------------------- bad results files
def _contents(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}


def test_corrupted_results_file(small_result: SimResult, tmp_path: Path) -> None:
    good = small_result.save(tmp_path / "good.npz")
    raw = good.read_bytes()
    cases = {
        "garbage.npz": b"\x00\x01 not a results file",
        "empty.npz": b"",
        "truncated.npz": raw[: len(raw) // 2],
        "flipped.npz": raw[:200] + bytes(b ^ 0xFF for b in raw[200:400]) + raw[400:],
    }
    for name, data in cases.items():
        path = tmp_path / name
        path.write_bytes(data)
        with pytest.raises(ResultsFormatError) as info:
            SimResult.load(path)
        assert str(info.value).startswith(f"{path}: "), name
    with pytest.raises(ResultsFormatError, match="no such results file"):
        SimResult.load(tmp_path / "absent.npz")


def test_results_of_another_format_version(small_result: SimResult, tmp_path: Path) -> None:
    contents = _contents(small_result.save(tmp_path / "good.npz"))
    contents["format_version"] = np.array(FORMAT_VERSION + 1)
    np.savez(tmp_path / "future.npz", **contents)
    with pytest.raises(
        ResultsFormatError, match=f"version {FORMAT_VERSION + 1}.*reads version {FORMAT_VERSION}"
    ):
        SimResult.load(tmp_path / "future.npz")
    del contents["format_version"]
    np.savez(tmp_path / "unversioned.npz", **contents)
    with pytest.raises(ResultsFormatError, match="format_version"):
        SimResult.load(tmp_path / "unversioned.npz")


class _Payload:
    """Unpickling this creates a folder: proof that pickled data was executed."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.mkdir, (str(self.marker),))


@pytest.mark.parametrize("channel", ["q", "meta", "extra"])
def test_pickled_object_array_is_refused_unexecuted(
    small_result: SimResult, tmp_path: Path, channel: str
) -> None:
    contents = _contents(small_result.save(tmp_path / "good.npz"))
    marker = tmp_path / "pickle_was_run"
    contents[channel] = np.array([_Payload(marker)], dtype=object)
    path = tmp_path / "pickled.npz"
    np.savez(path, **contents)
    with zipfile.ZipFile(path) as zf:  # the file really holds a pickle
        assert f"{channel}.npy" in zf.namelist()
    with pytest.raises(ResultsFormatError, match="object array") as info:
        SimResult.load(path)
    assert str(path) in str(info.value)
    assert not marker.exists()


def test_results_with_a_missing_or_misshapen_channel(
    small_result: SimResult, tmp_path: Path
) -> None:
    contents = _contents(small_result.save(tmp_path / "good.npz"))
    missing = {k: v for k, v in contents.items() if k != "tau"}
    np.savez(tmp_path / "missing.npz", **missing)
    with pytest.raises(ResultsFormatError, match="channel 'tau' is missing"):
        SimResult.load(tmp_path / "missing.npz")
    contents["q"] = contents["q"][:, :5]
    np.savez(tmp_path / "shape.npz", **contents)
    with pytest.raises(ResultsFormatError, match="channel 'q' has shape"):
        SimResult.load(tmp_path / "shape.npz")
