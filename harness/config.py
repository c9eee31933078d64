"""The one typed experiment configuration, loaded from `studies/<name>.toml` and overridden from the command line.

A study file looks like

    description = "DQN on CartPole-v1, RL Zoo's hyperparameters"

    [experiment]
    env_id = "CartPole-v1"
    algo = "dqn"
    total_timesteps = 50_000
    eval_freq = 5_000            # env steps between evaluations (summed over the parallel envs); 0 = none
    eval_episodes = 10           # deterministic episodes per evaluation

    [hyperparams]                # SB3's own argument names, passed to the constructor as they are
    learning_rate = 2.3e-3
    policy_kwargs.net_arch = [256, 256]

Precedence, lowest first: the study file, `--params FILE`, `--timesteps`, `--set key=value`.
"""
from __future__ import annotations

import copy
import dataclasses
import hashlib
import json
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from harness import algos, hyperparams
from harness.errors import UserError, suggest
from harness.paths import STUDIES_DIR

VEC_ENV_KINDS = ("dummy", "subproc")
# Top-level tables a study file may hold besides [experiment] and [hyperparams]; read by other tools (tuning).
OTHER_TABLES = ("search", "objective", "tune")


@dataclass
class Experiment:
    """Everything a training run needs except the seed. Hyperparameters keep SB3's names and plain values."""

    name: str
    env_id: str
    algo: str
    total_timesteps: int
    hyperparams: dict[str, Any] = field(default_factory=dict)
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    policy: str = "MlpPolicy"  # SB3 policy name; "none" for algorithms without policy classes
    n_envs: int = 1
    vec_env: str = "dummy"
    eval_freq: int = 10_000
    eval_episodes: int = 10
    final_eval_episodes: int = 20
    description: str = ""

    # ---- identity -------------------------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def config_id(self) -> str:
        """Short hash of everything that changes results (not the name or description): runs with different
        hyperparameters never share a folder, and the same configuration always lands in the same one."""
        d = self.to_dict()
        d.pop("name"), d.pop("description")
        blob = json.dumps(d, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:10]

    def algo_spec(self) -> algos.AlgoSpec:
        return algos.get_algo(self.algo)

    def sb3_hyperparams(self) -> dict[str, Any]:
        """Hyperparameters as SB3 objects (activation classes, schedules), ready for the constructor."""
        return hyperparams.resolve(self.algo_spec(), self.policy, self.hyperparams)


EXPERIMENT_FIELDS = [f.name for f in dataclasses.fields(Experiment) if f.name not in ("name", "hyperparams")]
REQUIRED_FIELDS = ("env_id", "algo", "total_timesteps")


# ---- loading -------------------------------------------------------------------------------------------------
def study_names(studies_dir: Path = STUDIES_DIR) -> list[str]:
    return sorted(p.stem for p in Path(studies_dir).glob("*.toml"))


def study_path(name: str, studies_dir: Path = STUDIES_DIR) -> Path:
    """`name` is an experiment name in studies/ or a path to a .toml file."""
    if name.endswith(".toml"):
        path = Path(name)
        if not path.is_file():
            raise UserError(f"study file not found: {name}")
        return path
    path = Path(studies_dir) / f"{name}.toml"
    if not path.is_file():
        names = study_names(studies_dir)
        raise UserError(
            f"unknown experiment {name!r}{suggest(name, names)}; see `python -m harness.list` ({len(names)} known)"
        )
    return path


def read_toml(path: Path, what: str = "file") -> dict[str, Any]:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise UserError(f"{what} not found: {path}") from None
    except IsADirectoryError:
        raise UserError(f"{what} is a directory, not a TOML file: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{what} {path} is not valid TOML: {exc}") from None


