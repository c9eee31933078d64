"""`Agent`: the small protocol the harness trains and evaluates, shared with SB3 models.

What the harness calls (SB3's names and signatures, so SB3 callbacks and `evaluate_policy` work unchanged):
    Agent(policy, env, seed=None, device="cpu", verbose=0, **hyperparameters)
    agent.learn(total_timesteps, callback=None, progress_bar=False) -> agent
    agent.predict(observation, state=None, episode_start=None, deterministic=False) -> (actions, None)
    agent.save(path);  Agent.load(path, env=None)
What a subclass writes:
    choose(obs) -> action          the action to take while learning (exploration included)
    greedy(obs) -> action          the action to take when evaluated (deterministic)
    update(obs, action, reward, next_obs, terminated)   learn from one transition
Hyperparameters are the keyword arguments of the subclass's __init__ (they are checked against its signature,
like SB3's); store each one as an attribute of the same name so `save` can record it. Arrays named in
`saved_arrays` are saved and loaded with the agent.
"""
from __future__ import annotations

import inspect
import io
import json
import pickle
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, ConvertCallback, ProgressBarCallback
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

HARNESS_ARGS = ("self", "policy", "env", "seed", "device", "verbose")
FAST_SINGLE_ENV = True
"""learn() and evaluate() on one env step it directly rather than through DummyVecEnv and SB3's evaluate_policy
(same transitions and the same episodes, to the bit; tests compare the two)."""


