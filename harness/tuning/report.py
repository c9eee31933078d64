"""report.md: a StudyResult in words. The answer first (tuned against the study file's own configuration), then
what the study did (trials by state, time), the race, the validated configurations, the ablation, top trials,
parameter importances, failed trials, the exploratory look at lecture notes 004's claim, and its pictures.
Everything here formats what the stages decided and measured; nothing is computed or trained."""
from __future__ import annotations

import json
from pathlib import Path

import optuna
from optuna.trial import TrialState

from harness.common import format as fmt
from harness.experiment.evaluations import learning_starts
from harness.experiment.seeds import TUNING_SEED_BASE
from harness.tuning.ablation import AblationResult
from harness.tuning.claims import Exploratory, Importances
from harness.tuning.config import TuneConfig, TuneSettings
from harness.tuning.racing import Race
from harness.tuning.result import StudyResult
from harness.tuning.space import decode
from harness.tuning.study import complete_trials, fail_reason, is_not_run
from harness.tuning.validation import Validation


def scale(cfg: TuneConfig) -> str:
    """What the numbers mean on this env: its maximum where gymnasium knows a reward threshold."""
    import gymnasium as gym

    from harness.experiment.envs import episode_cap

    try:
        spec = gym.spec(cfg.base.env_id)
    except Exception:  # noqa: BLE001 - an env id gymnasium does not know has no scale to show
        return ""
    parts = []
    cap = episode_cap(cfg.base.env_id)
    if cap is not None:
        parts.append(f"the most a {cfg.base.env_id} episode can score is {cap:g}")
    if spec.reward_threshold is not None:
        parts.append(f"gymnasium counts {spec.reward_threshold:g} as solved")
    return ("Scale: " + "; ".join(parts) + ".") if parts else ""


def metric_words(cfg: TuneConfig) -> str:
    """The objective as a noun phrase: "the mean of the last 3 evaluations"."""
    return cfg.spec.objective.describe().replace("maximize the mean over seeds of ", "").replace(
        "minimize the mean over seeds of ", "")


def answer(cfg: TuneConfig, v: Validation) -> list[str]:
    """## Did tuning help? — tuned against the study file's own configuration, same budget, same fresh seeds."""
    said, tuned = v.verdict, v.best_tuned
    if said is None or tuned is None:
        return ["## Did tuning help?", "", "Not answered: validation did not run both the baseline and a tuned "
                "configuration (see --top-k).", ""]
    metric = metric_words(cfg)
    lines = ["## Did tuning help?", "", "**" + said.sentence(metric) + "**", ""]
    if v.winner is not None and v.winner.baseline and v.winner.mean == tuned.mean:
        lines.append("best.toml holds the study file's own configuration: the tuned one validated exactly as high "
                     "(a tie), and a tie keeps what the study file has.")
    elif v.winner is not None and v.winner.baseline:
        lines.append("best.toml holds the study file's own configuration: it validated higher than every tuned "
                     "one, so the tuned values were not adopted.")
    else:
        lines.append(f"best.toml holds trial {tuned.trial}'s configuration (the best validated).")
    lines += ["", budget_story(cfg)]
    full = v.full_verdict
    if full is not None:
        lines += ["", f"At the study file's own budget ({full.budget:,} steps), on the same seeds: "
                  f"{full.sentence(metric)}"]
    elif cfg.spec.file_budget > cfg.base.total_timesteps:
        lines += ["", f"Not measured at the study file's own budget ({cfg.spec.file_budget:,} steps; tuning used "
                  f"{cfg.base.total_timesteps:,}): `--full-budget` trains both there on the same seeds."]
    words = scale(cfg)
    if words:
        lines += ["", words]
    return lines + [""]


