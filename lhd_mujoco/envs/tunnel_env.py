"""The gymnasium environment ``lhd_mujoco/LhdTunnel-v0``: the paper's states, actions and
rewards on the MuJoCo LHD in a tunnel.

Each step holds one action for ``control_dt`` (1 s, as in the paper). Action and observation
sets (``EnvCfg.action_set``):

* ``dqn`` (Sec. 3.1): actions forward, backward, left, right; states [v, γ, s3, s4] = speed
  [m/s], articulation [rad], distance from the start and to the goal [m];
* ``tcb`` (Sec. 3.2): actions decrease, increase γ while driving forward; states
  [v, γ, D_l, D_r, D_f], or [v, γ, D_l, D_r, D_m, D_f] when the scenario has a mid point;
* ``rich``: forward, backward, left, right, hold; states [v, γ, D_l, D_r, D_front, D_f,
  heading error and distance to the next route node, (D_m)] then every radar ray as a share of
  its detection range (1 = nothing).

Distances to the start, mid point and goal are straight-line distances from the front axle (the
paper's machine sensed "the distance from the endpoint", not its position). The reward is the sum
of named terms (``lhd_mujoco.envs.rewards``) reported in ``info`` as ``reward_<term>``. Episodes end on
the goal, on a crash (``terminate_on_crash``), on simulator instability (``info["unstable"]``),
and are truncated at the scenario's step limit.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np

from lhd_mujoco.config import EnvCfg, from_dict
from lhd_mujoco.machine.drive import Action, Drive, DriveCommand
from lhd_mujoco.control.wall_follow import WallFollower
from lhd_mujoco.machine.lhd import LhdHandles, reset_actuator_state
from lhd_mujoco.machine.scene import ContactClassifier, build_scene
from lhd_mujoco.machine.radar import Radar, RadarReading
from lhd_mujoco.envs.rewards import TERMS, StepFacts, goal_reached, mid_reached, reward_terms
from lhd_mujoco.envs.scenario import Scenario, resolve_scenario, scenario_config

ACTION_SETS: dict[str, tuple[Action | None, ...]] = {
    "dqn": (Action.FORWARD, Action.BACKWARD, Action.LEFT, Action.RIGHT),
    "tcb": (Action.DECREASE, Action.INCREASE),
    "rich": (Action.FORWARD, Action.BACKWARD, Action.LEFT, Action.RIGHT, None),  # None = hold
}
#: Physics time the machine is left to settle on its tyres at reset [s].
SETTLE_TIME = 0.2
MAX_DISTANCE = 1000.0  # [m] upper bound of distance observations


def make_config(config: EnvCfg | dict[str, Any] | None = None, **overrides: Any) -> EnvCfg:
    """An EnvCfg from a config, a dict of overrides (nested tables allowed), or keywords."""
    if config is None:
        config = EnvCfg()
    if isinstance(config, dict):
        config = from_dict(EnvCfg, config, where="env")
    if isinstance(overrides.get("scenario"), str):
        overrides["scenario"] = scenario_config(overrides["scenario"])
    if overrides:
        merged = dataclasses.asdict(config)
        for key, value in overrides.items():
            if isinstance(value, dict) and isinstance(merged.get(key), dict):
                merged[key].update(value)
            elif dataclasses.is_dataclass(value):
                merged[key] = dataclasses.asdict(value)
            else:
                merged[key] = value
        config = from_dict(EnvCfg, merged, where="env")
    if config.action_set not in ACTION_SETS:
        raise ValueError(
            f"env.action_set: {config.action_set!r} is not one of {sorted(ACTION_SETS)}"
        )
    return config


@dataclasses.dataclass
class StepRecord:
    """One environment step as a recording or a replay needs it."""

    driver: str  # "agent" or "follower"
    action: int | None  # the agent's action index, None for the follower
    speed: float  # commanded speed target [m/s]
    articulation: float  # commanded articulation target [rad]
    reward: float
    terms: dict[str, float]
    front_axle: tuple[float, float]
    rear_axle: tuple[float, float]
    heading_front: float
    heading_rear: float
    articulation_measured: float
    speed_measured: float
    time: float


class LhdTunnelEnv(gym.Env):
    """See the module docstring."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 1}

    def __init__(
        self,
        config: EnvCfg | dict[str, Any] | None = None,
        render_mode: str | None = None,
        resolved: Scenario | None = None,
        **overrides: Any,
    ) -> None:
        """``config`` (an EnvCfg or a dict of overrides) and keyword overrides of its fields;
        ``scenario`` may be a bundled scenario's name. ``resolved`` reuses a resolved scenario."""
        super().__init__()
        self.cfg = make_config(config, **overrides)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r} is not supported (rgb_array)")
        self.render_mode = render_mode
        self.scenario = resolved or resolve_scenario(self.cfg.scenario)
        cfg = self.cfg
        self.model = build_scene(
            self.scenario.tunnel, self.scenario.start_pose(cfg.lhd), cfg.lhd, cfg.radar, cfg.sim
        )
        self.data = mujoco.MjData(self.model)
        self.drive = Drive(self.model, cfg.lhd)
        self.handles = LhdHandles(self.model, cfg.lhd)
        self.radar = Radar(self.model, cfg.radar)
        self.contacts = ContactClassifier(self.model)
        self.follower = WallFollower(cfg.follower)
        self.actions = ACTION_SETS[cfg.action_set]
        self.action_space = gym.spaces.Discrete(len(self.actions))
        low, high = self._obs_bounds()
        self.observation_space = gym.spaces.Box(low, high, dtype=np.float32)
        self._root_qpos0 = self.model.qpos0[
            self.handles.root_qpos : self.handles.root_qpos + 7
        ].copy()
        self._chunk = max(1, round(cfg.crash_check_dt / self.model.opt.timestep))
        self._renderer: mujoco.Renderer | None = None
        self.reading: RadarReading | None = None
        #: Called after every physics chunk (``crash_check_dt``) of a step, e.g. by a viewer.
        self.on_chunk: Callable[[], None] | None = None
        #: Called with the environment after every step (agent and wall-follower steps alike).
        self.on_step: Callable[[LhdTunnelEnv], None] | None = None
        self.steps = 0
        self.history: list[StepRecord] = []

    # --- spaces ---------------------------------------------------------------------------
    @property
    def has_mid(self) -> bool:
        return self.scenario.mid is not None

    def observation_names(self) -> list[str]:
        """Names of the observation vector's entries (units in the module docstring)."""
        if self.cfg.action_set == "dqn":
            return ["speed", "articulation", "distance_from_start", "distance_to_goal"]
        if self.cfg.action_set == "tcb":
            mid = ["distance_to_mid"] if self.has_mid else []
            return ["speed", "articulation", "d_left", "d_right", *mid, "distance_to_goal"]
        names = [
            "speed",
            "articulation",
            "d_left",
            "d_right",
            "d_front",
            "distance_to_goal",
            "heading_to_next_node",
            "distance_to_next_node",
        ]
        names += ["distance_to_mid"] if self.has_mid else []
        for radar, fan in self.radar.fans.items():
            names += [f"{radar}_{i}" for i in range(len(fan.tangents))]
        return names

    def observation_scale(self) -> np.ndarray:
        """A typical magnitude of each observation (for input scaling in agents): top speed,
        the articulation limit, radar ranges, 20 m for route distances, pi for headings."""
        radar = self.cfg.radar
        typical = {
            "speed": self.cfg.lhd.max_speed,
            "articulation": math.radians(self.cfg.lhd.articulation_max),
            "d_left": radar.side_range,
            "d_right": radar.side_range,
            "d_front": radar.front_range,
            "heading_to_next_node": math.pi,
        }
        names = self.observation_names()
        scale = [typical.get(n, 1.0 if n.startswith("radar_") else 20.0) for n in names]
        return np.array(scale, dtype=np.float32)

    def _obs_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = [], []
        vmax = self.cfg.lhd.max_speed * 1.5
        gmax = math.radians(self.cfg.lhd.articulation_max) * 1.1
        for name in self.observation_names():
            if name == "speed":
                lo.append(-vmax), hi.append(vmax)
            elif name == "articulation":
                lo.append(-gmax), hi.append(gmax)
            elif name == "heading_to_next_node":
                lo.append(-math.pi), hi.append(math.pi)
            elif name.startswith("radar_"):
                lo.append(0.0), hi.append(1.0)
            else:
                lo.append(0.0), hi.append(MAX_DISTANCE)
        return np.array(lo, dtype=np.float32), np.array(hi, dtype=np.float32)

    # --- measurements ---------------------------------------------------------------------
    def front_axle(self) -> np.ndarray:
        return self.handles.front_axle_xy(self.data)

    def distance_to(self, point: np.ndarray | None) -> float | None:
        if point is None:
            return None
        return float(np.linalg.norm(self.front_axle() - point[:2]))

    def _next_node(self) -> tuple[float, float]:
        """Heading error [rad] and distance [m] from the front axle to the next route node."""
        route = self.scenario.route
        nodes = self.scenario.route_nodes
        if route is None or len(nodes) == 0:
            return 0.0, 0.0
        xy = self.front_axle()
        s_now = route.project(xy)
        s_nodes = np.array([route.project(n) for n in nodes])
        ahead = np.flatnonzero(s_nodes > s_now + 0.5)
        target = nodes[ahead[0]] if len(ahead) else nodes[-1]
        dx, dy = target - xy
        heading = math.remainder(
            math.atan2(dy, dx) - self.handles.front_heading(self.data), math.tau
        )
        return heading, float(math.hypot(dx, dy))

    def _observation(self) -> np.ndarray:
        h, d, r = self.handles, self.data, self.reading
        v, g = h.wheel_speed(d), h.articulation(d)
        s4 = self.distance_to(self.scenario.goal)
        if self.cfg.action_set == "dqn":
            obs = [v, g, self.distance_to(self._start_xy), s4]
        elif self.cfg.action_set == "tcb":
            mid = [self.distance_to(self.scenario.mid)] if self.has_mid else []
            obs = [v, g, r.d_left, r.d_right, *mid, s4]
        else:
            heading, dist = self._next_node()
            obs = [v, g, r.d_left, r.d_right, r.d_front, s4, heading, dist]
            obs += [self.distance_to(self.scenario.mid)] if self.has_mid else []
            for name, fan in self.radar.fans.items():
                obs += list(np.nan_to_num(r.dist[name] / fan.limits, nan=1.0))
        low, high = self.observation_space.low, self.observation_space.high
        return np.clip(np.array(obs, dtype=np.float32), low, high)

    # --- gymnasium API --------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        m, d, cfg = self.model, self.data, self.cfg
        mujoco.mj_resetData(m, d)
        adr = self.handles.root_qpos
        qpos = self._root_qpos0.copy()
        if cfg.start_noise > 0 or cfg.start_yaw_noise > 0:
            yaw0 = self.scenario.start_yaw
            dx, dy = self.np_random.uniform(-cfg.start_noise, cfg.start_noise, size=2)
            dyaw = math.radians(self.np_random.uniform(-cfg.start_yaw_noise, cfg.start_yaw_noise))
            qpos[0] += dx * math.cos(yaw0) - dy * math.sin(yaw0)
            qpos[1] += dx * math.sin(yaw0) + dy * math.cos(yaw0)
            yaw = yaw0 + dyaw
            qpos[3:7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        d.qpos[adr : adr + 7] = qpos
        reset_actuator_state(m, d)
        mujoco.mj_forward(m, d)
        mujoco.mj_step(m, d, nstep=round(SETTLE_TIME / m.opt.timestep))
        self._start_xy = self.front_axle()
        self.reading = self.radar.cast(m, d)
        self.steps = 0
        self._mid_paid = False
        self.history = []
        return self._observation(), self._info(terms=None, crashed=False, unstable=False)

    def step(self, action: int) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        choice = self.actions[int(action)]
        cmd = (
            DriveCommand()
            if choice is None
            else self.drive.command_for(
                choice, self.data, self.cfg.control_dt, self.cfg.tcb_step, self.cfg.tcb_speed
            )
        )
        return self.step_command(cmd, driver="agent", action=int(action))

    def follower_command(self) -> DriveCommand:
        """Algorithm 1's command for the current radar reading."""
        return self.follower.command(self.reading, self.handles.articulation_command(self.data))

    def step_command(
        self, cmd: DriveCommand, driver: str = "agent", action: int | None = None
    ) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Hold ``cmd`` for one decision (the agent's and the wall-follower's steps alike)."""
        m, d, h, cfg = self.model, self.data, self.handles, self.cfg
        start_before = self.distance_to(self._start_xy)
        goal_before = self.distance_to(self.scenario.goal)
        crashed = unstable = False
        warnings_before = _warning_count(d)
        for seg in self.drive.plan(d, cmd, cfg.control_dt):
            d.ctrl[:] = seg.ctrl
            left = seg.steps
            while left > 0:
                n = min(left, self._chunk)
                mujoco.mj_step(m, d, nstep=n)
                left -= n
                if self.on_chunk is not None:
                    self.on_chunk()
                unstable = _warning_count(d) > warnings_before or not h.state_is_finite(d)
                crashed = crashed or self.contacts.crashed(d)
                if unstable or (crashed and cfg.terminate_on_crash):
                    break
            if unstable or (crashed and cfg.terminate_on_crash):
                break
        self.steps += 1
        self.reading = self.radar.cast(m, d)
        articulation = h.articulation(d)
        mid_after = self.distance_to(self.scenario.mid)
        facts = StepFacts(
            start_before=start_before,
            start_after=self.distance_to(self._start_xy),
            goal_before=goal_before,
            goal_after=self.distance_to(self.scenario.goal),
            mid_after=mid_after,
            d_left=self.reading.d_left,
            d_right=self.reading.d_right,
            articulation=articulation,
            crashed=crashed,
            mid_paid=self._mid_paid,
        )
        terms = reward_terms(cfg.reward, facts)
        if terms["mid"]:
            self._mid_paid = True
        reward = float(sum(terms.values()))
        at_goal = goal_reached(cfg.reward, facts.goal_after, articulation)
        terminated = at_goal or unstable or (crashed and cfg.terminate_on_crash)
        truncated = (not terminated) and self.steps >= cfg.scenario.max_steps
        speed, gamma, _ = self.drive.clip(cmd, d)
        self.history.append(
            StepRecord(
                driver=driver,
                action=action,
                speed=speed,
                articulation=gamma,
                reward=reward,
                terms=terms,
                front_axle=tuple(float(v) for v in self.front_axle()),
                rear_axle=tuple(float(v) for v in d.site_xpos[h.rear_axle, :2]),
                heading_front=h.front_heading(d),
                heading_rear=h.rear_heading(d),
                articulation_measured=articulation,
                speed_measured=h.wheel_speed(d),
                time=float(d.time),
            )
        )
        info = self._info(terms, crashed, unstable)
        info["driver"] = driver
        if self.on_step is not None:
            self.on_step(self)
        return self._observation(), reward, terminated, truncated, info

    def _info(
        self, terms: dict[str, float] | None, crashed: bool, unstable: bool
    ) -> dict[str, Any]:
        d, h, r = self.data, self.handles, self.reading
        articulation = h.articulation(d)
        info: dict[str, Any] = {
            "crashed": crashed,
            "unstable": unstable,
            "goal_reached": goal_reached(
                self.cfg.reward, self.distance_to(self.scenario.goal), articulation
            ),
            "mid_reached": mid_reached(
                self.cfg.reward, self.distance_to(self.scenario.mid), articulation
            ),
            "distance_to_goal": self.distance_to(self.scenario.goal),
            "front_axle": self.front_axle(),
            "articulation": articulation,
            "speed": h.wheel_speed(d),
            "time": float(d.time),
            "steps": self.steps,
            "straight_pattern": r.straight_pattern,
        }
        for term in TERMS:
            info[f"reward_{term}"] = terms[term] if terms else 0.0
        return info

    # --- rendering ------------------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, height=480, width=640)
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = self.handles.front_frame
        cam.distance, cam.elevation = 18.0, -35.0
        cam.azimuth = math.degrees(self.handles.front_heading(self.data)) + 180.0
        self._renderer.update_scene(self.data, cam)
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def _warning_count(d: mujoco.MjData) -> int:
    return int(sum(d.warning[i].number for i in range(len(d.warning))))
