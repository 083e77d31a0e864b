"""Configuration files: the shipped examples, the format, and every kind of bad input."""

from __future__ import annotations

import dataclasses
import shutil
import textwrap
import warnings
from pathlib import Path

import pytest

import hopperpin.run.config
from hopperpin import ConfigError, ParameterError, StiffnessWarning, default_urdf_path
from hopperpin.params import ControllerParams, FlightPlan, GroundParams, SimParams
from hopperpin.run.config import dump_config, load_config
from hopperpin.run.fields import InitialState
from hopperpin.run.scenarios import SCENARIOS, RunConfig, get_scenario
from hopperpin.run.step_size import check_step_size, step_size_warning

CONFIGS = Path(__file__).resolve().parents[2] / "configs"

REGENERATE = (
    'regenerate it with: python -c "from hopperpin.run.config import dump_config; '
    "from hopperpin.run.scenarios import get_scenario; print(dump_config(get_scenario('{name}')))\""
)


def write(tmp_path: Path, text: str, name: str = "run.toml") -> Path:
    """Write a configuration file into tmp_path and return its path."""
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def load_error(path: Path) -> ConfigError:
    """The ConfigError that loading path raises."""
    with pytest.raises(ConfigError) as info:
        load_config(path)
    return info.value


# --------------------------------------------------------------------------- shipped files
@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_shipped_config_equals_its_scenario(name: str) -> None:
    cfg = load_config(CONFIGS / f"{name}.toml")
    expected = get_scenario(name)
    assert dataclasses.replace(cfg, name=expected.name) == expected, REGENERATE.format(name=name)
    assert cfg.name == name


def test_every_scenario_has_a_config_file() -> None:
    assert sorted(p.stem for p in CONFIGS.glob("*.toml")) == sorted(SCENARIOS)


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_dump_then_load_round_trips_each_scenario(tmp_path: Path, name: str) -> None:
    cfg = get_scenario(name)
    assert load_config(write(tmp_path, dump_config(cfg))) == cfg


def test_dump_then_load_round_trips_every_field_changed(tmp_path: Path) -> None:
    urdf = tmp_path / "robots" / "my hopper.urdf"
    urdf.parent.mkdir()
    shutil.copy(default_urdf_path(), urdf)
    cfg = RunConfig(
        name='odd "name" \\ with\ttab, newline\n, DEL \x7f, unicode é ☃ 🦘',
        controller_kind="zero",
        model_path=str(urdf),
        ground=GroundParams(
            normal_stiffness=12345.678,
            normal_damping=1e-3,
            tangential_stiffness=1e-3,
            tangential_damping=7.0,
            friction_coefficient=1.25,
        ),
        controller=ControllerParams(
            desired_speed=-0.3, height_control=False, apex_height=0.7, flight_kp=1e-12
        ),
        flight_plan=FlightPlan(
            swing_fraction=0.1, retraction=0.0, min_swing_time=1e-5, rearm_height=0.02
        ),
        sim=SimParams(
            dt=2.5e-5,
            control_period=7 * 2.5e-5,
            duration=1e-3,
            log_every=3,
            fall_hip_height=-1.0,
            fall_body_tilt=3.0,
        ),
        initial=InitialState(q=(0.1, 0.2, -0.3, 1e-300, -0.0, 5.0), v=(1, 2, 3, 4, 5, 6)),
    )
    text = dump_config(cfg)
    assert load_config(write(tmp_path, text)) == cfg
    # Written anywhere else, it reads the same (the model path is absolute).
    other = tmp_path / "elsewhere"
    other.mkdir()
    assert load_config(write(other, text)) == cfg


def test_dump_writes_a_relative_model_path_as_absolute(tmp_path: Path, monkeypatch) -> None:
    shutil.copy(default_urdf_path(), tmp_path / "h.urdf")
    monkeypatch.chdir(tmp_path)
    cfg = RunConfig(model_path="h.urdf")
    (tmp_path / "sub").mkdir()
    loaded = load_config(write(tmp_path / "sub", dump_config(cfg)))
    assert Path(loaded.model_path) == (tmp_path / "h.urdf").resolve()


