"""The study's pictures: optuna.visualization's optimisation history, intermediate values and importances, as PNG
(its matplotlib backend, for report.md) and as one offline interactive page (plotly, plots.html)."""
from __future__ import annotations

import warnings
from pathlib import Path

import optuna
from optuna.trial import TrialState

from harness.common.fileio import write_text


def write_plots(study: optuna.Study, out_dir: Path) -> list[str]:
    """PNG (matplotlib backend of optuna.visualization) and one offline HTML (plotly) per study."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import optuna.visualization as vis
    import optuna.visualization.matplotlib as vmpl

    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)

    out_dir.mkdir(parents=True, exist_ok=True)
    made = []
    complete = [t for t in study.trials if t.state == TrialState.COMPLETE]
    plots = [("optimization_history", vmpl.plot_optimization_history, vis.plot_optimization_history),
             ("intermediate_values", vmpl.plot_intermediate_values, vis.plot_intermediate_values)]
    if len(complete) >= 2 and len(study.best_trial.params) >= 1:
        plots.append(("param_importances", vmpl.plot_param_importances, vis.plot_param_importances))
    html_parts = []
    for name, mpl_plot, plotly_plot in plots:
        try:
            ax = mpl_plot(study)
        except (ValueError, RuntimeError) as exc:  # e.g. importances need variance
            print(f"note: no {name} plot ({exc})")
            continue
        fig = ax.figure if hasattr(ax, "figure") else ax.flatten()[0].figure
        fig.set_size_inches(9, 5)
        fig.tight_layout()
        fig.savefig(out_dir / f"{name}.png", dpi=100)
        plt.close(fig)
        made.append(f"{name}.png")
        html_parts.append(plotly_plot(study).to_html(full_html=False, include_plotlyjs=not html_parts))
    if html_parts:
        write_text(out_dir / "plots.html", "<!doctype html><html><head><meta charset='utf-8'><title>"
                   f"{study.study_name}</title></head><body>" + "\n".join(html_parts) + "</body></html>")
        made.append("plots.html")
    return made
