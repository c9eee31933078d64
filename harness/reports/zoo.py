"""The classic rows beside RL Zoo: its own code re-run here (`python -m harness.perf zoo`, run folders under
`<results>/zoo/`) and the figure its benchmark.md reports. Reads folders only; never trains.

A side's score per seed is the mean return of our final evaluation (the same episodes, evaluation seeds and envs on
both sides); a side's summary is the IQM with its 95% bootstrap CI, as the leaderboard's rows; the two sides are
compared by the difference of their means with its 95% CI and p (Welch's t-test), over the seeds both have.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from harness.reports.stats import bootstrap_ci, iqm, mean_difference_ci, side_of_zero, welch_p

ZOO_DIR = "zoo"
COMPLETE = "complete"

REPORTED = {  # rl-baselines3-zoo benchmark.md (at commit 0088472b8c): one run each, LunarLander as v2, evaluated
    # over ~150,000 steps of the deterministic policy; row -> (mean reward, n_timesteps)
    "cartpole_dqn": (500.0, 50_000), "cartpole_a2c": (500.0, 500_000), "cartpole_ppo": (500.0, 100_000),
    "lunarlander_dqn": (154.382, 100_000), "lunarlander_a2c": (155.751, 200_000), "lunarlander_ppo": (242.119, 1_000_000),
}
"""What RL Zoo reports for each classic row: a single seed of older SB3 releases, never a result of ours."""


def zoo_dir(results: Path, row: str, seed: int, timesteps: int | None = None) -> Path:
    """An RL Zoo run's folder; a run at another budget than the study file's gets a folder of its own."""
    return _row_dir(results, row, timesteps) / f"seed_{seed}"


def _row_dir(results: Path, row: str, timesteps: int | None) -> Path:
    return Path(results) / ZOO_DIR / (row if not timesteps else f"{row}@{timesteps}")


def zoo_score(path: Path) -> float | None:
    """The score of the RL Zoo run in folder `path`, or None while it is not complete."""
    if not (path / COMPLETE).is_file():
        return None
    return float(json.loads((path / "final.json").read_text())["mean_return"])


def zoo_scores(results: Path, row: str, timesteps: int | None = None) -> dict[int, float]:
    """seed -> score of every complete RL Zoo run of `row` under `results`."""
    root = _row_dir(results, row, timesteps)
    found = {int(p.name.removeprefix("seed_")): zoo_score(p) for p in root.glob("seed_*")} if root.is_dir() else {}
    return {seed: v for seed, v in sorted(found.items()) if v is not None}


@dataclass
class Side:
    scores: dict[int, float]

    @property
    def iqm(self) -> float:
        return iqm(list(self.scores.values())) if self.scores else float("nan")

    @property
    def ci(self) -> tuple[float, float]:
        return bootstrap_ci(list(self.scores.values()), iqm)

    def text(self, digits: int = 1) -> str:
        if not self.scores:
            return "not run"
        lo, hi = self.ci
        return f"{self.iqm:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


@dataclass
class Comparison:
    """Ours against RL Zoo re-run here, on the seeds both sides have."""

    row: str
    ours: Side
    zoo: Side
    difference: tuple[float, float, float]
    """mean(ours) - mean(zoo), CI low, CI high."""
    welch: float

    @property
    def seeds(self) -> list[int]:
        return sorted(set(self.ours.scores) & set(self.zoo.scores))

    @property
    def same(self) -> int:
        """Seeds on which both sides scored the same (to 1e-6): RL Zoo's code and ours trained the same policy."""
        return sum(abs(self.ours.scores[s] - self.zoo.scores[s]) <= 1e-6 for s in self.seeds)

    @property
    def same_text(self) -> str:
        return f"{self.same} of {len(self.seeds)}"

    @property
    def difference_text(self) -> str:
        d, lo, hi = self.difference
        if d != d:
            return "-"
        return f"{d:+.1f}" if lo != lo else f"{d:+.1f} [{lo:+.1f}, {hi:+.1f}]"

    @property
    def welch_text(self) -> str:
        """Welch's p, or why there is none (no spread on either side: scipy's t-test is undefined)."""
        if self.welch == self.welch:
            return f"{self.welch:.2f}"
        return "- (no spread)" if len(self.seeds) >= 2 else "-"

    @property
    def verdict(self) -> str:
        """What the difference's CI allows: "above" / "below" when it excludes 0, else "cannot be told apart"; and
        where both codes scored the same on every seed, that (a stronger statement than any interval)."""
        if not self.seeds:
            return "no seed run on both sides"
        if self.same == len(self.seeds):
            return "the same, seed for seed"
        if self.difference[1] != self.difference[1]:  # nan: fewer than 2 seeds a side
            return "too few seeds to tell"
        return {1: "above", -1: "below", 0: "cannot be told apart"}[side_of_zero(self.difference)]


def compare(row: str, ours: dict[int, float], zoo: dict[int, float]) -> Comparison:
    both = sorted(set(ours) & set(zoo))
    a, b = [ours[s] for s in both], [zoo[s] for s in both]
    diff = mean_difference_ci(a, b) if both else (float("nan"),) * 3
    p = welch_p(a, b) if len(both) >= 2 else float("nan")
    return Comparison(row, Side({s: ours[s] for s in both}), Side({s: zoo[s] for s in both}), diff, p)


def reported_text(row: str) -> str:
    value, steps = REPORTED[row]
    return f"{value:.1f} ({steps:,} steps; reported by RL Zoo, v2, 1 seed)" if "lunar" in row else \
        f"{value:g} ({steps:,} steps; reported by RL Zoo, 1 seed)"


def zoo_line(results: Path) -> str:
    """One sentence on RL Zoo's re-run under `results`: how many runs of which rows, what they cost, with what."""
    from harness.common.format import duration

    metas = [json.loads((p.parent / "meta.json").read_text())
             for p in sorted((Path(results) / ZOO_DIR).glob("*/seed_*/complete"))]
    if not metas:
        return "RL Zoo not re-run here yet: `python -m harness.perf zoo --published` trains its side."
    rows = sorted({m["row"] for m in metas}, key=list(REPORTED).index)
    wall = sum(m["wall_seconds"] for m in metas)
    versions = sorted({f"rl_zoo3 {m['packages'].get('rl_zoo3')}, SB3 {m['packages'].get('stable-baselines3')}"
                       for m in metas})
    days = sorted({m["ended_at"][:10] for m in metas})
    return (f"RL Zoo re-run here (`python -m harness.perf zoo --published`, its table and per-seed scores in "
            f"bench.md): {len(metas)} runs of {', '.join(rows)}; their own wall times add up to {duration(wall)} "
            f"(two at a time on this machine's 2 cores); {'; '.join(versions)}; "
            f"{days[0]}{' to ' + days[-1] if len(days) > 1 else ''}.")


