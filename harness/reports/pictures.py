"""The leaderboard's pictures, per env and across envs (matplotlib, written under results/plots/)."""
from __future__ import annotations

import re
from pathlib import Path

import pandas as pd

from harness.reports import course_plots
from harness.reports.aggregate import Aggregates
from harness.reports.plots import (
    aggregate_intervals,
    interval_plot,
    learning_curve_panels,
    learning_curves,
    performance_profile,
)
from harness.reports.rows import Group, curve_label, curves, legend_labels, untrained


def env_pictures(label: str, rows: pd.DataFrame, gs: list[Group], plots: Path) -> list[tuple[str, Path]]:
    """The pictures of one env's section: learning curves, final-score intervals, and for the course's worlds
    the learned policies beside the DP optimum (grid worlds) or the regret while learning (the bandit)."""
    slug = re.sub(r"[^A-Za-z0-9]+", "_", label).strip("_").lower()
    ref = rows["reference"].dropna()
    out = [(f"learning curves on {label}", curve_picture(label, rows, gs, plots / f"curves_{slug}.png",
                                                        ref.iloc[0] if len(ref) else None)),
           (f"final scores on {label}", interval_plot(rows, label, plots / f"intervals_{slug}.png"))]
    exp = next(r.experiment for g in gs for r in g.runs)
    if course_plots.is_grid_world(exp.env_id, exp.env_kwargs):
        learned = {f"{g.name} [{g.config_id}]": [r.final["exact"]["greedy_actions"] for r in g.runs]
                   for g in gs if g.runs and all("greedy_actions" in r.final.get("exact", {}) for r in g.runs)}
        gammas = {f"{g.name} [{g.config_id}]": float(g.runs[0].experiment.hyperparams["gamma"])
                  for g in gs if g.runs and isinstance(g.runs[0].experiment.hyperparams.get("gamma"), int | float)}
        out.append((f"greedy policies on {label}", course_plots.grid_policies(
            exp.env_id, exp.env_kwargs, dict(sorted(learned.items())[:8]), label, plots / f"policies_{slug}.png",
            gammas)))
    regret = course_plots.regret_curves(gs)
    if regret:
        ex = next((r.final["exact"] for g in gs for r in g.runs if r.final.get("exact")), None)
        per_pull = (ex["optimal_return"] - ex["random_return"]) / ex["horizon"] if ex else None
        out.append((f"regret while learning on {label}", course_plots.bandit_regret(
            regret, per_pull, label, plots / f"regret_{slug}.png")))
    testbed = plots.parent / "testbed" / "plots" / "testbed.png"  # python -m harness.benchmark testbed
    if exp.env_id == "course/Bandit-v0" and testbed.is_file():
        out.append(("the 10-armed testbed, Sutton & Barto's Figure 2.2 (python -m harness.benchmark testbed; its "
                    "numbers: testbed/plots/testbed.csv)", testbed))
    return out


PANEL_RATIO = 5
"""Budgets of one env's trained rows that differ by this factor or more are drawn in one panel per algorithm."""


def curve_picture(label: str, rows: pd.DataFrame, gs: list[Group], path: Path, reference: float | None) -> Path:
    """The learning curves of one env: one axis, or one panel per algorithm when the trained rows' budgets differ
    by PANEL_RATIO or more (a 50k-step curve squeezed into a 500k axis is a vertical line) or when there are more
    than six of them. Legends name each row by what its configuration is (harness.reports.rows.legend_label)."""
    levels = untrained(gs)
    names = legend_labels(gs, rows)
    all_curves = curves(gs)
    trained = [g for g in gs if curve_label(g) in all_curves and curve_label(g) not in levels]
    budgets = [g.runs[0].experiment.total_timesteps for g in trained]
    algos = sorted({g.algo for g in trained})
    if len(algos) > 1 and (max(budgets) >= PANEL_RATIO * min(budgets) or len(trained) > 6):
        panels = {}
        for algo in algos:
            mine = [g for g in trained if g.algo == algo]
            steps = sorted({g.runs[0].experiment.total_timesteps for g in mine})
            panels[f"{algo.upper() if ':' not in algo else algo} ({', '.join(f'{s:,}' for s in steps)} steps)"] = {
                curve_label(g): all_curves[curve_label(g)] for g in mine}
        shared = {k: v for k, v in all_curves.items() if k in levels}
        return learning_curve_panels(panels, label, path, reference, levels, names, shared)
    return learning_curves(all_curves, label, path, reference, levels, labels=names)


def overall_pictures(agg: Aggregates, plots: Path) -> list[tuple[str, Path]]:
    """The across-envs pictures: normalised IQM intervals per algorithm and the performance profile."""
    by_algo = agg.by_algo
    out = []
    if not by_algo.empty:
        out.append(("normalised IQM per algorithm across envs",
                    aggregate_intervals(by_algo, plots / "aggregate_intervals.png")))
    scores = agg.normalised
    if scores:
        out.append(("performance profile across envs", performance_profile(scores, plots / "performance_profile.png")))
    return out
