"""The classic rows beside RL Zoo's own code, re-run here (`python -m harness.perf zoo`).

For each classic row (CartPole-v1 and LunarLander-v3 x DQN, A2C, PPO: our study files, which carry RL Zoo's
hyperparameters) and each seed, RL Zoo trains with its own command, `python -m rl_zoo3.train` (its hyperparams/*.yml,
its env construction, its seeding), at our study file's budget, no evaluation during training and one torch thread.
Its final model is then scored by *our* final evaluation: the same number of deterministic episodes, on the same
evaluation seeds (final_eval_seed(seed) + i), on the same number of envs, as our run of that seed. Our side is our
own run folder for (study file, seed), trained when missing. The six rows use no VecNormalize or other wrapper, so
the model zip is all there is to evaluate.

An RL Zoo run is a folder `<results>/zoo/<row>/seed_<k>/` with RL Zoo's log folder (`rl_zoo/`: its model zip,
Monitor file and the config.yml it trained with), our final.json and meta.json, and a `complete` marker written last:
a complete folder is read back, anything else is wiped and retrained (resumable, like our run folders).
"""
from __future__ import annotations

import json
import os
import shlex
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from harness.common.errors import UserError
from harness.common.fileio import write_json, write_text
from harness.common.format import seeds as seed_text
from harness.common.format import utc_now
from harness.experiment.experiment import Experiment
from harness.reports.zoo import COMPLETE, REPORTED, compare, reported_text, zoo_dir, zoo_score, zoo_scores

ROWS = tuple(REPORTED)
"""The classic rows: study files whose [hyperparams] are RL Zoo's for that (algo, env)."""
RL_ZOO_LOGS = "rl_zoo"


@dataclass
class ZooRun:
    """One RL Zoo run scored by our final evaluation."""

    row: str
    seed: int
    path: Path
    score: float
    """The mean return of our final evaluation of RL Zoo's final model."""
    wall_seconds: float
    skipped: bool


def zoo_available() -> bool:
    try:
        import rl_zoo3  # noqa: F401
    except ImportError:
        return False
    return True


def require_zoo() -> None:
    if not zoo_available():
        raise UserError("the zoo section needs RL Zoo: pip install -e '.[zoo]' (rl_zoo3)")


def experiment(row: str, timesteps: int | None = None) -> Experiment:
    """Our experiment of a classic row, at `timesteps` when given (both sides then train that budget)."""
    from harness.experiment.files import load_experiment_file
    from harness.experiment.overrides import apply_sets

    if row not in ROWS:
        raise UserError(f"unknown row {row!r}; allowed: {', '.join(ROWS)}")
    exp = load_experiment_file(row)[0]
    return apply_sets(exp, [("total_timesteps", timesteps)]) if timesteps else exp


def zoo_command(exp: Experiment, seed: int, log_folder: Path) -> list[str]:
    """RL Zoo's own training command for `exp`'s (algo, env) at `exp`'s budget: its hyperparameters, no evaluation
    or checkpoints while training, one torch thread."""
    return [sys.executable, "-m", "rl_zoo3.train", "--algo", exp.algo, "--env", exp.env_id, "--seed", str(seed),
            "-n", str(exp.total_timesteps), "-f", str(log_folder), "--eval-freq", "-1", "--save-freq", "-1",
            "--num-threads", "1", "--device", "cpu", "--vec-env", "dummy", "--verbose", "0"]


def zoo_environment(log_folder: Path) -> dict[str, str]:
    """The environment an RL Zoo process runs in: ours, with SB3's logger folder inside `log_folder`. RL Zoo trains
    without a logger folder, so each of its models' `learn()` made an empty /tmp/SB3-<date> directory (SB3's
    `logger.configure` falls back to one when $SB3_LOGDIR is unset): hundreds left behind by one search."""
    return {**os.environ, "SB3_LOGDIR": str(log_folder / "sb3_logger")}


def read_zoo_run(path: Path, row: str, seed: int) -> ZooRun:
    """A complete RL Zoo run folder read back."""
    score = zoo_score(path)
    assert score is not None, path  # callers check `complete` first
    meta = json.loads((path / "meta.json").read_text())
    return ZooRun(row=row, seed=seed, path=path, score=score, wall_seconds=float(meta["wall_seconds"]), skipped=True)


def run_zoo(row: str, seed: int, results: Path, timesteps: int | None = None, force: bool = False) -> ZooRun:
    """RL Zoo's training of `row` with `seed`, then our final evaluation of its final model (see the module)."""
    path = zoo_dir(results, row, seed, timesteps)
    if (path / COMPLETE).is_file() and not force:
        return read_zoo_run(path, row, seed)
    return train_with_zoo(experiment(row, timesteps), seed, path, row)


