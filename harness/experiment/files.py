"""Experiment files: `studies/<name>.toml`, one experiment each (the folder is called studies/ because a file also
carries the experiment's tuning study: its [search], [objective] and [tune] tables).

    description = "DQN on CartPole-v1 with RL Zoo's hyperparameters"

    [experiment]                 # the fields of harness.experiment.Experiment
    env_id = "CartPole-v1"
    algo = "dqn"
    total_timesteps = 50_000

    [hyperparams]                # SB3's own argument names, passed to the constructor as they are
    learning_rate = 2.3e-3
    policy_kwargs.net_arch = [256, 256]
"""
from __future__ import annotations

import copy
import functools
import tomllib
from pathlib import Path
from typing import Any

from harness.common.errors import UserError, suggest
from harness.common.paths import STUDIES_DIR
from harness.experiment.experiment import BUDGET_FIELDS, EXPERIMENT_FIELDS, REQUIRED_FIELDS, Experiment

OTHER_TABLES = ("search", "objective", "tune", "ablation")
"""Top-level tables a file may hold besides [experiment] and [hyperparams], read by the tuning room."""


def experiment_names(studies_dir: Path = STUDIES_DIR) -> list[str]:
    return sorted(p.stem for p in Path(studies_dir).glob("*.toml"))


def check_known(specs: list[str], results: Path, studies_dir: Path = STUDIES_DIR) -> None:
    """Every NAME (of NAME or NAME@CONFIG) is a study file or has run folders (`results/runs/NAME/`): a misspelt
    name is said before any name's missing runs are, and before a report imports pandas and the training stack."""
    runs = Path(results) / "runs"
    known = set(experiment_names(studies_dir)) | ({p.name for p in runs.iterdir() if p.is_dir()} if runs.is_dir()
                                                  else set())
    for spec in specs:
        name = spec.partition("@")[0]
        if name not in known:
            raise UserError(f"no experiment {name!r}{suggest(name, sorted(known))}: neither a study file in "
                            f"studies/ nor runs under {results}/runs (python -m harness.list shows them)")


def experiment_path(name: str, studies_dir: Path = STUDIES_DIR) -> Path:
    """`name` is an experiment name in studies/ or a path to a .toml file."""
    if name.endswith(".toml"):
        path = Path(name)
        if not path.is_file():
            raise UserError(f"experiment file not found: {name}")
        return path
    path = Path(studies_dir) / f"{name}.toml"
    if not path.is_file():
        names = experiment_names(studies_dir)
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


def load_experiment_file(name: str, studies_dir: Path = STUDIES_DIR) -> tuple[Experiment, dict[str, Any]]:
    """Read an experiment file: the validated Experiment, and the file's other tables (e.g. [search]) untouched."""
    from harness.experiment.validate import validate

    path = experiment_path(name, studies_dir)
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
    budgets = [k for k in BUDGET_FIELDS if k in exp_table]
    if len(budgets) != 1:
        raise UserError(f"{path}: [experiment] needs exactly one budget, total_timesteps (env steps) or "
                        f"total_episodes (episodes), got {' and '.join(budgets) if budgets else 'neither'}")
    if "total_episodes" in exp_table:
        exp_table = {**exp_table, "total_timesteps": 0}  # the cap is derived from the env's time limit (validate)
    exp = Experiment(
        name=path.stem,
        description=str(data.get("description", "")),
        hyperparams=copy.deepcopy(data.get("hyperparams", {})),
        **{k: v for k, v in exp_table.items()},
    )
    others = {k: data[k] for k in OTHER_TABLES if k in data}
    return validate(exp), others


@functools.cache
def own_config_id(name: str, studies_dir: Path = STUDIES_DIR) -> str | None:
    """The config-id of experiment `name` exactly as its study file says (no overrides): the *shipped*
    configuration, which reports use for their headline rows and `compare NAME` picks. None when no study file of
    that name exists (an experiment run from a file elsewhere, or renamed by --algo)."""
    try:
        return load_experiment_file(name, studies_dir)[0].config_id()
    except UserError:
        return None
