"""The harness from Python (a notebook, a script): the commands' work as functions that return tables.

    from harness import api

    api.experiments()                                    # every study file: name, env, algo, budget
    api.train("rooms_qlearning", seeds=range(5))         # one row per seed: final return, wall time, run folder
    api.train("cartpole_ppo", seeds=[0, 1], timesteps=20_000, sets={"learning_rate": 1e-3})
    api.runs(name="rooms_qlearning")                     # every run folder: one row each, with its score
    api.curves(name="rooms_qlearning")                   # every evaluation of every run (long format)
    api.plot_curves(env="course/Rooms-v0")               # the leaderboard's learning-curve picture, on a matplotlib Axes
    api.leaderboard()                                    # the leaderboard rows (IQM with 95% CI, ...)
    api.compare("rooms_qlearning", "rooms_dqn")          # pairwise tests; .lines to print, .df the rows
    api.solve("course/GridWorld-v0", layout="six_state") # V*, Q*, the optimal policy (harness.solve)
    api.tune("rooms_qlearning", trials=6)                # harness.tune: .answer, .verdict, .validated, .best
    api.study("rooms_qlearning")                         # a finished study read back (harness.tune --report)

Each function takes `results=` (a folder; default: $HARNESS_RESULTS or the project's results/) and does what the
command of the same name does, with the same checks: a mistake raises `harness.common.errors.UserError` with the
one-line message the command would print. Runs are the same run folders the commands make and read.
"""
from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd

from harness.common.errors import UserError
from harness.common.paths import results_dir

if TYPE_CHECKING:
    from harness.experiment.experiment import Experiment
    from harness.reports.compare import Comparison

__all__ = ["experiment", "experiments", "train", "runs", "curves", "plot_curves", "leaderboard", "compare", "solve",
           "tune", "study", "Tuned"]


def _root(results: str | Path | None) -> Path:
    return results_dir(None if results is None else str(results))


def experiment(name: str, *, timesteps: int | None = None, sets: Mapping[str, Any] | None = None,
               params: str | Path | None = None, algo: str | None = None) -> Experiment:
    """The resolved Experiment `harness.train NAME` would run: the study file, then `params` (a TOML file such as a
    tuning study's best.toml), `timesteps`, and `sets` ({"learning_rate": 1e-3, "policy_kwargs.net_arch": [64]},
    the `--set` keys as a dict of Python values). `algo` swaps the algorithm (a built-in name or
    package.module:ClassName, e.g. your own `harness.course.Agent`)."""
    from harness.experiment.overrides import build_experiment

    as_flags = [f"{key}={json.dumps(value)}" for key, value in (sets or {}).items()]  # what --set would parse
    return build_experiment(name, params_file=params, timesteps=timesteps, sets=as_flags, check_env=True, algo=algo)


def experiments() -> pd.DataFrame:
    """Every study file in studies/ (what `harness.list` prints): name, env_id, algo, total_timesteps, n_envs,
    description."""
    from harness.experiment.files import experiment_names, load_experiment_file

    rows = []
    for name in experiment_names():
        exp, _ = load_experiment_file(name)
        rows.append({"name": name, "env_id": exp.env_id, "algo": exp.algo, "total_timesteps": exp.total_timesteps,
                     "n_envs": exp.n_envs, "description": exp.description})
    return pd.DataFrame(rows)


