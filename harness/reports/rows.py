"""Leaderboard data: run folders -> one row per (env, experiment, configuration), with honest statistics.

Reports read run folders only; they never train. A folder without its `complete` marker is counted apart as
incomplete; a corrupt folder is skipped with a warning naming it.

Per seed, the score is the final evaluation's mean return (`final.json`, the last policy, `final_eval_episodes`
deterministic episodes), or where the env has a model the policy's exact expected return: one number per run, which
every column, picture and test uses. Rows give mean +- std over seeds and the IQM (25% trimmed mean, as rliable) with a 95%
bootstrap CI. The normalised score is (score - random) / (reference - random): reference = the DP optimum within
the time limit where the env has an exact model (its exact return is used for the score too: no sampling noise),
else the env's `spec.reward_threshold`; random = the exact uniform-random return, else the mean score of that
env's `random` runs.
"""
from __future__ import annotations

import functools
import statistics
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pandas as pd

from harness.common.errors import UserError
from harness.experiment.algorithms import family, trains
from harness.reports import slm_metrics
from harness.reports.stats import bootstrap_ci, iqm
from harness.training import runfolder
from harness.training.runfolder import Run


def env_label(env_id: str, env_kwargs: dict) -> str:
    if not env_kwargs:
        return env_id
    return f"{env_id} ({', '.join(f'{k}={v}' for k, v in sorted(env_kwargs.items()))})"


@dataclass
class Group:
    """The runs of one configuration on one env: one leaderboard row."""

    env: str
    """Env label: the env id, with its env kwargs when it has any."""
    name: str
    """Experiment name."""
    config_id: str
    algo: str
    runs: list[Run] = field(default_factory=list)
    """Complete runs only."""
    incomplete: int = 0
    """Folders without their `complete` marker (interrupted, failed, or still training)."""

    @property
    def key(self) -> tuple[str, str]:
        return self.name, self.config_id


Warn = Callable[[str], None]


def collect(results: Path, warn: Warn = lambda m: warnings.warn(m, stacklevel=2)) -> dict[tuple[str, str, str], Group]:
    """Every run folder under `results`, grouped by (env label, experiment, config-id)."""
    groups: dict[tuple[str, str, str], Group] = {}
    for path in runfolder.iter_run_dirs(results):
        try:
            run = runfolder.load_run(path)
        except ValueError as exc:
            warn(f"skipping {exc}")
            continue
        exp = run.experiment
        key = (env_label(exp.env_id, exp.env_kwargs), exp.name, run.meta.get("config_id", path.parent.name))
        g = groups.setdefault(key, Group(key[0], exp.name, key[2], exp.algo))
        if run.complete:
            g.runs.append(run)
        else:
            g.incomplete += 1
    return groups


def _reference(env_id: str, groups: list[Group]) -> tuple[float | None, float | None, str]:
    """(reference, random, what the reference is) for an env label's rows."""
    for g in groups:
        for r in g.runs:
            ex = r.final.get("exact")
            if ex:
                kind = "DP optimum within the time limit"
                best = best_stationary_return(r.experiment.env_id, tuple(sorted(r.experiment.env_kwargs.items())))
                if best is not None and best < ex["optimal_return"] - 1e-9:
                    kind += (f"; it changes with the steps left: the best stationary policy gets {best:.4g}, so "
                             f"normalised scores of stationary policies stop at "
                             f"{(best - ex['random_return']) / (ex['optimal_return'] - ex['random_return']):.4f}")
                return ex["optimal_return"], ex["random_return"], kind
    random_scores = [r.final["mean_return"] for g in groups if g.algo == "random" for r in g.runs]
    random = statistics.fmean(random_scores) if random_scores else None
    try:
        threshold = gym.spec(env_id).reward_threshold
    except Exception:  # noqa: BLE001 - unregistered ids have no threshold
        threshold = None
    return threshold, random, "reward threshold"


