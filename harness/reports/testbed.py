"""Sutton & Barto's Figure 2.2 from the testbed suite's run folders: average reward and % optimal action against
the step, one line per epsilon, averaged over the runs (each its own instance), with its numbers in a CSV beside it.

    python -m harness.benchmark testbed      # 3 x 2000 runs, then results/testbed/plots/testbed.png and .csv
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from harness.common.fileio import write_text
from harness.experiment.experiment import Experiment
from harness.training import runfolder

COLUMNS = ["experiment", "epsilon", "step", "mean_reward", "pct_optimal_action", "runs"]


def step_records(results: Path, exp: Experiment) -> tuple[np.ndarray, np.ndarray]:
    """(rewards, optimal) of every complete run of `exp` under `results`: arrays of shape (runs, steps)."""
    folder = runfolder.runs_root(results) / exp.name / exp.config_id()
    rewards, optimal = [], []
    for path in sorted(folder.glob("seed_*")):
        if not runfolder.is_complete(path) or not (path / runfolder.STEPS).is_file():
            continue
        with np.load(path / runfolder.STEPS) as d:
            rewards.append(d["reward"][:, 0])
            optimal.append(d["optimal"][:, 0])
    if not rewards:
        return np.zeros((0, 0)), np.zeros((0, 0), dtype=bool)
    n = min(len(r) for r in rewards)
    return np.stack([r[:n] for r in rewards]), np.stack([o[:n] for o in optimal])


def testbed_table(results: Path, exps: list[Experiment]) -> pd.DataFrame:
    """One row per experiment and step: the mean reward and % optimal action over its runs at that step."""
    parts = []
    for exp in exps:
        rewards, optimal = step_records(results, exp)
        if not len(rewards):
            continue
        steps = np.arange(1, rewards.shape[1] + 1)
        parts.append(pd.DataFrame({"experiment": exp.name, "epsilon": float(exp.hyperparams.get("epsilon", 0.0)),
                                   "step": steps, "mean_reward": rewards.mean(axis=0),
                                   "pct_optimal_action": 100.0 * optimal.mean(axis=0), "runs": len(rewards)}))
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=COLUMNS)


def write_testbed(results: Path, exps: list[Experiment], out_dir: Path | None = None) -> tuple[Path, Path]:
    """The picture and its CSV in `out_dir` (default <results>/plots): testbed.png, testbed.csv."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    table = testbed_table(results, exps)
    if table.empty:
        raise ValueError(f"no complete testbed runs with step records under {results}")
    out_dir = Path(out_dir) if out_dir is not None else Path(results) / "plots"
    out_dir.mkdir(parents=True, exist_ok=True)
    csv = out_dir / "testbed.csv"
    write_text(csv, table.to_csv(index=False, float_format="%.6g"))
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 8), sharex=True)
    colours = {0.0: "tab:green", 0.01: "tab:red", 0.1: "tab:blue"}
    for (_name, eps), g in table.groupby(["experiment", "epsilon"], sort=False):
        label = f"ε = {eps:g}" + (" (greedy)" if eps == 0 else "") + f", {int(g['runs'].iloc[0])} runs"
        kw = {"color": colours.get(eps), "linewidth": 1.0, "label": label}
        top.plot(g["step"], g["mean_reward"], **kw)
        bottom.plot(g["step"], g["pct_optimal_action"], **kw)
    top.set_ylabel("average reward")
    bottom.set_ylabel("% optimal action")
    bottom.set_xlabel("steps")
    bottom.set_ylim(0, 100)
    top.legend(loc="lower right")
    top.set_title("10-armed testbed (Sutton & Barto, Figure 2.2): ε-greedy, sample averages")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    png = out_dir / "testbed.png"
    fig.savefig(png, dpi=100)
    plt.close(fig)
    return png, csv


def summary_lines(table: pd.DataFrame, step: int = 1000, last: int = 100) -> list[str]:
    """At `step` (and over the last `last` steps): average reward and % optimal action per epsilon."""
    lines = []
    for (name, eps), g in table.groupby(["experiment", "epsilon"], sort=False):
        at = g[g["step"] == step]
        tail = g[g["step"] > g["step"].max() - last]
        if at.empty:
            continue
        lines.append(f"{name} (ε = {eps:g}, {int(at['runs'].iloc[0])} runs): at step {step} average reward "
                     f"{float(at['mean_reward'].iloc[0]):.2f}, {float(at['pct_optimal_action'].iloc[0]):.1f}% optimal; "
                     f"last {last} steps {float(tail['mean_reward'].mean()):.2f}, "
                     f"{float(tail['pct_optimal_action'].mean()):.1f}%")
    return lines
