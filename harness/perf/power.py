"""`harness.perf tuning-power`: how often make run's tuning protocol finds a better configuration and proves it.

A study's "no evidence" is only worth as much as the procedure's power. This runs the whole protocol of
`python -m harness.tune cartpole_dqn` (trials, race, validation: everything the verdict depends on; the ablation,
which does not change it, is left out) once per sampler seed, each a fresh study in its own folder, through the
real command, and reads back its verdict: tuned against the study file's own configuration on the validation seeds
(never a tuning or racing seed). The same for round 2's protocol (harness/perf/protocols/cartpole_dqn_round2.toml:
the study file as round 2 left it, 10 trials of 3 seeds, the best trial validated on seeds 0-4), so the two stand
side by side on the same sampler seeds and the same machine.

Resumable: a sampler seed whose study has finished (cost.json and validation.json in its folder) is read back, not
run again, and its row says so.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from harness.common import format as fmt
from harness.common.paths import PROJECT_ROOT

Emit = Callable[[str], None]
GOAL_SCORE = 220.0
"""The issue's goal: the tuned configuration validates at >= 220 (and the verdict is "tuning helped")."""


@dataclass(frozen=True)
class Protocol:
    name: str
    study: str
    """What `harness.tune` is given: a study name or a study file's path."""
    about: str
    search: dict[str, Any] | None = None
    """[search] entries put over the study file's (added, or replacing one of the same name), everything else as
    the file has it: one factor changed, the search space. The derived file is written beside the protocol's
    studies (`study_file`)."""
    without: tuple[str, ...] = ()
    """[search] entries of the study file left out of the derived file (the same one factor, narrowed)."""
    tune: dict[str, Any] | None = None
    """[tune] entries put over the study file's, everything else as the file has it: one factor changed, how the
    study runs (written to the derived file as `search` is)."""


# RL Zoo's DQN space (rl_zoo3/hyperparams_opt.py, sample_dqn_params) in our names: gamma (RL Zoo: 1 - log-uniform
# [1e-4, 0.03]; here uniform on the same interval), target_update_interval (log 1-20,000), train_freq 1-10 with
# gradient_steps = train_freq // subsample (1-8), a learning rate down to 1e-5, batch sizes to 256 and its net_arch
# "big" [400, 300]. Since round 4 the study file searches all but the last two (the costly ones); `wide` adds them.
# Each holds the study file's own value, so trial 0 stays the study file's configuration, and each replaces its
# entry in place, so the sampler draws in the same order as the study file's (the studies of `wide` made before
# round 4 are the studies it makes now).
ZOO_ADDED = ("gamma", "target_update_interval", "train_freq,gradient_steps")
"""The dimensions round 4 added to the study file's [search] (after its own, so its earlier draws are unchanged)."""

ZOO_DIMENSIONS: dict[str, Any] = {
    "learning_rate": {"log_uniform": [1e-5, 5e-2]},
    "gamma": {"uniform": [0.97, 0.9999]},
    "target_update_interval": {"log_int": [1, 20_000]},
    "train_freq,gradient_steps": {"choice": [[256, 128], [1, 1], [4, 1], [4, 2], [4, 4], [8, 2], [8, 8], [10, 5]]},
    "batch_size": {"choice": [32, 64, 128, 256]},
    "policy_kwargs.net_arch": {"choice": [[32], [64], [64, 64], [256, 256], [400, 300]]},
}

