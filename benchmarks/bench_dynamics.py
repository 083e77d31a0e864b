"""Each :mod:`hopperpin.robot.dynamics` wrapper against the raw Pinocchio calls it makes.

The "raw" side of each pair is the Pinocchio algorithm(s) the wrapper calls
and the accessors that read the wanted numbers out of ``pin.Data``, with
nothing else: no copies, no index arrays, no new numpy arrays. The ratio
wrapper / raw is therefore the price of the wrapper's value semantics and
planar slicing (these functions serve the derived channels and analysis; the
engine's step does not call them). Target: at most 1.25.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from hopperpin import load_model
from hopperpin.robot import dynamics as dyn
from hopperpin.run.fields import PAPER_INITIAL_Q

from .common import Settings, compare_statements, format_table, median_ratio_text, us

TARGET_RATIO = 1.25


@dataclass(frozen=True)
class Pair:
    """A wrapper and the raw calls it wraps.

    Attributes:
        name: The :mod:`hopperpin.robot.dynamics` function.
        wrapper: Statement calling it.
        raw: Statement making the same Pinocchio calls, nothing else.
        note: What the raw side is.
    """

    name: str
    wrapper: str
    raw: str
    note: str = ""


PAIRS: tuple[Pair, ...] = (
    Pair(
        "mass_matrix",
        "mass_matrix(hopper, data, q)",
        "crba(model, data, q)",
        "pin.crba",
    ),
    Pair(
        "nonlinear_effects",
        "nonlinear_effects(hopper, data, q, v)",
        "nonLinearEffects(model, data, q, v)",
        "pin.nonLinearEffects",
    ),
    Pair(
        "gravity_vector",
        "gravity_vector(hopper, data, q)",
        "computeGeneralizedGravity(model, data, q)",
        "pin.computeGeneralizedGravity",
    ),
    Pair(
        "coriolis_vector",
        "coriolis_vector(hopper, data, q, v)",
        "nonLinearEffects(model, data, q, v); computeGeneralizedGravity(model, data, q)",
        "both algorithms, no subtraction",
    ),
    Pair(
        "forward_dynamics",
        "forward_dynamics(hopper, data, q, v, tau)",
        "aba(model, data, q, v, tau)",
        "pin.aba",
    ),
    Pair(
        "frame_positions",
        "frame_positions(hopper, data, q, frames)",
        "framesForwardKinematics(model, data, q); oMf = data.oMf; "
        "oMf[heel].translation; oMf[toe].translation",
        "pin.framesForwardKinematics + 2 translations",
    ),
    Pair(
        "contact_point_positions",
        "contact_point_positions(hopper, data, q)",
        "framesForwardKinematics(model, data, q); oMf = data.oMf; "
        "oMf[heel].translation; oMf[toe].translation",
        "pin.framesForwardKinematics + 2 translations",
    ),
    Pair(
        "contact_point_velocities",
        "contact_point_velocities(hopper, data, q, v)",
        "forwardKinematics(model, data, q, v); getFrameVelocity(model, data, heel, LWA).linear;"
        " getFrameVelocity(model, data, toe, LWA).linear",
        "pin.forwardKinematics(q, v) + 2 getFrameVelocity",
    ),
    Pair(
        "frame_jacobian",
        "frame_jacobian(hopper, data, q, heel)",
        "computeFrameJacobian(model, data, q, heel, LWA)",
        "pin.computeFrameJacobian",
    ),
    Pair(
        "contact_jacobians",
        "contact_jacobians(hopper, data, q)",
        "computeJointJacobians(model, data, q); updateFramePlacements(model, data); "
        "getFrameJacobian(model, data, heel, LWA); getFrameJacobian(model, data, toe, LWA)",
        "computeJointJacobians + updateFramePlacements + 2 getFrameJacobian",
    ),
    Pair(
        "generalized_contact_force",
        "generalized_contact_force(hopper, data, q, forces)",
        "computeJointJacobians(model, data, q); updateFramePlacements(model, data); "
        "getFrameJacobian(model, data, heel, LWA); getFrameJacobian(model, data, toe, LWA)",
        "the Jacobians only (the J^T f products are the wrapper's own work)",
    ),
    Pair(
        "leg_vector",
        "leg_vector(hopper, data, q)",
        "framesForwardKinematics(model, data, q); oMf = data.oMf; "
        "oMf[ankle].translation; oMf[hip].translation",
        "pin.framesForwardKinematics + 2 translations",
    ),
    Pair(
        "leg_jacobian",
        "leg_jacobian(hopper, data, q)",
        "computeJointJacobians(model, data, q); updateFramePlacements(model, data); "
        "getFrameJacobian(model, data, hip, LWA); getFrameJacobian(model, data, ankle, LWA)",
        "computeJointJacobians + updateFramePlacements + 2 getFrameJacobian",
    ),
    Pair(
        "com_position",
        "com_position(hopper, data, q)",
        "centerOfMass(model, data, q)",
        "pin.centerOfMass",
    ),
    Pair(
        "com_velocity",
        "com_velocity(hopper, data, q, v)",
        "centerOfMass(model, data, q, v); data.vcom[0]",
        "pin.centerOfMass(q, v) + vcom",
    ),
    Pair(
        "kinetic_energy",
        "kinetic_energy(hopper, data, q, v)",
        "computeKineticEnergy(model, data, q, v)",
        "pin.computeKineticEnergy",
    ),
    Pair(
        "potential_energy",
        "potential_energy(hopper, data, q)",
        "computePotentialEnergy(model, data, q)",
        "pin.computePotentialEnergy",
    ),
    Pair(
        "linear_momentum",
        "linear_momentum(hopper, data, q, v)",
        "centerOfMass(model, data, q, v); data.vcom[0]; data.mass[0]",
        "pin.centerOfMass(q, v) + vcom, mass",
    ),
    Pair(
        "angular_momentum",
        "angular_momentum(hopper, data, q, v)",
        "computeCentroidalMomentum(model, data, q, v).angular",
        "pin.computeCentroidalMomentum",
    ),
)


def _namespace() -> dict[str, Any]:
    hopper = load_model()
    rng = np.random.default_rng(7)
    q = np.array(PAPER_INITIAL_Q) + 0.05 * rng.standard_normal(6)
    v = rng.standard_normal(6)
    ns: dict[str, Any] = {
        "hopper": hopper,
        "model": hopper.model,
        "data": hopper.create_data(),
        "q": q,
        "v": v,
        "tau": rng.standard_normal(6),
        "forces": np.array([[10.0, 200.0], [-5.0, 150.0]]),
        "frames": hopper.contact_frames,
        "heel": hopper.heel_frame,
        "toe": hopper.toe_frame,
        "hip": hopper.hip_frame,
        "ankle": hopper.ankle_frame,
        "LWA": pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
    }
    for name in dir(pin):
        if name[:1].islower():
            ns.setdefault(name, getattr(pin, name))
    for pair in PAIRS:
        ns[pair.name] = getattr(dyn, pair.name)
    return ns


def run(settings: Settings) -> dict[str, Any]:
    """Time every pair; return the results and the printed table."""
    ns = _namespace()
    rows = []
    results: dict[str, Any] = {}
    for pair in PAIRS:
        comp = compare_statements(
            {"wrapper": pair.wrapper, "raw": pair.raw}, ns, settings, baseline="raw"
        )
        ratio = comp.ratio("wrapper")
        entry: dict[str, Any] = {
            "raw_s": comp.stats("raw"),
            "wrapper_s": comp.stats("wrapper"),
            "ratio": ratio,
            "meets_target": ratio.median <= TARGET_RATIO,
            "raw_is": pair.note,
        }
        results[pair.name] = entry
        rows.append(
            (
                pair.name,
                us(entry["raw_s"].median),
                us(entry["wrapper_s"].median),
                median_ratio_text(ratio),
                "yes" if entry["meets_target"] else "NO",
                pair.note,
            )
        )
    table = format_table(
        (
            "function",
            "raw [us]",
            "wrapper [us]",
            "wrapper/raw median [IQR]",
            f"<= {TARGET_RATIO}",
            "raw side",
        ),
        rows,
        title=(
            f"hopperpin.robot.dynamics wrappers vs raw Pinocchio "
            f"({settings.rounds} alternated rounds)"
        ),
    )
    return {"pairs": results, "target_ratio": TARGET_RATIO, "table": table}
