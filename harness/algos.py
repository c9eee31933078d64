"""Algorithm names -> classes, and what each accepts.

Built in: `dqn`, `a2c`, `ppo` (Stable-Baselines3). Hyperparameter names are SB3's own constructor arguments;
the valid set for an algorithm is read from its constructor signature, so nothing here has to be kept in sync by hand.
"""
from __future__ import annotations

import importlib
import inspect
from dataclasses import dataclass
from typing import Any

from stable_baselines3 import A2C, DQN, PPO

from harness.agents import EpsilonGreedy, QLearning, RandomAgent, ValueIterationAgent
from harness.errors import UserError, suggest

# Constructor arguments the harness sets itself; a study file may not.
RESERVED_ARGS = {"self", "policy", "env", "seed", "device", "verbose", "tensorboard_log", "_init_setup_model"}
# Policy constructor arguments the algorithm passes itself.
RESERVED_POLICY_ARGS = {"self", "observation_space", "action_space", "lr_schedule", "use_sde"}

FAMILIES = {"dqn": "value-based", "a2c": "policy-gradient", "ppo": "policy-gradient"}


@dataclass(frozen=True)
class AlgoSpec:
    name: str
    cls: type
    family: str

    def parameters(self) -> dict[str, inspect.Parameter]:
        """Hyperparameters a study may set: the constructor's arguments minus the ones the harness owns."""
        sig = _signature(self.cls.__init__)
        return {k: p for k, p in sig.parameters.items() if k not in RESERVED_ARGS and p.kind is p.POSITIONAL_OR_KEYWORD}

    def policy_aliases(self) -> dict[str, type]:
        return dict(getattr(self.cls, "policy_aliases", {}))

    def policy_parameters(self, policy: str) -> dict[str, inspect.Parameter]:
        """Keys `policy_kwargs` may hold for this policy, from the policy class's constructor signature."""
        policy_cls = self.policy_aliases()[policy]
        sig = _signature(policy_cls.__init__)
        return {k: p for k, p in sig.parameters.items() if k not in RESERVED_POLICY_ARGS}


def _signature(fn) -> inspect.Signature:
    """The signature with annotations as objects, also for modules using `from __future__ import annotations`."""
    try:
        return inspect.signature(fn, eval_str=True)
    except (NameError, TypeError, SyntaxError):
        return inspect.signature(fn)


ALGORITHMS: dict[str, AlgoSpec] = {
    "dqn": AlgoSpec("dqn", DQN, FAMILIES["dqn"]),
    "a2c": AlgoSpec("a2c", A2C, FAMILIES["a2c"]),
    "ppo": AlgoSpec("ppo", PPO, FAMILIES["ppo"]),
    "qlearning": AlgoSpec("qlearning", QLearning, QLearning.family),
    "epsilon_greedy": AlgoSpec("epsilon_greedy", EpsilonGreedy, EpsilonGreedy.family),
    "value_iteration": AlgoSpec("value_iteration", ValueIterationAgent, ValueIterationAgent.family),
    "random": AlgoSpec("random", RandomAgent, RandomAgent.family),
}
PROTOCOL = ("learn", "predict", "save", "load")


def get_algo(name: str) -> AlgoSpec:
    """A built-in name, or `package.module:ClassName` for a class with the harness protocol (see harness.agents)."""
    if name in ALGORITHMS:
        return ALGORITHMS[name]
    if ":" in name:
        return _import_algo(name)
    raise UserError(
        f"unknown algorithm {name!r}{suggest(name, ALGORITHMS)}; allowed: {', '.join(ALGORITHMS)}, "
        "or package.module:ClassName"
    )


def _import_algo(name: str) -> AlgoSpec:
    module_name, _, class_name = name.partition(":")
    if not module_name or not class_name.isidentifier():
        raise UserError(f"--algo {name!r}: expected package.module:ClassName")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise UserError(f"--algo {name!r}: cannot import {module_name} ({exc})") from None
    cls = getattr(module, class_name, None)
    if not isinstance(cls, type):
        raise UserError(f"--algo {name!r}: {module_name} has no class {class_name}")
    missing = [m for m in PROTOCOL if not callable(getattr(cls, m, None))]
    if missing:
        raise UserError(f"--algo {name!r}: {class_name} lacks {', '.join(missing)} (subclass harness.agents.Agent)")
    return AlgoSpec(name, cls, getattr(cls, "family", "custom"))


def build_model(spec: AlgoSpec, policy: str, env: Any, seed: int, hyperparams: dict[str, Any]):
    """Instantiate the algorithm on `env` with resolved hyperparameters (objects, not names), on the CPU."""
    return spec.cls(policy, env, seed=seed, device="cpu", verbose=0, **hyperparams)
