"""The environment an algorithm runs on, with its step history: the one constructor that
training, evaluation, the studies and the benchmarks share."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from lhd_mujoco.config import EnvCfg
from lhd_mujoco.envs.history import EpisodeHistory
from lhd_mujoco.envs.routes import RouteMix
from lhd_mujoco.envs.tcb import TcbEnv
from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv

#: The algorithms and whether each drives through the TCB hand-over.
ALGORITHMS = {"dqn": False, "tcb_dqn": True}


def make_env(env_cfg: EnvCfg, algorithm: str = "dqn", **kwargs: Any) -> gym.Env:
    """Plain (with an :class:`EpisodeHistory`) for DQN, the TCB stack for TCB-DQN; with
    ``env_cfg.routes``, a :class:`~lhd_mujoco.envs.routes.RouteMix` of such stacks."""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm {algorithm!r} is not one of {tuple(ALGORITHMS)}")
    if env_cfg.routes:
        return RouteMix(env_cfg, lambda cfg: make_env(cfg, algorithm, **kwargs))
    if ALGORITHMS[algorithm]:
        return TcbEnv(config=env_cfg, **kwargs)
    return EpisodeHistory(LhdTunnelEnv(config=env_cfg, **kwargs))


def inner(env: gym.Env) -> LhdTunnelEnv:
    """The :class:`LhdTunnelEnv` inside any stack."""
    base = env.unwrapped  # through any wrappers, gym.make's included
    lhd = base.lhd if isinstance(base, TcbEnv | RouteMix) else base
    if not isinstance(lhd, LhdTunnelEnv):
        raise TypeError(f"{env}: not an LhdTunnelEnv stack")
    return lhd


def for_episode(env: gym.Env, seed: int | None) -> LhdTunnelEnv:
    """The :class:`LhdTunnelEnv` the episode reset with ``seed`` runs in (a route mix draws
    that episode's route now, so the stack read before the reset is the episode's)."""
    base = env.unwrapped
    if isinstance(base, RouteMix):
        base.prepare(seed)
    return inner(env)


def action_names(env: gym.Env) -> list[str]:
    """The agent's action names of a stack (without the wall-follower's hidden action)."""
    return inner(env).task.action_names()
