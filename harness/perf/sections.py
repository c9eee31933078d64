"""The sections of `harness.perf`: each measures one performance figure and emits its markdown lines (see
harness/bench.py for what each section measures and how). Training is timed in fresh processes
(harness.perf.probes), beside the plain SB3 script (harness.perf.plain_sb3)."""
from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from harness.common.paths import PROJECT_ROOT

Emit = Callable[[str], None]


def _fps(cmd: list[str]) -> float:
    out = subprocess.run(cmd, cwd=PROJECT_ROOT, capture_output=True, text=True, check=True).stdout
    return float(next(line for line in out.splitlines() if line.startswith("fps")).split()[1])


ENV_IDS = ["FrozenLake-v1", "course/Rooms-v0", "course/GridWorld-v0", "course/Bandit-v0",
           "course/RecyclingRobot-v0", "course/Knapsack-v0", "course/MountainCarTabular-v0"]


def env_steps_per_second(env_id: str, steps: int = 20_000, seed: int = 0) -> float:


    import gymnasium as gym

    import envs  # noqa: F401

    env = gym.make(env_id)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(steps)]
    start = time.perf_counter()
    for a in actions:
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - start)


def _tune(results: str, *extra: str, study: str = "cartpole_dqn", storage: Any = None) -> dict[str, Any]:

    import tomllib

    import optuna
    from optuna.trial import TrialState

    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "harness.tune", "cartpole_dqn", "--results", results, *extra],
                   cwd=PROJECT_ROOT, check=True, capture_output=True, text=True)
    wall = time.perf_counter() - start
    study_dir = Path(results) / "studies" / study
    if storage is None:
        storage = optuna.storages.JournalStorage(
            optuna.storages.journal.JournalFileBackend(str(study_dir / "journal.log")))
    loaded = optuna.load_study(study_name=study, storage=storage)
    finished = [t for t in loaded.trials if t.state in (TrialState.COMPLETE, TrialState.PRUNED)]
    steps = sum(json.loads(p.read_text())["timesteps"] for p in (study_dir / "trials").glob("*/seed_*/meta.json"))
    ends = [t.datetime_complete for t in finished if t.datetime_complete is not None]
    starts = [t.datetime_start for t in finished if t.datetime_start is not None]
    span = (max(ends) - min(starts)).total_seconds()
    best_file = study_dir / "best.toml"
    best = tomllib.loads(best_file.read_text())["validation"] if best_file.is_file() else {"score": None, "ci95": None}
    return {"wall": wall, "trials": len(finished), "pruned": sum(t.state == TrialState.PRUNED for t in finished),
            "steps": steps, "trials_per_hour": len(finished) / span * 3600, "best": best["score"],
            "ci": best["ci95"]}


def storage_overhead_ms(storage: Any, n_trials: int = 100) -> float:
    """Milliseconds per trial spent in the storage: a study whose objective only samples the cartpole_dqn space
    and reports 5 intermediate values."""


    import optuna

    from harness.experiment.files import load_experiment_file
    from harness.tuning.space import parse_space, sample

    _, others = load_experiment_file("cartpole_dqn")
    params = parse_space(others["search"])
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(storage=storage, sampler=optuna.samplers.RandomSampler(seed=0))

    def objective(trial):
        sample(trial, params)
        for step in range(5):
            trial.report(float(step), step)
        return 0.0

    start = time.perf_counter()
    study.optimize(objective, n_trials=n_trials)
    return (time.perf_counter() - start) / n_trials * 1000


