"""Results files: exact round trip, refusal of bad files, CSV export, atomic writes."""

from __future__ import annotations

import csv
import dataclasses
import io
import json
import math
import os
import zipfile
from pathlib import Path

import numpy as np
import pytest

from hopperpin import HopperModel, ResultsFormatError
from hopperpin.control.passive import JointHold
from hopperpin.engine.results import CHANNELS, EVENT_DTYPE, FORMAT_VERSION, SimResult
from hopperpin.engine.sim import simulate
from hopperpin.files import atomic_write
from hopperpin.params import SimParams


@pytest.fixture(scope="module")
def result(hopper: HopperModel) -> SimResult:
    """A short drop with touchdowns and a liftoff (events), NaN ZMP samples in flight."""
    q0 = np.array([0.0, 0.1, 0.0, math.pi / 6, -math.pi / 3, math.pi / 6])
    run = simulate(
        hopper,
        JointHold(kp=600.0, kd=4.0),
        q0,
        sim=SimParams(duration=0.25, log_every=10),
        info={"scenario": "test", "extra": {"note": "unicode: θ₁ ok", "numbers": [1, 2.5]}},
    )
    assert len(run.events) >= 3
    assert np.isnan(run.zmp_cop).any()
    return run


@pytest.fixture
def saved(result: SimResult, tmp_path: Path) -> Path:
    return result.save(tmp_path / "run.npz")


def _payload(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as npz:
        return {k: npz[k] for k in npz.files}


def _rewrite(path: Path, payload: dict[str, np.ndarray], **kw: object) -> Path:
    out = path.with_name("bad.npz")
    with open(out, "wb") as fh:
        np.savez(fh, **payload, **kw)
    return out


# ---------------------------------------------------------------- round trip
def test_round_trip_is_exact(result: SimResult, saved: Path) -> None:
    back = SimResult.load(saved)
    assert back.status == result.status
    assert back.message == result.message
    assert back.record == result.record
    assert back.record.extra["note"] == "unicode: θ₁ ok"
    assert back.record.sim == SimParams(duration=0.25, log_every=10)
    assert back.hops.dtype == result.hops.dtype
    np.testing.assert_array_equal(back.hops, result.hops)
    assert set(back.arrays) == set(result.arrays) >= set(CHANNELS)
    for name, arr in result.arrays.items():
        got = back.arrays[name]
        assert got.dtype == arr.dtype and got.shape == arr.shape, name
        np.testing.assert_array_equal(got, arr, err_msg=name)  # bitwise, NaN == NaN
    assert back.events.dtype == EVENT_DTYPE
    np.testing.assert_array_equal(back.events, result.events)
    assert len(back) == len(result)


def test_round_trip_of_a_stopped_run(hopper: HopperModel, tmp_path: Path) -> None:
    run = simulate(
        hopper,
        JointHold(),
        np.array([0, 0.07, 0, 0.5, -1.0, 0.5]),
        sim=SimParams(duration=0.01, log_every=1),
    )
    stopped = SimResult(
        "diverged",
        "the state became non-finite at t = 1 s (step 2)",
        run.arrays,
        dataclasses.replace(run.record, extra={"why": "test"}),
        run.events,
    )
    back = SimResult.load(stopped.save(tmp_path / "d.npz"))
    assert (back.status, back.message, back.record) == (
        stopped.status,
        stopped.message,
        stopped.record,
    )
    assert not back.success


def test_save_writes_exactly_the_given_path_with_normal_permissions(
    result: SimResult, tmp_path: Path
) -> None:
    path = result.save(tmp_path / "sub" / "run_without_suffix")
    assert path == tmp_path / "sub" / "run_without_suffix" and path.is_file()
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask
    assert SimResult.load(path).status == result.status


def test_record_extra_accepts_numpy_scalars(result: SimResult, tmp_path: Path) -> None:
    extra = {"dt": np.float64(1e-4), "n": np.int64(3), "v": np.arange(2)}
    run = dataclasses.replace(result, record=dataclasses.replace(result.record, extra=extra))
    back = SimResult.load(run.save(tmp_path / "m.npz"))
    assert back.record.extra == {"dt": 1e-4, "n": 3, "v": [0, 1]}


def test_channels_are_attributes_listed_by_dir_and_help(result: SimResult) -> None:
    names = dir(result)
    for name, (_, _, unit, description) in CHANNELS.items():
        assert name in names
        assert getattr(type(result), name).__doc__.startswith(description)
        assert f"[{unit}]" in getattr(type(result), name).__doc__ or not unit
        np.testing.assert_array_equal(getattr(result, name), result.arrays[name])


def test_repr_is_one_short_line(result: SimResult) -> None:
    text = repr(result)
    assert "\n" not in text and len(text) < 120
    assert text.startswith("SimResult(status='completed'") and "engine='compiled'" in text


# ---------------------------------------------------------------- refusals
def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ResultsFormatError, match="no such results file"):
        SimResult.load(tmp_path / "nope.npz")