PROTOCOLS = {
    "current": Protocol("current", "cartpole_dqn", "studies/cartpole_dqn.toml as it is (make run)"),
    "round3": Protocol("round3", "cartpole_dqn", "studies/cartpole_dqn.toml with [search] as round 3 left it: "
                       "without RL Zoo's gamma, target updates and update ratios, learning rates from 1e-4",
                       search={"learning_rate": {"log_uniform": [1e-4, 5e-2]}}, without=ZOO_ADDED),
    "round2": Protocol("round2", str(PROJECT_ROOT / "harness" / "perf" / "protocols" / "cartpole_dqn_round2.toml"),
                       "round 2's study file: 10 trials x 3 seeds, no race, the best trial validated on seeds 0-4"),
    "steps": Protocol("steps", "cartpole_dqn", "studies/cartpole_dqn.toml with [tune] budget = \"steps\": the "
                      "32 trials counted as full runs' worth of env steps, so the steps a pruned trial did not "
                      "spend buy more trials (everything else as the file has it)",
                      tune={"budget": "steps"}),
    "startup6": Protocol("startup6", "cartpole_dqn", "studies/cartpole_dqn.toml with [tune] startup_trials = 6: "
                         "TPE models the space once 6 trials have finished (the file: 12), so under the in-order "
                         "schedule trials 2-8 are random draws and 9-31 TPE's (the file: 2-14 and 15-31), "
                         "everything else as the file has it",
                         tune={"startup_trials": 6}),
    "halving6": Protocol("halving6", "cartpole_dqn", "studies/cartpole_dqn.toml with a wider race at the same "
                         "12 runs: the 6 best trials race the first racing seed and the 3 best by it the other 2 "
                         "([tune] race = 6, race_keep = 3; the file: 4 trials on all 3 seeds), everything else as "
                         "the file has it",
                         tune={"race": 6, "race_keep": 3}),
    "race3x4": Protocol("race3x4", "cartpole_dqn", "studies/cartpole_dqn.toml with fewer racers on more seeds at "
                        "the same 12 runs: the 3 best trials race 4 racing seeds ([tune] race = 3, race_seeds = 4; "
                        "the file: 4 trials on 3 seeds), everything else as the file has it",
                        tune={"race": 3, "race_seeds": 4}),
    "noprune": Protocol("noprune", "cartpole_dqn", "studies/cartpole_dqn.toml with [tune] pruner = \"none\": "
                        "every one of the 32 trials trains its 20,000 steps (everything else as the file has it)",
                        tune={"pruner": "none"}),
    "noclaim": Protocol("noclaim", "cartpole_dqn", "studies/cartpole_dqn.toml with [tune] enqueue = []: no trial 1 "
                        "at the lecture notes' claim, its place taken by one more trial the sampler draws "
                        "(everything else as the file has it)",
                        tune={"enqueue": []}),
    "late2": Protocol("late2", "cartpole_dqn", "studies/cartpole_dqn.toml with two seeds for each trial the "
                      "sampler draws from trial 12 on (seeds_after_startup = 2) and 22 trials, so the trials stage "
                      "trains the same 32 runs' worth (12 of one seed, 10 of two): less noisy values where TPE "
                      "chooses, fewer configurations (everything else as the file has it)",
                      tune={"seeds_after_startup": 2, "trials": 22}),
    "gammalog": Protocol("gammalog", "cartpole_dqn", "studies/cartpole_dqn.toml with gamma drawn as RL Zoo's tuner "
                         "draws it, 1 - gamma log-uniform on the same interval (0.97-0.9999; the file: uniform), "
                         "everything else as the file has it",
                         search={"gamma": {"one_minus_log_uniform": [0.97, 0.9999]}}),
    "wide": Protocol("wide", "cartpole_dqn", "studies/cartpole_dqn.toml with all of RL Zoo's DQN dimensions in "
                     "[search]: batches of 256 and [400, 300] layers added to the file's (harness.perf.power."
                     "ZOO_DIMENSIONS), every other table as the file has it",
                     search=ZOO_DIMENSIONS),
}


def place(root: Path) -> str:
    """The studies' folder as a section names it: relative to the project inside it; outside it (a scratch --power-dir),
    its path and that its studies are not in the repository, for a reader of the published figures."""
    try:
        return f"`{root.resolve().relative_to(PROJECT_ROOT)}`"
    except ValueError:
        return f"`{root}` (outside the repository, not committed)"


def not_run_line(name: str, seeds: list[int], root: Path) -> str:
    """The one line a section says for a protocol's sampler seeds that have no finished study in `root` (not a row
    or a line a seed): tuning-power, trial-mix and race-rules alike."""
    return (f"- {name}: not run at sampler seed{'s' if len(seeds) > 1 else ''} {fmt.seeds(seeds)}: no finished study "
            f"in {place(root)}")


