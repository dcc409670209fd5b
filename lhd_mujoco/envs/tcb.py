"""The TCB hand-over (the paper's Sec. 3.2): the wall-follower drives while the radar shows the
straight-drift pattern (L_f false, L_l and L_r true); when the pattern breaks (an intersection,
a bend, a wall ahead) control passes to the agent until it holds again.

:class:`TcbWrapper` is a gymnasium wrapper around an :class:`LhdTunnelEnv` made with
``follower_action=True`` (the wall-follower is then the inner environment's last action, so every
step goes through ``step``), so any RL library can train on it; :class:`TcbEnv` is the whole stack
as one environment (the one registered as ``lhd_mujoco/LhdTunnelTcb-v0``). The agent sees only
its decision points: after each agent step the wall-follower drives until the pattern breaks or
the episode ends, and the rewards of all those steps are summed. ``info["tcb_steps"]`` is the
number of environment steps the transition took (discount by gamma ** tcb_steps),
``info["drivers"]`` says who drove each of them. After ``reset``, ``info["follower_steps"]`` and
``info["follower_reward"]`` describe the stretch the follower drove before the first decision,
and ``info["episode_over"]`` is true when it finished the episode on its own (nothing left to
decide: reset again).
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from lhd_mujoco.envs.history import EpisodeHistory
from lhd_mujoco.envs.tunnel_env import FOLLOWER, LhdTunnelEnv

Step = tuple[np.ndarray, float, bool, bool, dict[str, Any]]


class TcbWrapper(gym.Wrapper):
    """The hand-over as a gymnasium wrapper (any RL library): the agent's actions are the inner
    environment's, less its wall-follower action."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        lhd = env.unwrapped
        if not isinstance(lhd, LhdTunnelEnv) or lhd.follow_action is None:
            raise TypeError("TcbWrapper wraps an LhdTunnelEnv made with follower_action=True")
        self.follow = lhd.follow_action
        self.action_space = gym.spaces.Discrete(self.follow)

    def _follow(self, obs: np.ndarray, info: dict[str, Any]) -> tuple[Step, list[str]]:
        """Let the wall-follower drive while the pattern holds; the rewards are summed."""
        lhd = self.env.unwrapped
        total, drivers = 0.0, []
        terminated = truncated = False
        while lhd.follower_in_control():
            obs, reward, terminated, truncated, info = self.env.step(self.follow)
            total += reward
            drivers.append(FOLLOWER)
            if terminated or truncated:
                break
        return (obs, total, terminated, truncated, info), drivers

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        (obs, reward, terminated, truncated, step_info), drivers = self._follow(obs, info)
        info = {**info, **step_info} if drivers else dict(info)
        info.update(
            follower_steps=len(drivers),
            follower_reward=reward,
            episode_over=bool(terminated or truncated),
            tcb_steps=len(drivers),
            drivers=drivers,
        )
        return obs, info

    def step(self, action: int) -> Step:
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        obs, reward, terminated, truncated, info = self.env.step(action)
        drivers = [info["driver"]]
        if not (terminated or truncated):
            (obs, more, terminated, truncated, follow_info), followed = self._follow(obs, info)
            if followed:
                reward += more
                info = {**follow_info, "driver": drivers[0], "action": int(action)}
                drivers += followed
        info = dict(info)
        info.update(tcb_steps=len(drivers), follower_steps=len(drivers) - 1, drivers=drivers)
        return obs, float(reward), terminated, truncated, info


class TcbEnv(gym.Env):
    """The hand-over as one environment: ``TcbWrapper(EpisodeHistory(LhdTunnelEnv(...,
    follower_action=True)))``; ``.lhd`` is the inner LhdTunnelEnv, ``.history`` its step
    history."""

    metadata: ClassVar[dict[str, Any]] = LhdTunnelEnv.metadata

    def __init__(self, **kwargs: Any) -> None:
        super().__init__()
        if kwargs.get("config") is None:
            kwargs.setdefault("action_set", "tcb")  # the paper's TCB actions unless configured
        self.lhd = LhdTunnelEnv(follower_action=True, **kwargs)
        self.history = EpisodeHistory(self.lhd)
        self.stack = TcbWrapper(self.history)
        self.action_space = self.stack.action_space
        self.observation_space = self.lhd.observation_space
        self.render_mode = self.lhd.render_mode

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        return self.stack.reset(seed=seed, options=options)

    def step(self, action: int) -> Step:
        return self.stack.step(action)

    def action_names(self) -> list[str]:
        return self.lhd.task.action_names()

    def render(self) -> np.ndarray | None:
        return self.lhd.render()

    def close(self) -> None:
        self.lhd.close()
