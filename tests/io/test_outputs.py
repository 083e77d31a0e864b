"""A run's output folder: outputs replaced as a set, safe names, staging cleaned up."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hopperpin import cli
from hopperpin.engine.results import SimResult
from hopperpin.files import sigint_deferred
from hopperpin.io.outputs import OutputFolder, previous_outputs, safe_name


def run(out: Path, *args: str) -> int:
    return cli.main(["simulate", "--scenario", "drop", "--out", str(out), "--quiet", *args])


def names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


@pytest.fixture(scope="module")
def full_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder holding one complete run's outputs (figures, replay) and a user's file."""
    out = tmp_path_factory.mktemp("full")
    assert run(out, "--duration", "0.05", "--csv") == 0
    assert (out / "results.csv").is_file()
    (out / "notes.txt").write_text("mine")
    return out


def copy_of(folder: Path, dest: Path) -> Path:
    import shutil

    shutil.copytree(folder, dest)
    return dest


def test_fewer_outputs_replace_the_previous_set(full_run: Path, tmp_path: Path) -> None:
    out = copy_of(full_run, tmp_path / "o")
    before = names(out)
    assert "animation.html" in before and "fig06_trajectories.png" in before
    assert run(out, "--duration", "0.02", "--no-figures", "--no-animation") == 0
    assert names(out) == ["notes.txt", "results.npz", "summary.json"]
    assert SimResult.load(out / "results.npz").t[-1] == pytest.approx(0.02)
    assert (out / "notes.txt").read_text() == "mine"  # not an output: left alone


