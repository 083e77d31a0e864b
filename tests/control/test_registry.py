"""A controller from outside the package: one file of the user's and one registration.

The user's file below is written to a temporary folder and imported from there, as a
user's own module would be; nothing in hopperpin is edited. The controller swings the
knee with a sine of a given amplitude and period, and keeps the start of its swing as
its memory, so that it restarts from a saved state where it left off.
"""

from __future__ import annotations

import importlib
import json
import math
import sys
import textwrap
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest

import hopperpin
from hopperpin import ConfigError, ParameterError, cli
from hopperpin.control.registry import (
    controller_kinds,
    get_controller_kind,
    register_controller,
    unregister_controller,
)

USER_FILE = textwrap.dedent(
    '''
    """A user's controller: a sine on the knee."""
    import math
    from dataclasses import dataclass

    import numpy as np

    import hopperpin


    @dataclass(frozen=True)
    class SwingParams:
        amplitude: float = 5.0  # [N m]
        period: float = 0.25  # [s]


    class Swing:
        def __init__(self, params):
            self.params = params
            self.start = 0.0

        def reset(self, t, q, v):
            self.start = t

        def compute(self, t, q, v):
            phase = 2.0 * math.pi * (t - self.start) / self.params.period
            return np.array([0.0, self.params.amplitude * math.sin(phase), 0.0])

        def memory(self):
            return {"start": self.start}

        def set_memory(self, memory):
            self.start = float(memory["start"])


    hopperpin.register_controller(
        "swing", lambda hopper, params: Swing(params), params=SwingParams,
        description="a sine on the knee",
    )
    '''
)


@pytest.fixture(scope="module")
def user_module(tmp_path_factory: pytest.TempPathFactory):
    folder = tmp_path_factory.mktemp("user")
    (folder / "swing_controller.py").write_text(USER_FILE, encoding="utf-8")
    sys.path.insert(0, str(folder))
    try:
        module = importlib.import_module("swing_controller")
        yield module
    finally:
        sys.path.remove(str(folder))
        sys.modules.pop("swing_controller", None)
        unregister_controller("swing")


def _expected_knee(t: np.ndarray, amplitude: float, period: float) -> np.ndarray:
    return amplitude * np.sin(2.0 * math.pi * t / period)


def test_a_registered_kind_runs_by_name_with_its_parameters(user_module) -> None:
    assert "swing" in controller_kinds()
    cfg = hopperpin.get_scenario("drop").with_overrides(
        {"controller_kind": "swing", "controller.amplitude": 2, "sim.duration": 0.2}
    )
    assert cfg.controller == user_module.SwingParams(amplitude=2.0)
    assert isinstance(cfg.controller.amplitude, float)  # an int given for a float
    result = cfg.run()
    assert result.record.controller == "Swing"
    assert result.record.controller_kind == "swing"
    assert result.record.config["controller"] == {"amplitude": 2.0, "period": 0.25}
    # The torques the engine applied are the user's law, sample by sample.
    np.testing.assert_array_equal(result.tau[1:, 0], 0.0)
    np.testing.assert_allclose(
        result.tau[1:, 1],
        _expected_knee(result.t[1:] - result.record.sim.dt, 2.0, 0.25),
        rtol=0,
        atol=1e-12,
    )


def test_wrong_parameters_are_refused_naming_them(user_module) -> None:
    cfg = hopperpin.get_scenario("drop").with_overrides({"controller_kind": "swing"})
    with pytest.raises(
        ParameterError, match=r"controller\.amplitud .*did you mean controller\.amplitude"
    ):
        cfg.with_overrides({"controller.amplitud": 1.0})
    with pytest.raises(ParameterError, match=r"controller\.amplitude = \"x\": must be a number"):
        cfg.with_overrides({"controller.amplitude": "x"})
    # The hopping controller's fields are not the swing's.
    with pytest.raises(ParameterError, match=r"controller\.flight_kp .*unknown field"):
        cfg.with_overrides({"controller.flight_kp": 3.0})
    with pytest.raises(ParameterError, match=r"controller_kind = \"swnig\".*did you mean swing"):
        cfg.with_overrides({"controller_kind": "swnig"})


def test_a_configuration_file_selects_it(user_module, tmp_path: Path) -> None:
    path = tmp_path / "swing.toml"
    path.write_text(
        'scenario = "drop"\ncontroller_kind = "swing"\n[controller]\namplitude = 1.5\n'
        "[sim]\nduration = 0.1\n",
        encoding="utf-8",
    )
    cfg = hopperpin.load_config(path)
    assert cfg.controller == user_module.SwingParams(amplitude=1.5)
    assert hopperpin.load_config(_dumped(cfg, tmp_path)) == cfg  # dump_config round trip
    path.write_text(
        'scenario = "drop"\ncontroller_kind = "swing"\n[controller]\namplitudee = 1.5\n',
        encoding="utf-8",
    )
    with pytest.raises(ConfigError, match=r"swing\.toml: controller\.amplitudee"):
        hopperpin.load_config(path)


def _dumped(cfg: hopperpin.RunConfig, folder: Path) -> Path:
    out = folder / "dumped.toml"
    out.write_text(hopperpin.dump_config(cfg), encoding="utf-8")
    return out


