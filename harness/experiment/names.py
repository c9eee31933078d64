"""The names each built-in algorithm takes, read from its source without importing it, so a command refuses a
misspelt `--set` key before it imports torch (`python -m harness.train cartpole_dqn --set learning_rat=1e-3`: 0.1 s,
not the seconds SB3 and torch take to load).

The names are its constructor's arguments, as `AlgoSpec.parameters()` and `AlgoSpec.policy_parameters()` read them
from the imported class's signature once the experiment is built (which checks every name again, and the values);
here they are read from the same constructor's source with `ast`. The table below says where each constructor is;
tests/test_train_cli.py checks that both ways give the same names for every entry, so a new SB3 that moves one
fails a test instead of refusing a good key. An algorithm or policy not in the table (`module:Class`, CnnPolicy) is
checked when the experiment is built, as before. The messages are the ones the late check gives.
"""
from __future__ import annotations

import ast
import functools
import importlib.util
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from harness.common.errors import UserError, suggest
from harness.experiment.algorithms import RESERVED_ARGS, RESERVED_POLICY_ARGS
from harness.experiment.experiment import EXPERIMENT_FIELDS

_SB3 = "stable_baselines3"
ALGORITHM_SOURCES: dict[str, tuple[str, str, str]] = {
    "dqn": (_SB3, "dqn/dqn.py", "DQN"),
    "a2c": (_SB3, "a2c/a2c.py", "A2C"),
    "ppo": (_SB3, "ppo/ppo.py", "PPO"),
    "qlearning": ("harness", "course/tabular.py", "QLearning"),
    "epsilon_greedy": ("harness", "course/tabular.py", "EpsilonGreedy"),
    "value_iteration": ("harness", "course/tabular.py", "ValueIterationAgent"),
    "random": ("harness", "course/agent.py", "Agent"),  # RandomAgent keeps the base class's constructor
}
"""Built-in algorithm -> (package, file in it, the class whose `__init__` it uses)."""
POLICY_SOURCES: dict[tuple[str, str], tuple[str, str, str]] = {
    ("dqn", "MlpPolicy"): (_SB3, "dqn/policies.py", "DQNPolicy"),
    ("a2c", "MlpPolicy"): (_SB3, "common/policies.py", "ActorCriticPolicy"),
    ("ppo", "MlpPolicy"): (_SB3, "common/policies.py", "ActorCriticPolicy"),
}
"""(algorithm, policy) -> where its policy class's `__init__` is (what `policy_kwargs` may hold)."""


@functools.cache
def _constructor(package: str, file: str, cls: str) -> ast.arguments | None:
    """The arguments of `cls.__init__` in `package/file`, found without importing the package (None if not there)."""
    spec = importlib.util.find_spec(package)  # a top-level package is found, not imported
    if spec is None or not spec.submodule_search_locations:
        return None
    path = Path(next(iter(spec.submodule_search_locations))) / file
    try:
        tree = ast.parse(path.read_text(encoding="utf-8"))
    except (OSError, SyntaxError, ValueError):
        return None
    for node in tree.body:
        if isinstance(node, ast.ClassDef) and node.name == cls:
            for item in node.body:
                if isinstance(item, ast.FunctionDef) and item.name == "__init__":
                    return item.args
    return None


def hyperparameter_names(algo: str) -> set[str] | None:
    """What a study may set for a built-in algorithm (its constructor's positional-or-keyword arguments but the
    harness's own), or None when it is not known here."""
    where = ALGORITHM_SOURCES.get(algo)
    args = _constructor(*where) if where else None
    return None if args is None else {a.arg for a in args.args if a.arg not in RESERVED_ARGS}


def policy_keyword_names(algo: str, policy: str) -> set[str] | None:
    """The keys `policy_kwargs` may hold for (algo, policy), every argument of its policy's constructor, or None."""
    where = POLICY_SOURCES.get((algo, policy))
    args = _constructor(*where) if where else None
    if args is None:
        return None
    every = [*args.posonlyargs, *args.args, *args.kwonlyargs, *filter(None, (args.vararg, args.kwarg))]
    return {a.arg for a in every if a.arg not in RESERVED_POLICY_ARGS}


