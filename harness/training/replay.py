"""Watching a trained run: load its model and play it in a window (where a display exists), as text (the course
envs), or recorded to a GIF (rgb_array frames)."""
from __future__ import annotations

import json
import os
from pathlib import Path

import gymnasium as gym
import numpy as np

import envs  # noqa: F401  (course envs)
from harness.common.errors import UserError
from harness.experiment.algorithms import get_algo
from harness.training import runfolder


def find_run(results: Path, name: str, seed: int, config: str | None) -> Path:
    """The newest complete run folder of (name, seed[, config-id prefix]) that has its model.zip."""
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
    """Play `episodes` episodes of the run's saved model (episode i seeded seed + i); print and return returns."""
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