class Agent:
    policy_aliases: dict[str, type] = {}  # no policy classes: the experiment's `policy` field is ignored
    family = "custom"
    saved_arrays: tuple[str, ...] = ("q",)

    def __init__(self, policy: Any, env: Any, seed: int | None = None, device: str = "cpu", verbose: int = 0):
        if env is not None and not isinstance(env, VecEnv):
            env = DummyVecEnv([lambda: env])
        self.env: VecEnv | None = env
        self.seed = seed
        self.verbose = verbose
        self.rng = np.random.default_rng(seed)
        if env is not None:
            self.observation_space, self.action_space = env.observation_space, env.action_space
            self.action_space.seed(seed)
        self.num_timesteps = 0
        self.total_timesteps = 0
        self.num_episodes = 0
        """Episodes finished while learning (per-episode schedules count these)."""
        self.logger = Logger(folder=None, output_formats=[])

    def set_logger(self, logger: Logger) -> None:
        """SB3's hook: where `self.logger.record(...)` goes (EvalCallback records evaluations there)."""
        self.logger = logger

    # ---- to be written by subclasses ---------------------------------------------------------------------------
    def choose(self, obs) -> int:
        return self.greedy(obs)

    def greedy(self, obs) -> int:
        raise NotImplementedError

    def update(self, obs, action, reward: float, next_obs, terminated: bool) -> None:
        pass

    # ---- helpers for subclasses --------------------------------------------------------------------------------
    @property
    def progress(self) -> float:
        """Fraction of the training budget used so far, 0 -> 1 (SB3's 1 - progress_remaining)."""
        return min(self.num_timesteps / self.total_timesteps, 1.0) if self.total_timesteps else 0.0

    def argmax_random_ties(self, values: np.ndarray) -> int:
        """argmax with ties broken at random, as lecture notes 000's get_maxQ does."""
        vals = values.tolist()  # plain floats: a few actions are faster in Python than through numpy's calls
        top = max(vals)
        best = [a for a, v in enumerate(vals) if v == top]
        return best[0] if len(best) == 1 else int(self.rng.choice(best))

    def per_episode(self, start: float, end: float, decay_episodes: list[int] | None,
                    decay_rate: float | None) -> float | None:
        """A value that changes once per finished episode, as lecture notes 002 write epsilon's decay, or None when
        neither schedule is given. `decay_episodes = [first, last]`: after each finished episode e (counted from 0)
        with first <= e <= last, the value moves (start - end) / (last - first) towards `end` (MountainCar's
        START_EPS_DECAY = 1, END_EPS_DECAY = EPISODES // 2); `decay_rate`: multiplied by the rate after every
        episode. Either way it never passes `end`."""
        k = self.num_episodes
        if decay_episodes is not None:
            first, last = decay_episodes
            done = max(0, min(k - 1, last) - first + 1)  # decays applied after episodes 0 .. k-1
            value = start + (end - start) * done / max(last - first, 1)
        elif decay_rate is not None:
            value = start * decay_rate ** k
        else:
            return None
        return max(value, end) if start >= end else min(value, end)

    def linear(self, start: float, end: float, fraction: float) -> float:
        """A value going linearly from start to end over the first `fraction` of training, then staying at end."""
        if fraction <= 0:
            return end
        return start + (end - start) * min(self.progress / fraction, 1.0)

    # ---- the protocol ------------------------------------------------------------------------------------------
    def get_env(self) -> VecEnv | None:
        return self.env

    def get_vec_normalize_env(self):
        return None

    def learn(self, total_timesteps: int, callback=None, progress_bar: bool = False, reset_num_timesteps: bool = True):
        """Step the env `total_timesteps` times (summed over its copies), choosing with `choose` and learning with
        `update`; SB3 callbacks see every step and may stop training by returning False."""
        if reset_num_timesteps:
            self.num_timesteps = self.num_episodes = 0
        self.total_timesteps = total_timesteps
        callback = self._setup_callback(callback, progress_bar)
        callback.on_training_start(locals(), globals())
        env = self.env
        obs = env.reset()
        if FAST_SINGLE_ENV and type(env) is DummyVecEnv and env.num_envs == 1:
            self._learn_one_env(env, obs, total_timesteps, callback)
            callback.on_training_end()
            return self
        while self.num_timesteps < total_timesteps:
            actions = np.array([self.choose(_scalar(o)) for o in obs])
            new_obs, rewards, dones, infos = env.step(actions)
            self.num_timesteps += env.num_envs
            self.num_episodes += int(np.sum(dones))
            for i in range(env.num_envs):
                truncated = bool(infos[i].get("TimeLimit.truncated", False))
                next_obs = infos[i]["terminal_observation"] if dones[i] else new_obs[i]
                self.update(_scalar(obs[i]), int(actions[i]), float(rewards[i]), _scalar(next_obs),
                            bool(dones[i]) and not truncated)
            callback.update_locals(locals())
            if not callback.on_step():
                break
            obs = new_obs
        callback.on_training_end()
        return self

    def _learn_one_env(self, env: DummyVecEnv, obs, total_timesteps: int, callback: BaseCallback) -> None:
        """learn() on a DummyVecEnv of one env, stepping that env directly: what DummyVecEnv.step does (auto-reset,
        `terminal_observation`, `TimeLimit.truncated`, float32 rewards), without its copies of every observation
        and info, which cost more than a tabular agent's whole step. Callbacks see the same locals."""
        raw = env.envs[0]
        o = _scalar(obs[0])
        while self.num_timesteps < total_timesteps:
            action = np.int64(self.choose(o))
            next_obs, reward, terminated, truncated, info = raw.step(action)
            done = terminated or truncated
            info["TimeLimit.truncated"] = truncated and not terminated
            reward32 = np.float32(reward)  # DummyVecEnv keeps rewards as float32; so must we, to the bit
            if done:
                info["terminal_observation"] = next_obs
                new_obs, env.reset_infos[0] = raw.reset()
            else:
                new_obs = next_obs
            self.num_timesteps += 1
            self.update(o, int(action), float(reward32), _scalar(next_obs), bool(terminated))
            self.num_episodes += done  # after the update: the episode's last step still used its epsilon
            # the names a callback may read, as SB3's own loops and DummyVecEnv have them
            actions, rewards, dones, infos = np.array([action]), np.array([reward32]), np.array([done]), [info]
            callback.update_locals({"actions": actions, "rewards": rewards, "dones": dones, "infos": infos,
                                    "new_obs": np.array([new_obs]), "self": self})
            if not callback.on_step():
                break
            o = _scalar(new_obs)

    def evaluate(self, env: VecEnv, n_eval_episodes: int) -> tuple[list[float], list[int]]:
        """The returns and lengths of `n_eval_episodes` episodes of the deterministic policy, as SB3's
        `evaluate_policy(self, env, n_eval_episodes, deterministic=True, return_episode_rewards=True)` gives them.
        On a DummyVecEnv of one Monitor-wrapped env (what the harness evaluates course agents on) the env is stepped
        directly: the same reset seed, the same greedy calls (and so the same tie-breaking draws), Monitor's episode
        returns and lengths, at a fifth of evaluate_policy's cost per step (no batch copies of observations and infos).
        """
        raw = env.envs[0] if type(env) is DummyVecEnv and env.num_envs == 1 else None
        if not (FAST_SINGLE_ENV and isinstance(raw, Monitor)):
            from stable_baselines3.common.evaluation import evaluate_policy

            returns, lengths = evaluate_policy(self, env, n_eval_episodes=n_eval_episodes, deterministic=True,
                                               return_episode_rewards=True, warn=False)
            assert isinstance(returns, list) and isinstance(lengths, list)  # return_episode_rewards=True
            return returns, lengths
        o = _scalar(env.reset()[0])  # the vec env's reset: its seed (make_vec_env's) is used once, as there
        returns, lengths = [], []
        while len(returns) < n_eval_episodes:
            next_obs, _, terminated, truncated, info = raw.step(np.int64(self.greedy(o)))
            if terminated or truncated:
                returns.append(info["episode"]["r"])
                lengths.append(info["episode"]["l"])
                next_obs, _ = raw.reset()  # DummyVecEnv resets a finished env at once, so must we
            o = _scalar(next_obs)
        return returns, lengths

    def _setup_callback(self, callback, progress_bar: bool) -> BaseCallback:
        if isinstance(callback, list):
            callback = CallbackList(callback)
        elif callback is None:
            callback = CallbackList([])
        elif not isinstance(callback, BaseCallback):
            callback = ConvertCallback(callback)
        if progress_bar:
            callback = CallbackList([callback, ProgressBarCallback()])
        callback.init_callback(self)
        return callback

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = False):
        obs = np.asarray(observation)
        single = obs.shape == tuple(self.observation_space.shape or ())  # one observation rather than a batch
        pick = self.greedy if deterministic else self.choose
        actions = np.array([pick(_scalar(o)) for o in (obs[None] if single else obs)])
        return (actions[0] if single else actions), None

    # ---- saving ------------------------------------------------------------------------------------------------
    @classmethod
    def hyperparameter_names(cls) -> list[str]:
        return [k for k in inspect.signature(cls.__init__).parameters if k not in HARNESS_ARGS]

    def save(self, path: str | Path) -> None:
        path = Path(path)
        if path.suffix != ".zip":
            path = path.with_suffix(".zip")
        meta = {"class": f"{type(self).__module__}:{type(self).__qualname__}", "num_timesteps": self.num_timesteps,
                "hyperparameters": {k: getattr(self, k) for k in self.hyperparameter_names() if hasattr(self, k)}}
        arrays = {k: getattr(self, k) for k in self.saved_arrays if getattr(self, k, None) is not None}
        buf = io.BytesIO()
        np.savez(buf, **arrays)
        with zipfile.ZipFile(path, "w") as zf:
            zf.writestr("agent.json", json.dumps(meta, indent=2, default=float))
            zf.writestr("arrays.npz", buf.getvalue())
            zf.writestr("spaces.pkl", pickle.dumps((self.observation_space, self.action_space)))

    @classmethod
    def load(cls, path: str | Path, env=None, **kwargs):
        with zipfile.ZipFile(path) as zf:
            meta = json.loads(zf.read("agent.json"))
            arrays = np.load(io.BytesIO(zf.read("arrays.npz")))
            agent = cls(None, env, **{**meta["hyperparameters"], **kwargs})
            if env is None:  # the agent's own file, written by save(): spaces as SB3 keeps them, pickled
                agent.observation_space, agent.action_space = pickle.loads(zf.read("spaces.pkl"))
            for k in arrays.files:
                setattr(agent, k, arrays[k])
        agent.num_timesteps = meta["num_timesteps"]
        return agent


def _scalar(o):
    """Discrete observations arrive as 0-d or 1-element arrays; hand them to agents as plain ints."""
    if type(o) is int:  # a course env's own observation, stepped directly
        return o
    a = np.asarray(o)
    if a.ndim == 0 or (a.size == 1 and np.issubdtype(a.dtype, np.integer)):
        return int(a.reshape(-1)[0])
    return a
