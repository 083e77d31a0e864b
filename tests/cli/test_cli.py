"""The command line, run in-process: outputs, exit codes, error lines, interruption."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hopperpin import cli
from hopperpin.cli.animate import HTML_FRAME_BYTES, LIVE_FRAME_BYTES
from hopperpin.cli.common import Progress
from hopperpin.cli.simulate import status_line
from hopperpin.engine.results import SimResult
from hopperpin.run.scenarios import get_scenario

FIGURE_STEMS = (
    "fig06_trajectories",
    "fig07_joint_torques",
    "fig08_spring_force",
    "fig09_contact_forces",
    "fig10_zmp",
    "fig11_forward_velocity",
)


def _no_temp_files(folder: Path) -> None:
    leftovers = [p.name for p in folder.rglob("*") if p.name.endswith(".tmp")]
    assert leftovers == []


@pytest.fixture(scope="module")
def drop_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A short passive drop simulated through the CLI, with figures and animation."""
    out = tmp_path_factory.mktemp("drop")
    code = cli.main(
        ["simulate", "--scenario", "drop", "--duration", "0.2", "--out", str(out), "--quiet"]
    )
    assert code == 0
    return out


BARE = ("--no-figures", "--no-animation", "--quiet")


def simulate_bare(*args: str) -> int:
    """``hopperpin simulate ARGS --no-figures --no-animation --quiet``: its exit code."""
    return cli.main(["simulate", *args, *BARE])


