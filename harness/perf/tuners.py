"""`python -m harness.perf tuners`: `harness.tune` beside RL Zoo's own tuner, on the same budget, both picks retrained
on the same fresh seeds.

A student choosing a tuner compares `harness.tune` with `python -m rl_zoo3.train ... -optimize`, SB3's zoo's tuner,
built on the same Optuna (TPE, a median pruner). For each sampler seed:

- **Ours**: make run's protocol at that sampler seed, the study `harness.perf tuning-power` makes (trials, race,
  validation; reused when it is there). Its pick is what its best.toml holds; the number it reports for it is the
  validated score on the study's own validation seeds.
- **RL Zoo's**, run by its own code as its README tells a user: `python -m rl_zoo3.train --algo dqn --env
  CartPole-v1 -n 20000 -optimize --sampler tpe --pruner median --seed S --n-jobs 2`, its own search space
  (rl_zoo3/hyperparams_opt.py) and defaults, into a journal storage in its own folder. It runs until it has spent at
  least the training env steps of our search stages (trials and race) at the same sampler seed: `--max-total-trials`
  raised round by round, resumable (a search finished for a smaller budget, say for another protocol of ours, is
  extended from its journal). Two variants: its defaults (one evaluation of 5 episodes at the end of each
  trial, so nothing is pruned early), and with intermediate evaluations for its pruner (`--n-evaluations` at our
  evaluation grid, `--n-startup-trials 5`). Its pick is its best trial, converted to hyperparameters by RL Zoo's own
  `convert_offpolicy_params` (gamma from one_minus_gamma, the batch size from its power, its net_arch names,
  gradient_steps from train_freq and subsample_steps); the number it reports is that trial's value.
- **Validation, the same for both**: each pick and the study file's own configuration retrained by our `run()` on
  the same fresh seeds (default 200-205: no tuner trained on them), scored by the study's objective and by the final
  evaluation.
- **The conversion checked**: RL Zoo's own `rl_zoo3.train` with each converted pick on the first two validation
  seeds, its final model scored by our final evaluation, beside our run of the same seed.

Folders: `<power-dir>/tuners/zoo/<variant>/sampler_<S>/` (journal.log, RL Zoo's logs, zoo.log, meta.json, `complete`
last), `<power-dir>/tuners/studies/<study>/validation/` (our run folders), `<power-dir>/tuners/conversion/`.
"""
from __future__ import annotations

import json
import math
import shlex
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from harness.common import format as fmt
from harness.common.errors import UserError
from harness.common.fileio import write_json, write_text
from harness.common.format import utc_now

Emit = Callable[[str], None]
ZOO_STUDY = "zoo"
COMPLETE = "complete"
DEFAULT_VALIDATION_SEEDS = "200-205"


@dataclass(frozen=True)
class Variant:
    name: str
    about: str
    pruning: bool


VARIANTS = (
    Variant("defaults", "RL Zoo's defaults: one evaluation (5 episodes) at the end of each trial, so its median "
                        "pruner stops nothing early", pruning=False),
    Variant("pruning", "with intermediate evaluations for its pruner: --n-evaluations at our evaluation grid "
                       "(every eval_freq steps), --n-startup-trials 5", pruning=True),
)


@dataclass
class Pick:
    """One tuner's search at one sampler seed, and what it picked."""

    tuner: str
    sampler_seed: int
    trials: int
    pruned: int
    env_steps: int
    """Training env steps of the search (ours: trials and race; RL Zoo: every trial, to where it stopped)."""
    cpu_seconds: float
    wall_seconds: float | None
    """None: not known (our study resumed before cost.json summed its commands: `power.stage_walls`)."""
    reported: float
    """The number the tuner reports for its pick (ours: validated on its own seeds; RL Zoo: the best trial's value)."""
    hyperparams: dict[str, Any]
    """The pick as dotted hyperparameters on top of the study's base (empty: the study file's own)."""
    zoo_params: dict[str, Any] = field(default_factory=dict)
    """RL Zoo's pick as its converted hyperparameters (what `-params` gives rl_zoo3.train)."""
    note: str = ""
    started: str = ""
    """When the search began, UTC to the minute ("" if not known): its CPU and wall are that day's machine's, so
    rows made in different sessions (a search read back from a commit) are not comparable in cost."""


