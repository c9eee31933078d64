"""The study file's own configuration as a point of its search space: trial 0 of every study (Optuna's
`enqueue_trial`), retrained beside the tuned configurations in validation, and the configuration the verdict
measures them against (RL Zoo's users have asked for this since 2020: rl-baselines3-zoo #62).

A searched parameter's own value is the study file's `[hyperparams]` value, else the algorithm's default (SB3's
constructor or policy default, e.g. DQN's `activation_fn` = relu; `net_arch` unset is SB3's [64, 64]). The space
should contain it, so a study tunes *around* the configuration it is meant to improve. Where it cannot (a choice
list that lacks the value, a log range that cannot hold a 0 or a schedule), the command says which parameter and
why, the study runs without a baseline trial, and validation still retrains the study's own configuration beside
the tuned ones, so the verdict is there either way.
"""
from __future__ import annotations

import inspect
import json
import math
from typing import Any

from harness.common.dotted import flatten
from harness.experiment.experiment import EXPERIMENT_FIELDS, Experiment
from harness.tuning.space import Param
from harness.tuning.space import same_value as _same

_UNKNOWN = object()
IMPLICIT_DEFAULTS = {"policy_kwargs.net_arch": [64, 64]}
"""Defaults SB3 leaves as None in the signature and fills in inside the policy (MlpPolicy of DQN, A2C and PPO:
two hidden layers of 64; for A2C and PPO separate ones for the actor and the critic, which [64, 64] also means)."""


def own_value(base: Experiment, name: str) -> Any:
    """The study file's value of hyperparameter `name` (dotted), else the algorithm's default as a plain value,
    else _UNKNOWN (a default such as net_arch=None that SB3 resolves only inside the policy)."""
    flat = flatten(base.hyperparams)
    if name in flat:
        return flat[name]
    if name in EXPERIMENT_FIELDS:  # a searched experiment field (n_envs, ...)
        return getattr(base, name)
    spec = base.algo_spec()
    head, _, rest = name.partition(".")
    if head == "policy_kwargs" and rest:
        params = spec.policy_parameters(base.policy)
        key = rest
    else:
        params, key = spec.parameters(), name
    if key not in params or params[key].default is inspect.Parameter.empty:
        return _UNKNOWN
    if params[key].default is None and name in IMPLICIT_DEFAULTS and base.policy == "MlpPolicy":
        return IMPLICIT_DEFAULTS[name]
    return _plain(params[key].default)


def _plain(value: Any) -> Any:
    """An SB3 default as the plain value a study file would write (classes by their name), or _UNKNOWN."""
    from harness.experiment.hyperparams import NAME_TABLES

    if isinstance(value, bool) or value is None:
        return value if isinstance(value, bool) else _UNKNOWN
    if isinstance(value, (int, float, str)):
        return value
    if isinstance(value, type):
        for _, table in NAME_TABLES:
            for short, cls in table.items():
                if cls is value:
                    return short
    return _UNKNOWN


def contains(p: Param, value: Any) -> bool:
    """Whether `value` is a point of parameter `p`'s space."""
    if p.kind == "choice":
        return any(_same(c, value) for c in p.choices)
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    assert p.low is not None and p.high is not None
    if not p.low <= value <= p.high:
        return False
    step: float | None = p.step
    if p.kind in ("int", "log_int"):
        if not float(value).is_integer():
            return False
        step = p.step or 1
    if step:
        k = (value - p.low) / step
        return math.isclose(k, round(k), abs_tol=1e-9)
    return True


def baseline_values(base: Experiment, params: list[Param]) -> tuple[dict[str, Any], list[str]]:
    """(every searched parameter's own value, the reasons it cannot be a point of the space): a baseline trial
    exists only when the second is empty."""
    values, problems = {}, []
    for p in params:
        own = [own_value(base, n) for n in p.names]
        v = own if len(own) > 1 and _UNKNOWN not in own else own[0] if len(own) == 1 else _UNKNOWN
        if v is _UNKNOWN:
            problems.append(f"{p.name} is searched but the study file does not set it and its default is not a "
                            "plain value (set it in [hyperparams])")
        elif not contains(p, v):
            where = (f"the choices {json.dumps(list(p.choices))}" if p.kind == "choice"
                     else f"{p.kind} [{p.low:g}, {p.high:g}]{f' step {p.step:g}' if p.step else ''}")
            problems.append(f"{p.name} = {json.dumps(v)} is not in {where}")
        else:
            values[p.name] = v
    return values, problems


def explain(problems: list[str]) -> str:
    """The note a study prints (and its report keeps) when its space cannot hold its own configuration."""
    return ("no baseline trial: the search space does not contain the study file's own configuration ("
            + "; ".join(problems) + "); validation still retrains that configuration beside the tuned ones")


def optuna_params(params: list[Param], values: dict[str, Any]) -> dict[str, Any]:
    """`values` as Optuna stores them (choices by their label, `one_minus_` keys), for `study.enqueue_trial`."""
    by_name = {p.name: p for p in params}
    return {by_name[name].key: by_name[name].encode(v) for name, v in values.items()}


def is_baseline(trial: Any) -> bool:
    """Whether a (frozen) trial is the study's baseline trial."""
    return bool(trial.user_attrs.get("baseline"))