def study_file(protocol: Protocol, root: Path) -> str:
    """What `harness.tune` is given for `protocol`: its study, or for a protocol with `search` or `tune` the study
    file with those [search] entries over its own (and its `without` left out) and those [tune] entries over its
    own, written to `<root>/<protocol>/cartpole_dqn.toml` (the experiment keeps its name, so its baseline's runs
    are the same runs as the other protocols')."""
    if protocol.search is None and protocol.tune is None:
        return protocol.study
    import tomllib

    from harness.common.dotted import flatten
    from harness.common.fileio import write_toml
    from harness.tuning.space import is_distribution

    data = tomllib.loads((PROJECT_ROOT / "studies" / f"{protocol.study}.toml").read_text())
    # TOML reads `policy_kwargs.net_arch = {...}` as a nested table: flattened as [search] itself is read
    own = flatten(data.get("search", {}), is_leaf=is_distribution)
    missing = sorted(set(protocol.without) - set(own))
    if missing:
        raise RuntimeError(f"protocol {protocol.name}: studies/{protocol.study}.toml has no [search] {missing}")
    data["search"] = {**{k: v for k, v in own.items() if k not in protocol.without}, **(protocol.search or {})}
    data["tune"] = {**data.get("tune", {}), **(protocol.tune or {})}
    path = root / protocol.name / f"{protocol.study}.toml"
    path.parent.mkdir(parents=True, exist_ok=True)
    write_toml(path, data, header=f"# Written by harness.perf tuning-power: studies/{protocol.study}.toml with "
                                  f"[search] and [tune] entries of the {protocol.name!r} protocol over its own"
                                  f"{' and without ' + ', '.join(protocol.without) if protocol.without else ''}.\n")
    return str(path)


@dataclass
class Outcome:
    protocol: str
    sampler_seed: int
    answer: str
    """better / worse / no evidence of a difference."""
    sentence: str
    tuned: float
    tuned_ci: tuple[float, float]
    tuned_trial: int | None
    baseline: float
    baseline_ci: tuple[float, float]
    difference: tuple[float, float, float]
    seeds: list[int]
    wall_seconds: float | None
    """None: not known (a study resumed before cost.json summed its commands: `stage_walls`)."""
    env_steps: int
    reused: bool
    cpu_seconds: float = 0.0
    """CPU seconds of the runs themselves (each run's clock at its last evaluation), trials, race and validation:
    the cost that does not grow when other work shares the machine (wall time does)."""
    wall_has_ablation: bool = False
    """The study ran its ablation and recorded no stage times: its wall time includes the ablation's."""

    @property
    def meets_goal(self) -> bool:
        return self.answer == "better" and self.tuned >= GOAL_SCORE


def stage_walls(study_dir: Path) -> dict[str, float] | None:
    """A finished study's wall seconds by stage (cost.json), or None where they are not known: a study stopped and
    resumed before cost.json summed every command that worked on it (it has `commands` since) holds the last
    command's seconds alone (a study of 30 minutes said 0.2 for its trials and race). Told apart by its trials,
    which trials.csv shows running for longer than its trials stage took."""
    import pandas as pd

    cost = json.loads((study_dir / "cost.json").read_text())
    stages = {k: float(v) for k, v in cost.get("stage_seconds", {}).items()}
    if "commands" in cost or not stages:
        return stages
    trials = pd.read_csv(study_dir / "trials.csv").dropna(subset=["datetime_start", "duration"])
    if trials.empty:
        return stages
    start = pd.to_datetime(trials["datetime_start"])
    span = ((start + pd.to_timedelta(trials["duration"])).max() - start.min()).total_seconds()
    return stages if stages.get("trials", 0.0) >= 0.5 * span else None


def minutes(seconds: float | None) -> str:
    """A wall time in a table cell: "12.3 min", or "not known (resumed)" (see `stage_walls`)."""
    return "not known (resumed)" if seconds is None else f"{seconds / 60:.1f} min"