# --------------------------------------------------------------------------- the format
def test_empty_file_is_the_paper_scenario_named_after_the_file(tmp_path: Path) -> None:
    cfg = load_config(write(tmp_path, "", "my_run.toml"))
    assert cfg == dataclasses.replace(get_scenario("paper"), name="my_run")


def test_overrides_apply_on_the_base_scenario(tmp_path: Path) -> None:
    path = write(
        tmp_path,
        """
scenario = "drop"
name = "softer drop"

[ground]
normal_stiffness = 20000      # an integer where a float belongs is fine

[sim]
log_every = 5
""",
    )
    cfg = load_config(path)
    base = get_scenario("drop")
    assert cfg.name == "softer drop"
    assert cfg.controller_kind == "hold"
    assert cfg.ground == dataclasses.replace(base.ground, normal_stiffness=20000.0)
    assert isinstance(cfg.ground.normal_stiffness, float)
    assert cfg.sim == dataclasses.replace(base.sim, log_every=5)
    assert cfg.controller == base.controller
    assert cfg.initial == base.initial


def test_controller_kind_and_its_short_form(tmp_path: Path) -> None:
    assert load_config(write(tmp_path, 'controller_kind = "zero"\n')).controller_kind == "zero"
    assert load_config(write(tmp_path, 'controller = "hold"\n')).controller_kind == "hold"
    err = load_error(write(tmp_path, 'controller = "hold"\ncontroller_kind = "zero"\n'))
    assert err.field == "controller"


def test_control_period_gives_the_decimation(tmp_path: Path) -> None:
    cfg = load_config(write(tmp_path, "[sim]\ndt = 1e-4\ncontrol_period = 3e-4\n"))
    assert cfg.sim.control_period == 3e-4
    assert cfg.sim.control_decimation == 3  # 3e-4 / 1e-4 = 2.9999999999999996
    cfg = load_config(write(tmp_path, "[sim]\ncontrol_period = 0.001\n"))  # dt of the base
    assert cfg.sim.control_decimation == 10
    # The shipped scenarios run their controllers at 10 kHz; a bare SimParams every step.
    assert load_config(write(tmp_path, "")).sim.control_period == 1e-4
    assert SimParams().control_period is None


@pytest.mark.parametrize("period", ["1.5e-4", "5e-5", "1.0000001e-3"])
def test_control_period_must_be_a_whole_multiple_of_dt(tmp_path: Path, period: str) -> None:
    err = load_error(write(tmp_path, f"[sim]\ndt = 1e-4\ncontrol_period = {period}\n"))
    assert err.field == "sim.control_period"
    assert err.value == float(period)
    assert "whole multiple of dt = 0.0001 s" in str(err)


def test_control_decimation_is_refused_for_control_period(tmp_path: Path) -> None:
    err = load_error(write(tmp_path, "[sim]\ncontrol_decimation = 10\n"))
    assert err.field == "sim.control_decimation"
    assert "give sim.control_period" in str(err)


def test_relative_model_path_is_resolved_against_the_file(tmp_path: Path, monkeypatch) -> None:
    (tmp_path / "robots").mkdir()
    (tmp_path / "runs").mkdir()
    shutil.copy(default_urdf_path(), tmp_path / "robots" / "hopper.urdf")
    path = write(tmp_path / "runs", '[model]\npath = "../robots/hopper.urdf"\n')
    monkeypatch.chdir(tmp_path / "robots")  # the current folder plays no part
    cfg = load_config(path)
    assert Path(cfg.model_path) == (tmp_path / "robots" / "hopper.urdf").resolve()
    assert cfg.load_model().nq == 6


def test_loaded_config_runs(tmp_path: Path) -> None:
    path = write(tmp_path, 'scenario = "drop"\n[sim]\nduration = 0.05\n')
    result = load_config(path).run()
    assert result.status == "completed"
    assert result.record.scenario == "run"


