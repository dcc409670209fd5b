"""Typed configuration: one frozen dataclass per concern, loaded from TOML overrides.

TOML files in ``configs/`` hold only the values that differ from these defaults. Every run saves
its fully resolved configuration (``to_dict``) beside its results, so it can be reproduced.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import types
import typing
from pathlib import Path
from typing import Any, TypeVar

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

T = TypeVar("T")

KMH = 1.0 / 3.6  # m/s per km/h


@dataclasses.dataclass(frozen=True)
class LhdCfg:
    """The machine: geometry, masses and the paper's Table 1 limits.

    Defaults are a 14-t payload class loader (``assets/lhd/README.md`` lists the sources). The
    named machine classes are :data:`lhd_mujoco.machine.presets.PRESETS`; a TOML config or
    ``--machine`` names one (``env.lhd = "lhd_18t"``).
    """

    preset: str = "lhd_14t"
    """The machine class, a key of :data:`lhd_mujoco.machine.presets.PRESETS`: its MJCF
    (``assets/lhd/lhd.xml`` for ``lhd_14t``, ``assets/lhd/presets/<preset>.xml`` for the others)
    is the machine loaded; the fields below are rewritten on it."""
    length_scale: float = 1.0
    """Frame geometry (bodies, geoms, sites, cameras, the bucket linkage) along x relative to
    the 14-t machine of ``lhd.xml`` [-]."""
    width_scale: float = 1.0
    """Frame geometry along y (bucket and fender width) relative to ``lhd.xml`` [-]."""
    height_scale: float = 1.0
    """Frame geometry along z (above the axles: cab, hood, boom pivot) relative to ``lhd.xml``
    [-]."""
    ground_clearance: float = 0.0
    """Generated presets: the frames' boxes end at least this high above the floor [m] (their
    lower faces are raised; 0 keeps ``lhd.xml``'s proportions, which put a small machine's
    belly on smaller wheels close to the floor)."""
    operating_mass: float = 37500.0
    """Empty operating mass of the machine [kg]: every body's mass is scaled to sum to it."""
    tyre_width: float = 0.67
    """Tyre section width [m] (26.5R25: 0.67 m)."""
    front_axle_to_joint: float = 1.8
    """L_f: articulation joint to front axle [m]."""
    rear_axle_to_joint: float = 2.0
    """L_r: articulation joint to rear axle [m]."""
    wheel_radius: float = 0.875
    """Loaded tyre radius [m] (26.5R25 tyres)."""
    track: float = 1.95
    """Wheel centre to wheel centre across an axle [m]."""
    payload: float = 0.0
    """Mass carried in the bucket [kg] (0 = empty)."""
    max_speed: float = 6.0 * KMH
    """Top speed forward and in reverse [m/s] (Table 1: 6 km/h)."""
    acceleration: float = 1.0
    """Largest speed increase [m/s^2] (Table 1)."""
    deceleration: float = 1.5
    """Largest speed decrease when braking [m/s^2] (Table 1)."""
    articulation_rate: float = 20.0
    """Largest articulation rate [deg/s] (Table 1)."""
    articulation_max: float = 38.0
    """Articulation limit either side [deg] (Table 1)."""
    cylinder_rate: float = 0.1
    """Largest lift and tilt cylinder extension rate [m/s]."""

    @property
    def wheelbase(self) -> float:
        """L_f + L_r [m]."""
        return self.front_axle_to_joint + self.rear_axle_to_joint

    def turning_radius(self, articulation_rad: float) -> float:
        """Closed-form steady front-axle path radius R_f = (L_f cos g + L_r) / sin g [m]."""
        g = articulation_rad
        return (self.front_axle_to_joint * math.cos(g) + self.rear_axle_to_joint) / math.sin(g)


