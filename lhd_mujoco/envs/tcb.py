"""The TCB hand-over (the paper's Sec. 3.2): the wall-follower drives while the radar shows the
straight-drift pattern (L_f false, L_l and L_r true); when the pattern breaks (an intersection,
a bend, a wall ahead) control passes to the agent until it holds again.

:class:`TcbWrapper` is a gymnasium wrapper around an :class:`LhdTunnelEnv`, so any RL library
can train on it; :class:`TcbEnv` is the same hand-over as a self-contained environment (the one
registered as ``lhd_mujoco/LhdTunnelTcb-v0``). The agent sees only its decision points: after each
agent step the wall-follower drives until the pattern breaks or the episode ends, and the rewards
of all those steps are summed. ``info["tcb_steps"]`` is the number of environment steps the
transition took (discount by gamma ** tcb_steps), ``info["drivers"]`` says who drove each of
them. After ``reset``, ``info["follower_steps"]`` and ``info["follower_reward"]`` describe the
stretch the follower drove before the first decision, and ``info["episode_over"]`` is true when
it finished the episode on its own (nothing left to decide: reset again).
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv

Step = tuple[np.ndarray, float, bool, bool, dict[str, Any]]


def _follow(env: LhdTunnelEnv, obs: np.ndarray, info: dict[str, Any]) -> tuple[Step, list[str]]:
    """Let the wall-follower drive while the pattern holds; the rewards are summed."""
    total, drivers = 0.0, []
    terminated = truncated = False
    while env.follower.in_control(env.reading):
        obs, reward, terminated, truncated, info = env.step_command(
            env.follower_command(), driver="follower"
        )
        total += reward
        drivers.append("follower")
        if terminated or truncated:
            break
    return (obs, total, terminated, truncated, info), drivers


def tcb_reset(
    env: LhdTunnelEnv, seed: int | None, options: dict[str, Any] | None
) -> tuple[np.ndarray, dict[str, Any]]:
    obs, info = env.reset(seed=seed, options=options)
    (obs, reward, terminated, truncated, step_info), drivers = _follow(env, obs, info)
    info = {**info, **step_info} if drivers else dict(info)
    info.update(
        follower_steps=len(drivers),
        follower_reward=reward,
        episode_over=bool(terminated or truncated),
        tcb_steps=len(drivers),
        drivers=drivers,
    )
    return obs, info


def tcb_step(env: LhdTunnelEnv, action: int) -> Step:
    obs, reward, terminated, truncated, info = env.step(action)
    drivers = ["agent"]
    if not (terminated or truncated):
        (obs, more, terminated, truncated, follow_info), followed = _follow(env, obs, info)
        if followed:
            reward += more
            info = follow_info
            drivers += followed
    info = dict(info)
    info.update(tcb_steps=len(drivers), follower_steps=len(drivers) - 1, drivers=drivers)
    info["driver"] = "agent"
    return obs, float(reward), terminated, truncated, info


class TcbWrapper(gym.Wrapper):
    """The hand-over as a gymnasium wrapper around an :class:`LhdTunnelEnv` (any RL library)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        if not isinstance(env.unwrapped, LhdTunnelEnv):
            raise TypeError("TcbWrapper wraps an LhdTunnelEnv")

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        return tcb_reset(self.env.unwrapped, seed, options)

    def step(self, action: int) -> Step:
        return tcb_step(self.env.unwrapped, action)


class TcbEnv(gym.Env):
    """The hand-over as a self-contained environment; ``.lhd`` is the inner LhdTunnelEnv."""

    metadata: ClassVar[dict[str, Any]] = LhdTunnelEnv.metadata

    def __init__(self, **kwargs: Any) -> None:
        super().__init__()
        if kwargs.get("config") is None:
            kwargs.setdefault("action_set", "tcb")  # the paper's TCB actions unless configured
        self.lhd = LhdTunnelEnv(**kwargs)
        self.action_space = self.lhd.action_space
        self.observation_space = self.lhd.observation_space
        self.render_mode = self.lhd.render_mode

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        return tcb_reset(self.lhd, seed, options)

    def step(self, action: int) -> Step:
        return tcb_step(self.lhd, action)

    def render(self) -> np.ndarray | None:
        return self.lhd.render()

    def close(self) -> None:
        self.lhd.close()
