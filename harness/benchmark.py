"""python -m harness.benchmark SUITE [--seeds 0-4] [--workers N] | --list

Run a suite (studies/suites/SUITE.toml): every (experiment, seed) as its own process, --workers at a time,
complete runs skipped (an interrupted benchmark resumes where it stopped), a failed run recorded with its error
while the others go on; then build the leaderboard. The suite's record (machine, commit, wall time, every job)
goes to <results>/benchmarks/SUITE.json.
"""
from __future__ import annotations

import json
import shlex
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

from rich.console import Console, Group
from rich.live import Live
from rich.table import Table
from rich.text import Text

from harness import leaderboard, suites
from harness.errors import ArgumentParser, UserError, cli
from harness.fileio import write_json
from harness.launch import Outcome, default_workers, run_many
from harness.paths import RESULTS_ENV_VAR, results_dir
from harness.progress import Tracker, duration, estimate, past_runs
from harness.provenance import describe_machine, git_state, machine_description, package_versions
from harness.seeds import parse_seeds


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def _commit_of(run_path: Path) -> str | None:
    try:
        return json.loads((run_path / "meta.json").read_text())["git"]["commit"]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def run_suite(suite: suites.Suite, seeds: list[int], results: Path, *, workers: int, force: bool = False,
              command: str | None = None, console: Console | None = None) -> dict:
    """Run every (experiment, seed) of `suite` into `results`; return (and write) the suite's record."""
    console = console or Console()
    exps = suites.experiments(suite)  # every entry validated before anything starts
    past = past_runs(results)
    # longest expected first (unknown counts as long): the last minutes are not one long run on one busy core
    exps = sorted(exps, key=lambda e: -(estimate(e, past) or float("inf")))
    jobs = [(exp, seed) for exp in exps for seed in seeds]
    tracker = Tracker(jobs, workers, past=past)
    record = {"suite": suite.name, "description": suite.description, "seeds": seeds, "workers": workers,
              "command": command, "started_at": _now(), "machine": machine_description(), "git": git_state(),
              "packages": package_versions(), "jobs": []}
    started = time.perf_counter()

    def report(o: Outcome) -> None:
        tracker.finish(o)
        job = {"experiment": o.exp.name, "config_id": o.exp.config_id(), "env_id": o.exp.env_id,
               "algo": o.exp.algo, "seed": o.seed}
        if o.ok:
            r = o.result
            job.update(status="already complete" if r.skipped else "trained", wall_seconds=r.wall_seconds,
                       final_return=r.final_mean, run_folder=str(r.path.relative_to(results)),
                       commit=_commit_of(r.path))
            if not r.skipped:
                console.print(f"[green]done[/] {o.exp.name} seed {o.seed}: final return {r.final_mean:.2f} "
                              f"({duration(r.wall_seconds)})  [dim]{tracker.line()}[/]")
        else:
            job.update(status="failed", error=o.error)
            console.print(f"[red]FAILED[/] {o.exp.name} seed {o.seed}: {o.error}  [dim]{tracker.line()}[/]")
        record["jobs"].append(job)

    def render():
        return Group(Text(tracker.line(), style="bold"), *(Text(x) for x in tracker.running_lines()))

    console.print(f"[bold]suite {suite.name}[/]: {len(exps)} experiments x {len(seeds)} seeds = {len(jobs)} runs, "
                  f"{workers} worker(s), results in {results}")
    status = "interrupted"
    try:
        with Live(get_renderable=render, console=console, refresh_per_second=1, transient=True,
                  redirect_stdout=False, redirect_stderr=False) as live:
            run_many(jobs, results, workers=workers, force=force, command=command, processes=True, report=report,
                     on_start=tracker.start, poll=live.refresh)
        status = "finished"
    finally:  # an interrupted suite leaves its record too: what finished, what did not
        record.update(status=status, ended_at=_now(), wall_seconds=round(time.perf_counter() - started, 1),
                      trained=tracker.done, already_complete=tracker.skipped, failed=tracker.failed,
                      not_finished=len(jobs) - len(record["jobs"]))
        write_json(results / "benchmarks" / f"{suite.name}.json", record)
    return record


