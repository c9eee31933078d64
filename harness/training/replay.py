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
from harness.experiment.envs import resolve_env_kwargs
from harness.training import runfolder


def find_run(results: Path, name: str, seed: int, config: str | None) -> Path:
    """The complete run folder of (name, seed) that has its model.zip: of config-id prefix `config` if given, else
    of the study file's own configuration (the rule every command follows for a bare NAME: the shipped one), else
    the newest."""
    from harness.common.errors import suggest
    from harness.experiment.files import experiment_names, own_config_id

    base = runfolder.runs_root(results) / name
    if not base.is_dir() and name not in experiment_names():
        known = sorted({*experiment_names(), *(p.name for p in runfolder.runs_root(results).glob("*") if p.is_dir())})
        raise UserError(f"unknown experiment {name!r}{suggest(name, known)}; see `python -m harness.list`")
    complete = [p for p in base.glob(f"*/seed_{seed}") if runfolder.is_complete(p)]
    candidates = [p for p in complete if config is None or p.parent.name.startswith(config)]
    which = f"{name} seed {seed}{f' config {config}' if config else ''}"
    if complete and not candidates:
        ids = ", ".join(sorted(p.parent.name for p in complete))
        raise UserError(f"no run of {name} seed {seed} has a config-id starting {config!r}; its configs: {ids}")
    if not candidates:
        raise UserError(f"no complete run of {which} under {base}; train one: python -m harness.train {name} "
                        f"--seeds {seed}")
    with_model = [p for p in candidates if (p / runfolder.MODEL).is_file()]
    if not with_model:
        raise UserError(f"the complete run of {which} under {base} has no model.zip (model files are not kept in "
                        f"git); retrain it: python -m harness.train {name} --seeds {seed} --force")
    own = own_config_id(name) if config is None else None
    shipped = [p for p in with_model if p.parent.name == own]
    return max(shipped or with_model, key=lambda p: json.loads((p / runfolder.META).read_text()).get("ended_at", ""))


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


def _action_names(env: gym.Env) -> list[str]:
    from harness.course.solution import action_names

    try:
        return action_names(env)
    except AttributeError:  # a continuous action space: no names
        return []


def play(path: Path, episodes: int, record: Path | None, seed: int = 0) -> list[float]:
    """Play `episodes` episodes of the run's saved model (episode i seeded seed + i); print and return returns."""
    run = runfolder.load_run(path)
    exp = run.experiment
    model = get_algo(exp.algo).cls.load(path / runfolder.MODEL, device="cpu")
    mode = render_mode(exp.env_id, record is not None)
    if mode == "rgb_array":  # frames drawn off-screen: no window, and none of SDL's complaints about a display
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    env = gym.make(exp.env_id, render_mode=mode, **resolve_env_kwargs(exp.env_kwargs, run.seed))
    if mode is None:
        why = "no display: $DISPLAY is not set" if not os.environ.get("DISPLAY") else "the env cannot draw one"
        print(f"no window can open here ({why}) and {exp.env_id} has no text rendering: showing returns only. "
              "To see the episodes, record them: --record episodes.gif")
    names = _action_names(env)
    frames, returns = [], []
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        total, done, step = 0.0, False, 0
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            a = int(np.asarray(action).reshape(-1)[0])
            if mode == "ansi":
                print(f"--- episode {ep + 1}, step {step}")
                print(env.render().rstrip("\n"))
                print(f"action: {names[a] if a < len(names) else a}")
            elif mode == "rgb_array":
                frames.append(env.render())
            obs, reward, term, trunc, _ = env.step(a)
            total, done, step = total + float(reward), term or trunc, step + 1
        returns.append(total)
        print(f"episode {ep + 1}: return {total:.2f}")
    if record is not None:
        import imageio.v3 as iio

        record.parent.mkdir(parents=True, exist_ok=True)
        iio.imwrite(record, np.stack(frames), duration=1000 / env.metadata.get("render_fps", 30), loop=0)
        print(f"recorded {len(frames)} frames to {record}")
    env.close()
    return returns