@dataclasses.dataclass(frozen=True)
class RadarCfg:
    """The paper's box traces (its Fig. 8) as horizontal fans of rangefinder rays.

    The front box lies ahead of the bucket; the side boxes reach out from the front frame's
    centre line, so D_l and D_r are distances from the machine's centre line to the wall.
    """

    front_range: float = 8.0
    """Depth of the front detection box ahead of the front radar [m]: at 6 km/h and 1 s decisions
    the loader needs about 12 m from the hand-over to turn into a side drift."""
    front_half_width: float = 1.5
    """Half width of the front detection box [m] (the machine is 1.3 m half wide)."""
    front_rays: int = 9
    front_half_angle: float = 55.0
    """Angle of the outermost front ray from straight ahead [deg]."""
    side_range: float = 4.0
    """Depth of each side detection box from the centre line [m]."""
    side_rays: int = 9
    side_half_angle: float = 20.0
    """Angle of the outermost side ray from the lateral direction [deg]."""
    lookahead_range: float = 0.0
    """Reach of one forward-looking ray on each side, from the side radar's origin [m]; 0 = no
    such rays (the paper's radar). The ``lookahead`` hand-over (``WallFollowerCfg.handover``)
    gives the agent control when either ray sees no wall within this reach: an opening ahead."""
    lookahead_angle: float = 30.0
    """Angle of the forward-looking side rays from straight ahead [deg]."""
    front_layers: tuple[float, ...] = ()
    """Heights [m] above the front radar (along the front frame's up axis) of more front fans,
    cast with it: each front ray reads the nearest hit of its layers, as the paper's box
    traces are volumes, not planes. () = one fan (the paper rows). A real scan holds things
    at bucket height that one fan passes under (cast only by ``Radar.cast``; not with
    ``SimCfg.radar_sensors``)."""
    noise: float = 0.0
    """Standard deviation [m] of Gaussian noise on every ray's measured distance, drawn afresh at
    each reading from the environment's seeded generator (a real rangefinder's range noise; a
    randomisation for policies meant to carry over to other tunnels). Only hits are perturbed,
    never below 0. 0 = exact distances (the paper)."""


@dataclasses.dataclass(frozen=True)
class SimCfg:
    """Physics settings shared by every scene."""

    timestep: float = 0.005
    """Physics step [s]."""
    radar_sensors: bool = False
    """Compile the radar as MuJoCo rangefinder sensors evaluated every physics step (True) or
    cast the same rays only at the control rate (False, faster, identical readings)."""
    tiles: bool | None = None
    """Simulate only the tunnel's wall hulls near the machine (``lhd_mujoco.envs.tiles``): the
    cost per step does not grow with the tunnel. None = on for imported tunnels (folders with a
    tunnel.xml), off for procedural ones and the flat floor."""
    tile_size: float = 4.0
    """Side of a tile's grid cell [m]."""
    tile_margin: float = 0.0
    """A tile holds the wall hulls whose plan bounding boxes come within ``tile_margin -
    tile_hysteresis`` of where the joint can be in it (its cell grown by the hysteresis) [m];
    must exceed ``tile_hysteresis`` plus the machine's reach from its joint plus 0.5 m. 0 (the
    default): just that, from the machine, rounded up to 0.1 m (lhd_18t reaches 7.13 m: 8.2;
    the 14-t 6.75 m: 7.8; the 3-t 4.02 m: 5.1, tiles with ~40 % fewer hulls than at 8.2)."""
    tile_hysteresis: float = 0.5
    """The machine moves to another tile when its joint is this far outside its cell [m]."""
    tile_cache: int = 48
    """Compiled tiles kept (least recently used dropped). A route that crosses more tiles
    than this compiles every one of them again each episode (least recently used is the
    worst order for a route driven again and again): the two-intersection network's episodes
    visit 31-40 tiles. A mine-map tile holds about 16 MiB."""
    floor_piece: float = 1.5
    """Longest box colliding whole with a floor height field (imported tunnels) [m]: a box of
    the machine that reaches below the wheel axles and is longer than this along the machine
    (the 5.3 m rear chassis, the rear hood, the front chassis, the bucket floor) collides with
    the walls whole and with the floor through boxes that fill it, each at most this long.
    MuJoCo tests every height-field prism under a geom whose top is above the geom's lowest
    point: on a ramp that is most of those under a long box, however high it stands (mine
    map tile: RTF 56 -> 75; real drift 106 -> 101). 0: every geom collides with the floor
    whole (earlier versions); planes and boxes as floors always do."""
    tight_bvh: bool = True
    """Shrink the world body's bounding boxes of the mesh geoms (the wall hulls) to their
    vertices after compiling (``machine.scene.tighten_static_bvh``): the same contacts, fewer
    midphase node tests (real drift tile 40.0 -> 38.6 us a step, mine map 50.3 -> 44.5)."""
    sah_bvh: bool = True
    """Rebuild the world body's bounding-volume tree with the surface area heuristic after
    compiling (``machine.scene.rebuild_static_bvh``): the same leaves and geom pairs, fewer
    midphase node tests than MuJoCo's median splits."""
    tyre_planes: bool = True
    """Where the floor is a height field (imported tunnels): a tyre collides with a plane of
    its own, fitted to the floor under it before every crash-check chunk, wherever the floor
    there is flat to ``tyre_plane_tolerance``, and with the height field elsewhere
    (``lhd_mujoco.machine.tyre_planes``; only the environment moves the planes, everything
    else that steps a scene keeps the height field). False: always the height field."""
    tyre_plane_tolerance: float = 0.02
    """Largest distance of a height-field vertex under a tyre's reach from its fitted plane
    for the tyre to use the plane [m]."""
    floor_cull: bool = True
    """Where the floor is a height field: before every crash-check chunk, the machine's geoms
    other than its tyres lose their floor bit wherever they cannot reach the floor in the
    chunk (``lhd_mujoco.machine.floor_cull``): the same contacts and trajectory to the bit,
    without MuJoCo's prism-by-prism tests of geoms far above the floor. False: every geom
    is tested against the floor every step."""
    static_once: bool = True
    """Place the static geoms (the tunnel's, on the world body) once, when the data is reset,
    instead of in every step's ``mj_kinematics`` (MuJoCo's sleep flag, ``mjENBL_SLEEP``, with
    the machine's tree never allowed to sleep): the same trajectory to the bit, and a step's
    kinematics no longer grows with the hulls (real drift tile 15 -> 1.7 us, full model 78 ->
    2 us). False: every geom placed every step (MuJoCo's default)."""


