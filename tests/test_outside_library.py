"""An outside RL library learns through the public API: Stable-Baselines3's DQN on the
registered TCB environment (with the observations scaled) drives the procedural T-junction to
the goal; ``info["is_success"]`` follows the gymnasium / SB3 convention."""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3 import DQN

import lhd_mujoco
from lhd_mujoco.envs.scaling import ScaleObservation


def _greedy_successes(model: DQN, env: gym.Env, episodes: int) -> int:
    ok = 0
    for i in range(episodes):
        obs, info = env.reset(seed=1000 + i)
        done = bool(info.get("episode_over", False))
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, _, terminated, truncated, info = env.step(int(action))
            done = terminated or truncated
        assert info["is_success"] == info["goal_reached"]
        ok += bool(info["is_success"])
    return ok


def test_stable_baselines3_dqn_learns_the_t_junction() -> None:
    torch.set_num_threads(1)

    def make() -> gym.Env:
        return ScaleObservation(gym.make(lhd_mujoco.TCB_ENV_ID, scenario="procedural_t_junction"))

    model = DQN(
        "MlpPolicy",
        make(),
        learning_rate=1e-3,
        gamma=0.9,
        buffer_size=10_000,
        learning_starts=100,
        exploration_fraction=0.5,
        target_update_interval=100,
        train_freq=1,
        seed=0,
        verbose=0,
    )
    untrained = _greedy_successes(model, make(), 5)
    model.learn(3000)
    assert _greedy_successes(model, make(), 10) >= 9
    assert untrained <= 2  # it is the learning that drives it there
