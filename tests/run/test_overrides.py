"""One override mechanism: dotted field names, shared by the Python API, files and the CLI."""

from __future__ import annotations

import dataclasses
import json
import warnings
from pathlib import Path

import pytest

from hopperpin import ConfigError, ParameterError, StiffnessWarning, cli
from hopperpin.cli.common import InputError, parse_set
from hopperpin.params import ControllerParams, FlightPlan, GroundParams, GroundProfile, SimParams
from hopperpin.run.config import load_config
from hopperpin.run.fields import InitialState
from hopperpin.run.scenarios import RunConfig, get_scenario

BARE = ("--no-figures", "--no-animation", "--quiet")


def no_warnings(call, *args, **kwargs):
    """call(*args, **kwargs), failing on any warning."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return call(*args, **kwargs)


# --------------------------------------------------------------------------- the API
def test_every_field_has_a_dotted_name() -> None:
    expected = ["name", "controller_kind", "model.path"]
    for group, cls in (
        ("ground", GroundParams),
        ("ground.profile", GroundProfile),
        ("controller", ControllerParams),
        ("flight_plan", FlightPlan),
        ("sim", SimParams),
        ("initial", InitialState),
    ):
        expected += [f"{group}.{f.name}" for f in dataclasses.fields(cls) if f.name != "profile"]
    assert list(RunConfig.field_names()) == [*expected, "pushes"]


def test_overrides_set_fields_in_every_group(tmp_path: Path) -> None:
    base = get_scenario("paper")
    cfg = no_warnings(
        base.with_overrides,
        {
            "name": "mine",
            "controller_kind": "hold",
            "sim.duration": 3,
            "controller.desired_speed": 0.5,
            "ground.normal_stiffness": 20000,
            "flight_plan.retraction": 0.04,
            "initial.q": [0, 0.6, 0, 0.5, -1, 0.5],
        },
    )
    assert cfg == dataclasses.replace(
        base,
        name="mine",
        controller_kind="hold",
        sim=dataclasses.replace(base.sim, duration=3.0),
        controller=dataclasses.replace(base.controller, desired_speed=0.5),
        ground=dataclasses.replace(base.ground, normal_stiffness=20000.0),
        flight_plan=dataclasses.replace(base.flight_plan, retraction=0.04),
        initial=InitialState(q=(0.0, 0.6, 0.0, 0.5, -1.0, 0.5)),
    )
    assert isinstance(cfg.sim.duration, float)  # an int where a float belongs, stored as a float
    assert isinstance(cfg.ground.normal_stiffness, float)
    assert base == get_scenario("paper")  # unchanged
    assert base.with_overrides({}) == base


def test_model_path_override_is_loaded(tmp_path: Path) -> None:
    from hopperpin import default_urdf_path

    cfg = get_scenario("drop").with_overrides({"model.path": str(default_urdf_path())})
    assert cfg.model_path == str(default_urdf_path())
    with pytest.raises(ParameterError) as info:
        get_scenario("drop").with_overrides({"model.path": str(tmp_path / "none.urdf")})
    assert info.value.field == "model.path"
    assert "cannot load the model" in str(info.value)


@pytest.mark.parametrize(
    ("name", "value", "words"),
    [
        ("sim.duration", True, "must be a number [s], not a boolean"),
        ("sim.duration", "3", "must be a number [s], not a string"),
        ("sim.duration", -1.0, "must be > 0.0 [s]"),
        ("sim.log_every", 2.0, "must be an integer"),
        ("sim.integrator", "rk4", "must be one of semi_implicit_euler"),
        ("ground.normal_stiffness", 10**400, "too large for a float"),
        ("controller.height_control", 1, "must be a boolean"),
        ("flight_plan.landing_match", 0.99, "must be <= 0.95"),
        ("initial.q", [0, 1], "6 numbers"),
        ("initial.v", [0, 0, 0, 0, 0, float("nan")], "element 5 (theta3) is not finite"),
        ("controller_kind", "hop", "did you mean hopping?"),
        ("name", 7, "must be a string"),
        ("model.path", "", "must name a URDF file"),
        ("sim.durration", 3.0, "unknown field of sim; did you mean sim.duration?"),
        ("grund.normal_stiffness", 1.0, "did you mean ground.normal_stiffness?"),
        ("ground", 1.0, "a group of fields"),
        ("sim.control_decimation", 10, "give sim.control_period"),
    ],
)
def test_bad_override_names_the_dotted_field_and_value(name: str, value, words: str) -> None:
    with pytest.raises(ParameterError) as info:
        get_scenario("paper").with_overrides({name: value})
    err = info.value
    assert not isinstance(err, ConfigError)
    assert err.field == name
    assert err.value is value
    assert str(err).startswith(f"{name} = ")
    assert words in str(err)
    assert words in err.reason


def test_source_makes_the_error_a_config_error_naming_it() -> None:
    with pytest.raises(ConfigError) as info:
        get_scenario("paper").with_overrides({"sim.dt": 0}, source="runs/a.toml")
    assert info.value.path == "runs/a.toml"
    assert info.value.field == "sim.dt"
    assert str(info.value) == "runs/a.toml: sim.dt = 0: must be > 0.0 [s]"


# --------------------------------------------------------------------------- control period
def test_control_period_is_kept_in_seconds_when_dt_changes() -> None:
    cfg = get_scenario("paper").with_overrides({"sim.control_period": 1e-3})
    assert cfg.sim.control_decimation == 10
    finer = cfg.with_overrides({"sim.dt": 5e-5})
    assert finer.sim.control_period == 1e-3
    assert finer.sim.control_decimation == 20
    assert dataclasses.replace(cfg.sim, dt=2.5e-4).control_decimation == 4
    with pytest.raises(ParameterError) as info:
        cfg.with_overrides({"sim.dt": 3e-4})
    # The step is what changed: the error names it, and the rate it must divide.
    assert info.value.field == "sim.dt"
    assert "does not divide sim.control_period = 0.001 s" in str(info.value)
    with pytest.raises(ParameterError) as info:
        cfg.with_overrides({"sim.dt": 3e-4, "sim.control_period": 1e-3})
    assert info.value.field == "sim.control_period"
    assert "whole multiple of dt = 0.0003 s" in str(info.value)
    with pytest.raises(ParameterError) as info:
        dataclasses.replace(cfg.sim, dt=3e-4)
    assert info.value.field == "control_period"


def test_control_period_none_runs_the_controller_every_step() -> None:
    assert SimParams().control_period is None
    assert SimParams().control_decimation == 1
    assert SimParams(dt=1e-4, control_period=1e-4).control_decimation == 1
    # Within a relative 1e-9 of a multiple: accepted; beyond: refused.
    assert SimParams(dt=1e-4, control_period=3e-4 * (1 + 5e-10)).control_decimation == 3
    with pytest.raises(ParameterError, match="control_period"):
        SimParams(dt=1e-4, control_period=3e-4 * (1 + 5e-9))
    for bad in (0.0, -1e-3, 5e-5):  # not positive, or shorter than dt
        with pytest.raises(ParameterError) as info:
            SimParams(dt=1e-4, control_period=bad)
        assert info.value.field == "control_period"
        assert repr(bad) in str(info.value)


def test_controller_is_held_over_the_control_period() -> None:
    """With a 1 ms control period the torques change only every 10th step."""
    cfg = get_scenario("drop").with_overrides(
        {"sim.duration": 0.05, "sim.log_every": 1, "sim.control_period": 1e-3}
    )
    tau = cfg.run().tau[1:]  # sample k holds the torques of the step ending at t[k]
    changes = [k for k in range(1, len(tau)) if (tau[k] != tau[k - 1]).any()]
    assert changes, "the controller never changed its torques"
    assert all(k % 10 == 0 for k in changes), changes


# --------------------------------------------------------------------------- step size
def test_a_large_step_warns_wherever_it_comes_from(tmp_path: Path) -> None:
    cfg = get_scenario("paper")
    slow = {"sim.dt": 0.01, "sim.control_period": 0.01}
    with pytest.warns(StiffnessWarning, match=r"^sim.dt = 0.01 s .*use sim.dt <=") as record:
        cfg.with_overrides(slow)
    assert record[0].filename == __file__  # points at the caller, not into hopperpin
    with pytest.warns(StiffnessWarning, match="K_n"):
        cfg.with_overrides({"ground.normal_stiffness": 1e8})
    path = tmp_path / "big.toml"
    path.write_text("[sim]\ndt = 0.01\ncontrol_period = 0.01\n", encoding="utf-8")
    with pytest.warns(StiffnessWarning, match=f"^{path}: sim.dt = 0.01 s") as record:
        load_config(path)
    assert record[0].filename == __file__
    # Fields the check does not depend on give no warning, nor does the implicit integrator.
    no_warnings(cfg.with_overrides, {"sim.duration": 1.0})
    no_warnings(cfg.with_overrides, {**slow, "sim.integrator": "linearly_implicit_euler"})


# --------------------------------------------------------------------------- files and flags agree
@pytest.mark.parametrize(
    ("toml", "option", "setting", "field", "reason"),
    [
        ("[sim]\ndt = -1e-4\n", ["--dt", "-1e-4"], "sim.dt=-1e-4", "sim.dt", "must be > 0.0 [s]"),
        (
            "[sim]\nduration = true\n",
            None,
            "sim.duration=true",
            "sim.duration",
            "must be a number [s], not a boolean",
        ),
        (
            '[sim]\nintegrator = "rk"\n',
            None,
            'sim.integrator="rk"',
            "sim.integrator",
            "must be one of semi_implicit_euler, linearly_implicit_euler",
        ),
        (
            "[controller]\ndesired_sped = 1.0\n",
            None,
            "controller.desired_sped=1.0",
            "controller.desired_sped",
            "did you mean controller.desired_speed?",
        ),
    ],
)
def test_file_api_and_command_line_give_the_same_error(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    toml: str,
    option: list[str] | None,
    setting: str,
    field: str,
    reason: str,
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(toml, encoding="utf-8")
    with pytest.raises(ConfigError) as from_file:
        load_config(path)
    name, value = parse_set(setting)
    with pytest.raises(ParameterError) as from_api:
        get_scenario("paper").with_overrides({name: value})
    assert from_file.value.field == from_api.value.field == field
    assert reason in from_file.value.reason
    assert from_file.value.reason == from_api.value.reason
    runs = [["--config", str(path)], ["--set", setting]] + ([option] if option else [])
    for args in runs:
        code = cli.main(["simulate", *args, "--out", str(tmp_path / "o"), *BARE])
        err = capsys.readouterr().err
        assert code == 2, args
        assert len(err.strip().splitlines()) == 1, err
        assert field in err and reason in err, err
        assert not (tmp_path / "o").exists()


def test_set_reads_toml_literals_and_falls_back_to_strings() -> None:
    assert parse_set("sim.dt=1e-4") == ("sim.dt", 1e-4)
    assert parse_set("sim.log_every = 5") == ("sim.log_every", 5)
    assert parse_set("controller.zmp_control=false") == ("controller.zmp_control", False)
    assert parse_set("initial.q=[0, 0.5, 0, 1, -2, 1]") == ("initial.q", [0, 0.5, 0, 1, -2, 1])
    assert parse_set('name="a b"') == ("name", "a b")
    assert parse_set("name=a b") == ("name", "a b")
    assert parse_set("sim.integrator=linearly_implicit_euler") == (
        "sim.integrator",
        "linearly_implicit_euler",
    )
    assert parse_set("name=x\ny = 2") == ("name", "x\ny = 2")  # one literal only
    for bad in ("sim.dt", "=3"):
        with pytest.raises(InputError, match="FIELD=VALUE"):
            parse_set(bad)


def test_options_and_set_apply_over_a_file(tmp_path: Path) -> None:
    path = tmp_path / "run.toml"
    path.write_text(
        'scenario = "drop"\n[sim]\ndt = 1e-4\ncontrol_period = 1e-3\nduration = 1.0\n',
        encoding="utf-8",
    )
    out = tmp_path / "o"
    code = cli.main(
        [
            "simulate",
            "--config",
            str(path),
            "--dt",
            "5e-5",
            "--duration",
            "0.02",
            "--set",
            "ground.normal_stiffness=4e4",
            "--set",
            "sim.log_every=4",
            "--out",
            str(out),
            *BARE,
        ]
    )
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "completed"
    from hopperpin.engine.results import SimResult

    record = SimResult.load(out / "results.npz").record
    sim = record.config["sim"]
    assert sim["dt"] == 5e-5
    assert sim["control_period"] == 1e-3  # the file's period, in seconds, kept
    assert sim["duration"] == 0.02 and sim["log_every"] == 4
    assert record.ground.normal_stiffness == 4e4


def test_dt_not_dividing_the_files_control_period_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "run.toml"
    path.write_text("[sim]\ncontrol_period = 1e-3\n", encoding="utf-8")
    code = cli.main(["simulate", "--config", str(path), "--dt", "3e-4", *BARE])
    err = capsys.readouterr().err
    assert code == 2
    assert "sim.dt = 0.0003" in err and "does not divide sim.control_period = 0.001" in err
    assert "--dt" in err


def test_two_options_for_one_field_are_refused(capsys: pytest.CaptureFixture[str]) -> None:
    code = cli.main(["simulate", "--dt", "1e-4", "--set", "sim.dt=2e-4", *BARE])
    assert code == 2
    assert "sim.dt is already set by --dt" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("toml", "args", "warned"),
    [
        ("", ["--dt", "2e-3"], True),  # the flag's step is checked
        ("[sim]\ndt = 2e-3\n", [], True),  # the file's
        ("[sim]\ndt = 2e-3\n", ["--dt", "1e-4"], False),  # the final step only
        ("", ["--set", "ground.normal_stiffness=1e9"], True),
        ("", ["--dt", "2e-3", "--integrator", "linearly_implicit_euler"], False),
    ],
)
def test_step_check_runs_once_on_the_final_configuration(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], toml: str, args: list[str], warned: bool
) -> None:
    path = tmp_path / "run.toml"
    # The controller at 500 Hz, so that the steps tried here divide its period.
    path.write_text(
        'scenario = "drop"\n[sim]\ncontrol_period = 2e-3\n' + toml.replace("[sim]\n", ""),
        encoding="utf-8",
    )
    argv = ["simulate", "--config", str(path), "--duration", "0.01", *args]
    code = cli.main([*argv, "--out", str(tmp_path / "o"), "--no-figures", "--no-animation"])
    assert code in (0, 1)
    err = capsys.readouterr().err.strip().splitlines()
    lines = [line for line in err if "too large" in line]
    if warned:
        assert len(lines) == 1, err
        assert lines[0].startswith("hopperpin: warning: sim.dt = ")
        assert "Warning" not in lines[0] and "warnings.warn" not in "\n".join(err)
    else:
        assert lines == []


# --------------------------------------------------------------------------- elements
def test_elements_of_array_fields_are_set_and_read_by_index() -> None:
    """``initial.q[1]``, ``ground.profile.steps[0][1]``, ``pushes[0].force[0]``: the array
    changed in that element only, checked whole as if given whole."""
    push = get_scenario("push")
    cfg = no_warnings(
        push.with_overrides,
        {"pushes[0].force[0]": 80, "pushes[2].phase": "flight", "initial.q[1]": 0.6},
    )
    assert cfg.pushes[0] == dataclasses.replace(push.pushes[0], force=(80.0, 0.0))
    assert cfg.pushes[1] == push.pushes[1]
    assert cfg.pushes[2] == dataclasses.replace(push.pushes[2], phase="flight")
    assert cfg.initial.q == (push.initial.q[0], 0.6, *push.initial.q[2:])
    assert cfg.value_of("pushes[0].force[0]") == 80.0
    assert cfg.value_of("initial.q[1]") == 0.6
    steps = get_scenario("step_up").with_overrides({"ground.profile.steps[0][1]": -0.02})
    assert steps.ground.profile.steps == ((2.5, -0.02),)


@pytest.mark.parametrize(
    ("name", "value", "reason"),
    [
        ("pushes[3].force[0]", 1.0, "index 3 is out of range: there are 3"),
        ("pushes[0].forse[0]", 1.0, "has no field forse; did you mean force?"),
        ("pushes[0].duration", -1.0, "must be > 0.0 [s]"),
        ("initial.q[6]", 1.0, "index 6 is out of range: there are 6"),
        ("initial.q[1]", "high", "element 1 (z) is a string"),
        ("pushes[0]x", 1.0, "an element is named by its indices"),
        ("pushs[0].hop", 2, "unknown field; did you mean pushes?"),
    ],
)
def test_bad_elements_are_refused_naming_them(name: str, value, reason: str) -> None:
    with pytest.raises(ParameterError) as info:
        get_scenario("push").with_overrides({name: value})
    assert info.value.field in (name, "pushes[0].duration")
    assert str(info.value).startswith(f"{name} = ")
    assert reason in str(info.value)
