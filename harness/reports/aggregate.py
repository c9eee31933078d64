"""Across envs: the normalised IQM of each algorithm (stratified bootstrap CI) and, per env, the probability that
value-based methods beat policy-gradient ones. Computed from the leaderboard rows, once per command."""
from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from harness.experiment.algorithms import family
from harness.reports.stats import (
    iqm,
    probability_of_improvement,
    probability_of_improvement_ci,
    stratified_bootstrap_ci,
)


def normalised_by_algo(df: pd.DataFrame) -> dict[str, list[list[float]]]:
    """Per algorithm, per env it ran on (sorted), the normalised scores of all its runs there."""
    norm = df[df["normalised_scores"].notna()]
    return {algo: [sum(g[g["env"] == e]["normalised_scores"].tolist(), []) for e in sorted(g["env"].unique())]
            for algo, g in norm.groupby("algo", sort=True)}


def by_algorithm(normalised: dict[str, list[list[float]]]) -> pd.DataFrame:
    """Per algorithm: normalised IQM over every env it ran on, with a stratified-bootstrap 95% CI (runs resampled
    within each env, as rliable does)."""
    rows = []
    for algo, per_env in normalised.items():
        pooled = sum(per_env, [])
        lo, hi = stratified_bootstrap_ci(per_env)
        rows.append({"algo": algo, "family": family(algo), "envs": len(per_env), "runs": len(pooled),
                     "normalised IQM": iqm(pooled), "CI low": lo, "CI high": hi})
    return pd.DataFrame(rows).sort_values("normalised IQM", ascending=False) if rows else pd.DataFrame()


def family_pairs(df: pd.DataFrame) -> pd.DataFrame:
    """Per env: P(value-based beats policy-gradient), pooling each family's runs, with a bootstrap CI."""
    pairs = []
    for env, g in df.groupby("env", sort=True):
        vb: list[float] = sum(g[g["family"] == "value-based"]["scores"].tolist(), [])
        pg: list[float] = sum(g[g["family"] == "policy-gradient"]["scores"].tolist(), [])
        if vb and pg:
            lo, hi = probability_of_improvement_ci(vb, pg)
            pairs.append({"env": env, "P(value-based > policy-gradient)": probability_of_improvement(vb, pg),
                          "CI low": lo, "CI high": hi, "runs": f"{len(vb)} vs {len(pg)}"})
    return pd.DataFrame(pairs)


@dataclass
class Aggregates:
    """What the leaderboard says across envs."""

    by_algo: pd.DataFrame
    """Per algorithm: envs, runs, normalised IQM and its CI (empty when no row has a normalised score)."""
    pairs: pd.DataFrame
    """Per env with both families: P(value-based > policy-gradient) and its CI."""
    normalised: dict[str, list[list[float]]]
    """Per algorithm, per env, the normalised scores of its runs (the performance profile's input)."""


def aggregates(df: pd.DataFrame) -> Aggregates:
    """Everything across envs, each computed once."""
    normalised = normalised_by_algo(df)
    return Aggregates(by_algorithm(normalised), family_pairs(df), normalised)
