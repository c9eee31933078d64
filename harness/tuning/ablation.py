"""Claims tested by a designed experiment: an ablation from a study's validated configurations.

    [ablation]
    claim = "lecture notes 004: one hidden layer of 64 tanh units, ..."   # what is being tested, one line
    from = ["claim"]                # start points: "claim", "best", "baseline" (below)
    seeds = "100-104"               # fresh seeds: disjoint from tuning (>= 10,000,000) and validation seeds
    [ablation.factors]
    "policy_kwargs.net_arch" = {claim = [64], alternative = [256, 256]}
    learning_rate = {claim = 0.02, alternative = 0.0023}

Start points:
- "claim": the claimed configuration (the validated best tuned configuration with every factor at the claim's
  value), and from it each factor alone set to its alternative: 1 + factors configurations. Each factor's verdict
  is "does this part of the claim matter, the rest of the claim held?".
- "best" (or "baseline"): the validated best tuned configuration (or the study file's own) as it is, each factor
  set to the claim's value and to its alternative with everything else held, plus the full claim: up to
  1 + 2 x factors + 1 configurations.
Each configuration trains on the ablation seeds at the study's budget into results/studies/<study>/ablation/
(configurations that coincide share their runs). A factor's verdict compares its claim value with its alternative
from the same start point: the difference of mean objectives with a 95% bootstrap CI; *supported* when the CI is
above 0, *refuted* when below, else *inconclusive*, and *not tested* when the two values act the same: the same
effective run (an exploration anneal that ends before learning starts, for both values) or identical scores on
every seed. Nothing here is mined from the optimiser's adaptively sampled trials, whose groups are confounded.
"""
from __future__ import annotations

import json
import statistics
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from harness.common.dotted import flatten
from harness.common.errors import UserError
from harness.experiment.evaluations import learning_starts
from harness.experiment.experiment import Experiment
from harness.experiment.seeds import parse_reporting_seeds
from harness.reports.stats import bootstrap_ci, mean_difference_ci
from harness.training.pool import run_many
from harness.tuning.space import apply_params
from harness.tuning.study import TuneConfig

STARTS = ("claim", "best", "baseline")


@dataclass(frozen=True)
class Factor:
    name: str
    """A dotted hyperparameter name."""
    claim: Any
    alternative: Any


@dataclass(frozen=True)
class AblationPlan:
    """The study file's [ablation] table, checked."""

    claim: str
    factors: tuple[Factor, ...]
    starts: tuple[str, ...] = ("claim",)
    seeds: tuple[int, ...] = (100, 101, 102, 103, 104)


def parse_ablation(table: dict[str, Any] | None, base: Experiment, validation_seeds: list[int]) -> AblationPlan | None:
    """The [ablation] table (None when the study file has none); every configuration it can make is validated."""
    if not table:
        return None
    unknown = set(table) - {"claim", "from", "seeds", "factors"}
    if unknown:
        raise UserError(f"[ablation]: unknown key(s) {', '.join(sorted(unknown))}; allowed: claim, from, seeds, factors")
    starts = table.get("from", ["claim"])
    if not isinstance(starts, list) or not starts or any(s not in STARTS for s in starts):
        raise UserError(f"[ablation] from must be a list of {', '.join(STARTS)}, got {starts!r}")
    seeds = parse_reporting_seeds(str(table.get("seeds", "100-104")), "[ablation] seeds")
    if len(seeds) < 5:
        raise UserError(f"[ablation] seeds: at least 5 seeds for a verdict, got {len(seeds)}")
    if set(seeds) & set(validation_seeds):
        raise UserError(f"[ablation] seeds {sorted(set(seeds) & set(validation_seeds))} are validation seeds; "
                        "an ablation needs fresh ones")
    raw = table.get("factors")
    if not isinstance(raw, dict) or not raw:
        raise UserError("[ablation] needs a [ablation.factors] table: name = {claim = ..., alternative = ...}")
    factors = []
    for name, spec in flatten(raw, is_leaf=lambda v: "claim" in v or "alternative" in v).items():
        if not isinstance(spec, dict) or set(spec) != {"claim", "alternative"}:
            raise UserError(f"[ablation.factors] {name}: expected {{claim = ..., alternative = ...}}, got {spec!r}")
        for value in (spec["claim"], spec["alternative"]):
            try:
                apply_params(base, {name: value})
            except UserError as exc:
                raise UserError(f"[ablation.factors] {name}: {exc}") from None
        factors.append(Factor(name, spec["claim"], spec["alternative"]))
    return AblationPlan(str(table.get("claim", "")), tuple(factors), tuple(starts), tuple(seeds))