def stage_metas(study_dir: Path, stage: str, seeds: list[int] | None = None) -> list[dict[str, Any]]:
    """The meta.json of each run folder of a study's stage, or only of those on `seeds` (a study validated again on
    more seeds keeps its runs on all of them; a verdict on fewer counts its own)."""
    names = None if seeds is None else {f"seed_{s}" for s in seeds}
    return [json.loads(meta.read_text()) for meta in (study_dir / stage).rglob("meta.json")
            if names is None or meta.parent.name in names]


def run_cpu_seconds(study_dir: Path, stages: tuple[str, ...] = ("trials", "race", "validation"),
                    validation_seeds: list[int] | None = None) -> float:
    """CPU seconds of a study's runs in `stages`: each run folder's meta.json eval_clock at its last evaluation
    (the validation's on `validation_seeds` only, when given)."""
    total = 0.0
    for stage in stages:
        for meta in stage_metas(study_dir, stage, validation_seeds if stage == "validation" else None):
            clock = meta.get("eval_clock") or []
            total += float(clock[-1][2]) if clock else 0.0
    return total


def study_folder(root: Path, protocol: str, seed: int) -> Path:
    return root / protocol / f"sampler_{seed}" / "studies" / "cartpole_dqn"


def finished(root: Path, protocol: str, seed: int) -> bool:
    out = study_folder(root, protocol, seed)
    return (out / "cost.json").is_file() and (out / "validation.json").is_file()


def validated_on(study_dir: Path) -> list[int] | None:
    """The seeds a finished study's verdict was made on (validation.json), or None when it has none."""
    from harness.tuning import scoring, validation

    v = validation.decode(scoring.read(study_dir / "validation.json")).verdict
    return None if v is None else list(v.tuned.seeds)


def run_protocol(protocol: Protocol, seed: int, root: Path, say: Emit = print,
                 validation_seeds: list[int] | None = None, revalidate: bool = True) -> Outcome:
    """One sampler seed of one protocol: the real command into its own folder, or its finished study read back.
    `validation_seeds`: instead of the study file's. A finished study validated on other seeds is validated again
    on these (`harness.tune` resumes it: its trials and race are read back, and only the validation runs it lacks
    are trained; its runs on the old seeds stay, so asking for those again reads its first verdict back), or,
    with `revalidate` False (`--no-run`), refused."""
    from harness.common.errors import UserError
    from harness.tuning import scoring, validation

    out = study_folder(root, protocol.name, seed)
    log = out.parent.parent / "tune.log"
    reused = finished(root, protocol.name, seed)
    if reused and validation_seeds and validated_on(out) != list(validation_seeds):
        if not revalidate:
            raise UserError(f"{out} was validated on seeds {validated_on(out)}, not {validation_seeds}: run "
                            "without --no-run to validate it on these, or give the seeds it used")
        say(f"<!-- {protocol.name}, sampler seed {seed}: validated again on seeds "
            f"{validation_seeds[0]}-{validation_seeds[-1]} (was {validated_on(out)}) -->")
        reused = False
    if not reused:
        cmd = [sys.executable, "-m", "harness.tune", study_file(protocol, root), "--study-name", "cartpole_dqn",
               "--results", str(out.parent.parent), "--sampler-seed", str(seed), "--no-ablation",
               "--no-full-budget"]
        if validation_seeds:
            cmd += ["--validation-seeds", ",".join(map(str, validation_seeds))]
        say(f"<!-- {protocol.name}, sampler seed {seed}: {' '.join(cmd[1:])} -->")
        out.parent.parent.mkdir(parents=True, exist_ok=True)
        with open(log, "a") as sink:  # a study resumed (validated again) keeps its first command's log above
            code = run_stoppably(cmd, sink)
        if code != 0:
            raise RuntimeError(f"{protocol.name} sampler seed {seed}: harness.tune exited {code}: "
                               f"{(log.read_text().strip().splitlines() or ['?'])[-1]} ({log})")
    cost = json.loads((out / "cost.json").read_text())
    v = validation.decode(scoring.read(out / "validation.json")).verdict
    if v is None:
        raise RuntimeError(f"{out}: validation has no tuned configuration beside the baseline")
    tuned, base = v.tuned, v.baseline
    if validation_seeds and list(tuned.seeds) != list(validation_seeds):  # the command did not validate them
        raise RuntimeError(f"{out} was validated on seeds {tuned.seeds}, not {validation_seeds} ({log})")
    # the verdict's own cost: a study that also ran the ablation (make run) counts everything but it
    stages = stage_walls(out)
    wall = None if stages is None else float(cost["total_seconds"]) - stages.get("ablation", 0.0)
    with_ablation = stages == {} and bool(cost.get("env_steps", {}).get("ablation"))  # no stage times recorded
    steps = {k: n for k, n in cost.get("env_steps", {}).items() if k != "ablation"}
    mine = stage_metas(out, "validation", list(tuned.seeds))
    if len(mine) != len(stage_metas(out, "validation")):  # validated again on other seeds: this verdict's runs
        steps["validation"] = sum(int(m.get("timesteps") or 0) for m in mine)
    return Outcome(protocol.name, seed, v.answer, v.sentence("the objective"), tuned.mean, tuned.ci, tuned.trial,
                   base.mean, base.ci, v.difference, tuned.seeds, wall, int(sum(steps.values())), reused,
                   run_cpu_seconds(out, validation_seeds=list(tuned.seeds)), with_ablation)