def budget_story(cfg: TuneConfig) -> str:
    """What `harness.train NAME --params best.toml` runs, and what `harness.train NAME` alone runs."""
    b = cfg.base
    line = (f"`python -m harness.train {b.name} --params {typed_path(cfg.study_dir / 'best.toml')}` trains what was "
            f"validated here: {b.total_timesteps:,} steps per run, evaluated every {b.eval_freq:,} steps on "
            f"{b.eval_episodes} episodes ({b.eval_envs} evaluation env{'s' if b.eval_envs != 1 else ''}), best.toml's "
            "`[experiment]` table")
    if cfg.spec.file_budget != b.total_timesteps:
        line += (f"; `python -m harness.train {b.name}` without it trains the study file's own configuration at its "
                 f"own {cfg.spec.file_budget:,} steps")
    return line + "."


def typed_path(path: Path) -> str:
    """The path as a user would type it: relative to the working directory when it is below it."""
    try:
        return Path(path).resolve().relative_to(Path.cwd()).as_posix()
    except ValueError:
        return Path(path).as_posix()


def race_lines(race: Race, cfg: TuneConfig) -> list[str]:
    """## The race: the leading candidates re-scored on the same fresh racing seeds before one is chosen."""
    if not race.entrants:
        return ["## The race", "", "No candidate finished the race (see the command's output).", ""]
    seeds = f"{len(race.seeds)} racing seeds ({race.seeds[0]:,} to {race.seeds[-1]:,}: no trial ran on them, nothing is reported on them)"
    field = len(race.entrants) + len(race.cut)
    how = (f"The {field} best distinct tuned trials by tuning value, each retrained on the same {seeds}"
           if not race.cut else
           f"The {field} best distinct tuned trials by tuning value, each retrained on the first of the same {seeds}; "
           f"the {len(race.entrants)} best by it on the others too (successive halving, `race_keep`)")
    lines = ["## The race", "",
             f"{how}; the best racing mean (its tuning seeds do not count) is the one validated. A trial's value on its "
             "own seeds is mostly seed noise: the race is what keeps the luckiest trial from being chosen.", "",
             "| trial | tuning value | racing mean [95% CI] | per racing seed | hyperparameters |", "|---|---|---|---|---|"]
    for i, e in enumerate(race.entrants + race.cut):
        hp = fmt.params(e.hyperparams)
        mark = " (chosen)" if i == 0 else " (cut after one seed)" if i >= len(race.entrants) else ""
        mean = f"{e.mean:.1f} [{e.ci[0]:.1f}, {e.ci[1]:.1f}]" if len(e.values) > 1 else f"{e.mean:.1f} (one seed)"
        lines.append(f"| {e.trial}{mark} | {e.tuning_value:.1f} | {mean} | {', '.join(f'{x:.1f}' for x in e.values)} "
                     f"| {hp} |")
    return lines + [""]


MIN_IMPORTANCE_TRIALS = 30
"""Fewer complete trials than this: the PED-ANOVA ranking is printed with a caveat (it is fitted to noisy values of few
adaptively sampled points, and designed effects come from the ablation)."""


def ablation_lines(result: AblationResult, cfg: TuneConfig, episode_length: float | None) -> list[str]:
    """The designed experiment: one factor at a time from each start point, with verdicts."""
    plan = result.plan
    steps = f"{cfg.base.total_timesteps:,}"
    lines = ["## The claim, tested by ablation", "",
             (f"Claim: {plan.claim}. " if plan.claim else "") +
             ("From the claimed configuration (the validated best tuned configuration with every factor at the "
              "claim's value), each factor alone set to its alternative, the rest of the claim held. "
              if "claim" in plan.starts else "") +
             ("From the start point as it was, one factor at a time set to the claim's value and to its "
              "alternative, everything else held. " if set(plan.starts) - {"claim"} else "") +
             f"Each configuration trained on seeds {fmt.seeds(list(plan.seeds))} (disjoint from tuning, racing and validation "
             f"seeds) at {steps} steps. Difference = mean score with the claim's value minus with the alternative, "
             "95% CI (Welch's t): *supported* above 0, *refuted* below, else *inconclusive*; *not tested* when the "
             "two values act the same (the same effective runs, or identical scores on every seed).", ""]
    if result.anneals and episode_length:
        lines += [f"Anneal lengths, counted where they act: SB3 anneals epsilon from step 0 over exploration_fraction"
                  f" x {steps} steps but acts at random until learning_starts = {learning_starts(cfg.base):,}, so "
                  f"only the anneal after that step changes a run; episodes at {episode_length:.1f} steps each (the "
                  "random policy's mean length): "
                  + "; ".join(f"{value}: {words}" for value, words in result.anneals.items()) + ".", ""]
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
    if cfg.settings.pruner == "none":
        return ""
    return f" (no trial pruned before step {cfg.prune_warmup:,})"