def to_dict(cfg: Any) -> dict[str, Any]:
    """A plain, TOML/JSON-serialisable dict of a (nested) config dataclass."""
    return dataclasses.asdict(cfg)


def _coerce(tp: Any, value: Any, where: str) -> Any:
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ValueError(f"{where}: expected a table, got {value!r}")
        return from_dict(tp, value, where)
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _coerce(args[0], value, where)
    if origin in (tuple, list):
        (inner, *_) = typing.get_args(tp) or (Any,)
        seq = [_coerce(inner, v, where) for v in value]
        return tuple(seq) if origin is tuple else seq
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{where}: expected a number, got {value!r}")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{where}: expected true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ValueError(f"{where}: expected a string, got {value!r}")
        return value
    return value


def from_dict(cls: type[T], data: dict[str, Any], where: str = "config") -> T:
    """Build ``cls`` from a dict of overrides, rejecting unknown keys and wrong types."""
    hints = typing.get_type_hints(cls)
    fields = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - fields)
    if unknown:
        raise ValueError(f"{where}: unknown key(s) {', '.join(unknown)} (known: {sorted(fields)})")
    kwargs = {k: _coerce(hints[k], v, f"{where}.{k}") for k, v in data.items()}
    return cls(**kwargs)


def load_toml(path: str | Path) -> dict[str, Any]:
    """Read a TOML file, naming the file in any error."""
    path = Path(path)
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file") from None
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{path}: not valid TOML ({e})") from None


def merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    """``over`` merged into a copy of ``base``, tables recursively (the one merge of configs).
    A table merged into a name (a preset: ``dqn = "stable"``, ``env.lhd = "lhd_3t"``) goes on
    top of it, ``{"preset": name, ...}``, so ``dqn=stable dqn.gamma=0.99`` keeps the preset."""
    out = dict(base)
    for key, value in over.items():
        if isinstance(value, dict) and isinstance(out.get(key), str) and "preset" not in value:
            out[key] = {"preset": out[key], **value}
        elif isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def parse_override(text: str) -> dict[str, Any]:
    """``"dqn.hidden=20"`` -> ``{"dqn": {"hidden": 20}}``: a dotted key and a TOML literal
    (a bare word is a string). The one command-line override syntax of every ``lhd`` command."""
    key, sep, raw = text.partition("=")
    key = key.strip()
    if not sep or not key or any(not part for part in key.split(".")):
        raise ValueError(f"override {text!r}: expected key=value, e.g. dqn.hidden=20")
    try:
        value: Any = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    for part in reversed(key.split(".")):
        value = {part: value}
    return value


def apply_overrides(tree: dict[str, Any], overrides: list[str] | None) -> dict[str, Any]:
    """``tree`` with each ``key=value`` of ``overrides`` merged in, in order."""
    for text in overrides or []:
        tree = merge(tree, parse_override(text))
    return tree


