"""The MJCF export: MuJoCo compiles it, and its rigid-body dynamics are Pinocchio's.

The model's mass matrix, bias forces and kinematics are computed by MuJoCo
from the exported file and compared with Pinocchio's on the URDF at random
configurations. The MuJoCo tests skip only when MuJoCo is not importable
(``pip install 'hopperpin[mujoco]'``; ``make`` and CI install it).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from hopperpin import HopperModel, ParameterError, cli
from hopperpin.io.mjcf import MujocoContact, foot_inverse_weight, to_mjcf, write_mjcf
from hopperpin.params import GroundParams

#: Two evaluations of the same rigid-body quantities in double precision.
RTOL_RIGID = 1e-10


@pytest.fixture(scope="module")
def mujoco():
    return pytest.importorskip(
        "mujoco", reason="MuJoCo is not installed (pip install 'hopperpin[mujoco]')"
    )


@pytest.fixture(scope="module")
def exported(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The file ``hopperpin export --mjcf`` writes."""
    path = tmp_path_factory.mktemp("mjcf") / "hopper.xml"
    assert cli.main(["export", "--mjcf", str(path)]) == 0
    return path


def test_mujoco_compiles_the_export_and_its_mass_matrix_is_pinocchios(
    mujoco, hopper: HopperModel, exported: Path
) -> None:
    m = mujoco.MjModel.from_xml_path(str(exported))
    d = mujoco.MjData(m)
    assert (m.nq, m.nv, m.nu) == (6, 6, 3)
    assert float(np.sum(m.body_mass)) == pytest.approx(hopper.total_mass, rel=1e-12)
    np.testing.assert_array_equal(m.opt.gravity, hopper.model.gravity.linear)
    data = hopper.create_data()
    rng = np.random.default_rng(16)
    configurations = [np.zeros(6), np.array([0, 0.5, 0, np.pi / 6, -np.pi / 3, np.pi / 6])]
    configurations += [rng.uniform(-2.0, 2.0, 6) for _ in range(10)]
    for q in configurations:
        v = rng.uniform(-3.0, 3.0, 6)
        d.qpos[:], d.qvel[:] = q, v
        mujoco.mj_forward(m, d)
        M = np.zeros((6, 6))
        mujoco.mj_fullM(m, d, M)
        M_pin = pin.crba(hopper.model, data, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        assert np.linalg.norm(M - M_pin) <= RTOL_RIGID * np.linalg.norm(M_pin), q
        nle = pin.nonLinearEffects(hopper.model, data, q, v)
        assert np.linalg.norm(d.qfrc_bias - nle) <= RTOL_RIGID * np.linalg.norm(nle), q
        pin.framesForwardKinematics(hopper.model, data, q)
        for name, fid in (("heel", hopper.heel_frame), ("toe", hopper.toe_frame)):
            np.testing.assert_allclose(
                d.site_xpos[m.site(name).id], data.oMf[fid].translation, atol=1e-13
            )


def test_foot_inverse_weight_is_mujocos(mujoco, hopper: HopperModel, exported: Path) -> None:
    """A_d, computed from Pinocchio without MuJoCo, is the compiled model's body_invweight0."""
    m = mujoco.MjModel.from_xml_path(str(exported))
    compiled = float(m.body_invweight0[m.body("foot").id, 0])
    assert foot_inverse_weight(hopper) == pytest.approx(compiled, rel=1e-10)


def test_ground_constants_are_mapped_into_the_contact(
    mujoco, hopper: HopperModel, tmp_path: Path
) -> None:
    """solref = -(1 - d) A_d (K_n, D_n): doubling K_n doubles the solver stiffness."""
    soft = mujoco.MjModel.from_xml_string(to_mjcf(hopper, GroundParams(normal_stiffness=2e4)))
    hard = mujoco.MjModel.from_xml_string(to_mjcf(hopper, GroundParams(normal_stiffness=4e4)))
    a_d, d = foot_inverse_weight(hopper), MujocoContact().impedance
    np.testing.assert_allclose(soft.pair_solref[:, 0], -2e4 * (1 - d) * a_d, rtol=1e-12)
    np.testing.assert_allclose(hard.pair_solref[:, 0], 2 * soft.pair_solref[:, 0], rtol=1e-12)
    np.testing.assert_allclose(soft.pair_friction[:, 0], GroundParams().friction_coefficient)


def test_export_needs_no_mujoco(hopper: HopperModel, tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco now fails
    path = write_mjcf(hopper, tmp_path / "h.xml", dt=2e-4)
    text = path.read_text(encoding="utf-8")
    assert text.startswith('<mujoco model="hopper">') and 'timestep="0.0002"' in text
    assert list(tmp_path.iterdir()) == [path]  # written atomically: no temporary file left


def test_export_takes_the_runs_ground_and_step(tmp_path: Path) -> None:
    path = tmp_path / "h.xml"
    settings = ["--set", "sim.dt=5e-5", "--set", "ground.friction_coefficient=0.5"]
    code = cli.main(["export", "--mjcf", str(path), "--scenario", "drop", *settings])
    assert code == 0
    text = path.read_text(encoding="utf-8")
    assert 'timestep="5e-05"' in text and 'friction="0.5 0.5' in text


def test_bad_export_input(hopper: HopperModel, tmp_path: Path, capsys) -> None:
    with pytest.raises(ParameterError, match="dt"):
        to_mjcf(hopper, dt=0.0)
    with pytest.raises(ParameterError, match="impedance"):
        MujocoContact(impedance=1.0)
    assert cli.main(["export"]) == 2  # --mjcf is required
    assert "--mjcf" in capsys.readouterr().err