def run_stoppably(cmd: list[str], sink: Any) -> int:
    """Run a command to its end, its output into `sink`, and return its exit status (see `run_process`)."""
    return run_process(cmd, sink)[0]


_LIVE: set[subprocess.Popen] = set()
_LIVE_LOCK = threading.Lock()
STOP_GRACE = 120.0


def run_process(cmd: list[str], sink: Any, tick: tuple[float, Callable[[], None]] | None = None,
                env: dict[str, str] | None = None) -> tuple[int, float]:
    """Run a command to its end, its output into `sink`: its exit status and the CPU seconds it and its children
    used (its own rusage, so that processes running beside it in other threads are not counted). Interrupted
    (Ctrl-C, SIGTERM), it is asked to stop the way a user would (SIGTERM: a harness command marks its runs
    interrupted and stops its own workers) and waited for, rather than SIGKILLed as subprocess.run does, which
    would leave its worker processes running. Safe to call from several threads at once; `stop_running` stops
    every command still running. `tick = (seconds, call)` calls `call()` every `seconds` while it runs (a progress
    line; an error in it is the line's, not the command's); `env`, the command's environment (default: ours)."""
    proc = subprocess.Popen(cmd, cwd=PROJECT_ROOT, stdout=sink, stderr=subprocess.STDOUT, env=env)
    with _LIVE_LOCK:
        _LIVE.add(proc)
    try:
        if tick is None:
            return _reap(proc, None)
        every, call = tick
        while True:
            try:
                return _reap(proc, every)
            except TimeoutError:
                try:
                    call()
                except Exception as exc:  # noqa: BLE001 - a progress line must not stop the command
                    print(f"  (progress line failed: {type(exc).__name__}: {exc})", flush=True)
    except KeyboardInterrupt as stop:
        raise Interrupted(_terminate(proc)) from stop
    finally:
        with _LIVE_LOCK:
            _LIVE.discard(proc)


class Interrupted(KeyboardInterrupt):
    """The KeyboardInterrupt of an interrupted `run_process`, carrying the CPU seconds the command had used."""

    def __init__(self, cpu_seconds: float):
        super().__init__()
        self.cpu_seconds = cpu_seconds


def _reap(proc: subprocess.Popen, timeout: float | None) -> tuple[int, float]:
    """Wait for `proc` (at most `timeout` seconds; TimeoutError after) and return its status and CPU seconds."""
    deadline = None if timeout is None else time.monotonic() + timeout
    while True:
        pid, status, usage = os.wait4(proc.pid, 0 if deadline is None else os.WNOHANG)
        if pid == proc.pid:
            proc.returncode = os.waitstatus_to_exitcode(status)
            return proc.returncode, usage.ru_utime + usage.ru_stime
        if deadline is not None and time.monotonic() > deadline:
            raise TimeoutError(proc.pid)
        time.sleep(0.1)


