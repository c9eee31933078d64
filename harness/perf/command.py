"""python -m harness.perf [SECTION ...] [--repeats N]: performance figures, printed and written to results/bench.md.

overhead: training FPS through the harness's run() (evaluation switched off, so both sides do the same work)
          against harness/plain_sb3.py, a plain SB3 script with identical hyperparameters and seed. Each side runs
          in a fresh process with one torch thread, alternating, `--repeats` times; the figure is the ratio of
          medians.
startup:  what a run in its own process costs before it trains (harness.perf.startup): four tiny cartpole_dqn runs,
          two child processes at a time, each batch a fresh command, children spawned (before) against forked
          from harness.common.processes' forkserver (now): wall and CPU seconds, median over --repeats.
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
          (evaluations included) for each of --solve-study (default cartpole_ppo,cartpole_ppo_fast: RL Zoo's and
          the one tuned for time), seeds 0-4, --repeats times each, alternating, each in a fresh process with one
          torch thread and nothing else running; per seed the median over the repeats (the env steps to solve
          are the same each time, the seconds are not); median and range over the seeds, the ratio of the
          medians (and in each repeat alone), env steps to solve, whether every later evaluation and the
          final one stayed >= 475, and where the rest of the process's time went (start-up, setup, evaluating,
          final evaluation, model save).
study:    what a finished study cost and found (default results/studies/cartpole_dqn, e.g. after `make run`; or
          --study-dir): env steps by stage (trials, validation, ablation), wall time, and the baseline against the
          best tuned configuration on the validation seeds and at the study file's budget. Measures nothing itself.
parallel: `harness.benchmark smoke` into a scratch folder with --workers 1 and --workers 2 (--repeats times each,
          alternating): median wall seconds, the speed-up and the parallel efficiency (speed-up / workers).
reports:  `harness.leaderboard` over the published runs plus 0, 1500, 3000 and 6000 of the testbed's run folders
          (copied from results/testbed/ or results/published/testbed/, so run `harness.benchmark testbed` first):
          wall seconds by number of runs, and seconds per 1000 runs.
smallruns: the testbed suite (python -m harness.benchmark testbed, into a scratch folder, --seeds 0-1999 by
          default, the whole testbed: --testbed-seeds) with the batched pool: the command's wall and the suite's,
          runs per second, a run's own time by phase, and the per-run overhead (the suite's wall x workers / runs -
          the mean learn time).
cluster:  `harness.benchmark smoke` on this machine's pool (--workers 2) against a 2-worker Dask cluster on
          loopback (scheduler and workers as separate processes, 127.0.0.1 only), --repeats times each,
          alternating: wall seconds, overhead per run (2 x wall - the runs' own wall seconds, over the runs:
          process start-up for the pool, scheduling and shipping for the cluster) and bytes shipped home per run.
tuning-power: make run's protocol (`harness.tune cartpole_dqn`: trials, race, validation; not the ablation) once per
          sampler seed (--sampler-seeds, default 0,1,2), each a fresh study, through the real command; per seed the
          verdict, tuned and baseline validated scores, the difference with its CI, wall time and env steps; the
          same for round 2's protocol (--protocols current,round2). Resumable: finished studies in --power-dir
          (default results/tuning-power/) are read back; one validated on other --validation-seeds is validated again
          on them (only the runs it lacks are trained). Not part of the default set (about 30 min per study).
race-rules: which rule should choose the race's winner (harness.perf.race_rules): for each finished tuning-power
          study in --power-dir (--sampler-seeds), every race entrant retrained on the study's validation seeds,
          then each rule's pick (the racing mean, no race, median, mean less one SE, ...) and the oracle scored
          against the study's baseline; per rule how often tuning helped. --workers. Resumable.
race-shape: how many trials should race, on how many racing seeds (harness.perf.race_shape): for each finished
          tuning-power study of protocol current in --power-dir (--sampler-seeds), every race entrant validated (as
          race-rules) and raced on the study's first --racing-seeds racing seeds (default 6; the race's own runs for
          the first 3); per shape (m racers x k seeds) the trial `[tune] race = m, race_seeds = k` would crown, how
          often it helped, and its picks against make run's 4 x 3 paired by sampler seed. --workers. Resumable.
trial-mix: what the sampler drew in each finished tuning-power study in --power-dir (--sampler-seeds, --protocols:
          default current, one row per protocol and seed), by the values of one searched dimension (--dimension, default train_freq,gradient_steps): per study
          trial 0's value and the trials on its value of the dimension (pruned), the pick's value; pooled, per value
          the trials drawn, the share pruned, the completed trials' mean and best, the picks (per protocol). Reads the
          journals only.
zoo:      the classic rows (CartPole-v1 and LunarLander-v3 x DQN, A2C, PPO) beside RL Zoo's own code re-run here
          (harness.perf.zoo; needs pip install -e '.[zoo]'): per row and seed, `python -m rl_zoo3.train` with its
          own hyperparameters at the study file's budget, its final model scored by our final evaluation (same
          episodes, same evaluation seeds), beside our run of that seed (trained when missing); per row the IQM
          and CI of each side, the difference with its CI, Welch's p, and RL Zoo's reported figure. --rows, --seeds
          (default: each row's seeds in the classic suite), --timesteps (both sides, a quick check), --workers.
          Resumable: RL Zoo's runs are folders under <results>/zoo/ with a `complete` marker. Not part of the
          default set (about 6 CPU-hours for the published seeds).
tuners:   harness.tune beside RL Zoo's own tuner on the same budget (harness.perf.tuners; needs the [zoo] extra):
          per sampler seed (--sampler-seeds, default 0,1,2), make run's protocol (the tuning-power study in
          --power-dir, made when missing) and `python -m rl_zoo3.train -optimize` (its space and defaults, TPE and
          a median pruner, --seed = the sampler seed, two jobs) run until it has spent the training env steps of our
          trials and race, with its defaults and with intermediate evaluations for its pruner (--zoo-variants);
          each pick and the study file's own configuration retrained by our run() on the same fresh seeds
          (--validation-seeds, default 200-205); per pick the trials, env steps, CPU, wall, the number the tuner
          reports, the validated score, the drop, the difference against the baseline, and ours minus RL Zoo's with
          a verdict; RL Zoo's conversion of its pick checked by its own training on two of the seeds. --study (a
          DQN study, default cartpole_dqn). RL Zoo's searches (about a core each) run --workers at once, each once
          our study at its sampler seed has set its budget. Resumable. Not part of the default set (about an hour
          per sampler seed).
interrupts: a Ctrl-C to the process group of harness.tune (a study) and of harness.train (two runs) as each
          prints its first line (harness.perf.interrupts), --repeats times a command (give 40 or so: the losses it
          checks for were rare): how many ended "interrupted" (exit 130) and how many were lost (exit 0). About
          10 s a try.
verdict-ci: how often the verdict's 95% interval of mean(tuned) - mean(baseline) leaves out 0 when nothing is there
          (harness.perf.verdict_ci): simulated studies (--repeats, default 2000) at 6 and 12 seeds a side, on score
          distributions like cartpole_dqn's, for the percentile bootstrap it used before and Welch's t it uses now;
          and the power of each under an effect of +80. Nothing is trained.
compare-rule: the same for harness.compare's "A > B" (harness.perf.verdict_ci): at 5 and 10 seeds a side, its rule
          before (the percentile bootstrap CI of P(improvement) leaving out 0.5) and now (the verdict's Welch's t),
          on the same cases and a null with ties at CartPole's cap. Nothing is trained.
p-improvement-ci: how often P(improvement)'s 95% interval holds the true value (harness.perf.p_improvement):
          simulated comparisons (--repeats, default 2000) at 3 to 10 seeds a side, for the percentile bootstrap it
          used before and Newcombe's score interval it uses now. Nothing is trained.

Sections are kept between runs: `python -m harness.perf solve` replaces the solve section of results/bench.md
and leaves the others as they were.
"""
from __future__ import annotations

