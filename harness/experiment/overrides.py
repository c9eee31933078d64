"""Overrides from the command line and from files, and the precedence that combines them.

Lowest precedence first: the study file, `--params FILE`, `--timesteps N`, `--set KEY=VALUE` (a key set twice: the last).

    --set learning_rate=3e-4                  a hyperparameter (TOML or JSON literal, or a bare word as a string)
    --set policy_kwargs.net_arch=[64,64]      a nested one (dotted key)
    --set n_envs=4  --set env_kwargs.noise=0  an [experiment] field, or an env kwarg
    --params results/studies/NAME/best.toml   hyperparameters (and the budget they were tuned with) from a file
    --algo my_agent:MyAgent                   the study's env and budget with another algorithm
"""
from __future__ import annotations

import copy
import json
import re
import tomllib
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from harness.common.dotted import is_schedule, set_path
from harness.common.errors import UserError
from harness.common.paths import STUDIES_DIR
from harness.experiment.experiment import EXPERIMENT_FIELDS, PARAMS_EXPERIMENT_FIELDS, Experiment
from harness.experiment.files import load_experiment_file, read_toml
from harness.experiment.validate import validate

_BARE_WORD = re.compile(r"^[A-Za-z0-9_.~/][A-Za-z0-9_.:/~+-]*$")  # a word or a path: tanh, 8x8, ./my.toml


def parse_value(text: str) -> Any:
    """A --set value as a TOML literal (`3e-4`, `[64, 64]`, `true`, `"x"`, `{linear = [1e-3, 0]}`), else JSON,
    else a plain word or path (`tanh`, `CartPole-v1`, `8x8`, `maps/my_map.txt`) as a string. Anything else (spaces,
    quotes, brackets that do not parse) is an error."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        pass
    try:
        return json.loads(text)
    except ValueError:
        pass
    if _BARE_WORD.match(text):
        return text
    raise UserError(f"cannot parse value {text!r}: use a TOML or JSON literal, e.g. 3e-4, [64, 64], true, \"text\"")


def parse_set(item: str) -> tuple[str, Any]:
    """'key=value' -> (key, parsed value). Keys are dotted paths: policy_kwargs.net_arch, env_kwargs.noise."""
    key, sep, value = item.partition("=")
    key = key.strip()
    if not sep or not key or not value.strip():
        raise UserError(f"malformed --set {item!r}: expected key=value, e.g. --set learning_rate=3e-4")
    if not all(re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", part) for part in key.split(".")):
        raise UserError(f"malformed --set key {key!r}: use names joined by dots, e.g. policy_kwargs.net_arch")
    return key, parse_value(value.strip())


def parse_sets(items: Sequence[str]) -> list[tuple[str, Any]]:
    """Every --set of a command line parsed, in order: a key given twice takes its last value, as a script that
    puts its own overrides after a base list expects; `repeated_sets` says which (the commands print it)."""
    return [parse_set(item) for item in items]


def repeated_sets(items: Sequence[str]) -> list[str]:
    """A note per --set key given more than once (`--set gamma=0.99 --set gamma=0.9`: a typo, or a base list and
    an override), saying which value is used: the last."""
    values: dict[str, list[Any]] = {}
    for key, value in parse_sets(items):
        values.setdefault(key, []).append(value)
    return [f"note: --set {key} given {len(vs)} times ({', then '.join(map(repr, vs))}): the last, {vs[-1]!r}, is used"
            for key, vs in values.items() if len(vs) > 1]


def apply_sets(exp: Experiment, sets: list[tuple[str, Any]]) -> Experiment:
    """Apply --set overrides. A key naming an [experiment] field (n_envs, env_kwargs.x, ...) sets that field;
    any other key is a (possibly dotted) hyperparameter."""
    exp = copy.deepcopy(exp)
    for key, value in sets:
        field, _, rest = key.partition(".")
        if field in EXPERIMENT_FIELDS:
            if not rest:
                setattr(exp, field, value)
            elif field == "env_kwargs":
                set_path(exp.env_kwargs, rest, value, f"--set {key}")
            else:
                raise UserError(f"--set {key}: {field} is not a table")
        else:
            set_path(exp.hyperparams, key, value, f"--set {key}")
    return exp


def switch_algo(exp: Experiment, algo: str) -> tuple[Experiment, list[str]]:
    """The study's env and budget with another algorithm (a built-in name or package.module:ClassName), e.g. a
    student's agent. The study's hyperparameters the new algorithm does not accept are dropped (and returned);
    the experiment is renamed <study>__<algo> so its runs never mix with the study's own."""
    from harness.experiment.algorithms import get_algo

    accepted = get_algo(algo).parameters()
    exp = copy.deepcopy(exp)
    dropped = sorted(k for k in exp.hyperparams if k not in accepted)
    exp.hyperparams = {k: v for k, v in exp.hyperparams.items() if k in accepted}
    exp.algo = algo
    exp.name = f"{exp.name}__{algo.rpartition(':')[2] if ':' in algo else algo}"
    return exp, dropped


