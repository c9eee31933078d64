"""Hyperparameter values: from the plain TOML values of a study file to the objects SB3 expects, checked by type.

Nothing is `eval`'d. Names become objects only through the small tables below:
  activation functions  "relu", "tanh", ...          (for any `type[torch.nn.Module]` argument)
  optimizers            "adam", "rmsprop", ...       (for any `type[torch.optim.Optimizer]` argument)
  schedules             {linear = [start, end]}      (SB3's LinearSchedule: `start` at the beginning of training,
                        {linear = [start, end, f]}    `end` after fraction `f` of it, default 1.0)
                        {linear_to_zero = x}          (x * progress_remaining: RL Zoo's lin_x, as rl_zoo3 computes it)
                        {constant = value}
Every value is then checked against the annotation of the SB3 constructor argument it is for, so
`batch_size = "64"` fails before training starts, not halfway through it.
"""
from __future__ import annotations

import collections.abc
import inspect
import types
import typing
from typing import TYPE_CHECKING, Any

import torch
from stable_baselines3.common.utils import ConstantSchedule, LinearSchedule

from harness.common.dotted import SCHEDULE_KINDS
from harness.common.errors import UserError
from harness.experiment.experiment import Experiment
from harness.experiment.names import unknown_hyperparameter, unknown_policy_key
from harness.experiment.ranges import check_range
from harness.experiment.ranges import is_number as _is_number

if TYPE_CHECKING:
    from harness.experiment.algorithms import AlgoSpec

ACTIVATIONS: dict[str, type[torch.nn.Module]] = {
    "relu": torch.nn.ReLU,
    "tanh": torch.nn.Tanh,
    "sigmoid": torch.nn.Sigmoid,
    "elu": torch.nn.ELU,
    "leaky_relu": torch.nn.LeakyReLU,
    "gelu": torch.nn.GELU,
    "silu": torch.nn.SiLU,
    "selu": torch.nn.SELU,
}
OPTIMIZERS: dict[str, type[torch.optim.Optimizer]] = {
    "adam": torch.optim.Adam,
    "adamw": torch.optim.AdamW,
    "rmsprop": torch.optim.RMSprop,
    "sgd": torch.optim.SGD,
}
NAME_TABLES: list[tuple[type, dict[str, type]]] = [(torch.nn.Module, ACTIVATIONS), (torch.optim.Optimizer, OPTIMIZERS)]


def _args(annotation: Any) -> tuple[Any, ...]:
    return typing.get_args(annotation)


def _is_union(annotation: Any) -> bool:
    return typing.get_origin(annotation) in (typing.Union, types.UnionType)


def _accepts_schedule(annotation: Any) -> bool:
    if _is_union(annotation):
        return any(_accepts_schedule(a) for a in _args(annotation))
    return typing.get_origin(annotation) is collections.abc.Callable


def _type_target(annotation: Any) -> type | None:
    """For `type[X]` (possibly inside a Union) return X."""
    if _is_union(annotation):
        for a in _args(annotation):
            if (t := _type_target(a)) is not None:
                return t
        return None
    if typing.get_origin(annotation) is type and _args(annotation):
        target = _args(annotation)[0]
        return target if isinstance(target, type) else None
    return None


class LinearToZero:
    """`x * progress_remaining`, from x at the start of training to 0 at its end: RL Zoo's `lin_x`, computed as
    rl_zoo3 computes it. SB3's LinearSchedule(x, 0, 1) computes `x + (1 - progress_remaining) * (0 - x)`, which
    rounds differently in the last bits: enough to change a run's trajectory, so a study file that says it has
    RL Zoo's hyperparameters uses this one and trains exactly what RL Zoo trains."""

    def __init__(self, initial_value: float) -> None:
        self.initial_value = float(initial_value)

    def __call__(self, progress_remaining: float) -> float:
        return progress_remaining * self.initial_value

    def __repr__(self) -> str:
        return f"LinearToZero(initial_value={self.initial_value})"


