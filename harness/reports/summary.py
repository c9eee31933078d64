"""The short form of a leaderboard for a terminal: one line per env, its best configuration with the IQM's CI."""
from __future__ import annotations

import pandas as pd
from rich.table import Table


def best_rows(df: pd.DataFrame) -> Table:
    """Per env, the top row of the leaderboard (rows are sorted by IQM within each env)."""
    table = Table(title="best per env (the full tables are in the leaderboard files)", show_edge=False)
    for col in ("env", "best", "config", "IQM [95% CI]", "normalised", "seeds"):
        table.add_column(col)
    for env, rows in df.groupby("env", sort=True):
        r = rows.iloc[0]
        norm = "" if r["normalised_iqm"] is None or r["normalised_iqm"] != r["normalised_iqm"] else f"{r['normalised_iqm']:.3f}"
        table.add_row(env, r["experiment"], r["config"], f"{r['iqm']:.2f} [{r['iqm_low']:.2f}, {r['iqm_high']:.2f}]",
                      norm, str(r["seeds"]))
    return table