def list_table() -> Table:
    table = Table(show_edge=False)
    for col in ("suite", "experiments", "seeds", "description"):
        table.add_column(col)
    for name in suites.suite_names():
        try:
            s = suites.load_suite(name)
            table.add_row(name, str(len(s.entries)), s.seeds, s.description)
        except UserError as exc:
            table.add_row(name, "[red]invalid[/]", "", str(exc))
    return table


def best_rows(df) -> Table:
    table = Table(title="best per env (full tables in the leaderboard)", show_edge=False)
    for col in ("env", "best", "IQM [95% CI]", "normalised", "seeds"):
        table.add_column(col)
    for env, rows in df.groupby("env", sort=True):
        r = rows.iloc[0]
        norm = "" if r["normalised_iqm"] is None or r["normalised_iqm"] != r["normalised_iqm"] else f"{r['normalised_iqm']:.3f}"
        table.add_row(env, r["experiment"], f"{r['iqm']:.2f} [{r['iqm_low']:.2f}, {r['iqm_high']:.2f}]", norm,
                      str(r["seeds"]))
    return table


def make_parser() -> ArgumentParser:
    p = ArgumentParser(prog="python -m harness.benchmark", description=__doc__.split("\n\n")[1])
    p.add_argument("suite", nargs="?", help="suite name (see --list)")
    p.add_argument("--list", action="store_true", help="list the suites and exit")
    p.add_argument("--seeds", default=None,
                   help="seeds for every experiment (default: the suite's own, else 0-4), e.g. 0-4 or 0,3,7")
    p.add_argument("--workers", type=int, default=None,
                   help=f"runs at a time, one process each (default: the number of cores, {default_workers()})")
    p.add_argument("--results", default=None, metavar="DIR",
                   help=f"results root (default: ${RESULTS_ENV_VAR} or results/); a suite may name a sub-folder")
    p.add_argument("--force", action="store_true", help="retrain runs that are already complete")
    p.add_argument("--no-leaderboard", action="store_true", help="do not build the leaderboard at the end")
    return p


@cli
def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    console = Console()
    if args.list:
        console.print(list_table())
        return 0
    if not args.suite:
        raise UserError(f"name a suite ({', '.join(suites.suite_names())}) or use --list")
    suite = suites.load_suite(args.suite)
    seeds = parse_seeds(args.seeds if args.seeds is not None else suite.seeds)
    workers = default_workers() if args.workers is None else args.workers
    if workers < 1:
        raise UserError(f"--workers must be >= 1, got {workers}")
    results = results_dir(args.results)
    if suite.results:
        results = results / suite.results
    command = shlex.join(["python", "-m", "harness.benchmark", *(sys.argv[1:] if argv is None else argv)])
    console.print(f"machine: {describe_machine()}")
    record = run_suite(suite, seeds, results, workers=workers, force=args.force, command=command, console=console)
    console.print(f"suite {suite.name}: {record['trained']} trained, {record['already_complete']} already complete, "
                  f"{record['failed']} failed in {duration(record['wall_seconds'])}; record: "
                  f"{results / 'benchmarks' / (suite.name + '.json')}")
    if not args.no_leaderboard:
        try:
            out = leaderboard.build(results, warn=lambda m: console.print(f"warning: {m}"))
        except UserError as exc:
            console.print(f"no leaderboard: {exc}")
        else:
            console.print(best_rows(leaderboard.board.table(results, warn=lambda m: None)))
            console.print(f"leaderboard: {', '.join(str(p) for p in out.values())}")
    return 0 if record["failed"] == 0 else 1


if __name__ == "__main__":
    raise SystemExit(main())
