"""One study, described once: what it is (`StudySpec`) and how it runs (`TuneSettings`), read from the study file
once and checked once, before any trial runs. `TuneConfig` carries both to every stage and worker process.

    [tune]
    trials = 30                # finished trials (complete + pruned) of the study, all workers together
    seeds_per_trial = 3
    race = 4                   # the 4 best distinct tuned trials re-scored on racing seeds; the race's winner is validated
    race_seeds = 4
    top_k = 3                  # without a race: the top 3 trials by tuning value are validated
    validation_seeds = "0-4"
    timesteps = 20_000         # per run, trials and validation alike (best.toml records it)
    enqueue = ["claim"]        # trial 1: the study file's configuration with the [ablation] claim's values

Every field of `TuneSettings` but `experiment` is also a flag of `harness.tune` (`seeds_per_trial` is
`--seeds-per-trial`), made from the field itself by `add_flags`: its docstring is its `--help`. A flag given on the
command line wins over the file's value.
"""
from __future__ import annotations

import argparse
import ast
import dataclasses
import functools
import inspect
import json
import textwrap
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import optuna

from harness.common.errors import UserError
from harness.experiment.algorithms import trains
from harness.experiment.evaluations import too_few_evaluations
from harness.experiment.experiment import PARAMS_EXPERIMENT_FIELDS, Experiment
from harness.experiment.files import load_experiment_file
from harness.experiment.overrides import parse_sets, resolve_experiment
from harness.experiment.seeds import parse_reporting_seeds
from harness.tuning.ablation_plan import AblationPlan, parse_ablation
from harness.tuning.baseline import baseline_values, contains, explain
from harness.tuning.objective import Objective, parse_objective
from harness.tuning.space import Param, check_space, parse_space
from harness.tuning.storage import describe_storage, make_storage

SAMPLERS = ("tpe", "random", "qmc")
PRUNERS = ("median", "halving", "hyperband", "none")
BUDGETS = ("trials", "steps")
ENQUEUE = ("claim",)


def _enqueue_flag(text: str) -> list[str]:
    return [] if text == "none" else text.split(",")