# --------------------------------------------------------------------------- stiffness warning
def test_default_step_gives_no_warning(tmp_path: Path) -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for name in SCENARIOS:
            load_config(CONFIGS / f"{name}.toml")


@pytest.mark.parametrize(
    ("text", "culprit"),
    [
        # 1e-3 * sqrt(1e5 / 0.3) = 0.58
        ("[sim]\ndt = 1e-3\ncontrol_period = 1e-3\n", "sqrt(K_t / m_foot)"),
        ("[ground]\nnormal_stiffness = 1e8\n", "sqrt(K_n / m_foot)"),
        ("[ground]\nnormal_damping = 1e4\n", "D_n / m_foot"),  # 1e-4 * 1e4 / 0.3 = 3.3
        ("[ground]\ntangential_damping = 5e3\n", "D_t / m_foot"),
    ],
)
def test_too_large_a_step_warns(tmp_path: Path, text: str, culprit: str) -> None:
    with pytest.warns(StiffnessWarning, match="too large") as record:
        load_config(write(tmp_path, text))
    message = str(record[0].message)
    assert culprit in message
    assert "use sim.dt <=" in message
    assert record[0].filename == __file__  # points at the caller


def test_check_step_size_on_a_run_config(hopper) -> None:
    cfg = get_scenario("paper")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_step_size(cfg)
        check_step_size(cfg, hopper)
    fast = cfg.with_changes(sim=dataclasses.replace(cfg.sim, dt=0.01, control_period=0.01))
    with pytest.warns(StiffnessWarning, match=r"^sim.dt = 0.01 s .*unstable above 2") as record:
        check_step_size(fast, hopper)
    assert record[0].filename == __file__


def test_warning_threshold(tmp_path: Path) -> None:
    # dt * sqrt(K_n / m_foot) just under and just over 0.5, m_foot = 0.3 kg, dt = 1e-4.
    k_at_limit = 0.3 * (0.5 / 1e-4) ** 2
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        load_config(write(tmp_path, f"[ground]\nnormal_stiffness = {0.99 * k_at_limit!r}\n"))
    with pytest.warns(StiffnessWarning):
        load_config(write(tmp_path, f"[ground]\nnormal_stiffness = {1.01 * k_at_limit!r}\n"))


# --------------------------------------------------------------------------- bad files
def test_error_names_file_field_and_value(tmp_path: Path) -> None:
    path = write(tmp_path, "[ground]\nnormal_stiffness = -5.0\n", "x.toml")
    err = load_error(path)
    assert str(err) == f"{path}: ground.normal_stiffness = -5.0: must be >= 0.0 [N/m]"
    assert err.path == str(path)
    assert err.field == "ground.normal_stiffness"
    assert err.value == -5.0
    assert isinstance(err, ParameterError)
    assert isinstance(err, ValueError)


