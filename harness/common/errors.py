"""Errors a user can cause: reported as one line (what was wrong, what is allowed) with exit status 2."""
from __future__ import annotations

import difflib
import re
from collections.abc import Iterable, Mapping, Sequence

EXIT_USAGE = 2


class UserError(Exception):
    """A mistake in what the user asked for (a name, a value, a path). Reported as one line, exit status 2."""


def suggest(name: str, choices: Iterable[str], n: int = 3, aliases: Mapping[str, Sequence[str]] | None = None) -> str:
    """' (did you mean: a, b?)' for the closest choices, or '' if none is close. First the choices `aliases` gives
    for the name (another library's word for one of ours: `lr` for learning_rate), then the choices the name is a
    word of or begins (`eps`: exploration_final_eps; `n_env`: n_envs), closest first; only when neither finds one,
    the choices that are spelled alike (difflib), so that a word with a meaning is not answered with a look-alike
    (`epsilon` was offered `description`)."""
    choices = list(choices)
    key = name.lower()
    named = [c for c in (aliases or {}).get(key, ()) if c in choices]
    words = [c for c in choices if len(key) >= 2 and (key in _WORD.split(c.lower()) or c.lower().startswith(key))]
    words.sort(key=lambda c: -difflib.SequenceMatcher(None, key, c.lower()).ratio())
    close = list(dict.fromkeys([*named, *words])) or difflib.get_close_matches(name, choices, n=n, cutoff=0.5)
    return f" (did you mean: {', '.join(close[:n])}?)" if close else ""


_WORD = re.compile(r"[^0-9a-z]+")
