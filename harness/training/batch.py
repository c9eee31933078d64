"""One experiment on several seeds, as `harness.train` does it: each seed through the one pool, a line per seed
as it ends, and a table of the run folders."""
from __future__ import annotations

import sys
from pathlib import Path

from rich.console import Console
from rich.table import Table

from harness.experiment.experiment import Experiment
from harness.training.pool import Outcome, run_many


def train_seeds(exp: Experiment, seeds: list[int], results: Path, *, workers: int, force: bool = False,
                command: str | None = None, console: Console | None = None) -> list[Outcome]:
    """Train `exp` on every seed (complete seeds are skipped unless `force`); print progress and a summary."""
    console = console or Console()

    def report(o: Outcome) -> None:
        if o.ok:
            r = o.result
            assert r is not None
            what = "already complete" if r.skipped else f"{r.wall_seconds:.1f} s, {_fps(r.fps)} fps"
            console.print(f"  seed {o.seed}: {r.score_text()} ({what})")
        else:
            console.print(f"  [red]seed {o.seed} failed[/]: {o.error}")

    outcomes = run_many([(exp, s) for s in seeds], results, workers=workers, force=force, command=command,
                        progress_bar=sys.stdout.isatty() and len(seeds) == 1, report=report)
    console.print(summary_table(outcomes, results))
    return outcomes


def _fps(fps: float) -> str:
    return f"{fps:,.0f}" if fps else "-"  # planners and the random agent take no training steps


def summary_table(outcomes: list[Outcome], results: Path) -> Table:
    exact = any(o.result is not None and o.result.exact is not None for o in outcomes)
    table = Table(title=f"run folders under {results}", show_edge=False,
                  caption="* exact expected return of the policy (the env's model): the run's score" if exact else None)
    for col in ("seed", "score" if exact else "final return", "wall s", "fps", "run folder"):
        table.add_column(col, justify="right" if col != "run folder" else "left")
    for o in sorted(outcomes, key=lambda o: o.seed):
        if o.result is not None:
            r = o.result
            shown = f"{r.exact:.2f}*" if r.exact is not None else f"{r.final_mean:.2f} ± {r.final_std:.2f}"
            table.add_row(str(o.seed), shown, f"{r.wall_seconds:.1f}",
                          _fps(r.fps), str(r.path.relative_to(results)))
        else:
            table.add_row(str(o.seed), "[red]failed[/]", "", "", o.error or "")
    return table
