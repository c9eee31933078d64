"""The [ablation] table of a study file, checked: the claim, its factors (each a claimed value and the alternative
it rejects), the start points and the fresh seeds. harness.tuning.ablation runs the design."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from harness.common.dotted import flatten
from harness.common.errors import UserError
from harness.experiment.experiment import Experiment
from harness.experiment.seeds import parse_reporting_seeds
from harness.tuning.space import apply_params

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