@dataclasses.dataclass(frozen=True)
class PointRef:
    """A named point of a scenario: exactly one of ``xy``, ``node``, ``near`` or ``along``.

    ``xy`` are world coordinates [m]; ``node`` a route-graph node id; ``near`` snaps to the route
    node nearest to a point [m]; ``along = [a, b]`` with ``s`` is the point ``s`` metres along the
    route from node a to node b (negative ``s`` counts back from b). ``yaw`` [deg] fixes a
    heading; by default a start faces along its route.
    """

    xy: tuple[float, float] | None = None
    node: int | None = None
    near: tuple[float, float] | None = None
    along: tuple[int, int] | None = None
    s: float = 0.0
    yaw: float | None = None

    def __post_init__(self) -> None:
        given = [f for f in ("xy", "node", "near", "along") if getattr(self, f) is not None]
        if len(given) != 1:
            raise ValueError(f"a point needs exactly one of xy, node, near, along; got {given}")


@dataclasses.dataclass(frozen=True)
class ScenarioCfg:
    """A training scene: tunnel, start, goal, optional mid point and step limit."""

    tunnel: str = "synthetic:intersection"
    """``synthetic:<name>`` (built from the bundled synthetic scan), ``procedural:<name>``,
    ``scan:<file>`` (a real scan, relative to ``paths.SHARED_DATA_DIR`` or absolute, imported on
    first use into ``meshes/<id>``), or a path to an imported tunnel folder (``meshes/<id>``)."""
    start: PointRef = PointRef(xy=(0.0, 0.0))
    goal: PointRef = PointRef(xy=(20.0, 0.0))
    mid: PointRef | None = None
    via: tuple[PointRef, ...] = ()
    """Points the route passes, in order, between the start and the goal (after ``mid``, when
    both are given): a route through several junctions. Route-graph tunnels only."""
    max_steps: int = 60
    """Decisions before the episode is truncated."""
    description: str = ""


@dataclasses.dataclass(frozen=True)
class RewardCfg:
    """The paper's rewards (Eq. 7-10) as named terms. Defaults are Eq. 9; ``configs/rewards``
    holds each equation's constants as a named config."""

    equation: str = "eq9"
    """eq7 (DQN straight), eq8 (DQN turning), eq9 (TCB-DQN), eq10 (TCB-DQN with a mid point)."""
    step: float = -1.0
    """Reward every decision (R = -1; Eq. 8: -20)."""
    goal: float = 20.0
    """When the goal distance is below ``goal_radius`` (Eq. 7, 9: +20; Eq. 8: +200; Eq. 10: +50)."""
    goal_radius: float = 4.0
    """epsilon [m] (Eq. 7, 8: 3; Eq. 9: 4; Eq. 10: epsilon2 = 4)."""
    crash: float = -10.0
    """On any vehicle-tunnel contact other than tyres on the floor (Eq. 8: -80)."""
    wall_distance: float = 1.7
    """delta [m]: side distance below which a side is too close (Eq. 7, 8)."""
    wall: float = 0.0
    """Eq. 7: -1 when D_l < delta or D_r < delta."""
    clearance: float = 0.0
    """Eq. 8: +15 when D_l > delta and D_r > delta."""
    start_progress: float = 0.0
    """Eq. 8: x (s3' - s3), the change of the distance from the start [1/m]."""
    goal_progress: float = 0.0
    """Eq. 8: x (s4 - s4'), the change of the distance to the goal [1/m]."""
    mid: float = 0.0
    """Eq. 10: +20 when the mid-point distance is below ``mid_radius`` and straight."""
    mid_radius: float = 5.0
    """epsilon1 [m] (Eq. 10)."""
    mid_once: bool = True
    """Pay the mid-point reward once per episode (the paper's 'stage reward point')."""
    straight_required: bool = False
    """Eq. 10: the goal and mid rewards need the articulation counted as 0."""
    straight_tolerance: float = 3.0
    """Articulation counted as 0 within +- this [deg] (Eq. 10: 3)."""


