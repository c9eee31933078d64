"""Validation of an Experiment: every field checked, numbers normalised, so equal configurations get equal ids."""
from __future__ import annotations

import copy
from typing import Any

from harness.common.errors import UserError, suggest
from harness.experiment.experiment import VEC_ENV_KINDS, Experiment
from harness.experiment.ranges import COUNTS, positive_int


def time_limit(env_id: str, env_kwargs: dict[str, Any]) -> int | None:
    """The env's max_episode_steps: its registered limit, else a TimeLimit wrapped inside (MountainCar-v0 under
    the tabular discretiser, the bandit's pulls), else None."""
    import gymnasium as gym
    from gymnasium.wrappers import TimeLimit

    env = gym.make(env_id, **env_kwargs)
    try:
        e: Any = env
        while e is not None:
            if isinstance(e, TimeLimit):
                return int(e._max_episode_steps)
            e = getattr(e, "env", None)
        return None
    finally:
        env.close()


def episode_step_cap(exp: Experiment, spec: Any) -> int:
    """The step cap of an episode budget (total_episodes x the env's time limit), or the one line that says why
    this experiment cannot have one."""
    from harness.course.agent import Agent

    if not (isinstance(spec.cls, type) and issubclass(spec.cls, Agent)):
        raise UserError(f"total_episodes: {exp.algo} is an SB3 algorithm, whose schedules (exploration_fraction, "
                        "learning-rate schedules, rollouts) are fractions of a step budget; give total_timesteps "
                        "(episode budgets are for the course agents)")
    try:
        limit = time_limit(exp.env_id, exp.env_kwargs)
    except Exception as exc:  # noqa: BLE001 - a bad env kwarg is reported where the env is checked
        raise UserError(f"total_episodes: cannot make {exp.env_id} to read its time limit: {exc}") from None
    if not limit:
        raise UserError(f"total_episodes: {exp.env_id} has no time limit, so an episode budget has no step cap; "
                        "give total_timesteps")
    return positive_int(exp.total_episodes, "total_episodes") * limit


def _check_counts(exp: Experiment) -> None:
    """Normalise the counts in place (TOML's 1e5 becomes 100000), or refuse the first one below its minimum
    (total_timesteps only when total_episodes does not derive it)."""
    for name, minimum in COUNTS.items():
        if name != "total_timesteps" or not exp.total_episodes:
            setattr(exp, name, positive_int(getattr(exp, name), name, minimum=minimum))


def validate(exp: Experiment) -> Experiment:
    """Check every field; return a copy with numbers normalised (so equal configurations get equal ids)."""
    from harness.experiment import algorithms
    from harness.experiment.envs import check_env_id

    exp = copy.deepcopy(exp)
    for f in ("env_id", "algo", "policy", "vec_env"):
        if not isinstance(getattr(exp, f), str):
            raise UserError(f"{f} must be a string, got {getattr(exp, f)!r}")
    if not isinstance(exp.env_kwargs, dict):
        raise UserError(f"env_kwargs must be a table, got {exp.env_kwargs!r}")
    if not isinstance(exp.hyperparams, dict):
        raise UserError(f"hyperparams must be a table, got {exp.hyperparams!r}")
    _check_counts(exp)  # torch-free: a count below its minimum is refused before SB3 is imported
    check_env_id(exp.env_id)
    spec = algorithms.get_algo(exp.algo)
    policies = spec.policy_aliases()
    if not policies:
        exp.policy = "none"  # the course agents have no policy classes
    elif exp.policy not in policies:
        raise UserError(f"unknown policy {exp.policy!r} for {exp.algo}{suggest(exp.policy, policies)}; "
                        f"allowed: {', '.join(policies)}")
    if exp.total_episodes:
        exp.total_timesteps = positive_int(episode_step_cap(exp, spec), "total_timesteps")
    if not isinstance(exp.tensorboard, bool):
        raise UserError(f"tensorboard must be true or false, got {exp.tensorboard!r}")
    if exp.tensorboard:
        import importlib.util

        if importlib.util.find_spec("tensorboard") is None:
            raise UserError("tensorboard = true needs the tensorboard package: pip install -e '.[tensorboard]'")
    if exp.vec_env not in VEC_ENV_KINDS:
        raise UserError(f"vec_env must be one of {', '.join(VEC_ENV_KINDS)}, got {exp.vec_env!r}")
    from harness.experiment import hyperparams  # imports torch (its activation and optimizer classes)

    exp.hyperparams = hyperparams.normalise(spec, exp.policy, exp.hyperparams)
    return exp
