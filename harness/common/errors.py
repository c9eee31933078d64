"""Errors a user can cause: reported as one line (what was wrong, what is allowed) with exit status 2."""
from __future__ import annotations

import difflib
from collections.abc import Iterable

EXIT_USAGE = 2


class UserError(Exception):
    """A mistake in what the user asked for (a name, a value, a path). Reported as one line, exit status 2."""


def suggest(name: str, choices: Iterable[str], n: int = 3) -> str:
    """' (did you mean: a, b?)' for the closest choices, or '' if none is close."""
    close = difflib.get_close_matches(name, list(choices), n=n, cutoff=0.5)
    return f" (did you mean: {', '.join(close)}?)" if close else ""
