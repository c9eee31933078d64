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


def value(v: object) -> str:
    """A hyperparameter's value for a table: floats to 4 significant digits (0.09765, 2.3e-05; best.toml and the
    JSON files keep every digit), lists and tables as JSON ([64, 64]), names as they are (tanh)."""
    import json

    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, (list, tuple, dict)):
        return json.dumps(v)
    return str(v)


def params(values: dict[str, object]) -> str:
    """`batch_size=32, learning_rate=0.003409, policy_kwargs.net_arch=[32]`: a configuration on one line, by name."""
    return ", ".join(f"{k}={value(v)}" for k, v in sorted(values.items()))


def seeds(values: list[int] | tuple[int, ...]) -> str:
    """`0-4` for a range, `0,2,7` for scattered seeds, `10-25,34-41` for runs of three or more, `none` for none: how
    the commands take seeds (harness.experiment.seeds.parse_seeds reads each back), and how tables show them. The
    order given is kept."""
    values = list(values)
    if not values:
        return "none"
    if values == list(range(values[0], values[-1] + 1)):
        return f"{values[0]}-{values[-1]}" if len(values) > 1 else str(values[0])
    runs: list[list[int]] = []
    for v in values:
        if runs and v == runs[-1][-1] + 1:
            runs[-1].append(v)
        else:
            runs.append([v])
    return ",".join(f"{r[0]}-{r[-1]}" if len(r) >= 3 else ",".join(map(str, r)) for r in runs)
