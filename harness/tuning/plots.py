"""The study's pictures: optuna.visualization's optimisation history, intermediate values and importances, as PNG
(its matplotlib backend, for report.md) and as one offline interactive page (plotly, plots.html)."""
from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import optuna
from optuna.trial import TrialState

from harness.common.fileio import write_text


def history(study: optuna.Study, validated_best: int | None, validated: Sequence[Any] = ()) -> Any:
    """Trial values by trial number, the running best of the tuning values, the baseline trial and the trial
    whose configuration validated best (which need not be the tuning best: validation rejects lucky trials); and
    each configuration validation retrained (`validated`: records with trial, mean, ci, baseline) at its validated
    score with its CI, beside its trial, so the picture shows the numbers the verdict compares."""
    import matplotlib.pyplot as plt

    from harness.tuning.baseline import is_baseline

    fig, ax = plt.subplots()
    done = [t for t in study.trials if t.state == TrialState.COMPLETE and t.value is not None]
    pruned = [t for t in study.trials if t.state == TrialState.PRUNED and t.intermediate_values]
    ax.scatter([t.number for t in done], [t.value for t in done], s=18, color="tab:blue", label="complete trial")
    if pruned:
        ax.scatter([t.number for t in pruned], [t.intermediate_values[max(t.intermediate_values)] for t in pruned],
                   s=18, marker="x", color="grey", label="pruned (last reported value)")
    if done:
        maximize = study.direction == optuna.study.StudyDirection.MAXIMIZE
        best, xs, ys = None, [], []
        for t in sorted(done, key=lambda t: t.number):
            v = float(t.value or 0.0)  # COMPLETE trials have values
            best = v if best is None or (v > best if maximize else v < best) else best
            xs.append(t.number)
            ys.append(best)
        ax.step(xs, ys, where="post", color="tab:blue", alpha=0.5, label="best tuning value so far")
    for t in done:
        if is_baseline(t):
            ax.scatter([t.number], [t.value], s=90, marker="D", facecolors="none", edgecolors="black",
                       label=f"baseline: the study file's own (trial {t.number})")
        if validated_best is not None and t.number == validated_best:
            ax.scatter([t.number], [t.value], s=200, marker="*", color="tab:orange", zorder=3,
                       label=f"validated best (trial {t.number}), at its tuning value")
    for v in validated:
        if v.trial is None:
            continue
        colour = "black" if v.baseline else "tab:orange"
        ax.errorbar([v.trial + 0.35], [v.mean], yerr=[[v.mean - v.ci[0]], [v.ci[1] - v.mean]], fmt="s",
                    color=colour, markersize=6, capsize=3, zorder=4,
                    label=f"{'baseline' if v.baseline else f'trial {v.trial}'} validated on fresh seeds: "
                          f"{v.mean:.1f} [{v.ci[0]:.1f}, {v.ci[1]:.1f}]")
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("trial")
    ax.set_ylabel("objective (tuning seeds)")
    ax.set_title(f"{study.study_name}: optimisation history")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return ax


def intermediate(study: optuna.Study, top: int = 5) -> Any:
    """Every trial's reported values by env step, thin and grey; the top complete trials and the baseline drawn
    over them with a legend of at most `top` + 1 entries, however many trials there are."""
    import matplotlib.pyplot as plt

    from harness.tuning.baseline import is_baseline
    from harness.tuning.study import complete_trials

    fig, ax = plt.subplots()
    for t in study.trials:
        if t.intermediate_values:
            steps = sorted(t.intermediate_values)
            ax.plot(steps, [t.intermediate_values[s] for s in steps], color="grey", alpha=0.25, linewidth=0.8)
    for t in complete_trials(study)[:top]:
        steps = sorted(t.intermediate_values)
        ax.plot(steps, [t.intermediate_values[s] for s in steps], linewidth=1.8, label=f"trial {t.number}: {t.value:.1f}")
    for t in study.trials:
        if is_baseline(t) and t.intermediate_values:
            steps = sorted(t.intermediate_values)
            ax.plot(steps, [t.intermediate_values[s] for s in steps], color="black", linestyle="--", linewidth=1.5,
                    label=f"baseline (trial {t.number})")
    from harness.reports.plots import steps_axis

    steps_axis(ax)
    ax.set_xlabel("env steps")
    ax.set_ylabel("mean evaluation return over the trial's seeds")
    ax.set_title(f"{study.study_name}: intermediate values (grey: all {len(study.trials)} trials)")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8, loc="best")
    return ax


def write_plots(study: optuna.Study, out_dir: Path, validated_best: int | None = None,
                validated: Sequence[Any] = ()) -> list[str]:
    """PNG (ours: history and intermediate values; optuna.visualization's matplotlib backend: importances) and one
    offline HTML (plotly) per study."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import optuna.visualization as vis
    import optuna.visualization.matplotlib as vmpl

    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)

    out_dir.mkdir(parents=True, exist_ok=True)
    made = []
    complete = [t for t in study.trials if t.state == TrialState.COMPLETE]
    plots = [("optimization_history", lambda st: history(st, validated_best, validated),
              vis.plot_optimization_history)]
    if any(t.intermediate_values for t in study.trials):  # a study tuned for time reports none
        plots.append(("intermediate_values", intermediate, vis.plot_intermediate_values))
    if len({t.value for t in complete}) >= 2 and len(study.best_trial.params) >= 1:  # a tie has nothing to rank
        plots.append(("param_importances", vmpl.plot_param_importances, vis.plot_param_importances))
    html_parts = []
    for name, mpl_plot, plotly_plot in plots:
        try:
            with warnings.catch_warnings():  # Optuna's caveats on the importances: report.md states them
                warnings.simplefilter("ignore", UserWarning)
                ax = mpl_plot(study)
                html = plotly_plot(study).to_html(full_html=False, include_plotlyjs=not html_parts)
        except (ValueError, RuntimeError) as exc:  # e.g. importances need variance
            print(f"note: no {name} plot ({exc})")
            continue
        if name == "param_importances" and len(complete) < 30:  # the figure carries report.md's caveat
            ax.set_xlabel(f"{ax.get_xlabel()}\n(caveat: {len(complete)} complete trials are too few to rank "
                          "parameters;\nthis describes these trials, the ablation measures factors)", fontsize=9)
        fig = ax.figure if hasattr(ax, "figure") else ax.flatten()[0].figure
        fig.set_size_inches(9, 5)
        fig.tight_layout()
        fig.savefig(out_dir / f"{name}.png", dpi=100)
        plt.close(fig)
        made.append(f"{name}.png")
        html_parts.append(html)
    if html_parts:
        write_text(out_dir / "plots.html", "<!doctype html><html><head><meta charset='utf-8'><title>"
                   f"{study.study_name}</title></head><body>" + "\n".join(html_parts) + "</body></html>")
        made.append("plots.html")
    return made
