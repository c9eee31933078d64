"""Reaching a Dask scheduler: the address and an optional TLS security file, from flags or the environment.

    HARNESS_DASK_SCHEDULER   the scheduler's address (tcp://HOST:8786, or tls://HOST:8786 with security)
    HARNESS_DASK_SECURITY    a TOML file of distributed.Security's arguments:

        tls_ca_file = "ca.pem"            # the certificate authority both sides trust
        tls_client_cert = "client.pem"    # this client's certificate and key
        tls_client_key = "client-key.pem"
        require_encryption = true

Relative paths in the file are relative to the file. Connecting gives up after CONNECT_TIMEOUT seconds with one
line naming the address.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

from harness.common.errors import UserError

if TYPE_CHECKING:
    from distributed import Client, Security

CONNECT_TIMEOUT = 8.0
"""Seconds to reach the scheduler before giving up (an unreachable address fails well within 15 s)."""
SECURITY_KEYS = ("tls_ca_file", "tls_client_cert", "tls_client_key", "require_encryption", "tls_min_version",
                 "tls_ciphers")


def need_distributed() -> None:
    import importlib.util

    if importlib.util.find_spec("distributed") is None:
        raise UserError("--cluster needs Dask distributed: pip install -e '.[cluster]'")


def scheduler_address(flag: str | None) -> str | None:
    """The address from --cluster, else $HARNESS_DASK_SCHEDULER, else None (the local pool)."""
    address = flag or os.environ.get("HARNESS_DASK_SCHEDULER") or None
    if address is not None and "://" not in address:
        raise UserError(f"bad scheduler address {address!r}: write it with its protocol, e.g. tcp://HOST:8786 "
                        "(or tls://HOST:8786 with --cluster-security)")
    return address


def load_security(path_text: str | None) -> Security | None:
    """distributed.Security from a TOML file (see the module docstring), or None."""
    path_text = path_text or os.environ.get("HARNESS_DASK_SECURITY") or None
    if path_text is None:
        return None
    from distributed import Security

    from harness.experiment.files import read_toml

    path = Path(path_text)
    table = read_toml(path, "Dask security file")
    unknown = set(table) - set(SECURITY_KEYS)
    if unknown:
        raise UserError(f"Dask security file {path}: unknown key(s) {', '.join(sorted(unknown))}; "
                        f"allowed: {', '.join(SECURITY_KEYS)}")
    kwargs: dict[str, Any] = {}
    for key, value in table.items():
        if key.startswith("tls_") and key.endswith(("_file", "_cert", "_key")):
            file = (path.parent / str(value)).resolve()
            if not file.is_file():
                raise UserError(f"Dask security file {path}: {key} = {value!r} is not a file ({file})")
            value = str(file)
        kwargs[key] = value
    return Security(**kwargs)


def connect(address: str, security: Security | None = None, timeout: float | None = None) -> Client:
    """A Client on the scheduler at `address`, or one line (UserError) saying it cannot be reached within `timeout`
    seconds (default CONNECT_TIMEOUT, read when called)."""
    from distributed import Client

    timeout = CONNECT_TIMEOUT if timeout is None else timeout

    if address.startswith("tls://") and security is None:
        raise UserError(f"{address} is a TLS address: give the certificates with --cluster-security FILE "
                        "(or $HARNESS_DASK_SECURITY)")
    import logging

    # a lost scheduler is said in one line by the pool (dask_pool.LOST_AFTER); Dask's own log of its reconnection
    # attempts would be a traceback on stderr
    for name in ["distributed", *[n for n in logging.root.manager.loggerDict if n.startswith("distributed.")]]:
        logging.getLogger(name).setLevel(logging.CRITICAL)  # Dask's config sets some child loggers' levels itself
    try:
        client = Client(address, security=security, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise UserError(f"cannot reach the Dask scheduler at {address} within {timeout:g} s "
                        f"({type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else 'no answer'}); "
                        "start one with `dask scheduler` and check the address") from None
    except ValueError as exc:  # a malformed address
        raise UserError(f"bad scheduler address {address!r}: {exc}") from None
    return client


def describe_cluster(client: Client) -> tuple[int, str]:
    """(worker threads, one line about the workers), warning when a worker runs several threads."""
    threads = client.nthreads()
    total = sum(threads.values())
    if not threads:
        raise UserError("the Dask scheduler has no workers: start some with `dask worker ADDRESS --nthreads 1`")
    hosts = {addr.rsplit(":", 1)[0] for addr in threads}
    line = f"{len(threads)} worker(s) on {len(hosts)} host(s), {total} thread(s)"
    if any(n > 1 for n in threads.values()):
        line += ("; warning: workers with several threads run several trainings in one process, whose torch "
                 "threads then compete: start them with --nthreads 1 (and --nworkers N)")
    return total, line