def storage_section(pg_url: str | None, emit: Emit) -> None:
    import optuna

    from harness.perf import pgtemp
    from harness.tuning.storage import rdb_storage, redact

    server = None
    if pg_url is None:
        server = pgtemp.start()
        pg_url = server.url()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            journal = optuna.storages.JournalStorage(optuna.storages.journal.JournalFileBackend(f"{tmp}/j.log"))
            rows = {"embedded journal file": storage_overhead_ms(journal),
                    "PostgreSQL": storage_overhead_ms(rdb_storage(pg_url))}
        for line in ["## Storage (PostgreSQL " + redact(pg_url) + " against the embedded journal file)", "",
                     "| storage | overhead per trial, ms (100 trials, no training) |", "|---|---|"]:
            emit(line)
        for name, ms in rows.items():
            emit(f"| {name} | {ms:.1f} |")
        emit("")
        tiny = ["--trials", "8", "--timesteps", "2000", "--set", "eval_freq=500", "--seeds-per-trial", "3",
                "--pruner", "none", "--top-k", "0"]
        for line in ["| storage | workers | trials/hour (8 trials of 2,000 steps x 3 seeds) |", "|---|---|---|"]:
            emit(line)
        for name, url in [("embedded journal file", None), ("PostgreSQL", pg_url)]:
            for workers in (1, 2):
                study = "cartpole_dqn" if url is None else f"bench_storage_{workers}_{os.getpid()}"
                extra = [] if url is None else ["--storage", url, "--study-name", study]
                with tempfile.TemporaryDirectory() as tmp:
                    r = _tune(tmp, *tiny, "--workers", str(workers), *extra, study=study, storage=url)
                emit(f"| {name} | {workers} | {r['trials_per_hour']:.0f} |")
        emit("")
    finally:
        if server is not None:
            server.stop()


def tuning(trials: int, timesteps: int, emit: Emit) -> None:
    # an evaluation every 2,000 steps, so the pruner has steps after the warm-up (learning_starts + one evaluation)
    common = ["--trials", str(trials), "--timesteps", str(timesteps), "--top-k", "1", "--set", "eval_freq=2000",
              "--no-full-budget", "--no-ablation"]
    for line in ["## Tuning (harness.tune cartpole_dqn, "
                 f"{trials} trials of {timesteps:,} steps x 3 seeds, an evaluation every 2,000 steps, TPE seed 0)", "",
                 "| setting | finished trials (pruned) | env steps spent | wall s | trials/hour | validated best [95% CI], seeds 0-4 |",
                 "|---|---|---|---|---|---|"]:
        emit(line)
    for label, extra in [("median pruner, 2 workers", ["--pruner", "median", "--workers", "2"]),
                         ("no pruner, 2 workers", ["--pruner", "none", "--workers", "2"]),
                         ("no pruner, 1 worker", ["--pruner", "none", "--workers", "1"])]:
        with tempfile.TemporaryDirectory() as tmp:
            r = _tune(tmp, *common, *extra)
        emit(f"| {label} | {r['trials']} ({r['pruned']}) | {r['steps']:,} | {r['wall']:.0f} | "
             f"{r['trials_per_hour']:.0f} | {r['best']:.1f} [{r['ci'][0]:.1f}, {r['ci'][1]:.1f}] |")


def study_section(study_dir: Path, emit: Emit) -> None:
    """What a finished study (e.g. `make run`'s) cost and found: env steps by stage, wall time, the baseline
    against the best tuned configuration on the validation seeds (and at the study file's budget)."""
    from harness.tuning import scoring, validation
    from harness.tuning.pipeline import env_steps

    if not (study_dir / "validation.json").is_file():
        emit(f"## A finished study: none in {study_dir} (no validation.json; run python -m harness.tune first)")
        return
    cost_file = study_dir / "cost.json"
    cost = json.loads(cost_file.read_text()) if cost_file.is_file() else {}
    steps = cost.get("env_steps") or env_steps(study_dir)  # cost.json: counted when the run folders were there
    found = validation.decode(scoring.read(study_dir / "validation.json"))
    emit(f"## A finished study: {study_dir.name} ({study_dir})")
    emit("")
    emit("| trials and race | validation | ablation | all stages | wall: tuning | wall: all | workers |")
    emit("|---|---|---|---|---|---|---|")

    def wall(key: str) -> str:
        return f"{cost[key] / 60:.1f} min" if key in cost else "not recorded"

    emit(f"| {steps['trials'] + steps.get('race', 0):,} | {steps['validation']:,} | {steps['ablation']:,} | "
         f"{sum(steps.values()):,} env steps "
         f"| {wall('tuning_seconds')} | {wall('total_seconds')} | {cost.get('workers', '')} |")
    emit("")
    for said in (found.verdict, found.full_verdict):
        if said is not None:
            tuned, base = said.tuned, said.baseline
            emit(f"- {said.sentence('the objective')}")
            emit(f"  baseline {base.mean:.1f} [{base.ci[0]:.1f}, {base.ci[1]:.1f}]; tuned (trial {tuned.trial}) "
                 f"{tuned.mean:.1f} [{tuned.ci[0]:.1f}, {tuned.ci[1]:.1f}]; final evaluations: baseline "
                 f"{sum(base.final) / max(len(base.final), 1):.1f}, tuned {sum(tuned.final) / max(len(tuned.final), 1):.1f}")


