"""The values a hyperparameter can take, by its name in any algorithm that has it, the least each [experiment]
count may be (n_envs, eval_freq, ...), and the checks that use them.

Torch-free, so a command checks its `--set` values before it imports torch: `python -m harness.train cartpole_dqn
--set gamma=1.5` is refused at once, not after the seconds torch takes to load (`check_sets`); the same rule checks
every value again once it is coerced to SB3's types (harness.experiment.hyperparams).
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from harness.common.errors import UserError


def is_number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


# The values a hyperparameter can take, by its name in any algorithm that has it: (lowest, highest, what it is).
# SB3 takes gamma = 1.5, batch_size = 0 or exploration_fraction = 2 without a word and trains nonsense (a batch of
# none learns nothing); here they are refused before anything runs. A bound is inclusive unless the name is in
# OPEN_BELOW (greater than, not equal to, the lowest). Schedules and None are not numbers and are not checked.
RANGES: dict[str, tuple[float | None, float | None, str]] = {
    "gamma": (0.0, 1.0, "a discount factor"),
    "gae_lambda": (0.0, 1.0, "GAE's lambda"),
    "tau": (0.0, 1.0, "the soft-update coefficient (1: copy the weights)"),
    "exploration_fraction": (0.0, 1.0, "a fraction of the run"),
    "exploration_initial_eps": (0.0, 1.0, "a probability"),
    "exploration_final_eps": (0.0, 1.0, "a probability"),
    "epsilon": (0.0, 1.0, "a probability"),
    "learning_rate": (0.0, None, "a step size"),
    "max_grad_norm": (0.0, None, "a gradient norm"),
    "clip_range": (0.0, None, "PPO's clipping range"),
    "theta": (0.0, None, "value iteration's stopping threshold"),
    "ent_coef": (0.0, None, "a loss coefficient"),
    "vf_coef": (0.0, None, "a loss coefficient"),
    "batch_size": (1, None, "a number of transitions"),
    "buffer_size": (1, None, "a number of transitions"),
    "n_steps": (1, None, "steps per env per update"),
    "n_epochs": (1, None, "passes over each rollout"),
    "target_update_interval": (1, None, "env steps between target updates"),
    "train_freq": (1, None, "env steps between updates"),
    "learning_starts": (0, None, "env steps before learning"),
}
OPEN_BELOW = {"learning_rate", "max_grad_norm", "clip_range", "theta", "tau"}  # tau = 0 never updates the target


# The experiment's counts and the least each may be, in the order a study file's are checked (total_episodes
# first: when it is given, total_timesteps is derived from it).
COUNTS = {"total_episodes": 0, "total_timesteps": 1, "n_envs": 1, "eval_freq": 0, "eval_episodes": 1,
          "final_eval_episodes": 1, "eval_envs": 1}


def positive_int(value: Any, what: str, minimum: int = 1) -> int:
    """`value` as an int >= minimum (a float with an integer value, such as TOML's 1e5, is accepted)."""
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        raise UserError(f"{what} must be an integer >= {minimum}, got {value!r}")
    return value


def _layer_sizes(value: Any) -> list[Any]:
    """Every layer width in a net_arch: a list of ints, or a dict of such lists (pi/vf, qf)."""
    if isinstance(value, dict):
        return [w for v in value.values() for w in _layer_sizes(v)]
    return list(value) if isinstance(value, (list, tuple)) else []


def check_range(name: str, value: Any, where: str) -> None:
    """Raise UserError if `value`, a number for hyperparameter `name`, is outside the values it can take."""
    if name == "net_arch":  # a layer of no units (or fewer) is a traceback inside torch, or a net that is no net
        bad = [w for w in _layer_sizes(value) if is_number(w) and w < 1]
        if bad:
            raise UserError(f"{where} = {value!r} has a layer of {bad[0]!r} units: each layer needs >= 1")
        return
    if name == "gradient_steps" and is_number(value) and not (value == -1 or value >= 1):
        raise UserError(f"{where} = {value!r} is outside the values it can take (gradient steps per update): "
                        ">= 1, or -1 (as many as env steps collected)")
    if name not in RANGES or not is_number(value):
        return
    low, high, what = RANGES[name]
    below = low is not None and (value <= low if name in OPEN_BELOW else value < low)
    if below or (high is not None and value > high):
        if high is not None:
            allowed = f"from {low:g} to {high:g}"
        else:
            allowed = f"> {low:g}" if name in OPEN_BELOW else f">= {low:g}"
        raise UserError(f"{where} = {value!r} is outside the values it can take ({what}): {allowed}")


def check_sets(items: Sequence[str]) -> None:
    """A command line's `--set key=value` items, each key's last value checked against the values it can take (an
    [experiment] count, a top-level hyperparameter by its name, `policy_kwargs.net_arch` by its layers); what else
    a value must be (its type, a name the algorithm has) is checked when the experiment is built."""
    from harness.experiment.overrides import parse_sets

    for key, value in dict(parse_sets(items)).items():
        if key in COUNTS:  # an [experiment] count: n_envs, eval_freq, ...
            positive_int(value, key, minimum=COUNTS[key])
        elif "." not in key:
            check_range(key, value, key)
        elif key == "policy_kwargs.net_arch":
            check_range("net_arch", value, key)