@dataclass
class TuneSettings:
    """How a study runs: the study file's `[tune]` table, each field overridden by its flag of `harness.tune`."""

    trials: int = 30
    """Finished trials (complete + pruned) the study should reach, all workers and machines together; with
    `budget = "steps"`, trials' worth of env steps."""
    budget: str = field(default="trials", metadata={"choices": BUDGETS})
    """How `trials` counts a pruned trial: trials (as one trial) or steps (as the share of a full run's env steps
    it trained, to its last evaluation): the steps a pruned trial did not spend buy more trials, and the trials
    stage spends about `trials` x timesteps env steps."""
    seeds_per_trial: int = 3
    """Seeds each trial trains, in lock-step; the trial's value is the mean of their objectives."""
    seeds_after_startup: int | None = None
    """Seeds each trial numbered startup_trials or higher trains (default seeds_per_trial): cheap trials while the
    sampler draws at random, less noisy values where it models the space (TPE models it once startup_trials
    trials have finished: from trial startup_trials + window - 1 under the in-order schedule)."""
    top_k: int = 3
    """Without a race: distinct configurations (best trials first) retrained on the validation seeds; 0 = no
    validation. With a race, the race's winner alone is validated (beside the baseline)."""
    race: int = 0
    """Re-score this many of the best distinct tuned trials on the same racing seeds and validate the race's winner
    (0 = no race). A trial's value on its own few seeds is mostly seed noise, so the best trial is often the
    luckiest (the winner's curse); the race picks on seeds nothing was chosen on."""
    race_seeds: int = 4
    """Racing seeds per candidate (>= 2; the same seeds for every candidate, derived from the study and its sampler
    seed)."""
    race_keep: int = 0
    """Successive halving within the race (0: off, every candidate races every racing seed): every candidate races
    the first racing seed, the race_keep best by it race the others, and the winner is the finalist with the best
    mean over all racing seeds. With race 6, race_keep 3 and 3 racing seeds the race trains 6 + 3 x 2 = 12 runs, as
    many as race 4 on 3 seeds without a cut: a wider field for the same runs."""
    startup_trials: int = 10
    """Trials the TPE sampler draws at random before it models the space (Optuna's n_startup_trials)."""
    prune_warmup: int | None = None
    """Env steps before which no trial is pruned (default: DQN's learning_starts plus one evaluation)."""
    prune_startup: int = 5
    """Trials that must finish before the median pruner prunes any (Optuna's n_startup_trials)."""
    validation_seeds: str = "0-4"
    """Seeds of the validation runs (a seed spec such as 0-4); never a tuning seed."""
    sampler: str = field(default="tpe", metadata={"choices": SAMPLERS})
    """Optuna sampler: tpe (multivariate, constant liar), random or qmc."""
    pruner: str = field(default="median", metadata={"choices": PRUNERS})
    """Optuna pruner on the across-seed mean at each evaluation: median, halving, hyperband or none."""
    timeout: float | None = None
    """Seconds after which no new trial starts (default: no limit)."""
    timesteps: int | None = None
    """Env steps per run for trials and validation alike (default: the experiment's total_timesteps)."""
    sampler_seed: int = 0
    """Seed of the sampler: each trial draws its own stream from it and its number (with window 0, each worker
    its own: harness.tuning.study.sampler_seed)."""
    window: int = 4
    """The in-order schedule (harness.tuning.schedule): trial n starts once every trial up to n - window has
    finished, and its sampler and pruner see exactly those (the ones between as running), so the study draws the
    same trials whatever the number of workers or which finishes first; keep it at least the workers in all (a
    worker idles while a trial that many numbers back still runs). 0: the free schedule, each trial seeing
    whatever has finished when it starts."""
    full_budget: bool = True
    """When `timesteps` is below the study file's own total_timesteps, also retrain the baseline and the best tuned
    configuration there on the validation seeds (what a user runs next)."""
    ablation: bool = True
    """Run the study file's [ablation] design (if it has one) after validation."""
    enqueue: list[str] = field(default_factory=list, metadata={"parse": _enqueue_flag, "metavar": "claim|none"})
    """Configurations tried right after trial 0, before the sampler draws any (Optuna's `enqueue_trial`): claim
    (the study file's own configuration with every [ablation.factors] parameter at the claim's value) or none."""
    experiment: dict[str, Any] = field(default_factory=dict, metadata={"flag": False})
    """Experiment fields every run of the study uses on top of the study file's [experiment] (its evaluation
    schedule: eval_freq, eval_episodes, eval_envs, final_eval_episodes, n_envs); best.toml records them, so
    `harness.train NAME --params best.toml` runs what was validated. `--set` on the command line comes after."""

    def trial_seed_count(self, number: int) -> int:
        """How many seeds trial `number` trains (seeds_after_startup from trial startup_trials on)."""
        late = self.seeds_after_startup
        return late if late is not None and number >= self.startup_trials else self.seeds_per_trial

    def seeds_words(self) -> str:
        """'1 seed per trial', or '1 seed per trial (2 from trial 12 on)'."""
        n, late = self.seeds_per_trial, self.seeds_after_startup
        words = f"{n} seed{'s' if n != 1 else ''} per trial"
        if late is not None and late != n:
            words += f" ({late} from trial {self.startup_trials} on)"
        return words

    @property
    def validation_seed_list(self) -> list[int]:
        return parse_reporting_seeds(self.validation_seeds, "validation seeds")


FIELDS = [f.name for f in dataclasses.fields(TuneSettings)]