SOLVED = 475.0


def time_to_solve(study: str, seed: int) -> dict[str, Any]:
    """One fresh process: seconds to the first evaluation >= 475, whether the run stayed solved, and where the rest
    of the process's time went (start-up before run(), setup, learning, evaluations, final evaluation, save)."""
    launched = time.time()
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run([sys.executable, "-m", "harness.perf.probes", "solve", study, str(seed), tmp],
                             cwd=PROJECT_ROOT,
                             capture_output=True, text=True, check=True).stdout
    process = time.time() - launched
    r = json.loads(next(line for line in out.splitlines() if line.startswith("solve"))[len("solve"):])
    hit = next((i for i, (_, ret, _) in enumerate(r["evals"]) if ret >= SOLVED), None)
    return {"study": study, "seed": seed, "seconds": r["evals"][hit][2] if hit is not None else None,
            "steps": r["evals"][hit][0] if hit is not None else None, "wall": r["wall"], "final": r["final"],
            "stayed": hit is not None and all(ret >= SOLVED for _, ret, _ in r["evals"][hit:]) and r["final"] >= SOLVED,
            "startup": r["started_at"] - launched, "process": process, "exit": launched + process - r["ended_at"],
            **{k: r[k] for k in ("setup_seconds", "learn_seconds", "eval_seconds", "final_eval_seconds",
                                 "save_seconds")}}


def solve_section(studies: list[str], emit: Emit, seeds: range = range(5), repeats: int = 1) -> None:
    """Every study on seeds 0-4, `repeats` times, alternating (study A seed 0, study B seed 0, ...) so drift hits
    both alike. A run's env steps to solve are the same every time (it is determined by experiment and seed); its
    seconds are not, so each seed's seconds are the median over the repeats."""
    runs: dict[str, dict[int, list[dict[str, Any]]]] = {s: {seed: [] for seed in seeds} for s in studies}
    for _ in range(repeats):
        for seed in seeds:
            for study in studies:
                runs[study][seed].append(time_to_solve(study, seed))
    per_seed = _solve_runs_table(runs, emit, repeats)
    medians = _solve_summary_table(per_seed, emit)
    if len(studies) >= 2 and studies[0] in medians:
        emit("")
        base = studies[0]
        for study in studies[1:]:
            if study not in medians:
                continue
            line = (f"{study}'s median is {medians[study] / medians[base]:.2f} of {base}'s "
                    f"({medians[study]:.1f} s vs {medians[base]:.1f} s; goal <= 0.5)")
            each = [_median_ratio(runs, study, base, i) for i in range(repeats)]
            if repeats > 1 and all(x is not None for x in each):
                line += "; in each repeat on its own: " + ", ".join(f"{x:.2f}" for x in each)
            emit(line + ".")


def _solve_runs_table(runs: dict[str, dict[int, list[dict[str, Any]]]], emit: Emit,
                      repeats: int) -> dict[str, list[dict[str, Any]]]:
    """A row per (study, seed): the median over the repeats. Returns the rows by study."""
    emit(f"## Seconds to solve CartPole-v1 (first evaluation >= {SOLVED:g}, evaluations included)")
    emit("")
    emit("Each run is a fresh process with one torch thread and nothing else running; seconds count from the start "
         "of run() (the process's start-up before it is its own column). *Stayed*: every later evaluation and the "
         f"final one >= 475, to the end of the budget. Every (study, seed) ran {repeats} time(s); a row gives the "
         "median over them (seconds to solve: each time in brackets).")
    emit("")
    emit("| study | seed | seconds to solve | env steps then | stayed | final return | start-up s | setup s | "
         "learn s (of it evaluating) | final eval s | save s | whole process s |")
    emit("|---|---|---|---|---|---|---|---|---|---|---|---|")
    per_seed: dict[str, list[dict[str, Any]]] = {s: [] for s in runs}
    for study in runs:
        for seed, rs in runs[study].items():
            times = [r["seconds"] for r in rs if r["seconds"] is not None]
            med = {k: statistics.median(r[k] for r in rs)
                   for k in ("startup", "setup_seconds", "learn_seconds", "eval_seconds", "final_eval_seconds",
                             "save_seconds", "process")}
            row = {**rs[0], **med, "seconds": statistics.median(times) if len(times) == len(rs) else None,
                   "each": times}
            per_seed[study].append(row)
            secs = f"{row['seconds']:.1f}" if row["seconds"] is not None else "never"
            if repeats > 1 and row["seconds"] is not None:
                secs += " (" + ", ".join(f"{t:.1f}" for t in times) + ")"
            steps = f"{row['steps']:,}" if row["steps"] is not None else "-"
            emit(f"| {study} | {seed} | {secs} | {steps} | {'yes' if row['stayed'] else 'no'} | {row['final']:.1f} | "
                 f"{row['startup']:.1f} | {row['setup_seconds']:.1f} | {row['learn_seconds']:.1f} "
                 f"({row['eval_seconds']:.1f}) | {row['final_eval_seconds']:.2f} | {row['save_seconds']:.3f} | "
                 f"{row['process']:.1f} |")
    emit("")
    return per_seed