@dataclass
class Cell:
    """One configuration of the design, trained on the ablation seeds."""

    start: str
    """claim, best or baseline."""
    label: str
    """What differs from the start point: "the claim", "as validated", "net_arch = [64]", "the full claim"."""
    hyperparams: dict[str, Any]
    config_id: str
    values: list[float]
    mean: float
    ci: tuple[float, float]


@dataclass
class FactorVerdict:
    start: str
    factor: Factor
    with_claim: Cell
    with_alternative: Cell
    difference: tuple[float, float, float]
    same: str = ""
    """Why the two values act the same ("" when they do not): then nothing was tested."""

    @property
    def verdict(self) -> str:
        if self.same:
            return "not tested"
        lo, hi = self.difference[1], self.difference[2]
        return "supported" if lo > 0 else "refuted" if hi < 0 else "inconclusive"


@dataclass
class AblationResult:
    plan: AblationPlan
    cells: list[Cell]
    factors: list[FactorVerdict]
    full: list[FactorVerdict]
    """Per start point: the full claim against the start point as it was (a pseudo-factor)."""


def run_ablation(cfg: TuneConfig, plan: AblationPlan, starts: dict[str, dict[str, Any]], workers: int,
                 report: Callable[[str], None] = print) -> AblationResult:
    """Train every cell of the design (`starts`: start point -> its searched hyperparameter values)."""
    cells: dict[tuple[str, str], Cell] = {}
    jobs: list[tuple[str, str, dict[str, Any], Experiment]] = []
    claimed = {f.name: f.claim for f in plan.factors}
    for start in plan.starts:
        source = "best" if start == "claim" else start
        if source not in starts:
            continue
        own = {**starts[source], **claimed} if start == "claim" else dict(starts[source])
        variants = [("the claim" if start == "claim" else "as validated", own)]
        for f in plan.factors:
            variants += [(f"{f.name} = {json.dumps(f.claim)}", {**own, f.name: f.claim}),
                         (f"{f.name} = {json.dumps(f.alternative)}", {**own, f.name: f.alternative})]
        if start != "claim":
            variants.append(("the full claim", {**own, **claimed}))
        for label, values in variants:
            jobs.append((start, label, values, apply_params(cfg.base, values)))
    root = cfg.study_dir / "ablation"
    distinct = {exp.config_id(): exp for *_, exp in jobs}
    report(f"ablation: {len(distinct)} configurations x {len(plan.seeds)} seeds (seeds {plan.seeds[0]}-"
           f"{plan.seeds[-1]}) at {cfg.base.total_timesteps:,} steps")
    outcomes = run_many([(exp, s) for exp in distinct.values() for s in plan.seeds], root, workers=workers,
                        command=cfg.command, long_lived=True)
    scores: dict[str, list[float]] = {}
    for o in sorted(outcomes, key=lambda o: o.seed):
        if o.ok and o.result is not None:
            scores.setdefault(o.exp.config_id(), []).append(cfg.objective.of_run(o.result.path, learning_starts(o.exp)))
        else:
            report(f"  ablation run failed: {o.exp.config_id()} seed {o.seed}: {o.error}")
    for start, label, values, exp in jobs:
        vals = scores.get(exp.config_id(), [])
        if vals:
            cells[(start, label)] = Cell(start, label, values, exp.config_id(), vals, statistics.fmean(vals),
                                         bootstrap_ci(vals))
    factors, full = [], []
    for start in plan.starts:
        for f in plan.factors:
            a = cells.get((start, f"{f.name} = {json.dumps(f.claim)}"))
            b = cells.get((start, f"{f.name} = {json.dumps(f.alternative)}"))
            if a and b:
                same = acts_the_same(cfg.base, f.name, a.hyperparams, b.hyperparams)
                if not same and a.values == b.values:
                    same = "identical scores on every seed"
                factors.append(FactorVerdict(start, f, a, b, mean_difference_ci(a.values, b.values), same))
        a, b = cells.get((start, "the full claim")), cells.get((start, "as validated"))
        if a and b:
            whole = Factor("the full claim", "all claimed values", "as validated")
            full.append(FactorVerdict(start, whole, a, b, mean_difference_ci(a.values, b.values)))
    return AblationResult(plan, list(cells.values()), factors, full)


