"""After a study: validate the best configurations on fresh seeds, write best.toml, trials.csv, report.md, plots.

Validation retrains each of the top-k configurations on the validation seeds (default 0-4, never used by any
trial) through the ordinary training path, into ordinary run folders (results/runs/<name>/<config-id>/), so the
tuned configuration shows up in leaderboards as its own row and `harness.train --params best.toml --seeds 0-4`
finds those runs complete. The configuration with the best validated score is the one written to best.toml.
"""
from __future__ import annotations

import json
import statistics
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import optuna
from optuna.trial import TrialState

from harness.fileio import write_text, write_toml
from harness.launch import run_many
from harness.search import apply_params, nest
from harness.stats import bootstrap_ci, mean_difference_ci
from harness.study import BUDGET_REASON, TuneConfig, best_trials, describe_storage
from harness.trial import TUNING_SEED_BASE


@dataclass
class Validated:
    trial: int
    tuning_value: float
    hyperparams: dict  # dotted names -> values
    config_id: str
    seeds: list[int]
    values: list[float]
    mean: float
    ci: tuple[float, float]
    run_dirs: list[str]


def validate_top(cfg: TuneConfig, study: optuna.Study, k: int, seeds: list[int], workers: int,
                 results: Path, report=print) -> list[Validated]:
    assert all(s < TUNING_SEED_BASE for s in seeds), "validation seeds must differ from tuning seeds"
    out = []
    for trial, values in best_trials(study, cfg.params, k):
        exp = apply_params(cfg.base, values)
        report(f"validating trial {trial.number} (tuning value {trial.value:.2f}) on seeds {seeds[0]}-{seeds[-1]}")
        outcomes = run_many([(exp, s) for s in seeds], results, workers=workers, command=cfg.command)
        ok = [o for o in outcomes if o.ok]
        scores = [cfg.objective.of_run(o.result.path) for o in sorted(ok, key=lambda o: o.seed)]
        if not scores:
            report(f"  every validation run of trial {trial.number} failed: {outcomes[0].error}")
            continue
        v = Validated(trial=trial.number, tuning_value=float(trial.value), hyperparams=values,
                      config_id=exp.config_id(), seeds=sorted(o.seed for o in ok), values=scores,
                      mean=statistics.fmean(scores), ci=bootstrap_ci(scores),
                      run_dirs=[str(o.result.path.relative_to(results)) for o in sorted(ok, key=lambda o: o.seed)])
        report(f"  validated {v.mean:.2f} [{v.ci[0]:.2f}, {v.ci[1]:.2f}] over {len(scores)} seeds")
        out.append(v)
    maximize = cfg.objective.direction == "maximize"
    return sorted(out, key=lambda v: v.mean, reverse=maximize)


def save_validated(path: Path, validated: list[Validated]) -> None:
    write_text(path, json.dumps([v.__dict__ for v in validated], indent=2) + "\n")


def load_validated(path: Path) -> list[Validated]:
    if not path.is_file():
        return []
    return [Validated(**{**d, "ci": tuple(d["ci"])}) for d in json.loads(path.read_text())]


def write_best(path: Path, cfg: TuneConfig, best: Validated) -> None:
    data = {
        "experiment": {"total_timesteps": cfg.base.total_timesteps, "eval_freq": cfg.base.eval_freq,
                       "eval_episodes": cfg.base.eval_episodes},
        "hyperparams": nest({**_flat(cfg.base.hyperparams), **best.hyperparams}),
        "validation": {"study": cfg.study_name, "trial": best.trial, "objective": cfg.objective.describe(),
                       "score": best.mean, "ci95": list(best.ci), "seeds": best.seeds, "per_seed": best.values,
                       "tuning_value": best.tuning_value, "config_id": best.config_id, "runs": best.run_dirs},
    }
    header = (f"# Tuned by `python -m harness.tune {cfg.study_name}`: the configuration with the best validated score.\n"
              f"# Use it with: python -m harness.train {cfg.base.name} --params {_shown(path)}\n")
    write_toml(path, data, header=header)


def _shown(path: Path) -> str:
    """The path as a user would type it: relative to the working directory when it is below it."""
    try:
        return Path(path).resolve().relative_to(Path.cwd()).as_posix()
    except ValueError:
        return Path(path).as_posix()