@dataclasses.dataclass(frozen=True)
class WallFollowerCfg:
    """The paper's Algorithm 1 (reactive wall following)."""

    safe_distance: float = 1.8
    """A side is unsafe when its distance from the centre line is below this [m]."""
    straighten_above: float = 5.0
    """With both sides safe, the articulation is brought back to 0 beyond +- this [deg]."""
    steer_step: float = 8.0
    """Articulation change away from an unsafe side per decision [deg]; more than
    ``straighten_above``, or the articulation can rest on the deadband's edge and keep turning."""
    max_steer: float = 10.0
    """Largest articulation the follower steers to [deg] (keeps the bang-bang from winding up)."""
    speed: float = 6.0 * KMH
    """Forward speed command [m/s]."""
    steering: str = "paper"
    """How the follower steers: ``paper`` as Algorithm 1 (away from a side nearer than
    ``safe_distance``, else straight on); ``centre`` towards the middle of what the radars
    see (the side fans' hits and the front fan's, on the side they lie, up to
    ``centre_room`` a side), aligned with the walls the side fans see. A drift wider than
    the machine needs it: there Algorithm 1 drives straight on at whatever heading it has
    until a side is unsafe, and sees a thing ahead only once it is beside the machine."""
    centre_room: float = 2.2
    """``centre`` steering: room [m] from the centre line a side counts up to: more (an
    opening, a wide drift) does not pull the machine over. (Measured on the real main drift
    east of junction 1, 3-t class, 14 starts 0.25 m apart: 2.2 reaches the goal from every
    one; 1.8, Algorithm 1's safe distance, touches the rubble at junction 5 from 2 of 7.)"""
    centre_gain: float = 0.6
    """``centre`` steering: articulation atan(gain * offset / speed) towards the middle [1/s]."""
    centre_align: float = 0.5
    """``centre`` steering: share of the walls' direction (relative to the machine's) it
    steers by (real walls are rough: a full share follows their bumps)."""
    centre_max_steer: float = 25.0
    """``centre`` steering: largest articulation it steers to [deg]."""
    handover: str = "paper"
    """When the follower keeps control (``lhd_mujoco.envs.tcb``): ``paper`` while the radar shows
    the straight-drift pattern (Algorithm 1, line 2); ``lookahead`` only while, besides, both
    forward-looking side rays (``RadarCfg.lookahead_range``) see a wall, so the agent is given
    control before an opening reaches the side radars; ``route`` the paper's, except before a
    junction where the scenario's route turns by more than ``route_min_turn``: there, besides,
    while the forward-looking ray on the side the route turns to sees a wall (a machine that
    knows its route, as from dispatch, anticipates only the turns it cannot make from the
    paper's hand-over point)."""
    route_min_turn: float = 100.0
    """``route`` hand-over: the smallest turn of the route at a junction [deg] (its heading 8 m
    after the junction against 8 m before) for which the look-ahead ray hands over. Measured on
    the network (docs/beyond_the_paper.md): the paper's hand-over leaves its 90-degree first
    junction passable and learnable, not its 120-degree second one."""
    route_within: float = math.inf
    """``route`` hand-over: while the route's next junction (``LhdTunnelEnv.next_junction``:
    the first the front axle is not yet 5 m past) lies farther ahead than this [m] along the
    route, or none is left, the follower keeps control even where the straight-drift pattern
    breaks (a niche, a wide spot, a bend of a real drift), unless the machine is still turned
    (``tunnel_env.HANDBACK_ARTICULATION``, 10 degrees: an agent finishing a turn keeps it): a
    machine that knows its route is given control only where the route decides something.
    inf: the pattern decides everywhere."""


@dataclasses.dataclass(frozen=True)
class RouteCentreCfg:
    """The route as the machine is told it (``lhd_mujoco.envs.centring``): the route graph's
    centre line is the middle of the drift's floor; where the walls lean in or a knob stands
    out of them at the machine's height, the line is moved to the middle of the room left
    at every height of ``heights``. Measured on the mine map (docs/beyond_the_paper.md,
    "Where the narrow spot between junctions 8 and 9 is"): a knob 1.8 m up the wall there
    stands 0.6 m out; the floor's centre line passes it with 1.18 m of room, the centred
    route with 1.51 m."""

    enabled: bool = False
    heights: tuple[float, ...] = (0.3, 0.7, 1.1, 1.5, 1.9, 2.3)
    """Heights above the floor [m] the room to either side is measured at (the least counts)."""
    room: float = 2.2
    """Room [m] a side counts up to: more (an opening, a side drift, a wide spot) does not
    pull the route over (as ``WallFollowerCfg.centre_room``)."""
    smooth: float = 1.0
    """Gaussian smoothing of the move along the route [m, one sigma]."""
    ends: float = 2.0
    """The start and the goal stay where they are; the move grows over this far [m]."""