def test_simulate_writes_every_output(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    argv = ["simulate", "--scenario", "drop", "--duration", "0.3", "--out", str(out)]
    code = cli.main([*argv, "--no-animation", "--csv"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "completed" in captured.out
    for name in ("results.npz", "results.csv", "summary.json"):
        assert (out / name).is_file()
    for stem in FIGURE_STEMS:
        assert (out / f"{stem}.png").stat().st_size > 0
        assert (out / f"{stem}.svg").stat().st_size > 0
    assert not (out / "animation.html").exists()
    _no_temp_files(out)

    result = SimResult.load(out / "results.npz")
    assert result.status == "completed"
    assert result.t[-1] == pytest.approx(0.3)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed"
    assert summary["scenario"] == "drop"
    assert summary["wall_time"] > 0
    assert summary["simulated_time"] == pytest.approx(0.3)
    assert "hop_metrics" in summary
    header = (out / "results.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "t" and "contact_force_heel_z" in header


def test_simulate_animation_and_no_figures(drop_run: Path, tmp_path: Path) -> None:
    html = (drop_run / "animation.html").read_text()
    assert "MeshCat.Viewer" in html
    out = tmp_path / "bare"
    code = simulate_bare("--scenario", "drop", "--duration", "0.05", "--out", str(out))
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == ["results.npz", "summary.json"]  # CSV: --csv


def test_overrides_are_applied(tmp_path: Path) -> None:
    out = tmp_path / "o"
    code = simulate_bare(
        "--scenario",
        "in_place",
        "--duration",
        "0.05",
        "--dt",
        "5e-5",
        "--log-every",
        "20",
        "--desired-speed",
        "0.25",
        "--out",
        str(out),
    )
    assert code == 0
    result = SimResult.load(out / "results.npz")
    assert result.record.dt == pytest.approx(5e-5)
    assert np.diff(result.t)[0] == pytest.approx(1e-3)
    assert result.record.controller_params.desired_speed == 0.25
    assert result.record.scenario == "in_place"


def test_default_output_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    code = simulate_bare("--scenario", "drop", "--duration", "0.02")
    assert code == 0
    assert (tmp_path / "out" / "drop" / "results.npz").is_file()


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["simulate", "--scenario", "nosuch"], "--scenario"),
        (["simulate", "--scenario", "drop", "--duration", "-1"], "--duration"),
        (["simulate", "--scenario", "drop", "--duration", "nan"], "--duration"),
        (["simulate", "--scenario", "drop", "--dt", "0"], "--dt"),
        (["simulate", "--scenario", "drop", "--log-every", "0"], "--log-every"),
        (["simulate", "--duration", "abc"], "--duration"),
        (["simulate", "--config", "does/not/exist.toml"], "--config"),
        (["info", "--urdf", "does/not/exist.urdf"], "does/not/exist.urdf"),
        (["plot", "does/not/exist.npz"], "does/not/exist.npz"),
        (["animate", "does/not/exist.npz", "--html", "x.html"], "does/not/exist.npz"),
        (["bogus"], "bogus"),
    ],
)
def test_bad_input_exits_2_with_one_clear_line(
    argv: list[str],
    named: str,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.chdir(tmp_path)
    code = cli.main(argv)
    err = capsys.readouterr().err
    assert code == 2
    assert named in err
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()


def test_bad_config_names_file_field_and_value(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[ground]\nnormal_stiffness = -5.0\n")
    code = cli.main(["simulate", "--config", str(cfg), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1
    assert "bad.toml" in err and "ground.normal_stiffness" in err and "-5" in err
    assert not (tmp_path / "o").exists()


def test_config_file_runs(tmp_path: Path) -> None:
    cfg = tmp_path / "short.toml"
    cfg.write_text('scenario = "drop"\nname = "short"\n[sim]\nduration = 0.05\n')
    out = tmp_path / "o"
    code = simulate_bare("--config", str(cfg), "--out", str(out))
    assert code == 0
    assert json.loads((out / "summary.json").read_text())["scenario"] == "short"


def test_fall_exits_1_and_keeps_results(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    cfg = tmp_path / "limp.toml"
    cfg.write_text('scenario = "drop"\ncontroller_kind = "zero"\n[sim]\nduration = 1.0\n')
    out = tmp_path / "o"
    code = simulate_bare("--config", str(cfg), "--out", str(out))
    assert code == 1
    assert "fell" in capsys.readouterr().err
    result = SimResult.load(out / "results.npz")
    assert result.status == "fell"
    assert json.loads((out / "summary.json").read_text())["status"] == "fell"


def test_interrupt_during_run_saves_results_so_far(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """A real Ctrl-C (SIGINT to this process) half a second into a long run: the engine's
    threads stop at the next step, and what was computed is saved."""
    import os
    import signal
    import threading

    timer = threading.Timer(0.5, os.kill, args=(os.getpid(), signal.SIGINT))
    out = tmp_path / "o"
    timer.start()
    try:
        code = cli.main(
            [
                "simulate",
                "--scenario",
                "drop",
                "--duration",
                "2000",
                "--out",
                str(out),
                "--no-animation",
                "--log-every",
                "1000",
            ]
        )
    finally:
        timer.cancel()
    assert code == cli.EXIT_INTERRUPTED
    captured = capsys.readouterr()
    said = captured.out + captured.err
    assert said.count("interrupted") == 1, said  # no "interrupted: interrupted at"
    assert "interrupted: stopped by the user at t = " in captured.err
    result = SimResult.load(out / "results.npz")
    assert result.status == "interrupted"
    assert 0.0 < result.t[-1] < 2000.0
    assert (out / "fig06_trajectories.png").is_file()
    _no_temp_files(out)


def test_interrupt_while_writing_leaves_no_partial_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from matplotlib.figure import Figure

    savefig = Figure.savefig
    calls = {"n": 0}

    def savefig_then_interrupt(self: Figure, fname: object, *args: object, **kw: object) -> None:
        calls["n"] += 1
        if calls["n"] == 3:
            fname.write(b"partial")  # type: ignore[attr-defined]
            raise KeyboardInterrupt
        savefig(self, fname, *args, **kw)

    monkeypatch.setattr(Figure, "savefig", savefig_then_interrupt)
    out = tmp_path / "o"
    code = cli.main(
        ["simulate", "--scenario", "drop", "--duration", "0.05", "--out", str(out), "--quiet"]
    )
    assert code == cli.EXIT_INTERRUPTED
    assert SimResult.load(out / "results.npz").status == "completed"
    names = sorted(p.name for p in out.iterdir())
    assert "fig07_joint_torques.png" not in names
    assert "animation.html" not in names
    _no_temp_files(out)


def test_progress_bar_reports_fraction(capsys: pytest.CaptureFixture[str]) -> None:
    bar = Progress(2.0, enabled=True)
    for f in (0.0, 0.25, 0.5, 1.0):
        bar(f)
    bar.close()
    assert "simulating" in capsys.readouterr().err
    silent = Progress(2.0, enabled=False)
    silent(0.5)
    silent.close()
    assert capsys.readouterr().err == ""


def test_info_describes_the_model(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["info"]) == 0
    out = capsys.readouterr().out
    assert "nq=6" in out and "nv=6" in out
    assert "total mass: 10.9 kg" in out
    for name in ("foot", "shank", "thigh", "body", "heel", "toe", "ankle", "knee", "hip"):
        assert name in out


def test_plot_from_saved_results(drop_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "figs"
    assert cli.main(["plot", str(drop_run / "results.npz"), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(
        f"{s}.{ext}" for s in FIGURE_STEMS for ext in ("png", "svg")
    )
    only_png = tmp_path / "png"
    assert (
        cli.main(["plot", str(drop_run / "results.npz"), "--out", str(only_png), "--format", "png"])
        == 0
    )
    assert {p.suffix for p in only_png.iterdir()} == {".png"}


def test_plot_refuses_a_corrupt_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "results.npz"
    bad.write_bytes(b"not a zip file")
    assert cli.main(["plot", str(bad)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "Traceback" not in err
    assert (
        err.strip()
        == f"hopperpin: error: {bad}: not a hopperpin results file (not an .npz archive)"
    )


def test_animate_html_and_live(
    drop_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    page = tmp_path / "replay.html"
    assert cli.main(["animate", str(drop_run / "results.npz"), "--html", str(page)]) == 0
    assert "MeshCat.Viewer" in page.read_text()

    from hopperpin import viz

    seen: dict[str, object] = {}

    def fake_replay(result: SimResult, **kwargs: object) -> None:
        seen["n"] = len(result)
        seen.update(kwargs)

    monkeypatch.setattr(viz, "replay", fake_replay)
    assert cli.main(["animate", str(drop_run / "results.npz"), "--speed", "0.5", "--no-wait"]) == 0
    assert seen["speed"] == 0.5 and seen["wait_for_browser"] is False and seen["n"] > 0
    assert cli.main(["animate", str(drop_run / "results.npz"), "--speed", "0"]) == 2


def test_help_explains_commands_and_exit_codes(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["--help"]) == 0
    text = capsys.readouterr().out
    for word in ("simulate", "plot", "animate", "info", "examples", "exit codes", "130"):
        assert word in text
    assert cli.main(["simulate", "--help"]) == 0
    text = capsys.readouterr().out
    for word in ("--scenario", "--config", "--duration", "--no-figures", "--csv", "--set"):
        assert word in text
    for word in ("results.csv", "to_csv", "drop", "exit codes"):
        assert word in text
    assert cli.main([]) == 2


def test_simulate_help_describes_every_shipped_scenario(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from hopperpin.run.scenarios import SCENARIOS

    assert cli.main(["simulate", "--help"]) == 0
    text = capsys.readouterr().out
    listing = text.split("\nscenarios:\n", 1)[1].split("\n\n", 1)[0].splitlines()
    described = {}
    for line in listing:
        name, _, description = line.strip().partition(" ")
        described[name] = description.strip()
    assert list(described) == list(SCENARIOS)
    empty = [name for name, description in described.items() if not description]
    assert empty == [], "no description in simulate --help"
    from hopperpin.run.scenarios import SCENARIO_DESCRIPTIONS

    assert described == SCENARIO_DESCRIPTIONS  # the catalogue's lines, each on one line
    assert max(map(len, listing)) <= 79


def test_module_entry_point(tmp_path: Path) -> None:
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, "-m", "hopperpin", "info"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp_path,
    )
    assert proc.returncode == 0
    assert "nq=6" in proc.stdout


# --------------------------------------------------------------------------- usage errors
@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["simulate", "--dur", "1"], "unrecognized option --dur; did you mean --duration?"),
        (["simulate", "--durtion", "1"], "unrecognized option --durtion; did you mean --duration?"),
        (["simulate", "--no-fig"], "did you mean --no-figures?"),
        (["simulat"], "did you mean simulate?"),
        (["simulate", "--scenario", "dorp"], "did you mean drop?"),
        (["animate", "x.npz", "--spede", "2"], "did you mean --speed?"),
        (["simulate", "stray"], "unexpected argument 'stray'"),
        (["--verison"], "did you mean --version?"),
    ],
)
def test_usage_error_is_one_line_with_a_suggestion(
    argv: list[str], words: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert words in err
    assert "--help" in err


def test_negative_number_is_read_as_the_options_value(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = simulate_bare("--scenario", "drop", "--dt", "-1e-4", "--out", str(tmp_path / "o"))
    err = capsys.readouterr().err
    assert code == 2
    assert "expected one argument" not in err
    assert "--dt: sim.dt = -0.0001: must be > 0.0 [s]" in err
    out = tmp_path / "neg"
    args = ("--scenario", "in_place", "--desired-speed", "-.5", "--duration", "0.01")
    assert simulate_bare(*args, "--out", str(out)) == 0
    assert SimResult.load(out / "results.npz").record.controller_params.desired_speed == -0.5


def test_run_outcome_is_said_once(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    limp = ["--scenario", "drop", "--set", "controller_kind=zero", "--duration", "1"]
    code = cli.main(
        ["simulate", *limp, "--out", str(tmp_path / "o"), "--no-figures", "--no-animation"]
    )
    captured = capsys.readouterr()
    assert code == 1
    assert "fell" not in captured.out
    lines = [line for line in captured.err.splitlines() if "fell" in line]
    assert len(lines) == 1 and lines[0].count("fell") == 1, captured.err
    assert "saved in" in lines[0]


def test_a_step_of_a_second_is_a_divergence_not_a_fall(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``--dt 1`` throws the robot 9 m up in one step: said once, as diverged, with the step
    named, after the step-size warning as one plain line."""
    args = ["--scenario", "paper", "--duration", "2", "--dt", "1", "--set", "sim.control_period=1"]
    code = cli.main(
        ["simulate", *args, "--out", str(tmp_path / "o"), "--no-figures", "--no-animation"]
    )
    err = capsys.readouterr().err
    assert code == 1
    assert "fell" not in err
    (line,) = [line for line in err.splitlines() if "diverged" in line]
    assert "the step created energy" in line and "dt = 1 s" in line
    (warning,) = [line for line in err.splitlines() if "warning" in line]
    assert warning.startswith("hopperpin: warning: sim.dt = 1.0 s is too large")


@pytest.mark.parametrize(
    ("status", "message", "line"),
    [
        ("completed", "simulated 1 s in 10000 steps", "completed: simulated 1 s in 10000 steps"),
        ("fell", "the robot fell at t = 0.5 s", "the robot fell at t = 0.5 s"),
        ("interrupted", "interrupted at t = 0.1 s", "interrupted at t = 0.1 s"),
        ("diverged", "the state became non-finite", "diverged: the state became non-finite"),
    ],
)
def test_status_line_repeats_no_word(status: str, message: str, line: str) -> None:
    from types import SimpleNamespace

    assert status_line(SimpleNamespace(status=status, message=message)) == line


def test_open_without_a_browser_says_so(
    drop_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    import webbrowser

    from hopperpin import viz

    def no_browser(*args: object, **kwargs: object) -> None:
        raise webbrowser.Error("could not locate runnable browser")

    monkeypatch.setattr(webbrowser, "get", no_browser)
    seen: dict[str, object] = {}
    monkeypatch.setattr(viz, "replay", lambda result, **kwargs: seen.update(kwargs))
    assert cli.main(["animate", str(drop_run / "results.npz"), "--open", "--no-wait"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--open" in err[0] and "no web browser" in err[0]
    assert seen["open_browser"] is False
    page = tmp_path / "r.html"
    assert cli.main(["animate", str(drop_run / "results.npz"), "--html", str(page), "--open"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--open" in err[0] and str(page) in err[0]
    assert page.is_file()


# --------------------------------------------------------------------------- sizes from user input
@pytest.mark.parametrize(
    "extra", [["--fps", "1e9", "--html", "{tmp}/r.html"], ["--fps", "1e12"], ["--speed", "1e-300"]]
)
def test_replay_too_large_for_memory_is_refused_before_allocating(
    drop_run: Path,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
    extra: list[str],
) -> None:
    from hopperpin import viz

    def must_not_run(*args: object, **kwargs: object) -> None:
        raise AssertionError("the replay was started")

    monkeypatch.setattr(viz, "replay", must_not_run)
    monkeypatch.setattr(viz, "export_html", must_not_run)
    argv = ["animate", str(drop_run / "results.npz"), *(a.format(tmp=tmp_path) for a in extra)]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert extra[0] in err[0] and "of memory" in err[0] and "available" in err[0]
    assert list(tmp_path.iterdir()) == []


def _peak_bytes(call) -> int:
    import tracemalloc

    tracemalloc.start()
    try:
        call()
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


def test_replay_memory_estimate_is_above_the_measured_cost(drop_run: Path, tmp_path: Path) -> None:
    """The per-frame sizes the check uses hold the replay's real peak memory (tracemalloc),
    measured as the growth between two frame rates so that fixed costs cancel."""
    from hopperpin import viz

    result = SimResult.load(drop_run / "results.npz")
    span = result.t[-1] - result.t[0]
    viz.export_html(result, tmp_path / "warm.html", fps=30)  # imports and caches
    low, high = 400, 1600
    grow = _peak_bytes(lambda: viz.export_html(result, tmp_path / "b.html", fps=high))
    grow -= _peak_bytes(lambda: viz.export_html(result, tmp_path / "a.html", fps=low))
    per_frame = grow / ((high - low) * span)
    assert 0 < per_frame <= HTML_FRAME_BYTES, per_frame
    scene = viz.HopperScene.__new__(viz.HopperScene)  # the schedule needs only the samples
    scene.result = result
    n = 10**6
    live = _peak_bytes(lambda: scene.sample_indices(n / span)) / n
    assert 0 < live <= LIVE_FRAME_BYTES, live


def test_html_memory_estimate_holds_a_pushed_run(tmp_path: Path) -> None:
    """A pushed run's replay animates the push arrow too: its frames still fit the estimate."""
    from hopperpin import viz

    pushes = [{"force": [40.0, -30.0], "start": 0.02, "duration": 0.15}]
    cfg = get_scenario("paper").with_overrides({"sim.duration": 0.2, "pushes": pushes})
    result = cfg.run()
    assert viz.scene.has_pushes(result)
    span = result.t[-1] - result.t[0]
    viz.export_html(result, tmp_path / "warm.html", fps=30)
    low, high = 400, 1600
    grow = _peak_bytes(lambda: viz.export_html(result, tmp_path / "b.html", fps=high))
    grow -= _peak_bytes(lambda: viz.export_html(result, tmp_path / "a.html", fps=low))
    per_frame = grow / ((high - low) * span)
    assert 0 < per_frame <= HTML_FRAME_BYTES, per_frame


def test_check_fits_refuses_what_the_memory_cannot_hold(monkeypatch: pytest.MonkeyPatch) -> None:
    from hopperpin import ParameterError, memory

    monkeypatch.setattr(memory, "available_memory", lambda: 2_000_000_000)
    memory.check_fits(1.9e9, field="sim.duration", value=1e3, what="the log")
    with pytest.raises(ParameterError) as info:
        memory.check_fits(2.1e9, field="sim.duration", value=1e9, what="the log")
    assert info.value.field == "sim.duration" and info.value.value == 1e9
    assert str(info.value) == (
        "sim.duration = 1000000000.0: the log would need about 2.1 GB of memory, "
        "more than the 2 GB available"
    )
    monkeypatch.setattr(memory, "available_memory", lambda: None)
    memory.check_fits(1e30, field="x", value=1, what="it")  # cannot tell: let it try
    with pytest.raises(ParameterError, match="unboundedly many"):
        memory.check_fits(float("inf"), field="x", value=1, what="it")


def test_available_memory_is_a_plausible_size() -> None:
    from hopperpin.memory import available_memory

    free = available_memory()
    assert free is None or 10**6 < free < 10**15


def test_parameter_error_from_the_run_exits_2_in_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A size check inside the run (a ParameterError naming the field) is bad input, said of
    the option that set the field."""
    from hopperpin import ParameterError
    from hopperpin.run.scenarios import RunConfig

    def too_big(self: RunConfig, *args: object, **kwargs: object) -> None:
        raise ParameterError(
            "sim.duration = 1e9: the log would need about 5 TB of memory",
            field="sim.duration",
            value=1e9,
        )

    monkeypatch.setattr(RunConfig, "run", too_big)
    code = cli.main(["simulate", "--duration", "1e9", "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert err == [
        "hopperpin: error: --duration: sim.duration = 1e9: the log would need about 5 TB of memory"
    ]


def test_memory_error_is_one_line_not_a_traceback(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from hopperpin.run.scenarios import RunConfig

    def out_of_memory(self: RunConfig, *args: object, **kwargs: object) -> None:
        raise MemoryError("Unable to allocate 7.28 TiB for an array with shape (1000000000001,)")

    monkeypatch.setattr(RunConfig, "run", out_of_memory)
    code = cli.main(["simulate", "--duration", "1e9", "--out", str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("hopperpin: error: not enough memory: Unable")
    assert not (tmp_path / "o").exists()
