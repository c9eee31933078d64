"""The files a study leaves: best.toml (the best validated configuration, usable as `--params`) and trials.csv."""
from __future__ import annotations

from pathlib import Path

import optuna

from harness.common.dotted import flatten, nest
from harness.common.fileio import write_text, write_toml
from harness.tuning.study import TuneConfig
from harness.tuning.validation import Validated


def write_best(path: Path, cfg: TuneConfig, best: Validated) -> None:
    data = {
        "experiment": {"total_timesteps": cfg.base.total_timesteps, "eval_freq": cfg.base.eval_freq,
                       "eval_episodes": cfg.base.eval_episodes},
        "hyperparams": nest({**flatten(cfg.base.hyperparams), **best.hyperparams}),
        "validation": {"study": cfg.study_name, "trial": best.trial, "objective": cfg.objective.describe(),
                       "score": best.mean, "ci95": list(best.ci), "seeds": best.seeds, "per_seed": best.values,
                       "tuning_value": best.tuning_value, "config_id": best.config_id, "runs": best.run_dirs},
    }
    header = (f"# Tuned by `python -m harness.tune {cfg.study_name}`: the configuration with the best validated score.\n"
              f"# Use it with: python -m harness.train {cfg.base.name} --params {_shown(path)}\n")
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
