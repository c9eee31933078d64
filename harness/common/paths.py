"""Where things live: the project's studies/ and results/, and the --results / HARNESS_RESULTS override."""
from __future__ import annotations

import os
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parents[2]
STUDIES_DIR = PROJECT_ROOT / "studies"
RESULTS_ENV_VAR = "HARNESS_RESULTS"


def results_dir(override: str | os.PathLike | None = None) -> Path:
    """The results root: `--results DIR` if given, else $HARNESS_RESULTS, else `results/` at the project root."""
    if override:
        return Path(override).expanduser().resolve()
    env = os.environ.get(RESULTS_ENV_VAR)
    if env:
        return Path(env).expanduser().resolve()
    return PROJECT_ROOT / "results"
