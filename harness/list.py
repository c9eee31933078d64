"""python -m harness.list: every experiment in studies/, with its env, algorithm and budget."""
from __future__ import annotations

from rich.console import Console
from rich.table import Table

from harness.config import load_study, study_names
from harness.errors import ArgumentParser, UserError, cli


@cli
def main(argv: list[str] | None = None) -> int:
    ArgumentParser(prog="python -m harness.list", description=__doc__).parse_args(argv)
    table = Table(show_edge=False)
    for col in ("name", "env", "algo", "timesteps", "n_envs", "description"):
        table.add_column(col, justify="right" if col in ("timesteps", "n_envs") else "left")
    broken = 0
    for name in study_names():
        try:
            exp, _ = load_study(name)
        except UserError as exc:
            broken += 1
            table.add_row(name, "[red]invalid[/]", "", "", "", str(exc))
            continue
        table.add_row(name, exp.env_id, exp.algo, f"{exp.total_timesteps:,}", str(exp.n_envs), exp.description)
    Console(width=200).print(table)
    return 1 if broken else 0


if __name__ == "__main__":
    raise SystemExit(main())
