"""Search spaces declared in a study file's [search] table, under SB3's own hyperparameter names.

    [search]
    learning_rate = {log_uniform = [1e-5, 5e-2]}
    batch_size = {choice = [32, 64, 128]}
    gamma = {uniform = [0.9, 0.9999]}                # {one_minus_log_uniform = [0.9, 0.9999]}: 1 - gamma log-uniform
    train_freq = {int = [1, 256], step = 1}          # {log_int = [lo, hi]} samples integers on a log scale
    policy_kwargs.net_arch = {choice = [[32], [64], [32, 16], [64, 32]]}
    policy_kwargs.activation_fn = {choice = ["relu", "tanh", "sigmoid"]}
    "train_freq,gradient_steps" = {choice = [[256, 128], [4, 1], [4, 4]]}   # a joint choice: set together

Each entry becomes one Optuna parameter named by its dotted path, so trial parameters, trials.csv and best.toml all
use SB3's names. `one_minus_log_uniform` draws 1 - value log-uniformly (RL Zoo's prior for a discount factor: as much
mass between 0.999 and 0.9999 as between 0.97 and 0.997); Optuna stores that parameter as `one_minus_<name>`, the
value RL Zoo's tuner stores too, and every reader decodes it back to the hyperparameter. A key naming several parameters, comma-separated, is a joint choice: each choice gives one value
per name, set together (hyperparameters that only make sense in pairs, such as DQN's train_freq and gradient_steps,
whose product is the training's cost: searched apart, 1 and 128 would be 20 times the work of either's default). The whole space is validated before any trial runs: every name must be a hyperparameter the
algorithm accepts, every choice a value it accepts, ranges non-empty. No conditional parameters: a study that
needs two structures is two study files.
"""
from __future__ import annotations

import copy
import json
import math
from dataclasses import dataclass
from typing import Any

import optuna

from harness.common.dotted import flatten
from harness.common.errors import UserError
from harness.experiment.experiment import Experiment
from harness.experiment.overrides import apply_sets
from harness.experiment.validate import validate

KINDS = ("choice", "uniform", "log_uniform", "one_minus_log_uniform", "int", "log_int")


@dataclass(frozen=True)
class Param:
    """One entry of [search]: one Optuna parameter."""

    name: str
    """Dotted SB3 path, e.g. policy_kwargs.net_arch; also the Optuna parameter's name, but for one_minus_log_uniform (`key`)."""
    kind: str
    """choice, uniform, log_uniform, one_minus_log_uniform, int or log_int."""
    low: float | None = None
    high: float | None = None
    step: float | None = None
    """Grid step of uniform or int ranges (None: continuous, or 1 for ints)."""
    choices: tuple[Any, ...] = ()
    """The values of a choice, as written (lists are offered to Optuna by their JSON text)."""

    @property
    def key(self) -> str:
        """The Optuna parameter's name: the dotted path, or `one_minus_<path>` for one_minus_log_uniform."""
        return f"one_minus_{self.name}" if self.kind == "one_minus_log_uniform" else self.name

    @property
    def names(self) -> tuple[str, ...]:
        """The hyperparameters this parameter sets: one, or several for a joint choice."""
        return tuple(self.name.split(","))

    def spread(self, value: Any) -> dict[str, Any]:
        """{hyperparameter: value} of one value of this parameter (a joint choice's value sets each name)."""
        return dict(zip(self.names, value)) if len(self.names) > 1 else {self.name: value}

    def suggest(self, trial: optuna.Trial) -> Any:
        if self.kind == "choice":
            # Optuna's categorical choices must be scalars: lists are offered by their JSON text.
            labels = [_label(c) for c in self.choices]
            picked = trial.suggest_categorical(self.name, labels)
            return self.choices[labels.index(picked)]
        assert self.low is not None and self.high is not None
        if self.kind == "one_minus_log_uniform":
            return self.decode(trial.suggest_float(self.key, 1.0 - self.high, 1.0 - self.low, log=True))
        if self.kind in ("uniform", "log_uniform"):
            return trial.suggest_float(self.name, self.low, self.high, log=self.kind == "log_uniform", step=self.step)
        assert self.low is not None and self.high is not None
        return trial.suggest_int(self.name, int(self.low), int(self.high), log=self.kind == "log_int",
                                 step=int(self.step or 1))

    def decode(self, value: Any) -> Any:
        """The hyperparameter value of a stored trial parameter (choices are stored by label)."""
        if self.kind == "choice":
            labels = [_label(c) for c in self.choices]
            return self.choices[labels.index(value)] if value in labels else value
        if self.kind == "one_minus_log_uniform":
            return round(1.0 - value, 12)  # 1 - (1 - 0.99) is 0.99 again, not 0.9899999999999999
        return value

    def encode(self, value: Any) -> Any:
        """The stored trial parameter of a hyperparameter value (`decode`'s inverse), for `enqueue_trial`."""
        if self.kind == "choice":
            return next(_label(c) for c in self.choices if same_value(c, value))
        if self.kind in ("int", "log_int"):
            return int(value)
        if self.kind == "one_minus_log_uniform":
            return 1.0 - float(value)
        return float(value)