def _solve_summary_table(per_seed: dict[str, list[dict[str, Any]]], emit: Emit) -> dict[str, float]:
    """A row per study: how many seeds solved and stayed, the median seconds and steps. Returns the medians."""
    emit("| study | solved | stayed solved | median s to solve (range) | median env steps to solve | "
         "evaluating / learning | start-up s (median) |")
    emit("|---|---|---|---|---|---|---|")
    medians = {}
    for study, rs in per_seed.items():
        solved = [r for r in rs if r["seconds"] is not None]
        ratio = statistics.median(r["eval_seconds"] / r["learn_seconds"] for r in rs)
        startup = statistics.median(r["startup"] for r in rs)
        if solved:
            times = [float(r["seconds"]) for r in solved]
            medians[study] = statistics.median(times)
            when = f"{medians[study]:.1f} ({min(times):.1f}-{max(times):.1f})"
            steps = f"{statistics.median(r['steps'] for r in solved):,.0f}"
        else:
            when, steps = "never", "-"
        emit(f"| {study} | {len(solved)} of {len(rs)} | {sum(r['stayed'] for r in rs)} of {len(rs)} | {when} | {steps} "
             f"| {ratio:.2f} | {startup:.1f} |")
    return medians


def _median_ratio(runs: dict[str, dict[int, list[dict[str, Any]]]], study: str, base: str, i: int) -> float | None:
    """Repeat i's median seconds to solve of `study` over `base`'s (None when a seed did not solve)."""
    def median(name: str) -> float | None:
        times = [rs[i]["seconds"] for rs in runs[name].values()]
        return statistics.median(times) if all(t is not None for t in times) else None

    a, b = median(study), median(base)
    return a / b if a is not None and b else None


def smoke_wall(workers: int) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, "-m", "harness.benchmark", "smoke", "--workers", str(workers), "--results",
                        tmp, "--no-leaderboard"], cwd=PROJECT_ROOT, capture_output=True, text=True, check=True)
        (record,) = Path(tmp).glob("**/benchmarks/smoke.json")
        return float(json.loads(record.read_text())["wall_seconds"])


def parallel_section(repeats: int, emit: Emit) -> None:
    walls: dict[int, list[float]] = {1: [], 2: []}
    for _ in range(repeats):
        for w in walls:
            walls[w].append(smoke_wall(w))
    one, two = statistics.median(walls[1]), statistics.median(walls[2])
    emit("## Parallel efficiency (harness.benchmark smoke, wall seconds)")
    emit("")
    emit("| workers | wall s (median) | runs |")
    emit("|---|---|---|")
    for w, xs in walls.items():
        emit(f"| {w} | {statistics.median(xs):.1f} | {', '.join(f'{x:.1f}' for x in xs)} |")
    emit("")
    emit(f"Speed-up with 2 workers {one / two:.2f}x, parallel efficiency {one / two / 2:.2f}.")


def smoke_record(*extra: str) -> dict[str, Any]:
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, "-m", "harness.benchmark", "smoke", "--results", tmp, "--no-leaderboard",
                        *extra], cwd=PROJECT_ROOT, capture_output=True, text=True, check=True)
        (record,) = Path(tmp).glob("**/benchmarks/smoke.json")
        return json.loads(record.read_text())