def train_with_zoo(exp: Experiment, seed: int, path: Path, label: str, params: dict[str, Any] | None = None) -> ZooRun:
    """RL Zoo's own training of `exp`'s (algo, env) with `seed` into the run folder `path` (wiped first), its
    hyperparameters file with `params` on top (RL Zoo's `-params key:value`, which it parses itself), then our final
    evaluation of its final model; `complete` written last."""
    from harness.training import runfolder

    require_zoo()
    with runfolder.lock(path):
        runfolder.reset(path)
        cmd = zoo_command(exp, seed, path / RL_ZOO_LOGS)
        if params:
            cmd += ["-params", *(f"{k}:{zoo_value(v)}" for k, v in params.items())]
        meta: dict[str, Any] = {"row": label, "env_id": exp.env_id, "algo": exp.algo, "seed": seed,
                                "total_timesteps": exp.total_timesteps, "command": shlex.join(cmd[1:]),
                                "started_at": utc_now(), "status": "running", "packages": _versions()}
        write_json(path / "meta.json", meta, durable=False)
        start = time.perf_counter()
        with open(path / "train.log", "w") as log:
            done = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT, check=False,
                                  env=zoo_environment(path / RL_ZOO_LOGS))
        train_seconds = time.perf_counter() - start
        if done.returncode != 0:
            meta.update(status="failed", error=f"rl_zoo3.train exited {done.returncode} (see train.log)")
            write_json(path / "meta.json", meta, durable=False)
            tail = (path / "train.log").read_text().strip().splitlines()[-1:] or ["(no output)"]
            raise RuntimeError(f"RL Zoo's training of {label} seed {seed} failed: {tail[0]} ({path / 'train.log'})")
        model_path = path / RL_ZOO_LOGS / exp.algo / f"{exp.env_id}_1" / f"{exp.env_id}.zip"
        final, timesteps_done = evaluate_zoo_model(exp, seed, model_path)
        config = model_path.parent / exp.env_id / "config.yml"
        if config.is_file():  # the hyperparameters RL Zoo trained with, beside the result (small text)
            shutil.copyfile(config, path / "zoo_config.yml")
        meta.update(status="complete", ended_at=utc_now(), train_seconds=round(train_seconds, 3),
                    wall_seconds=round(time.perf_counter() - start, 3), timesteps=timesteps_done,
                    final_eval_seed=final["final_eval_seed"], final_envs=final["envs"])
        write_json(path / "final.json", final, durable=False)
        write_json(path / "meta.json", meta, durable=False)
        write_text(path / COMPLETE, utc_now() + "\n")
    return ZooRun(row=label, seed=seed, path=path, score=final["mean_return"], wall_seconds=meta["wall_seconds"],
                  skipped=False)


def zoo_value(value: Any) -> str:
    """A hyperparameter as RL Zoo's `-params key:value` reads it (Python literal syntax; a dict as dict(...))."""
    if isinstance(value, dict):
        return "dict(" + ", ".join(f"{k}={zoo_value(v)}" for k, v in value.items()) + ")"
    return repr(value)


def evaluate_zoo_model(exp: Experiment, seed: int, model_path: Path) -> tuple[dict[str, Any], int]:
    """Our final evaluation (harness.training.run) of the model RL Zoo saved: `exp`'s final episodes on
    final_eval_seed(seed), on as many envs as our run of that seed plays them."""
    import numpy as np
    import torch

    from harness.experiment.algorithms import get_algo
    from harness.experiment.envs import make_envs
    from harness.experiment.seeds import final_eval_seed
    from harness.training.run import eval_envs, evaluate

    torch.set_num_threads(1)
    cls: Any = get_algo(exp.algo).cls  # an SB3 algorithm class: the six rows are dqn, a2c, ppo
    model = cls.load(model_path, device="cpu")
    n = eval_envs(exp, exp.final_eval_episodes)
    env = make_envs(exp.env_id, {}, n, final_eval_seed(seed))
    try:
        returns, lengths = evaluate(model, env, exp.final_eval_episodes)
    finally:
        env.close()
    rets, lens = np.asarray(returns, float), np.asarray(lengths, float)
    return ({"timesteps": int(model.num_timesteps), "episodes": len(rets), "mean_return": float(rets.mean()),
             "std_return": float(rets.std()), "mean_length": float(lens.mean()), "returns": rets.tolist(),
             "lengths": lens.astype(int).tolist(), "final_eval_seed": final_eval_seed(seed), "envs": n},
            int(model.num_timesteps))


