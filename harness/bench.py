"""python -m harness.bench [SECTION ...] [--repeats N]: performance figures, printed and written to results/bench.md.

overhead: training FPS through the harness's run() (evaluation switched off, so both sides do the same work)
          against harness/plain_sb3.py, a plain SB3 script with identical hyperparameters and seed. Each side runs
          in a fresh process with one torch thread, alternating, `--repeats` times; the figure is the ratio of
          medians.
envsteps: raw env steps per second (random actions, resets included) of every course env and of gymnasium's
          FrozenLake-v1, each made as users make it (gym.make, with its registered wrappers), measured in one run;
          the figure is the median of `--repeats` timings of 20,000 steps each.
storage:  the embedded journal file against PostgreSQL (--pg-url, or a throwaway local cluster when PostgreSQL's
          binaries are installed): storage overhead per trial (ask, 5 intermediate reports, tell, with the same
          6-parameter space; no training) in ms, and trials per hour of a tiny real study with 1 and 2 workers.
tuning:   `harness.tune cartpole_dqn` on a fixed budget of trials (--tune-trials, --tune-timesteps), run through
          the real command into a scratch folder: median pruner against no pruner (env steps spent, wall time,
          validated best with its CI), and trials per hour with --workers 1 against --workers 2 (no pruner).
solve:    wall-clock seconds from the start of run() to the end of the first evaluation >= 475 on CartPole-v1
          (evaluations included) for --solve-study (default cartpole_ppo, the fastest configuration shipped),
          seeds 0-4, each in a fresh process with one torch thread and nothing else running; median and range,
          and whether every later evaluation and the final one stayed >= 475.
parallel: `harness.benchmark smoke` into a scratch folder with --workers 1 and --workers 2 (--repeats times each,
          alternating): median wall seconds, the speed-up and the parallel efficiency (speed-up / workers).

Sections are kept between runs: `python -m harness.bench solve` replaces the solve section of results/bench.md
and leaves the others as they were.
"""
from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
from datetime import datetime, timezone
from pathlib import Path

from harness.errors import ArgumentParser, UserError, cli
from harness.fileio import write_text
from harness.paths import PROJECT_ROOT, results_dir
from harness.provenance import git_state, machine, package_versions

HARNESS_SNIPPET = """
import json, sys
from harness.config import build_experiment
from harness.run import run
exp = build_experiment(sys.argv[1], sets=["eval_freq=0", "final_eval_episodes=1"])
res = run(exp, int(sys.argv[2]), results=sys.argv[3])
print("fps", json.load(open(res.path / "meta.json"))["fps"])
"""


def _fps(cmd: list[str]) -> float:
    out = subprocess.run(cmd, cwd=PROJECT_ROOT, capture_output=True, text=True, check=True).stdout
    return float(next(line for line in out.splitlines() if line.startswith("fps")).split()[1])


SECTIONS = ("overhead", "envsteps", "storage", "tuning", "solve", "parallel")
ENV_IDS = ["FrozenLake-v1", "course/Rooms-v0", "course/GridWorld-v0", "course/Bandit-v0",
           "course/RecyclingRobot-v0", "course/Knapsack-v0", "course/MountainCarTabular-v0"]


def env_steps_per_second(env_id: str, steps: int = 20_000, seed: int = 0) -> float:
    import time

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


def _tune(results: str, *extra: str, study: str = "cartpole_dqn", storage: str | None = None) -> dict:
    import time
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
    span = (max(t.datetime_complete for t in finished) - min(t.datetime_start for t in finished)).total_seconds()
    best_file = study_dir / "best.toml"
    best = tomllib.loads(best_file.read_text())["validation"] if best_file.is_file() else {"score": None, "ci95": None}
    return {"wall": wall, "trials": len(finished), "pruned": sum(t.state == TrialState.PRUNED for t in finished),
            "steps": steps, "trials_per_hour": len(finished) / span * 3600, "best": best["score"],
            "ci": best["ci95"]}


def storage_overhead_ms(storage, n_trials: int = 100) -> float:
    """Milliseconds per trial spent in the storage: a study whose objective only samples the cartpole_dqn space
    and reports 5 intermediate values."""
    import time

    import optuna

    from harness.config import load_study
    from harness.search import parse_space, sample

    _, others = load_study("cartpole_dqn")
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