def cluster_section(repeats: int, emit: Emit) -> None:
    from harness.perf import dasktemp

    rows: dict[str, list[dict[str, float]]] = {"local pool, 2 workers": [], "Dask, 2 workers on loopback": []}
    cluster = dasktemp.start(2)
    try:
        for _ in range(repeats):
            for label, extra in (("local pool, 2 workers", ["--workers", "2"]),
                                 ("Dask, 2 workers on loopback", ["--cluster", cluster.address])):
                r = smoke_record(*extra)
                jobs = [j for j in r["jobs"] if j["status"] == "trained"]
                own = sum(j["wall_seconds"] for j in jobs)
                rows[label].append({"wall": r["wall_seconds"], "runs": len(jobs),
                                    "overhead": (2 * r["wall_seconds"] - own) / max(len(jobs), 1),
                                    "bytes": sum(j.get("bytes_shipped", 0) for j in jobs) / max(len(jobs), 1)})
    finally:
        cluster.stop()
    emit("## Suites on Dask (harness.benchmark smoke: local pool against a 2-worker loopback cluster)")
    emit("")
    emit("| pool | wall s (median) | runs | overhead per run, s (median) | bytes shipped per run | walls |")
    emit("|---|---|---|---|---|---|")
    for label, rs in rows.items():
        emit(f"| {label} | {statistics.median(r['wall'] for r in rs):.1f} | {rs[0]['runs']} | "
             f"{statistics.median(r['overhead'] for r in rs):.2f} | "
             f"{statistics.median(r['bytes'] for r in rs):,.0f} | {', '.join(format(r['wall'], '.1f') for r in rs)} |")
    emit("")
    emit("Overhead per run: (2 x wall - the sum of the runs' own wall seconds) / runs: a fresh process per run "
         "(interpreter, torch, SB3) for the pool; scheduling, pickling and writing the files home for Dask, whose "
         "workers start once. The cluster here shares this machine's 2 cores with the client.")


def overhead(algo: str, repeats: int, seed: int = 0) -> dict[str, Any]:
    harness_fps, plain_fps = [], []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            harness_fps.append(_fps([sys.executable, "-m", "harness.perf.probes", "fps", f"cartpole_{algo}", str(seed),
                                      tmp]))
        plain_fps.append(_fps([sys.executable, "-m", "harness.perf.plain_sb3", algo, str(seed)]))
    h, p = statistics.median(harness_fps), statistics.median(plain_fps)
    return {"algo": algo, "harness_fps": harness_fps, "plain_fps": plain_fps, "harness_median": h,
            "plain_median": p, "ratio": h / p}


def smallruns_section(seeds: str, emit: Emit) -> None:
    """The testbed suite in a scratch folder: how fast small runs go through the batched pool."""
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "harness.benchmark", "testbed", "--seeds", seeds, "--results", tmp,
                        "--no-leaderboard"], cwd=PROJECT_ROOT, capture_output=True, text=True, check=True)
        wall = time.perf_counter() - start
        (record_path,) = Path(tmp).glob("**/benchmarks/testbed.json")
        record = json.loads(record_path.read_text())
        metas = [json.loads(p.read_text()) for p in Path(tmp).glob("**/runs/*/*/seed_*/meta.json")]
    runs = len(metas)
    workers = int(record["workers"])
    suite_wall = float(record["wall_seconds"])
    mean = {k: statistics.fmean(m[k] for m in metas)
            for k in ("wall_seconds", "setup_seconds", "learn_seconds", "final_eval_seconds", "save_seconds")}
    emit(f"## Small runs: the testbed suite, seeds {seeds} ({runs} runs, {workers} workers, batched)")
    emit("")
    emit("| runs | command wall s | of it the suite | runs per second | run wall, ms (mean) | of it setup | "
         "learning | final evaluation | model save | overhead per run, ms |")
    emit("|---|---|---|---|---|---|---|---|---|---|")
    overhead_ms = (suite_wall * workers / runs - mean["learn_seconds"]) * 1000
    ms = {k: v * 1000 for k, v in mean.items()}
    emit(f"| {runs} | {wall:.1f} | {suite_wall:.1f} | {runs / suite_wall:.1f} | {ms['wall_seconds']:.1f} | "
         f"{ms['setup_seconds']:.1f} | {ms['learn_seconds']:.1f} | {ms['final_eval_seconds']:.1f} | "
         f"{ms['save_seconds']:.1f} | {overhead_ms:.1f} |")
    emit("")
    emit("*Command wall*: the whole `harness.benchmark testbed` command (interpreter and imports, the runs, the figure "
         "from every run's steps.npz). *Of it the suite*: the runs alone (the suite record's wall). *Overhead per "
         "run* = the suite's wall x workers / runs - the mean learn time: everything a run costs but its 1000 steps "
         "of learning (envs and agent built, the final evaluation, the run folder's files and its one filesystem "
         "sync, the pool handing out batches). Goals: the full testbed (6000 runs) <= 120 s, overhead <= 20 ms.")
    if runs < 6000:
        emit(f"At this rate the full testbed's 6000 runs take about {6000 / (runs / suite_wall):.0f} s.")


