"""``hopperpin info``: the robot model: masses, joints, frames, nq and nv."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from hopperpin.cli.common import EXIT_OK


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """The command's parser and its options, added to ``subparsers``."""
    info = subparsers.add_parser(
        "info",
        help="describe the robot model: masses, joints, frames, nq and nv",
        description="Describe the robot model built from a URDF (default: the shipped one).",
    )
    info.add_argument("--urdf", metavar="PATH", type=Path, help="a hopper URDF file")
    return info


def run(args: argparse.Namespace) -> int:
    """``hopperpin info``: the robot model."""
    from hopperpin.robot.model import load_model

    hopper = load_model(args.urdf)
    print(model_report(hopper))
    return EXIT_OK


def model_report(hopper: Any) -> str:
    """A readable description of a HopperModel: sizes, masses, joints and frames."""
    model = hopper.model
    lines = [
        f"model: {model.name}  ({hopper.urdf_path})",
        f"nq={hopper.nq}, nv={hopper.nv}  (q = x, z, beta, theta1, theta2, theta3)",
        f"total mass: {hopper.total_mass:.4g} kg",
        f"gravity: {hopper.gravity:.4g} m/s^2",
        "",
        "links:",
    ]
    for name, mass in hopper.link_masses.items():
        lines.append(f"  {name:<8} {mass:8.4g} kg")
    lines.append(
        f"lengths: shank l1 = {hopper.shank_length:.4g} m, thigh l2 = {hopper.thigh_length:.4g} m, "
        f"sole depth l0 = {hopper.sole_depth:.4g} m"
    )
    heel, toe = hopper.contact_points_in_foot()
    lines.append(
        f"contact points in the foot frame (x, z): heel ({heel[0]:.4g}, {heel[1]:.4g}) m, "
        f"toe ({toe[0]:.4g}, {toe[1]:.4g}) m"
    )
    lines += [
        "",
        "joints (mass: of the link after the joint):",
        f"  {'id':>2}  {'name':<12} {'type':<14} {'parent':<12} {'mass [kg]':>9}",
    ]
    names = list(model.names)
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        parent = names[model.parents[jid]]
        lines.append(
            f"  {jid:>2}  {names[jid]:<12} {joint.shortname():<14} {parent:<12} "
            f"{model.inertias[jid].mass:>9.4g}"
        )
    lines += [
        "",
        "frames (placement in the frame of the joint they are on):",
        f"  {'id':>2}  {'name':<12} {'type':<12} {'on joint':<12} position [m]",
    ]
    for fid, frame in enumerate(model.frames):
        pos = frame.placement.translation
        kind = str(frame.type).rsplit(".", 1)[-1]
        lines.append(
            f"  {fid:>2}  {frame.name:<12} {kind:<12} {names[frame.parentJoint]:<12} "
            f"({pos[0]:.4g}, {pos[1]:.4g}, {pos[2]:.4g})"
        )
    return "\n".join(lines)