def test_corrupted_file(saved: Path) -> None:
    data = bytearray(saved.read_bytes())
    rng = np.random.default_rng(3)
    for i in rng.integers(len(data) // 4, len(data), 200):  # scramble the compressed bodies
        data[i] ^= 0xFF
    saved.write_bytes(bytes(data))
    with pytest.raises(ResultsFormatError, match=r"run\.npz.*(corrupted|not a readable|missing)"):
        SimResult.load(saved)


def test_random_bytes(tmp_path: Path) -> None:
    path = tmp_path / "noise.npz"
    path.write_bytes(np.random.default_rng(0).bytes(5000))
    with pytest.raises(ResultsFormatError, match=r"noise\.npz: not a hopperpin results file"):
        SimResult.load(path)


@pytest.mark.parametrize(
    ("content", "words"),
    [
        (b"t,q_x\n0.0,0.0\n", "not a hopperpin results file (not an .npz archive)"),
        (b"", "not a hopperpin results file (an empty file)"),
        (b"\x80\x04\x95 a pickle", "not a hopperpin results file (not an .npz archive)"),
        (b"PK\x03\x04 then nothing", "corrupted, truncated"),
    ],
)
def test_a_file_that_is_not_an_npz_is_named_so(tmp_path: Path, content: bytes, words: str) -> None:
    path = tmp_path / "results.npz"
    path.write_bytes(content)
    with pytest.raises(ResultsFormatError) as info:
        SimResult.load(path)
    assert str(info.value).startswith(f"{path}: ")
    assert words in str(info.value)
    assert "pickle" not in str(info.value)  # no numpy advice about allow_pickle


def test_a_single_npy_or_a_folder_is_not_a_results_file(tmp_path: Path) -> None:
    np.save(tmp_path / "a.npy", np.zeros(3))
    with pytest.raises(ResultsFormatError, match=r"a\.npy: a single \.npy array"):
        SimResult.load(tmp_path / "a.npy")
    with pytest.raises(ResultsFormatError, match="a folder, not a hopperpin results file"):
        SimResult.load(tmp_path)


@pytest.mark.parametrize("fraction", [0.0, 0.1, 0.5, 0.99])
def test_truncated_file(saved: Path, fraction: float) -> None:
    data = saved.read_bytes()
    saved.write_bytes(data[: int(fraction * len(data))])
    with pytest.raises(ResultsFormatError, match=r"run\.npz"):
        SimResult.load(saved)


@pytest.mark.parametrize("version", [FORMAT_VERSION + 1, 0])
def test_other_format_version(saved: Path, version: int) -> None:
    payload = _payload(saved)
    payload["format_version"] = np.array(version)
    bad = _rewrite(saved, payload)
    with pytest.raises(
        ResultsFormatError,
        match=f"format version {version}, this hopperpin reads version {FORMAT_VERSION}",
    ):
        SimResult.load(bad)


@pytest.mark.parametrize("value", [np.array(1.5), np.array([1, 1]), np.array("1")])
def test_malformed_format_version(saved: Path, value: np.ndarray) -> None:
    payload = _payload(saved)
    payload["format_version"] = value
    with pytest.raises(ResultsFormatError, match=r"'format_version'.*expected a single integer"):
        SimResult.load(_rewrite(saved, payload))


def test_no_format_version(saved: Path) -> None:
    payload = _payload(saved)
    del payload["format_version"]
    with pytest.raises(ResultsFormatError, match="no format_version"):
        SimResult.load(_rewrite(saved, payload))


@pytest.mark.parametrize("channel", ["q", "contact_force", "zmp_cop", "contact_points"])
def test_missing_channel(saved: Path, channel: str) -> None:
    payload = _payload(saved)
    del payload[channel]
    with pytest.raises(ResultsFormatError, match=f"channel '{channel}' is missing"):
        SimResult.load(_rewrite(saved, payload))


def test_channel_of_wrong_shape_or_dtype(saved: Path) -> None:
    payload = _payload(saved)
    payload["q"] = payload["q"][:, :5]
    with pytest.raises(ResultsFormatError, match="channel 'q' has shape"):
        SimResult.load(_rewrite(saved, payload))
    payload = _payload(saved)
    payload["v"] = payload["v"].astype(np.float32)
    with pytest.raises(ResultsFormatError, match=r"channel 'v' .* dtype float32"):
        SimResult.load(_rewrite(saved, payload))
    payload = _payload(saved)
    payload["tau"] = payload["tau"][:-1]  # one sample short
    with pytest.raises(ResultsFormatError, match="channel 'tau' has shape"):
        SimResult.load(_rewrite(saved, payload))


def test_object_array_is_refused_not_unpickled(saved: Path) -> None:
    payload = _payload(saved)
    payload["record"] = np.array([{"evil": "pickle"}], dtype=object)
    with open(saved, "wb") as fh:
        np.savez(fh, **payload)  # numpy pickles object arrays
    with zipfile.ZipFile(saved) as zf:
        assert "record.npy" in zf.namelist()
    with pytest.raises(ResultsFormatError, match="object array"):
        SimResult.load(saved)


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("status", np.array("exploded"), "unknown status 'exploded'"),
        ("record", np.array("{not json"), "run record is not valid JSON"),
        ("record", np.array("[1, 2]"), "run record is not a JSON object"),
        ("record", np.array('{"engine": "compiled"}'), "run record is incomplete or bad"),
        ("hops", np.zeros(3), "hops have shape"),
        ("events", np.zeros(3), "events have shape"),
        ("message", np.array(3), "'message'.*expected a single string"),
    ],
)
def test_bad_header(saved: Path, key: str, value: np.ndarray, match: str) -> None:
    payload = _payload(saved)
    payload[key] = value
    with pytest.raises(ResultsFormatError, match=match):
        SimResult.load(_rewrite(saved, payload))


