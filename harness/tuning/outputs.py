"""The files a study leaves: best.toml (the best validated configuration, usable as `--params`) and trials.csv."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import optuna

from harness.common.dotted import flatten, nest
from harness.common.fileio import write_text, write_toml
from harness.experiment.experiment import EXPERIMENT_FIELDS, PARAMS_EXPERIMENT_FIELDS
from harness.tuning.study import TuneConfig
from harness.tuning.validation import Validated


def write_best(path: Path, cfg: TuneConfig, best: Validated, against: Validated | None = None,
               answer: str = "") -> None:
    """best.toml: the winner of validation, the tuned configuration or the study file's own (`best.baseline`),
    with its validated score beside the other's and the verdict."""
    tuned = {k: v for k, v in best.hyperparams.items() if k not in EXPERIMENT_FIELDS}
    fields = {k: v for k, v in best.hyperparams.items() if k in PARAMS_EXPERIMENT_FIELDS}  # searched n_envs, ...
    hyperparams = cfg.base.hyperparams if best.baseline else nest({**flatten(cfg.base.hyperparams), **tuned})
    validation: dict[str, Any] = {"study": cfg.study_name, "winner": "baseline" if best.baseline else "tuned",
                  "objective": cfg.objective.describe(), "score": best.mean, "ci95": list(best.ci),
                  "seeds": best.seeds, "per_seed": best.values, "config_id": best.config_id, "runs": best.run_dirs}
    if best.trial is not None:
        validation["trial"] = best.trial
    if best.tuning_value is not None:
        validation["tuning_value"] = best.tuning_value
    if against is not None:
        validation["other"] = {"what": "baseline" if against.baseline else f"tuned (trial {against.trial})",
                               "score": against.mean, "ci95": list(against.ci), "per_seed": against.values}
    if answer:
        validation["verdict"] = answer
    data = {
        # what `harness.train --params best.toml` runs: the budget and evaluation schedule this was validated at
        "experiment": {"total_timesteps": cfg.base.total_timesteps, "eval_freq": cfg.base.eval_freq,
                       "eval_episodes": cfg.base.eval_episodes, "eval_envs": cfg.base.eval_envs,
                       "final_eval_episodes": cfg.base.final_eval_episodes, **({} if best.baseline else fields)},
        "hyperparams": hyperparams,
        "validation": validation,
    }
    if best.baseline:
        why = ("# The study file's own configuration validated higher than every tuned one on the same fresh seeds,\n"
               "# so the tuned values were not adopted: these are the study file's hyperparameters.\n")
    else:
        why = "# The tuned configuration with the best validated score (beside the study file's own, in [validation]).\n"
    header = (f"# Written by `python -m harness.tune {cfg.study_name}`.\n{why}"
              f"# Use it with: python -m harness.train {cfg.base.name} --params {_shown(path)}\n"
              f"# which trains {cfg.base.total_timesteps:,} steps per run, evaluated as validated ([experiment] below;\n"
              "# --timesteps or --set after --params override it).\n")
    write_toml(path, data, header=header)


def _shown(path: Path) -> str:
    """The path as a user would type it: relative to the working directory when it is below it."""
    try:
        return Path(path).resolve().relative_to(Path.cwd()).as_posix()
    except ValueError:
        return Path(path).as_posix()


def write_trials_csv(study: optuna.Study, path: Path) -> None:
    df = study.trials_dataframe(attrs=("number", "value", "state", "datetime_start", "duration", "params",
                                       "user_attrs"))
    write_text(path, df.to_csv(index=False))
