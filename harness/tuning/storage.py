"""Where a study lives: an embedded JournalStorage file under results/studies/<study>/ by default (Optuna's documented
choice for several processes on one machine; `optuna-dashboard results/studies/<study>/journal.log` opens it), or
any Optuna storage URL (PostgreSQL for several machines) with Optuna's heartbeat. Passwords never leave this module:
URLs are shown redacted, connection problems as one line.
"""
from __future__ import annotations

import os
from pathlib import Path

import optuna

from harness.common.errors import UserError


def redact(url: str) -> str:
    try:
        from sqlalchemy.engine import make_url

        return make_url(url).render_as_string(hide_password=True)
    except Exception:  # noqa: BLE001 - a URL sqlalchemy cannot parse is shown without anything after '@'
        return url.split("@")[-1] if "@" in url else url


def journal_path(study_dir: Path) -> Path:
    return Path(study_dir) / "journal.log"


def make_storage(study_dir: Path, url: str | None) -> optuna.storages.BaseStorage:
    """The study's storage: the journal file in `study_dir`, or the storage at `url`."""
    if url is None:
        from optuna.storages import JournalStorage
        from optuna.storages.journal import JournalFileBackend, JournalFileOpenLock

        path = journal_path(study_dir)
        path.parent.mkdir(parents=True, exist_ok=True)
        return JournalStorage(JournalFileBackend(str(path), lock_obj=JournalFileOpenLock(str(path))))
    return rdb_storage(url)


def describe_storage(study_dir: Path, url: str | None) -> str:
    return redact(url) if url else str(journal_path(study_dir))


def heartbeat_settings() -> tuple[int, int]:
    """(heartbeat_interval, grace_period) in seconds. A live worker beats every 10 s; a trial is declared stale
    only after 120 s without one, so a busy but live trial is never failed. HARNESS_HEARTBEAT="interval,grace"
    overrides (the crash tests use short ones)."""
    text = os.environ.get("HARNESS_HEARTBEAT")
    if not text:
        return 10, 120
    try:
        interval, grace = (int(x) for x in text.split(","))
    except ValueError:
        raise UserError(f"HARNESS_HEARTBEAT must be 'interval,grace' in seconds, got {text!r}") from None
    if interval < 1 or grace <= interval:
        raise UserError(f"HARNESS_HEARTBEAT needs interval >= 1 and grace > interval, got {text!r}")
    return interval, grace


CONNECT_TIMEOUT = 10  # seconds; a server that does not answer is reported well within 15 s


def rdb_storage(url: str) -> optuna.storages.RDBStorage:
    """An RDB storage (PostgreSQL, MySQL, SQLite) with Optuna's heartbeat: a trial whose worker died is marked FAIL
    once its heartbeat is stale and queued again (RetryHeartbeatStaleTrialCallback). Connection problems become
    one line naming the problem, with the password redacted."""
    if "://" not in url:
        raise UserError(f"--storage {redact(url)!r} is not a storage URL (e.g. sqlite:///study.db, "
                        "postgresql+psycopg2://user@host/db); leave it out for the embedded journal file")
    interval, grace = heartbeat_settings()
    engine_kwargs = {}
    if url.startswith("postgresql"):
        engine_kwargs = {"connect_args": {"connect_timeout": CONNECT_TIMEOUT}, "pool_pre_ping": True}
    try:
        return optuna.storages.RDBStorage(
            url, engine_kwargs=engine_kwargs, heartbeat_interval=interval, grace_period=grace,
            heartbeat_stale_trial_callback=optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry=3))
    except Exception as exc:  # noqa: BLE001 - driver and server errors become one line, never a traceback
        raise UserError(f"cannot open storage {redact(url)}: {storage_problem(exc, url)}") from None


def storage_problem(exc: Exception, url: str) -> str:
    """What went wrong opening a storage, in words, with any secret scrubbed."""
    text = " ".join(str(exc).split())
    low = text.lower()
    if (isinstance(exc, ModuleNotFoundError) or "no module named" in low or "can't load plugin" in low
            or "failed to import db access module" in low):
        driver = url.split("://")[0]
        return f"missing database driver for {driver}; install it (psycopg2-binary, the project's own, is for postgresql+psycopg2)"
    if "password authentication failed" in low or "no password supplied" in low:
        return "authentication failed: wrong user or password (the password may come from the URL, PGPASSWORD or ~/.pgpass)"
    if "does not exist" in low and "database" in low:
        return "the database does not exist; create it first (e.g. createdb)"
    if "connection refused" in low or "could not connect" in low or "timeout expired" in low or "timed out" in low:
        return "server unreachable (connection refused or timed out); is it running, and is the host/port right?"
    first = text.split(" (Background on this error")[0]
    return _scrub(first, url)


def _scrub(text: str, url: str) -> str:
    try:
        from sqlalchemy.engine import make_url

        password = make_url(url).password
    except Exception:  # noqa: BLE001
        password = None
    text = text.replace(url, redact(url))
    return text.replace(password, "***") if password else text
