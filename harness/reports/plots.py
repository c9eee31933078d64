"""Report pictures (matplotlib, Agg): made in the report step only, never while training."""
from __future__ import annotations

from collections.abc import Collection
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from numpy.typing import ArrayLike  # noqa: E402

from harness.reports.stats import bootstrap_ci, iqm  # noqa: E402


def learning_curves(curves: dict[str, pd.DataFrame], title: str, path: Path, reference: float | None = None,
                    untrained: Collection[str] = ()) -> Path:
    """IQM across seeds at each evaluation with its 95% bootstrap band, one line per row, x = env steps. Rows in
    `untrained` (planners, the random agent) are one level across the plot, labelled "no training"."""
    fig, ax = plt.subplots(figsize=(8, 4.5))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (label, frame) in enumerate(curves.items()):
        colour = colours[i % len(colours)]
        if frame.empty:
            continue
        x = frame.index.to_numpy()
        mid = np.array([iqm(row) for row in frame.to_numpy()])
        if len(x) == 1:  # one evaluation, drawn as a level across the plot
            what = "no training" if label in untrained else f"evaluated only at step {int(x[0]):,}"
            ax.axhline(mid[0], linestyle=":", linewidth=1.5, color=colour, label=f"{label} (n={frame.shape[1]}, {what})")
            continue
        band = np.array([bootstrap_ci(row, statistic=iqm, n_resamples=2000) for row in frame.to_numpy()])
        ax.plot(x, mid, color=colour, label=f"{label} (n={frame.shape[1]})")
        ax.fill_between(x, band[:, 0], band[:, 1], color=colour, alpha=0.2)
    if reference is not None:
        ax.axhline(reference, color="grey", linestyle="--", linewidth=1, label="reference")
    ax.set_xlabel("env steps")
    ax.set_ylabel("evaluation return (IQM over seeds, 95% CI)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return _save(fig, path)


def _save(fig: Figure, path: Path) -> Path:
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def interval_plot(rows: pd.DataFrame, title: str, path: Path, xlabel: str = "final return") -> Path:
    """One line per leaderboard row: each seed's score as a dot, the IQM as a bar with its 95% CI as whiskers.
    `rows` is the leaderboard DataFrame for one env (columns experiment, config, scores, iqm, iqm_low, iqm_high)."""
    rows = rows.sort_values("iqm")
    fig, ax = plt.subplots(figsize=(8, 0.45 * len(rows) + 1.4))
    for y, r in enumerate(rows.itertuples()):
        ax.plot([r.iqm_low, r.iqm_high], [y, y], color="tab:blue", linewidth=2.5, solid_capstyle="butt")
        ax.plot([r.iqm], [y], marker="|", markersize=14, color="black")
        ax.scatter(r.scores, np.full(len(r.scores), y) + 0.22, s=10, color="tab:orange", alpha=0.8, zorder=3)
    ax.set_yticks(range(len(rows)), [f"{r.experiment} [{r.config[:6]}] (n={r.seeds})" for r in rows.itertuples()],
                  fontsize=8)
    ax.set_xlabel(f"{xlabel}: IQM (|) with 95% bootstrap CI (bar), seeds (dots)")
    ax.set_title(title)
    ax.grid(axis="x", alpha=0.3)
    return _save(fig, path)


def aggregate_intervals(by_algo: pd.DataFrame, path: Path) -> Path:
    """Normalised IQM across envs per algorithm with its stratified-bootstrap 95% CI (rliable's interval plot)."""
    by_algo = by_algo.sort_values("normalised IQM").reset_index(drop=True)
    fig, ax = plt.subplots(figsize=(7, 0.45 * len(by_algo) + 1.4))
    for y, r in by_algo.iterrows():
        ax.plot([r["CI low"], r["CI high"]], [y, y], color="tab:blue", linewidth=6, alpha=0.6, solid_capstyle="butt")
        ax.plot([r["normalised IQM"]], [y], marker="|", markersize=16, color="black")
    ax.set_yticks(range(len(by_algo)), [f"{r['algo']} ({r['envs']} envs, {r['runs']} runs)"
                                        for _, r in by_algo.iterrows()], fontsize=8)
    ax.axvline(0, color="grey", linewidth=0.8)
    ax.axvline(1, color="grey", linestyle="--", linewidth=0.8)
    ax.set_xlabel("normalised IQM (0 = random, 1 = reference), 95% stratified bootstrap CI")
    ax.set_title("Across envs: normalised IQM per algorithm")
    ax.grid(axis="x", alpha=0.3)
    return _save(fig, path)


def performance_profile(scores: dict[str, list[list[float]]], path: Path, taus: ArrayLike | None = None) -> Path:
    """rliable's performance profile: for each algorithm, the fraction of its runs (pooled over envs) whose
    normalised score exceeds tau, with a 95% stratified-bootstrap band (runs resampled within each env)."""
    from harness.reports.stats import performance_profile as profile

    taus = np.linspace(-0.1, 1.1, 121) if taus is None else np.asarray(taus)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for algo, per_env in sorted(scores.items()):
        frac, low, high = profile(per_env, taus)
        line, = ax.plot(taus, frac, label=f"{algo} ({len(per_env)} envs, {sum(len(g) for g in per_env)} runs)")
        ax.fill_between(taus, low, high, color=line.get_color(), alpha=0.15)
    ax.axvline(1, color="grey", linestyle="--", linewidth=0.8)
    ax.set_xlabel("normalised score τ (0 = random, 1 = reference)")
    ax.set_ylabel("fraction of runs with score > τ")
    ax.set_title("Performance profile across envs")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    return _save(fig, path)