def run_ours(row: str, seed: int, results: Path, timesteps: int | None = None) -> tuple[float, float, bool]:
    """Our run of (row, seed): its final evaluation's mean return, its wall seconds, and whether it was there."""
    from harness.training.run import run

    r = run(experiment(row, timesteps), seed, results, command=f"python -m harness.perf zoo ({row}, seed {seed})")
    return r.final_mean, r.wall_seconds, r.skipped


def _versions() -> dict[str, str]:
    from importlib.metadata import version

    from harness.training.provenance import package_versions

    return {**package_versions(), "rl_zoo3": version("rl_zoo3"), "sb3_contrib": version("sb3_contrib")}


Job = tuple[str, str, int]
"""(side, row, seed): side is "zoo" or "ours"."""


def _do(job: Job, results: str, timesteps: int | None) -> tuple[Job, float, float, bool]:
    side, row, seed = job
    if side == "zoo":
        z = run_zoo(row, seed, Path(results), timesteps)
        return job, z.score, z.wall_seconds, z.skipped
    score, wall, skipped = run_ours(row, seed, Path(results), timesteps)
    return job, score, wall, skipped


def run_jobs(jobs: list[Job], results: Path, timesteps: int | None, workers: int,
             emit: Callable[[str], None]) -> dict[Job, float]:
    """Every job's score, running the missing ones `workers` at a time (one process each), with progress and an
    ETA: each job's expected time from our past runs of the same configuration (harness.training.progress; RL
    Zoo's run trains the same thing), at the pace the runs done so far kept against that expectation."""
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from harness.training.progress import estimate, past_runs

    past = past_runs(results)
    exps = {job: experiment(job[1], timesteps) for job in jobs}
    expected = {job: estimate(exps[job], past) or exps[job].total_timesteps / 1000 for job in jobs}
    scores: dict[Job, float] = {}
    todo = []
    for job in jobs:
        done = _read_done(job, results, timesteps)
        if done is None:
            todo.append(job)
        else:
            scores[job] = done
    if not todo:
        emit(f"all {len(jobs)} runs already complete (read back; nothing trained)")
        return scores
    todo.sort(key=lambda j: -expected[j])  # longest first: the last minutes are not one long run on one core
    emit(f"{len(jobs) - len(todo)} of {len(jobs)} runs already complete; training {len(todo)} "
         f"(about {sum(expected[j] for j in todo) / 60 / workers:.0f} min with {workers} worker(s))")
    start, expected_done = time.perf_counter(), 0.0
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(_do, job, str(results), timesteps) for job in todo]
        for k, fut in enumerate(as_completed(futures), 1):
            job, score, wall, _ = fut.result()
            scores[job] = score
            expected_done += expected[job]
            left = sum(expected[j] for j in todo) - expected_done
            eta = (time.perf_counter() - start) / expected_done * left
            emit(f"  [{k}/{len(todo)}] {job[0]:4s} {job[1]} seed {job[2]}: {score:.1f} ({wall / 60:.1f} min); "
                 f"ETA {eta / 60:.0f} min")
    return scores


def _read_done(job: Job, results: Path, timesteps: int | None) -> float | None:
    side, row, seed = job
    if side == "zoo":
        return zoo_score(zoo_dir(results, row, seed, timesteps))
    from harness.training import runfolder
    from harness.training.run import read_result

    path = runfolder.run_dir(results, experiment(row, timesteps), seed)
    return read_result(path).final_mean if runfolder.is_complete(path) else None


@dataclass
class ZooOptions:
    """The zoo section's flags."""

    results: Path
    """Where both sides' runs are (and go): <results>/zoo/ and <results>/runs/."""
    rows: list[str]
    seeds: list[int] | None = None
    """--seeds for every row; None: each row's seeds in the classic suite (lunarlander_dqn 0-9, the others 0-4)."""
    timesteps: int | None = None
    """--zoo-timesteps: both sides at this budget instead of the study files' (a quick check)."""
    workers: int = 2
    run: bool = True
    """False (--no-run): read back what is there, train nothing."""


def parse_rows(text: str | None) -> list[str]:
    if not text:
        return list(ROWS)
    rows = [r.strip() for r in text.split(",") if r.strip()]
    bad = [r for r in rows if r not in ROWS]
    if bad or not rows:
        raise UserError(f"bad --rows {text!r}: {bad[0] if bad else 'empty'}; allowed: {', '.join(ROWS)}")
    return rows


