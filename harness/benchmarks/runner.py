"""Running a benchmark suite: every (experiment, seed) of the suite as its own process in the one pool, longest
expected first, with live progress and an ETA; complete runs skipped (an interrupted suite resumes), failures
recorded while the others go on; the suite's record (machine, commit, wall time, every job) written to
<results>/benchmarks/SUITE.json, also when interrupted."""
from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any

from rich.console import Console, Group
from rich.live import Live
from rich.table import Table
from rich.text import Text

from harness.cluster.dask_pool import run_on_cluster
from harness.common import format as fmt
from harness.common.cli import default_workers
from harness.common.errors import UserError
from harness.common.fileio import write_json
from harness.common.format import duration, utc_now
from harness.experiment import suites
from harness.experiment.experiment import Experiment
from harness.experiment.validate import validate
from harness.training.pool import Outcome, run_many
from harness.training.progress import PastRun, Tracker, estimate, past_runs
from harness.training.provenance import git_state, machine_description, package_versions

QUIET_ABOVE = 500
"""Suites with more runs than this print no line per finished run (failures are still printed)."""


def _commit_of(run_path: Path) -> str | None:
    try:
        return json.loads((run_path / "meta.json").read_text())["git"]["commit"]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def plan(suite: suites.Suite, seeds: list[int] | None, results: Path,
         tensorboard: bool) -> tuple[list[tuple[Experiment, list[int]]], list[PastRun]]:
    """Every entry of `suite` validated, with its seeds (`seeds` replaces the suite's), longest expected first
    (unknown counts as long: the last minutes are not one long run on one busy core); and the past runs' times."""
    planned = suites.experiments_with_seeds(suite, seeds)  # every entry validated before anything starts
    if tensorboard:
        planned = [(validate(dataclasses.replace(e, tensorboard=True)), s) for e, s in planned]
    past = past_runs(results)
    return sorted(planned, key=lambda p: -(estimate(p[0], past) or float("inf"))), past


class SuiteRecord:
    """The suite's record (results/benchmarks/<suite>.json) and its progress: a job entry per finished run, a line
    per run (none above QUIET_ABOVE runs, failures always), written whole when the suite ends or stops."""

    def __init__(self, suite: suites.Suite, jobs: list[tuple[Experiment, int]], tracker: Tracker, results: Path,
                 console: Console, **about: Any):
        self.results, self.console, self.tracker, self.n_jobs = results, console, tracker, len(jobs)
        self.quiet = len(jobs) > QUIET_ABOVE  # thousands of small runs (the testbed): the progress line says it all
        self.started = time.perf_counter()
        self.data: dict[str, Any] = {
            "suite": suite.name, "description": suite.description, "seeds": sorted({s for _, s in jobs}), **about,
            "started_at": utc_now(), "machine": machine_description(), "git": git_state(),
            "packages": package_versions(), "jobs": []}

    def report(self, o: Outcome) -> None:
        self.tracker.finish(o)
        job = {"experiment": o.exp.name, "config_id": o.exp.config_id(), "env_id": o.exp.env_id,
               "algo": o.exp.algo, "seed": o.seed}
        if o.result is not None:
            r = o.result
            job.update(status="already complete" if r.skipped else "trained", wall_seconds=r.wall_seconds,
                       final_return=r.final_mean, run_folder=str(r.path.relative_to(self.results)),
                       commit=_commit_of(r.path))
            if not r.skipped:
                job.update(worker=o.worker or "local", bytes_shipped=o.shipped)
            if not r.skipped and not self.quiet:
                self.console.print(f"[green]done[/] {o.exp.name} seed {o.seed}: {r.score_text()} "
                                   f"({duration(r.wall_seconds)})  [dim]{self.tracker.line()}[/]")
        else:
            job.update(status="failed", error=o.error, worker=o.worker or "local")
            self.console.print(f"[red]FAILED[/] {o.exp.name} seed {o.seed}: {o.error}  [dim]{self.tracker.line()}[/]")
        self.data["jobs"].append(job)

    def close(self, status: str) -> dict[str, Any]:
        t = self.tracker
        self.data.update(status=status, ended_at=utc_now(), wall_seconds=round(time.perf_counter() - self.started, 1),
                         trained=t.done, already_complete=t.skipped, failed=t.failed,
                         not_finished=self.n_jobs - len(self.data["jobs"]))
        write_json(self.results / "benchmarks" / f"{self.data['suite']}.json", self.data)
        return self.data


