"""The accuracy target, as :mod:`benchmarks.convergence_study` measures it.

The hip over the paper's 10 s at the default step against a run at an eighth of it
(the controller's rate fixed at 10 kHz by the scenario), for every integrator; the
target, within 1 mm, is the default integrator's.
"""

from __future__ import annotations

from typing import Any

from hopperpin import load_model
from hopperpin.params import SimParams

from .common import Settings
from .convergence_study import PAPER_TOLERANCE, paper_accuracy_table


def run(settings: Settings) -> dict[str, Any]:
    """Every integrator (the quick suite too: the figure is the same); results and table."""
    text, entries = paper_accuracy_table(load_model())
    default = next(e for e in entries if e["integrator"] == SimParams().integrator)
    met = bool(default["within_tolerance"])
    text += (
        f"\ntarget: the default integrator within {PAPER_TOLERANCE * 1e3:g} mm: "
        f"{float(default['max_hip_error_m']) * 1e3:.3f} mm, " + ("met" if met else "NOT met")
    )
    return {"integrators": entries, "meets_target": met, "table": text}
