"""A scripted driver for the route-conditioned TCB actions, and its episodes as demonstrations
for a learner before it trains (``ExperimentCfg.demo_episodes``): in its replay memory, or
(DQfD, ``DQNCfg.demo_fraction``) in a memory of their own with a large-margin loss.

Where the TCB gives it control, :class:`ScriptedRouteAgent` decides as a route follower would:
pure pursuit's articulation towards the route ``ROUTE_LOOKAHEAD`` m ahead, rounded to the
actions (hold within ``HOLD_WITHIN`` of it, else decrease / increase). The wall-follower, the
hand-over and the radar are the environment's, so what it drives to the goal is what these
actions can reach (``tools/route_oracle.py``), and its transitions are the learner's own kind.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

from lhd_mujoco.control.pursuit import PurePursuit
from lhd_mujoco.envs.make import inner
from lhd_mujoco.envs.rollout import rollout
from lhd_mujoco.envs.tasks import ROUTE_LOOKAHEAD
from lhd_mujoco.learning.dqn import DQNAgent
from lhd_mujoco.util.polyline import Polyline

#: The scripted agent holds the articulation while pure pursuit's target is this close [rad].
HOLD_WITHIN = math.radians(10.0)
DECREASE, INCREASE, HOLD = 0, 1, 2  # the tcb_route(_track) actions
ROUTE_SETS = ("tcb_route", "tcb_route_track")


class ScriptedRouteAgent:
    """A policy for :func:`~lhd_mujoco.envs.rollout.rollout` on a route-conditioned TCB stack
    (``env.action_set`` in ``ROUTE_SETS``): returns ``(action, None)`` for the current state of
    ``env``'s machine on its episode's route."""

    def __init__(self, env: gym.Env) -> None:
        self.env = env
        self._route = None
        self._pursuit: PurePursuit | None = None

    def __call__(self, obs: np.ndarray) -> tuple[int, None]:
        lhd = inner(self.env)
        route = lhd.scenario.route
        if route is None:
            raise ValueError(f"{lhd.cfg.scenario.description}: the scripted agent needs a route")
        if route is not self._route or self._pursuit is None:
            path = Polyline(route.points[:, :2])
            self._route, self._pursuit = route, PurePursuit(path, lhd.cfg.lhd, ROUTE_LOOKAHEAD)
        target = self._pursuit.articulation(lhd.front_axle(), lhd.handles.front_heading(lhd.data))
        error = target - lhd.handles.articulation_command(lhd.data)
        action = HOLD if abs(error) < HOLD_WITHIN else INCREASE if error > 0 else DECREASE
        return action, None


def fill_memory(env: gym.Env, agent: DQNAgent, seeds: list[int]) -> tuple[int, int]:
    """One episode of :class:`ScriptedRouteAgent` per seed of ``seeds``, handed to ``agent``
    (:meth:`DQNAgent.store_demonstrations`; the agent's decision count, and so its exploration
    schedule, is left as it is). Without DQfD (``dqn.demo_fraction`` = 0) every transition is
    stored, as the learner's own would be; with it, only those of episodes that reached the
    goal, as the actions to teach. Returns the episodes that reached the goal and the
    transitions stored."""
    scripted = ScriptedRouteAgent(env)
    keep_all = agent.cfg.demo_fraction <= 0
    kept: list[tuple] = []
    episode: list[tuple] = []  # the current one's transitions
    goals = 0

    def store(obs, action, reward, obs2, terminated, info) -> None:
        k = int(info.get("tcb_steps", 1))
        episode.append((np.array(obs), action, reward, np.array(obs2), terminated, k))

    for seed in seeds:
        episode.clear()
        success = bool(rollout(env, scripted, seed, on_transition=store).success)
        goals += success
        if success or keep_all:
            kept += episode
    if not kept and not keep_all:
        raise ValueError(
            f"none of the {len(seeds)} scripted episodes reached the goal: DQfD "
            "(dqn.demo_fraction) has no demonstration to learn from"
        )
    agent.store_demonstrations(kept)
    return goals, len(kept)
