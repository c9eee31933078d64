"""run(experiment, seed): the one training path. Train, tune and benchmark all come through here.

A run is fully determined by (experiment, seed) on the CPU; which env gets which seed is the seed policy of
harness.experiment.seeds. This is also the one place that sets torch to one thread: parallelism comes from
processes (harness.training.pool), never from threads inside one.
"""
from __future__ import annotations

import shlex
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.logger import Logger

from harness.common.fileio import sync_filesystem, write_json, write_text, write_toml
from harness.common.format import utc_now
from harness.common.interrupts import interruption_in
from harness.course.agent import Agent
from harness.experiment.algorithms import build_model
from harness.experiment.envs import STEP_FLAGS, make_envs, resolve_env_kwargs
from harness.experiment.experiment import Experiment
from harness.experiment.hyperparams import sb3_hyperparams
from harness.experiment.seeds import eval_seed, final_eval_seed
from harness.training import runfolder
from harness.training.callbacks import CurveEvalCallback, EvaluationHook, RecordEvaluation, RecordSteps, StopWhen
from harness.training.exact import exact_scores
from harness.training.provenance import git_state, machine, package_versions


@dataclass
class RunResult:
    path: Path
    seed: int
    skipped: bool  # True when a complete run was already there
    final_mean: float
    final_std: float
    wall_seconds: float
    fps: float
    exact: float | None = None
    """The policy's exact expected return where the env has a model (the run's score), else None."""

    def score_text(self) -> str:
        """The run's one number as commands print it: the exact return where there is one (the sampled final
        evaluation beside it), else the final evaluation's mean ± std."""
        if self.exact is not None:
            return f"score {self.exact:.2f} (exact; sampled {self.final_mean:.2f} ± {self.final_std:.2f})"
        return f"final return {self.final_mean:.2f} ± {self.final_std:.2f}"


def _exact(final: dict) -> float | None:
    ex = final.get("exact")
    return float(ex["policy_return"]) if ex else None


def read_result(path: Path, skipped: bool = True) -> RunResult:
    """The RunResult of a complete run folder."""
    run = runfolder.load_run(path)
    return RunResult(path=path, seed=run.seed, skipped=skipped, final_mean=run.final["mean_return"],
                     final_std=run.final["std_return"], wall_seconds=run.meta["wall_seconds"], fps=run.meta["fps"],
                     exact=_exact(run.final))


def run(
    exp: Experiment,
    seed: int,
    results: Path,
    *,
    force: bool = False,
    progress_bar: bool = False,
    command: str | None = None,
    on_evaluation: EvaluationHook | None = None,
    path: Path | None = None,
    save_model: bool = True,
    stop_when: StopWhen | None = None,
) -> RunResult:
    """Train `exp` with `seed` into its run folder (or `path`), evaluate the final policy, mark it complete.

    A complete folder is reused unless `force`; anything else there is wiped and retrained. On an exception or
    Ctrl-C the folder is left without its `complete` marker and meta.json says why. `on_evaluation` is called
    after every evaluation with (timesteps, mean return); returning False ends training early (tuning prunes so);
    `stop_when` ends it at an evaluation that meets its rule (tuning for time stops a solved seed so).
    """
    path = Path(path) if path is not None else runfolder.run_dir(results, exp, seed)
    if runfolder.is_complete(path) and not force:
        return read_result(path)
    with runfolder.lock(path):
        if runfolder.is_complete(path) and not force:  # another process finished it since the check above
            return read_result(path)
        return _train(exp, seed, path, force=force, progress_bar=progress_bar, command=command,
                      on_evaluation=on_evaluation, save_model=save_model, stop_when=stop_when)