import argparse
import json
import platform
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from harness.common.cli import ArgumentParser, add_results_flags, cli, step_count
from harness.common.errors import UserError
from harness.common.fileio import write_text
from harness.common.paths import PROJECT_ROOT, results_dir
from harness.perf.sections import SECTIONS as RUNNERS
from harness.perf.sections import Context, measure

SECTIONS = tuple(RUNNERS)
SIMULATIONS = ("verdict-ci", "compare-rule", "p-improvement-ci")
"""Sections that simulate the statistics (nothing trained): --repeats defaults to VERDICT_CI_STUDIES for them."""
LONG = ("tuning-power", "race-rules", "race-shape", "trial-mix", "zoo", "tuners", "interrupts", *SIMULATIONS)
"""Sections only run when named: they train for hours (interrupts: minutes, but it measures a bug, not speed;
the simulations: minutes, a property of the statistics, not of this machine)."""
VERDICT_CI_STUDIES = 2000


def make_parser() -> ArgumentParser:
    p = ArgumentParser(prog="python -m harness.perf", description=__doc__.split("\n\n")[0])
    p.add_argument("sections", nargs="*", default=[], metavar="SECTION",
                   help=f"which figures (default: all): {', '.join(SECTIONS)}")
    p.add_argument("--repeats", type=int, default=None,
                   help="repetitions of each measurement (default 3; verdict-ci: simulated studies, default 2000)")
    p.add_argument("--pg-url", default=None, help="PostgreSQL URL for the storage section (default: a throwaway "
                                                 "local cluster)")
    p.add_argument("--tune-trials", type=int, default=12, help="trials per tuning measurement (default 12)")
    p.add_argument("--tune-timesteps", type=step_count, default=10_000, help="steps per tuning run (default 10,000)")
    p.add_argument("--solve-study", default="cartpole_ppo,cartpole_ppo_fast",
                   help="the configurations the solve section times, comma-separated, the first the reference "
                        "(default cartpole_ppo,cartpole_ppo_fast)")
    p.add_argument("--study-dir", default=None, metavar="DIR",
                   help="the finished study the study section reads (default results/studies/cartpole_dqn)")
    p.add_argument("--sampler-seeds", default="0,1,2", help="tuning-power: sampler seeds (default 0,1,2)")
    p.add_argument("--protocols", default=None,
                   help="tuning-power: protocols to measure, comma-separated: current (make run's), round3 (its "
                        "space before RL Zoo's dimensions), round2, wide (current with RL Zoo's batches of 256 and "
                        "[400, 300] layers too), steps (a pruned trial counts the share of a run it trained), "
                        "noprune (no pruner), startup6 (TPE models the space after 6 trials, not 12), noclaim (no "
                        "trial at the lecture notes' claim before the sampler draws), "
                        "gammalog (1 - gamma log-uniform, as RL Zoo draws it), late2 (two seeds a trial from "
                        "trial 12 on, 22 trials: the same runs), halving6 (6 trials race one seed, the best 3 "
                        "the other 2: the same race runs), race3x4 (3 trials on 4 racing seeds: the same race "
                        "runs) "
                        "(default current,round2); tuners and race-rules: one of them, the studies "
                        "they read (default current); trial-mix: one or several (default current)")
    p.add_argument("--validation-seeds", default=None,
                   help="tuning-power: validate on these seeds instead of the study file's (e.g. 20-25); tuners: "
                        "the fresh seeds both picks are retrained on (default 200-205)")
    p.add_argument("--study", default="cartpole_dqn",
                   help="tuners: the DQN study (a name in studies/ or a study file's path; default cartpole_dqn)")
    p.add_argument("--zoo-variants", default="defaults,pruning",
                   help="tuners: RL Zoo's tuner with its defaults, with pruning, or both (default defaults,pruning)")
    p.add_argument("--power-dir", default=None, metavar="DIR",
                   help="tuning-power: where its studies go and are resumed from (default results/tuning-power)")
    p.add_argument("--no-run", action="store_true",
                   help="tuning-power, zoo: only read back the finished runs; run nothing")
    p.add_argument("--rows", default=None, help="zoo: classic rows, comma-separated (default all six)")
    p.add_argument("--seeds", default=None,
                   help="zoo: seeds for every row (default: each row's in the classic suite: 0-9 for "
                        "lunarlander_dqn, 0-4 for the others)")
    p.add_argument("--timesteps", type=step_count, default=None,
                   help="zoo: train both sides at this budget instead of the study files' (a quick check)")
    p.add_argument("--dimension", default="train_freq,gradient_steps",
                   help="trial-mix: the searched dimension to count the trials by (default train_freq,gradient_steps)")
    p.add_argument("--racing-seeds", type=int, default=6,
                   help="race-shape: race every entrant on the study's first N racing seeds (default 6)")
    p.add_argument("--workers", type=int, default=2, help="zoo, race-rules, race-shape: runs at once; tuners: RL Zoo searches at once (default 2)")
    p.add_argument("--testbed-seeds", default="0-1999",
                   help="seeds of the smallruns section (default 0-1999: the whole testbed, 6000 runs)")
    add_results_flags(p, "where bench.md goes")
    return p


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


