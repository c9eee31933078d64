"""The table `harness.list` prints: every experiment file in studies/, with its env, algorithm and budget."""
from __future__ import annotations

from rich.table import Table

from harness.common.errors import UserError
from harness.experiment.files import experiment_names, load_experiment_file


def experiments_table(width: int = 200) -> tuple[Table, int]:
    """(the table, how many files are invalid); an invalid file is a row saying what is wrong with it. One line
    per experiment at any `width`: descriptions are cut to fit, and left out when fewer than 30 columns remain."""
    rows: list[tuple[str, ...]] = []
    broken = 0
    for name in experiment_names():
        try:
            exp, _ = load_experiment_file(name)
        except UserError as exc:
            broken += 1
            rows.append((name, "invalid", "", "", "", str(exc)))
            continue
        rows.append((name, exp.env_id, exp.algo, f"{exp.total_timesteps:,}", str(exp.n_envs), exp.description))
    fixed = ("name", "env", "algo", "timesteps", "n_envs")
    widths = [max([len(col)] + [len(r[i]) for r in rows]) for i, col in enumerate(fixed)]
    room = width - sum(widths) - 3 * len(fixed)  # a box column costs its width, two of padding and a separator
    table = Table(show_edge=False, caption=None if room >= 30 else "(descriptions: a wider terminal shows them)")
    for col, w in zip(fixed, widths):  # never cut: names are what a user looks up
        table.add_column(col, justify="right" if col in ("timesteps", "n_envs") else "left", no_wrap=True, width=w)
    if room >= 30:
        table.add_column("description", no_wrap=True, overflow="ellipsis", width=room - 2)
    for row in rows:
        table.add_row(*(row if room >= 30 else row[:-1]))
    return table, broken
