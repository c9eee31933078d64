"""DiscretizeObservation: a Box observation as one Discrete index, so tabular methods run on MountainCar-v0 and
CartPole-v1 (lecture notes 002 uses a 10 x 10 Q table for MountainCar)."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class DiscretizeObservation(gym.ObservationWrapper):
    """Cut each dimension of a Box observation into `bins` equal intervals between `low` and `high` (values outside
    are clipped into the end bins) and number the cells row-major. `low`/`high` default to the space's bounds and
    must be given for dimensions whose bounds are infinite (CartPole's velocities)."""

    def __init__(self, env: gym.Env, bins: int | list[int] = 10, low: list[float] | None = None,
                 high: list[float] | None = None):
        super().__init__(env)
        space = env.observation_space
        if not isinstance(space, spaces.Box) or len(space.shape) != 1:
            raise ValueError(f"DiscretizeObservation needs a 1-D Box observation space, got {space}")
        dims = space.shape[0]
        self.bins = np.broadcast_to(np.asarray(bins, dtype=int), (dims,)).copy()
        if (self.bins < 1).any():
            raise ValueError(f"bins must be >= 1, got {bins}")
        self.low = np.asarray(space.low if low is None else low, dtype=float)
        self.high = np.asarray(space.high if high is None else high, dtype=float)
        if self.low.shape != (dims,) or self.high.shape != (dims,):
            raise ValueError(f"low and high need {dims} values each")
        if not (np.isfinite(self.low).all() and np.isfinite(self.high).all()):
            raise ValueError(f"bounds are infinite in some dimension; pass low= and high= (got {self.low}, {self.high})")
        if (self.high <= self.low).any():
            raise ValueError("every high must be greater than its low")
        self.observation_space = spaces.Discrete(int(np.prod(self.bins)))

    def observation(self, observation) -> int:
        frac = (np.asarray(observation, dtype=float) - self.low) / (self.high - self.low)
        idx = np.clip((frac * self.bins).astype(int), 0, self.bins - 1)
        return int(np.ravel_multi_index(tuple(idx), tuple(self.bins)))
