"""``hopperpin export``: the robot in another format (``--mjcf``: a MuJoCo model)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from hopperpin.cli.common import (
    EXIT_OK,
    InputError,
    add_run_fields,
    add_run_source,
    check_output_file,
    para,
    report_warning,
    run_config_from_args,
    writing,
)


def add_parser(subparsers: Any) -> argparse.ArgumentParser:
    """The command's parser and its options, added to ``subparsers``."""
    export = subparsers.add_parser(
        "export",
        help="write the robot in another format (--mjcf: a MuJoCo model)",
        description=para(
            "Write the robot as a MuJoCo model (MJCF), every mechanical value read from the "
            "URDF through Pinocchio, with the URDF's visual shapes and collision shapes for "
            "every link (the foot's: its heel and toe), on the scenario's or the file's "
            "ground: its profile (a plane when flat, else boxes, and a height field for "
            "rough ground) and its contact mapped from the ground constants (K_n, D_n, mu), "
            "with the time step. The keyframe 'initial' is the run's initial state, "
            "'standing' its posture with the sole on the ground. The controller is not "
            "exported: data.ctrl holds the ankle, knee and hip torques. Load it with "
            "mujoco.MjModel.from_xml_path(FILE); its mass matrix equals Pinocchio's. Pushes "
            "have no MJCF form: a run with pushes is refused unless --without-pushes leaves "
            "them out."
        ),
        epilog=(
            "examples:\n  hopperpin export --mjcf hopper.xml --set ground.normal_stiffness=2e4\n"
            "  hopperpin export --mjcf slope.xml --scenario slope"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    export.add_argument(
        "--mjcf", metavar="FILE", type=Path, required=True, help="the MJCF file to write"
    )
    add_run_source(export, taken="the ground, time step and initial state")
    export.add_argument(
        "--without-pushes",
        action="store_true",
        help="export a run with pushes without them (with a warning); refused otherwise",
    )
    add_run_fields(
        export,
        ("urdf",),
        set_help="set a field by its dotted name, as for simulate (e.g. --set sim.dt=2e-4)",
    )
    return export


def run(args: argparse.Namespace) -> int:
    """``hopperpin export``: the robot as a MuJoCo model."""
    from hopperpin.io.mjcf import write_mjcf

    check_output_file("--mjcf", args.mjcf)
    cfg = run_config_from_args(args)
    if cfg.pushes:
        # MJCF has no force that acts over a span of time: say so, never drop them unseen.
        source = f"--config {args.config}" if args.config else f"--scenario {args.scenario}"
        n = len(cfg.pushes)
        pushes = f"its {n} pushes are" if n > 1 else "its push is"
        if not args.without_pushes:
            raise InputError(
                f"{source}: {pushes} not exportable: MJCF has no timed external force "
                "(--without-pushes exports the run without them)"
            )
        report_warning(
            f"{source}: {pushes} left out of {args.mjcf}: MJCF has no timed external force"
        )
    hopper = cfg.load_model()
    with writing("--mjcf", args.mjcf):
        path = write_mjcf(hopper, args.mjcf, cfg.ground, dt=cfg.sim.dt, initial=cfg.initial)
    print(f"wrote {path} (MuJoCo MJCF; load it with mujoco.MjModel.from_xml_path)")
    return EXIT_OK