ALIASES: dict[str, tuple[str, ...]] = {
    "lr": ("learning_rate",), "alpha": ("learning_rate",), "step_size": ("learning_rate",),
    "discount": ("gamma",), "discount_factor": ("gamma",),
    "epsilon": ("exploration_final_eps", "exploration_initial_eps"),
    "epsilon_min": ("exploration_final_eps",), "epsilon_start": ("exploration_initial_eps",),
    "entropy": ("ent_coef",), "entropy_coef": ("ent_coef",), "lambda": ("gae_lambda",),
    "clip_param": ("clip_range",), "polyak": ("tau",), "target_update_freq": ("target_update_interval",),
    "steps": ("total_timesteps",), "timesteps": ("total_timesteps",),
}
"""Other libraries' and textbooks' words for our hyperparameters (SLM Lab, RLlib, CleanRL, the lecture notes'
alpha and epsilon): offered first when a `--set` or [hyperparams] key is one of them and the algorithm takes it."""


LAYER_WORDS = ("hidden_sizes", "hidden_size", "hidden_layers", "hidden", "layers", "network", "architecture")
"""Words for the network's layers, which SB3 takes as policy_kwargs.net_arch."""


def unknown_hyperparameter(name: str, algo: str, valid: Iterable[str], policy_keys: Iterable[str],
                           policy: str) -> UserError:
    """The one line for a hyperparameter `algo` does not take, with the name it may have meant."""
    valid, policy_keys = sorted(valid), set(policy_keys)
    if name in policy_keys:
        hint = f" (a keyword of its {policy}: write policy_kwargs.{name})"
    elif name.lower() in LAYER_WORDS and "net_arch" in policy_keys:
        hint = f" (the layers are its {policy}'s net_arch: write policy_kwargs.net_arch=[64, 64])"
    elif name.lower() in ("seed", "seeds"):
        hint = " (RNG seeds are not a hyperparameter: harness.train takes --seeds 0-4, harness.tune its seed flags)"
    else:
        hint = suggest(name, [*valid, *EXPERIMENT_FIELDS], aliases=ALIASES)
    takes = f"valid: {', '.join(valid)}" if valid else f"{algo} takes no hyperparameters"
    return UserError(f"unknown hyperparameter {name!r} for {algo}{hint}; {takes}; [experiment] "
                     f"fields: {', '.join(EXPERIMENT_FIELDS)}")


def unknown_policy_key(key: str, algo: str, policy: str, valid: Iterable[str]) -> UserError:
    valid = sorted(valid)
    return UserError(f"unknown policy_kwargs key {key!r} for {algo} {policy}{suggest(key, valid)}; "
                     f"valid: {', '.join(valid)}")


def check_command_sets(name: str, algo: str | None, items: Sequence[str]) -> None:
    """A command line's `--set` keys for experiment `name` (a study in studies/ or a file's path) and its --algo.
    Without any, the study file is not read here: the command starts its forkserver first (`start_early`), so that
    torch loads on the other core while the file is checked."""
    if not items:
        return
    from harness.experiment.files import experiment_path, read_toml
    from harness.experiment.overrides import parse_sets

    check_set_names(read_toml(experiment_path(name), "study file"), algo, parse_sets(items))


def check_set_names(study: dict[str, Any], algo: str | None, sets: Sequence[tuple[str, Any]]) -> None:
    """Refuse a `--set` key the experiment's algorithm does not take, before anything imports torch. `study` is the
    study file as read (its [experiment] table names the algorithm and policy), `algo` the --algo flag; the last
    `--set algo=` or `--set policy=` wins, as when the experiment is built. What is not known here is left to it."""
    table = study.get("experiment")
    if not isinstance(table, dict):  # a study file without one is refused by name when it is read
        return
    chosen = next((v for k, v in reversed(sets) if k == "algo"), algo or table.get("algo"))
    policy = str(next((v for k, v in reversed(sets) if k == "policy"), table.get("policy", "MlpPolicy")))
    if not isinstance(chosen, str):
        return
    names = hyperparameter_names(chosen)
    if names is None:
        return
    policy_keys = policy_keyword_names(chosen, policy)
    for key, _ in sets:
        field, _, rest = key.partition(".")
        if field in EXPERIMENT_FIELDS:
            continue
        if field not in names:
            raise unknown_hyperparameter(field, chosen, names, policy_keys or (), policy)
        if field == "policy_kwargs" and rest and policy_keys is not None and rest.split(".")[0] not in policy_keys:
            raise unknown_policy_key(rest.split(".")[0], chosen, policy, policy_keys)
