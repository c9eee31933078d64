"""Report pictures (matplotlib, Agg): made in the report step only, never while training."""
from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path

import matplotlib

from harness.common.format import count

if "matplotlib.pyplot" not in sys.modules:  # a command: draw to files only; a notebook keeps its own backend
    matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib.axes import Axes  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402
from numpy.typing import ArrayLike  # noqa: E402

from harness.reports.stats import bootstrap_ci, iqm  # noqa: E402


def steps_axis(ax: Axes, axis: str = "x") -> None:
    """An axis of env steps people can read: about five ticks, written 0, 5k, 10k, 1.5M (never 1000012500 run
    together, never an offset such as 1e6 in the corner)."""
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    def short(v: float, _pos: object = None) -> str:
        for size, unit in ((1e6, "M"), (1e3, "k")):
            if abs(v) >= size:
                return f"{v / size:g}{unit}"
        return f"{v:g}"

    target = ax.xaxis if axis == "x" else ax.yaxis
    target.set_major_locator(MaxNLocator(nbins=5, integer=True))
    target.set_major_formatter(FuncFormatter(short))


def learning_curves(curves: dict[str, pd.DataFrame], title: str, path: Path, reference: float | None = None,
                    untrained: Mapping[str, float] | None = None, labels: Mapping[str, str] | None = None) -> Path:
    """IQM across seeds at each evaluation with its 95% bootstrap band, one line per row, x = env steps, written
    to `path` (see draw_curves)."""
    fig, ax = plt.subplots(figsize=(8, 4.5))
    draw_curves(ax, curves, title, reference, untrained, labels)
    return _save(fig, path)


def draw_curves(ax: Axes, curves: dict[str, pd.DataFrame], title: str = "", reference: float | None = None,
                untrained: Mapping[str, float] | None = None, labels: Mapping[str, str] | None = None,
                colours: Mapping[str, str] | None = None) -> None:
    """The learning curves on `ax`. Rows in `untrained` (planners, the random agent: label -> their score, the
    exact return where the env has a model) are a dotted level across the whole axis at that score, labelled "no
    training", so the picture shows the number the tables show. `labels` renames rows in the legend."""
    untrained = untrained or {}
    labels = labels or {}
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    lines: list[float] = []  # every IQM and level drawn: what the y axis must show
    band_low = np.inf
    for i, (label, frame) in enumerate(curves.items()):
        colour = (colours or {}).get(label, cycle[i % len(cycle)])
        if frame.empty:
            continue
        shown = labels.get(label, label)
        x = frame.index.to_numpy()
        mid = np.array([iqm(row) for row in frame.to_numpy()])
        if label in untrained or len(x) == 1:  # one level across the plot
            what = "no training" if label in untrained else f"evaluated only at step {int(x[0]):,}"
            level = untrained.get(label, mid[0])
            ax.axhline(level, linestyle=":", linewidth=2, color=colour,
                       label=f"{shown} (n={frame.shape[1]}, {what}: {level:.4g})")
            lines.append(float(level))
            continue
        band = np.array([bootstrap_ci(row, statistic=iqm, n_resamples=2000) for row in frame.to_numpy()])
        lines += [float(m) for m in mid if np.isfinite(m)]
        band_low = min(band_low, float(np.nanmin(band[:, 0])))
        ax.plot(x, mid, color=colour, label=f"{shown} (n={frame.shape[1]})")
        ax.fill_between(x, band[:, 0], band[:, 1], color=colour, alpha=0.2)
    if reference is not None:
        ax.axhline(reference, color="grey", linestyle="--", linewidth=1, label=f"reference ({reference:.4g})")
        lines.append(float(reference))
    if lines and np.isfinite(band_low):
        # one seed's early collapse can stretch a band far below every line (LunarLander's A2C: -2,500 under
        # curves near 0): the axis follows the lines, and says where it cut the band
        low, high = min(lines), max(lines)
        floor = low - 0.5 * max(high - low, 1e-9)
        if band_low < floor:
            ax.set_ylim(bottom=floor)
            ax.annotate(f"CI band cut at {floor:,.0f} (lowest {band_low:,.0f})", xy=(0.01, 0.01),
                        xycoords="axes fraction", fontsize=7, color="dimgrey")
    steps_axis(ax)
    ax.set_xlabel("env steps")
    ax.set_ylabel("evaluation return (IQM over seeds, 95% CI)")
    if title:
        ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")