def load_params(path: str | Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """(hyperparameters, experiment fields) from a --params file. Hyperparameters: its [hyperparams] table if it
    has one, otherwise the whole file. An [experiment] table may set the budget and evaluation schedule the
    hyperparameters were tuned with (best.toml does). Other tables (best.toml's [validation]) are metadata."""
    if not Path(path).is_file() and Path(path).name == "best.toml" and Path(path).parent.parent.name == "studies":
        study = Path(path).parent.name
        published = Path(__file__).resolve().parents[2] / "results" / "published" / "studies" / study / "best.toml"
        raise UserError(f"--params file not found: {path}; `python -m harness.tune {study}` makes it"
                        + (f" (the published one is {published.relative_to(Path.cwd()) if published.is_relative_to(Path.cwd()) else published})"
                           if published.is_file() else ""))
    data = read_toml(Path(path), "--params file")
    if "hyperparams" not in data:
        return data, {}
    params, fields = data["hyperparams"], data.get("experiment", {})
    if not isinstance(params, dict) or not isinstance(fields, dict):
        raise UserError(f"--params file {path}: [hyperparams] and [experiment] must be tables")
    bad = [k for k in fields if k not in PARAMS_EXPERIMENT_FIELDS]
    if bad:
        raise UserError(f"--params file {path}: [experiment] may only set {', '.join(PARAMS_EXPERIMENT_FIELDS)}, "
                        f"not {', '.join(bad)}")
    return params, fields


def tuned_experiment(path: str | Path) -> str | None:
    """The experiment a best.toml was tuned for (its [validation] experiment), or None for any other params file."""
    if not Path(path).is_file():
        return None
    validation = read_toml(Path(path), "--params file").get("validation")
    if not isinstance(validation, dict):
        return None
    if "experiment" in validation:
        return str(validation["experiment"])
    from harness.experiment.files import experiment_names  # a best.toml written before it named its experiment

    study = validation.get("study")
    return str(study) if study in experiment_names() else None


def merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    """Deep merge: tables merge key by key (policy_kwargs keeps the keys `extra` does not mention)."""
    out = copy.deepcopy(base)
    for k, v in extra.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict) and not is_schedule(v):
            out[k] = merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def build_experiment(
    name: str,
    *,
    params_file: str | Path | None = None,
    timesteps: int | None = None,
    sets: list[str] | tuple[str, ...] = (),
    studies_dir: Path = STUDIES_DIR,
    check_env: bool = False,
    algo: str | None = None,
    notes: list[str] | None = None,
) -> Experiment:
    """The resolved, validated Experiment for a command line: study file < --params < --timesteps < --set.
    With `check_env`, the env is also built once so a bad env kwarg fails here, before anything is written.
    `algo` (or `--set algo=...`) swaps the algorithm: see `switch_algo`; what it drops is appended to `notes`."""
    exp, _ = load_experiment_file(name, studies_dir)
    return resolve_experiment(exp, params_file=params_file, timesteps=timesteps, sets=parse_sets(sets),
                              check_env=check_env, algo=algo, notes=notes)


def resolve_experiment(
    exp: Experiment,
    *,
    params_file: str | Path | None = None,
    timesteps: int | None = None,
    sets: list[tuple[str, Any]] | tuple[tuple[str, Any], ...] = (),
    check_env: bool = False,
    algo: str | None = None,
    notes: list[str] | None = None,
) -> Experiment:
    """A study file's Experiment (as load_experiment_file read it) with the overrides on top, validated: --params
    < --timesteps < `sets` (parsed (key, value) pairs, as --set gives them)."""
    algo = next((v for k, v in reversed(sets) if k == "algo"), algo)
    if algo is not None and algo != exp.algo:
        exp, dropped = switch_algo(exp, str(algo))
        if dropped and notes is not None:
            notes.append(f"{exp.algo} does not take the study's {', '.join(dropped)}; dropped")
    else:
        exp = copy.deepcopy(exp)
    if params_file is not None:
        tuned_for = tuned_experiment(params_file)
        if tuned_for is not None and tuned_for != exp.name:
            raise UserError(f"--params {params_file} was tuned for {tuned_for}, not {exp.name}: its values and budget "
                            f"are {tuned_for}'s (python -m harness.train {tuned_for} --params {params_file})")
        params, fields = load_params(params_file)
        exp.hyperparams = merge(exp.hyperparams, params)
        for key, value in fields.items():
            setattr(exp, key, value)
    if timesteps is not None:  # a step budget, in place of an episode budget the file may give
        exp.total_timesteps, exp.total_episodes = timesteps, 0
    exp = validate(apply_sets(exp, list(sets)))
    if check_env:
        from harness.experiment.envs import check_env_kwargs

        check_env_kwargs(exp.env_id, exp.env_kwargs)
        check_model(exp)
    return exp


def check_model(exp: Experiment) -> None:
    """Build the algorithm once on one copy of the env, so that a value it refuses (a gamma above 1, a negative
    learning rate) or an env it cannot work on (value iteration without an exact model, a tabular learner on a
    continuous space) is refused before any run folder is written, in one line."""
    from harness.experiment.algorithms import build_model
    from harness.experiment.envs import make_envs, resolve_env_kwargs
    from harness.experiment.hyperparams import sb3_hyperparams

    hyperparams = sb3_hyperparams(exp)  # names and types: UserErrors of their own
    env = make_envs(exp.env_id, resolve_env_kwargs(exp.env_kwargs, 0), exp.n_envs, 0)  # as many as a run has (PPO's
    try:                                                                            # buffer is n_steps x n_envs)
        with warnings.catch_warnings():  # what SB3 warns of, the run itself says in its turn: not twice
            warnings.simplefilter("ignore")
            build_model(exp.algo_spec(), exp.policy, env, None, hyperparams)  # type: ignore[arg-type]  # no seed: no RNG touched
    except (ValueError, TypeError, AssertionError, AttributeError, NotImplementedError) as exc:
        text = " ".join(str(exc).split()) or type(exc).__name__
        raise UserError(f"{exp.name}: {exp.algo} refuses this configuration on {exp.env_id}: "
                        f"{text}") from None
    finally:
        env.close()