def test_missing_events(saved: Path) -> None:
    payload = _payload(saved)
    del payload["events"]
    with pytest.raises(ResultsFormatError, match="events entry is missing"):
        SimResult.load(_rewrite(saved, payload))


def test_results_format_error_is_a_value_error(saved: Path) -> None:
    saved.write_bytes(b"")
    with pytest.raises(ValueError):
        SimResult.load(saved)


def test_unknown_status_is_refused_on_construction(result: SimResult) -> None:
    with pytest.raises(ResultsFormatError, match="unknown status"):
        SimResult("great", "", result.arrays, result.record)


# ---------------------------------------------------------------- CSV
def test_csv_has_a_header_and_one_row_per_sample(result: SimResult, tmp_path: Path) -> None:
    path = result.to_csv(tmp_path / "run.csv")
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    cols = result.columns()
    assert header == list(cols)
    width = sum(int(np.prod(arr.shape[1:])) for arr in result.arrays.values())
    assert len(header) == len(set(header)) == width
    assert len(body) == len(result)
    assert all(len(row) == width for row in body)
    for name in (
        "t",
        "q_z",
        "q_theta2",
        "contact_force_toe_z",
        "contact_mode_heel",
        "hip_z",
        "zmp_cop",
    ):
        assert name in header
    table = np.array(body, dtype=float)
    for j, name in enumerate(header):  # repr(float) round-trips exactly; NaN stays NaN
        np.testing.assert_array_equal(table[:, j], cols[name].astype(float), err_msg=name)
    np.testing.assert_array_equal(table[:, header.index("q_theta1")], result.q[:, 3])
    np.testing.assert_array_equal(table[:, header.index("ground_toe_z")], result.ground[:, 1, 1])


