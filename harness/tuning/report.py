"""report.md: what a study did (trials by state, time), its validated configurations, top trials, parameter
importances, failed trials, the claim of lecture notes 004 where the space allows testing it, and its pictures."""
from __future__ import annotations

import json
import warnings
from pathlib import Path

import optuna
from optuna.trial import TrialState

from harness.common.fileio import write_text
from harness.experiment.seeds import TUNING_SEED_BASE
from harness.tuning.ablation import AblationResult
from harness.tuning.claims import notes004_verdicts
from harness.tuning.racing import Race
from harness.tuning.study import TuneConfig, complete_trials
from harness.tuning.trial import BUDGET_REASON
from harness.tuning.validation import Validated, best_tuned, the_baseline, verdict


def scale(cfg: TuneConfig) -> str:
    """What the numbers mean on this env: its maximum where gymnasium knows a reward threshold."""
    import gymnasium as gym

    try:
        spec = gym.spec(cfg.base.env_id)
    except Exception:  # noqa: BLE001 - an env id gymnasium does not know has no scale to show
        return ""
    parts = []
    if spec.max_episode_steps and cfg.base.env_id.startswith("CartPole"):
        parts.append(f"the most a CartPole-v1 episode can score is {spec.max_episode_steps}")
    if spec.reward_threshold is not None:
        parts.append(f"gymnasium counts {spec.reward_threshold:g} as solved")
    return ("Scale: " + "; ".join(parts) + ".") if parts else ""


def metric_words(cfg: TuneConfig) -> str:
    """The objective as a noun phrase: "the mean of the last 3 evaluations"."""
    return cfg.objective.describe().replace("maximize the mean over seeds of ", "").replace(
        "minimize the mean over seeds of ", "")


def answer(cfg: TuneConfig, validated: list[Validated], full: list[Validated] | None) -> list[str]:
    """## Did tuning help? — tuned against the study file's own configuration, same budget, same fresh seeds."""
    tuned, base = best_tuned(validated), the_baseline(validated)
    if tuned is None or base is None:
        return ["## Did tuning help?", "", "Not answered: validation did not run both the baseline and a tuned "
                "configuration (see --top-k).", ""]
    metric = metric_words(cfg)
    lines = ["## Did tuning help?", "", "**" + verdict(tuned, base).sentence(metric) + "**", ""]
    winner = validated[0]
    if winner.baseline:
        lines.append("best.toml holds the study file's own configuration: it validated higher than every tuned "
                     "one, so the tuned values were not adopted.")
    else:
        lines.append(f"best.toml holds trial {tuned.trial}'s configuration (the best validated).")
    lines += ["", budget_story(cfg)]
    if full and len(full) == 2:
        ft, fb = full
        lines += ["", f"At the study file's own budget ({ft.budget:,} steps), on the same seeds: "
                  f"{verdict(ft, fb).sentence(metric)}"]
    elif cfg.file_budget and cfg.file_budget > cfg.base.total_timesteps:
        lines += ["", f"Not measured at the study file's own budget ({cfg.file_budget:,} steps; tuning used "
                  f"{cfg.base.total_timesteps:,}): `--full-budget` trains both there on the same seeds."]
    shown = scale(cfg)
    if shown:
        lines += ["", shown]
    return lines + [""]


def budget_story(cfg: TuneConfig) -> str:
    """What `harness.train NAME --params best.toml` runs, and what `harness.train NAME` alone runs."""
    b = cfg.base
    from harness.tuning.outputs import _shown

    line = (f"`python -m harness.train {b.name} --params {_shown(cfg.study_dir / 'best.toml')}` trains what was validated here: {b.total_timesteps:,} steps per run, evaluated every "
            f"{b.eval_freq:,} steps on {b.eval_episodes} episodes ({b.eval_envs} evaluation env"
            f"{'s' if b.eval_envs != 1 else ''}), best.toml's `[experiment]` table")
    if cfg.file_budget and cfg.file_budget != b.total_timesteps:
        line += (f"; `python -m harness.train {b.name}` without it trains the study file's own configuration at its "
                 f"own {cfg.file_budget:,} steps")
    return line + "."


def race_lines(race: Race, cfg: TuneConfig) -> list[str]:
    """## The race: the leading candidates re-scored on the same fresh racing seeds before one is chosen."""
    if not race.entrants:
        return ["## The race", "", "No candidate finished the race (see the command's output).", ""]
    lines = ["## The race", "",
             f"The {len(race.entrants)} best distinct tuned trials by tuning value, each retrained on the same "
             f"{len(race.seeds)} racing seeds ({race.seeds[0]:,} to {race.seeds[-1]:,}: no trial ran on them, nothing "
             f"is reported on them); the best racing mean (its tuning seeds do not count) is the one validated. A "
             "trial's value on its own seeds is mostly seed noise: the race is what keeps the luckiest trial from "
             "being chosen.", "",
             "| trial | tuning value | racing mean [95% CI] | per racing seed | hyperparameters |", "|---|---|---|---|---|"]
    for i, e in enumerate(race.entrants):
        hp = ", ".join(f"{k}={json.dumps(v)}" for k, v in sorted(e.hyperparams.items()))
        mark = " (chosen)" if i == 0 else ""
        lines.append(f"| {e.trial}{mark} | {e.tuning_value:.1f} | {e.mean:.1f} [{e.ci[0]:.1f}, {e.ci[1]:.1f}] | "
                     f"{', '.join(f'{x:.1f}' for x in e.values)} | {hp} |")
    return lines + [""]


