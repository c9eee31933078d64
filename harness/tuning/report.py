"""report.md: what a study did (trials by state, time), its validated configurations, top trials, parameter
importances, failed trials, the claim of lecture notes 004 where the space allows testing it, and its pictures."""
from __future__ import annotations

import json
from pathlib import Path

import optuna
from optuna.trial import TrialState

from harness.common.fileio import write_text
from harness.experiment.seeds import TUNING_SEED_BASE
from harness.tuning.claims import notes004_verdicts
from harness.tuning.study import TuneConfig, complete_trials
from harness.tuning.trial import BUDGET_REASON
from harness.tuning.validation import Validated


def write_report(path: Path, study: optuna.Study, cfg: TuneConfig, validated: list[Validated],
                 plots: list[str]) -> None:
    trials = study.trials
    skipped = [t for t in trials if t.user_attrs.get("fail_reason") == BUDGET_REASON]
    ran = [t for t in trials if t.datetime_start and t.datetime_complete and t not in skipped]
    span = (max(t.datetime_complete for t in ran) - min(t.datetime_start for t in ran)).total_seconds() if ran else 0  # type: ignore[type-var,operator]  # ran: both set
    by_state = {s.name: sum(t.state == s and t not in skipped for t in trials) for s in TrialState}
    by_state["NOT RUN (budget already taken)"] = len(skipped)
    complete = complete_trials(study)
    lines = [f"# Study {cfg.study_name}", "",
             f"Experiment `{cfg.base.name}` ({cfg.base.algo} on {cfg.base.env_id}, {cfg.base.total_timesteps:,} steps "
             f"per run). Objective: {cfg.objective.describe()}. Sampler: {cfg.sampler} (seed {cfg.sampler_seed}); "
             f"pruner: {cfg.pruner}; {cfg.seeds_per_trial} seeds per trial (derived from study and trial number, "
             f">= {TUNING_SEED_BASE:,}). Storage: "
             f"`{'journal.log (in this folder)' if cfg.storage_url is None else cfg.describe_storage()}`.", "",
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
    lines += notes004_verdicts(study, cfg)
    if plots:
        lines += ["## Plots", ""] + [f"![{p}]({p})" if p.endswith(".png") else f"- [{p}]({p})" for p in plots] + [""]
    write_text(path, "\n".join(lines))