@dataclass
class _Options:
    """The flags every section shares, checked once: a mistake is refused before any section runs."""

    sampler_seeds: list[int]
    protocols: list[str]
    zoo: Any
    tuners: Any
    power_dir: Path | None
    validation_seeds: list[int] | None


def _checked(args: argparse.Namespace) -> _Options:
    unknown = [s for s in args.sections if s not in SECTIONS]
    if unknown:
        raise UserError(f"unknown section {unknown[0]!r}; allowed: {', '.join(SECTIONS)}")
    if args.repeats is not None and args.repeats < 1:
        raise UserError(f"--repeats must be >= 1, got {args.repeats}")
    from harness.experiment.seeds import parse_reporting_seeds, parse_seeds
    from harness.perf.power import PROTOCOLS

    sampler_seeds = parse_seeds(args.sampler_seeds)
    given = args.protocols if args.protocols is not None else "current,round2"
    protocols = [p.strip() for p in given.split(",") if p.strip()]
    if not protocols or any(p not in PROTOCOLS for p in protocols):
        raise UserError(f"bad --protocols {given!r}; allowed: {', '.join(PROTOCOLS)}")
    single = [s for s in ("tuners", "race-rules") if s in (args.sections or [])]
    if single and args.protocols is not None and len(protocols) != 1:
        raise UserError(f"{single[0]} reads one protocol of ours, got --protocols {given!r}: give one of "
                        f"{', '.join(PROTOCOLS)}")
    from harness.perf.tuners import DEFAULT_VALIDATION_SEEDS, VARIANTS, TunersOptions
    from harness.perf.zoo import ZooOptions, parse_rows

    if args.workers < 1:
        raise UserError(f"--workers must be >= 1, got {args.workers}")
    if args.racing_seeds < 1:
        raise UserError(f"--racing-seeds must be >= 1, got {args.racing_seeds}")
    if args.timesteps is not None and args.timesteps < 1:
        raise UserError(f"--timesteps must be >= 1, got {args.timesteps}")
    zoo = ZooOptions(results=results_dir(args.results, args.published), rows=parse_rows(args.rows),
                     seeds=parse_reporting_seeds(args.seeds, "--seeds") if args.seeds else None, timesteps=args.timesteps,
                     workers=args.workers, run=not args.no_run)
    variants = tuple(v.strip() for v in args.zoo_variants.split(",") if v.strip())
    if not variants or set(variants) - {v.name for v in VARIANTS}:
        raise UserError(f"bad --zoo-variants {args.zoo_variants!r}; allowed: {', '.join(v.name for v in VARIANTS)}")
    power_dir = Path(args.power_dir) if args.power_dir else None
    tuners = TunersOptions(study=args.study, protocol=protocols[0] if args.protocols is not None else "current",
                           sampler_seeds=sampler_seeds,
                           validation_seeds=parse_reporting_seeds(args.validation_seeds or DEFAULT_VALIDATION_SEEDS,
                                                                  "--validation-seeds"),
                           power_dir=power_dir or PROJECT_ROOT / "results" / "tuning-power", variants=variants,
                           run=not args.no_run, workers=args.workers)
    return _Options(sampler_seeds=sampler_seeds, protocols=protocols, zoo=zoo, tuners=tuners, power_dir=power_dir,
                    validation_seeds=parse_reporting_seeds(args.validation_seeds, "--validation-seeds")
                    if args.validation_seeds else None)


