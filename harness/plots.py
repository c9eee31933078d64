"""Report pictures (matplotlib, Agg): made in the report step only, never while training."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from harness.stats import bootstrap_ci, iqm  # noqa: E402


def learning_curves(curves: dict, title: str, path: Path, reference: float | None = None) -> Path:
    """IQM across seeds at each evaluation with its 95% bootstrap band, one line per row, x = env steps."""
    fig, ax = plt.subplots(figsize=(8, 4.5))
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (label, frame) in enumerate(curves.items()):
        colour = colours[i % len(colours)]
        if frame.empty:
            continue
        x = frame.index.to_numpy()
        mid = np.array([iqm(row) for row in frame.to_numpy()])
        if len(x) == 1:  # planners and the random agent: one evaluation, drawn as a level across the plot
            ax.axhline(mid[0], linestyle=":", linewidth=1.5, color=colour,
                       label=f"{label} (n={frame.shape[1]}, no training)")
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
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