def header(r: StudyResult) -> list[str]:
    """What the study is and what its trials did."""
    cfg, s, trials = r.cfg, r.cfg.settings, r.study.trials
    skipped = [t for t in trials if is_not_run(t)]
    ran = [t for t in trials if t.datetime_start and t.datetime_complete and t not in skipped]
    span = (max(t.datetime_complete for t in ran) - min(t.datetime_start for t in ran)).total_seconds() if ran else 0  # type: ignore[type-var,operator]  # ran: both set
    by_state = {st.name: sum(t.state == st and t not in skipped for t in trials) for st in TrialState}
    by_state["NOT RUN (budget already taken)"] = len(skipped)
    return [f"Experiment `{cfg.base.name}` ({cfg.base.algo} on {cfg.base.env_id}, {cfg.base.total_timesteps:,} steps "
            f"per run). Objective: {cfg.spec.objective.describe()}. Sampler: {s.sampler} (seed {s.sampler_seed}); "
            f"pruner: {s.pruner}{pruning(cfg)}; {s.seeds_words()}"
            f" (derived from study and trial number, >= {TUNING_SEED_BASE:,}). Storage: "
            f"`{'journal.log (in this folder)' if cfg.storage_url is None else cfg.describe_storage()}`.", "",
            f"Trials{budget_words(s)}: " + ", ".join(f"{n.lower()} {c}" for n, c in by_state.items() if c) +
            (f"; from the first trial's start to the last one's end: {span / 60:.1f} min." if span else ".") +
            f" {schedule_words(r.study)}", ""]


def schedule_words(study: optuna.Study) -> str:
    """How the study's trials were scheduled (harness.tuning.schedule), and what waiting for their turn cost."""
    window = int(study.user_attrs.get("window", 0))
    if not window:
        return ("Free schedule: each trial saw whatever had finished when it started, so a study with several "
                "workers need not draw the same trials twice.")
    waits = [float(t.user_attrs["waited_s"]) for t in study.trials if "waited_s" in t.user_attrs]
    cost = (f"{len(waits)} trial{'s' if len(waits) != 1 else ''} waited for {'their' if len(waits) != 1 else 'its'} "
            f"turn, {sum(waits):.1f} s in all" if waits else "no trial waited half a second for its turn")
    return (f"In order, window {window}: each trial was drawn and judged on the trials up to {window} numbers "
            f"before it, finished (the same study with any number of workers); {cost}.")


def budget_words(s: TuneSettings) -> str:
    """The study's budget when `[tune] budget` counts env steps (else nothing: `trials` finished trials)."""
    if s.budget == "trials":
        return ""
    return (f" (a budget of {s.trials} full runs' worth of env steps, `[tune] budget = \"steps\"`: a pruned "
            "trial counts the share of a run it trained)")


def given_lines(r: StudyResult) -> list[str]:
    """The configurations tried before the sampler drew any, and why there is no baseline trial if there is none."""
    trials = r.study.trials
    given = [f"trial {t.number} is the study file's own configuration (the baseline)" for t in trials
             if t.user_attrs.get("baseline")]
    given += [f"trial {t.number} is the {t.user_attrs['enqueued']} ([tune] enqueue: the study file's configuration "
              "with the [ablation] claim's values), tried once like any other" for t in trials if t.user_attrs.get("enqueued")]
    lines = ["Before the sampler drew any trial: " + "; ".join(given) + ".", ""] if given else []
    if r.cfg.spec.baseline_note:
        lines += [f"Note: {r.cfg.spec.baseline_note}.", ""]
    return lines


