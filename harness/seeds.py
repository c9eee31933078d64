"""Seed lists from the command line: '0-4', '3', '0,2,7', '0-2,10-12'."""
from __future__ import annotations

import re

from harness.errors import UserError

MAX_SEED = 2**31 - 1 - 2_000_000  # room for the evaluation-seed offsets


def parse_seeds(text: str) -> list[int]:
    """Parse a seed spec into a sorted list of distinct non-negative integers."""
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
