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
from the same start point: the difference of mean objectives with its 95% CI (Welch's t); *supported* when the CI is
above 0, *refuted* when below, else *inconclusive*, and *not tested* when the two values act the same: the same
effective run (an exploration anneal that ends before learning starts, for both values) or identical scores on
every seed. Nothing here is mined from the optimiser's adaptively sampled trials, whose groups are confounded.
"""
from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from harness.experiment.evaluations import learning_starts
from harness.experiment.experiment import Experiment
from harness.reports.stats import mean_difference_ci, side_of_zero
from harness.tuning import scoring
from harness.tuning.ablation_plan import AblationPlan, Factor
from harness.tuning.config import TuneConfig
from harness.tuning.scoring import Scored
from harness.tuning.space import apply_params


@dataclass(kw_only=True)
class Cell(Scored):
    """One configuration of the design, trained on the ablation seeds."""

    start: str
    """claim, best or baseline."""
    label: str
    """What differs from the start point: "the claim", "as validated", "net_arch = [64]", "the full claim"."""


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
        return {1: "supported", -1: "refuted", 0: "inconclusive"}[side_of_zero(self.difference)]


@dataclass
class AblationResult:
    plan: AblationPlan
    cells: list[Cell]
    factors: list[FactorVerdict]
    full: list[FactorVerdict]
    """Per start point: the full claim against the start point as it was (a pseudo-factor)."""
    anneals: dict[str, str] = field(default_factory=dict)
    """DQN's exploration_fraction factor: each value's anneal, counted where it acts (`anneal_words`, filled in by
    the pipeline, which measures the episode length once)."""


def design(plan: AblationPlan, starts: dict[str, dict[str, Any]]) -> list[tuple[str, str, dict[str, Any]]]:
    """Every cell of the design as (start point, label, searched values); `starts`: start point -> its values."""
    cells = []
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
        cells += [(start, label, values) for label, values in variants]
    return cells


def run_ablation(cfg: TuneConfig, plan: AblationPlan, starts: dict[str, dict[str, Any]], workers: int,
                 report: Callable[[str], None] = print) -> AblationResult:
    """Train every cell of the design (`starts`: start point -> its searched hyperparameter values) and judge each
    factor."""
    jobs = [(start, label, values, apply_params(cfg.base, values)) for start, label, values in design(plan, starts)]
    distinct = {exp.config_id() for *_, exp in jobs}
    report(f"ablation: {len(distinct)} configurations x {len(plan.seeds)} seeds (seeds {plan.seeds[0]}-"
           f"{plan.seeds[-1]}) at {cfg.base.total_timesteps:,} steps")
    scored = scoring.score(cfg, [exp for *_, exp in jobs], list(plan.seeds), "ablation", workers, report)
    cells = {(start, label): scoring.as_record(Cell, scored[exp.config_id()], hyperparams=values, start=start,
                                               label=label)
             for start, label, values, exp in jobs if exp.config_id() in scored}
    factors, full = judge(cfg.base, plan, cells)
    return AblationResult(plan, list(cells.values()), factors, full)


def judge(base: Experiment, plan: AblationPlan,
          cells: dict[tuple[str, str], Cell]) -> tuple[list[FactorVerdict], list[FactorVerdict]]:
    """Each factor's verdict per start point (its claim value against its alternative), and the full claim's."""
    factors, full = [], []
    for start in plan.starts:
        for f in plan.factors:
            a = cells.get((start, f"{f.name} = {json.dumps(f.claim)}"))
            b = cells.get((start, f"{f.name} = {json.dumps(f.alternative)}"))
            if a and b:
                same = acts_the_same(base, f.name, a.hyperparams, b.hyperparams)
                if not same and a.values == b.values:
                    same = "identical scores on every seed"
                factors.append(FactorVerdict(start, f, a, b, mean_difference_ci(a.values, b.values), same))
        a, b = cells.get((start, "the full claim")), cells.get((start, "as validated"))
        if a and b:
            whole = Factor("the full claim", "all claimed values", "as validated")
            full.append(FactorVerdict(start, whole, a, b, mean_difference_ci(a.values, b.values)))
    return factors, full


def anneal_words(base: Experiment, plan: AblationPlan, factors: list[FactorVerdict],
                 episode_length: float | None) -> dict[str, str]:
    """For DQN's exploration_fraction factor: each value's anneal as it acts, in steps and episodes."""
    shown = [f for f in plan.factors if f.name == "exploration_fraction"]
    if not shown or base.algo != "dqn" or not episode_length:
        return {}
    cell = next((v.with_claim.hyperparams for v in factors if v.factor.name == "exploration_fraction"), {})
    out = {}
    for f in shown:
        for value in (f.claim, f.alternative):
            after, eps0, last = anneal(base, {**cell, f.name: value})
            out[f"{value:g}"] = (f"epsilon {eps0:.2f} -> {last:.2f} over the {after:,} steps after learning starts "
                                 f"(~{after / episode_length:.0f} episodes)" if after else
                                 f"the anneal ends before learning starts (epsilon {last:.2f} throughout learning)")
    return out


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


def encode(result: AblationResult) -> dict[str, Any]:
    return {"claim": result.plan.claim, "seeds": list(result.plan.seeds), "cells": scoring.encode(result.cells),
            "factors": [{"start": v.start, "factor": v.factor.name, "claim": v.factor.claim,
                         "alternative": v.factor.alternative, "difference": list(v.difference),
                         "verdict": v.verdict, **({"same": v.same} if v.same else {}),
                         "cells": [v.with_claim.label, v.with_alternative.label]}
                        for v in result.factors + result.full]}


def decode(data: dict[str, Any] | None, plan: AblationPlan | None) -> AblationResult | None:
    """The ablation a study saved (for `harness.tune --report`), or None when there is none (or it predates the
    cell labels in its verdicts)."""
    if data is None or plan is None:
        return None
    cells = {(c.start, c.label): c for c in scoring.decode(Cell, data.get("cells", []))}
    factors: list[FactorVerdict] = []
    full: list[FactorVerdict] = []
    for f in data.get("factors", []):
        if "cells" not in f:
            return None
        a, b = (cells.get((f["start"], label)) for label in f["cells"])
        if a is None or b is None:
            return None
        # the interval from the cells' scores, as the ablation computed it, so a study read back is decided by the
        # statistics of today's code (the stored "difference" is what it said when it ran)
        verdict = FactorVerdict(f["start"], Factor(f["factor"], f["claim"], f["alternative"]), a, b,
                                mean_difference_ci(a.values, b.values), f.get("same", ""))
        (full if f["factor"] == "the full claim" else factors).append(verdict)
    return AblationResult(plan, list(cells.values()), factors, full)