def test_csv_round_trips_extreme_values_and_writes_integers_as_integers(
    result: SimResult, tmp_path: Path
) -> None:
    arrays = {name: arr[:6].copy() for name, arr in result.arrays.items()}
    extremes = [np.inf, -np.inf, np.nan, 5e-324, -0.0, 0.1 + 0.2]
    arrays["zmp_cop"] = np.array(extremes)
    arrays["q"][:, 1] = [1e308, -1e-308, 2.0**-1074, 1 / 3, 123456789.123456789, 1e16 + 2]
    arrays["contact_mode"][:] = [[0, 1], [2, 0], [1, 1], [0, 0], [2, 2], [1, 0]]
    small = SimResult(result.status, result.message, arrays, result.record)
    path = small.to_csv(tmp_path / "x.csv")
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], rows[1:]
    table = np.array(body, dtype=float)
    for j, name in enumerate(header):
        np.testing.assert_array_equal(table[:, j], small.columns()[name].astype(float), name)
    assert [row[header.index("contact_mode_heel")] for row in body] == [
        "0",
        "2",
        "1",
        "0",
        "2",
        "1",
    ]
    assert [row[header.index("zmp_cop")] for row in body][:3] == ["inf", "-inf", "nan"]
    assert np.signbit(table[4, header.index("zmp_cop")])  # -0.0 stays negative


# ---------------------------------------------------------------- atomic_write
class BoomError(RuntimeError):
    pass


@pytest.mark.parametrize("mode", ["wb", "w"])
def test_atomic_write_leaves_nothing_on_failure(tmp_path: Path, mode: str) -> None:
    target = tmp_path / "out.dat"
    with pytest.raises(BoomError), atomic_write(target, mode) as fh:
        fh.write(b"partial" if "b" in mode else "partial")
        fh.flush()
        assert len(list(tmp_path.iterdir())) == 1  # the temporary file, beside the target
        raise BoomError
    assert list(tmp_path.iterdir()) == []


def test_atomic_write_keeps_the_old_file_on_failure(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    target.write_text("old", encoding="utf-8")
    with pytest.raises(KeyboardInterrupt), atomic_write(target, "w") as fh:
        fh.write("new and incomplete")
        raise KeyboardInterrupt
    assert target.read_text(encoding="utf-8") == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_atomic_write_replaces_on_success(tmp_path: Path) -> None:
    target = tmp_path / "out.txt"
    target.write_text("old", encoding="utf-8")
    target.chmod(0o640)
    with atomic_write(target, "w") as fh:
        fh.write("θ new\n")
    assert target.read_bytes() == "θ new\n".encode()
    assert target.stat().st_mode & 0o777 == 0o640  # an existing file keeps its mode
    assert [p.name for p in tmp_path.iterdir()] == ["out.txt"]


def test_save_failure_leaves_no_file(result: SimResult, tmp_path: Path) -> None:
    record = dataclasses.replace(result.record, extra={"unserialisable": object()})
    bad = dataclasses.replace(result, record=record)
    with pytest.raises(TypeError, match="not JSON-able"):
        bad.save(tmp_path / "x.npz")
    assert list(tmp_path.iterdir()) == []


def test_saved_file_is_a_plain_npz(saved: Path) -> None:
    """Readable without hopperpin: numpy, no pickle, channels by name."""
    payload = _payload(saved)
    assert int(payload["format_version"]) == FORMAT_VERSION
    assert json.loads(str(payload["record"]))["scenario"] == "test"
    assert payload["q"].shape[1:] == (6,)
    buf = io.BytesIO(saved.read_bytes())
    with zipfile.ZipFile(buf) as zf:
        assert zf.testzip() is None