# ---- our side -----------------------------------------------------------------------------------------------------

def our_pick(study: str, seed: int, power_dir: Path, emit: Emit, protocol_name: str = "current") -> Pick:
    """make run's protocol (or another tuning-power protocol) at `seed`: the tuning-power study (run when missing),
    read back."""
    from harness.perf.power import run_cpu_seconds, run_protocol, stage_walls, study_folder
    from harness.tuning import scoring, validation

    protocol = _protocol(study, protocol_name)
    o = run_protocol(protocol, seed, power_dir, say=emit)
    out = study_folder(power_dir, protocol.name, seed)
    v = validation.decode(scoring.read(out / "validation.json"))
    winner = v.winner
    assert winner is not None  # run_protocol refuses a study without a verdict
    cost = json.loads((out / "cost.json").read_text())
    steps = cost.get("env_steps", {})
    stages = stage_walls(out)
    import pandas as pd

    trials = pd.read_csv(out / "trials.csv")
    states = trials["state"].value_counts().to_dict()
    # Optuna's datetime_start is the machine's local time; the harness's machines keep UTC
    first = pd.to_datetime(trials["datetime_start"], errors="coerce").min()
    return Pick(tuner="harness.tune", sampler_seed=seed, trials=len(trials), pruned=int(states.get("PRUNED", 0)),
                env_steps=int(steps.get("trials", 0)) + int(steps.get("race", 0)),
                cpu_seconds=run_cpu_seconds(out, ("trials", "race")),
                wall_seconds=None if stages is None else stages.get("trials", 0.0) + stages.get("race", 0.0),
                reported=winner.mean, hyperparams={} if winner.baseline else dict(winner.hyperparams),
                note=("its best.toml holds the study file's own configuration" if winner.baseline
                      else f"trial {winner.trial}") + f"; its own verdict: {o.answer}",
                started="" if pd.isna(first) else first.strftime("%Y-%m-%d %H:%M"))


def _protocol(study: str, name: str = "current") -> Any:
    """The protocol `name` for `study` as tuning-power names it (its folder under --power-dir): make run's for any
    study; the others exist for cartpole_dqn only."""
    from harness.perf.power import PROTOCOLS, Protocol

    if study == "cartpole_dqn":
        return PROTOCOLS[name]
    if name != "current":
        raise UserError(f"--protocols {name} is a protocol of cartpole_dqn; with --study {study} use current")
    return Protocol(Path(study).stem, study, study)


# ---- RL Zoo's side ------------------------------------------------------------------------------------------------

def zoo_folder(power_dir: Path, variant: Variant, seed: int) -> Path:
    return power_dir / "tuners" / "zoo" / variant.name / f"sampler_{seed}"