@functools.cache
def best_stationary_return(env_id: str, env_kwargs_items: Any) -> float | None:
    """The best expected return within the time limit of any deterministic stationary policy, by enumeration
    where that is small (at most 5,000 policies: the bandit, the recycling robot); else None."""
    import envs  # noqa: F401  (the course envs)
    from harness.course import dp

    kwargs = dict(env_kwargs_items) if not isinstance(env_kwargs_items, dict) else env_kwargs_items
    try:
        env = gym.make(env_id, **kwargs)
    except Exception:  # noqa: BLE001 - an env that cannot be made here has no answer
        return None
    if not dp.has_model(env) or dp.time_limit(env) is None:
        return None
    model, horizon = dp.model_of(env), dp.time_limit(env)
    assert horizon is not None
    if model.n_actions ** model.n_states > 5000:
        return None
    import itertools

    return max(dp.policy_return(model, np.array(p), horizon)
               for p in itertools.product(range(model.n_actions), repeat=model.n_states))


def steps_to(curve: pd.DataFrame, threshold: float | None) -> float | None:
    if threshold is None or curve.empty:
        return None
    hit = curve.loc[curve["mean_return"] >= threshold, "timesteps"]
    return float(hit.iloc[0]) if len(hit) else None


def steps_to_reference(run: Run, threshold: float | None) -> float | None:
    """Env steps to the first evaluation at or above `threshold`. Where the env has a model, the run's exact score
    decides too: a policy whose exact return reaches the threshold got there by the end of training (a planner,
    which trains 0 steps, at step 0), even if the sampled evaluations scatter below it."""
    steps = steps_to(run.evaluations(), threshold)
    exact = run.final.get("exact")
    if steps is None and exact and threshold is not None and exact["policy_return"] >= threshold:
        return float(run.final.get("timesteps") or run.meta.get("timesteps") or 0)
    return steps


def score(run: Run) -> float:
    """A run's score: the exact expected return of its policy where the env has a model, else its final mean return."""
    ex = run.final.get("exact")
    return float(ex["policy_return"]) if ex else float(run.final["mean_return"])


def table(results: Path, env: str | None = None, min_seeds: int = 1, warn: Warn = print) -> pd.DataFrame:
    """The leaderboard rows of the run folders under `results` (see `Board` to keep the groups too)."""
    return load_board(results, env, min_seeds, warn).df


@dataclass
class Board:
    """The leaderboard, computed once per command: its rows and the run groups they were computed from."""

    df: pd.DataFrame
    """One row per (env, experiment, configuration), sorted by env then IQM (best first)."""
    groups: list[Group]
    """The groups behind the rows, in no particular order."""

    def groups_of(self, env_label: str) -> list[Group]:
        rows = self.df[self.df["env"] == env_label]
        keep = {(r.experiment, r.config) for r in rows.itertuples()}
        return [g for g in self.groups if g.env == env_label and g.key in keep]


def load_board(results: Path, env: str | None = None, min_seeds: int = 1, warn: Warn = print) -> Board:
    """Read every run folder once and compute the rows (env: an env id or its label with kwargs, or None for all;
    rows with fewer than `min_seeds` complete seeds are left out)."""
    groups = collect(results, warn=warn)
    if not groups:
        raise UserError(f"no run folders under {Path(results) / 'runs'}; train something first "
                        "(python -m harness.train NAME --seeds 0-4)")
    if env is not None:
        known = sorted({g.env for g in groups.values()} | {g.runs[0].experiment.env_id for g in groups.values() if g.runs})
        if env not in known:
            from harness.common.errors import suggest

            raise UserError(f"unknown env {env!r}{suggest(env, known)}: no run folder is on it; envs with runs: "
                            f"{', '.join(known)}")
    return Board(compute_rows(groups, env, min_seeds), list(groups.values()))


