"""Dotted keys: `policy_kwargs.net_arch` names `{"policy_kwargs": {"net_arch": ...}}`.

One convention for `--set`, the `[search]` table, Optuna's parameter names and best.toml: a dotted path walks into
nested tables, and a *leaf* is anything that is not itself a table of further keys (a schedule such as
`{linear = [1e-3, 0]}` or a search distribution such as `{choice = [...]}` is one value, not a level).
"""
from __future__ import annotations

from collections.abc import Callable
from typing import Any

from harness.common.errors import UserError

SCHEDULE_KINDS = ("linear", "linear_to_zero", "constant")


def is_schedule(value: Any) -> bool:
    """`{linear = [...]}`, `{linear_to_zero = x}` or `{constant = x}`: a table that is one hyperparameter value."""
    return isinstance(value, dict) and len(value) == 1 and next(iter(value)) in SCHEDULE_KINDS


def set_path(table: dict[str, Any], dotted: str, value: Any, where: str = "") -> None:
    """Set `table[a][b][c] = value` for `dotted = "a.b.c"`, creating the tables on the way."""
    parts = dotted.split(".")
    for part in parts[:-1]:
        nxt = table.setdefault(part, {})
        if not isinstance(nxt, dict):
            raise UserError(f"{where or dotted}: {part!r} holds {nxt!r}, not a table")
        table = nxt
    table[parts[-1]] = value


def flatten(table: dict[str, Any], is_leaf: Callable[[Any], bool] = is_schedule,
            prefix: str = "") -> dict[str, Any]:
    """{'policy_kwargs': {'net_arch': [64]}} -> {'policy_kwargs.net_arch': [64]}. A non-empty table is walked
    into unless `is_leaf` says it is one value (by default: a schedule)."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict) and value and not is_leaf(value):
            out.update(flatten(value, is_leaf, path + "."))
        else:
            out[path] = value
    return out


def nest(values: dict[str, Any]) -> dict[str, Any]:
    """{'policy_kwargs.net_arch': [64]} -> {'policy_kwargs': {'net_arch': [64]}} (the inverse of `flatten`)."""
    out: dict[str, Any] = {}
    for dotted, v in sorted(values.items()):
        set_path(out, dotted, v)
    return out