@dataclasses.dataclass(frozen=True)
class EnvCfg:
    """The gymnasium environment ``lhd_mujoco/LhdTunnel-v0``."""

    scenario: ScenarioCfg = ScenarioCfg()
    routes: tuple[ScenarioCfg, ...] = ()
    """Scenarios to train and evaluate on in turn (``lhd_mujoco.envs.routes``): each episode
    draws one; () = ``scenario`` only. In a TOML: bundled names, scenario files or folders of
    them (``lhd scenario routes`` writes such folders)."""
    route_draw: str = "random"
    """How an episode's route is drawn from ``routes``: ``random`` (from the episode's seed) or
    ``cycle`` (the seed modulo the number of routes: every route once in as many episodes)."""
    reward: RewardCfg = RewardCfg()
    action_set: str = "tcb"
    """dqn (forward, backward, left, right; states v, gamma, s3, s4), tcb (decrease, increase;
    states v, gamma, D_l, D_r, [D_m,] D_f) or rich (dqn actions + hold; every radar ray,
    heading to the next route node)."""
    control_dt: float = 1.0
    """Decision period [s]: each action is held this long (the paper: 1 s)."""
    tcb_speed: float | None = None
    """Forward speed while a TCB decrease/increase is carried out [m/s]; None = top speed."""
    tcb_step: float | None = None
    """Articulation change of one TCB decrease/increase [deg]; None = what the steering does in
    one decision at its full rate (20 deg for 1 s, as the paper's DQN turns)."""
    crash_check_dt: float = 0.1
    """Contacts are checked this often within a decision [s]."""
    terminate_on_crash: bool = True
    start_noise: float = 0.0
    """Uniform lateral / longitudinal noise on the start position at reset, +- [m]."""
    start_yaw_noise: float = 0.0
    """Uniform noise on the start heading at reset, +- [deg]."""
    route_centre: RouteCentreCfg = RouteCentreCfg()
    route_horizon: float = math.inf
    """Route tasks (``tcb_route``, ``tcb_route_track``): the distance states, to the goal and
    to the next junction, saturate at this distance [m], so that a policy for any route does
    not depend on how long its route is (a goal 120 m away is as far as one 40 m away for the
    turn at hand). inf: as measured."""
    step_limit_scale: float = 1.0
    """Every scenario's ``max_steps`` times this (an agent deciding at a slower ``tcb_speed``
    than the routes' step limits were set for needs more steps)."""
    follower: WallFollowerCfg = WallFollowerCfg()
    lhd: LhdCfg = LhdCfg()
    radar: RadarCfg = RadarCfg()
    sim: SimCfg = SimCfg()


