"""The report's figures: ``{relative path: (Figure, caption)}`` from the runs' curves (drawing:
:mod:`mecanav.plots`)."""

from __future__ import annotations

import numpy as np

from .experiments import SLIP_METHODS
from .summary import _by, summarize_slip_methods


def _arm_curves(results, key, arm, curve):
    return [(r["dist"], r["curves"][curve]) for r in _by(results, key, arm)]


def _arm_paths(results, key, arm):
    return [(r["x"], r["y"]) for r in _by(results, key, arm)]


def figures(exps: list, results: list) -> dict:
    """``{relative path: (Figure, caption)}`` for the report."""
    from .. import plots  # matplotlib only when figures are drawn

    figs = {}
    by_key = {e.key: e for e in exps}
    for e in exps:
        arms = [a for a in e.arms if a.role != "alt-baseline"]
        ref = (np.array([0.0, e.goal[0]]), np.array([0.0, e.goal[1]]))
        curve = {"lateral_end_m": "lateral_m", "rms_path_m": "path_m", "final_m": "odom_m"}[e.error]
        ylabel = {"lateral_m": "|Y - Y_dest| (mm)", "path_m": "distance to the route (mm)",
                  "odom_m": "odometry error |true - estimate| (mm)"}[curve]
        figs[f"figures/{e.key}_paths.png"] = (
            plots.arms_paths([(a.label, _arm_paths(results, e.key, a.name)) for a in arms], ref,
                             title=f"{e.title}: true paths, every seed", lateral_mm=True),
            f"{e.title}: the true paths of both arms, every seed one line (y in mm; x marks the end).")
        figs[f"figures/{e.key}_error.png"] = (
            plots.error_vs_distance([(a.label, _arm_curves(results, e.key, a.name, curve)) for a in arms],
                                    ylabel=ylabel, title=f"{e.title}: error against distance"),
            f"{e.title}: {ylabel.split(' (')[0]} against distance travelled, every seed.")
    e10 = by_key.get("fig10_single_vs_nested")
    if e10:
        slow = [a for a in e10.arms if a.name.startswith("single_") and not a.name.endswith("untuned")]
        slow = min(slow, key=lambda a: a.scenario["controller"]["position_hz"], default=None)
        shown = [a for a in e10.arms if a.role == "" or a is slow or a.name.endswith("untuned")]
        osc = [(a.label, next((r["osc"] for r in _by(results, e10.key, a.name) if "osc" in r), None))
               for a in shown]
        osc = [(label, o) for label, o in osc if o is not None]
        if osc:
            figs["figures/fig10_oscillation.png"] = (
                plots.oscillation(osc, title="Fig. 10 close-up (first seed)"),
                "Fig. 10 close-up, first seed: lateral deviation, heading and the front-left wheel's "
                "measured speed against time for both arms, the slowest tuned single loop and the "
                "untuned one (where a single loop oscillates).")
    sm = summarize_slip_methods(exps, results, sorted({r["seed"] for r in results}))
    labels, means, stds = [], [], []
    for key, label, _ in SLIP_METHODS:
        m = sm["methods"][key]["error_m"]
        if m["mean"] is not None:
            labels.append(label.split(" (")[0])
            means.append(m["mean"])
            stds.append(m["std"])
    if labels:
        figs["figures/slip_methods.png"] = (
            plots.method_bars(labels, means, stds, title="odometry methods on the fig8 runs"),
            "Odometry error at the end of the fig8 runs per method (mean, whisker = 1 std).")
    return figs