def train(name: str | Experiment, seeds: int | str | Iterable[int] = 0, *, timesteps: int | None = None,
          sets: Mapping[str, Any] | None = None, params: str | Path | None = None,
          algo: str | None = None, results: str | Path | None = None, workers: int = 1, force: bool = False,
          tensorboard: bool = False) -> pd.DataFrame:
    """Train an experiment (a name, as in `experiment`, or an Experiment) on `seeds` (an int, an iterable of ints,
    or a spec such as "0-4" as `--seeds` takes it), as `harness.train` does:
    each seed a run folder, complete ones skipped unless `force`. `workers` > 1 trains seeds in parallel processes.
    Returns one row per seed: seed, score (the exact return where the env has a model, else final_return),
    final_return, final_std, wall_seconds, fps, skipped, path. A failed seed
    raises RuntimeError after the others finish."""
    from harness.experiment.experiment import Experiment
    from harness.training.pool import run_many

    if isinstance(name, Experiment):
        exp = name
    else:
        exp = experiment(name, timesteps=timesteps, params=params, algo=algo,
                         sets={**(sets or {}), **({"tensorboard": True} if tensorboard else {})})
    from harness.experiment.seeds import seed_list as parse

    seed_list = parse(seeds)  # 3, [0, 1], range(5) or "0-4", as the command line takes it
    if workers < 1:
        raise UserError(f"workers must be >= 1, got {workers}")
    root = _root(results)
    outcomes = run_many([(exp, s) for s in seed_list], root, workers=workers, force=force,
                        command=f"harness.api.train({exp.name!r}, seeds={seed_list})")
    failed = [o for o in outcomes if not o.ok]
    if failed:
        raise RuntimeError("; ".join(f"seed {o.seed}: {o.error}" for o in failed))
    return pd.DataFrame([{"seed": o.seed, "score": o.result.final_mean if o.result.exact is None else o.result.exact,
                          "final_return": o.result.final_mean, "final_std": o.result.final_std,
                          "wall_seconds": o.result.wall_seconds, "fps": o.result.fps, "skipped": o.result.skipped,
                          "path": o.result.path} for o in sorted(outcomes, key=lambda o: o.seed) if o.result])


def _no_runs(name: str, where: str, seen: Iterable[str]) -> UserError:
    """The one line for an experiment name with no runs `where` (a misspelling gets its suggestion)."""
    from harness.common.errors import suggest

    seen = sorted(seen)
    return UserError(f"no run folder of {name!r} {where}{suggest(name, seen)}; experiments with runs there: "
                     f"{', '.join(seen) or 'none'}")


def runs(results: str | Path | None = None, name: str | None = None) -> pd.DataFrame:
    """Every run folder under `results` (of experiment `name`, if given), one row each: experiment, config, env_id,
    algo, seed, complete, score (the exact return of its policy where the env has a model, else the final mean
    return), final_return, timesteps, wall_seconds, fps, commit, path."""
    from harness.reports.rows import score
    from harness.training import runfolder

    rows, seen = [], set()
    for path in runfolder.iter_run_dirs(_root(results)):
        run = runfolder.load_run(path)
        seen.add(run.experiment.name)
        if name is not None and run.experiment.name != name:
            continue
        rows.append({
            "experiment": run.experiment.name, "config": run.meta.get("config_id", path.parent.name),
            "env_id": run.experiment.env_id, "algo": run.experiment.algo, "seed": run.seed,
            "complete": run.complete, "score": score(run) if run.complete else None,
            "final_return": run.final.get("mean_return"), "timesteps": run.meta.get("timesteps"),
            "wall_seconds": run.meta.get("wall_seconds"), "fps": run.meta.get("fps"),
            "commit": (run.meta.get("git") or {}).get("commit"), "path": path,
        })
    if name is not None and not rows:
        raise _no_runs(name, f"under {_root(results)}", seen)
    columns = ["experiment", "config", "env_id", "algo", "seed", "complete", "score", "final_return", "timesteps",
               "wall_seconds", "fps", "commit", "path"]
    return pd.DataFrame(rows, columns=columns).sort_values(["experiment", "config", "seed"], ignore_index=True)


def curves(results: str | Path | None = None, name: str | None = None) -> pd.DataFrame:
    """Every periodic evaluation of every complete run (of `name`, if given), long format: experiment, config,
    seed, timesteps, mean_return, std_return (plot with seaborn/matplotlib, group by experiment and config)."""
    from harness.training import runfolder

    frames, seen = [], set()
    for path in runfolder.iter_run_dirs(_root(results)):
        run = runfolder.load_run(path)
        if run.complete:
            seen.add(run.experiment.name)
        if not run.complete or (name is not None and run.experiment.name != name):
            continue
        ev = run.evaluations()[["timesteps", "mean_return", "std_return"]]
        frames.append(ev.assign(experiment=run.experiment.name, config=run.meta.get("config_id", path.parent.name),
                                seed=run.seed))
    if name is not None and not frames:  # a misspelt name is an error, not an empty table
        raise _no_runs(name, f"under {_root(results)} that is complete", seen)
    columns = ["experiment", "config", "seed", "timesteps", "mean_return", "std_return"]
    return pd.concat(frames, ignore_index=True)[columns] if frames else pd.DataFrame(columns=columns)


