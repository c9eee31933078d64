"""One tuning trial: its seeds train as parallel processes through run(), kept in lock-step at each evaluation so
the trial can report the across-seed mean to Optuna and be pruned as a whole.

Each seed process runs the spine's `run(experiment, seed)` with an `on_evaluation` hook that sends
(timesteps, mean return) to the trial and waits for "go" or "stop". The trial reports the mean over seeds as the
intermediate value for that step, asks the pruner, and answers every seed. Pruning is never considered before
`warmup_steps` (DQN's `learning_starts` plus one evaluation): a learner that has not started learning is not
judged (rl-baselines3-zoo #344).
"""
from __future__ import annotations

import math
import multiprocessing
import zlib
from multiprocessing.connection import wait
from pathlib import Path

import numpy as np
import optuna

from harness.config import Experiment
from harness.objective import Objective

TUNING_SEED_BASE = 10_000_000  # tuning seeds are >= this; validation and reported runs use small seeds


class TrialFailed(Exception):
    """A trial that diverged or crashed: marked FAIL with the reason; the study goes on."""


def trial_seeds(study_name: str, trial_number: int, n: int) -> list[int]:
    """Seeds for a trial, derived from (study, trial number) only, and disjoint from the seeds below
    TUNING_SEED_BASE that validation and `harness.train` use."""
    base = TUNING_SEED_BASE + (zlib.crc32(f"{study_name}:{trial_number}".encode()) % 10_000_000) * 100
    return [base + k for k in range(n)]


def warmup_steps(exp: Experiment) -> int:
    return int(exp.hyperparams.get("learning_starts", 0)) + exp.eval_freq


def _seed_process(exp: Experiment, seed: int, path: str, conn, command: str) -> None:
    import torch

    from harness.run import run

    torch.set_num_threads(1)

    def hook(timesteps: int, mean: float) -> bool:
        conn.send(("eval", timesteps, mean))
        return conn.recv() == "go"

    try:
        run(exp, seed, results=Path(path).parent, path=Path(path), on_evaluation=hook, save_model=False,
            command=command)
        conn.send(("done",))
    except Exception as exc:  # noqa: BLE001 - reported to the trial, which marks itself FAIL with the reason
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
    finally:
        conn.close()


def run_trial(trial: optuna.Trial, exp: Experiment, seeds: list[int], trial_dir: Path,
              objective: Objective, command: str = "") -> list[float]:
    """Train every seed, reporting across-seed means; returns the per-seed objective values.
    Raises optuna.TrialPruned when pruned and TrialFailed when a seed crashes or diverges."""
    ctx = multiprocessing.get_context("spawn")
    procs, conns = [], []
    for seed in seeds:
        parent, child = ctx.Pipe()
        p = ctx.Process(target=_seed_process, args=(exp, seed, str(trial_dir / f"seed_{seed}"), child, command),
                        daemon=True)
        p.start()
        child.close()
        procs.append(p)
        conns.append(parent)
    evals: list[list[tuple[int, float]]] = [[] for _ in seeds]
    done = [False] * len(seeds)
    reported, pruned, failure = 0, False, None
    warmup = warmup_steps(exp)
    try:
        while not all(done):
            for conn in wait([c for c, d in zip(conns, done) if not d]):
                i = conns.index(conn)
                try:
                    msg = conn.recv()
                except EOFError:
                    msg = ("error", f"seed {seeds[i]} process died (exit code {procs[i].exitcode})")
                if msg[0] == "eval":
                    evals[i].append((msg[1], msg[2]))
                elif msg[0] == "done":
                    done[i] = True
                else:
                    done[i], failure = True, msg[1]
            if failure:
                break
            waiting = [i for i in range(len(seeds)) if not done[i]]
            while waiting and all(len(evals[i]) > reported for i in waiting):
                step = evals[waiting[0]][reported][0]
                mean = float(np.mean([evals[i][reported][1] for i in waiting]))
                if not math.isfinite(mean):
                    failure = f"diverged: mean return {mean} at step {step}"
                    break
                trial.report(mean, step)
                pruned = pruned or (step >= warmup and trial.should_prune())
                for i in waiting:
                    conns[i].send("stop" if pruned else "go")
                reported += 1
            if failure:
                break
    finally:
        for p in procs:
            if failure and p.is_alive():
                p.kill()
            p.join()
        for c in conns:
            c.close()
    if failure:
        raise TrialFailed(failure)
    if pruned:
        raise optuna.TrialPruned(f"pruned after {reported} evaluations")
    values = []
    for seed in seeds:
        try:
            values.append(objective.of_run(trial_dir / f"seed_{seed}"))
        except (ValueError, OSError) as exc:
            raise TrialFailed(f"seed {seed}: {exc}") from None
    return values