@functools.cache
def field_docs(cls: type) -> dict[str, str]:
    """A dataclass's attribute docstrings (the string under each field), read from its source."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    body = tree.body[0].body  # type: ignore[attr-defined]
    docs = {}
    for node, after in zip(body, body[1:]):
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and isinstance(after, ast.Expr) \
                and isinstance(after.value, ast.Constant) and isinstance(after.value.value, str):
            docs[node.target.id] = " ".join(after.value.value.split())
    return docs


def add_flags(parser: argparse.ArgumentParser | argparse._ArgumentGroup, cls: type = TuneSettings) -> None:
    """A flag per field of `cls` (`--seeds-per-trial` for seeds_per_trial), its help the field's docstring; every
    flag defaults to None, so only what was given overrides the study file."""
    docs = field_docs(cls)
    for f in dataclasses.fields(cls):
        meta = f.metadata
        if meta.get("flag", True) is False:
            continue
        flag = "--" + f.name.replace("_", "-")
        default = f.default if f.default is not dataclasses.MISSING else None
        shown = "" if default is None else f" (without [tune]: {str(default).lower() if isinstance(default, bool) else default})"
        kwargs: dict[str, Any] = {"default": None, "help": docs.get(f.name, "") + shown}
        kind = str(f.type)
        if kind == "bool":
            kwargs["action"] = argparse.BooleanOptionalAction
        elif "choices" in meta:
            kwargs["choices"] = meta["choices"]
        elif "parse" in meta:
            kwargs.update(type=meta["parse"], metavar=meta.get("metavar"))
        else:
            kwargs["type"] = int if kind.startswith("int") else float if kind.startswith("float") else str
        parser.add_argument(flag, **kwargs)


def choice(value: Any, allowed: tuple[str, ...], what: str) -> str:
    if value not in allowed:
        raise UserError(f"unknown {what} {value!r}; allowed: {', '.join(allowed)}")
    return str(value)


def given_flags(flags: dict[str, Any]) -> dict[str, Any]:
    """The flags of `harness.tune` that were given (argparse leaves the others None)."""
    return {k: v for k, v in flags.items() if k in FIELDS and v is not None}


def check_flags(flags: dict[str, Any]) -> None:
    """Each flag given, checked on its own, before the study file is read (and torch imported to read it): a
    mistake on the command line is refused at once. What depends on the file too (race_keep below race) waits for
    `resolve_settings`."""
    given = given_flags(flags)
    _check_each(TuneSettings(**given), lambda key: f"--{key.replace('_', '-')}")


def resolve_settings(table: dict[str, Any], flags: dict[str, Any]) -> TuneSettings:
    """The study file's [tune] table, then every flag that was given (not None), checked."""
    unknown = set(table) - set(FIELDS)
    if unknown:
        raise UserError(f"[tune]: unknown key(s) {', '.join(sorted(unknown))}; allowed: {', '.join(FIELDS)}")
    given = given_flags(flags)

    def where(key: str) -> str:  # a bad value is blamed on where it came from
        return f"--{key.replace('_', '-')}" if key in given else f"[tune] {key}"

    s = TuneSettings(**{**table, **given})
    _check_each(s, where)
    if s.window and s.pruner == "hyperband":
        raise UserError(f"{where('pruner')} hyperband with {where('window')} = {s.window}: Hyperband's brackets cannot "
                        "be kept in order; use window 0 with hyperband (--window 0), or pruner median, halving or none")
    if s.race_keep and s.race_keep >= s.race:
        upto = f"{s.race - 1}" if s.race > 1 else f"none: {where('race')} is {s.race}, no race to cut"
        raise UserError(f"{where('race_keep')} must be 0 (no cut: every candidate races every seed) or an integer "
                        f"from 1 to race - 1 ({upto}), got {s.race_keep!r}")
    allowed = [f for f in PARAMS_EXPERIMENT_FIELDS if f != "total_timesteps"]
    if not isinstance(s.experiment, dict) or set(s.experiment) - set(allowed):
        bad = sorted(set(s.experiment) - set(allowed)) if isinstance(s.experiment, dict) else [repr(s.experiment)]
        raise UserError(f"[tune] experiment: cannot set {', '.join(bad)}; allowed: {', '.join(allowed)} "
                        "(the budget is [tune] timesteps)")
    s.validation_seeds = str(s.validation_seeds)
    return s


