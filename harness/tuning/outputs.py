"""Every file a study leaves, written from its StudyResult in one place: best.toml (the best validated
configuration, usable as `--params`), validation.json, race.json, ablation.json (one codec,
harness.tuning.scoring), trials.csv, the plots, report.md and cost.json; and what the command says at the end."""
from __future__ import annotations

from pathlib import Path
from typing import Any

import optuna
from rich.console import Console

from harness.common import format as fmt
from harness.common.dotted import flatten, nest
from harness.common.fileio import write_text, write_toml
from harness.experiment.experiment import EXPERIMENT_FIELDS, PARAMS_EXPERIMENT_FIELDS
from harness.tuning import ablation, plots, racing, report, scoring, validation
from harness.tuning.config import TuneConfig
from harness.tuning.report import metric_words, typed_path
from harness.tuning.result import StudyResult
from harness.tuning.validation import Validated


def write(r: StudyResult) -> None:
    """Every output file of a study but cost.json (written last, by `write_cost`, once the rest is timed)."""
    out, v = r.cfg.study_dir, r.validation
    said = v.verdict.sentence(metric_words(r.cfg)) if v.verdict is not None else ""
    if v.winner is not None:
        other = v.baseline if not v.winner.baseline else v.best_tuned
        write_best(out / "best.toml", r.cfg, v.winner, other, said)
        scoring.write(out / "validation.json", validation.encode(v))
    if r.race is not None:
        scoring.write(out / "race.json", racing.encode(r.race))
    if r.ablation is not None:
        scoring.write(out / "ablation.json", ablation.encode(r.ablation))
    write_trials_csv(r.study, out / "trials.csv")
    made = plots.write_plots(r.study, out, validated_best=v.winner.trial if v.winner is not None else None,
                             validated=v.validated)
    write_text(out / "report.md", report.render(r, made))


def write_cost(r: StudyResult) -> None:
    from harness.common.fileio import write_json

    write_json(r.cfg.study_dir / "cost.json", r.cost)


def tell(r: StudyResult, console: Console, *, before_ablation: bool = False) -> None:
    """The command's last lines: the verdict, what best.toml holds, where the report is. `before_ablation`: the
    same once validation has answered, with what is still to come (the ablation, which does not change them)."""
    v, out = r.validation, r.cfg.study_dir
    if before_ablation:
        console.print("[bold]The answer, before the ablation of the claim (which does not change it):[/]")
    if v.verdict is not None:
        console.print(f"[bold]{v.verdict.sentence(metric_words(r.cfg))}[/]")
    b = v.winner
    if b is not None:
        console.print(f"best.toml: {'the study file' + chr(39) + 's own configuration' if b.baseline else f'trial {b.trial}'}, "
                      f"validated {b.mean:.2f} [{b.ci[0]:.2f}, {b.ci[1]:.2f}] on seeds {fmt.seeds(b.seeds)} -> {out / 'best.toml'}")
    console.print(f"report: {out / 'report.md'}")
    if before_ablation:
        console.print("now the ablation of the claim; it adds its section to report.md when it ends (Ctrl-C keeps "
                      "the report as it is: the same command resumes the ablation from its finished runs)")


def write_best(path: Path, cfg: TuneConfig, best: Validated, against: Validated | None = None,
               answer: str = "") -> None:
    """best.toml: the winner of validation, the tuned configuration or the study file's own (`best.baseline`),
    with its validated score beside the other's and the verdict."""
    tuned = {k: v for k, v in best.hyperparams.items() if k not in EXPERIMENT_FIELDS}
    fields = {k: v for k, v in best.hyperparams.items() if k in PARAMS_EXPERIMENT_FIELDS}  # searched n_envs, ...
    hyperparams = cfg.base.hyperparams if best.baseline else nest({**flatten(cfg.base.hyperparams), **tuned})
    validation: dict[str, Any] = {"study": cfg.spec.name, "experiment": cfg.base.name, "winner": "baseline" if best.baseline else "tuned",
                  "objective": cfg.spec.objective.describe(), "score": best.mean, "ci95": list(best.ci),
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
    if best.baseline and against is not None and against.mean == best.mean:
        why = ("# The tuned configuration validated exactly as high as the study file's own on the same fresh seeds\n"
               "# (a tie), and a tie keeps what the study file has: these are the study file's hyperparameters.\n")
    elif best.baseline:
        why = ("# The study file's own configuration validated higher than every tuned one on the same fresh seeds,\n"
               "# so the tuned values were not adopted: these are the study file's hyperparameters.\n")
    else:
        why = "# The tuned configuration with the best validated score (beside the study file's own, in [validation]).\n"
    header = (f"# Written by `python -m harness.tune {cfg.spec.name}`.\n{why}"
              f"# Use it with: python -m harness.train {cfg.base.name} --params {typed_path(path)}\n"
              f"# which trains {cfg.base.total_timesteps:,} steps per run, evaluated as validated ([experiment] below;\n"
              "# --timesteps or --set after --params override it).\n")
    write_toml(path, data, header=header)


def write_trials_csv(study: optuna.Study, path: Path) -> None:
    df = study.trials_dataframe(attrs=("number", "value", "state", "datetime_start", "duration", "params",
                                       "user_attrs"))
    write_text(path, df.to_csv(index=False))