def _stamp() -> str:
    """When, on what and at which commit a section was measured: its first line in bench.md."""
    from harness.training.provenance import git_state, machine, package_versions

    m = machine()
    return (f"_Measured {datetime.now(UTC):%Y-%m-%d %H:%M} UTC on {platform.processor() or platform.machine()}, "
            f"{m['cpus']} cores, {m['platform']}; git {git_state()['commit']}; packages "
            f"{json.dumps(package_versions())}._")


@cli
def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    opts = _checked(args)
    stamp = _stamp()
    header = ["# Performance figures", "",
              "Made by `python -m harness.perf` (see its --help for what each section measures and how); each "
              "section says when and on what it was measured.", ""]
    new: dict[str, list[str]] = {}
    for name in args.sections or [s for s in SECTIONS if s not in LONG]:
        lines = new[name] = ["", stamp, ""]

        def emit(line: str, lines: list[str] = lines) -> None:
            print(line, flush=True)
            lines.append(line)

        context = Context(
            repeats=args.repeats or (VERDICT_CI_STUDIES if name in SIMULATIONS else 3),
            pg_url=args.pg_url,
            tune_trials=args.tune_trials, tune_timesteps=args.tune_timesteps, solve_study=args.solve_study,
            study_dir=Path(args.study_dir) if args.study_dir else None, testbed_seeds=args.testbed_seeds,
            sampler_seeds=opts.sampler_seeds, protocols=opts.protocols if args.protocols is not None else None,
            power_dir=opts.power_dir or PROJECT_ROOT / "results" / "tuning-power", power_run=not args.no_run,
            zoo=opts.zoo, tuners=opts.tuners, workers=args.workers, dimension=args.dimension,
            racing_seeds=args.racing_seeds, validation_seeds=opts.validation_seeds)
        measure(name, emit, context)
        emit("")
    out = results_dir(args.results, args.published) / "bench.md"
    old = out.read_text() if out.is_file() else ""
    write_text(out, merge_sections(old, header, new))
    print(f"written to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