def _flat(table: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in table.items():
        if isinstance(v, dict) and k == "policy_kwargs":
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def write_trials_csv(study: optuna.Study, path: Path) -> None:
    df = study.trials_dataframe(attrs=("number", "value", "state", "datetime_start", "duration", "params",
                                       "user_attrs"))
    write_text(path, df.to_csv(index=False))


def write_plots(study: optuna.Study, out_dir: Path) -> list[str]:
    """PNG (matplotlib backend of optuna.visualization) and one offline HTML (plotly) per study."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import warnings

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


# ---- seed 004's claim -------------------------------------------------------------------------------------------
def random_episode_length(env_id: str = "CartPole-v1", episodes: int = 200, seed: int = 0) -> float:
    """Mean episode length of the uniformly random policy: how many steps an early, exploring episode lasts."""
    import gymnasium as gym

    env = gym.make(env_id)
    env.action_space.seed(seed)
    lengths = []
    for i in range(episodes):
        env.reset(seed=seed + i)
        n, done = 0, False
        while not done:
            _, _, term, trunc, _ = env.step(env.action_space.sample())
            n, done = n + 1, term or trunc
        lengths.append(n)
    return float(np.mean(lengths))


def seed004_verdicts(study: optuna.Study, cfg: TuneConfig) -> list[str]:
    """Test each part of seed 004's SLM Lab claim against the study's complete trials: the claimed group's mean
    objective against the rest, with a 95% bootstrap CI of the difference. supported = CI above 0."""
    names = {p.name for p in cfg.params}
    needed = {"policy_kwargs.net_arch", "policy_kwargs.activation_fn", "learning_rate", "exploration_fraction"}
    if not needed <= names:
        return []
    trials = [t for t in study.trials if t.state == TrialState.COMPLETE]
    pruned = [t for t in study.trials if t.state == TrialState.PRUNED]
    ep_len = random_episode_length(cfg.base.env_id)
    steps = cfg.base.total_timesteps

    def anneal_episodes(t) -> float:
        return t.params["exploration_fraction"] * steps / ep_len

    parts = [
        ("a single hidden layer of 64 units", lambda t: t.params["policy_kwargs.net_arch"] == "[64]"),
        ("tanh activations", lambda t: t.params["policy_kwargs.activation_fn"] == "tanh"),
        ("a learning rate near 0.02 (0.01-0.04)", lambda t: 0.01 <= t.params["learning_rate"] <= 0.04),
        ("exploration annealed over about 10 episodes (<= 25) rather than 50-100",
         lambda t: anneal_episodes(t) <= 25),
    ]
    lines = ["## Seed 004's claim", "",
             "Seed 004 reports that SLM Lab's tuning of its CartPole DQN found one hidden layer of 64 tanh units, "
             "a learning rate near 0.02 and exploration annealed over ~10 episodes beating 50 or 100. Each part is "
             "tested on this study's complete trials: the mean objective of trials with the claimed setting minus "
             "that of the others, with a 95% bootstrap CI (fixed seed). *supported*: CI above 0; *refuted*: CI "
             "below 0; else *inconclusive*. Anneal length in episodes = exploration_fraction x "
             f"{steps:,} steps / {ep_len:.1f} steps per episode (the random policy's mean episode length, "
             "200 seeded episodes).", "",
             "| claim | trials with / without | pruned with / without | mean with | mean without | difference [95% CI] | verdict |",
             "|---|---|---|---|---|---|---|"]
    for label, has in parts:
        a = [t.value for t in trials if has(t)]
        b = [t.value for t in trials if not has(t)]
        pa, pb = sum(has(t) for t in pruned), sum(not has(t) for t in pruned)
        if len(a) < 2 or len(b) < 2:
            lines.append(f"| {label} | {len(a)} / {len(b)} | {pa} / {pb} | | | too few trials | inconclusive |")
            continue
        d, lo, hi = mean_difference_ci(a, b)
        verdict = "supported" if lo > 0 else "refuted" if hi < 0 else "inconclusive"
        lines.append(f"| {label} | {len(a)} / {len(b)} | {pa} / {pb} | {np.mean(a):.1f} | {np.mean(b):.1f} | "
                     f"{d:+.1f} [{lo:+.1f}, {hi:+.1f}] | **{verdict}** |")
    return lines + [""]


# ---- report.md --------------------------------------------------------------------------------------------------
def write_report(path: Path, study: optuna.Study, cfg: TuneConfig, validated: list[Validated],
                 plots: list[str]) -> None:
    trials = study.trials
    skipped = [t for t in trials if t.user_attrs.get("fail_reason") == BUDGET_REASON]
    ran = [t for t in trials if t.datetime_start and t.datetime_complete and t not in skipped]
    span = (max(t.datetime_complete for t in ran) - min(t.datetime_start for t in ran)).total_seconds() if ran else 0
    by_state = {s.name: sum(t.state == s and t not in skipped for t in trials) for s in TrialState}
    by_state["NOT RUN (budget already taken)"] = len(skipped)
    maximize = study.direction == optuna.study.StudyDirection.MAXIMIZE
    complete = sorted([t for t in trials if t.state == TrialState.COMPLETE], key=lambda t: t.value, reverse=maximize)
    lines = [f"# Study {cfg.study_name}", "",
             f"Experiment `{cfg.base.name}` ({cfg.base.algo} on {cfg.base.env_id}, {cfg.base.total_timesteps:,} steps "
             f"per run). Objective: {cfg.objective.describe()}. Sampler: {cfg.sampler} (seed {cfg.sampler_seed}); "
             f"pruner: {cfg.pruner}; {cfg.seeds_per_trial} seeds per trial (derived from study and trial number, "
             f">= {TUNING_SEED_BASE:,}). Storage: "
             f"`{'journal.log (in this folder)' if cfg.storage_url is None else describe_storage(cfg)}`.", "",
             "Trials: " + ", ".join(f"{n.lower()} {c}" for n, c in by_state.items() if c) +
             (f"; from the first trial's start to the last one's end: {span / 60:.1f} min." if span else "."), ""]
    if validated:
        best = validated[0]
        lines += ["## Validated on fresh seeds", "",
                  f"The top {len(validated)} configurations retrained on seeds {best.seeds}; best.toml holds the best.", "",
                  "| trial | tuning value | validated mean [95% CI] | per seed | hyperparameters |", "|---|---|---|---|---|"]
        for v in validated:
            hp = ", ".join(f"{k}={json.dumps(val)}" for k, val in sorted(v.hyperparams.items()))
            lines.append(f"| {v.trial} | {v.tuning_value:.2f} | {v.mean:.2f} [{v.ci[0]:.2f}, {v.ci[1]:.2f}] | "
                         f"{', '.join(f'{x:.1f}' for x in v.values)} | {hp} |")
        lines.append("")
    lines += ["## Top trials", "", "| trial | value | per seed | hyperparameters |", "|---|---|---|---|"]
    for t in complete[:10]:
        hp = ", ".join(f"{k}={v}" for k, v in sorted(t.params.items()))
        per_seed = ", ".join(f"{x:.1f}" for x in t.user_attrs.get("seed_values", []))
        lines.append(f"| {t.number} | {t.value:.2f} | {per_seed} | {hp} |")
    lines.append("")
    if len(complete) >= 3:
        try:
            imp = optuna.importance.get_param_importances(study)
            lines += ["## Parameter importances (fANOVA, complete trials)", "", "| parameter | importance |",
                      "|---|---|"] + [f"| {k} | {v:.3f} |" for k, v in imp.items()] + [""]
        except (ValueError, RuntimeError) as exc:
            lines += [f"Parameter importances unavailable: {exc}", ""]
    failed = [t for t in trials if t.state == TrialState.FAIL and t.user_attrs.get("fail_reason") != BUDGET_REASON]
    if failed:
        lines += ["## Failed trials", ""] + [f"- trial {t.number}: {t.user_attrs.get('fail_reason', 'unknown')}"
                                              for t in failed] + [""]
    lines += seed004_verdicts(study, cfg)
    if plots:
        lines += ["## Plots", ""] + [f"![{p}]({p})" if p.endswith(".png") else f"- [{p}]({p})" for p in plots] + [""]
    write_text(path, "\n".join(lines))