def same_value(a: Any, b: Any) -> bool:
    return json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True) or (
        isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool)
        and not isinstance(b, bool) and float(a) == float(b))


def _label(value: Any) -> Any:
    return value if isinstance(value, (str, int, float, bool)) or value is None else json.dumps(value)


def is_distribution(value: Any) -> bool:
    """In [search], a table of tables is a dotted path (policy_kwargs.net_arch); a table of values is one
    distribution."""
    return not all(isinstance(v, dict) for v in value.values())


def _number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def parse_space(table: dict[str, Any]) -> list[Param]:
    """The [search] table as Params; raises UserError on anything malformed."""
    if not isinstance(table, dict) or not table:
        raise UserError("the study file has no [search] table (or it is empty): nothing to tune")
    params = []
    for name, spec in flatten(table, is_leaf=is_distribution).items():
        where = f"[search] {name}"
        if not isinstance(spec, dict):
            raise UserError(f"{where}: expected a table such as {{choice = [...]}} or {{log_uniform = [lo, hi]}}")
        kinds = [k for k in spec if k in KINDS]
        extra = set(spec) - set(KINDS) - {"step"}
        if len(kinds) != 1 or extra:
            raise UserError(f"{where}: give exactly one of {', '.join(KINDS)} (plus an optional step), got {spec}")
        kind, arg = kinds[0], spec[kinds[0]]
        if kind == "choice":
            if not isinstance(arg, list) or not arg:
                raise UserError(f"{where}: choice needs a non-empty list, got {arg!r}")
            labels = [_label(c) for c in arg]
            if len(set(map(str, labels))) != len(labels):
                raise UserError(f"{where}: choice lists a value twice: {arg!r}")
            names = name.split(",")
            if len(names) > 1 and not all(isinstance(c, list) and len(c) == len(names) for c in arg):
                raise UserError(f"{where}: a joint choice of {len(names)} parameters needs each choice a list of "
                                f"{len(names)} values (one per name), got {arg!r}")
            params.append(Param(name, kind, choices=tuple(arg)))
            continue
        if "," in name:
            raise UserError(f"{where}: several parameters in one key are a joint choice: give {{choice = "
                            "[[a, b], ...]}}, not a range")
        if not (isinstance(arg, list) and len(arg) == 2 and all(_number(x) for x in arg)):
            raise UserError(f"{where}: {kind} needs [low, high] numbers, got {arg!r}")
        low, high = arg
        if low > high:
            raise UserError(f"{where}: low {low} > high {high}")
        if kind.startswith("log") and low <= 0:
            raise UserError(f"{where}: {kind} needs low > 0, got {low}")
        if kind == "one_minus_log_uniform" and high >= 1:
            raise UserError(f"{where}: {kind} needs high < 1 (1 - high is drawn on a log scale), got {high}")
        if kind in ("int", "log_int") and not (float(low).is_integer() and float(high).is_integer()):
            raise UserError(f"{where}: int bounds must be integers, got {arg!r}")
        step = spec.get("step")
        if step is not None and (not _number(step) or step <= 0):
            raise UserError(f"{where}: step must be a positive number, got {step!r}")
        if step is not None and "log" in kind:
            raise UserError(f"{where}: step cannot be combined with {kind}")
        params.append(Param(name, kind, float(low), float(high), step))
    return params


def apply_params(exp: Experiment, values: dict[str, Any]) -> Experiment:
    """The experiment with dotted hyperparameter values set, validated (so a bad sampled value is an error)."""
    return validate(apply_sets(exp, sorted(values.items())))


def check_space(exp: Experiment, params: list[Param]) -> None:
    """Every name and every value the space can produce must be accepted by the algorithm."""
    for p in params:
        probes: list[Any] = list(p.choices) if p.kind == "choice" else [p.low, p.high]
        if p.kind in ("int", "log_int"):
            probes = [int(x) for x in probes]
        for value in probes:
            try:
                apply_params(copy.deepcopy(exp), p.spread(value))
            except UserError as exc:
                raise UserError(f"[search] {p.name}: {exc}") from None


def sample(trial: optuna.Trial, params: list[Param]) -> dict[str, Any]:
    """One configuration: {hyperparameter: value}, a joint choice spread over its names."""
    return {k: v for p in params for k, v in p.spread(p.suggest(trial)).items()}


def decode(params: list[Param], stored: dict[str, Any]) -> dict[str, Any]:
    """A stored trial's parameters as {hyperparameter: value} (choices by value, joint choices spread)."""
    by_name = {p.key: p for p in params}
    out: dict[str, Any] = {}
    for k, v in stored.items():
        out.update(by_name[k].spread(by_name[k].decode(v)) if k in by_name else {k: v})
    return out
