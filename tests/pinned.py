"""What a study and a run leave, reduced to their numbers: the guard that a refactor changes no number.

    python -m tests.pinned study DIR       # a finished study folder's numbers, as JSON
    python -m tests.pinned run DIR         # a run folder's numbers (final evaluation and the curve)
    python -m tests.pinned write           # re-make tests/data/tiny_study.json from the tiny study (two workers)

A study's numbers: every trial (state, parameters, value, per-seed values, seeds), the race (seeds, each entrant's
values), validation (each configuration's per-seed values and finals), the ablation's cells, best.toml's
validated score, and report.md with its clock lines removed. What the study decides (in order, `window`, it is the
same with one worker or two) and nothing that is a time.
"""
from __future__ import annotations

import json
import re
import sys
import tomllib
from pathlib import Path
from typing import Any

DATA = Path(__file__).resolve().parent / "data"
CLOCK = re.compile(r"(\d+(\.\d+)? min|\d+(\.\d+)? s\b)")
WAITS = re.compile(r"no trial waited half a second for its turn|\d+ trials? waited for (its|their) turn, <time> in all")
"""How long trials waited for their turn (harness.tuning.report.schedule_words): a time, like the clock lines."""


def trials(study_dir: Path, name: str) -> list[dict[str, Any]]:
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    storage = JournalStorage(JournalFileBackend(str(study_dir / "journal.log")))
    study = optuna.load_study(study_name=name, storage=storage)
    return [{"number": t.number, "state": t.state.name, "params": t.params, "value": t.value,
             "seeds": t.user_attrs.get("seeds"), "seed_values": t.user_attrs.get("seed_values"),
             "intermediate": {str(k): v for k, v in sorted(t.intermediate_values.items())}}
            for t in study.trials]


def study_numbers(study_dir: Path, name: str | None = None) -> dict[str, Any]:
    study_dir = Path(study_dir)
    name = name or study_dir.name
    out: dict[str, Any] = {"trials": trials(study_dir, name)}
    race = study_dir / "race.json"
    if race.is_file():
        data = json.loads(race.read_text())
        out["race"] = {"seeds": data["seeds"],
                       "entrants": [{"trial": e["trial"], "values": e["values"], "config_id": e["config_id"]}
                                    for e in data["entrants"]]}
    validation = study_dir / "validation.json"
    if validation.is_file():
        data = json.loads(validation.read_text())
        out["validation"] = {key: [{"trial": v["trial"], "baseline": v["baseline"], "config_id": v["config_id"],
                                    "seeds": v["seeds"], "values": v["values"], "final": v["final"],
                                    "budget": v["budget"]} for v in data.get(key, [])]
                             for key in ("validated", "full_budget")}
    ablation = study_dir / "ablation.json"
    if ablation.is_file():
        data = json.loads(ablation.read_text())
        out["ablation"] = {"cells": sorted(([c["start"], c["label"], c["config_id"], c["values"]]
                                            for c in data["cells"]), key=json.dumps),
                           "verdicts": [[f["start"], f["factor"], f["difference"], f["verdict"]]
                                        for f in data["factors"]]}
    best = study_dir / "best.toml"
    if best.is_file():
        data = tomllib.loads(best.read_text())
        out["best"] = {"hyperparams": data.get("hyperparams"), "experiment": data.get("experiment"),
                       "validation": {k: v for k, v in data.get("validation", {}).items() if k not in ("runs", "experiment")}}
    report = study_dir / "report.md"
    if report.is_file():
        root = str(study_dir.parent.parent)
        out["report"] = [WAITS.sub("<waits>", CLOCK.sub("<time>", line)).replace(root, "<results>")
                         for line in report.read_text().splitlines()]
    return out


def run_numbers(run_dir: Path) -> dict[str, Any]:
    import pandas as pd

    run_dir = Path(run_dir)
    final = json.loads((run_dir / "final.json").read_text())
    curve = pd.read_csv(run_dir / "evaluations.csv")
    return {"final": {k: v for k, v in final.items() if "second" not in k and "time" not in k and "fps" not in k},
            "curve": curve[["timesteps", "mean_return"]].values.tolist()}


TINY_STUDY = """description = "a tiny DQN study with a race, a full-budget check and an ablation: the pinned numbers"
[experiment]
env_id = "CartPole-v1"
algo = "dqn"
total_timesteps = 1200
eval_freq = 200
eval_episodes = 2
final_eval_episodes = 2
[hyperparams]
learning_starts = 100
learning_rate = 2.3e-3
policy_kwargs.net_arch = [32]
[search]
learning_rate = {log_uniform = [1e-4, 1e-2]}
exploration_fraction = {uniform = [0.05, 0.5]}
[tune]
trials = 4
seeds_per_trial = 2
race = 2
race_seeds = 2
validation_seeds = "0-1"
timesteps = 600
pruner = "none"
window = 2
[ablation]
claim = "a wider hidden layer"
from = ["best"]
seeds = "100-104"
[ablation.factors]
"policy_kwargs.net_arch" = {claim = [64], alternative = [16]}
"""


def run_tiny_study(results: Path, workers: int = 2) -> Path:
    """The tiny study through the real command's main (two tuning workers, whose trials decide the same pick every
    time: the in-order schedule, `window = 2`; the race's, validation's and ablation's runs two at a time:
    processes of the forkserver's, as `python -m harness.tune` makes them), in this process; returns its folder."""
    import contextlib
    import io

    from harness.tune import main as tune

    study_file = results.parent / "tiny_pinned.toml"
    study_file.write_text(TINY_STUDY)
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = tune([str(study_file), "--workers", str(workers), "--stage-workers", "2", "--results", str(results)])
    if code != 0:
        raise RuntimeError(out.getvalue() + err.getvalue())
    return results / "studies" / "tiny_pinned"


def main(argv: list[str]) -> int:
    if argv[:1] == ["study"]:
        print(json.dumps(study_numbers(Path(argv[1]), *(argv[2:3])), indent=1))
    elif argv[:1] == ["run"]:
        print(json.dumps(run_numbers(Path(argv[1])), indent=1))
    elif argv[:1] == ["write"]:
        import tempfile

        with tempfile.TemporaryDirectory() as tmp:
            results = Path(tmp) / "results"
            results.mkdir()
            numbers = study_numbers(run_tiny_study(results))
        DATA.mkdir(exist_ok=True)
        (DATA / "tiny_study.json").write_text(json.dumps(numbers, indent=1) + "\n")
        print(f"wrote {DATA / 'tiny_study.json'}")
    else:
        print(__doc__)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
