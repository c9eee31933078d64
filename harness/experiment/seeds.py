"""The seed policy, in one place. A run is fully determined by (experiment, seed) on the CPU.

    training envs        seed, seed + 1, ...   (one per parallel env; SB3 seeds Python, NumPy and torch with seed)
    periodic evaluations seed + EVAL_SEED_OFFSET
    final evaluation     seed + FINAL_EVAL_SEED_OFFSET (a fresh env)
    reported runs        small seeds chosen by the user (`--seeds 0-4`), validation seeds (default 0-4)
    tuning trials        >= TUNING_SEED_BASE, derived from (study, sampler seed, trial number): never a seed anything
                         is reported on
    racing               >= RACING_SEED_BASE, derived from (study, sampler seed): the seeds on which a study's leading
                         candidates are re-scored before one is chosen (the same seeds for every candidate: a paired
                         race)

A study's sampler seed is its whole stream of chance: the configurations drawn and the seeds they train on. Two
sampler seeds are independent replicates of the protocol (harness.perf tuning-power counts on it): before, every
sampler seed trained trial 0, the study file's own configuration, on the same seed, so one lucky draw (281 there,
against the 146 it validates at) was in every study, and every study raced on the same seeds (measured:
docs/tuning-findings.md, "Each sampler seed's own trial seeds"). Sampler seed 0, make run's default, keeps the
derivation it always had, so its studies are the studies earlier rounds made. A study resumed with another
--sampler-seed trains its new trials and its race on that sampler seed's seeds.
"""
from __future__ import annotations

import re
import zlib

from harness.common.errors import UserError

EVAL_SEED_OFFSET = 1_000_000
FINAL_EVAL_SEED_OFFSET = 2_000_000
MAX_SEED = 2**31 - 1 - FINAL_EVAL_SEED_OFFSET  # room for the evaluation-seed offsets
TUNING_SEED_BASE = 10_000_000  # tuning seeds are >= this; validation and reported runs use small seeds
RACING_SEED_BASE = TUNING_SEED_BASE + 1_000_000_000  # above every trial seed (< TUNING_SEED_BASE + 10**9)


def eval_seed(seed: int) -> int:
    """Seed of a run's periodic-evaluation env."""
    return seed + EVAL_SEED_OFFSET


def final_eval_seed(seed: int) -> int:
    """Seed of a run's final-evaluation env."""
    return seed + FINAL_EVAL_SEED_OFFSET


def _stream(study_name: str, sampler_seed: int) -> str:
    """The name a study's seeds are hashed from: the study's own at sampler seed 0 (as before sampler seeds
    entered it), the study's and the sampler seed's otherwise."""
    if sampler_seed < 0:
        raise ValueError(f"sampler seed {sampler_seed} is negative")
    return study_name if sampler_seed == 0 else f"{study_name}@sampler{sampler_seed}"


def trial_seeds(study_name: str, trial_number: int, n: int, sampler_seed: int = 0) -> list[int]:
    """Seeds for a tuning trial, derived from (study, sampler seed, trial number) only, and disjoint from the seeds
    below TUNING_SEED_BASE that validation and `harness.train` use."""
    key = f"{_stream(study_name, sampler_seed)}:{trial_number}"
    base = TUNING_SEED_BASE + (zlib.crc32(key.encode()) % 10_000_000) * 100
    return [base + k for k in range(n)]


def racing_seeds(study_name: str, n: int, sampler_seed: int = 0) -> list[int]:
    """Seeds of a study's race, derived from (study, sampler seed) only: above every trial seed (so never a seed a
    candidate was chosen on) and far above the seeds validation, ablation and `harness.train` report on."""
    base = RACING_SEED_BASE + (zlib.crc32(f"{_stream(study_name, sampler_seed)}:racing".encode()) % 1_000_000) * 100
    return [base + k for k in range(n)]


def parse_seeds(text: str) -> list[int]:
    """A seed spec from the command line ('0-4', '3', '0,2,7', '0-2,10-12') as a sorted list of distinct
    non-negative integers."""
    seeds: set[int] = set()
    for part in str(text).split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if not m:
            raise UserError(f"bad seeds {text!r}: use integers >= 0, ranges and commas, e.g. 0-4 or 0,3,7")
        lo = int(m.group(1))
        hi = int(m.group(2)) if m.group(2) is not None else lo
        if hi < lo:
            raise UserError(f"bad seeds {text!r}: range {part} is reversed (write {hi}-{lo})")
        if hi > MAX_SEED:
            raise UserError(f"bad seeds {text!r}: seeds must be <= {MAX_SEED}")
        seeds.update(range(lo, hi + 1))
    return sorted(seeds)


def seed_list(seeds: object) -> list[int]:
    """Seeds as the Python API takes them: an int, a seed spec string as on the command line ('0-4', '0,3,7'),
    or an iterable of ints; checked as the command line checks them (non-negative, at most MAX_SEED)."""
    if isinstance(seeds, str):
        return parse_seeds(seeds)
    items = [seeds] if isinstance(seeds, int) else list(seeds)  # type: ignore[call-overload]
    if any(isinstance(s, bool) or not isinstance(s, int) for s in items):
        raise UserError(f"bad seeds {seeds!r}: give integers, a range, or a spec such as '0-4'")
    if not items:
        raise UserError("seeds is empty: give a seed or several, e.g. seeds=range(5) or seeds='0-4'")
    bad = [s for s in items if not 0 <= s <= MAX_SEED]
    if bad:
        raise UserError(f"bad seeds {bad}: seeds are integers from 0 to {MAX_SEED}")
    return sorted(set(items))


def parse_reporting_seeds(text: str, what: str = "seeds") -> list[int]:
    """Seeds a result is reported on: below TUNING_SEED_BASE, so never a tuning trial's."""
    seeds = parse_seeds(text)
    if max(seeds) >= TUNING_SEED_BASE:
        raise UserError(f"{what} must be below {TUNING_SEED_BASE:,} (tuning seeds start there)")
    return seeds