def load_study(name: str, studies_dir: Path = STUDIES_DIR) -> tuple[Experiment, dict[str, Any]]:
    """Read a study file: the validated Experiment, and the file's other tables (e.g. [search]) untouched."""
    path = study_path(name, studies_dir)
    data = read_toml(path, "study file")
    unknown = set(data) - {"description", "experiment", "hyperparams", *OTHER_TABLES}
    if unknown:
        raise UserError(
            f"{path}: unknown top-level key(s) {', '.join(sorted(unknown))}; "
            f"allowed: description, [experiment], [hyperparams], {', '.join(f'[{t}]' for t in OTHER_TABLES)}"
        )
    exp_table = data.get("experiment")
    if not isinstance(exp_table, dict):
        raise UserError(f"{path}: missing the [experiment] table")
    for key in exp_table:
        if key not in EXPERIMENT_FIELDS:
            raise UserError(
                f"{path}: unknown [experiment] key {key!r}{suggest(key, EXPERIMENT_FIELDS)}; "
                f"allowed: {', '.join(EXPERIMENT_FIELDS)}"
            )
    missing = [k for k in REQUIRED_FIELDS if k not in exp_table]
    if missing:
        raise UserError(f"{path}: [experiment] needs {', '.join(missing)}")
    exp = Experiment(
        name=path.stem,
        description=str(data.get("description", "")),
        hyperparams=copy.deepcopy(data.get("hyperparams", {})),
        **{k: v for k, v in exp_table.items()},
    )
    others = {k: data[k] for k in OTHER_TABLES if k in data}
    return validate(exp), others


# ---- overrides -----------------------------------------------------------------------------------------------
_BARE_WORD = re.compile(r"^[A-Za-z_][A-Za-z0-9_.:/-]*$")


def parse_value(text: str) -> Any:
    """A --set value as a TOML literal (`3e-4`, `[64, 64]`, `true`, `"x"`, `{linear = [1e-3, 0]}`), else JSON,
    else a bare word (`tanh`, `CartPole-v1`) as a string. Anything else is an error."""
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


def _set_path(table: dict[str, Any], dotted: list[str], value: Any, where: str) -> None:
    for part in dotted[:-1]:
        nxt = table.setdefault(part, {})
        if not isinstance(nxt, dict):
            raise UserError(f"--set {where}: {part!r} holds {nxt!r}, not a table")
        table = nxt
    table[dotted[-1]] = value


def switch_algo(exp: Experiment, algo: str) -> tuple[Experiment, list[str]]:
    """The study's env and budget with another algorithm (a built-in name or package.module:ClassName), e.g. a
    student's agent. The study's hyperparameters the new algorithm does not accept are dropped (and returned);
    the experiment is renamed <study>__<algo> so its runs never mix with the study's own."""
    spec = algos.get_algo(algo)
    accepted = spec.parameters()
    exp = copy.deepcopy(exp)
    dropped = sorted(k for k in exp.hyperparams if k not in accepted)
    exp.hyperparams = {k: v for k, v in exp.hyperparams.items() if k in accepted}
    exp.algo = algo
    exp.name = f"{exp.name}__{algo.rpartition(':')[2] if ':' in algo else algo}"
    return exp, dropped


def apply_sets(exp: Experiment, sets: list[tuple[str, Any]]) -> Experiment:
    """Apply --set overrides. A key naming an [experiment] field (n_envs, env_kwargs.x, ...) sets that field;
    any other key is a hyperparameter."""
    exp = copy.deepcopy(exp)
    for key, value in sets:
        parts = key.split(".")
        if parts[0] in EXPERIMENT_FIELDS:
            if len(parts) == 1:
                setattr(exp, parts[0], value)
            elif parts[0] == "env_kwargs":
                _set_path(exp.env_kwargs, parts[1:], value, key)
            else:
                raise UserError(f"--set {key}: {parts[0]} is not a table")
        else:
            _set_path(exp.hyperparams, parts, value, key)
    return exp


PARAMS_EXPERIMENT_FIELDS = ("total_timesteps", "n_envs", "eval_freq", "eval_episodes", "final_eval_episodes")


def load_params(path: str | Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """(hyperparameters, experiment fields) from a --params file. Hyperparameters: its [hyperparams] table if it
    has one, otherwise the whole file. An [experiment] table may set the budget and evaluation schedule the
    hyperparameters were tuned with (best.toml does). Other tables (best.toml's [validation]) are metadata."""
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


def merge(base: dict[str, Any], extra: dict[str, Any]) -> dict[str, Any]:
    """Deep merge: tables merge key by key (policy_kwargs keeps the keys `extra` does not mention)."""
    out = copy.deepcopy(base)
    for k, v in extra.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict) and not _is_schedule(v):
            out[k] = merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _is_schedule(v: dict) -> bool:
    return len(v) == 1 and next(iter(v)) in ("linear", "constant")