def learning_curve_panels(panels: dict[str, dict[str, pd.DataFrame]], title: str, path: Path,
                          reference: float | None = None, untrained: Mapping[str, float] | None = None,
                          labels: Mapping[str, str] | None = None,
                          shared: dict[str, pd.DataFrame] | None = None) -> Path:
    """One panel of learning curves per group of rows (an algorithm), side by side, each with its own axes: where
    budgets differ by 10x, or one algorithm's dip would flatten the rest, every curve keeps its shape. `shared`
    rows (those that take no training, `untrained`: label -> score) are drawn in every panel."""
    levels = shared or {}
    n = len(panels)
    cols = min(n, 3)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.6 * cols, 3.9 * rows), squeeze=False)
    cycle = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    everyone = [k for panel in panels.values() for k in panel] + list(levels)
    colours = {k: cycle[i % len(cycle)] for i, k in enumerate(everyone)}  # a row keeps its colour in every panel
    for ax, (name, curves) in zip(axes.flat, panels.items()):
        draw_curves(ax, {**curves, **levels}, name, reference, untrained, labels, colours)
        ax.legend(fontsize=7, loc="best")
    for ax in list(axes.flat)[n:]:
        ax.set_visible(False)
    fig.suptitle(title)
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
    ax.set_yticks(range(len(rows)), [f"{r.experiment} [{r.config}] (n={r.seeds})" for r in rows.itertuples()],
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
        # a dot as well as the tick: an interval of zero width (every run at the reference) is still seen
        ax.plot([r["normalised IQM"]], [y], marker="o", markersize=7, color="black", zorder=3)
        ax.annotate(f"{r['normalised IQM']:.2f} [{r['CI low']:.2f}, {r['CI high']:.2f}]", (r["normalised IQM"], y),
                    xytext=(0, 7), textcoords="offset points", ha="center", fontsize=7)
    ax.set_yticks(range(len(by_algo)), [f"{r['algo']} ({count(r['envs'], 'env')}, {count(r['runs'], 'run')})"
                                        for _, r in by_algo.iterrows()], fontsize=8)
    ax.axvline(0, color="grey", linewidth=0.8, zorder=1)
    ax.axvline(1, color="grey", linestyle="--", linewidth=0.8, zorder=1)
    ax.set_ylim(-0.6, len(by_algo) - 0.3)
    ax.set_xlabel("normalised IQM (0 = random, 1 = reference), 95% stratified bootstrap CI")
    ax.set_title("Across envs: normalised IQM per algorithm")
    ax.grid(axis="x", alpha=0.3)
    if (by_algo["CI high"] > 1.0 + 1e-9).any():  # why a dot sits right of the reference line
        ax.set_xlabel(ax.get_xlabel() + "\nabove 1: runs scored above their env's reference, which is a target\n"
                      "(CartPole-v1's is 475; an episode reaches 500), not the best score possible")
    return _save(fig, path)


def performance_profile(scores: dict[str, list[list[float]]], path: Path, taus: ArrayLike | None = None) -> Path:
    """rliable's performance profile: for each algorithm, the fraction of its runs (pooled over envs) whose
    normalised score exceeds tau, with a 95% stratified-bootstrap band (runs resampled within each env)."""
    from harness.reports.stats import performance_profile as profile

    taus = np.linspace(-0.1, 1.1, 121) if taus is None else np.asarray(taus)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for algo, per_env in sorted(scores.items()):
        frac, low, high = profile(per_env, taus)
        line, = ax.plot(taus, frac, label=f"{algo} ({count(len(per_env), 'env')}, {count(sum(len(g) for g in per_env), 'run')})")
        ax.fill_between(taus, low, high, color=line.get_color(), alpha=0.15)
    ax.axvline(1, color="grey", linestyle="--", linewidth=0.8)
    ax.set_xlabel("normalised score τ (0 = random, 1 = reference)")
    ax.set_ylabel("fraction of runs with score > τ")
    ax.set_title("Performance profile across envs")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    return _save(fig, path)