def reports_section(emit: Emit) -> None:
    """harness.leaderboard's wall time as the testbed's run folders are added to the published ones."""
    import shutil

    from harness.common.paths import PUBLISHED_DIR, WORKSPACE_DIR

    testbed = next((found for root in (WORKSPACE_DIR, PUBLISHED_DIR)
                    if (found := sorted((root / "testbed" / "runs").glob("*/*/seed_*")))), [])
    published = PUBLISHED_DIR / "runs"
    emit("## Reports at scale (harness.leaderboard over the published runs plus the testbed's)")
    emit("")
    if not testbed:
        emit("No testbed runs in results/testbed/ or results/published/testbed/ (run `python -m harness.benchmark "
             "testbed` first).")
        return
    emit("| run folders | wall s | s per 1000 runs |")
    emit("|---|---|---|")
    base = len(list(published.glob("*/*/seed_*")))
    for extra in (0, 1500, 3000, 6000):
        if extra > len(testbed):
            break
        with tempfile.TemporaryDirectory() as tmp:
            shutil.copytree(published, Path(tmp) / "runs")
            for path in testbed[:extra]:
                shutil.copytree(path, Path(tmp) / "runs" / path.relative_to(path.parents[2]))
            start = time.perf_counter()
            subprocess.run([sys.executable, "-m", "harness.leaderboard", "--results", tmp], cwd=PROJECT_ROOT,
                           capture_output=True, text=True, check=True)
            wall = time.perf_counter() - start
        emit(f"| {base + extra:,} | {wall:.1f} | {wall / (base + extra) * 1000:.1f} |")
    emit("")
    emit("Goal: <= 60 s with the testbed's 6000 runs.")


@dataclass(frozen=True)
class Context:
    """What `python -m harness.perf` was asked, checked once (harness.perf.command): each section reads the
    fields it needs."""

    repeats: int = 3
    pg_url: str | None = None
    tune_trials: int = 12
    tune_timesteps: int = 10_000
    solve_study: str = "cartpole_ppo,cartpole_ppo_fast"
    study_dir: Path | None = None
    testbed_seeds: str = "0-1999"
    sampler_seeds: list[int] = field(default_factory=lambda: [0, 1, 2])
    protocols: list[str] | None = None
    """--protocols as given, or None when it was not (each section has its own default)."""
    power_dir: Path = PROJECT_ROOT / "results" / "tuning-power"
    power_run: bool = True
    zoo: Any = None
    validation_seeds: list[int] | None = None
    tuners: Any = None
    workers: int = 2
    dimension: str = "train_freq,gradient_steps"
    racing_seeds: int = 6


def _overhead_section(c: Context, emit: Emit) -> None:
    for line in ["## Harness overhead (CartPole-v1, training FPS, one torch thread, evaluation off)", "",
                 "| algo | harness FPS (median) | plain SB3 FPS (median) | ratio | runs per side |",
                 "|---|---|---|---|---|"]:
        emit(line)
    for algo in ("dqn", "ppo"):
        r = overhead(algo, c.repeats)
        emit(f"| {algo} | {r['harness_median']:.0f} | {r['plain_median']:.0f} | {r['ratio']:.3f} | {c.repeats} |")


def _envsteps_section(c: Context, emit: Emit) -> None:
    for line in ["## Raw env steps per second (random actions, gym.make wrappers included)", "",
                 "| env | steps/s (median) | relative to FrozenLake-v1 |", "|---|---|---|"]:
        emit(line)
    rates = {e: statistics.median(env_steps_per_second(e) for _ in range(c.repeats)) for e in ENV_IDS}
    for env_id, rate in rates.items():
        emit(f"| {env_id} | {rate:,.0f} | {rate / rates['FrozenLake-v1']:.2f} |")