def test_the_command_line_sets_it(user_module, tmp_path: Path, capsys) -> None:
    out = tmp_path / "run"
    argv = ["simulate", "--scenario", "drop", "--set", "controller_kind=swing"]
    argv += ["--set", "controller.period=0.5", "--set", "sim.duration=0.1", "--out", str(out)]
    assert cli.main([*argv, "--no-figures", "--no-animation"]) == 0
    record = hopperpin.SimResult.load(out / "results.npz").record
    assert record.controller_kind == "swing" and record.config["controller"]["period"] == 0.5
    code = cli.main(
        [
            "simulate",
            "--scenario",
            "drop",
            "--set",
            "controller_kind=swing",
            "--set",
            "controller.perod=0.5",
            "--out",
            str(tmp_path / "bad"),
        ]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "controller.perod" in err[0] and "period" in err[0]


@pytest.mark.parametrize("workers", [0, 1])
def test_a_sweep_varies_its_parameters(user_module, tmp_path: Path, workers: int) -> None:
    spec = tmp_path / f"sweep{workers}.toml"
    spec.write_text(
        'scenario = "drop"\n[set]\ncontroller_kind = "swing"\n"sim.duration" = 0.1\n'
        '[grid]\n"controller.amplitude" = [1.0, 3.0]\n',
        encoding="utf-8",
    )
    result = hopperpin.run_sweep(
        hopperpin.load_sweep_spec(spec), out=tmp_path / f"out{workers}", workers=workers
    )
    assert [row["status"] for row in result.rows] == ["completed", "completed"]
    assert sorted(row["controller.amplitude"] for row in result.rows) == [1.0, 3.0]


def test_it_restarts_from_a_saved_state_where_it_left_off(user_module) -> None:
    """Steps from a saved state, its controller's memory restored, go on with the sine
    where it was: the torques are the whole run's law, on either engine. Without the
    memory the swing would start afresh at the saved time."""
    cfg = hopperpin.get_scenario("drop").with_overrides({"controller_kind": "swing"})
    hopper = cfg.load_model()
    for engine in ("reference", "compiled"):
        sim = hopperpin.Simulator(
            hopper, cfg.build_controller(hopper), cfg.ground, cfg.sim, engine=engine
        )
        sim.reset(np.array(cfg.initial.q), np.array(cfg.initial.v))
        for _ in range(300):
            assert sim.step()
        state = sim.state()
        assert state.controller == {"start": 0.0}, engine
        again = hopperpin.Simulator(
            hopper, cfg.build_controller(hopper), cfg.ground, cfg.sim, engine=engine
        )
        again.set_state(state)
        torques, times = [], []
        for _ in range(200):
            times.append(again.t)
            assert again.step()
            torques.append(again.tau[1])
        np.testing.assert_allclose(
            torques,
            _expected_knee(np.array(times), 5.0, 0.25),
            rtol=0,
            atol=1e-12,
            err_msg=engine,
        )


def test_memory_that_does_not_fit_is_refused(user_module) -> None:
    cfg = hopperpin.get_scenario("drop").with_overrides({"controller_kind": "zero"})
    hopper = cfg.load_model()
    for engine in ("reference", "compiled"):
        sim = hopperpin.Simulator(
            hopper, cfg.build_controller(hopper), cfg.ground, cfg.sim, engine=engine
        )
        sim.reset(np.array(cfg.initial.q))
        state = sim.state()
        with pytest.raises(ParameterError, match="keeps no memory"):
            sim.set_state(replace(state, controller={"start": 1.0}))


def test_a_kind_is_listed_and_a_bad_registration_is_refused() -> None:
    assert {"hopping", "hold", "zero"} <= set(controller_kinds())
    assert get_controller_kind("hopping").params is hopperpin.ControllerParams
    with pytest.raises(ParameterError, match="already registered"):
        register_controller("hopping", lambda hopper, params: None)
    with pytest.raises(ParameterError, match="identifier"):
        register_controller("not a name", lambda hopper, params: None)
    with pytest.raises(ParameterError, match="must be a dataclass"):
        register_controller("loose", lambda hopper, params: None, params=dict)

    @dataclass
    class Loose:
        gain: float = 1.0

    with pytest.raises(ParameterError, match="must be a frozen dataclass"):
        register_controller("loose", lambda hopper, params: None, params=Loose)
    with pytest.raises(ParameterError, match="shipped kind"):
        unregister_controller("zero")


def test_installed_packages_register_through_entry_points(tmp_path: Path) -> None:
    """A distribution on the path whose entry point in ``hopperpin.controllers`` registers
    a kind: a fresh interpreter lists it without importing the package's module first."""
    import subprocess

    (tmp_path / "plug.py").write_text(
        USER_FILE.replace('"swing"', '"plugged"') + "\ndef register():\n    pass\n",
        encoding="utf-8",
    )
    dist = tmp_path / "plug-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: plug\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[hopperpin.controllers]\nplug = plug:register\n")
    code = (
        "import json, hopperpin; from hopperpin.control.registry import controller_kinds;"
        "print(json.dumps(sorted(controller_kinds())))"
    )
    env = {**__import__("os").environ, "PYTHONPATH": str(tmp_path)}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    )
    assert "plugged" in json.loads(out.stdout.strip().splitlines()[-1])


def test_a_kind_that_regulates_no_speed_draws_no_desired_speed(tmp_path: Path) -> None:
    """The hold kind regulates no speed: its sweep's line plot has no desired-speed line
    (it once drew NaN for it), while the hopping kind's has one."""
    from hopperpin.figures.sweeps import sweep_figures

    for kind, lines in (("hold", 0), ("hopping", 1)):
        spec = tmp_path / f"{kind}.toml"
        spec.write_text(
            f'scenario = "drop"\n[set]\ncontroller_kind = "{kind}"\n"sim.duration" = 0.05\n'
            '[list]\n"ground.normal_damping" = [150.0, 200.0]\n',
            encoding="utf-8",
        )
        result = hopperpin.run_sweep(
            hopperpin.load_sweep_spec(spec), out=tmp_path / kind, workers=0
        )
        ax = sweep_figures(result)["sweep_lines"].axes[0]
        labels = [line.get_label() for line in ax.get_lines()]
        assert labels.count("desired speed") == lines, (kind, labels)
