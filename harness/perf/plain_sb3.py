"""The plain SB3 script the harness is measured against: `python -m harness.perf.plain_sb3 dqn|ppo SEED`.

No harness code on the training path: the same hyperparameters as studies/cartpole_{dqn,ppo}.toml, written out by
hand (a test checks they still match), one torch thread, no evaluation. Prints the training FPS.
"""
import sys
import time

import torch
from stable_baselines3 import DQN, PPO
from stable_baselines3.common.env_util import make_vec_env


class LinearToZero:
    """x * progress_remaining: RL Zoo's lin_x, written out here too (no harness code on the training path)."""

    def __init__(self, initial_value: float) -> None:
        self.initial_value = initial_value

    def __call__(self, progress_remaining: float) -> float:
        return progress_remaining * self.initial_value


CONFIGS = {
    "dqn": (DQN, 1, 50_000, dict(learning_rate=2.3e-3, batch_size=64, buffer_size=100_000, learning_starts=1000,
                                 gamma=0.99, target_update_interval=10, train_freq=256, gradient_steps=128,
                                 exploration_fraction=0.16, exploration_final_eps=0.04,
                                 policy_kwargs=dict(net_arch=[256, 256]))),
    "ppo": (PPO, 8, 100_000, dict(n_steps=32, batch_size=256, gae_lambda=0.8, gamma=0.98, n_epochs=20, ent_coef=0.0,
                                  learning_rate=LinearToZero(1e-3), clip_range=LinearToZero(0.2))),
}

if __name__ == "__main__":
    algo, seed = sys.argv[1], int(sys.argv[2])
    torch.set_num_threads(1)
    cls, n_envs, steps, hp = CONFIGS[algo]
    model = cls("MlpPolicy", make_vec_env("CartPole-v1", n_envs=n_envs, seed=seed), seed=seed, device="cpu", **hp)
    start = time.perf_counter()
    model.learn(total_timesteps=steps)
    print(f"fps {model.num_timesteps / (time.perf_counter() - start):.1f}")
