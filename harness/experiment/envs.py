"""Environment ids: checking them, and making the vectorised training and evaluation envs for a run."""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

import gymnasium as gym

if TYPE_CHECKING:
    from stable_baselines3.common.vec_env import VecEnv

import envs  # noqa: F401  (registers the course's environments, course/<Name>-v0)
from harness.common.errors import UserError, suggest

MONITOR_INFO: dict[str, tuple[str, ...]] = {"course/Bandit-v0": ("regret",)}
"""Episode-end info keys the Monitor files record beside reward/length/time, per env."""
STEP_FLAGS: dict[str, tuple[str, ...]] = {"course/Bandit-v0": ("optimal",)}
"""Per-step info flags a run records for every training step (runfolder.STEPS), per env."""


def check_env_id(env_id: str) -> None:
    if env_id not in gym.registry:
        raise UserError(f"unknown env id {env_id!r}{suggest(env_id, gym.registry.keys())}; "
                        "see gymnasium.pprint_registry() for the registered ones")


EPISODE_CAPS = ("CartPole-v0", "CartPole-v1")
"""Envs whose episode return is exactly its length (a reward of 1 a step), so their time limit caps it."""


def episode_cap(env_id: str) -> float | None:
    """The most one episode can return, where that is known exactly (CartPole-v1: 500), else None."""
    if env_id not in EPISODE_CAPS:
        return None
    steps = gym.spec(env_id).max_episode_steps
    return float(steps) if steps else None


RUN_SEEDED = ("instance_seed",)
"""Env kwargs that may say "run": each run then draws its own instance (bandit arms, knapsack items) from its seed."""


def resolve_env_kwargs(env_kwargs: dict[str, Any], seed: int) -> dict[str, Any]:
    """The env kwargs of one run: `instance_seed = "run"` becomes the run's seed."""
    return {k: (seed if k in RUN_SEEDED and v == "run" else v) for k, v in env_kwargs.items()}


def check_env_kwargs(env_id: str, env_kwargs: dict[str, Any]) -> None:
    """Build the env once so that a bad kwarg fails now, with the env's own message, not inside a worker."""
    accepted = env_kwarg_names(env_id)
    for key in env_kwargs:
        if accepted is not None and key not in accepted:
            raise UserError(f"unknown env kwarg {key!r} for {env_id}{suggest(key, accepted)}; "
                            f"valid: {', '.join(sorted(accepted)) or 'none'}")
    for key in RUN_SEEDED:
        value = env_kwargs.get(key)
        if isinstance(value, str) and value != "run":
            raise UserError(f"env kwarg {key} must be an integer or \"run\" (each run's own seed), got {value!r}")
    try:
        env = gym.make(env_id, **resolve_env_kwargs(env_kwargs, 0))
    except (TypeError, ValueError) as exc:
        raise UserError(f"cannot make {env_id} with env_kwargs {env_kwargs}: {exc}") from None
    env.close()


def env_kwarg_names(env_id: str) -> list[str] | None:
    """The keyword arguments `gymnasium.make(env_id, ...)` accepts: the env constructor's, plus make's own
    (`max_episode_steps`, `render_mode`, ...), or None when the constructor takes **kwargs and so accepts anything."""
    import inspect

    spec = gym.spec(env_id)
    entry = spec.entry_point
    if entry is None:
        return None
    creator = entry if callable(entry) else gym.envs.registration.load_env_creator(entry)
    try:
        params = inspect.signature(creator).parameters.values()
    except (TypeError, ValueError):
        return None
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params):
        return None
    names = {p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and p.name != "self"}
    made = {p.name for p in inspect.signature(gym.make).parameters.values() if p.kind is p.KEYWORD_ONLY
            or (p.kind is p.POSITIONAL_OR_KEYWORD and p.name != "id")}  # max_episode_steps, disable_env_checker, ...
    return sorted(names | made | {"render_mode"})


def make_envs(env_id: str, env_kwargs: dict[str, Any], n_envs: int, seed: int, vec_env: str = "dummy",
              monitor_dir: str | None = None) -> VecEnv:
    """A seeded SB3 VecEnv of `n_envs` Monitor-wrapped copies (env i seeded `seed + i`), via SB3's make_vec_env."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    cls = SubprocVecEnv if vec_env == "subproc" else DummyVecEnv
    return make_vec_env(env_id, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs, monitor_dir=monitor_dir,
                        vec_env_cls=cls, monitor_kwargs={"info_keywords": MONITOR_INFO.get(env_id, ())})
