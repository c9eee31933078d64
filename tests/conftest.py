import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def results(tmp_path) -> Path:
    """A scratch results root; nothing a test writes goes near the project's results/."""
    path = tmp_path / "results"
    path.mkdir()
    return path


def run_cli(module: str, *args: str, results: Path | None = None, timeout: float = 600, **kw):
    """Run `python -m module args...` as a user would; returns the CompletedProcess."""
    env = dict(os.environ)
    if results is not None:
        env["HARNESS_RESULTS"] = str(results)
    return subprocess.run([sys.executable, "-m", module, *args], cwd=ROOT, env=env, capture_output=True,
                          text=True, timeout=timeout, **kw)


def files_under(path: Path) -> list[Path]:
    return sorted(p for p in Path(path).rglob("*") if p.is_file())


@pytest.fixture(scope="session")
def postgres():
    """A real PostgreSQL server for the scale-out tests. Skipped (with the reason) only where no server can be
    started outside CI; in CI ($CI set, as .ci/run sets it) a missing server is a failure."""
    from harness.perf import pgtemp as pg

    try:
        server = pg.start()
    except (FileNotFoundError, RuntimeError, OSError) as exc:
        if os.environ.get("CI"):
            pytest.fail(f"PostgreSQL is required in CI: {exc}")
        pytest.skip(f"no PostgreSQL server could be started: {exc}")
    yield server
    server.stop()
