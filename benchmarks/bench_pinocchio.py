"""Pinocchio's ``crba``, ``rnea`` and ``aba`` from Python, against the robot's size.

On the hopper and on robots of ``example-robot-data`` (read from the package's URDFs,
no meshes), each call is timed with :mod:`timeit` and alternated, round by round, with
the same call on a model with no joint (the universe alone): the same argument
conversions and result array, an algorithm with nothing to do, so its time estimates
the Python binding's cost per call. What the binding costs is then read against the
call: the share of each call it takes, and the algorithm's own time estimated as the
difference. A user sees from the table how the cost grows with nv and from which size
a Python loop around these calls stops being dominated by the binding.

Configurations are the neutral one moved by a random velocity (so a free flyer's
quaternion stays unit), velocities and torques random, seeded.
"""

from __future__ import annotations

from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from hopperpin import load_model

from .common import Settings, compare_statements, format_table, us

#: (name, path under the package's robots/ directory, free-flying base).
ROBOTS: tuple[tuple[str, str, bool], ...] = (
    ("double pendulum", "double_pendulum_description/urdf/double_pendulum.urdf", False),
    ("ur5", "ur_description/urdf/ur5_robot.urdf", False),
    ("panda", "panda_description/urdf/panda.urdf", False),
    ("solo12", "solo_description/robots/solo12.urdf", True),
    ("talos (reduced)", "talos_data/robots/talos_reduced.urdf", True),
    ("talos (full)", "talos_data/robots/talos_full_v2.urdf", True),
    ("romeo", "romeo_description/urdf/romeo.urdf", True),
)
#: Each call on the robot, and the same call on the model with no joint.
CALLS = {
    "crba": ("pin.crba(model, data, q)", "pin.crba(model0, data0, e)"),
    "rnea": ("pin.rnea(model, data, q, v, tau)", "pin.rnea(model0, data0, e, e, e)"),
    "aba": ("pin.aba(model, data, q, v, tau)", "pin.aba(model0, data0, e, e, e)"),
}
#: A share of the call below which the binding's cost "stops mattering".
SMALL_SHARE = 0.1


def robots_directory() -> Path | None:
    """The ``robots`` directory of the installed ``example-robot-data``, or None."""
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        return None
    path = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data/robots")))
    return path if path.is_dir() else None


def load_robots() -> tuple[list[tuple[str, pin.Model]], list[str]]:
    """The hopper and every robot of ROBOTS that loads; the names of those that did not."""
    models = [("hopper", load_model().model)]
    missing = []
    root = robots_directory()
    for name, rel, free in ROBOTS:
        path = None if root is None else root / rel
        if path is None or not path.is_file():
            missing.append(name)
            continue
        if free:
            models.append((name, pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())))
        else:
            models.append((name, pin.buildModelFromUrdf(str(path))))
    return models, missing


def _namespace(model: pin.Model, rng: np.random.Generator) -> dict[str, Any]:
    empty = pin.Model()
    nothing = np.zeros(0)
    q = pin.integrate(model, pin.neutral(model), 0.3 * rng.standard_normal(model.nv))
    return {
        "pin": pin,
        "model": model,
        "data": model.createData(),
        "q": q,
        "v": rng.standard_normal(model.nv),
        "tau": rng.standard_normal(model.nv),
        "model0": empty,
        "data0": empty.createData(),
        "e": nothing,
    }


def run(settings: Settings) -> dict[str, Any]:
    """Every robot and call; returns the results and the printed table."""
    models, missing = load_robots()
    rng = np.random.default_rng(settings.seed)
    out: dict[str, Any] = {"robots": {}, "missing": missing, "small_share": SMALL_SHARE}
    rows = []
    for name, model in sorted(models, key=lambda m: m[1].nv):
        ns = _namespace(model, rng)
        cases = {}
        for call, (stmt, on_nothing) in CALLS.items():
            cases[call] = stmt
            cases[call + " (no joint)"] = on_nothing
        comp = compare_statements(cases, ns, settings, baseline="aba")
        entry: dict[str, Any] = {"nv": model.nv, "nq": model.nq, "njoints": model.njoints}
        cells: list[str] = []
        for call in CALLS:
            binding = comp.ratio(call + " (no joint)", call)
            own = [
                a - b
                for a, b in zip(
                    comp.per_call[call], comp.per_call[call + " (no joint)"], strict=True
                )
            ]
            comp.per_call[call + " own"] = own
            entry[call] = {
                "s": comp.stats(call),
                "no_joint_s": comp.stats(call + " (no joint)"),
                "binding_share": binding,
                "algorithm_s_estimated": comp.stats(call + " own"),
            }
            cells += [us(entry[call]["s"].median), f"{binding.median:.0%}"]
        out["robots"][name] = entry
        rows.append((name, model.nv, *cells))
    for call in CALLS:
        first = next(
            (
                (name, e["nv"])
                for name, e in sorted(out["robots"].items(), key=lambda kv: kv[1]["nv"])
                if e[call]["binding_share"].median < SMALL_SHARE
            ),
            None,
        )
        out[f"{call}_binding_below_small_share_from"] = first
    headers = ["robot", "nv"]
    for call in CALLS:
        headers += [f"{call} [us]", "binding"]
    notes = []
    for call in CALLS:
        first = out[f"{call}_binding_below_small_share_from"]
        notes.append(
            f"{call}: binding under {SMALL_SHARE:.0%} of the call from "
            + (f"{first[0]} (nv = {first[1]})" if first else "none of these")
        )
    table = format_table(
        headers,
        rows,
        title=(
            "Pinocchio from Python: median us per call, and the share of it the binding takes "
            f"(the same call on a model with no joint; {settings.rounds} alternated rounds)"
        ),
    )
    table += "\n" + "; ".join(notes)
    if missing:
        table += "\nnot found in example-robot-data: " + ", ".join(missing)
    out["table"] = table
    return out