MIN_IMPORTANCE_TRIALS = 30
"""Fewer complete trials than this: the PED-ANOVA ranking is printed with a caveat (it is fitted to noisy values of few
adaptively sampled points, and designed effects come from the ablation)."""


def ablation_lines(result: AblationResult, cfg: TuneConfig) -> list[str]:
    """The designed experiment: one factor at a time from each start point, with verdicts."""
    from harness.experiment.evaluations import learning_starts
    from harness.tuning.ablation import anneal
    from harness.tuning.claims import random_episode_length

    plan = result.plan
    steps = f"{cfg.base.total_timesteps:,}"
    lines = ["## The claim, tested by ablation", "",
             (f"Claim: {plan.claim}. " if plan.claim else "") +
             ("From the claimed configuration (the validated best tuned configuration with every factor at the "
              "claim's value), each factor alone set to its alternative, the rest of the claim held. "
              if "claim" in plan.starts else "") +
             ("From the start point as it was, one factor at a time set to the claim's value and to its "
              "alternative, everything else held. " if set(plan.starts) - {"claim"} else "") +
             f"Each configuration trained on seeds {list(plan.seeds)} (disjoint from tuning, racing and validation "
             f"seeds) at {steps} steps. Difference = mean score with the claim's value minus with the alternative, "
             "95% bootstrap CI: *supported* above 0, *refuted* below, else *inconclusive*; *not tested* when the "
             "two values act the same (the same effective runs, or identical scores on every seed).", ""]
    shown = [f for f in plan.factors if f.name == "exploration_fraction"]
    if shown and cfg.base.algo == "dqn":
        ep = random_episode_length(cfg.base.env_id)
        start = learning_starts(cfg.base)
        cell = next((v.with_claim.hyperparams for v in result.factors if v.factor.name == "exploration_fraction"), {})
        parts = []
        for f in shown:
            for value in (f.claim, f.alternative):
                after, eps0, last = anneal(cfg.base, {**cell, f.name: value})
                parts.append(f"{value:g}: epsilon {eps0:.2f} -> {last:.2f} over the {after:,} steps after learning "
                             f"starts (~{after / ep:.0f} episodes)" if after else
                             f"{value:g}: the anneal ends before learning starts (epsilon {last:.2f} throughout "
                             "learning)")
        lines += [f"Anneal lengths, counted where they act: SB3 anneals epsilon from step 0 over exploration_fraction"
                  f" x {steps} steps but acts at random until learning_starts = {start:,}, so only the anneal after "
                  f"that step changes a run; episodes at {ep:.1f} steps each (the random policy's mean length): "
                  + "; ".join(parts) + ".", ""]
    lines += ["| start | factor | claim | alternative | score with claim [95% CI] | with alternative [95% CI] | "
              "difference [95% CI] | verdict |", "|---|---|---|---|---|---|---|---|"]
    names = {"claim": "the claim", "best": "best tuned", "baseline": "baseline"}
    notes = []
    for v in result.factors + result.full:
        d, lo, hi = v.difference
        a, b = v.with_claim, v.with_alternative
        claim, alt = ((v.factor.claim, v.factor.alternative) if v.factor.name == "the full claim"
                      else (json.dumps(v.factor.claim), json.dumps(v.factor.alternative)))
        verdict = f"**{v.verdict}**"
        if v.same:
            notes.append(f"{v.factor.name} from {names[v.start]}: {v.same}.")
            verdict += f" ({len(notes)})"
        lines.append(f"| {names[v.start]} | {v.factor.name} | {claim} | {alt}"
                     f" | {a.mean:.1f} [{a.ci[0]:.1f}, {a.ci[1]:.1f}] | {b.mean:.1f} [{b.ci[0]:.1f}, {b.ci[1]:.1f}] | "
                     f"{d:+.1f} [{lo:+.1f}, {hi:+.1f}] | {verdict} |")
    lines.append("")
    lines += [f"({i}) Not tested: {n}" for i, n in enumerate(notes, 1)] + ([""] if notes else [])
    return lines + ["Every cell (configuration, per-seed scores) is in ablation.json.", ""]


def pruning(cfg: TuneConfig) -> str:
    if cfg.pruner == "none":
        return ""
    from harness.tuning.study import warmup_steps

    warm = warmup_steps(cfg.base) if cfg.prune_warmup is None else cfg.prune_warmup
    return f" (no trial pruned before step {warm:,})"


