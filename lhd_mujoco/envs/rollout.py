"""The rollout loop: one episode of a policy in an environment stack, the loop that training,
evaluation, the studies and the benchmarks share.

The policy maps an observation to ``(action, q_values or None)``. ``on_transition`` sees every
agent transition (a learner stores and learns there); ``on_step`` sees every environment step
as it happens, the wall-follower's included, with the q-values of the agent's decision on the
agent's steps (a recorder logs there).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from lhd_mujoco.envs.history import StepRecord, history_of
from lhd_mujoco.envs.make import for_episode, inner
from lhd_mujoco.envs.tunnel_env import AGENT, FOLLOWER, LhdTunnelEnv

Policy = Callable[[np.ndarray], tuple[Any, "np.ndarray | None"]]
#: ``on_transition(obs, action, reward, next_obs, terminated, info)``
OnTransition = Callable[[np.ndarray, Any, float, np.ndarray, bool, dict[str, Any]], None]
#: ``on_step(env, record, q_values_or_None)``
OnStep = Callable[[LhdTunnelEnv, StepRecord, "np.ndarray | None"], None]


@dataclasses.dataclass
class Episode:
    """What one rollout did: its steps and its outcome."""

    seed: int
    steps: list[StepRecord]
    final_info: dict[str, Any]
    sim_time: float
    wall_time: float
    progress: float
    """The furthest distance along the scenario's route the front axle reached [m]."""

    @property
    def success(self) -> bool:
        return bool(self.final_info["goal_reached"])

    @property
    def crashed(self) -> bool:
        return bool(self.final_info["crashed"])

    @property
    def episode_return(self) -> float:
        return float(sum(s.reward for s in self.steps))

    @property
    def agent_return(self) -> float:
        """The paper's score: the agent's own steps only."""
        return float(sum(s.reward for s in self.steps if s.driver == AGENT))

    @property
    def agent_steps(self) -> int:
        return sum(s.driver == AGENT for s in self.steps)

    @property
    def follower_steps(self) -> int:
        return sum(s.driver == FOLLOWER for s in self.steps)

    @property
    def mid_reached(self) -> bool:
        return any(s.terms.get("mid", 0.0) != 0.0 for s in self.steps)


def rollout(
    env: gym.Env,
    policy: Policy,
    seed: int,
    on_transition: OnTransition | None = None,
    on_step: OnStep | None = None,
) -> Episode:
    """Run one episode of ``policy`` from ``env.reset(seed=seed)``."""
    lhd = for_episode(env, seed)
    history = history_of(env)
    pending: dict[str, Any] = {"q": None}

    def listener(e: LhdTunnelEnv, record: StepRecord) -> None:
        on_step(e, record, pending["q"] if record.driver == AGENT else None)

    if on_step is not None:
        history.listeners.append(listener)
    t0 = time.perf_counter()
    try:
        obs, info = env.reset(seed=seed)
        done = bool(info.get("episode_over", False))
        while not done:
            action, pending["q"] = policy(obs)
            obs2, reward, terminated, truncated, info = env.step(action)
            if on_transition is not None:
                on_transition(obs, action, float(reward), obs2, bool(terminated), info)
            obs = obs2
            done = terminated or truncated
    finally:
        if on_step is not None:
            history.listeners.remove(listener)
    steps = list(history.steps)
    return Episode(
        seed=seed,
        steps=steps,
        final_info=info,
        sim_time=float(lhd.data.time),
        wall_time=time.perf_counter() - t0,
        progress=route_progress(lhd, steps),
    )


def route_progress(lhd: LhdTunnelEnv, steps: list[StepRecord]) -> float:
    """The furthest distance along the scenario's route the front axle reached [m]."""
    route = lhd.scenario.route
    if route is None or not steps:
        return math.nan
    return max(route.project(np.asarray(s.front_axle)) for s in steps)


def follower_policy(env: gym.Env) -> Policy:
    """The wall-follower (Algorithm 1) as a policy of a plain stack made with
    ``follower_action=True`` (the paper's traditional-control baseline)."""
    follow = inner(env).follow_action
    if follow is None:
        raise TypeError("the follower policy needs an LhdTunnelEnv made with follower_action=True")
    return lambda obs: (follow, None)
