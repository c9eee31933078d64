"""python -m harness.bench [--repeats N]: performance figures, printed and written to results/bench.md.

overhead: training FPS through the harness's run() (evaluation switched off, so both sides do the same work)
          against harness/plain_sb3.py, a plain SB3 script with identical hyperparameters and seed. Each side runs
          in a fresh process with one torch thread, alternating, `--repeats` times; the figure is the ratio of
          medians.
"""
from __future__ import annotations

import json
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from harness.errors import ArgumentParser, UserError, cli
from harness.fileio import write_text
from harness.paths import PROJECT_ROOT, results_dir
from harness.provenance import git_state, machine, package_versions

HARNESS_SNIPPET = """
import json, sys
from harness.config import build_experiment
from harness.run import run
exp = build_experiment(sys.argv[1], sets=["eval_freq=0", "final_eval_episodes=1"])
res = run(exp, int(sys.argv[2]), results=sys.argv[3])
print("fps", json.load(open(res.path / "meta.json"))["fps"])
"""


def _fps(cmd: list[str]) -> float:
    out = subprocess.run(cmd, cwd=PROJECT_ROOT, capture_output=True, text=True, check=True).stdout
    return float(next(line for line in out.splitlines() if line.startswith("fps")).split()[1])


def overhead(algo: str, repeats: int, seed: int = 0) -> dict:
    harness_fps, plain_fps = [], []
    for i in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            harness_fps.append(_fps([sys.executable, "-c", HARNESS_SNIPPET, f"cartpole_{algo}", str(seed), tmp]))
        plain_fps.append(_fps([sys.executable, "-m", "harness.plain_sb3", algo, str(seed)]))
    h, p = statistics.median(harness_fps), statistics.median(plain_fps)
    return {"algo": algo, "harness_fps": harness_fps, "plain_fps": plain_fps, "harness_median": h,
            "plain_median": p, "ratio": h / p}


@cli
def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(prog="python -m harness.bench", description=__doc__.split("\n\n")[0])
    p.add_argument("--repeats", type=int, default=3, help="runs per side (default 3)")
    p.add_argument("--results", default=None, metavar="DIR", help="where bench.md goes (default results/)")
    args = p.parse_args(argv)
    if args.repeats < 1:
        raise UserError(f"--repeats must be >= 1, got {args.repeats}")
    m = machine()
    lines = ["# Performance figures", "",
             f"Machine: {platform.processor() or platform.machine()}, {m['cpus']} cores, {m['platform']}; "
             f"packages {json.dumps(package_versions())}; git {git_state()['commit']}.", "",
             "## Harness overhead (CartPole-v1, training FPS, one torch thread, evaluation off)", "",
             "| algo | harness FPS (median) | plain SB3 FPS (median) | ratio | runs per side |", "|---|---|---|---|---|"]
    for algo in ("dqn", "ppo"):
        r = overhead(algo, args.repeats)
        row = (f"| {algo} | {r['harness_median']:.0f} | {r['plain_median']:.0f} | {r['ratio']:.3f} | "
               f"{args.repeats} |")
        print(row, flush=True)
        lines.append(row)
    out = results_dir(args.results) / "bench.md"
    write_text(out, "\n".join(lines) + "\n")
    print(f"written to {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