@pytest.mark.parametrize(
    ("text", "field", "words"),
    [
        ('[ground]\nnormal_stiffness = "5e4"\n', "ground.normal_stiffness", "must be a number"),
        ("[ground]\nnormal_stiffness = true\n", "ground.normal_stiffness", "not a boolean"),
        ("[ground]\nnormal_stiffness = [1.0]\n", "ground.normal_stiffness", "not an array"),
        ("[ground]\nnormal_stiffness = nan\n", "ground.normal_stiffness", "finite"),
        ("[ground]\nnormal_damping = 0.0\n", "ground.normal_damping", "must be > 0.0"),
        ("[ground]\nfriction_coefficient = -inf\n", "ground.friction_coefficient", "finite"),
        ("[controller]\nheight_control = 1\n", "controller.height_control", "boolean"),
        ("[controller]\ndesired_speed = false\n", "controller.desired_speed", "boolean"),
        ("[controller]\nleg_rest_length = 0\n", "controller.leg_rest_length", "> 0.0"),
        ("[flight_plan]\nswing_fraction = 0.0\n", "flight_plan.swing_fraction", "> 0.0"),
        ("[flight_plan]\nswing_fraction = 2\n", "flight_plan.swing_fraction", "<= 1.0"),
        ("[flight_plan]\nmin_swing_time = 0\n", "flight_plan.min_swing_time", "> 0.0"),
        ('[flight_plan]\nretraction = "a"\n', "flight_plan.retraction", "a string"),
        ("[sim]\ndt = -1e-4\n", "sim.dt", "must be > 0.0 [s]"),
        ("[sim]\nlog_every = 10.0\n", "sim.log_every", "must be an integer"),
        ("[sim]\ncontrol_decimation = 0\n", "sim.control_decimation", "no longer a field"),
        ("[sim]\ncontrol_period = -1e-3\n", "sim.control_period", "> 0.0"),
        ('[sim]\nintegrator = "rk4"\n', "sim.integrator", "semi_implicit_euler"),
        ("[sim]\nintegrator = 4\n", "sim.integrator", "must be a string"),
        ("[initial]\nq = [0, 0.5, 0]\n", "initial.q", "6 numbers"),
        ("[initial]\nv = [0, 0, 0, 0, 0, true]\n", "initial.v", "element 5"),
        ("[initial]\nq = 0.5\n", "initial.q", "not a float"),
        ("[initial]\nv = [0, 0, 0, 0, inf, 0]\n", "initial.v", "not finite"),
        ("[model]\npath = 3\n", "model.path", "must be a string"),
        ('[model]\npath = ""\n', "model.path", "URDF"),
        ('[model]\npath = "nowhere.urdf"\n', "model.path", "not found"),
        ('scenario = "dorp"\n', "scenario", "did you mean drop?"),
        ("scenario = 1\n", "scenario", "must be a string"),
        ('controller_kind = "hop"\n', "controller_kind", "did you mean hopping?"),
        ("name = 3\n", "name", "must be a string"),
        ("ground = 3\n", "ground", "must be a table"),
        (
            "[ground]\nnormal_stifness = 5e4\n",
            "ground.normal_stifness",
            "unknown field of ground; did you mean ground.normal_stiffness?",
        ),
        (
            "[sim]\ncontrol_periode = 1e-3\n",
            "sim.control_periode",
            "did you mean sim.control_period?",
        ),
        ("[grond]\nnormal_stiffness = 5e4\n", "grond", "unknown table; did you mean [ground]?"),
        ("[flightplan]\nretraction = 0.1\n", "flightplan", "did you mean [flight_plan]?"),
        ("[ground.extra]\nx = 1\n", "ground.extra", "unknown field of ground"),
        ('senario = "drop"\n', "senario", "unknown top-level key; did you mean scenario?"),
        ("zzz = 1\n", "zzz", "known: scenario, name, controller_kind"),
    ],
)
def test_bad_field_is_a_config_error_naming_it(
    tmp_path: Path, text: str, field: str, words: str
) -> None:
    path = write(tmp_path, text)
    err = load_error(path)
    assert err.field == field
    assert str(err).startswith(f"{path}: {field} = ")
    assert words in str(err)
    assert err.path == str(path)


def test_huge_integer_for_a_float(tmp_path: Path) -> None:
    err = load_error(write(tmp_path, "[ground]\nnormal_stiffness = 1" + "0" * 400 + "\n"))
    assert err.field == "ground.normal_stiffness"
    assert "too large" in str(err)
    assert len(str(err)) < 300  # the value is abbreviated


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "absent.toml"
    err = load_error(path)
    assert str(err) == f"{path}: no such configuration file"
    assert err.path == str(path)
    assert err.field is None


def test_directory_is_not_a_config(tmp_path: Path) -> None:
    assert "directory" in str(load_error(tmp_path))


def test_malformed_toml_names_the_line(tmp_path: Path) -> None:
    path = write(tmp_path, "[ground]\nnormal_stiffness = 5e4\nnormal_damping = = 3\n")
    err = load_error(path)
    assert str(err).startswith(f"{path}: line 3")
    assert "invalid TOML" in str(err)