def _train(exp: Experiment, seed: int, path: Path, *, force: bool, progress_bar: bool, command: str | None,
           on_evaluation: EvaluationHook | None, save_model: bool, stop_when: StopWhen | None) -> RunResult:
    torch.set_num_threads(1)  # the one place: see the module docstring
    runfolder.reset(path)
    write_toml(path / runfolder.EXPERIMENT, exp.to_dict(),
               header=f"# resolved experiment {exp.name}, config-id {exp.config_id()}\n", durable=False)
    meta = _started_meta(exp, seed, command)
    write_json(path / runfolder.META, meta, durable=False)
    envs: list[Any] = []  # every env the run made, closed at the end whatever happens
    logger: Logger | None = None
    wall_start, cpu_start = time.perf_counter(), time.process_time()
    env_kwargs = resolve_env_kwargs(exp.env_kwargs, seed)  # instance_seed = "run": this run's own instance
    try:
        train_env = make_envs(exp.env_id, env_kwargs, exp.n_envs, seed, exp.vec_env,
                              monitor_dir=str(path / runfolder.MONITOR_DIR))
        envs.append(train_env)
        model = build_model(exp.algo_spec(), exp.policy, train_env, seed, sb3_hyperparams(exp))
        logger = _logger(exp, path)
        if hasattr(model, "set_logger"):
            model.set_logger(logger)
        recorder = RecordEvaluation(path / runfolder.EVALUATIONS, on_evaluation, clocks=(wall_start, cpu_start),
                                    stop_when=stop_when)
        callback, evaluator = _callbacks(exp, seed, env_kwargs, path, recorder, envs)
        learn_start = time.perf_counter()
        model.learn(total_timesteps=exp.total_timesteps, callback=callback, progress_bar=progress_bar)
        learn_seconds = time.perf_counter() - learn_start
        eval_seconds = evaluator.eval_seconds if evaluator is not None else 0.0
        final_start = time.perf_counter()
        final = _final_evaluation(exp, seed, env_kwargs, model, envs)
        final_seconds = time.perf_counter() - final_start
        save_start = time.perf_counter()
        if save_model:  # tuning trials skip it: thousands of model zips nobody loads
            _save_model(model, path)
        save_seconds = time.perf_counter() - save_start
        write_json(path / runfolder.FINAL, final, durable=False)
        meta.update(status="complete", ended_at=utc_now(), wall_seconds=round(time.perf_counter() - wall_start, 3),
                    setup_seconds=round(learn_start - wall_start, 3),  # envs and model built
                    learn_seconds=round(learn_seconds, 3), eval_seconds=round(eval_seconds, 3),
                    final_eval_seconds=round(final_seconds, 3), save_seconds=round(save_seconds, 3),
                    **_how_it_ran(exp, path, model, recorder, max(learn_seconds - eval_seconds, 1e-9)))
        write_json(path / runfolder.META, meta, durable=False)
        sync_filesystem(path)  # the run's files on disk before the marker that vouches for them (see fileio)
        write_text(path / runfolder.COMPLETE, utc_now() + "\n", durable=False)
    except BaseException as exc:
        stopped = interruption_in(exc)  # a Ctrl-C or SIGTERM, perhaps surfacing as the error of a cut-short cleanup
        meta.update(status="failed" if stopped is None else "interrupted", ended_at=utc_now(),
                    error=f"{type(exc).__name__}: {exc}" if stopped in (None, exc)
                    else f"KeyboardInterrupt: {stopped} (surfacing as {type(exc).__name__}: {exc})")
        write_json(path / runfolder.META, meta, durable=False)
        if stopped is not None and stopped is not exc:
            raise KeyboardInterrupt(*stopped.args) from exc  # an interruption to every caller, not a failure
        raise
    finally:
        for env in envs:
            env.close()
        if logger is not None:
            logger.close()
    return RunResult(path=path, seed=seed, skipped=False, final_mean=final["mean_return"],
                     final_std=final["std_return"], wall_seconds=meta["wall_seconds"], fps=meta["fps"],
                     exact=_exact(final))


def _how_it_ran(exp: Experiment, path: Path, model: Any, recorder: RecordEvaluation,
                train_seconds: float) -> dict[str, Any]:
    """meta.json's account of a finished run besides its times: evaluation clock and envs, steps, speed, episodes."""
    return {"eval_clock": recorder.clock,
            "evaluation": {"envs": eval_envs(exp, exp.eval_episodes),
                           "final_envs": eval_envs(exp, exp.final_eval_episodes), "how": EVALUATION_HOW},
            "timesteps": int(model.num_timesteps), "fps": round(model.num_timesteps / train_seconds, 1),
            "training_episodes": training_episodes(path),  # Monitor's count: what an episode budget spent
            "budget": exp.budget(),
            "stopped_early": recorder.stopped}  # an evaluation hook said stop


def _started_meta(exp: Experiment, seed: int, command: str | None) -> dict[str, Any]:
    """meta.json as a run starts: what it is, what made it, where (completed by `_train` when it ends)."""
    meta: dict[str, Any] = {
        "name": exp.name, "config_id": exp.config_id(), "env_id": exp.env_id, "algo": exp.algo, "seed": seed,
        "eval_seed": eval_seed(seed), "final_eval_seed": final_eval_seed(seed),
        "command": command or shlex.join([Path(sys.executable).name, *sys.argv]),
        "packages": package_versions(), "git": git_state(), "machine": machine(),
        "started_at": utc_now(), "status": "running",
    }
    if resolve_env_kwargs(exp.env_kwargs, seed) != exp.env_kwargs:
        meta["env_kwargs"] = resolve_env_kwargs(exp.env_kwargs, seed)  # the instance this run was given
    return meta