def validated_lines(cfg: TuneConfig, v: Validation) -> list[str]:
    if not v.validated:
        return []
    best, objective = v.validated[0], cfg.spec.objective
    timed = objective.for_time
    lines = ["## Validated on fresh seeds", "",
             f"The study file's own configuration (the baseline) and the top tuned configurations, retrained on "
             f"seeds {fmt.seeds(best.seeds)} at {best.budget:,} steps. *Score*: {objective.describe()} "
             "(the objective; evaluations of an untrained policy never count); *final*: the final evaluation "
             "of the last policy (what the leaderboard ranks by), beside it."
             + (f" *Stayed solved*: runs whose every evaluation after the first >= {objective.threshold:g}, "
                "and the final one, stayed >= it (validation runs train the whole budget)." if timed else ""), "",
             "| configuration | trial | tuning value | score [95% CI] | per seed | final (mean) | "
             + ("stayed solved | " if timed else "") + "hyperparameters |",
             "|---|---|---|---|---|---|" + ("---|" if timed else "") + "---|"]
    for x in v.validated:
        hp = fmt.params(x.hyperparams)
        final = f"{sum(x.final) / len(x.final):.1f}" if x.final else ""
        tv = "" if x.tuning_value is None else f"{x.tuning_value:.2f}"
        stayed = f"{sum(x.stayed)} of {len(x.stayed)} | " if timed else ""
        lines.append(f"| {'baseline (study file)' if x.baseline else 'tuned'} | {'' if x.trial is None else x.trial} "
                     f"| {tv} | {x.mean:.2f} [{x.ci[0]:.2f}, {x.ci[1]:.2f}] | "
                     f"{', '.join(f'{y:.1f}' for y in x.values)} | {final} | {stayed}{hp} |")
    return lines + [""]


def top_lines(r: StudyResult) -> list[str]:
    lines = ["## Top trials", "", "| trial | value | per seed | hyperparameters |", "|---|---|---|---|"]
    for t in complete_trials(r.study)[:10]:
        hp = fmt.params(decode(r.cfg.spec.params, t.params))
        per_seed = ", ".join(f"{x:.1f}" for x in t.user_attrs.get("seed_values", []))
        what = " (baseline)" if t.user_attrs.get("baseline") else (
            f" ({t.user_attrs['enqueued']})" if t.user_attrs.get("enqueued") else "")
        lines.append(f"| {t.number}{what} | {t.value:.2f} | {per_seed} | {hp} |")
    return lines + [""]


def importance_lines(imp: Importances | None, cfg: TuneConfig, ablated: bool) -> list[str]:
    if imp is None:
        return []
    if imp.error:
        return [f"Parameter importances unavailable: {imp.error}", ""]
    n = cfg.settings.seeds_per_trial
    lines = ["## Parameter importances (PED-ANOVA, Optuna's default evaluator; complete trials)", ""]
    lines += [f"Optuna: {note}" for note in imp.notes] + ([""] if imp.notes else [])
    if imp.complete < MIN_IMPORTANCE_TRIALS:
        lines += [f"**Caveat: {imp.complete} complete trials are too few to rank parameters** (fewer than "
                  f"{MIN_IMPORTANCE_TRIALS}; each trial's value is a noisy score from {n} seed{'s' if n != 1 else ''}, "
                  "and TPE samples adaptively). Read this as a description of these trials, not as which parameters "
                  "matter: " + ("the designed ablation above measures the claimed factors one at a time."
                                if ablated else "a designed ablation ([ablation]) measures that."), ""]
    return lines + ["| parameter | importance |", "|---|---|"] + [f"| {k} | {v:.3f} |" for k, v in imp.values.items()] + [""]


def failed_lines(r: StudyResult) -> list[str]:
    trials = r.study.trials
    failed = [t for t in trials if t.state == TrialState.FAIL and not is_not_run(t)]
    if not failed:
        return []
    return ["## Failed trials", ""] + [f"- trial {t.number}: {fail_reason(t, trials)}" for t in failed] + [""]