def test_interrupted_write_leaves_no_output_of_the_previous_run(
    full_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from hopperpin.figures import paper as plots

    out = copy_of(full_run, tmp_path / "o")
    save_figure = plots.save_figure
    calls = {"n": 0}

    def interrupt_at_the_third(*args: object, **kwargs: object) -> Path:
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return save_figure(*args, **kwargs)

    monkeypatch.setattr(plots, "save_figure", interrupt_at_the_third)
    assert run(out, "--duration", "0.03") == cli.EXIT_INTERRUPTED
    published = names(out)
    assert "animation.html" not in published  # the old run's replay is gone
    assert "fig06_trajectories.png" in published and "fig06_trajectories.svg" in published
    assert "fig07_joint_torques.png" not in published  # the old run's figure is gone too
    assert SimResult.load(out / "results.npz").t[-1] == pytest.approx(0.03)  # the new run
    assert "notes.txt" in published
    assert not [n for n in published if n.startswith(".")]  # no staging folder, no temp file


def test_failed_write_publishes_what_is_complete(
    full_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    from hopperpin import viz

    out = copy_of(full_run, tmp_path / "o")

    def disk_full(*args: object, **kwargs: object) -> None:
        raise OSError(28, "No space left on device", str(out / "animation.html"))

    monkeypatch.setattr(viz, "export_html", disk_full)
    assert run(out, "--duration", "0.03") == 2
    assert "No space left" in capsys.readouterr().err
    assert "animation.html" not in names(out)
    assert SimResult.load(out / "results.npz").t[-1] == pytest.approx(0.03)


@pytest.mark.parametrize(
    ("name", "safe"),
    [
        ("../../x", "x"),
        ("soft ground", "soft_ground"),
        ("/etc/passwd", "etc_passwd"),
        ("..", "run"),
        ("", "run"),
        (".hidden", "hidden"),
        ("a\\b:c*d", "a_b_c_d"),
        ("été", "t"),
        ("x" * 300, "x" * 100),
    ],
)
def test_safe_name(name: str, safe: str) -> None:
    assert safe_name(name) == safe
    assert "/" not in safe and safe not in (".", "..")


def test_a_configured_name_cannot_write_outside_the_output_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    work = tmp_path / "a" / "b"
    work.mkdir(parents=True)
    monkeypatch.chdir(work)
    config = work / "evil.toml"
    config.write_text('scenario = "drop"\nname = "../../x"\n[sim]\nduration = 0.02\n')
    code = cli.main(["simulate", "--config", str(config), "--quiet", "--no-figures"])
    assert code == 0
    assert names(work / "out") == ["x"]
    outputs = ["animation.html", "results.npz", "summary.json"]
    everything = sorted(p.name for p in tmp_path.rglob("*"))
    assert everything == sorted(["a", "b", "evil.toml", "out", "x", *outputs])
    assert SimResult.load(work / "out" / "x" / "results.npz").record.scenario == "../../x"


def test_out_that_cannot_be_a_folder_is_refused_before_the_run(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (tmp_path / "file").write_text("")
    assert run(tmp_path / "file" / "sub", "--duration", "30") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out" in err[0] and "not a folder" in err[0]
    assert run(tmp_path / "file", "--duration", "30") == 2


def test_bad_run_parameters_create_no_folder(tmp_path: Path) -> None:
    assert run(tmp_path / "o", "--duration", "-1") == 2
    assert not (tmp_path / "o").exists()


def test_staging_of_an_ended_process_is_removed(tmp_path: Path) -> None:
    proc = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        capture_output=True,
        text=True,
        check=True,
    )
    dead = int(proc.stdout)
    stale = tmp_path / f".hopperpin-partial-{dead}-abc"
    stale.mkdir()
    (stale / "results.npz").write_bytes(b"old")
    live = tmp_path / f".hopperpin-partial-{os.getppid()}-xyz"  # a running process's
    live.mkdir()
    folder = OutputFolder(tmp_path)
    (folder.staging / "summary.json").write_text("{}")
    assert [p.name for p in folder.publish()] == ["summary.json"]
    assert names(tmp_path) == [live.name, "summary.json"]


def test_previous_outputs_are_the_known_names_only(tmp_path: Path) -> None:
    for name in ("results.npz", "fig06_trajectories.pdf", "fig6.png", "my_fig01_a.png", "a.csv"):
        (tmp_path / name).write_text("")
    assert [p.name for p in previous_outputs(tmp_path)] == [
        "results.npz",
        "fig06_trajectories.pdf",
    ]


def test_ctrl_c_during_publishing_waits_for_its_end() -> None:
    done = []
    with pytest.raises(KeyboardInterrupt), sigint_deferred():
        os.kill(os.getpid(), signal.SIGINT)
        done.append("renames finished")
    assert done == ["renames finished"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


# --------------------------------------------------------------------------- Ctrl-C on results
def _savez_then(monkeypatch: pytest.MonkeyPatch, ctrl_c: int) -> None:
    """``np.savez_compressed`` (what writes results.npz) receives ``ctrl_c`` real Ctrl-Cs
    (SIGINT to this process) as it starts writing."""
    import numpy as np

    savez = np.savez_compressed

    def interrupted_savez(*args: object, **kwargs: object) -> None:
        for _ in range(ctrl_c):
            os.kill(os.getpid(), signal.SIGINT)
        savez(*args, **kwargs)

    monkeypatch.setattr(np, "savez_compressed", interrupted_savez)


def test_ctrl_c_while_results_are_written_finishes_them_and_stops(
    full_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    out = copy_of(full_run, tmp_path / "o")
    _savez_then(monkeypatch, ctrl_c=1)
    assert run(out, "--duration", "0.03") == cli.EXIT_INTERRUPTED
    err = capsys.readouterr().err
    assert "finishing results.npz (Ctrl-C again to stop at once)" in err
    assert f"complete files in {out}: results.npz" in err
    result = SimResult.load(out / "results.npz")  # complete: the new run's
    assert result.status == "completed" and result.t[-1] == pytest.approx(0.03)
    # Nothing after it was written, and nothing of the previous run stays.
    assert names(out) == ["notes.txt", "results.npz"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_a_second_ctrl_c_while_results_are_written_stops_at_once(
    full_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    out = copy_of(full_run, tmp_path / "o")
    _savez_then(monkeypatch, ctrl_c=2)
    assert run(out, "--duration", "0.03") == cli.EXIT_INTERRUPTED
    assert "complete files in" in capsys.readouterr().err
    assert names(out) == ["notes.txt"]  # no partial file, no temporary file, no old output
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_ctrl_c_to_the_process_group_while_results_are_written_keeps_them(
    tmp_path: Path,
) -> None:
    """``hopperpin simulate`` in a session of its own, as a terminal runs it; the Ctrl-C (SIGINT
    to its process group) comes while results.npz is being written (its temporary file is
    there; 40,000 samples take a second or more to compress)."""
    out = tmp_path / "o"
    proc = subprocess.Popen(
        [
            *(sys.executable, "-m", "hopperpin", "simulate", "--scenario", "drop"),
            *("--duration", "4", "--log-every", "1", "--out", str(out), "--quiet"),
        ],
        stderr=subprocess.PIPE,
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 120
        while not list(out.glob(".hopperpin-partial-*/.results.npz.*.tmp")):
            assert proc.poll() is None and time.monotonic() < deadline, "results.npz unseen"
            time.sleep(0.002)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    assert proc.returncode == cli.EXIT_INTERRUPTED, err
    assert f"complete files in {out}: results.npz".encode() in err, err
    result = SimResult.load(out / "results.npz")
    assert result.status == "completed" and len(result.t) == 40_001
    assert names(out) == ["results.npz"]