def _startup(c: Context, emit: Emit) -> None:
    from harness.perf.startup import startup_section

    startup_section(c.repeats, emit)


def _tuning_power(c: Context, emit: Emit) -> None:
    from harness.perf.power import power_section

    power_section(c.sampler_seeds, c.protocols or ["current", "round2"], c.power_dir, emit, run=c.power_run,
                  validation_seeds=c.validation_seeds)


def _race_rules(c: Context, emit: Emit) -> None:
    from harness.perf.race_rules import race_rules_section

    race_rules_section(c.sampler_seeds, c.power_dir, emit, workers=c.workers, run=c.power_run,
                       protocol=(c.protocols or ["current"])[0])


def _race_shape(c: Context, emit: Emit) -> None:
    from harness.perf.race_shape import race_shape_section

    if c.protocols and c.protocols != ["current"]:
        from harness.common.errors import UserError

        raise UserError(f"race-shape reads protocol current's studies only, got --protocols {','.join(c.protocols)}")
    race_shape_section(c.sampler_seeds, c.power_dir, emit, workers=c.workers, run=c.power_run, n=c.racing_seeds)


def _trial_mix(c: Context, emit: Emit) -> None:
    from harness.perf.trial_mix import trial_mix_section

    trial_mix_section(c.sampler_seeds, c.power_dir, emit, protocol=c.protocols or ["current"], dimension=c.dimension)


def _zoo(c: Context, emit: Emit) -> None:
    from harness.perf.zoo import zoo_section

    zoo_section(c.zoo, emit)


def _verdict_ci(c: Context, emit: Emit) -> None:
    from harness.perf.verdict_ci import verdict_ci_section

    verdict_ci_section(emit, repeats=c.repeats)


def _compare_rule(c: Context, emit: Emit) -> None:
    from harness.perf.verdict_ci import compare_rule_section

    compare_rule_section(emit, repeats=c.repeats)


def _p_improvement_ci(c: Context, emit: Emit) -> None:
    from harness.perf.p_improvement import p_improvement_section

    p_improvement_section(emit, repeats=c.repeats)


def _interrupts(c: Context, emit: Emit) -> None:
    from harness.perf.interrupts import interrupts_section

    interrupts_section(c.repeats, emit)


def _tuners(c: Context, emit: Emit) -> None:
    from harness.perf.tuners import tuners_section

    tuners_section(c.tuners, emit)


SECTIONS: dict[str, Callable[[Context, Emit], None]] = {
    "overhead": _overhead_section,
    "startup": _startup,
    "envsteps": _envsteps_section,
    "storage": lambda c, emit: storage_section(c.pg_url, emit),
    "tuning": lambda c, emit: tuning(c.tune_trials, c.tune_timesteps, emit),
    "solve": lambda c, emit: solve_section([s.strip() for s in c.solve_study.split(",") if s.strip()], emit,
                                           repeats=c.repeats),
    "parallel": lambda c, emit: parallel_section(c.repeats, emit),
    "smallruns": lambda c, emit: smallruns_section(c.testbed_seeds, emit),
    "reports": lambda c, emit: reports_section(emit),
    "cluster": lambda c, emit: cluster_section(c.repeats, emit),
    "study": lambda c, emit: study_section(c.study_dir or PROJECT_ROOT / "results" / "studies" / "cartpole_dqn", emit),
    "tuning-power": _tuning_power,
    "race-rules": _race_rules,
    "race-shape": _race_shape,
    "trial-mix": _trial_mix,
    "zoo": _zoo,
    "tuners": _tuners,
    "interrupts": _interrupts,
    "verdict-ci": _verdict_ci,
    "compare-rule": _compare_rule,
    "p-improvement-ci": _p_improvement_ci,
}
"""Every section, in bench.md's order: its name (`python -m harness.perf NAME`) and what runs it."""


def measure(name: str, emit: Emit, context: Context) -> None:
    """Run section `name` (one of SECTIONS), emitting its lines."""
    if name not in SECTIONS:
        raise ValueError(f"unknown section {name!r}")
    SECTIONS[name](context, emit)
