"""Algorithm names -> classes, and what each accepts.

Built in: `dqn`, `a2c`, `ppo` (Stable-Baselines3) and the course's `qlearning`, `epsilon_greedy`,
`value_iteration`, `random` (harness.course); any other class with the protocol as `package.module:ClassName`.
Hyperparameter names are the constructor's own arguments: the valid set for an algorithm is read from its
signature, so nothing here has to be kept in sync by hand. SB3 (and torch) are imported only when a class is
asked for: `FAMILIES` and `family` serve reports that never train.
"""
from __future__ import annotations

import functools
import importlib
import inspect
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from harness.common.errors import UserError, suggest

RESERVED_ARGS = {"self", "policy", "env", "seed", "device", "verbose", "tensorboard_log", "_init_setup_model"}
"""Constructor arguments the harness sets itself; a study file may not."""
RESERVED_POLICY_ARGS = {"self", "observation_space", "action_space", "lr_schedule", "use_sde"}
"""Policy constructor arguments the algorithm passes itself."""
FAMILIES = {"dqn": "value-based", "a2c": "policy-gradient", "ppo": "policy-gradient", "qlearning": "tabular",
            "epsilon_greedy": "tabular", "value_iteration": "planner", "random": "random"}
"""Family of each built-in algorithm; a `module:Class` algorithm declares its own (`family`, default custom)."""
PROTOCOL = ("learn", "predict", "save", "load")


@dataclass(frozen=True)
class AlgoSpec:
    name: str
    cls: type
    family: str

    def parameters(self) -> dict[str, inspect.Parameter]:
        """Hyperparameters a study may set: the constructor's arguments minus the ones the harness owns."""
        sig = _signature(self.cls.__init__)  # type: ignore[misc]  # the class's own constructor, on purpose
        return {k: p for k, p in sig.parameters.items() if k not in RESERVED_ARGS and p.kind is p.POSITIONAL_OR_KEYWORD}

    def policy_aliases(self) -> dict[str, type]:
        return dict(getattr(self.cls, "policy_aliases", {}))

    def policy_parameters(self, policy: str) -> dict[str, inspect.Parameter]:
        """Keys `policy_kwargs` may hold for this policy, from the policy class's constructor signature."""
        policy_cls = self.policy_aliases()[policy]
        sig = _signature(policy_cls.__init__)  # type: ignore[misc]
        return {k: p for k, p in sig.parameters.items() if k not in RESERVED_POLICY_ARGS}


def _signature(fn: Callable[..., Any]) -> inspect.Signature:
    """The signature with annotations as objects, also for modules using `from __future__ import annotations`."""
    try:
        return inspect.signature(fn, eval_str=True)
    except (NameError, TypeError, SyntaxError):
        return inspect.signature(fn)


@functools.cache
def builtin_algorithms() -> dict[str, AlgoSpec]:
    from stable_baselines3 import A2C, DQN, PPO

    from harness.course import EpsilonGreedy, QLearning, RandomAgent, ValueIterationAgent

    classes: dict[str, type] = {"dqn": DQN, "a2c": A2C, "ppo": PPO, "qlearning": QLearning,
                                "epsilon_greedy": EpsilonGreedy, "value_iteration": ValueIterationAgent,
                                "random": RandomAgent}
    return {name: AlgoSpec(name, cls, FAMILIES[name]) for name, cls in classes.items()}


def get_algo(name: str) -> AlgoSpec:
    """A built-in name, or `package.module:ClassName` for a class with the harness protocol (see harness.course)."""
    if name in FAMILIES:
        return builtin_algorithms()[name]
    if ":" in name:
        return _import_algo(name)
    raise UserError(
        f"unknown algorithm {name!r}{suggest(name, FAMILIES)}; allowed: {', '.join(FAMILIES)}, "
        "or package.module:ClassName"
    )


def family(algo: str) -> str:
    """The algorithm's family (value-based, policy-gradient, tabular, planner, random, or a class's own)."""
    if algo in FAMILIES:
        return FAMILIES[algo]
    try:
        return get_algo(algo).family
    except UserError:
        return "custom"


UNTRAINED_FAMILIES = ("planner", "random")
"""Families that take no training steps: a planner solves the model, the random agent acts at random; for them
`total_timesteps` is a placeholder and only the evaluations run."""


def trains(algo: str) -> bool:
    """Whether the algorithm learns from env steps (False for value iteration and the random agent)."""
    return family(algo) not in UNTRAINED_FAMILIES


def _import_algo(name: str) -> AlgoSpec:
    module_name, _, class_name = name.partition(":")
    if not module_name or not class_name.isidentifier():
        raise UserError(f"--algo {name!r}: expected package.module:ClassName")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise UserError(f"--algo {name!r}: cannot import {module_name} ({exc})") from None
    except SyntaxError as exc:  # the student's file: where, and what Python says
        raise UserError(f"--algo {name!r}: {exc.filename}:{exc.lineno}: SyntaxError: {exc.msg}") from None
    except Exception as exc:  # noqa: BLE001 - the module's own top-level code raised: its line, not our traceback
        import traceback

        frame = traceback.extract_tb(exc.__traceback__)[-1]
        raise UserError(f"--algo {name!r}: importing {module_name} raised {type(exc).__name__}: {exc} "
                        f"({frame.filename}:{frame.lineno})") from None
    cls = getattr(module, class_name, None)
    if not isinstance(cls, type):
        raise UserError(f"--algo {name!r}: {module_name} has no class {class_name}")
    missing = [m for m in PROTOCOL if not callable(getattr(cls, m, None))]
    if missing:
        raise UserError(f"--algo {name!r}: {class_name} lacks {', '.join(missing)} (subclass harness.course.Agent)")
    from harness.course.agent import Agent

    if issubclass(cls, Agent) and cls.greedy is Agent.greedy:  # the one method an agent must write
        raise UserError(f"--algo {name!r}: {class_name} does not define greedy(self, obs) -> action, the action it "
                        "takes when not exploring (evaluations play it; see harness/course/agent.py)")
    return AlgoSpec(name, cls, getattr(cls, "family", "custom"))


def build_model(spec: AlgoSpec, policy: str, env: Any, seed: int, hyperparams: dict[str, Any]) -> Any:
    """Instantiate the algorithm on `env` with resolved hyperparameters (objects, not names), on the CPU."""
    return spec.cls(policy, env, seed=seed, device="cpu", verbose=0, **hyperparams)
