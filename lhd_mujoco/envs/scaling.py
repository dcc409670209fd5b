"""Observations divided by their typical magnitudes (``LhdTunnelEnv.observation_scale``: top
speed, the articulation limit, the radar ranges, 20 m for route distances), as a gymnasium
wrapper for outside RL libraries.

Our own DQN scales its inputs the same way inside the network; a library that feeds the raw
observations (distances of tens of metres beside speeds of 1.7 m/s and angles of 0.66 rad) to
an MLP does not learn: Stable-Baselines3's DQN on the procedural T-junction reached the goal in
0 of 10 greedy episodes on the raw observations and 10 of 10 with this wrapper (same settings,
3,000 decisions)."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from lhd_mujoco.envs.make import inner


class ScaleObservation(gym.ObservationWrapper):
    """``obs / scale`` with the bounds scaled alike."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.scale = inner(env).observation_scale().astype(np.float32)
        space = env.observation_space
        self.observation_space = gym.spaces.Box(
            (space.low / self.scale).astype(np.float32),
            (space.high / self.scale).astype(np.float32),
            dtype=np.float32,
        )

    def observation(self, observation: Any) -> np.ndarray:
        return (np.asarray(observation, np.float32) / self.scale).astype(np.float32)
