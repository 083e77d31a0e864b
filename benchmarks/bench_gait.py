"""The paper's Floquet multipliers (fixed point and Jacobian) against the target of 10 s.

One analysis, :func:`hopperpin.analysis.gait.gait_stability` of the ``paper`` scenario from its
initial state (the 20 s run that settles the gait, the map's noise over 8 tick phases,
Newton, the multipliers at the step and at its half), alternated round by round with a
plain 20 s run of the same scenario (the settling run alone, which the analysis
includes), so that the ratio of the two is measured in the same conditions on the
shared machine. Reported: the analysis's wall time (median, quartiles, extremes over the
rounds) against the target, the ratio to the plain run, the hops the analysis simulates
and its cost per hop against the plain run's (what the batches of perturbed hops gain on
the two cores).
"""

from __future__ import annotations

import time
from typing import Any

from .common import Settings, Stats, compare_callables, format_table

#: The target of the issue: the paper's multipliers in under this many seconds.
TARGET_SECONDS = 10.0


def run(settings: Settings) -> dict[str, Any]:
    """The measurement; returns the results and the printed table."""
    from hopperpin import get_scenario, load_model
    from hopperpin.analysis.gait import gait_stability

    hopper = load_model()
    cfg = get_scenario("paper")
    plain = cfg.with_overrides({"sim.log_every": 10**9})
    rounds = 3 if settings.quick else 7
    last: dict[str, Any] = {}

    def analysis() -> float:
        t0 = time.perf_counter()
        result = gait_stability(cfg, hopper)
        seconds = time.perf_counter() - t0
        last["gait"] = result
        last.setdefault("gait_hops", []).append(result.evaluations)
        return seconds

    def paper_run() -> float:
        t0 = time.perf_counter()
        result = plain.run(hopper)
        seconds = time.perf_counter() - t0
        last["run_hops"] = len(result.hops)
        return seconds

    comparison = compare_callables(
        {"multipliers": analysis, "paper_run": paper_run}, rounds, baseline="paper_run"
    )
    gait = last["gait"]
    seconds = comparison.stats("multipliers")
    run_seconds = comparison.stats("paper_run")
    ratio = comparison.ratio("multipliers")
    hops = gait.evaluations + last["run_hops"]  # the map's hops and the settling run's
    per_hop = Stats.of(
        [
            (a / hops) / (b / last["run_hops"])
            for a, b in zip(
                comparison.per_call["multipliers"], comparison.per_call["paper_run"], strict=True
            )
        ]
    )
    out = {
        "rounds": rounds,
        "seconds": seconds,
        "paper_run_seconds": run_seconds,
        "ratio_to_paper_run": ratio,
        "target_seconds": TARGET_SECONDS,
        "under_target_in_every_round": bool(seconds.maximum < TARGET_SECONDS),
        "hops_simulated": hops,
        "cost_per_hop_over_plain_run": per_hop,
        "status": gait.status,
        "dominant": [gait.dominant.real, gait.dominant.imag],
        "dominant_accuracy": gait.dominant_accuracy,
        "newton_iterations": gait.fixed_point_search.iterations,
    }
    rows = [
        (
            "gait_stability(paper): wall time [s]",
            f"{seconds.fmt()}  (min {seconds.minimum:.3g}, max {seconds.maximum:.3g})",
        ),
        ("plain 20 s paper run [s]", run_seconds.fmt()),
        (
            "analysis / plain run (per round)",
            f"{ratio.median:.2f}x [{ratio.q1:.2f}, {ratio.q3:.2f}]",
        ),
        (
            f"hops simulated (the run's {last['run_hops']} and the map's {gait.evaluations})",
            str(hops),
        ),
        ("cost per hop, analysis / plain run", per_hop.fmt()),
        (
            "result",
            f"{gait.status}: dominant {gait.dominant.real:+.4f} +- {gait.dominant_accuracy:.2g}, "
            f"{gait.fixed_point_search.iterations} Newton step(s)",
        ),
    ]
    verdict = "under" if out["under_target_in_every_round"] else "NOT under"
    out["table"] = format_table(
        ("paper multipliers (fixed point + Jacobian)", "median [IQR]"),
        rows,
        title=f"Gait stability: {rounds} alternated rounds, {verdict} {TARGET_SECONDS:g} s in "
        "every round",
    )
    return out
