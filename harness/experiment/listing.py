"""The table `harness.list` prints: every experiment file in studies/, with its env, algorithm and budget."""
from __future__ import annotations

from rich.table import Table

from harness.common.errors import UserError
from harness.experiment.files import experiment_names, load_experiment_file


def experiments_table() -> tuple[Table, int]:
    """(the table, how many files are invalid); an invalid file is a row saying what is wrong with it."""
    table = Table(show_edge=False)
    for col in ("name", "env", "algo", "timesteps", "n_envs", "description"):
        table.add_column(col, justify="right" if col in ("timesteps", "n_envs") else "left")
    broken = 0
    for name in experiment_names():
        try:
            exp, _ = load_experiment_file(name)
        except UserError as exc:
            broken += 1
            table.add_row(name, "[red]invalid[/]", "", "", "", str(exc))
            continue
        table.add_row(name, exp.env_id, exp.algo, f"{exp.total_timesteps:,}", str(exp.n_envs), exp.description)
    return table, broken