def storage_section(pg_url: str | None, emit) -> None:
    import optuna

    from harness import pgtemp
    from harness.study import rdb_storage, redact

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


def tuning(trials: int, timesteps: int, emit) -> None:
    # an evaluation every 2,000 steps, so the pruner has steps after the warm-up (learning_starts + one evaluation)
    common = ["--trials", str(trials), "--timesteps", str(timesteps), "--top-k", "1", "--set", "eval_freq=2000"]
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


SOLVE_SNIPPET = """
import json, sys, time
import torch
torch.set_num_threads(1)
from harness.config import build_experiment
from harness.run import run
exp = build_experiment(sys.argv[1])
evals = []
t0 = time.perf_counter()
res = run(exp, int(sys.argv[2]), results=sys.argv[3], save_model=False,
          on_evaluation=lambda t, r: evals.append((t, r, time.perf_counter() - t0)) or True)
final = json.load(open(res.path / "final.json"))["mean_return"]
print("solve", json.dumps({"evals": evals, "final": final, "wall": time.perf_counter() - t0}))
"""
SOLVED = 475.0


def time_to_solve(study: str, seed: int) -> dict:
    """One fresh process: seconds to the first evaluation >= 475, and whether the run stayed solved."""
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run([sys.executable, "-c", SOLVE_SNIPPET, study, str(seed), tmp], cwd=PROJECT_ROOT,
                             capture_output=True, text=True, check=True).stdout
    r = json.loads(next(line for line in out.splitlines() if line.startswith("solve"))[len("solve"):])
    hit = next((i for i, (_, ret, _) in enumerate(r["evals"]) if ret >= SOLVED), None)
    return {"seed": seed, "seconds": r["evals"][hit][2] if hit is not None else None,
            "steps": r["evals"][hit][0] if hit is not None else None, "wall": r["wall"], "final": r["final"],
            "stayed": hit is not None and all(ret >= SOLVED for _, ret, _ in r["evals"][hit:]) and r["final"] >= SOLVED}


def solve_section(study: str, emit) -> None:
    runs = [time_to_solve(study, seed) for seed in range(5)]
    solved = [r for r in runs if r["seconds"] is not None]
    emit(f"## Seconds to solve CartPole-v1 ({study}, first evaluation >= {SOLVED:g}, evaluations included)")
    emit("")
    emit("| seed | seconds to solve | env steps then | stayed solved (later evaluations and final) | "
         "final return | whole run, s |")
    emit("|---|---|---|---|---|---|")
    for r in runs:
        secs = f"{r['seconds']:.1f}" if r["seconds"] is not None else "never"
        steps = f"{r['steps']:,}" if r["steps"] is not None else "-"
        emit(f"| {r['seed']} | {secs} | {steps} | {'yes' if r['stayed'] else 'no'} | {r['final']:.1f} | "
             f"{r['wall']:.1f} |")
    if solved:
        secs = [r["seconds"] for r in solved]
        emit("")
        emit(f"Median {statistics.median(secs):.1f} s (range {min(secs):.1f}-{max(secs):.1f}) over the {len(solved)} "
             f"of 5 seeds that solved it; {sum(r['stayed'] for r in runs)} of 5 stayed solved. Goal: <= 10 s.")


def smoke_wall(workers: int) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, "-m", "harness.benchmark", "smoke", "--workers", str(workers), "--results",
                        tmp, "--no-leaderboard"], cwd=PROJECT_ROOT, capture_output=True, text=True, check=True)
        (record,) = Path(tmp).glob("**/benchmarks/smoke.json")
        return float(json.loads(record.read_text())["wall_seconds"])


def parallel_section(repeats: int, emit) -> None:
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


def merge_sections(old: str, header: list[str], new: dict[str, list[str]]) -> str:
    """bench.md from the header, the sections just measured, and the other sections as the old file had them
    (each section sits between `<!-- section NAME -->` markers)."""
    kept: dict[str, list[str]] = {}
    current = None
    for line in old.splitlines():
        if line.startswith("<!-- section ") and line.endswith(" -->"):
            current = line[len("<!-- section "):-len(" -->")]
            kept[current] = []
        elif current is not None:
            kept[current].append(line)
    kept.update(new)
    out = list(header)
    for name in SECTIONS:
        if name in kept:
            out += [f"<!-- section {name} -->", *kept[name]]
    return "\n".join(out).rstrip() + "\n"


