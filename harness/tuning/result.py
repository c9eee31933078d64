"""StudyResult: everything a finished study decided and measured, the one value the pipeline returns and the
report and every output file are made from."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import optuna

from harness.tuning.ablation import AblationResult
from harness.tuning.claims import Exploratory, Importances
from harness.tuning.config import TuneConfig
from harness.tuning.racing import Race
from harness.tuning.validation import Validation


@dataclass
class StudyResult:
    """Everything a finished study decided and measured; the report and every output file are made from it."""

    cfg: TuneConfig
    study: optuna.Study
    race: Race | None = None
    validation: Validation = field(default_factory=lambda: Validation([]))
    ablation: AblationResult | None = None
    importances: Importances | None = None
    exploratory: Exploratory | None = None
    episode_length: float | None = None
    """The random policy's mean episode length on the env (DQN's anneal lengths in episodes), measured once."""
    ablation_pending: str | None = None
    """Why the study's ablation is not in `ablation` when it has one to run: "running" (validation has answered and
    the ablation is about to train: the files written now say so) or "not run" (`--report` of a study stopped
    before its ablation ended, or made with --no-ablation)."""
    cost: dict[str, Any] = field(default_factory=dict)
    """cost.json: workers, wall seconds by stage, env steps by stage."""