def plot_curves(results: str | Path | None = None, env: str | None = None, names: Iterable[str] | None = None,
                ax: Any = None) -> Any:
    """The learning curves the leaderboard draws, on a matplotlib Axes (a new figure's when `ax` is None), and
    that Axes: the IQM over seeds at each evaluation with its 95% bootstrap band, per configuration; agents that
    take no training (the random agent, planners) a dotted level across the axis at their score (the exact return
    where the env has a model, the number the tables show); the env's reference dashed. `env`: which env (needed
    when the runs cover several); `names`: only these experiments."""
    import matplotlib.pyplot as plt

    from harness.reports.plots import draw_curves
    from harness.reports.rows import curves, legend_labels, load_board, untrained

    board = load_board(_root(results), env, warn=lambda m: None)
    envs = sorted(set(board.df["env"]))
    if len(envs) > 1:
        raise UserError(f"the runs cover {len(envs)} envs ({', '.join(envs)}); say which with env=")
    gs = board.groups_of(envs[0])
    if names is not None:
        wanted, there = set(names), {g.name for g in gs}
        absent = sorted(wanted - there)  # every name checked: a misspelt one is not silently left out
        if absent:
            raise _no_runs(absent[0], f"on {envs[0]}", there)
        gs = [g for g in gs if g.name in wanted]
    rows = board.df[board.df["env"] == envs[0]]
    levels = untrained(gs)
    labels = legend_labels(gs, rows)
    ref = rows["reference"].dropna()
    if ax is None:
        _, ax = plt.subplots(figsize=(7, 4))
    draw_curves(ax, curves(gs), envs[0], ref.iloc[0] if len(ref) else None, levels, labels)
    return ax


def leaderboard(results: str | Path | None = None, env: str | None = None, min_seeds: int = 1) -> pd.DataFrame:
    """The leaderboard rows `harness.leaderboard` writes (one per env, experiment and configuration: seeds, mean,
    IQM with its 95% CI, normalised IQM, steps to the reference, SLM Lab's metrics, wall time, commits), without
    writing any file."""
    from harness.reports.rows import load_board

    return load_board(_root(results), env, min_seeds, warn=lambda m: None).df


def compare(*names: str, results: str | Path | None = None) -> Comparison:
    """`harness.compare NAME NAME ...` (NAME or NAME@CONFIG, on one env): `.lines` are its sentences (who is
    ahead, decided by Welch's 95% interval of the difference of the means as harness.tune's verdict is, with
    P(improvement) and its CI and Welch's p), `.df` the rows of the compared configurations."""
    from harness.reports.compare import compare as compare_runs

    if len(names) < 2:
        raise UserError("give at least two experiment names to compare")
    return compare_runs(_root(results), list(names), warn=lambda m: None)


def solve(env_id: str, gamma: float | None = None, **env_kwargs: Any) -> dict[str, Any]:
    """The exact solution `harness.solve` prints, as data: V, Q and the optimal policy by state, the discounted
    value of the start distribution and, where the env has a time limit, this policy's and the best possible
    expected return within it."""
    import gymnasium as gym

    from harness.course.solution import solve as solve_env
    from harness.experiment.envs import check_env_id, check_env_kwargs

    check_env_id(env_id)
    check_env_kwargs(env_id, env_kwargs)
    return solve_env(gym.make(env_id, **env_kwargs), gamma)


@dataclass
class Tuned:
    """A study as `harness.tune` leaves it: its answer to "did tuning help?", what was validated, where its files are."""

    answer: str
    """"better", "worse" or "no evidence of a difference" (the 95% CI of the difference decides); "" when nothing
    was validated (top_k 0 and no race)."""
    verdict: str
    """The sentence report.md opens with (the scores, the difference with its CI, P(improvement), Welch's p)."""
    validated: pd.DataFrame
    """One row per configuration retrained on the validation seeds, best first: configuration (baseline or tuned),
    trial, tuning_value, score, low, high (its 95% bootstrap CI), per_seed, final, hyperparams."""
    trials: pd.DataFrame
    """Every trial of the study (Optuna's trials_dataframe: number, value, state, params_...)."""
    folder: Path
    """The study's folder: report.md, best.toml, trials.csv, plots, the journal."""

    @property
    def best(self) -> Path:
        """best.toml: what `train(name, params=...)` and `harness.train NAME --params` take."""
        return self.folder / "best.toml"

    @property
    def report(self) -> Path:
        return self.folder / "report.md"


