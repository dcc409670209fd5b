"""Action and observation sets: one :class:`Task` per set (``EnvCfg.action_set``), so the
environment never branches on the set's name.

* ``dqn`` (the paper's Sec. 3.1): actions forward, backward, left, right; states
  [v, γ, s3, s4] = speed [m/s], articulation [rad], distance from the start and to the goal [m];
* ``tcb`` (Sec. 3.2): actions decrease, increase γ while driving forward; states
  [v, γ, D_l, D_r, D_f], or [v, γ, D_l, D_r, D_m, D_f] when the scenario has a mid point;
* ``tcb_hold``: the ``tcb`` actions and hold (drive on at the TCB speed, γ unchanged), the
  ``tcb`` states (beside the paper, for hand-overs before the junction);
* ``tcb_route``: the ``tcb_hold`` actions; the ``tcb`` states (no mid point), the route's
  turn at the next junction [rad], the heading of its exit drift relative to the machine's
  [rad] and the distance to the junction [m] (one policy for any route);
* ``tcb_route_track``: the ``tcb_route`` actions and states and the bearing of the route a few
  metres ahead relative to the machine's heading [rad] (a loader that localises on its map);
* ``rich``: forward, backward, left, right, hold; states [v, γ, D_l, D_r, D_front, D_f,
  heading error and distance to the next route node, (D_m)] then every radar ray as a share of
  its detection range (1 = nothing);
* ``command``: a continuous action [target speed m/s, target articulation rad] (what a replay of
  recorded commands or a continuous-control agent sends) with the ``rich`` states.

A task sees the environment through its public measurements (``front_axle``, ``distance_to``,
``handles``, ``data``, ``reading``, ``scenario``, ``radar``, ``cfg``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, ClassVar

import gymnasium as gym
import numpy as np

from lhd_mujoco.envs.scenario import TURN_SPAN
from lhd_mujoco.machine.drive import Action, DriveCommand

if TYPE_CHECKING:  # typing only: the environment imports this module
    from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv

MAX_DISTANCE = 1000.0  # [m] upper bound of distance observations
ROUTE_LOOKAHEAD = 4.0  # [m] along the route: the point whose bearing tcb_route_track reports


class Task:
    """Maps the agent's actions to drive commands and the machine's state to observations."""

    name: ClassVar[str]
    #: The discrete actions in index order (``None`` = hold the current command).
    actions: ClassVar[tuple[Action | None, ...]] = ()

    def __init__(self, env: LhdTunnelEnv) -> None:
        self.env = env

    # --- actions --------------------------------------------------------------------------
    def action_space(self, extra: int = 0) -> gym.Space:
        """The agent's action space; ``extra`` more discrete actions after the task's own."""
        return gym.spaces.Discrete(len(self.actions) + extra)

    @classmethod
    def action_names(cls) -> list[str]:
        return [a.name.lower() if a is not None else "hold" for a in cls.actions]

    def command(self, action: int | np.ndarray) -> DriveCommand:
        """The drive command one action stands for."""
        env = self.env
        choice = self.actions[int(action)]
        if choice is None:
            return DriveCommand()
        cfg = env.cfg
        return env.drive.command_for(choice, env.data, cfg.control_dt, cfg.tcb_step, cfg.tcb_speed)

    # --- observations ---------------------------------------------------------------------
    def observation_names(self) -> list[str]:
        raise NotImplementedError

    def observation(self) -> list[float]:
        raise NotImplementedError

    def observation_scale(self) -> np.ndarray:
        """A typical magnitude of each observation (for input scaling in agents): top speed,
        the articulation limit, radar ranges, 20 m for route distances, pi for headings."""
        cfg = self.env.cfg
        typical = {
            "speed": cfg.lhd.max_speed,
            "articulation": math.radians(cfg.lhd.articulation_max),
            "d_left": cfg.radar.side_range,
            "d_right": cfg.radar.side_range,
            "d_front": cfg.radar.front_range,
            "heading_to_next_node": math.pi,
            "next_turn": math.pi / 2,
            "exit_heading": math.pi / 2,
            "route_bearing": math.pi / 4,
        }
        names = self.observation_names()
        scale = [typical.get(n, 1.0 if n.startswith("radar_") else 20.0) for n in names]
        return np.array(scale, dtype=np.float32)

    def observation_space(self) -> gym.spaces.Box:
        lo, hi = [], []
        cfg = self.env.cfg
        vmax = cfg.lhd.max_speed * 1.5
        gmax = math.radians(cfg.lhd.articulation_max) * 1.1
        for name in self.observation_names():
            if name == "speed":
                lo.append(-vmax), hi.append(vmax)
            elif name == "articulation":
                lo.append(-gmax), hi.append(gmax)
            elif name in ("heading_to_next_node", "next_turn", "exit_heading", "route_bearing"):
                lo.append(-math.pi), hi.append(math.pi)
            elif name.startswith("radar_"):
                lo.append(0.0), hi.append(1.0)
            else:
                lo.append(0.0), hi.append(MAX_DISTANCE)
        return gym.spaces.Box(np.array(lo, np.float32), np.array(hi, np.float32), dtype=np.float32)

    def _mid(self) -> list[str]:
        return ["distance_to_mid"] if self.env.scenario.mid is not None else []

    def _mid_value(self) -> list[float]:
        env = self.env
        return [env.distance_to(env.scenario.mid)] if env.scenario.mid is not None else []


class DqnTask(Task):
    name = "dqn"
    actions = (Action.FORWARD, Action.BACKWARD, Action.LEFT, Action.RIGHT)

    def observation_names(self) -> list[str]:
        return ["speed", "articulation", "distance_from_start", "distance_to_goal"]

    def observation(self) -> list[float]:
        env = self.env
        h, d = env.handles, env.data
        return [
            h.wheel_speed(d),
            h.articulation(d),
            env.distance_to(env.start_xy),
            env.distance_to(env.scenario.goal),
        ]


class TcbTask(Task):
    name = "tcb"
    actions = (Action.DECREASE, Action.INCREASE)

    def observation_names(self) -> list[str]:
        return ["speed", "articulation", "d_left", "d_right", *self._mid(), "distance_to_goal"]

    def observation(self) -> list[float]:
        env = self.env
        h, d, r = env.handles, env.data, env.reading
        s4 = env.distance_to(env.scenario.goal)
        return [h.wheel_speed(d), h.articulation(d), r.d_left, r.d_right, *self._mid_value(), s4]


class TcbHoldTask(TcbTask):
    """The TCB actions and one more, hold: drive on at the TCB speed with the articulation as it
    is (with a hand-over before the junction, the agent can wait for the turn instead of
    swinging the machine left and right down the straight drift)."""

    name = "tcb_hold"
    actions = (Action.DECREASE, Action.INCREASE, None)

    def command(self, action: int | np.ndarray) -> DriveCommand:
        if self.actions[int(action)] is not None:
            return super().command(action)
        env = self.env
        lhd, tcb_speed = env.cfg.lhd, env.cfg.tcb_speed
        speed = lhd.max_speed if tcb_speed is None else min(tcb_speed, lhd.max_speed)
        return DriveCommand(speed=speed, articulation=env.handles.articulation_command(env.data))


class TcbRouteTask(TcbHoldTask):
    """Beyond the paper: one policy for any route. The ``tcb_hold`` actions; the ``tcb``
    states (without a mid point) and what a loader gets from dispatch about its route and
    knows of its own heading: the turn the route takes at the next junction [rad, positive
    left; 0 straight on], the heading of the drift the route leaves that junction by relative
    to the front frame's (how much of the turn is still to come) [rad], and how far along the
    route the junction lies [m, 0 once reached]. With no junction left: no turn, the heading
    of the route at the goal, 0 (``LhdTunnelEnv.next_junction``). The distances to the goal
    and to the junction saturate at ``EnvCfg.route_horizon``."""

    name = "tcb_route"

    def observation_names(self) -> list[str]:
        names = ["speed", "articulation", "d_left", "d_right", "distance_to_goal"]
        return [*names, "next_turn", "exit_heading", "distance_to_junction"]

    def observation(self) -> list[float]:
        env = self.env
        h, d, r = env.handles, env.data, env.reading
        route = env.scenario.route
        turn, ahead, exit_heading = 0.0, 0.0, 0.0
        if route is not None:
            s_now = route.project(env.front_axle())
            s_exit = route.length
            nxt = env.next_junction()
            if nxt is not None:
                s_j, deg = nxt
                turn, ahead = math.radians(deg), max(s_j - s_now, 0.0)
                s_exit = min(s_j + TURN_SPAN, route.length)
            exit_heading = math.remainder(route.heading_at(s_exit) - h.front_heading(d), math.tau)
        horizon = env.cfg.route_horizon
        goal = min(env.distance_to(env.scenario.goal), horizon)
        obs = [h.wheel_speed(d), h.articulation(d), r.d_left, r.d_right, goal]
        return [*obs, turn, exit_heading, min(ahead, horizon)]


class TcbRouteTrackTask(TcbRouteTask):
    """``tcb_route`` for a loader that also localises on its map (as automated LHDs do against
    their scans): one more state, the bearing of the route point ``ROUTE_LOOKAHEAD`` m ahead of
    the front axle's nearest route point, relative to the front frame's heading [rad, positive
    left]. Where ``tcb_route`` says how much of the turn is left, this says where the drift the
    route takes lies right now, whatever the junction's shape (what a pure-pursuit driver
    steers by; the radar states still say how close the walls are)."""

    name = "tcb_route_track"

    def observation_names(self) -> list[str]:
        return [*super().observation_names(), "route_bearing"]

    def observation(self) -> list[float]:
        env = self.env
        bearing = 0.0
        route = env.scenario.route
        if route is not None:
            xy = env.front_axle()
            dx, dy = route.position(route.project(xy) + ROUTE_LOOKAHEAD)[:2] - xy
            heading = env.handles.front_heading(env.data)
            bearing = math.remainder(math.atan2(dy, dx) - heading, math.tau)
        return [*super().observation(), bearing]


class RichTask(Task):
    name = "rich"
    actions = (Action.FORWARD, Action.BACKWARD, Action.LEFT, Action.RIGHT, None)

    def observation_names(self) -> list[str]:
        names = ["speed", "articulation", "d_left", "d_right", "d_front", "distance_to_goal"]
        names += ["heading_to_next_node", "distance_to_next_node", *self._mid()]
        for radar, fan in self.env.radar.fans.items():
            names += [f"{radar}_{i}" for i in range(len(fan.tangents))]
        return names

    def observation(self) -> list[float]:
        env = self.env
        h, d, r = env.handles, env.data, env.reading
        heading, dist = self._next_node()
        obs = [h.wheel_speed(d), h.articulation(d), r.d_left, r.d_right, r.d_front]
        obs += [env.distance_to(env.scenario.goal), heading, dist, *self._mid_value()]
        for name, fan in env.radar.fans.items():
            obs += list(np.nan_to_num(r.dist[name] / fan.limits, nan=1.0))
        return obs

    def _next_node(self) -> tuple[float, float]:
        """Heading error [rad] and distance [m] from the front axle to the next route node."""
        env = self.env
        route, nodes = env.scenario.route, env.scenario.route_nodes
        if route is None or len(nodes) == 0:
            return 0.0, 0.0
        xy = env.front_axle()
        s_now = route.project(xy)
        s_nodes = np.array([route.project(n) for n in nodes])
        ahead = np.flatnonzero(s_nodes > s_now + 0.5)
        target = nodes[ahead[0]] if len(ahead) else nodes[-1]
        dx, dy = target - xy
        heading = math.remainder(math.atan2(dy, dx) - env.handles.front_heading(env.data), math.tau)
        return heading, float(math.hypot(dx, dy))


class CommandTask(RichTask):
    """Continuous targets [speed m/s, articulation rad] instead of discrete actions."""

    name = "command"
    actions = ()

    def action_space(self, extra: int = 0) -> gym.Space:
        if extra:
            raise ValueError("the command action set has no discrete actions to add to")
        lhd = self.env.cfg.lhd
        g = math.radians(lhd.articulation_max)
        hi = np.array([lhd.max_speed, g])
        return gym.spaces.Box(-hi, hi, dtype=np.float64)  # exact commands for replays

    @classmethod
    def action_names(cls) -> list[str]:
        return ["speed", "articulation"]

    def command(self, action: int | np.ndarray) -> DriveCommand:
        speed, gamma = (float(v) for v in np.asarray(action, dtype=np.float64).reshape(2))
        return DriveCommand(speed=speed, articulation=gamma)


TASKS: dict[str, type[Task]] = {
    t.name: t
    for t in (DqnTask, TcbTask, TcbHoldTask, TcbRouteTask, TcbRouteTrackTask, RichTask, CommandTask)
}