def exploratory_lines(x: Exploratory | None) -> list[str]:
    if x is None:
        return []
    lines = ["## Exploratory: the claim of lecture notes 004 in the tuning trials", "",
             "**Caveat: not a test.** TPE samples adaptively, so these groups of trials are confounded (a setting "
             "that did well early is sampled with the other settings it did well with); the verdicts of the claim "
             "come from the designed ablation above, where one factor changes at a time. Lecture notes 004 report "
             "that SLM Lab's tuning of its CartPole DQN found one hidden layer of 64 tanh units, a learning rate near "
             "0.02 and exploration annealed over ~10 episodes beating 50 or 100. Here: the mean objective of trials "
             "with the claimed setting minus that of the others (for the anneal, of those annealing over 50-100 "
             "episodes), with a 95% CI (Welch's t). Anneal length in episodes = (exploration_fraction x "
             f"{x.steps:,} steps - learning_starts {x.learning_starts:,}) / {x.episode_length:.1f} steps per episode "
             "(the random policy's mean episode length, 200 seeded episodes): SB3 acts at random until learning "
             "starts, so only the anneal after it acts (0 when it ends before).", "",
             "| setting | trials with / without | pruned with / without | mean with | mean without | difference [95% CI] | pattern |",
             "|---|---|---|---|---|---|---|"]
    for g in x.groups:
        counts = f"| {g.label} | {g.n_with} / {g.n_without} | {g.pruned_with} / {g.pruned_without} |"
        if g.difference is None:
            lines.append(f"{counts} | | too few trials | |")
            continue
        d, lo, hi = g.difference
        lines.append(f"{counts} {g.mean_with:.1f} | {g.mean_without:.1f} | {d:+.1f} [{lo:+.1f}, {hi:+.1f}] | "
                     f"{g.pattern} |")
    return lines + [""]


def pending_ablation_lines(cfg: TuneConfig, why: str) -> list[str]:
    """The ablation's place in a report without it: written once validation answered, while the ablation trains
    (`why` "running"), or by --report of a study whose ablation has not finished ("not run")."""
    plan = cfg.spec.ablation
    assert plan is not None
    what = f"the claim ({plan.claim}) tested on seeds {fmt.seeds(plan.seeds)}"
    first = (f"Running when this report was written: {what}. `harness.tune` rewrites this report with its table "
             "when it ends; if the command was stopped first, the same command resumes the ablation from its "
             "finished runs." if why == "running" else
             f"Not run to its end ({what}): the command that made this study was stopped before the ablation "
             f"ended, or ran with --no-ablation. `python -m harness.tune {cfg.spec.name}` (without --no-ablation) "
             "runs it from whatever runs it finished and rewrites this report.")
    return ["## The claim, tested by ablation", "", f"{first} It does not change the answer above.", ""]


def render(r: StudyResult, plots: list[str]) -> str:
    """report.md of a StudyResult; `plots` are the picture files written beside it."""
    cfg = r.cfg
    lines = [f"# Study {cfg.spec.name}", "", *answer(cfg, r.validation), *header(r), *given_lines(r)]
    if r.race is not None:
        lines += race_lines(r.race, cfg)
    lines += validated_lines(cfg, r.validation)
    if r.ablation is not None:
        lines += ablation_lines(r.ablation, cfg, r.episode_length)
    elif r.ablation_pending:
        lines += pending_ablation_lines(cfg, r.ablation_pending)
    lines += top_lines(r) + importance_lines(r.importances, cfg, r.ablation is not None) + failed_lines(r)
    lines += exploratory_lines(r.exploratory)
    if plots:
        lines += ["## Plots", ""] + [f"![{p}]({p})" for p in plots if p.endswith(".png")]
        lines += [f"The same, interactive: `{p}` beside this report (a page of several MB, kept out of git; "
                  f"`python -m harness.tune {cfg.spec.name} --report` makes it again where the study's journal is)."
                  for p in plots if not p.endswith(".png")] + [""]
    return "\n".join(lines)