def zoo_tune_command(base: Any, variant: Variant, seed: int, folder: Path, total_trials: int) -> list[str]:
    """RL Zoo's tuner as its README runs it, at our budget per trial, two jobs, into a journal in `folder`."""
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", base.algo, "--env", base.env_id,
           "-n", str(base.total_timesteps), "-optimize", "--sampler", "tpe", "--pruner", "median",
           "--seed", str(seed), "--n-jobs", "2", "--max-total-trials", str(total_trials),
           "--storage", str(folder / "journal.log"), "--study-name", ZOO_STUDY, "-f", str(folder / "logs"),
           "--no-optim-plots", "--num-threads", "1", "--device", "cpu", "--vec-env", "dummy"]
    if variant.pruning:
        cmd += ["--n-evaluations", str(max(1, base.total_timesteps // base.eval_freq)), "--n-startup-trials", "5"]
    return cmd


def zoo_study(folder: Path) -> Any:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(str(folder / "journal.log")))
    return optuna.load_study(study_name=ZOO_STUDY, storage=storage)


def zoo_env_steps(study: Any, timesteps: int, n_evaluations: int) -> int:
    """Training env steps RL Zoo's trials took: a complete trial its whole budget, a pruned one up to its last
    evaluation (RL Zoo reports evaluation k at step k x timesteps / n_evaluations), a failed one nothing."""
    from optuna.trial import TrialState

    every = timesteps // n_evaluations
    total = 0
    for t in study.trials:
        if t.state == TrialState.COMPLETE:
            total += timesteps
        elif t.state == TrialState.PRUNED:
            total += (max(t.intermediate_values) * every) if t.intermediate_values else timesteps
    return total


def _fail_running(folder: Path) -> None:
    """Trials left RUNNING by an interrupted RL Zoo process (nothing else runs on its journal): failed, so that
    --max-total-trials, which counts running trials, does not count them."""
    from optuna.trial import TrialState

    study = zoo_study(folder)
    for t in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        study.tell(t.number, state=TrialState.FAIL)


def _n_evaluations(base: Any, variant: Variant) -> int:
    """The evaluations an RL Zoo trial reports (its pruner's steps): ours' grid with pruning, else one at the end."""
    return max(1, base.total_timesteps // base.eval_freq) if variant.pruning else 1


def _finished_for(folder: Path, budget: int) -> bool:
    """Whether the search in `folder` finished having spent at least `budget` env steps. One finished for a
    smaller budget (our side spent more at this seed: another protocol, or a larger space) is reopened, to be
    extended from its journal, so that ours never has more env steps than RL Zoo's."""
    if not (folder / COMPLETE).is_file():
        return False
    meta_path = folder / "meta.json"
    spent = int(json.loads(meta_path.read_text()).get("env_steps", 0)) if meta_path.is_file() else 0
    if spent >= budget:
        return True
    (folder / COMPLETE).unlink()
    return False


def _spent(folder: Path, base: Any, n_eval: int) -> tuple[int, int, int]:
    """(env steps its trials spent, trials, trials RL Zoo counts toward --max-total-trials) of the journal so far;
    trials an interrupted process left running are failed first."""
    if not (folder / "journal.log").is_file():
        return 0, 0, 0
    _fail_running(folder)
    study = zoo_study(folder)
    counted = sum(t.state.name in ("COMPLETE", "PRUNED") for t in study.trials)
    return zoo_env_steps(study, base.total_timesteps, n_eval), len(study.trials), counted


def _zoo_round(cmd: list[str], folder: Path, meta: dict[str, Any], target: int, progress: Callable[[], None]) -> None:
    """One run of RL Zoo's tuner to `target` trials; its CPU (its own: other searches may run beside it), wall
    and exit are added to `meta` and written, an interrupted round's too (the search resumes from its trials)."""
    from harness.perf.power import Interrupted, run_process
    from harness.perf.zoo import zoo_environment

    start = time.perf_counter()
    code: int | str = "interrupted"
    cpu = 0.0
    try:
        with open(folder / "zoo.log", "a") as log:
            code, cpu = run_process(cmd, log, tick=(PROGRESS_SECONDS, progress), env=zoo_environment(folder / "logs"))
    except Interrupted as stop:
        cpu = stop.cpu_seconds
        raise
    finally:
        meta["cpu_seconds"] += cpu
        meta["wall_seconds"] += time.perf_counter() - start
        meta["rounds"].append({"command": shlex.join(cmd[1:]), "trials_to": target, "exit": code,
                               "ended_at": utc_now()})
        write_json(folder / "meta.json", meta, durable=False)
    if code != 0:
        tail = (folder / "zoo.log").read_text().strip().splitlines()[-1:] or ["(no output)"]
        raise RuntimeError(f"RL Zoo's tuner (sampler seed {meta['sampler_seed']}) exited {code}: {tail[0]} "
                           f"({folder / 'zoo.log'})")


def run_zoo_tuner(base: Any, variant: Variant, seed: int, budget: int, power_dir: Path, emit: Emit) -> Path:
    """RL Zoo's tuner at `seed` until its trials have spent at least `budget` training env steps (resumable)."""
    from harness.perf.zoo import require_zoo

    folder = zoo_folder(power_dir, variant, seed)
    if _finished_for(folder, budget):
        return folder
    require_zoo()
    folder.mkdir(parents=True, exist_ok=True)
    meta_path = folder / "meta.json"
    meta: dict[str, Any] = json.loads(meta_path.read_text()) if meta_path.is_file() else {
        "variant": variant.name, "sampler_seed": seed, "budget_env_steps": budget, "rounds": [],
        "cpu_seconds": 0.0, "wall_seconds": 0.0, "started_at": utc_now()}
    meta["budget_env_steps"] = max(int(meta.get("budget_env_steps", 0)), budget)
    n_eval = _n_evaluations(base, variant)
    while (spent := _spent(folder, base, n_eval))[0] < budget:
        have, _, counted = spent
        target = counted + math.ceil((budget - have) / base.total_timesteps)  # the trials missing, a full one each
        cmd = zoo_tune_command(base, variant, seed, folder, target)
        emit(f"  RL Zoo ({variant.name}), sampler seed {seed}: {have:,} of {budget:,} env steps spent; running to "
             f"{target} trials: {shlex.join(cmd[1:])}")
        _zoo_round(cmd, folder, meta, target, _Progress(f"RL Zoo ({variant.name}), sampler seed {seed}", folder,
                                                        base.total_timesteps, n_eval, have, budget))
    meta.update(ended_at=utc_now(), env_steps=spent[0], trials=spent[1])
    write_json(meta_path, meta, durable=False)
    write_text(folder / COMPLETE, utc_now() + "\n")
    return folder


PROGRESS_SECONDS = 120.0


class _Progress:
    """A progress line for a running RL Zoo search, read from its journal: trials, env steps of the budget, an
    ETA at the rate of this round so far. Printed, not written to bench.md."""

    def __init__(self, name: str, folder: Path, timesteps: int, n_eval: int, have: int, budget: int):
        self.name, self.folder, self.timesteps, self.n_eval = name, folder, timesteps, n_eval
        self.have, self.budget, self.start = have, budget, time.perf_counter()

    def __call__(self) -> None:
        if not (self.folder / "journal.log").is_file():
            return
        study = zoo_study(self.folder)
        now = zoo_env_steps(study, self.timesteps, self.n_eval)
        done = sum(t.state.name in ("COMPLETE", "PRUNED") for t in study.trials)
        rate = (now - self.have) / max(time.perf_counter() - self.start, 1e-9)
        eta = f"ETA {fmt.duration(max(self.budget - now, 0) / rate)}" if rate > 0 else "ETA after its first trial"
        print(f"  {self.name}: {done} trials done, {now:,} of {self.budget:,} env steps; {eta}", flush=True)


def zoo_pick(base: Any, variant: Variant, seed: int, folder: Path) -> Pick:
    """RL Zoo's finished search read back: its best trial, converted by RL Zoo's own code."""
    from optuna.trial import TrialState
    from rl_zoo3.hyperparams_opt import convert_offpolicy_params

    from harness.common.dotted import flatten

    study = zoo_study(folder)
    meta = json.loads((folder / "meta.json").read_text())
    best = study.best_trial
    params = convert_offpolicy_params(dict(best.params))
    n_eval = _n_evaluations(base, variant)
    return Pick(tuner=f"RL Zoo ({variant.name})", sampler_seed=seed, trials=len(study.trials),
                pruned=sum(t.state == TrialState.PRUNED for t in study.trials),
                env_steps=zoo_env_steps(study, base.total_timesteps, n_eval), cpu_seconds=float(meta["cpu_seconds"]),
                wall_seconds=float(meta["wall_seconds"]), reported=float(best.value),
                hyperparams=flatten(params), zoo_params=params, note=f"trial {best.number}",
                started=str(meta.get("started_at", ""))[:16].replace("T", " "))


# ---- validation, the same for both --------------------------------------------------------------------------------

def validation_config(study: str, power_dir: Path) -> Any:
    from harness.tuning import config

    return config.load(study, power_dir / "tuners", {}, command="python -m harness.perf tuners")


def experiment_of(cfg: Any, pick: Pick) -> Any:
    from harness.tuning.space import apply_params

    return apply_params(cfg.base, pick.hyperparams) if pick.hyperparams else cfg.base


def check_conversions(cfg: Any, picks: list[Pick], seeds: list[int], power_dir: Path,
                      workers: int = 2, run: bool = True) -> dict[tuple[str, int], dict[int, float]]:
    """RL Zoo's own training of each converted pick on `seeds`, scored by our final evaluation: (tuner, sampler
    seed) -> seed -> score. Each training is an `rl_zoo3.train` process; `workers` of them run at once. `run=False`:
    only the trainings already complete."""
    from concurrent.futures import ThreadPoolExecutor

    from harness.perf.zoo import read_zoo_run, train_with_zoo

    def one(pick: Pick, s: int) -> float:
        path = folder(pick, s)
        if (path / COMPLETE).is_file():
            return read_zoo_run(path, pick.tuner, s).score
        return train_with_zoo(experiment_of(cfg, pick), s, path, pick.tuner, params=pick.zoo_params).score

    def folder(pick: Pick, s: int) -> Path:
        return (power_dir / "tuners" / "conversion" / pick.tuner.split("(")[1].rstrip(")")
                / f"sampler_{pick.sampler_seed}" / f"seed_{s}")

    jobs = [(p, s) for p in picks if p.zoo_params for s in seeds if run or (folder(p, s) / COMPLETE).is_file()]
    with ThreadPoolExecutor(max_workers=max(1, workers)) as pool:  # threads that each wait on a process
        scores = list(pool.map(lambda job: one(*job), jobs))
    out: dict[tuple[str, int], dict[int, float]] = {}
    for (p, s), score in zip(jobs, scores, strict=True):
        out.setdefault((p.tuner, p.sampler_seed), {})[s] = score
    return out


# ---- both searches, at every sampler seed ------------------------------------------------------------------------

def _say(line: str) -> None:
    """A progress line: printed, not written into bench.md's section (it landed above the section's heading)."""
    print(line, flush=True)


def searches(opts: TunersOptions, base: Any, variants: list[Variant], emit: Emit,
             zoo: Callable[..., Path] | None = None) -> list[Pick]:
    """Every tuner's pick, per sampler seed: ours, then RL Zoo's variants; `emit` is told of each one that is not
    there (with --no-run, a search or study not finished), a line for the section. Our studies run one after
    another (each uses the cores itself); each RL Zoo search starts as soon as our study at its sampler seed has
    set its budget, up to `opts.workers` of them at once beside the next study (one is one process, about a core),
    so that the bench's hours are spread over the cores. Interrupted, the running searches are stopped (SIGTERM) and left to
    resume. `zoo` stands in for `run_zoo_tuner` in tests."""
    from concurrent.futures import FIRST_EXCEPTION, Future, ThreadPoolExecutor, wait

    from harness.perf.power import finished, stop_running

    zoo = zoo or run_zoo_tuner
    ours: dict[int, Pick] = {}
    running: dict[tuple[int, str], Future] = {}
    pool = ThreadPoolExecutor(max_workers=max(1, opts.workers), thread_name_prefix="zoo")
    try:
        for seed in opts.sampler_seeds:
            if not opts.run and not finished(opts.power_dir, _protocol(opts.study, opts.protocol).name, seed):
                emit(f"harness.tune, sampler seed {seed} (not run: no finished study in {opts.power_dir})")
                continue
            ours[seed] = our_pick(opts.study, seed, opts.power_dir, _say, opts.protocol)  # its progress: terminal
            if opts.run:
                for v in variants:
                    # its progress goes to the terminal only: a line per round is not part of the section
                    running[(seed, v.name)] = pool.submit(zoo, base, v, seed, ours[seed].env_steps, opts.power_dir,
                                                          _say)
        done, _ = wait(running.values(), return_when=FIRST_EXCEPTION)
        for f in done:
            f.result()  # a failure stops the others (below)
    except BaseException:
        for f in running.values():
            f.cancel()
        stop_running()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
    picks: list[Pick] = []
    for seed, mine in ours.items():
        picks.append(mine)
        for v in variants:
            folder = zoo_folder(opts.power_dir, v, seed)
            if not (folder / COMPLETE).is_file():
                emit(f"RL Zoo ({v.name}), sampler seed {seed} (not run: no finished search in {folder})")
                continue
            picks.append(zoo_pick(base, v, seed, folder))
    return picks


def started_line(picks: list[Pick]) -> str:
    """When each row's search began: runs' CPU and wall compare only between rows made on one machine in one
    sitting (a search read back from a commit may have run on a faster or busier machine)."""
    when = "; ".join(f"{p.tuner} {p.sampler_seed}: {p.started or 'not known'}" for p in picks)
    return (f"Each search began (UTC): {when}. A row's runs' CPU and wall are its machine's at that time: compare "
            "them between rows made in one sitting only.")


# ---- the section --------------------------------------------------------------------------------------------------

@dataclass
class TunersOptions:
    study: str = "cartpole_dqn"
    protocol: str = "current"
    """Our side: a tuning-power protocol (harness.perf.power.PROTOCOLS) of `study`; one other than make run's
    (current) needs the study it was written for, cartpole_dqn."""
    sampler_seeds: list[int] = field(default_factory=lambda: [0, 1, 2])
    validation_seeds: list[int] = field(default_factory=lambda: list(range(200, 206)))
    power_dir: Path = Path("results/tuning-power")
    variants: tuple[str, ...] = ("defaults", "pruning")
    run: bool = True
    workers: int = 2
    """RL Zoo searches run at once: each is one process, its two jobs threads of it (about one core)."""


def ceiling_cell(cap: float, theirs: list[float]) -> str:
    """The most any pick could show against RL Zoo's validated scores: a pick at the episode's cap on every seed,
    ours minus theirs [95% CI] (Welch's t, as the verdict), "out of reach" when even that CI holds 0."""
    from harness.reports.stats import mean_difference_ci

    d, lo, hi = mean_difference_ci([cap] * len(theirs), theirs)
    return f"{d:+.1f} [{lo:+.1f}, {hi:+.1f}]" + ("" if lo > 0 else ": out of reach")


def _check_inputs(opts: TunersOptions, cfg: Any) -> None:
    """What the bench can compare, and validation seeds no tuner used: refused before anything runs."""
    if cfg.base.algo != "dqn":
        raise UserError(f"tuners: {opts.study} trains {cfg.base.algo}; only DQN studies are compared so far (RL Zoo's "
                        "sample_dqn_params and its conversion)")
    used = set(cfg.settings.validation_seed_list) | set(opts.sampler_seeds)
    clash = sorted(set(opts.validation_seeds) & used)
    if clash:
        raise UserError(f"--validation-seeds {clash} were used by a tuner (the study's validation seeds "
                        f"{cfg.settings.validation_seed_list}, RL Zoo's --seed = the sampler seeds): choose fresh ones")


def _validate(opts: TunersOptions, cfg: Any, picks: list[Pick]) -> tuple[dict[str, Any], set[str]]:
    """The baseline and every pick retrained on the validation seeds (read back where done): their scores by
    config-id, and the config-ids left out with --no-run because a seed of theirs is not validated yet."""
    from harness.tuning import scoring

    exps = [cfg.base] + [experiment_of(cfg, p) for p in picks]
    pending: set[str] = set()
    if not opts.run:  # read back only: a configuration not validated on every seed yet is left out, and said so
        from harness.training.runfolder import is_complete, run_dir

        pending = {e.config_id() for e in exps
                   if not all(is_complete(run_dir(cfg.study_dir / "validation", e, s)) for s in opts.validation_seeds)}
        exps = [e for e in exps if e.config_id() not in pending]
    n_runs = len({e.config_id() for e in exps}) * len(opts.validation_seeds)
    _say(f"  validating {len({e.config_id() for e in exps})} configurations on seeds {fmt.seeds(opts.validation_seeds)} "
         f"({n_runs} runs; those already there are read back)")
    return scoring.score(cfg, exps, opts.validation_seeds, "validation", workers=opts.workers, report=_say), pending


def _emit_heading(opts: TunersOptions, cfg: Any, variants: list[Variant], baseline: Any, emit: Emit) -> None:
    from harness.perf.power import PROTOCOLS

    metric = cfg.spec.objective.describe()
    emit("## harness.tune beside RL Zoo's tuner, on the same budget (harness.perf tuners)")
    emit("")
    ours_is = ("make run's protocol" if opts.protocol == "current" else
               f"the `{opts.protocol}` protocol ({PROTOCOLS[opts.protocol].about})")
    emit(f"Study `{opts.study}` at {cfg.base.total_timesteps:,} steps per run. For each sampler seed: ours is {ours_is} "
         "(the `harness.perf tuning-power` study: trials, race, validation); RL Zoo's is `python -m "
         "rl_zoo3.train -optimize --sampler tpe --pruner median --seed S --n-jobs 2`, its own space and defaults, "
         "run until its trials had spent at least the training env steps of our trials and race at that seed "
         "(*env steps*). Each pick and the study file's own configuration (the baseline) retrained by our run() on "
         f"the same fresh seeds {fmt.seeds(opts.validation_seeds)} (no tuner trained on them); *validated*: {metric} "
         "[95% bootstrap CI]; *final*: the mean final evaluation. *Reported*: the number the tuner gives for its pick "
         "(ours: validated on its own validation seeds; RL Zoo: its best trial's value, one unseeded run, 5 "
         "episodes); *drop*: reported minus validated. *Runs' CPU*: ours the runs' own CPU clocks, RL Zoo's its "
         "process (start-up included). RL Zoo variants:")
    emit("")
    for v in variants:
        emit(f"- {v.name}: {v.about}")
    emit("")
    emit(f"Baseline (the study file's own configuration) validated: {baseline.mean:.1f} [{baseline.ci[0]:.1f}, "
         f"{baseline.ci[1]:.1f}], final {sum(baseline.final) / len(baseline.final):.1f}.")
    emit("")


def _emit_rows(cfg: Any, picks: list[Pick], scored: dict[str, Any], pending: set[str], baseline: Any,
               emit: Emit) -> dict[tuple[str, int], Any]:
    """The table, one row per (tuner, sampler seed); returns each row's validated scores (None: not validated)."""
    from harness.perf.power import minutes
    from harness.reports.stats import mean_difference_ci

    emit("| tuner | sampler seed | trials (pruned) | env steps | runs' CPU | wall | reported | validated [95% CI] | "
         "final | drop | vs baseline [95% CI] |")
    emit("|---|---|---|---|---|---|---|---|---|---|---|")
    got: dict[tuple[str, int], Any] = {}
    for p in picks:
        s = scored.get(experiment_of(cfg, p).config_id())
        got[(p.tuner, p.sampler_seed)] = s
        if s is None:
            why = ("not validated yet (run without --no-run)" if experiment_of(cfg, p).config_id() in pending
                   else "every validation run failed")
            emit(f"| {p.tuner} | {p.sampler_seed} | {why} | | | | | | | | |")
            continue
        d, lo, hi = mean_difference_ci(s.values, baseline.values)
        emit(f"| {p.tuner} | {p.sampler_seed} | {p.trials} ({p.pruned}) | {p.env_steps:,} | "
             f"{p.cpu_seconds / 60:.1f} min | {minutes(p.wall_seconds)} | {p.reported:.1f} | {s.mean:.1f} "
             f"[{s.ci[0]:.1f}, {s.ci[1]:.1f}] | {sum(s.final) / len(s.final):.1f} | {p.reported - s.mean:+.1f} | "
             f"{d:+.1f} [{lo:+.1f}, {hi:+.1f}] |")
    emit("")
    return got


def _emit_verdicts(opts: TunersOptions, cfg: Any, variants: list[Variant], picks: list[Pick],
                   got: dict[tuple[str, int], Any], emit: Emit) -> None:
    """Ours minus RL Zoo's better-validated variant, per sampler seed, with the most any pick could show."""
    from harness.experiment.envs import episode_cap
    from harness.reports.stats import mean_difference_ci, side_of_zero, welch_p

    cap = episode_cap(cfg.base.env_id)
    emit("Ours minus RL Zoo's, validated on the same seeds (RL Zoo's better-validated variant at each sampler seed, "
         "of those in the table; difference of means with its 95% CI (Welch's t); *better* / *worse* when the CI "
         "excludes 0)" + ("" if cap is None else
         f"; *the most any pick could show*: a pick scoring {cap:g}, the most an episode returns, at every "
         "evaluation of every validation seed, against RL Zoo's same scores (where its CI holds 0, no tuner could "
         "be shown better than RL Zoo's there on these seeds)") + ":")
    emit("")
    emit("| sampler seed | ours | RL Zoo's (variant) | ours - RL Zoo [95% CI] | Welch p | verdict |"
         + ("" if cap is None else " the most any pick could show [95% CI] |"))
    emit("|---|---|---|---|---|---|" + ("" if cap is None else "---|"))
    for seed in opts.sampler_seeds:
        mine = got.get(("harness.tune", seed))
        theirs = [(p, got[(p.tuner, seed)]) for p in picks
                  if p.sampler_seed == seed and p.zoo_params and got.get((p.tuner, seed)) is not None]
        if mine is None or not theirs:
            emit(f"| {seed} | not both validated | | | | |")
            continue
        p, best = max(theirs, key=lambda x: x[1].mean)
        d, lo, hi = mean_difference_ci(mine.values, best.values)
        words = {1: "ours better", -1: "RL Zoo's better", 0: "cannot be told apart"}[side_of_zero((d, lo, hi))]
        absent = [v.name for v in variants if not any(q.tuner == f"RL Zoo ({v.name})" for q, _ in theirs)]
        if absent:  # the better-validated variant of fewer than were asked for: a verdict to be read as such
            words += f" (without RL Zoo's {', '.join(absent)}: not finished)"
        ceiling = "" if cap is None else f" {ceiling_cell(cap, best.values)} |"
        emit(f"| {seed} | {mine.mean:.1f} | {best.mean:.1f} ({p.tuner.split('(')[1].rstrip(')')}) | {d:+.1f} "
             f"[{lo:+.1f}, {hi:+.1f}] | {welch_p(mine.values, best.values):.3g} | {words} |{ceiling}")
    emit("")


def _emit_picks_and_conversion(opts: TunersOptions, picks: list[Pick], got: dict[tuple[str, int], Any],
                               conversion: dict[tuple[str, int], dict[int, float]], emit: Emit) -> None:
    emit("The picks (hyperparameters on top of the study file's; RL Zoo's converted by its convert_offpolicy_params):")
    emit("")
    for p in picks:
        hp = fmt.params(p.hyperparams) or "the study file's own"
        emit(f"- {p.tuner}, sampler seed {p.sampler_seed} ({p.note}): {hp}")
    emit("")
    emit(f"The conversion checked: RL Zoo's own rl_zoo3.train with each converted pick (`-params`), seeds "
         f"{fmt.seeds(opts.validation_seeds[:2])}, its final model scored by our final evaluation, beside our run of the same "
         "configuration and seed (the same numbers mean the same policy):")
    emit("")
    emit("| pick | seed | RL Zoo's training | ours | same |")
    emit("|---|---|---|---|---|")
    for (tuner, seed), zoo_scores in conversion.items():
        s = got.get((tuner, seed))
        for k, z in zoo_scores.items():
            o = s.final[s.seeds.index(k)] if s is not None and k in s.seeds else float("nan")
            emit(f"| {tuner}, sampler seed {seed} | {k} | {z:.1f} | {o:.1f} | {'yes' if abs(z - o) < 1e-6 else 'no'} |")


def tuners_section(opts: TunersOptions, emit: Emit) -> list[Pick]:
    """The bench, in the order it runs: the searches (ours and RL Zoo's, made if missing), every pick and the
    baseline validated on the same fresh seeds, RL Zoo's conversion checked, then the section's tables."""
    from harness.perf.zoo import require_zoo

    require_zoo()
    _protocol(opts.study, opts.protocol)  # refused before anything is read or run
    cfg = validation_config(opts.study, opts.power_dir)
    _check_inputs(opts, cfg)
    variants = [v for v in VARIANTS if v.name in opts.variants]
    missing: list[str] = []  # searches or studies not finished: said inside the section, below its table
    picks = searches(opts, cfg.base, variants, missing.append)
    scored, pending = _validate(opts, cfg, picks)
    conversion = check_conversions(cfg, picks, opts.validation_seeds[:2], opts.power_dir, workers=opts.workers,
                                   run=opts.run)
    if cfg.base.config_id() not in scored:
        emit(f"  the baseline is not validated on seeds {fmt.seeds(opts.validation_seeds)} yet: run without --no-run")
        return picks
    baseline = scored[cfg.base.config_id()]
    _emit_heading(opts, cfg, variants, baseline, emit)
    got = _emit_rows(cfg, picks, scored, pending, baseline, emit)
    emit(started_line(picks))
    emit("")
    if missing:
        emit("Not in the table: " + "; ".join(missing) + ".")
        emit("")
    _emit_verdicts(opts, cfg, variants, picks, got, emit)
    _emit_picks_and_conversion(opts, picks, got, conversion, emit)
    return picks