def _integer(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _check_each(s: TuneSettings, where: Callable[[str], str]) -> None:
    """Every field's own rule, each field alone (`where` names where a value came from: its flag or [tune])."""
    for key in ("full_budget", "ablation"):
        if not isinstance(getattr(s, key), bool):
            raise UserError(f"{where(key)} must be true or false, got {getattr(s, key)!r}")
    for key, low in (("trials", 1), ("seeds_per_trial", 1), ("top_k", 0), ("race", 0), ("race_seeds", 2),
                     ("startup_trials", 0), ("prune_startup", 0), ("sampler_seed", 0), ("window", 0)):
        value = getattr(s, key)
        if not _integer(value) or value < low:
            raise UserError(f"{where(key)} must be an integer >= {low}, got {value!r}")
    s.sampler = choice(s.sampler, SAMPLERS, "sampler")
    s.pruner = choice(s.pruner, PRUNERS, "pruner")
    s.budget = choice(s.budget, BUDGETS, "budget")
    if s.seeds_after_startup is not None and (not _integer(s.seeds_after_startup) or s.seeds_after_startup < 1):
        raise UserError(f"{where('seeds_after_startup')} must be an integer >= 1, got {s.seeds_after_startup!r}")
    if not _integer(s.race_keep) or s.race_keep < 0:
        raise UserError(f"{where('race_keep')} must be 0 (no cut: every candidate races every seed) or an integer "
                        f"from 1 to race - 1, got {s.race_keep!r}")
    if s.prune_warmup is not None and (not _integer(s.prune_warmup) or s.prune_warmup < 0):
        raise UserError(f"{where('prune_warmup')} must be an integer >= 0 (env steps), got {s.prune_warmup!r}")
    if not isinstance(s.enqueue, list) or any(e not in ENQUEUE for e in s.enqueue):
        raise UserError(f"{where('enqueue')} must be a list of {', '.join(ENQUEUE)}, got {s.enqueue!r}")
    if s.timeout is not None and (isinstance(s.timeout, bool) or not isinstance(s.timeout, int | float)
                                  or s.timeout <= 0):
        raise UserError(f"{where('timeout')} must be a number of seconds > 0, got {s.timeout!r}")
    if s.timesteps is not None and (not _integer(s.timesteps) or s.timesteps < 1):
        raise UserError(f"{where('timesteps')} must be an integer >= 1 (env steps), got {s.timesteps!r}")
    if len(parse_reporting_seeds(str(s.validation_seeds), "validation seeds")) < 2:  # a bad spec fails here too
        raise UserError(f"{where('validation_seeds')} must name at least 2 seeds (the verdict's interval, Welch's "
                        f"t, needs two scores a side; 0-5 is make run's), got {s.validation_seeds!r}")


@dataclass(frozen=True)
class StudySpec:
    """What a study is: the experiment it tunes, the space, the objective, its baseline and the configurations given
    before the sampler draws. A process whose spec differs from a stored study's refuses to join it."""

    name: str
    """The study's name in its storage (default: the experiment's name)."""
    base: Experiment
    """The experiment every trial starts from (the study file at the study's budget, [tune] experiment, --set)."""
    params: list[Param]
    """The search space."""
    search_table: dict[str, Any]
    """The [search] table as written: part of what the study is."""
    objective: Objective
    baseline: dict[str, Any]
    """The study file's own value of every searched parameter (harness.tuning.baseline): trial 0. Empty when the
    space cannot hold it (then `baseline_note` says why)."""
    baseline_note: str
    """Why there is no baseline trial, when the space cannot hold the study file's own configuration."""
    enqueued: dict[str, dict[str, Any]]
    """Configurations tried right after trial 0 (`[tune] enqueue`): a label ("claim") -> every searched value."""
    file_budget: int
    """The study file's own total_timesteps (what `harness.train NAME` runs)."""
    ablation: AblationPlan | None
    """The study file's [ablation] design (None when it has none)."""


@dataclass(frozen=True)
class TuneConfig:
    """Everything a stage or a tuning worker needs; picklable, so worker processes rebuild storage and sampler."""

    spec: StudySpec
    settings: TuneSettings
    study_dir: Path
    """results/studies/<study>/: the journal file, the stages' run folders, the outputs."""
    storage_url: str | None = None
    """An Optuna storage URL, or None for the journal file in study_dir."""
    command: str = ""
    """The tune command line, password redacted; recorded in every run folder the study makes."""

    @property
    def base(self) -> Experiment:
        return self.spec.base

    @property
    def maximize(self) -> bool:
        return self.spec.objective.direction == "maximize"

    @property
    def full_budget_steps(self) -> int | None:
        """The study file's own budget when the validated configurations are also retrained there, else None."""
        full = self.spec.file_budget
        return full if self.settings.full_budget and full > self.base.total_timesteps else None

    @property
    def prune_warmup(self) -> int:
        """Env steps before which no trial is pruned: [tune] prune_warmup, else `warmup_steps` of the base."""
        s = self.settings.prune_warmup
        return warmup_steps(self.base) if s is None else s

    def attributes(self) -> dict[str, str]:
        """What a study is: joining it with anything else is refused."""
        base = self.base.to_dict()
        base.pop("description")
        return {"search_space": json.dumps(self.spec.search_table, sort_keys=True),
                "objective": json.dumps(self.spec.objective.__dict__, sort_keys=True),
                "base_experiment": json.dumps(base, sort_keys=True),
                "window": str(self.settings.window)}

    def storage(self) -> optuna.storages.BaseStorage:
        return make_storage(self.study_dir, self.storage_url)

    def describe_storage(self) -> str:
        return describe_storage(self.study_dir, self.storage_url)


def warmup_steps(exp: Experiment) -> int:
    """Env steps before which no trial is pruned: DQN's `learning_starts` plus one evaluation. A learner that has
    not started learning is not judged (rl-baselines3-zoo #344)."""
    return int(exp.hyperparams.get("learning_starts", 0)) + exp.eval_freq


def load(name: str, results: Path, flags: dict[str, Any], *, sets: Sequence[str] = (),
         storage_url: str | None = None, study_name: str | None = None, command: str = "") -> TuneConfig:
    """The study file read once and everything checked before a trial runs: [search], [objective], [tune] with the
    flags on top, [ablation], the base experiment at the study's budget, every value the space can produce."""
    file_exp, others = load_experiment_file(name)
    s = resolve_settings(others.get("tune", {}), flags)
    pairs = [*s.experiment.items(), *parse_sets(sets)]  # [tune] experiment, then --set
    params = parse_space(others.get("search", {}))  # first: a file with nothing to tune says so, whatever else
    base = resolve_experiment(file_exp, timesteps=s.timesteps, sets=pairs, check_env=True)
    if not trains(base.algo):
        raise UserError(f"cannot tune {base.name}: {base.algo} takes no training steps, so no hyperparameter "
                        "changes what it learns")
    short = too_few_evaluations(base)
    if short:  # every trial's value would be an untrained policy's score
        raise UserError(f"cannot tune {base.name}: {short}")
    check_space(base, params)
    own, outside = baseline_values(base, params)  # trial 0 is the study file's own configuration, where it can be
    design = parse_ablation(others.get("ablation"), base, s.validation_seed_list)
    spec = StudySpec(name=study_name or base.name, base=base, params=params, search_table=others.get("search", {}),
                     objective=parse_objective(others.get("objective")), baseline={} if outside else own,
                     baseline_note=explain(outside) if outside else "",
                     enqueued=enqueued(s.enqueue, design, params, own),
                     file_budget=resolve_experiment(file_exp, sets=pairs).total_timesteps, ablation=design)
    return TuneConfig(spec, s, results / "studies" / spec.name, storage_url, command)


def enqueued(labels: Sequence[str], design: AblationPlan | None, params: Sequence[Param],
             own: dict[str, object]) -> dict[str, dict[str, object]]:
    """`[tune] enqueue` as configurations of the space: "claim" is the study file's own value of every searched
    parameter (those the space holds) with each [ablation.factors] parameter at the claim's value."""
    out: dict[str, dict[str, object]] = {}
    by_name = {p.name: p for p in params}
    for label in labels:  # "claim", the only one (ENQUEUE)
        if design is None:
            raise UserError("[tune] enqueue = [\"claim\"] needs an [ablation] table with the claim's factors")
        values = dict(own)
        for f in design.factors:
            if f.name not in by_name:
                raise UserError(f"[tune] enqueue claim: [ablation.factors] {f.name} is not searched, so the claim is "
                                "not a point of [search]; add it to [search] or drop enqueue")
            if not contains(by_name[f.name], f.claim):
                raise UserError(f"[tune] enqueue claim: the claim's {f.name} = {json.dumps(f.claim)} is outside its "
                                "[search] range; widen the range or drop enqueue")
            values[f.name] = f.claim
        out[label] = values
    return out