def _terminate(proc: subprocess.Popen) -> float:
    """SIGTERM, then SIGKILL after STOP_GRACE seconds; reaps `proc` (called by the thread that started it) and
    returns the CPU seconds it used."""
    _signal(proc, signal.SIGTERM)
    try:
        return _reap(proc, STOP_GRACE)[1]
    except TimeoutError:
        _signal(proc, signal.SIGKILL)
        return _reap(proc, None)[1]


def _signal(proc: subprocess.Popen, sig: int) -> None:
    """os.kill, not Popen.send_signal: that polls first, and would reap the process under its own thread's wait."""
    if proc.returncode is None:
        try:
            os.kill(proc.pid, sig)
        except ProcessLookupError:
            pass


def stop_running() -> None:
    """Ask every command `run_process` is running in another thread to stop (SIGTERM; SIGKILL after STOP_GRACE
    seconds), and wait until their threads have reaped them."""
    with _LIVE_LOCK:
        live = list(_LIVE)
    for proc in live:
        _signal(proc, signal.SIGTERM)
    deadline = time.monotonic() + STOP_GRACE
    while time.monotonic() < deadline:
        with _LIVE_LOCK:
            if not _LIVE & set(live):
                return
        time.sleep(0.1)
    for proc in live:
        _signal(proc, signal.SIGKILL)


def power_section(seeds: list[int], protocols: list[str], root: Path, emit: Emit, run: bool = True,
                  validation_seeds: list[int] | None = None) -> list[Outcome]:
    """The table: per protocol and sampler seed, the verdict, both validated scores, the difference with its CI,
    wall time and env steps; then per protocol how often tuning helped and the goal was met. `run=False` reads
    back the finished studies only and says which were not run."""
    _emit_power_heading(protocols, emit)
    done: dict[tuple[str, int], Outcome] = {}
    for seed in seeds:  # sampler seed by sampler seed, so that an interrupted bench leaves whole pairs behind
        for name in protocols:
            if run or finished(root, name, seed):
                done[name, seed] = run_protocol(PROTOCOLS[name], seed, root, say=lambda line: print(line, flush=True),
                                                validation_seeds=validation_seeds, revalidate=run)
    rows = []
    not_run: dict[str, list[int]] = {}
    for name in protocols:
        for seed in seeds:
            if (name, seed) not in done:
                not_run.setdefault(name, []).append(seed)  # said once under the table, not as a row a seed
                continue
            rows.append(done[name, seed])
            emit(_power_row(done[name, seed]))
    emit("")
    for name, missing in not_run.items():
        emit(not_run_line(name, missing, root))
    for name in protocols:
        emit(_protocol_summary(name, [o for o in rows if o.protocol == name]))
    for line in paired_lines(rows, protocols):
        emit(line)
    return rows


def _emit_power_heading(protocols: list[str], emit: Emit) -> None:
    emit("## Tuning power: make run's protocol, once per sampler seed (harness.perf tuning-power)")
    emit("")
    emit("Each row is a fresh `harness.tune cartpole_dqn` study (trials, race, validation; no ablation: it does not "
         "change the verdict) with that sampler seed; *tuned* and *baseline* are the validated scores (the "
         "objective: mean of the last evaluations at 20,000 steps) on the validation seeds (the study file's, or "
         "--validation-seeds), each with its 95% bootstrap CI; *difference*: tuned minus baseline with Welch's 95% "
         "CI, the verdict's. "
         f"Goal: the verdict is \"tuning helped\" (that CI above 0) and the tuned score >= {GOAL_SCORE:g}, "
         "for every sampler seed. Wall: the command's own on this machine (2 workers), trials to report, the "
         "ablation's share left out where a study ran one; env steps likewise (trials, race, validation). *Runs' "
         "CPU*: the CPU seconds of those runs (each run's own clock), which other work on the machine does not "
         "inflate; on 2 idle cores the stages take at least half of it in wall time.")
    emit("")
    for name in protocols:
        emit(f"- {name}: {PROTOCOLS[name].about}")
    emit("")
    emit("| protocol | sampler seed | verdict | tuned (trial) [95% CI] | baseline [95% CI] | difference [95% CI] | "
         "validation seeds | wall | runs' CPU | env steps | goal met |")
    emit("|---|---|---|---|---|---|---|---|---|---|---|")