def write_report(path: Path, study: optuna.Study, cfg: TuneConfig, validated: list[Validated],
                 plots: list[str], full: list[Validated] | None = None,
                 ablation: AblationResult | None = None, race: Race | None = None) -> None:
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
             f"pruner: {cfg.pruner}{pruning(cfg)}; {cfg.seeds_per_trial} seed{'s' if cfg.seeds_per_trial != 1 else ''}"
             f" per trial (derived from study and trial number, >= {TUNING_SEED_BASE:,}). Storage: "
             f"`{'journal.log (in this folder)' if cfg.storage_url is None else cfg.describe_storage()}`.", "",
             "Trials: " + ", ".join(f"{n.lower()} {c}" for n, c in by_state.items() if c) +
             (f"; from the first trial's start to the last one's end: {span / 60:.1f} min." if span else "."), ""]
    lines[2:2] = answer(cfg, validated, full)  # the answer first, then what the study did
    given = [f"trial {t.number} is the study file's own configuration (the baseline)" for t in trials
             if t.user_attrs.get("baseline")]
    given += [f"trial {t.number} is the {t.user_attrs['enqueued']} ([tune] enqueue: the study file's configuration "
              "with the [ablation] claim's values), tried once like any other" for t in trials if t.user_attrs.get("enqueued")]
    if given:
        lines += ["Before the sampler drew any trial: " + "; ".join(given) + ".", ""]
    if cfg.baseline_note:
        lines += [f"Note: {cfg.baseline_note}.", ""]
    if race is not None:
        lines += race_lines(race, cfg)
    if validated:
        best = validated[0]
        lines += ["## Validated on fresh seeds", "",
                  f"The study file's own configuration (the baseline) and the top tuned configurations, retrained on "
                  f"seeds {best.seeds} at {best.budget:,} steps. *Score*: {cfg.objective.describe()} "
                  "(the objective; evaluations of an untrained policy never count); *final*: the final evaluation "
                  "of the last policy (what the leaderboard ranks by), beside it."
                  + (f" *Stayed solved*: runs whose every evaluation after the first >= {cfg.objective.threshold:g}, "
                     "and the final one, stayed >= it (validation runs train the whole budget)."
                     if cfg.objective.for_time else ""), "",
                  "| configuration | trial | tuning value | score [95% CI] | per seed | final (mean) | "
                  + ("stayed solved | " if cfg.objective.for_time else "") + "hyperparameters |",
                  "|---|---|---|---|---|---|" + ("---|" if cfg.objective.for_time else "") + "---|"]
        for v in validated:
            hp = ", ".join(f"{k}={json.dumps(val)}" for k, val in sorted(v.hyperparams.items()))
            final = f"{sum(v.final) / len(v.final):.1f}" if v.final else ""
            tv = "" if v.tuning_value is None else f"{v.tuning_value:.2f}"
            stayed = f"{sum(v.stayed)} of {len(v.stayed)} | " if cfg.objective.for_time else ""
            lines.append(f"| {'baseline (study file)' if v.baseline else 'tuned'} | {'' if v.trial is None else v.trial} "
                         f"| {tv} | {v.mean:.2f} [{v.ci[0]:.2f}, {v.ci[1]:.2f}] | "
                         f"{', '.join(f'{x:.1f}' for x in v.values)} | {final} | {stayed}{hp} |")
        lines.append("")
    if ablation is not None:
        lines += ablation_lines(ablation, cfg)
    lines += ["## Top trials", "", "| trial | value | per seed | hyperparameters |", "|---|---|---|---|"]
    for t in complete[:10]:
        hp = ", ".join(f"{k}={v}" for k, v in sorted(t.params.items()))
        per_seed = ", ".join(f"{x:.1f}" for x in t.user_attrs.get("seed_values", []))
        what = " (baseline)" if t.user_attrs.get("baseline") else (
            f" ({t.user_attrs['enqueued']})" if t.user_attrs.get("enqueued") else "")
        lines.append(f"| {t.number}{what} | {t.value:.2f} | {per_seed} | {hp} |")
    lines.append("")
    if len(complete) >= 3:
        try:
            with warnings.catch_warnings(record=True) as said:  # Optuna's own caveats go into the report, not
                warnings.simplefilter("always")                # onto the command's output
                imp = optuna.importance.get_param_importances(study)  # PED-ANOVA: Optuna 5's default evaluator
            lines += ["## Parameter importances (PED-ANOVA, Optuna's default evaluator; complete trials)", ""]
            lines += [f"Optuna: {w.message}" for w in said if issubclass(w.category, UserWarning)] + (
                [""] if said else [])
            if len(complete) < MIN_IMPORTANCE_TRIALS:
                lines += [f"**Caveat: {len(complete)} complete trials are too few to rank parameters** (fewer than "
                          f"{MIN_IMPORTANCE_TRIALS}; each trial's value is a noisy score from {cfg.seeds_per_trial} seed"
                          f"{'s' if cfg.seeds_per_trial != 1 else ''}, and TPE samples adaptively). Read "
                          "this as a description of these trials, not as which parameters matter: "
                          + ("the designed ablation above measures the claimed factors one at a time."
                             if ablation is not None else "a designed ablation ([ablation]) measures that."), ""]
            lines += ["| parameter | importance |", "|---|---|"] + [f"| {k} | {v:.3f} |" for k, v in imp.items()] + [""]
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