def overhead(algo: str, repeats: int, seed: int = 0) -> dict:
    harness_fps, plain_fps = [], []
    for i in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            harness_fps.append(_fps([sys.executable, "-c", HARNESS_SNIPPET, f"cartpole_{algo}", str(seed), tmp]))
        plain_fps.append(_fps([sys.executable, "-m", "harness.plain_sb3", algo, str(seed)]))
    h, p = statistics.median(harness_fps), statistics.median(plain_fps)
    return {"algo": algo, "harness_fps": harness_fps, "plain_fps": plain_fps, "harness_median": h,
            "plain_median": p, "ratio": h / p}


@cli
def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(prog="python -m harness.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("sections", nargs="*", default=[], metavar="SECTION",
                   help=f"which figures (default: all): {', '.join(SECTIONS)}")
    p.add_argument("--repeats", type=int, default=3, help="repetitions of each measurement (default 3)")
    p.add_argument("--pg-url", default=None, help="PostgreSQL URL for the storage section (default: a throwaway "
                                                 "local cluster)")
    p.add_argument("--tune-trials", type=int, default=12, help="trials per tuning measurement (default 12)")
    p.add_argument("--tune-timesteps", type=int, default=10_000, help="steps per tuning run (default 10,000)")
    p.add_argument("--solve-study", default="cartpole_ppo",
                   help="the configuration timed by the solve section (default cartpole_ppo)")
    p.add_argument("--results", default=None, metavar="DIR", help="where bench.md goes (default results/)")
    args = p.parse_args(argv)
    unknown = [s for s in args.sections if s not in SECTIONS]
    if unknown:
        raise UserError(f"unknown section {unknown[0]!r}; allowed: {', '.join(SECTIONS)}")
    if args.repeats < 1:
        raise UserError(f"--repeats must be >= 1, got {args.repeats}")
    m = machine()
    stamp = (f"_Measured {datetime.now(timezone.utc):%Y-%m-%d %H:%M} UTC on {platform.processor() or platform.machine()}, "
             f"{m['cpus']} cores, {m['platform']}; git {git_state()['commit']}; packages "
             f"{json.dumps(package_versions())}._")
    header = ["# Performance figures", "",
              "Made by `python -m harness.bench` (see its --help for what each section measures and how); each "
              "section says when and on what it was measured.", ""]
    new: dict[str, list[str]] = {}

    def section(name: str):
        new[name] = ["", stamp, ""]

        def emit(line: str) -> None:
            print(line, flush=True)
            new[name].append(line)
        return emit

    for name in args.sections or list(SECTIONS):
        emit = section(name)
        if name == "overhead":
            for line in ["## Harness overhead (CartPole-v1, training FPS, one torch thread, evaluation off)", "",
                         "| algo | harness FPS (median) | plain SB3 FPS (median) | ratio | runs per side |",
                         "|---|---|---|---|---|"]:
                emit(line)
            for algo in ("dqn", "ppo"):
                r = overhead(algo, args.repeats)
                emit(f"| {algo} | {r['harness_median']:.0f} | {r['plain_median']:.0f} | {r['ratio']:.3f} | "
                     f"{args.repeats} |")
        elif name == "envsteps":
            for line in ["## Raw env steps per second (random actions, gym.make wrappers included)", "",
                         "| env | steps/s (median) | relative to FrozenLake-v1 |", "|---|---|---|"]:
                emit(line)
            rates = {e: statistics.median(env_steps_per_second(e) for _ in range(args.repeats)) for e in ENV_IDS}
            for env_id, rate in rates.items():
                emit(f"| {env_id} | {rate:,.0f} | {rate / rates['FrozenLake-v1']:.2f} |")
        elif name == "storage":
            storage_section(args.pg_url, emit)
        elif name == "tuning":
            tuning(args.tune_trials, args.tune_timesteps, emit)
        elif name == "solve":
            solve_section(args.solve_study, emit)
        elif name == "parallel":
            parallel_section(args.repeats, emit)
        emit("")
    out = results_dir(args.results) / "bench.md"
    old = out.read_text() if out.is_file() else ""
    write_text(out, merge_sections(old, header, new))
    print(f"written to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