def _power_row(o: Outcome) -> str:
    d, lo, hi = o.difference
    words = {"better": "tuning helped", "worse": "tuning did not help (worse)",
             "no evidence of a difference": "no evidence"}[o.answer]
    wall = (f"{minutes(o.wall_seconds)}{' (reused)' if o.reused else ''}"
            f"{', ablation included' if o.wall_has_ablation else ''}")
    return (f"| {o.protocol} | {o.sampler_seed} | {words} | {o.tuned:.1f} ({o.tuned_trial}) [{o.tuned_ci[0]:.1f}, "
            f"{o.tuned_ci[1]:.1f}] | {o.baseline:.1f} [{o.baseline_ci[0]:.1f}, {o.baseline_ci[1]:.1f}] | "
            f"{d:+.1f} [{lo:+.1f}, {hi:+.1f}] | {o.seeds[0]}-{o.seeds[-1]} | {wall} | {o.cpu_seconds / 60:.1f} min | "
            f"{o.env_steps:,} | {'yes' if o.meets_goal else 'no'} |")


def _protocol_summary(name: str, mine: list[Outcome]) -> str:
    """How often one protocol's studies said "tuning helped" and met the goal, and what a study cost."""
    from harness.reports.stats import rate_ci

    if not mine:  # nothing to count or average (it said "0 of 0 ... a mean wall of 0.0 min")
        return f"- {name}: no finished study at these sampler seeds"
    helped = sum(o.answer == "better" for o in mine)
    goal = sum(o.meets_goal for o in mine)
    walls = [o.wall_seconds for o in mine if o.wall_seconds is not None]
    wall = (f"{sum(walls) / len(walls) / 60:.1f} min" + (f" (of the {len(walls)} known)" if len(walls) < len(mine)
                                                       else "")) if walls else "not known"
    cpu = sum(o.cpu_seconds for o in mine) / len(mine)
    lo, hi = rate_ci(helped, len(mine))
    rate = f" (exact 95% CI of the rate [{lo:.2f}, {hi:.2f}])"
    return (f"- {name}: tuning helped in {helped} of {len(mine)} sampler seeds{rate}, the goal met in {goal} of "
            f"{len(mine)}; per study a mean wall of {wall} and {cpu / 60:.1f} min of the runs' CPU.")


def paired_lines(rows: list[Outcome], protocols: list[str]) -> list[str]:
    """Each protocol against the first, paired by sampler seed (the same seeds, validation seeds and baseline runs):
    the mean difference of the tuned scores with a paired t 95% CI over the sampler seeds both have, and on how
    many of them it was higher. A protocol is one factor; its sampler seeds are the replicates."""
    from scipy import stats

    first = {o.sampler_seed: o for o in rows if o.protocol == protocols[0]}
    lines = []
    for name in protocols[1:]:
        pairs = [(o, first[o.sampler_seed]) for o in rows if o.protocol == name and o.sampler_seed in first]
        if len(pairs) < 2:
            continue
        diffs = [o.tuned - ref.tuned for o, ref in pairs]
        mean = sum(diffs) / len(diffs)
        ci = stats.ttest_rel([o.tuned for o, _ in pairs], [r.tuned for _, r in pairs]).confidence_interval(0.95)
        seeds = fmt.seeds([o.sampler_seed for o, _ in pairs])
        same = sum(d == 0 for d in diffs)
        lines.append(f"- {name} minus {protocols[0]}, the tuned scores paired by sampler seed ({seeds}): "
                     f"{mean:+.1f} [{ci.low:+.1f}, {ci.high:+.1f}] (paired t, 95%); higher at "
                     f"{sum(d > 0 for d in diffs)} of {len(diffs)}" + (f", the same score at {same}" if same else "")
                     + ".")
    return lines
