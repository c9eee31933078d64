"""How figures are written for people."""
from __future__ import annotations


def duration(seconds: float) -> str:
    """`1h02m`, `3m05s`, `42s`."""
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}h{m:02d}m" if h else (f"{m}m{s:02d}s" if m else f"{s}s")


def utc_now() -> str:
    """The time now in UTC, to the second, as run folders and records write it: `2026-12-17T08:40:00+00:00`."""
    from datetime import UTC, datetime

    return datetime.now(UTC).isoformat(timespec="seconds")


def count(n: int, word: str, plural: str | None = None) -> str:
    """`1 env`, `2 envs`, `1,000 runs`: a number and its noun, agreeing."""
    return f"{n:,} {word if n == 1 else plural or word + 's'}"
