"""The environment an algorithm runs on, with its step history: the one constructor that
training, evaluation, the studies and the benchmarks share."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from lhd_mujoco.config import EnvCfg
from lhd_mujoco.envs.history import EpisodeHistory
from lhd_mujoco.envs.tcb import TcbEnv
from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv

#: The algorithms and whether each drives through the TCB hand-over.
ALGORITHMS = {"dqn": False, "tcb_dqn": True}


def make_env(env_cfg: EnvCfg, algorithm: str = "dqn", **kwargs: Any) -> gym.Env:
    """Plain (with an :class:`EpisodeHistory`) for DQN, the TCB stack for TCB-DQN."""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm {algorithm!r} is not one of {tuple(ALGORITHMS)}")
    if ALGORITHMS[algorithm]:
        return TcbEnv(config=env_cfg, **kwargs)
    return EpisodeHistory(LhdTunnelEnv(config=env_cfg, **kwargs))


def inner(env: gym.Env) -> LhdTunnelEnv:
    """The :class:`LhdTunnelEnv` inside any stack."""
    base = env.unwrapped  # through any wrappers, gym.make's included
    lhd = base.lhd if isinstance(base, TcbEnv) else base
    if not isinstance(lhd, LhdTunnelEnv):
        raise TypeError(f"{env}: not an LhdTunnelEnv stack")
    return lhd


def action_names(env: gym.Env) -> list[str]:
    """The agent's action names of a stack (without the wall-follower's hidden action)."""
    return inner(env).task.action_names()
