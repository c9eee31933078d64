"""python -m harness.enjoy NAME [--seed K] [--config ID] [--episodes N] [--record FILE.gif]

Load a trained run's model and play it: in a window where a display exists, as text for the course envs,
or recorded to a GIF (rgb_array frames). Prints each episode's return.
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (course envs)
from harness import runfolder
from harness.algos import get_algo
from harness.errors import ArgumentParser, UserError, cli
from harness.paths import RESULTS_ENV_VAR, results_dir


def find_run(results: Path, name: str, seed: int, config: str | None) -> Path:
    base = runfolder.runs_root(results) / name
    candidates = [p for p in base.glob(f"*/seed_{seed}") if runfolder.is_complete(p)
                  and (config is None or p.parent.name.startswith(config))]
    with_model = [p for p in candidates if (p / runfolder.MODEL).is_file()]
    if not with_model:
        what = "complete runs" if not candidates else "a saved model (model.zip is not in git; retrain with --force)"
        raise UserError(f"no {what} of {name} seed {seed}{f' config {config}' if config else ''} under {base}")
    return max(with_model, key=lambda p: json.loads((p / runfolder.META).read_text()).get("ended_at", ""))


def render_mode(env_id: str, record: bool) -> str | None:
    probe = gym.make(env_id)
    modes = probe.metadata.get("render_modes", [])
    probe.close()
    if record:
        if "rgb_array" not in modes:
            raise UserError(f"{env_id} cannot render frames to record (render modes: {', '.join(modes) or 'none'})")
        return "rgb_array"
    if "human" in modes and os.environ.get("DISPLAY"):
        return "human"
    return "ansi" if "ansi" in modes else None


def play(path: Path, episodes: int, record: Path | None, seed: int = 0) -> list[float]:
    run = runfolder.load_run(path)
    exp = run.experiment
    model = get_algo(exp.algo).cls.load(path / runfolder.MODEL, device="cpu")
    mode = render_mode(exp.env_id, record is not None)
    env = gym.make(exp.env_id, render_mode=mode, **exp.env_kwargs)
    frames, returns = [], []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        total, done = 0.0, False
        while not done:
            if mode == "ansi":
                print(env.render(), end="")
            elif mode == "rgb_array":
                frames.append(env.render())
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, term, trunc, _ = env.step(int(np.asarray(action).reshape(-1)[0]))
            total, done = total + float(reward), term or trunc
        returns.append(total)
        print(f"episode {ep + 1}: return {total:.2f}")
    if record is not None:
        import imageio.v3 as iio

        record.parent.mkdir(parents=True, exist_ok=True)
        iio.imwrite(record, np.stack(frames), duration=1000 / env.metadata.get("render_fps", 30), loop=0)
        print(f"recorded {len(frames)} frames to {record}")
    env.close()
    return returns


@cli
def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(prog="python -m harness.enjoy", description=__doc__.split("\n\n")[1])
    p.add_argument("name", help="experiment name with trained runs")
    p.add_argument("--seed", type=int, default=0, help="which run (its training seed); default 0")
    p.add_argument("--config", help="config-id (prefix) when the experiment has several; default the newest")
    p.add_argument("--episodes", type=int, default=3)
    p.add_argument("--record", type=Path, help="write the episodes to this GIF instead of showing them")
    p.add_argument("--results", metavar="DIR", help=f"results root (default: ${RESULTS_ENV_VAR} or results/)")
    args = p.parse_args(argv)
    if args.episodes < 1:
        raise UserError(f"--episodes must be >= 1, got {args.episodes}")
    if args.record is not None and args.record.suffix.lower() != ".gif":
        raise UserError(f"--record writes GIF files; got {args.record}")
    path = find_run(results_dir(args.results), args.name, args.seed, args.config)
    print(f"playing {path}", file=sys.stderr)
    returns = play(path, args.episodes, args.record)
    print(f"mean return {np.mean(returns):.2f} over {len(returns)} episodes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