def planned_seeds(rows: list[str], seeds: list[int] | None) -> dict[str, list[int]]:
    """Each row's seeds: --seeds, else the row's seeds in the classic suite (the published benchmark's)."""
    if seeds is not None:
        return {row: list(seeds) for row in rows}
    from harness.experiment.suites import experiments_with_seeds, load_suite

    # the suite also holds tuned configurations under a row's name (cartpole_dqn's best.toml on seeds 10-14): the
    # row is its study file's own configuration, so its seeds are that entry's
    shipped = {row: experiment(row).config_id() for row in rows}
    own = {exp.name: s for exp, s in experiments_with_seeds(load_suite("classic"))
           if exp.name in shipped and exp.config_id() == shipped[exp.name]}
    return {row: own.get(row, [0, 1, 2, 3, 4]) for row in rows}


def ours_scores(results: Path, row: str, seeds: list[int], timesteps: int | None = None) -> dict[int, float]:
    """seed -> score of our complete runs of `row` (its shipped configuration, at `timesteps` when given)."""
    return {s: v for s in seeds if (v := _read_done(("ours", row, s), results, timesteps)) is not None}


def _cost(paths: list[Path]) -> str:
    """The runs' own wall minutes, summed, and the days they were made (another day may be another machine:
    each meta.json names its own)."""
    metas = [json.loads((p / "meta.json").read_text()) for p in paths]
    if not metas:
        return "none"
    days = sorted({m.get("ended_at", "")[:10] for m in metas})
    return f"{sum(m.get('wall_seconds', 0.0) for m in metas) / 60:.1f} min ({', '.join(days)})"


def zoo_section(opts: ZooOptions, emit: Callable[[str], None]) -> None:
    from harness.training import runfolder

    plan = planned_seeds(opts.rows, opts.seeds)
    if opts.run:
        require_zoo()
        jobs = [(side, row, s) for row in opts.rows for s in plan[row] for side in ("zoo", "ours")]
        run_jobs(jobs, opts.results, opts.timesteps, opts.workers, emit)
    emit("## The classic rows beside RL Zoo's own code, re-run here")
    emit("")
    emit("RL Zoo: `python -m rl_zoo3.train` with its own hyperparameters (hyperparams/*.yml), at the study file's "
         "budget, no evaluation while training, one torch thread; its final model scored by our final evaluation. "
         "Ours: the shipped study file's run of the same seed. Both sides: the mean return of the same "
         "deterministic final episodes on the same evaluation seeds. IQM with a 95% bootstrap CI; the difference of "
         "the means (ours - RL Zoo) with its 95% CI and p (Welch's t), over the seeds both sides have (unpaired, as if "
         "the two codes were unrelated); *same score*: the seeds on which both sides scored the same (to 1e-6), i.e. "
         "trained the same policy.")
    emit("")
    emit("| row | budget | seeds | RL Zoo re-run here | ours | ours - RL Zoo [95% CI] | Welch p | verdict | "
         "same score | reported by RL Zoo |")
    emit("|---|---|---|---|---|---|---|---|---|---|")
    per_seed: list[str] = []
    minutes: list[str] = []
    for row in opts.rows:
        exp = experiment(row, opts.timesteps)
        c = compare(row, ours_scores(opts.results, row, plan[row], opts.timesteps),
                    zoo_scores(opts.results, row, opts.timesteps))
        seeds = seed_text(c.seeds)
        emit(f"| {row} | {exp.total_timesteps:,} steps | {seeds} | {c.zoo.text()} | {c.ours.text()} | "
             f"{c.difference_text} | {c.welch_text} | {c.verdict} | {c.same_text} | {reported_text(row)} |")
        per_seed.append(f"| {row} | {', '.join(f'{v:.1f}' for v in c.zoo.scores.values())} | "
                        f"{', '.join(f'{v:.1f}' for v in c.ours.scores.values())} |")
        zoo_paths = [zoo_dir(opts.results, row, s, opts.timesteps) for s in c.seeds]
        our_paths = [runfolder.run_dir(opts.results, exp, s) for s in c.seeds]
        minutes.append(f"{row}: RL Zoo {_cost(zoo_paths)}, ours {_cost(our_paths)}")
    emit("")
    emit("Per seed (in seed order):")
    emit("")
    emit("| row | RL Zoo re-run here | ours |")
    emit("|---|---|---|")
    for line in per_seed:
        emit(line)
    emit("")
    emit("The runs' own wall times, summed (one torch thread each, two runs at a time on 2 cores), and the days they "
         "were made; runs made on other days may come from another machine (each run's meta.json names its own):")
    emit("")
    for line in minutes:
        emit(f"- {line}")

