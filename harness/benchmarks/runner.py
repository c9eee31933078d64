"""Running a benchmark suite: every (experiment, seed) of the suite as its own process in the one pool, longest
expected first, with live progress and an ETA; complete runs skipped (an interrupted suite resumes), failures
recorded while the others go on; the suite's record (machine, commit, wall time, every job) written to
<results>/benchmarks/SUITE.json, also when interrupted."""
from __future__ import annotations

import dataclasses
import json
import time
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from rich.console import Console, Group
from rich.live import Live
from rich.table import Table
from rich.text import Text

from harness.common.errors import UserError
from harness.common.fileio import write_json
from harness.common.format import duration
from harness.experiment import suites
from harness.experiment.validate import validate
from harness.training.pool import Outcome, run_many
from harness.training.progress import Tracker, estimate, past_runs
from harness.training.provenance import git_state, machine_description, package_versions

QUIET_ABOVE = 500
"""Suites with more runs than this print no line per finished run (failures are still printed)."""


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


def _commit_of(run_path: Path) -> str | None:
    try:
        return json.loads((run_path / "meta.json").read_text())["git"]["commit"]
    except (OSError, ValueError, KeyError, TypeError):
        return None


def run_suite(suite: suites.Suite, seeds: list[int] | None, results: Path, *, workers: int, force: bool = False,
              command: str | None = None, console: Console | None = None,
              tensorboard: bool = False, cluster: Any = None, address: str | None = None) -> dict[str, Any]:
    """Run every (experiment, seed) of `suite` into `results`; return (and write) the suite's record. `seeds`
    (--seeds) replaces the suite's seeds; None runs each experiment on its own (the entry's, else the suite's).
    `tensorboard` adds TensorBoard logs to the runs it trains (it changes no run's config-id). With `cluster` (a
    connected distributed.Client to the scheduler at `address`) the runs are made by its workers and brought
    home (harness.cluster.dask_pool); `workers` is then the cluster's thread count, for the ETA."""
    console = console or Console()
    planned = suites.experiments_with_seeds(suite, seeds)  # every entry validated before anything starts
    if tensorboard:
        planned = [(validate(dataclasses.replace(e, tensorboard=True)), s) for e, s in planned]
    past = past_runs(results)
    # longest expected first (unknown counts as long): the last minutes are not one long run on one busy core
    planned = sorted(planned, key=lambda p: -(estimate(p[0], past) or float("inf")))
    exps = [exp for exp, _ in planned]
    jobs = [(exp, seed) for exp, own in planned for seed in own]
    all_seeds = sorted({seed for _, own in planned for seed in own})
    tracker = Tracker(jobs, workers, past=past)
    # thousands of small runs (the testbed): the progress line and the record say it all, not a line per run
    quiet_runs = len(jobs) > QUIET_ABOVE
    record: dict[str, Any] = {"suite": suite.name, "description": suite.description, "seeds": all_seeds, "workers": workers,
              "command": command, "started_at": _now(), "machine": machine_description(), "git": git_state(),
              "packages": package_versions(), "pool": f"dask {address}" if cluster is not None else "local",
              "jobs": []}
    started = time.perf_counter()

    def report(o: Outcome) -> None:
        tracker.finish(o)
        job = {"experiment": o.exp.name, "config_id": o.exp.config_id(), "env_id": o.exp.env_id,
               "algo": o.exp.algo, "seed": o.seed}
        if o.result is not None:
            r = o.result
            job.update(status="already complete" if r.skipped else "trained", wall_seconds=r.wall_seconds,
                       final_return=r.final_mean, run_folder=str(r.path.relative_to(results)),
                       commit=_commit_of(r.path))
            if not r.skipped:
                job.update(worker=o.worker or "local", bytes_shipped=o.shipped)
            if not r.skipped and not quiet_runs:
                console.print(f"[green]done[/] {o.exp.name} seed {o.seed}: {r.score_text()} "
                              f"({duration(r.wall_seconds)})  [dim]{tracker.line()}[/]")
        else:
            job.update(status="failed", error=o.error, worker=o.worker or "local")
            console.print(f"[red]FAILED[/] {o.exp.name} seed {o.seed}: {o.error}  [dim]{tracker.line()}[/]")
        record["jobs"].append(job)

    def render() -> Group:
        return Group(Text(tracker.line(), style="bold"), *(Text(x) for x in tracker.running_lines()))

    where = f"on the Dask cluster at {address} ({workers} worker thread(s))" if cluster is not None else \
        f"{workers} worker(s)"
    counts = sorted({len(own) for _, own in planned})
    per = f"{counts[0]} seeds" if len(counts) == 1 else f"{counts[0]}-{counts[-1]} seeds each"
    console.print(f"[bold]suite {suite.name}[/]: {len(exps)} experiments x {per} = {len(jobs)} runs, "
                  f"{where}, results in {results}")
    status = "interrupted"
    try:
        with Live(get_renderable=render, console=console, refresh_per_second=1, transient=True,
                  redirect_stdout=False, redirect_stderr=False) as live:
            if cluster is not None:
                from harness.cluster.dask_pool import run_on_cluster

                run_on_cluster(jobs, results, cluster, address=address or "", force=force, command=command,
                               report=report, on_start=tracker.start, poll=live.refresh)
            else:
                run_many(jobs, results, workers=workers, force=force, command=command, processes=True,
                         report=report, on_start=tracker.start, poll=live.refresh)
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