def anneal(base: Experiment, values: dict[str, Any]) -> tuple[int, float, float]:
    """DQN's exploration as it acts: (env steps of annealing after learning starts, epsilon when learning starts,
    final epsilon). SB3 anneals epsilon linearly from exploration_initial_eps to exploration_final_eps over
    exploration_fraction x total_timesteps steps from step 0, but acts uniformly at random until learning_starts
    whatever epsilon is: only the part of the anneal after learning_starts changes what a run does."""
    exp = apply_params(base, values)
    hp = exp.hyperparams
    total, start = exp.total_timesteps, learning_starts(exp)
    spec = exp.algo_spec().parameters()

    def value(name: str) -> float:
        return float(hp[name] if name in hp else spec[name].default)

    first, last, ends = value("exploration_initial_eps"), value("exploration_final_eps"), \
        value("exploration_fraction") * total
    at_start = last if ends <= start else first + (last - first) * start / ends
    return max(0, round(ends - start)), at_start, last


def acts_the_same(base: Experiment, name: str, a: dict[str, Any], b: dict[str, Any]) -> str:
    """Why configurations `a` and `b` (differing in factor `name`) make the same runs, or "" when they need not.
    Known case: DQN's exploration anneal, when both values end it before learning starts (SB3 acts at random
    until then, and at the final epsilon after)."""
    if base.algo != "dqn" or name not in ("exploration_fraction", "exploration_initial_eps"):
        return ""
    (after_a, _, end_a), (after_b, _, end_b) = anneal(base, a), anneal(base, b)
    if after_a == after_b == 0 and end_a == end_b:
        start = learning_starts(base)
        return (f"both anneals end before learning starts (step {start:,}): epsilon is {end_a:g} from then on "
                "either way")
    return ""


def save(path: Path, result: AblationResult) -> None:
    from harness.common.fileio import write_text

    data = {"claim": result.plan.claim, "seeds": list(result.plan.seeds),
            "cells": [c.__dict__ for c in result.cells],
            "factors": [{"start": v.start, "factor": v.factor.name, "claim": v.factor.claim,
                         "alternative": v.factor.alternative, "difference": list(v.difference),
                         "verdict": v.verdict, **({"same": v.same} if v.same else {}),
                         "cells": [v.with_claim.label, v.with_alternative.label]}
                        for v in result.factors + result.full]}
    write_text(path, json.dumps(data, indent=2, default=str) + "\n")


def load(path: Path, plan: AblationPlan) -> AblationResult | None:
    """The ablation a study saved (for `harness.tune --report`), or None when there is none (or it predates the
    cell labels in its verdicts)."""
    if not path.is_file():
        return None
    data = json.loads(path.read_text())
    cells = {(c["start"], c["label"]): Cell(**{**c, "ci": tuple(c["ci"])}) for c in data.get("cells", [])}
    factors: list[FactorVerdict] = []
    full: list[FactorVerdict] = []
    for f in data.get("factors", []):
        if "cells" not in f:
            return None
        a, b = (cells.get((f["start"], label)) for label in f["cells"])
        if a is None or b is None:
            return None
        verdict = FactorVerdict(f["start"], Factor(f["factor"], f["claim"], f["alternative"]), a, b,
                                tuple(f["difference"]), f.get("same", ""))
        (full if f["factor"] == "the full claim" else factors).append(verdict)
    return AblationResult(plan, list(cells.values()), factors, full)