def test_duplicate_table_is_malformed_toml(tmp_path: Path) -> None:
    err = load_error(write(tmp_path, "[sim]\ndt = 1e-4\n[sim]\nduration = 1.0\n"))
    assert "line 3" in str(err)


def test_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "latin1.toml"
    path.write_bytes('name = "caf\xe9"\n'.encode("latin-1"))
    assert "UTF-8" in str(load_error(path))


def test_module_docstring_example_loads(tmp_path: Path) -> None:
    doc = hopperpin.run.config.__doc__
    example = textwrap.dedent(doc.split("::\n\n", 1)[1].split("\n\nThe tables", 1)[0])
    (tmp_path / "urdf").mkdir()
    (tmp_path / "configs").mkdir()
    shutil.copy(default_urdf_path(), tmp_path / "urdf" / "hopper.urdf")
    cfg = load_config(write(tmp_path / "configs", example))
    assert cfg.name == "soft_ground"
    assert cfg.ground.normal_stiffness == 2.0e4
    assert cfg.sim.control_decimation == 10
    assert Path(cfg.model_path) == (tmp_path / "urdf" / "hopper.urdf").resolve()


# --------------------------------------------------------------------------- built in code
@pytest.mark.parametrize(
    ("cls", "field", "value", "words"),
    [
        (FlightPlan, "landing_match", 1.0, "must be <= 0.95"),
        (FlightPlan, "swing_fraction", 0.0, "must be > 0.0"),
        (FlightPlan, "retraction", -0.01, "must be >= 0.0"),
        (FlightPlan, "landing_time", float("nan"), "must be finite"),
        (FlightPlan, "min_swing_time", "0.1", "must be a number"),
        (ControllerParams, "spring_preload", -1.0, "must be >= 0.0"),
        (ControllerParams, "zmp_split", 1.5, "must be <= 1.0"),
    ],
)
def test_parameters_are_validated_when_built(cls, field, value, words) -> None:
    """A parameter object built in code checks itself, as one read from a file does: the
    error names the class, the field and the value."""
    with pytest.raises(ParameterError, match=words) as info:
        cls(**{field: value})
    assert info.value.field == field
    assert f"{cls.__name__}.{field}" in str(info.value)
    assert info.value.value is value
    assert str(value) in str(info.value)


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("[flight_plan]\nlanding_match = 0.96\n", "flight_plan.landing_match"),
        ("[controller]\nzmp_split = 1.01\n", "controller.zmp_split"),
    ],
)
def test_config_rejects_values_above_a_fields_maximum(tmp_path: Path, text: str, field: str):
    err = load_error(write(tmp_path, text))
    assert err.field == field
    assert "must be <=" in str(err)


@pytest.mark.parametrize(("dt", "warned"), [(1.0e-4, False), (1.25e-4, True)])
def test_foot_pitch_warning_marks_where_the_foot_starts_to_chatter(dt: float, warned: bool) -> None:
    """The drop with the ankle damped at K_d = 10, on the midpoint step: at 1e-4 s it lands
    and rests with the events of a step 4 times finer, unwarned; at 1.25e-4 s the foot pitch
    mode is unstable and the foot chatters, and the warning names that mode (it starts at
    1.06e-4 s, inside the measured limit of 1.1e-4 to 1.25e-4 s)."""
    base = get_scenario("drop").with_overrides({"controller.flight_kd": 10.0, "sim.duration": 1.0})
    fine = base.with_overrides({"sim.dt": 2.5e-5, "sim.control_period": 2.5e-5}).run()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", StiffnessWarning)
        cfg = base.with_overrides({"sim.dt": dt, "sim.control_period": dt})
    assert len(caught) == warned  # with_overrides checks the new step itself
    if warned:
        assert caught[0].filename == __file__  # the warning points at the caller's line
    message = step_size_warning(cfg)
    assert (message is not None) == warned
    if warned:
        assert "foot pitch mode" in message
    run = cfg.run()
    chatters = len(run.events) > 10 * len(fine.events)
    assert chatters == warned, (len(run.events), len(fine.events))
