"""The table `harness.list` prints: every experiment file in studies/, with its env, algorithm and budget."""
from __future__ import annotations

from pathlib import Path

from rich.table import Table

from harness.common.errors import UserError
from harness.experiment.algorithms import trains
from harness.experiment.files import STUDIES_DIR, experiment_names, load_experiment_file


def experiments_table(width: int = 200, studies_dir: Path | None = None) -> tuple[Table, list[str]]:
    """(the table, what is wrong with each invalid file: "studies/NAME.toml: reason", to print under it); an
    invalid file is also a row marked invalid. One line per experiment at any `width`: descriptions are cut to
    fit, and left out when fewer than 30 columns remain. Algorithms that take no training steps (planners, the
    random agent) show `none` for timesteps, which their study files hold only as a placeholder."""
    rows: list[tuple[str, ...]] = []
    broken: list[str] = []
    studies_dir = STUDIES_DIR if studies_dir is None else studies_dir
    for name in experiment_names(studies_dir):
        try:
            exp, _ = load_experiment_file(name, studies_dir)
        except UserError as exc:
            path, short = str(studies_dir / f"{name}.toml"), f"studies/{name}.toml"
            reason = str(exc).replace(path, short)
            broken.append(reason if short in reason else f"{short}: {reason}")
            rows.append((name, "invalid (below)", "", "", "", reason))
            continue
        budget = (f"{exp.total_episodes:,} episodes" if exp.total_episodes else f"{exp.total_timesteps:,}") \
            if trains(exp.algo) else "none"
        rows.append((name, exp.env_id, exp.algo, budget, str(exp.n_envs), exp.description))
    fixed = ("name", "env", "algo", "budget (steps)", "n_envs")
    widths = [max([len(col)] + [len(r[i]) for r in rows]) for i, col in enumerate(fixed)]
    room = width - sum(widths) - 3 * len(fixed)  # a box column costs its width, two of padding and a separator
    if room < 0:  # too narrow for every column whole: the env ids give way (ellipsis), never the names
        widths[1] = max(12, widths[1] + room)
        room = width - sum(widths) - 3 * len(fixed)
    table = Table(show_edge=False, caption=None if room >= 30 else "(descriptions: a wider terminal shows them)")
    for col, w in zip(fixed, widths):  # never cut: names are what a user looks up
        table.add_column(col, justify="right" if col in ("budget (steps)", "n_envs") else "left", no_wrap=True, width=w,
                         overflow="ellipsis")
    if room >= 30:
        table.add_column("description", no_wrap=True, overflow="ellipsis", width=room - 2)
    for row in rows:
        table.add_row(*(row if room >= 30 else row[:-1]))
    return table, broken
