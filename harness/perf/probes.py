"""Measurements that must run in a fresh process of their own (one torch thread, nothing else loaded), started by
harness.perf as `python -m harness.perf.probes PROBE ARGS...`; each prints one line the parent reads.

    fps NAME SEED DIR     train NAME through the harness with evaluation off; prints "fps <training FPS>"
    solve NAME SEED DIR   train NAME; prints "solve <json>" with every evaluation's (steps, return, seconds since
                          the start of run()), the final return, the whole run's wall seconds, when run() started
                          and ended (epoch seconds), and the run's own timing (setup, learn, eval, final, save)
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any


def harness_fps(name: str, seed: int, results: Path) -> float:
    """Training FPS of `name` through run(), evaluation off (so it does what the plain SB3 script does)."""
    from harness.experiment.overrides import build_experiment
    from harness.training.run import run

    exp = build_experiment(name, sets=["eval_freq=0", "final_eval_episodes=1"])
    res = run(exp, seed, results=results)
    return float(json.loads((res.path / "meta.json").read_text())["fps"])


def solve_trace(name: str, seed: int, results: Path) -> dict[str, Any]:
    """Every evaluation of a run of `name` with the seconds since run() started, the final return, the wall time."""
    from harness.experiment.overrides import build_experiment
    from harness.training.run import run

    exp = build_experiment(name)
    evals: list[tuple[int, float, float]] = []
    started_at = time.time()  # the parent subtracts its launch time: process start-up (interpreter, imports)
    t0 = time.perf_counter()

    def hook(steps: int, mean: float) -> bool:
        evals.append((steps, mean, time.perf_counter() - t0))
        return True

    res = run(exp, seed, results=results, on_evaluation=hook)  # the model saved, as harness.train does
    final = json.loads((res.path / "final.json").read_text())["mean_return"]
    meta = json.loads((res.path / "meta.json").read_text())
    parts = {k: meta[k] for k in ("setup_seconds", "learn_seconds", "eval_seconds", "final_eval_seconds",
                                  "save_seconds")}
    return {"evals": evals, "final": final, "wall": time.perf_counter() - t0, "started_at": started_at,
            "ended_at": time.time(), **parts}


def main(argv: list[str]) -> int:
    probe, name, seed, results = argv[0], argv[1], int(argv[2]), Path(argv[3])
    if probe == "fps":
        print(f"fps {harness_fps(name, seed, results)}")
    elif probe == "solve":
        print("solve", json.dumps(solve_trace(name, seed, results)))
    else:
        raise SystemExit(f"unknown probe {probe!r}; allowed: fps, solve")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