def run_suite(suite: suites.Suite, seeds: list[int] | None, results: Path, *, workers: int, force: bool = False,
              command: str | None = None, console: Console | None = None,
              tensorboard: bool = False, cluster: Any = None, address: str | None = None) -> dict[str, Any]:
    """Run every (experiment, seed) of `suite` into `results`; return (and write) the suite's record. `seeds`
    (--seeds) replaces the suite's seeds; None runs each experiment on its own (the entry's, else the suite's).
    `tensorboard` adds TensorBoard logs to the runs it trains (it changes no run's config-id). With `cluster` (a
    connected distributed.Client to the scheduler at `address`) the runs are made by its workers and brought
    home (harness.cluster.dask_pool); `workers` is then the cluster's thread count, for the ETA."""
    console = console or Console()
    planned, past = plan(suite, seeds, results, tensorboard)
    jobs = [(exp, seed) for exp, own in planned for seed in own]
    tracker = Tracker(jobs, workers, past=past)
    record = SuiteRecord(suite, jobs, tracker, results, console, workers=workers, command=command,
                         pool=f"dask {address}" if cluster is not None else "local")
    where = f"on the Dask cluster at {address} ({workers} worker thread(s))" if cluster is not None else \
        f"{workers} worker(s)"
    counts = sorted({len(own) for _, own in planned})
    per = fmt.count(counts[0], "seed") if len(counts) == 1 else f"{counts[0]}-{counts[-1]} seeds each"
    console.print(f"[bold]suite {suite.name}[/]: {len(planned)} experiments x {per} = {len(jobs)} runs, "
                  f"{where}, results in {results}")

    def render() -> Group:
        return Group(Text(tracker.line(), style="bold"), *(Text(x) for x in tracker.running_lines()))

    status = "interrupted"
    try:
        with Live(get_renderable=render, console=console, refresh_per_second=1, transient=True,
                  redirect_stdout=False, redirect_stderr=False) as live:
            if cluster is not None:
                run_on_cluster(jobs, results, cluster, address=address or "", force=force, command=command,
                               report=record.report, on_start=tracker.start, poll=live.refresh)
            else:
                run_many(jobs, results, workers=workers, force=force, command=command, processes=True,
                         report=record.report, on_start=tracker.start, poll=live.refresh)
        status = "finished"
    finally:  # an interrupted suite leaves its record too: what finished, what did not
        data = record.close(status)
    return data


def open_pool(cluster: str | None, security: str | None, workers: int | None,
              console: Console) -> tuple[Any, str | None, int]:
    """Where the suite runs: (a connected Dask client or None, the scheduler's address or None, worker count).
    The cluster is --cluster, else $HARNESS_DASK_SCHEDULER; without one, this machine's pool of `workers`
    (default: one per core)."""
    from harness.cluster.connect import scheduler_address

    address = scheduler_address(cluster)
    if address is None:
        from harness.training.provenance import describe_machine

        console.print(f"machine: {describe_machine()}")
        return None, None, default_workers() if workers is None else workers
    from harness.cluster.connect import connect, describe_cluster, load_security, need_distributed

    if workers is not None:
        raise UserError("--workers is for this machine's pool; a cluster's size is its workers' (dask worker "
                        "--nworkers N on each machine)")
    need_distributed()
    client = connect(address, load_security(security))
    n, said = describe_cluster(client)
    console.print(f"cluster: {address}: {said}")
    return client, address, n


def afterwards(suite: suites.Suite, results: Path, record: dict[str, Any], console: Console,
               leaderboard: bool = True) -> None:
    """What a suite's command says and builds once its runs are done: the tally, the testbed's figure for a testbed
    suite, the leaderboard of `results`."""
    console.print(f"suite {suite.name}: {record['trained']} trained, {record['already_complete']} already complete, "
                  f"{record['failed']} failed in {duration(record['wall_seconds'])}; record: "
                  f"{results / 'benchmarks' / (suite.name + '.json')}")
    if suite.figure == "testbed":
        from harness.reports.testbed import summary_lines, testbed_table, write_testbed

        png, csv = write_testbed(results, suites.experiments(suite))
        for line in summary_lines(testbed_table(results, suites.experiments(suite))):
            console.print(line)
        console.print(f"figure: {png} (its numbers: {csv})")
    if not leaderboard:
        return
    from harness.reports.page import write_leaderboard
    from harness.reports.rows import load_board
    from harness.reports.summary import best_rows

    try:
        board = load_board(results, warn=lambda m: console.print(f"warning: {m}"))
    except UserError as exc:
        console.print(f"no leaderboard: {exc}")
        return
    out = write_leaderboard(board, results)
    console.print(best_rows(board.df))
    console.print(f"leaderboard: {', '.join(str(p) for p in out.values())}")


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