def compute_rows(groups: dict[tuple[str, str, str], Group], env: str | None = None,
                 min_seeds: int = 1) -> pd.DataFrame:
    """One row per group (see the module docstring for what each column means)."""
    rows = []
    by_env: dict[str, list[Group]] = {}
    for g in groups.values():
        by_env.setdefault(g.env, []).append(g)
    for label, gs in sorted(by_env.items()):
        env_id = gs[0].runs[0].experiment.env_id if gs[0].runs else label.split(" ")[0]
        if env is not None and env not in (label, env_id):
            continue
        reference, random, ref_kind = _reference(env_id, gs)
        for g in gs:
            if len(g.runs) < min_seeds:
                continue
            scores = np.array([score(r) for r in g.runs])  # one number per run, in every column that follows
            lo, hi = bootstrap_ci(scores, statistic=iqm)
            norm = None
            if reference is not None and random is not None and abs(reference - random) > 1e-12:
                norm = (scores - random) / (reference - random)
            # 99% of the way from random to the reference: sampled evaluations of an optimal policy scatter
            # around the optimum, so demanding the optimum itself would call half of the optimal runs failures
            thr = reference if random is None or reference is None else reference - 0.01 * abs(reference - random)
            steps = [steps_to_reference(r, thr) for r in g.runs]
            reached = [s for s in steps if s is not None]
            slm = slm_lab_metrics(g, random)
            rows.append({
                "env": label, "experiment": g.name, "config": g.config_id, "configuration": what_differs(g),
                "algo": g.algo, "family": family(g.algo),
                "seeds": len(g.runs), "incomplete": g.incomplete,
                "mean": float(scores.mean()), "std": float(scores.std(ddof=1)) if len(scores) > 1 else 0.0,
                "iqm": iqm(scores), "iqm_low": lo, "iqm_high": hi,
                "score_is_exact": bool(g.runs[0].final.get("exact")),
                "normalised_iqm": iqm(norm) if norm is not None else None,
                "normalised_scores": [float(x) for x in norm] if norm is not None else None,
                "scores": [float(x) for x in scores],
                "run_seeds": [r.seed for r in g.runs],  # the seed of each score, in the same order
                "reference": reference, "reference_kind": ref_kind if reference is not None else None,
                "random": random,
                "threshold": thr,
                "steps_to_reference": float(np.median(reached)) if reached else None,
                "never_reached": len(steps) - len(reached) if thr is not None else None,
                "wall_s": float(np.median([r.meta["wall_seconds"] for r in g.runs])),
                "fps": float(np.median([r.meta["fps"] for r in g.runs])),
                "timesteps": int(g.runs[0].experiment.total_timesteps),
                "budget": g.runs[0].experiment.budget() if trains(g.algo) else "none",
                "commits": commits(g.runs),
                **slm,
            })
    if not rows:
        raise UserError(f"no experiment has {min_seeds} complete seed(s)" + (f" on {env}" if env else ""))
    df = pd.DataFrame(rows)
    return df.sort_values(["env", "iqm"], ascending=[True, False]).reset_index(drop=True)


def commits(runs: list[Run]) -> str:
    """The commits a row's runs were made at; `+dirty` marks one whose tree had uncommitted changes (the code that
    ran is then not exactly that commit), with how many of the runs."""
    by_commit: dict[str, list[bool]] = {}
    for r in runs:
        git = r.meta.get("git") or {}
        by_commit.setdefault(str(git.get("commit") or "?")[:10], []).append(bool(git.get("dirty")))
    out = []
    for commit, dirty in sorted(by_commit.items()):
        n = sum(dirty)
        out.append(commit if not n else f"{commit}+dirty" + (f" ({n} of {len(dirty)} runs)" if n < len(dirty) else ""))
    return " ".join(out)


