"""A throwaway PostgreSQL cluster on loopback (tests and `harness.perf storage`): initdb into a temp dir as a
non-root user, pg_ctl start on a free port, password authentication (scram-sha-256), one database."""
from __future__ import annotations

import glob
import os
import shutil
import socket
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path

PASSWORD = "pg-Secret-7731"
USER = "harness"


@dataclass
class Server:
    port: int
    root: Path
    bindir: Path
    run_as: list[str]

    def url(self, database: str = "tune", password: str | None = PASSWORD, driver: str = "psycopg2") -> str:
        auth = f"{USER}:{password}" if password is not None else USER
        return f"postgresql+{driver}://{auth}@127.0.0.1:{self.port}/{database}"

    def stop(self) -> None:
        subprocess.run([*self.run_as, str(self.bindir / "pg_ctl"), "-D", str(self.root / "data"), "-m", "immediate",
                        "stop"], capture_output=True)
        shutil.rmtree(self.root, ignore_errors=True)


def find_bindir() -> Path | None:
    found = shutil.which("pg_ctl")
    if found:
        return Path(os.path.realpath(found)).parent
    candidates = sorted(glob.glob("/usr/lib/postgresql/*/bin/pg_ctl"))
    return Path(candidates[-1]).parent if candidates else None


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start() -> Server:
    """Start a cluster, or raise RuntimeError saying why it cannot be started."""
    bindir = find_bindir()
    if bindir is None:
        raise FileNotFoundError("no PostgreSQL server binaries (Debian: apt-get install postgresql)")
    run_as: list[str] = []
    root = Path(tempfile.mkdtemp(prefix="harness-pg-"))
    if os.geteuid() == 0:  # initdb refuses to run as root: use the postgres account Debian's package creates
        run_as = ["runuser", "-u", "postgres", "--"]
        shutil.chown(root, "postgres")
    os.chmod(root, 0o755)
    pwfile = root / "pw"
    pwfile.write_text(PASSWORD + "\n")
    if run_as:
        shutil.chown(pwfile, "postgres")
    port = free_port()

    def sh(*cmd: str) -> None:
        res = subprocess.run([*run_as, *cmd], capture_output=True, text=True, cwd=root, timeout=120)
        if res.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd[:2])} failed: {res.stderr.strip() or res.stdout.strip()}")

    sh(str(bindir / "initdb"), "-D", str(root / "data"), "-U", USER, "--auth=scram-sha-256",
       f"--pwfile={pwfile}", "-E", "UTF8")
    sh(str(bindir / "pg_ctl"), "-D", str(root / "data"), "-l", str(root / "log"), "-w", "-o",
       f"-p {port} -k {root} -c listen_addresses=127.0.0.1 -c max_connections=200", "start")
    env = {**os.environ, "PGPASSWORD": PASSWORD}
    res = subprocess.run([str(bindir / "createdb"), "-h", "127.0.0.1", "-p", str(port), "-U", USER, "tune"],
                         capture_output=True, text=True, env=env, timeout=60)
    if res.returncode != 0:
        raise RuntimeError(f"createdb failed: {res.stderr.strip()}")
    return Server(port=port, root=root, bindir=bindir, run_as=run_as)