@dataclasses.dataclass(frozen=True)
class DQNCfg:
    """DQN hyper-parameters; defaults are the paper's Table 3 (group 3)."""

    hidden: int = 15
    """Neurons in the one hidden layer."""
    batch_size: int = 32
    learning_rate: float = 0.01
    gamma: float = 0.9
    """Reward discount per environment step (TCB transitions discount by gamma ** steps)."""
    memory: int = 100
    """Replay memory capacity [transitions]."""
    target_update: int = 100
    """Learning steps between copies of the online network into the target network."""
    epsilon_start: float = 1.0
    epsilon_end: float = 0.05
    epsilon_decay: int = 1500
    """Agent decisions over which epsilon falls linearly from start to end."""
    learn_start: int = 32
    """Transitions stored before learning starts."""
    learn_every: int = 1
    """Agent decisions between learning steps."""
    loss: str = "mse"
    """mse (the paper's PyTorch DQN) or huber."""
    double: bool = False
    """Double DQN: the online network picks the bootstrap action, the target network values
    it (van Hasselt et al. 2016); False is the paper's DQN."""
    priority: float = 0.0
    """Prioritised replay (Schaul et al. 2016): a transition is drawn with probability in
    proportion to (|its last TD error| + 0.01) ** priority, new ones at the largest priority
    so far; 0 draws uniformly (the paper's DQN). The few transitions where one decision ends
    on a wall or at the goal then keep being learned from (on the dispatch network, 0.6 did
    worse than uniform draws: docs/beyond_the_paper.md, "A steadier learner")."""
    priority_beta: float = 0.5
    """With ``priority`` > 0: importance weights (N P(i)) ** -priority_beta, over their
    largest, on each transition's loss (1 corrects the sampling bias fully)."""
    demo_fraction: float = 0.0
    """DQfD (Hester et al. 2018): with ``ExperimentCfg.demo_episodes``, the scripted episodes
    that reach the goal are kept for the whole run in a memory of their own, this share of
    every batch is drawn from it, and their actions are taught with a large-margin loss as
    well as the TD loss. 0: the scripted transitions go into the replay memory as the
    learner's own (and age out of it)."""
    demo_margin: float = 0.8
    """DQfD's margin [Q units]: the loss on a demonstration is max over actions of Q(s, a)
    plus this margin for every action but the scripted one, less Q(s, scripted action)."""
    demo_weight: float = 1.0
    """Weight of the large-margin loss beside the TD loss (DQfD's lambda_2)."""
    demo_pretrain: int = 0
    """Learning steps on the demonstrations alone before the first training episode (DQfD's
    pre-training phase)."""
    self_imitation: int = 0
    """Self-imitation (after Oh et al. 2018): the learner's own training episodes that reach
    the goal go into the demonstration memory (a ring of this many transitions, the scripted
    demonstrations of ``demo_episodes``, if any, first), drawn and taught with DQfD's margin
    as ``demo_fraction`` says: once the agent has driven the route, the actions that drove it
    keep being taught while exploration and the values around them move. 0: none."""
    explore_hold: float = 0.0
    """Temporally-extended exploration (ez-greedy, Dabney et al. 2021): an exploratory action
    is kept for n decisions, n drawn from a zeta distribution with this exponent (> 1; 2 in
    the paper: P(n) ~ n ** -2, so 61 % of the draws keep it for 1 decision, 17 % for 4 or
    more), so that random exploration can commit to a turn; 0: one decision (plain
    epsilon-greedy, the paper's DQN)."""
    explore_hold_max: int = 10
    """Longest hold of an exploratory action [decisions] with ``explore_hold``."""
    n_step: int = 1
    """Multi-step returns (Sutton 1988; as in Rainbow): a stored transition sums the rewards of
    up to this many consecutive decisions of one episode, each discounted by ``gamma`` to the
    power of the environment steps before it, and bootstraps from the state after the last, so
    a reward reaches the decisions that led to it n times sooner. The episode's last decisions
    sum what is left of it. 1: one-step TD (the paper's DQN)."""
    grad_clip: float = 10.0
    """Largest gradient norm (0 = no clipping)."""
    scale_inputs: bool = True
    """Divide each state by its typical magnitude (speed by top speed, distances by 10 m...)
    inside the network, so raw SI states go in; the scale is part of the saved policy."""


@dataclasses.dataclass(frozen=True)
class ExperimentCfg:
    """A training run: the algorithm, its environment and hyper-parameters."""

    name: str = "tcb_dqn_intersection"
    algorithm: str = "tcb_dqn"
    """dqn (the agent makes every decision) or tcb_dqn (the wall-follower drives the straight
    drift, the agent decides where the radar pattern breaks)."""
    episodes: int = 200
    seed: int = 0
    env: EnvCfg = EnvCfg()
    dqn: DQNCfg = DQNCfg()
    checkpoint_every: int = 50
    """Episodes between checkpoints (0 = only at the end)."""
    workers: int = 0
    """Environment processes (0 = one per core, resolved when the run starts and saved). 1: the
    learner runs every episode itself and learns during it (the paper's online DQN). W > 1: W
    episodes at a time in W worker processes with the weights of the round's start, their
    transitions learned in episode order after the round; deterministic for a seed and W."""
    demo_episodes: int = 0
    """Episodes of the scripted route agent (``lhd_mujoco.learning.demonstrations``) whose
    transitions fill the replay memory before the first training episode (route action sets
    only; seeded from the run's seed, after its training episodes' seeds). 0 = none (the
    paper)."""
    eval_episodes: int = 10
    record: str = "file"
    """Rerun recording of training: file (runs/<name>/training.rrd), none, spawn or connect."""
    record_every: int = 1
    """Record every n-th training episode."""
    rerun_url: str = ""
    """Address for record = connect (e.g. rerun+http://127.0.0.1:9876/proxy)."""