def _tuned(result: Any) -> Tuned:
    from harness.tuning.report import metric_words

    v = result.validation
    rows = [{"configuration": "baseline" if x.baseline else "tuned", "trial": x.trial, "tuning_value": x.tuning_value,
             "score": x.mean, "low": x.ci[0], "high": x.ci[1], "per_seed": list(x.values),
             "final": sum(x.final) / len(x.final) if x.final else None, "hyperparams": dict(x.hyperparams)}
            for x in v.validated]
    return Tuned(answer=v.verdict.answer if v.verdict is not None else "",
                 verdict=v.verdict.sentence(metric_words(result.cfg)) if v.verdict is not None else "",
                 validated=pd.DataFrame(rows), trials=result.study.trials_dataframe(), folder=result.cfg.study_dir)


def _study_config(name: str, results: str | Path | None, settings: Mapping[str, Any],
                  sets: Mapping[str, Any] | None, command: str) -> Any:
    import dataclasses

    from harness.tuning import config

    allowed = [f.name for f in dataclasses.fields(config.TuneSettings) if f.metadata.get("flag", True)]
    unknown = sorted(set(settings) - set(allowed))
    if unknown:
        raise UserError(f"unknown tuning setting(s) {', '.join(unknown)}; allowed: {', '.join(allowed)} "
                        "(the flags of harness.tune, with underscores)")
    config.check_flags(dict(settings))
    as_flags = [f"{key}={json.dumps(value)}" for key, value in (sets or {}).items()]  # what --set would parse
    return config.load(name, _root(results), dict(settings), sets=as_flags, command=command)


def _not_while_a_worker_imports_the_script(call: str) -> None:
    """A script run as `python my_script.py` that calls `call` at its top level: each worker process the study
    starts imports the script again (multiprocessing's forkserver), and would run the study again from inside
    itself. Refused there, before it opens anything, with the remedy; a notebook or a guarded script never gets here."""
    import multiprocessing

    if getattr(multiprocessing.current_process(), "_inheriting", False):  # a child still importing its parent's main
        raise UserError(f"{call} ran while a worker process was importing your script: put the call under "
                        "`if __name__ == \"__main__\":` (a script whose work starts processes must; notebooks need not)")


def tune(name: str, *, results: str | Path | None = None, workers: int | None = None,
         sets: Mapping[str, Any] | None = None, fresh: bool = False, **settings: Any) -> Tuned:
    """`harness.tune NAME`: the study file's [search] tuned by its [tune] protocol (trials, race, validation on
    fresh seeds beside the study file's own configuration, the ablation), with `settings` on top: the flags of
    `harness.tune` as keywords (trials=6, seeds_per_trial=1, validation_seeds="0-4", race=0, ablation=False,
    sampler_seed=3, ...). A study already there is resumed (`fresh=True` deletes it first); `sets` are `--set`
    keys as in `train`. It prints what the command prints and writes the same files; returns the answer.
    Its trials run in worker processes: in a script (not a notebook), call it under `if __name__ == "__main__":`."""
    _not_while_a_worker_imports_the_script("api.tune")
    from harness.common.cli import console, default_workers
    from harness.tuning import pipeline

    n = default_workers() if workers is None else workers
    if n < 1:
        raise UserError(f"workers must be >= 1, got {n}")
    shown = ", ".join([repr(name), *(f"{k}={v!r}" for k, v in settings.items())])
    cfg = _study_config(name, results, settings, sets, command=f"harness.api.tune({shown})")
    return _tuned(pipeline.tune(cfg, n, console(), fresh=fresh))


def study(name: str, *, results: str | Path | None = None, **settings: Any) -> Tuned:
    """A finished study read back from its folder (`harness.tune NAME --report`): nothing is trained. `settings`
    as in `tune`, where the study was made with other ones (validation_seeds, study files' [tune] overrides)."""
    from harness.tuning import pipeline

    cfg = _study_config(name, results, settings, None, command=f"harness.api.study({name!r})")
    if not cfg.study_dir.is_dir():
        raise UserError(f"no study {cfg.spec.name!r} in {cfg.study_dir.parent}: run api.tune({name!r}) first")
    return _tuned(pipeline.load(cfg))