def _callbacks(exp: Experiment, seed: int, env_kwargs: dict[str, Any], path: Path, recorder: RecordEvaluation,
               envs: list[Any]) -> tuple[Any, CurveEvalCallback | None]:
    """SB3's callbacks for a run: the periodic evaluation (its env appended to `envs`), the course worlds' step
    flags, an episode budget's stop. Returns (what model.learn takes, the evaluator or None)."""
    callbacks: list[Any] = []
    evaluator: CurveEvalCallback | None = None
    if exp.eval_freq:  # no periodic evaluation, no evaluation env and no callback looking at every step
        eval_env = make_envs(exp.env_id, env_kwargs, eval_envs(exp, exp.eval_episodes), eval_seed(seed))
        envs.append(eval_env)
        evaluator = CurveEvalCallback(
            eval_env, n_eval_episodes=exp.eval_episodes, deterministic=True, verbose=0, warn=False,
            eval_freq=max(exp.eval_freq // exp.n_envs, 1), log_path=str(path), callback_after_eval=recorder,
        )
        callbacks.append(evaluator)
    if exp.env_id in STEP_FLAGS:
        callbacks.append(RecordSteps(path / runfolder.STEPS, STEP_FLAGS[exp.env_id]))
    if exp.total_episodes:  # an episode budget: SB3's own stop, within the step cap (total_timesteps)
        from stable_baselines3.common.callbacks import StopTrainingOnMaxEpisodes

        callbacks.append(StopTrainingOnMaxEpisodes(max_episodes=exp.total_episodes))
    return (callbacks[0] if len(callbacks) == 1 else (callbacks or None)), evaluator  # a list: a CallbackList


def _final_evaluation(exp: Experiment, seed: int, env_kwargs: dict[str, Any], model: Any,
                      envs: list[Any]) -> dict[str, Any]:
    """final.json: the last policy on `final_eval_episodes` episodes from the final-evaluation seed, and the exact
    scores of a course world that has them."""
    final_env = make_envs(exp.env_id, env_kwargs, eval_envs(exp, exp.final_eval_episodes), final_eval_seed(seed))
    envs.append(final_env)
    returns, lengths = evaluate(model, final_env, exp.final_eval_episodes)
    rets, lens = np.asarray(returns, float), np.asarray(lengths, float)
    final = {
        "timesteps": int(model.num_timesteps), "episodes": len(rets),
        "mean_return": float(rets.mean()), "std_return": float(rets.std()),
        "mean_length": float(lens.mean()), "returns": rets.tolist(), "lengths": lens.astype(int).tolist(),
    }
    exact = exact_scores(exp.env_id, env_kwargs, model)
    if exact is not None:
        final["exact"] = exact
    return final


def training_episodes(path: Path) -> int:
    """Episodes finished while training: the lines of the training envs' Monitor files (two header lines each)."""
    return sum(max(len(f.read_text().splitlines()) - 2, 0) for f in (path / runfolder.MONITOR_DIR).glob("*.monitor.csv"))


EVALUATION_HOW = ("deterministic policy; SB3 evaluate_policy over a DummyVecEnv of `envs` Monitor-wrapped envs, "
                  "env i seeded eval_seed + i (final evaluation: final_eval_seed + i), episodes split evenly; a course "
                  "agent's final evaluation on one env plays the same episodes stepping the env directly")
"""How a run's evaluations were played, recorded in meta.json (runs from before eval_envs existed lack it: one env,
episodes one after another)."""


def evaluate(model: Any, env: Any, episodes: int) -> tuple[list[float], list[int]]:
    """The returns and lengths of `episodes` episodes of the model's deterministic policy on `env`: SB3's
    evaluate_policy, or a course agent's own `evaluate` (the same episodes, without evaluate_policy's per-step batch
    copies: most of a small run's time otherwise)."""
    if isinstance(model, Agent):
        return model.evaluate(env, episodes)
    returns, lengths = evaluate_policy(model, env, n_eval_episodes=episodes, deterministic=True,
                                       return_episode_rewards=True, warn=False)
    assert isinstance(returns, list) and isinstance(lengths, list)  # return_episode_rewards=True
    return returns, lengths


def eval_envs(exp: Experiment, episodes: int) -> int:
    """How many envs an evaluation of `episodes` episodes is played on: `eval_envs`, at most one per episode."""
    return max(1, min(exp.eval_envs, episodes))


def _logger(exp: Experiment, path: Path) -> Logger:
    """SB3's logger for the run: TensorBoard event files in the run folder when asked, else nothing at all (SB3's
    default would make an empty $TMPDIR/SB3-<date> folder per run)."""
    if not exp.tensorboard:
        return Logger(folder=None, output_formats=[])
    from stable_baselines3.common.logger import configure

    return configure(str(path / runfolder.TENSORBOARD_DIR), ["tensorboard"])


def _save_model(model: Any, path: Path) -> None:
    tmp = path / "model.tmp.zip"
    model.save(tmp)
    tmp.replace(path / runfolder.MODEL)