def slm_lab_metrics(g: Group, random: float | None) -> dict[str, float | None]:
    """SLM Lab's strength, sample and training efficiency, stability (means over seeds) and consistency, on the
    evaluation curves, against the env's random baseline (see harness.reports.slm_metrics)."""
    names = ("strength", "sample_efficiency", "training_efficiency", "stability", "consistency")
    if random is None:
        return dict.fromkeys(names)
    if takes_no_training(g):  # no curve: its runs' scores are all it has
        level: dict[str, float | None] = dict.fromkeys(names)  # the random agent's strength is 0: it is the baseline
        level["strength"] = 0.0 if g.algo == "random" else float(np.mean([score(r) for r in g.runs])) - random
        return level
    per_seed: dict[str, list[float]] = {k: [] for k in names[:4]}
    for r in g.runs:
        c = r.evaluations()
        if c.empty:
            continue
        per_seed["strength"].append(slm_metrics.strength(c["mean_return"], random))
        per_seed["sample_efficiency"].append(slm_metrics.efficiency(c["mean_return"], c["timesteps"], random))
        if "updates" in c:
            per_seed["training_efficiency"].append(slm_metrics.efficiency(c["mean_return"], c["updates"], random))
        per_seed["stability"].append(slm_metrics.stability(c["mean_return"], random))
    out = {k: (float(np.nanmean(v)) if v and not np.all(np.isnan(v)) else None) for k, v in per_seed.items()}
    shared = next(iter(curves([g]).values()), None)
    out["consistency"] = (slm_metrics.consistency(shared.to_numpy().T, random)
                          if shared is not None and shared.shape[1] > 1 and shared.shape[0] > 1 else None)
    if out["consistency"] is not None and np.isnan(out["consistency"]):
        out["consistency"] = None
    if out["strength"] is None or out["strength"] <= 0:  # no better than random on average: nothing else defined
        out.update(sample_efficiency=None, training_efficiency=None, stability=None, consistency=None)
    return out


def shipped(df: pd.DataFrame) -> pd.DataFrame:
    """The rows whose configuration is the study file's own (not a tuned or overridden one): what aggregates and
    headline tables pool, so that they never mix unlike configurations."""
    from harness.experiment.files import own_config_id

    return df[[own_config_id(n) == c for n, c in zip(df["experiment"], df["config"])]]


def _study_whose_pick(run: Any) -> str | None:
    """The best.toml (as a path inside the results root the run is in: studies/NAME/best.toml) whose configuration
    this run trained: a tuned row names the study that picked it. Compared field by field with the run's resolved
    experiment, not rebuilt (building an experiment validates it against SB3: one per row would be slow)."""
    import tomllib
    from pathlib import Path

    from harness.common.dotted import flatten

    root = next((p for p in Path(run.path).parents if (p / "runs").is_dir()), None)
    best = None if root is None else root / "studies" / run.experiment.name / "best.toml"
    if best is None or not best.is_file():
        return None
    try:
        data = tomllib.loads(best.read_text())
    except (OSError, tomllib.TOMLDecodeError):
        return None
    mine = flatten(run.experiment.hyperparams)
    same = all(mine.get(k) == v for k, v in flatten(data.get("hyperparams", {})).items()) and all(
        getattr(run.experiment, k, None) == v for k, v in data.get("experiment", {}).items())
    return str(best.relative_to(root)) if same else None