def _schedule(value: dict[str, Any], where: str) -> ConstantSchedule | LinearSchedule | LinearToZero:
    if len(value) != 1 or next(iter(value)) not in SCHEDULE_KINDS:
        raise UserError(f"{where}: a schedule is {{linear = [start, end]}}, {{linear_to_zero = x}} or "
                        f"{{constant = value}}, got {value!r}")
    kind, arg = next(iter(value.items()))
    if kind in ("constant", "linear_to_zero"):
        if not _is_number(arg):
            raise UserError(f"{where}: {{{kind} = value}} needs a number, got {arg!r}")
        return ConstantSchedule(float(arg)) if kind == "constant" else LinearToZero(float(arg))
    if not (isinstance(arg, list) and len(arg) in (2, 3) and all(_is_number(x) for x in arg)):
        raise UserError(f"{where}: {{linear = [start, end]}} (or [start, end, end_fraction]) needs numbers, got {arg!r}")
    start, end, *rest = (float(x) for x in arg)
    end_fraction = rest[0] if rest else 1.0
    if not 0 < end_fraction <= 1:
        raise UserError(f"{where}: the linear schedule's end_fraction must be in (0, 1], got {end_fraction}")
    return LinearSchedule(start, end, end_fraction)


def _describe(annotation: Any) -> str:
    if annotation is type(None):
        return "none"
    if isinstance(annotation, type) and not typing.get_args(annotation):
        return annotation.__name__
    return str(annotation).replace("typing.", "").replace("collections.abc.", "")


def coerce(value: Any, annotation: Any, where: str) -> Any:
    """Turn a plain TOML value into what `annotation` wants, or raise UserError saying what was expected."""
    if annotation is inspect.Parameter.empty or annotation is Any:
        return value
    if _is_union(annotation):
        return _coerce_union(value, annotation, where)
    if annotation is type(None):
        if value is None:
            return None
        raise UserError(f"{where}: expected none, got {value!r}")
    generic = _BY_ORIGIN.get(typing.get_origin(annotation))
    if generic is not None:
        return generic(value, annotation, where)
    plain = _PLAIN.get(annotation) if isinstance(annotation, type) else None
    if plain is not None:
        kind, accepts, convert = plain
        if accepts(value):
            return convert(value)
        raise UserError(f"{where}: expected {kind}, got {value!r}")
    if annotation is torch.device:
        raise UserError(f"{where}: the device is chosen by the harness (CPU)")
    if isinstance(annotation, type):
        if isinstance(value, annotation):
            return value
        raise UserError(f"{where}: expected {_describe(annotation)}, got {value!r}")
    return value


def _coerce_union(value: Any, annotation: Any, where: str) -> Any:
    if isinstance(value, dict) and _accepts_schedule(annotation):
        return _schedule(value, where)  # a table for a schedulable argument can only mean a schedule
    for alt in _args(annotation):  # the first alternative that accepts the value wins
        try:
            return coerce(value, alt, where)
        except UserError:
            pass
    if _accepts_schedule(annotation):  # say how a schedule is written (RL Zoo writes "lin_0.001")
        hint = (f"; RL Zoo's {value!r} is {{linear_to_zero = {value[4:]}}} here"
                if isinstance(value, str) and value.startswith("lin_") else "")
        raise UserError(f"{where}: expected a number or a schedule ({{linear = [start, end]}} or "
                        f"{{linear_to_zero = start}}), got {type(value).__name__} {value!r}{hint}")
    raise UserError(f"{where}: expected {_describe(annotation)}, got {type(value).__name__} {value!r}")


def _coerce_callable(value: Any, annotation: Any, where: str) -> Any:
    if isinstance(value, dict):
        return _schedule(value, where)
    raise UserError(f"{where}: expected a number or a schedule, got {value!r}")


def _coerce_class(value: Any, annotation: Any, where: str) -> Any:
    """A class by its name in NAME_TABLES (`activation_fn = "tanh"`): the only classes a file may name."""
    target = _type_target(annotation)
    for base, table in NAME_TABLES:
        if target is base:
            if isinstance(value, str) and value.lower() in table:
                return table[value.lower()]
            raise UserError(f"{where}: unknown name {value!r}; allowed: {', '.join(table)}")
    raise UserError(f"{where}: classes cannot be set from a file (expected {_describe(annotation)})")


def _coerce_list(value: Any, annotation: Any, where: str) -> Any:
    if not isinstance(value, list):
        raise UserError(f"{where}: expected a list ({_describe(annotation)}), got {value!r}")
    (item,) = _args(annotation) or (Any,)
    return [coerce(v, item, f"{where}[{i}]") for i, v in enumerate(value)]


