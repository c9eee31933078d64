"""Where things live: the project's studies/, your workspace results/, and the published benchmark.

`results/` is your workspace: every command trains and reports there by default, and git ignores it, so a fresh
clone's `harness.train NAME` trains and no command leaves the tree dirty. `results/published/` is the published
benchmark (its run folders, leaderboard, study and performance figures), committed; commands read or write it
only when given `--published`.
"""
from __future__ import annotations

import os
from pathlib import Path

PROJECT_ROOT = Path(__file__).resolve().parents[2]
STUDIES_DIR = PROJECT_ROOT / "studies"
RESULTS_ENV_VAR = "HARNESS_RESULTS"
WORKSPACE_DIR = PROJECT_ROOT / "results"
PUBLISHED_DIR = WORKSPACE_DIR / "published"


def results_dir(override: str | os.PathLike | None = None, published: bool = False) -> Path:
    """The results root: `--results DIR` if given, else the published benchmark with `--published`, else
    $HARNESS_RESULTS, else your workspace `results/` at the project root."""
    if override:
        return _folder(Path(override).expanduser().resolve(), "--results")
    if published:
        return PUBLISHED_DIR
    env = os.environ.get(RESULTS_ENV_VAR)
    if env:
        return _folder(Path(env).expanduser().resolve(), f"${RESULTS_ENV_VAR}")
    return WORKSPACE_DIR


def _folder(path: Path, what: str) -> Path:
    """A results root must be a folder (or not exist yet): a file there is refused before anything is written."""
    if path.exists() and not path.is_dir():
        from harness.common.errors import UserError

        raise UserError(f"{what} {path} is a file, not a folder; give a folder for results (it is made if missing)")
    return path


def describe(results: Path) -> str:
    """Which set of results a report read: the published benchmark, your workspace, or a folder."""
    results = Path(results).resolve()
    if results == PUBLISHED_DIR.resolve():
        return f"the published benchmark ({results})"
    if results == WORKSPACE_DIR.resolve():
        return f"your workspace ({results}; the published benchmark is read with --published)"
    return str(results)