def what_differs(g: Group) -> str:
    """A row's configuration in words: "shipped" (the study file's own), else what made it (tuning) and what
    differs from the study file (budget, fields, hyperparameters), so a tuned row is not only a hash."""
    from harness.common.dotted import flatten
    from harness.experiment.files import load_experiment_file

    if not g.runs:
        return ""
    run = g.runs[0]
    exp = run.experiment
    try:
        own, _ = load_experiment_file(g.name)
    except UserError:
        return "no study file of this name"
    if own.config_id() == g.config_id:
        return "shipped"
    parts = []
    import re

    study = _study_whose_pick(run)
    tuned = re.search(r"harness[./]tune(?:\.py)?\s+(\S+)", str(run.meta.get("command") or ""))
    if study is not None:
        parts.append(f"tuned by harness.tune {g.name} ({study})")
    elif tuned:
        parts.append(f"tuned by harness.tune {tuned.group(1)}")
    if exp.total_timesteps != own.total_timesteps:
        parts.append(f"{exp.total_timesteps:,} steps (study file {own.total_timesteps:,})")
    for field_name in ("n_envs", "eval_freq", "eval_episodes", "final_eval_episodes", "eval_envs", "env_kwargs",
                       "policy"):
        if getattr(exp, field_name) != getattr(own, field_name):
            parts.append(f"{field_name} {getattr(exp, field_name)}")
    mine, theirs = flatten(exp.hyperparams), flatten(own.hyperparams)
    changed = [k for k in sorted(set(mine) | set(theirs)) if mine.get(k) != theirs.get(k)]
    if changed:
        def short(v: Any) -> str:
            return f"{v:.3g}" if isinstance(v, float) else str(v)

        shown = ", ".join(f"{k.split('.')[-1]}={short(mine.get(k, '(default)'))}" for k in changed[:4])
        parts.append(shown + (f" (+{len(changed) - 4} more)" if len(changed) > 4 else ""))
    return "; ".join(parts) or "differs from the study file"


def legend_label(name: str, config: str, configuration: str) -> str:
    """A row as a legend names it: the experiment, then its configuration in a few words ("shipped", "tuned,
    20,000 steps", "eval_envs 1") and, for any but the shipped one, its config-id, so configurations of one
    experiment are told apart by what they are, not only by a hash."""
    if configuration == "shipped" or not configuration:
        return f"{name} (shipped)"
    parts = configuration.split("; ")
    if parts[0].startswith("tuned"):
        words = ["tuned"] + [p.split(" (")[0] for p in parts[1:2] if p.endswith(")") and "steps" in p]
    else:
        words = [parts[0] if len(parts[0]) <= 28 else parts[0][:27] + "…"]
    return f"{name} ({', '.join(words)}, {config})"


def legend_labels(gs: list[Group], rows: pd.DataFrame) -> dict[str, str]:
    """Curve label -> what a legend calls the row (legend_label; the bare name for an agent that takes no
    training), from the rows' `configuration` column."""
    configuration = {(r.experiment, r.config): r.configuration for r in rows.itertuples()}
    levels = untrained(gs)
    return {curve_label(g): g.name if curve_label(g) in levels else
            legend_label(g.name, g.config_id, configuration.get(g.key, "")) for g in gs}


def curve_label(g: Group) -> str:
    return f"{g.name} [{g.config_id}]"


def curves(groups: list[Group]) -> dict[str, pd.DataFrame]:
    """Per row: timesteps x seeds matrix of evaluation means (the evaluations the seeds share)."""
    out = {}
    for g in groups:
        evaluated = [(r.seed, r.evaluations()) for r in g.runs]
        frames = [c.set_index("timesteps")["mean_return"].rename(seed) for seed, c in evaluated if not c.empty]
        if frames:
            out[curve_label(g)] = pd.concat(frames, axis=1).dropna()
    return out


def untrained(groups: list[Group]) -> dict[str, float]:
    """Curve label -> score (the IQM of its runs' scores: the exact return where the env has a model) of the rows
    that take no training steps (planners, the random agent): one evaluation is all they have, and their score is
    the level a picture draws. A learner evaluated only at step 0 is not one of them."""
    return {curve_label(g): iqm(np.array([score(r) for r in g.runs])) for g in groups if takes_no_training(g)}


def takes_no_training(g: Group) -> bool:
    """Whether a row's runs took no training steps (planners, the random agent; not a learner evaluated only at
    step 0, whose budget was not 0)."""
    return bool(g.runs) and all(not r.meta.get("timesteps") for r in g.runs)