def _coerce_tuple(value: Any, annotation: Any, where: str) -> Any:
    items = _args(annotation)
    if not isinstance(value, (list, tuple)) or len(value) != len(items):
        raise UserError(f"{where}: expected {len(items)} values ({_describe(annotation)}), got {value!r}")
    return tuple(coerce(v, t, f"{where}[{i}]") for i, (v, t) in enumerate(zip(value, items)))


def _coerce_dict(value: Any, annotation: Any, where: str) -> Any:
    if not isinstance(value, dict):
        raise UserError(f"{where}: expected a table ({_describe(annotation)}), got {value!r}")
    _, vtype = _args(annotation) or (str, Any)
    return {k: coerce(v, vtype, f"{where}.{k}") for k, v in value.items()}


_BY_ORIGIN: dict[Any, collections.abc.Callable[[Any, Any, str], Any]] = {
    collections.abc.Callable: _coerce_callable, type: _coerce_class, list: _coerce_list,
    collections.abc.Sequence: _coerce_list, tuple: _coerce_tuple, dict: _coerce_dict}
"""How a generic annotation (`list[int]`, `dict[str, Any]`, `type[nn.Module]`, ...) takes a value, by its origin."""

_PLAIN: dict[type, tuple[str, collections.abc.Callable[[Any], bool], collections.abc.Callable[[Any], Any]]] = {
    bool: ("true or false", lambda v: isinstance(v, bool), lambda v: v),
    int: ("an integer", lambda v: (isinstance(v, int) and not isinstance(v, bool))
          or (isinstance(v, float) and v.is_integer()), int),
    float: ("a number", lambda v: _is_number(v), float),
    str: ("a string", lambda v: isinstance(v, str), lambda v: v),
}
"""A plain annotation: what it is called in a message, what it accepts, and how an accepted value is converted
(TOML's 1e5 for an int is 100000)."""


def sb3_hyperparams(exp: Experiment) -> dict[str, Any]:
    """An experiment's hyperparameters as SB3 objects (activation classes, schedules), ready for the constructor."""
    return resolve(exp.algo_spec(), exp.policy, exp.hyperparams)


def resolve(spec: AlgoSpec, policy: str, hyperparams: dict[str, Any]) -> dict[str, Any]:
    """Check every hyperparameter name and value for `spec`'s algorithm; return SB3-ready keyword arguments."""
    params = spec.parameters()
    out: dict[str, Any] = {}
    for name, value in hyperparams.items():
        if name not in params:
            raise unknown_hyperparameter(name, spec.name, params, _policy_keys(spec, policy), policy)
        if name == "policy_kwargs":
            out[name] = resolve_policy_kwargs(spec, policy, value)
        else:
            out[name] = coerce(value, params[name].annotation, name)
            check_range(name, out[name], name)
    return out


def _policy_keys(spec: AlgoSpec, policy: str) -> set[str]:
    """The keys `policy_kwargs` may hold for `policy` (none for an algorithm without SB3's policies): `--set
    net_arch=[64]` is a student's first guess at `policy_kwargs.net_arch`."""
    try:
        return set(spec.policy_parameters(policy))
    except (KeyError, AttributeError, TypeError, ValueError):
        return set()


def resolve_policy_kwargs(spec: AlgoSpec, policy: str, value: Any) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise UserError(f"policy_kwargs: expected a table, got {value!r}")
    params = spec.policy_parameters(policy)
    out = {}
    for key, v in value.items():
        if key not in params:
            raise unknown_policy_key(key, spec.name, policy, params)
        out[key] = coerce(v, params[key].annotation, f"policy_kwargs.{key}")
        check_range(key, out[key], f"policy_kwargs.{key}")
    return out


def normalise(spec: AlgoSpec, policy: str, hyperparams: dict[str, Any]) -> dict[str, Any]:
    """The plain-value form of `hyperparams` with numbers in their annotated type (1e5 -> 100000 for an int),
    so that equal configurations hash equally. Names and schedule tables stay as written."""
    resolved = resolve(spec, policy, hyperparams)

    def plain(original: Any, converted: Any) -> Any:
        if isinstance(original, dict) and isinstance(converted, dict):
            return {k: plain(original[k], converted[k]) for k in original}
        if isinstance(original, list) and isinstance(converted, (list, tuple)) and len(original) == len(converted):
            return [plain(o, c) for o, c in zip(original, converted)]
        if isinstance(converted, (int, float, bool, str)) and not isinstance(original, str):
            return converted
        return original

    return {k: plain(v, resolved[k]) for k, v in hyperparams.items()}
