"""The gymnasium environment ``lhd_mujoco/LhdTunnel-v0``: the paper's states, actions and
rewards on the MuJoCo LHD in a tunnel.

Each step holds one action for ``control_dt`` (1 s, as in the paper). The action and
observation set is a :class:`~lhd_mujoco.envs.tasks.Task` chosen by ``EnvCfg.action_set``
(``dqn``, ``tcb``, ``rich``, ``command``; see :mod:`lhd_mujoco.envs.tasks`). With
``follower_action=True`` the action space has one more action, the last: the wall-follower
(the paper's Algorithm 1) drives this step; the TCB hand-over (:mod:`lhd_mujoco.envs.tcb`) is
built on it, so every step of every driver goes through :meth:`LhdTunnelEnv.step`.

Distances to the start, mid point and goal are straight-line distances from the front axle (the
paper's machine sensed "the distance from the endpoint", not its position). The reward is the sum
of named terms (``lhd_mujoco.envs.rewards``) reported in ``info`` as ``reward_<term>``; ``info``
also carries everything a recording needs of the step (who drove, the command, the axles'
positions and headings). Episodes end on the goal, on a crash (``terminate_on_crash``), on
simulator instability (``info["unstable"]``), and are truncated at the scenario's step limit.
``info["is_success"]`` follows the gymnasium / Stable-Baselines3 convention (the goal reached).

Render modes: ``rgb_array`` (a chase view) and ``human`` (MuJoCo's passive viewer on the
model's ``chase`` camera, synchronised every ``crash_check_dt`` of simulated time at
``realtime`` x speed; ``viewer_key_callback`` receives the viewer's key presses).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np

from lhd_mujoco import names as C
from lhd_mujoco.config import EnvCfg, from_dict, merge
from lhd_mujoco.control.wall_follow import WallFollower
from lhd_mujoco.control.wall_follow import check_config as check_follower
from lhd_mujoco.envs.centring import centre_route
from lhd_mujoco.envs.rewards import TERMS, StepFacts, goal_reached, mid_reached, reward_terms
from lhd_mujoco.envs.scenario import Scenario, resolve_scenario, route_configs, scenario_config
from lhd_mujoco.envs.tasks import TASKS, Task
from lhd_mujoco.envs.tiles import (
    TileDiskCache,
    TileSet,
    auto_margin,
    machine_reach,
    move_state,
    radar_reach,
)
from lhd_mujoco.machine.drive import Drive
from lhd_mujoco.machine.floor_cull import FloorCull
from lhd_mujoco.machine.lhd import LhdHandles, reset_actuator_state
from lhd_mujoco.machine.radar import Radar, RadarReading
from lhd_mujoco.machine.scene import ContactClassifier, StartClearance, build_scene
from lhd_mujoco.machine.tyre_planes import TyrePlanes

#: Physics time the machine is left to settle on its tyres at reset [s].
SETTLE_TIME = 0.2
#: Draws of the start noise tried for a start clear of the tunnel before reset fails.
START_DRAWS = 20
#: The drivers a step can have: the agent's action, or the wall-follower's (Algorithm 1).
AGENT, FOLLOWER = "agent", "follower"
#: A junction is behind the machine once its front axle is this far beyond it along the route
#: [m] (the ``route`` hand-over then looks to the next one).
TURN_PASSED = 5.0
#: ``follower.route_within``: the largest articulation [rad] at which the follower takes control
#: back where the straight-drift pattern is broken (a machine still turned is finishing a turn:
#: the agent that began it keeps it; measured on the mine map's unseen routes:
#: docs/beyond_the_paper.md, "Control only near the route's junctions").
HANDBACK_ARTICULATION = math.radians(10.0)


def make_config(config: EnvCfg | dict[str, Any] | None = None, **overrides: Any) -> EnvCfg:
    """An EnvCfg from a config, a dict of overrides (nested tables allowed), or keywords."""
    if config is None:
        config = EnvCfg()
    if isinstance(config, dict):
        config = from_dict(EnvCfg, config, where="env")
    if isinstance(overrides.get("scenario"), str):
        overrides["scenario"] = scenario_config(overrides["scenario"])
    if "routes" in overrides:  # names, files and folders of scenarios, or ScenarioCfgs
        overrides["routes"] = [
            dataclasses.asdict(c) if dataclasses.is_dataclass(c) else c
            for r in overrides["routes"]
            for c in (route_configs([r]) if isinstance(r, str) else [r])
        ]
    if overrides:
        tree = {
            k: dataclasses.asdict(v) if dataclasses.is_dataclass(v) else v
            for k, v in overrides.items()
        }
        config = from_dict(EnvCfg, merge(dataclasses.asdict(config), tree), where="env")
    if config.action_set not in TASKS:
        raise ValueError(f"env.action_set: {config.action_set!r} is not one of {sorted(TASKS)}")
    check_follower(config.follower, where="env.follower")
    if not config.step_limit_scale > 0:
        raise ValueError(f"env.step_limit_scale: {config.step_limit_scale} must be > 0")
    if not config.route_horizon > 0:
        raise ValueError(f"env.route_horizon: {config.route_horizon} must be > 0 [m]")
    centre = config.route_centre
    if centre.enabled and not (centre.heights and min(centre.heights) >= 0 and centre.room > 0):
        raise ValueError(
            f"env.route_centre: heights {list(centre.heights)} must be given and >= 0 [m], "
            f"room {centre.room} > 0 [m]"
        )
    if config.follower.handover in ("lookahead", "route") and config.radar.lookahead_range <= 0:
        raise ValueError(
            f"env.follower.handover = {config.follower.handover!r} needs the forward-looking "
            "side rays: "
            "set env.radar.lookahead_range > 0 [m]"
        )
    return config


class LhdTunnelEnv(gym.Env):
    """See the module docstring."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "human"], "render_fps": 10}

    def __init__(
        self,
        config: EnvCfg | dict[str, Any] | None = None,
        render_mode: str | None = None,
        resolved: Scenario | None = None,
        follower_action: bool = False,
        realtime: float = 1.0,
        **overrides: Any,
    ) -> None:
        """``config`` (an EnvCfg or a dict of overrides) and keyword overrides of its fields;
        ``scenario`` may be a bundled scenario's name. ``resolved`` reuses a resolved scenario.
        ``follower_action`` adds the wall-follower as the last action; ``realtime`` is the
        speed of the ``human`` view (1 = real time)."""
        super().__init__()
        self.cfg = make_config(config, **overrides)
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode {render_mode!r} is not one of rgb_array, human")
        self.render_mode = render_mode
        self.realtime = realtime
        self._told: dict[int, tuple[Scenario, Scenario]] = {}
        self.scenario = self._route_told(resolved or resolve_scenario(self.cfg.scenario))
        cfg = self.cfg
        tunnel, pose = self.scenario.tunnel, self.scenario.start_pose(cfg.lhd)
        use_tiles = cfg.sim.tiles
        if use_tiles is None:
            use_tiles = isinstance(tunnel, str | Path)
        #: The tunnel's tiles (``lhd_mujoco.envs.tiles``) when only the hulls near the machine
        #: are simulated; ``model`` and ``data`` are then the current tile's.
        self.tiles: TileSet | None = None
        self._tile_key: tuple[int, int] | None = None
        self._classifiers: dict[tuple[int, int] | None, ContactClassifier] = {}
        self._floors_of: dict[tuple[int, int] | None, tuple[TyrePlanes, FloorCull]] = {}
        if use_tiles and render_mode != "human":
            sim = cfg.sim
            if sim.tile_margin <= 0:  # from the machine's reach
                sim = dataclasses.replace(
                    sim, tile_margin=auto_margin(cfg.lhd, sim.tile_hysteresis)
                )
            self.tiles = TileSet(
                tunnel,
                sim,
                lambda walls, box: build_scene(
                    tunnel, pose, cfg.lhd, cfg.radar, cfg.sim, walls, box
                ),
                radar_reach(cfg.lhd, cfg.radar),
                TileDiskCache.for_scene(tunnel, pose, cfg.lhd, cfg.radar, cfg.sim),
            )
            self._tile_key = self.tiles.key((pose.x, pose.y))
            self.model, self.data = self.tiles.tile(self._tile_key)
        else:
            self.model = build_scene(tunnel, pose, cfg.lhd, cfg.radar, cfg.sim)
            self.data = mujoco.MjData(self.model)
        self.drive = Drive(self.model, cfg.lhd)
        self.handles = LhdHandles(self.model, cfg.lhd)
        self.radar = Radar(self.model, cfg.radar)
        self.contacts = self._classifier(self.model)
        self.planes, self.floor_cull = self._floor_contacts(self.model)
        if self.tiles is not None:
            mujoco.mj_kinematics(self.model, self.data)
            self.tiles.check_reach(
                machine_reach(self.model, self.data, self.model.body(C.REAR_FRAME).id)
            )
        self.follower = WallFollower(cfg.follower)
        self.task: Task = TASKS[cfg.action_set](self)
        #: The index of the wall-follower's action, when there is one.
        self.follow_action: int | None = len(self.task.actions) if follower_action else None
        self.action_space = self.task.action_space(extra=int(follower_action))
        self.observation_space = self.task.observation_space()
        self._root_qpos0 = self.model.qpos0[
            self.handles.root_qpos : self.handles.root_qpos + 7
        ].copy()
        self._chunk = max(1, round(cfg.crash_check_dt / self.model.opt.timestep))
        self._renderer: mujoco.Renderer | None = None
        self._viewer: Any = None
        #: The ``human`` viewer's key callback (GLFW key codes), set before the first render.
        self.viewer_key_callback: Callable[[int], None] | None = None
        self.reading: RadarReading | None = None
        self.start_xy = np.zeros(2)
        self.steps = 0
        self._mid_paid = False

    def use_scenario(self, scenario: Scenario) -> None:
        """Drive another route of the same tunnel from the next reset on (its start, goal,
        route and step limit; the compiled scene stays). ValueError when ``scenario`` is in
        another tunnel or changes the observations (a mid point where there was none)."""
        if scenario.cfg.tunnel != self.scenario.cfg.tunnel:
            raise ValueError(
                f"scenario {scenario.cfg.description!r}: its tunnel {scenario.cfg.tunnel} is not "
                f"this environment's ({self.scenario.cfg.tunnel})"
            )
        names = self.task.observation_names()
        before = self.scenario
        self.scenario = self._route_told(scenario)
        if self.task.observation_names() != names:
            self.scenario = before
            raise ValueError(
                f"scenario {scenario.cfg.description!r}: its observations "
                f"{self.task.observation_names()} are not this environment's {names}"
            )
        self.cfg = dataclasses.replace(self.cfg, scenario=scenario.cfg)
        pose, lhd = scenario.start_pose(self.cfg.lhd), self.cfg.lhd
        self._root_qpos0 = np.concatenate(
            [[pose.x, pose.y, pose.z + lhd.wheel_radius], _yaw_pitch_quat(scenario.start_yaw, 0.0)]
        )

    def _route_told(self, scenario: Scenario) -> Scenario:
        """The scenario with the route the machine is told: centred at its height where
        ``route_centre.enabled`` (``lhd_mujoco.envs.centring``), once per scenario."""
        if not self.cfg.route_centre.enabled:
            return scenario
        told = self._told.get(id(scenario))
        if told is None or told[0] is not scenario:
            told = (scenario, centre_route(scenario, self.cfg.route_centre))
            self._told[id(scenario)] = told
        return told[1]

    # --- spaces ---------------------------------------------------------------------------
    @property
    def actions(self) -> tuple:
        """The task's discrete actions (``lhd_mujoco.machine.drive.Action``, None = hold)."""
        return self.task.actions

    def action_names(self) -> list[str]:
        """Names of the actions in index order (``follow`` for the wall-follower's)."""
        return self.task.action_names() + (["follow"] if self.follow_action is not None else [])

    def observation_names(self) -> list[str]:
        """Names of the observation vector's entries (units in :mod:`lhd_mujoco.envs.tasks`)."""
        return self.task.observation_names()

    def observation_scale(self) -> np.ndarray:
        return self.task.observation_scale()

    # --- measurements ---------------------------------------------------------------------
    def front_axle(self) -> np.ndarray:
        return self.handles.front_axle_xy(self.data)

    @property
    def step_limit(self) -> int:
        """Steps an episode may take: the scenario's ``max_steps`` times
        ``step_limit_scale``, rounded up."""
        return math.ceil(self.cfg.scenario.max_steps * self.cfg.step_limit_scale)

    def distance_to(self, point: np.ndarray | None) -> float | None:
        if point is None:
            return None
        return float(np.linalg.norm(self.front_axle() - point[:2]))

    def next_junction(self) -> tuple[float, float] | None:
        """``(s, turn)`` of the route's next junction: its distance along the route [m] and the
        route's turn there [deg, positive left]; the next one is the first the front axle is
        not yet ``TURN_PASSED`` m beyond along the route (None: no route or no junction left)."""
        turns = self.scenario.junction_turns() if self.scenario.route is not None else []
        if not turns:
            return None
        s = self.scenario.route.project(self.front_axle())
        for s_j, turn in turns:
            if s < s_j + TURN_PASSED:
                return s_j, turn
        return None

    def next_turn(self) -> float | None:
        """The route's turn [deg, positive left] at its next junction (:meth:`next_junction`;
        None: none left)."""
        j = self.next_junction()
        return None if j is None else j[1]

    def follower_in_control(self) -> bool:
        """Whether the wall-follower keeps control now (the TCB hand-over, ``env.follower``)."""
        follower = self.cfg.follower
        if follower.handover != "route":
            return self.follower.in_control(self.reading)
        junction = self.next_junction()
        turn = None if junction is None else junction[1]
        if math.isfinite(follower.route_within):  # off (inf): no projection on every step
            far = (
                junction is None
                or junction[0] - self.scenario.route.project(self.front_axle())
                > follower.route_within
            )
            if far and abs(self.handles.articulation(self.data)) <= HANDBACK_ARTICULATION:
                return True
        return self.follower.in_control(self.reading, turn)

    def _observation(self) -> np.ndarray:
        space = self.observation_space
        return np.clip(np.array(self.task.observation(), np.float32), space.low, space.high)

    def start_clearance(self) -> StartClearance:
        """How far the machine at the scenario's start stands from the tunnel [m]."""
        return self.contacts.clearance(self.model, self.data)

    # --- gymnasium API --------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        cfg = self.cfg
        noisy = cfg.start_noise > 0 or cfg.start_yaw_noise > 0
        for _ in range(START_DRAWS if noisy else 1):
            qpos = self._start_qpos(noisy)
            clear = self.place(qpos)
            if not clear.touching:
                break
        if clear.touching:
            where = f" (and in {START_DRAWS - 1} other draws of the start noise)" if noisy else ""
            raise ValueError(
                f"scenario in {self.cfg.scenario.tunnel}: the machine at its start (hinge at "
                f"x={qpos[0]:.2f}, y={qpos[1]:.2f} m){where} touches the tunnel "
                f"({clear.describe()}); move the scenario's start (its start.along distance, or "
                "start.xy) to where the drift is wide enough; `lhd scenario check FILE "
                "--machine NAME` lists where along the route the machine stands clear"
            )
        m, d = self.model, self.data
        self._update_floor(m, d, SETTLE_TIME)
        mujoco.mj_step(m, d, nstep=round(SETTLE_TIME / m.opt.timestep))
        self._follow_tiles()
        self.start_xy = self.front_axle()
        self.reading = self.radar.cast(m, d, self.np_random)
        self.steps = 0
        self._mid_paid = False
        if self.render_mode == "human":
            self.render()
        info = self._info(terms=None, crashed=False, unstable=False)
        return self._observation(), info

    def step(
        self, action: int | np.ndarray
    ) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Hold ``action`` for one decision (``control_dt``)."""
        space = self.action_space
        if isinstance(space, gym.spaces.Discrete) and isinstance(action, int | np.integer):
            valid = int(space.start) <= int(action) < int(space.start + space.n)  # fast path
        else:
            valid = space.contains(action)
        if not valid:
            raise ValueError(f"action {action!r} is not in {self.action_space}")
        following = self.follow_action is not None and int(action) == self.follow_action
        if following:
            cmd = self.follower.command(self.reading, self.handles.articulation_command(self.data))
        else:
            cmd = self.task.command(action)
        m, d, h, cfg = self.model, self.data, self.handles, self.cfg
        start_before = self.distance_to(self.start_xy)
        goal_before = self.distance_to(self.scenario.goal)
        crashed = unstable = False
        warnings_before = _warning_count(d)
        stop = False
        for seg in self.drive.plan(d, cmd, cfg.control_dt):
            d.ctrl[:] = seg.ctrl
            left = seg.steps
            while left > 0 and not stop:
                n = min(left, self._chunk)
                self._update_floor(m, d, n * m.opt.timestep)
                mujoco.mj_step(m, d, nstep=n)
                left -= n
                if self._viewer is not None:
                    self._sync_viewer(n * m.opt.timestep)
                unstable = _warning_count(d) > warnings_before or not h.state_is_finite(d)
                crashed = crashed or self.contacts.crashed(d)
                stop = unstable or (crashed and cfg.terminate_on_crash)
                if self.tiles is not None and not stop:
                    self._follow_tiles()
                    m, d = self.model, self.data
            if stop:
                break
        self.steps += 1
        m, d = self.model, self.data
        self.reading = self.radar.cast(m, d, self.np_random)
        articulation = h.articulation(d)
        facts = StepFacts(
            start_before=start_before,
            start_after=self.distance_to(self.start_xy),
            goal_before=goal_before,
            goal_after=self.distance_to(self.scenario.goal),
            mid_after=self.distance_to(self.scenario.mid),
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
        truncated = (not terminated) and self.steps >= self.step_limit
        speed, gamma, _ = self.drive.clip(cmd, d)
        info = self._info(terms, crashed, unstable)
        info.update(
            driver=FOLLOWER if following else AGENT,
            action=None if following else _action_value(action),
            command=(speed, gamma),
            rear_axle=d.site_xpos[h.rear_axle, :2].copy(),
            heading_front=h.front_heading(d),
            heading_rear=h.rear_heading(d),
        )
        return self._observation(), reward, terminated, truncated, info

    def _start_qpos(self, noisy: bool) -> np.ndarray:
        """The root joint's pose at the scenario's start (pitched with the floor), with the
        start noise drawn from the environment's generator when ``noisy``."""
        cfg = self.cfg
        qpos = self._root_qpos0.copy()
        pitch = self.scenario.start_pitch(cfg.lhd)
        if pitch:  # stand on the sloping floor: the yaw, then the pitch about the body's y axis
            qpos[3:7] = _yaw_pitch_quat(self.scenario.start_yaw, pitch)
        if noisy:
            yaw0 = self.scenario.start_yaw
            dx, dy = self.np_random.uniform(-cfg.start_noise, cfg.start_noise, size=2)
            dyaw = math.radians(self.np_random.uniform(-cfg.start_yaw_noise, cfg.start_yaw_noise))
            qpos[0] += dx * math.cos(yaw0) - dy * math.sin(yaw0)
            qpos[1] += dx * math.sin(yaw0) + dy * math.cos(yaw0)
            qpos[3:7] = _yaw_pitch_quat(yaw0 + dyaw, pitch)
        return qpos

    def place(self, qpos: np.ndarray):
        """Put the machine at rest at root pose ``qpos`` (x, y, z, quaternion; in its tile,
        actuators reset, ``mj_forward``) and return its start clearance (``start_clearance``):
        what ``reset`` does at the start, and ``lhd scenario`` at any placement."""
        if self.tiles is not None:
            self._enter_tile(self.tiles.key(qpos[:2]))
        m, d = self.model, self.data
        adr = self.handles.root_qpos
        mujoco.mj_resetData(m, d)
        d.qpos[adr : adr + 7] = qpos
        reset_actuator_state(m, d)
        mujoco.mj_kinematics(m, d)
        self._update_floor(m, d, 0.0)
        mujoco.mj_forward(m, d)
        return self.start_clearance()

    # --- tiles ----------------------------------------------------------------------------
    def _classifier(self, model: mujoco.MjModel) -> ContactClassifier:
        key = self._tile_key  # a tile's geoms are the same whenever it is compiled
        if key not in self._classifiers:
            self._classifiers[key] = ContactClassifier(model)
        return self._classifiers[key]

    def _floor_contacts(self, model: mujoco.MjModel) -> tuple[TyrePlanes, FloorCull]:
        """Tile ``model``'s tyre planes and floor cull (one table of each for every tile;
        inactive where the scene has no height field or the setting is off)."""
        key, cfg = self._tile_key, self.cfg
        if key not in self._floors_of:
            # half as fast again as the top speed, between two updates (one chunk)
            travel = 1.5 * cfg.lhd.max_speed * cfg.crash_check_dt
            shared = next(iter(self._floors_of.values()), None)
            planes = TyrePlanes(
                model, cfg.sim.tyre_plane_tolerance, travel, shared and shared[0].table
            )
            cull = FloorCull(
                model if cfg.sim.floor_cull else None, travel, shared and shared[1].table
            )
            self._floors_of[key] = (planes, cull)
        return self._floors_of[key]

    def _update_floor(self, m: mujoco.MjModel, d: mujoco.MjData, horizon: float) -> None:
        """Set the tyres' planes and the other geoms' floor bits for ``horizon`` [s]."""
        self.planes.update(m, d, horizon)
        self.floor_cull.update(m, d, horizon)

    def _enter_tile(self, key: tuple[int, int]) -> None:
        """Make tile ``key``'s model and data the current ones (the state is not moved)."""
        assert self.tiles is not None
        model, data = self.tiles.tile(key)
        self._tile_key, self.model, self.data = key, model, data
        self.contacts = self._classifier(model)
        self.planes, self.floor_cull = self._floor_contacts(model)
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def _follow_tiles(self) -> None:
        """Move the machine into another tile when its joint has left the current one's."""
        if self.tiles is None:
            return
        adr = self.handles.root_qpos
        xy = self.data.qpos[adr : adr + 2]
        if self.tiles.inside(self._tile_key, xy):
            return
        m, d = self.model, self.data
        self._enter_tile(self.tiles.key(xy))
        move_state(m, d, self.model, self.data)
        self.tiles.switches += 1

    def _info(
        self, terms: dict[str, float] | None, crashed: bool, unstable: bool
    ) -> dict[str, Any]:
        d, h, r = self.data, self.handles, self.reading
        articulation = h.articulation(d)
        at_goal = goal_reached(self.cfg.reward, self.distance_to(self.scenario.goal), articulation)
        info: dict[str, Any] = {
            "crashed": crashed,
            "unstable": unstable,
            "goal_reached": at_goal,
            "is_success": at_goal,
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
        if self.render_mode == "human":
            if self._viewer is None:
                import mujoco.viewer  # the GUI viewer only when a person watches

                self._viewer = mujoco.viewer.launch_passive(
                    self.model, self.data, key_callback=self.viewer_key_callback
                )
                chase_camera(self._viewer.cam, self.model)
            self._viewer.sync()
            return None
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, height=480, width=640)
        self._renderer.update_scene(self.data, camera=C.CHASE_CAMERA)
        return self._renderer.render()

    def viewer_running(self) -> bool:
        """Whether the ``human`` viewer window is still open."""
        return self._viewer is not None and self._viewer.is_running()

    def _sync_viewer(self, sim_seconds: float) -> None:
        self._viewer.sync()
        if self.realtime > 0:
            time.sleep(sim_seconds / self.realtime)

    def close(self) -> None:
        """Release the renderer, the viewer and the cached tiles (``model`` and ``data`` stay
        the current tile's)."""
        if self.tiles is not None:
            self.tiles.release()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None


def chase_camera(cam: mujoco.MjvCamera, model: mujoco.MjModel) -> None:
    """Point a viewer's camera at the machine's ``chase`` camera (behind it, in the tunnel)."""
    cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
    cam.fixedcamid = model.camera(C.CHASE_CAMERA).id


def _yaw_pitch_quat(yaw: float, pitch: float) -> list[float]:
    """The quaternion (w, x, y, z) of a yaw about z followed by a pitch about the body's y."""
    cy, sy, cp, sp = math.cos(yaw / 2), math.sin(yaw / 2), math.cos(pitch / 2), math.sin(pitch / 2)
    return [cy * cp, -sy * sp, cy * sp, sy * cp]


def _action_value(action: int | np.ndarray) -> int | list[float]:
    if isinstance(action, np.ndarray) and action.ndim > 0:
        return [float(v) for v in action]
    return int(action)


def _warning_count(d: mujoco.MjData) -> int:
    return int(d.warning.number.sum())