def build_experiment(
    name: str,
    *,
    params_file: str | Path | None = None,
    timesteps: int | None = None,
    sets: list[str] = (),
    studies_dir: Path = STUDIES_DIR,
    check_env: bool = False,
    algo: str | None = None,
    notes: list[str] | None = None,
) -> Experiment:
    """The resolved, validated Experiment for a command line: study file < --params < --timesteps < --set.
    With `check_env`, the env is also built once so a bad env kwarg fails here, before anything is written.
    `algo` (or `--set algo=...`) swaps the algorithm: see `switch_algo`; what it drops is appended to `notes`."""
    exp, _ = load_study(name, studies_dir)
    parsed_sets = [parse_set(s) for s in sets]
    algo = next((v for k, v in reversed(parsed_sets) if k == "algo"), algo)
    if algo is not None and algo != exp.algo:
        exp, dropped = switch_algo(exp, str(algo))
        if dropped and notes is not None:
            notes.append(f"{exp.algo} does not take the study's {', '.join(dropped)}; dropped")
    if params_file is not None:
        params, fields = load_params(params_file)
        exp.hyperparams = merge(exp.hyperparams, params)
        for key, value in fields.items():
            setattr(exp, key, value)
    if timesteps is not None:
        exp.total_timesteps = timesteps
    exp = validate(apply_sets(exp, parsed_sets))
    if check_env:
        from harness.environments import check_env_kwargs

        check_env_kwargs(exp.env_id, exp.env_kwargs)
    return exp


# ---- validation ----------------------------------------------------------------------------------------------
def _positive_int(value: Any, what: str, minimum: int = 1) -> int:
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    if not isinstance(value, int) or isinstance(value, bool) or value < minimum:
        raise UserError(f"{what} must be an integer >= {minimum}, got {value!r}")
    return value


def validate(exp: Experiment) -> Experiment:
    """Check every field; return a copy with numbers normalised (so equal configurations get equal ids)."""
    from harness.environments import check_env_id  # local: importing gymnasium's registry is only needed here

    exp = copy.deepcopy(exp)
    for f in ("env_id", "algo", "policy", "vec_env"):
        if not isinstance(getattr(exp, f), str):
            raise UserError(f"{f} must be a string, got {getattr(exp, f)!r}")
    if not isinstance(exp.env_kwargs, dict):
        raise UserError(f"env_kwargs must be a table, got {exp.env_kwargs!r}")
    if not isinstance(exp.hyperparams, dict):
        raise UserError(f"hyperparams must be a table, got {exp.hyperparams!r}")
    check_env_id(exp.env_id)
    spec = algos.get_algo(exp.algo)
    policies = spec.policy_aliases()
    if not policies:
        exp.policy = "none"  # the course agents have no policy classes
    elif exp.policy not in policies:
        raise UserError(f"unknown policy {exp.policy!r} for {exp.algo}{suggest(exp.policy, policies)}; "
                        f"allowed: {', '.join(policies)}")
    exp.total_timesteps = _positive_int(exp.total_timesteps, "total_timesteps")
    exp.n_envs = _positive_int(exp.n_envs, "n_envs")
    exp.eval_freq = _positive_int(exp.eval_freq, "eval_freq", minimum=0)
    exp.eval_episodes = _positive_int(exp.eval_episodes, "eval_episodes")
    exp.final_eval_episodes = _positive_int(exp.final_eval_episodes, "final_eval_episodes")
    if exp.vec_env not in VEC_ENV_KINDS:
        raise UserError(f"vec_env must be one of {', '.join(VEC_ENV_KINDS)}, got {exp.vec_env!r}")
    exp.hyperparams = hyperparams.normalise(spec, exp.policy, exp.hyperparams)
    return exp


def experiment_from_dict(d: dict[str, Any]) -> Experiment:
    """Rebuild an Experiment from a run folder's experiment.toml (no validation: the run already happened)."""
    known = {f.name for f in dataclasses.fields(Experiment)}
    return Experiment(**{k: v for k, v in d.items() if k in known})
