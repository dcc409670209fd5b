"""The bundled scenarios on the synthetic scans (built through the import pipeline, cached in
meshes/): they resolve, the machine starts clear, the wall-follower drives the whole straight
drift, and the TCB hand-over happens at the intersection."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from lhd_mujoco.config import PointRef, WallFollowerCfg
from lhd_mujoco.control.wall_follow import WallFollower
from lhd_mujoco.envs.history import EpisodeHistory
from lhd_mujoco.envs.scenario import resolve_scenario, scenario_config
from lhd_mujoco.envs.tcb import TcbEnv
from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv, make_config
from lhd_mujoco.learning.experiment import load_experiment
from lhd_mujoco.machine.presets import machine as preset

BUNDLED = ("straight", "intersection", "network")
EXP_LA = "tcb_dqn_network_lookahead"
EXP_ROUTE = "tcb_dqn_network_route"


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_scenario_resolves_and_starts_clear(name: str) -> None:
    scenario = resolve_scenario(scenario_config(name))
    assert scenario.route is not None and scenario.route.length > 10.0
    # the route runs from the start to the goal
    assert np.linalg.norm(scenario.route.points[0] - scenario.start[:2]) < 1.0
    assert np.linalg.norm(scenario.route.points[-1] - scenario.goal[:2]) < 1.0
    env = LhdTunnelEnv(scenario=name, resolved=scenario, action_set="tcb")
    _, info = env.reset(seed=0)
    assert not info["crashed"]
    assert info["distance_to_goal"] == pytest.approx(
        float(np.linalg.norm(env.front_axle() - scenario.goal[:2])), abs=1e-6
    )
    # the route's decision points: one intersection, two on the network (the second one's
    # splayed corners show in the route graph as two junction nodes 4 m apart)
    on_route = [
        j
        for j in scenario.junctions
        if scenario.route.project(j) > 0.0
        and np.linalg.norm(scenario.route.points - j, axis=1).min() < 2.5
    ]
    want = {"straight": 0, "intersection": 1, "network": 2}[name]
    if want == 0:  # a straight drift has no decision point at all
        assert on_route == [] and len(scenario.junctions) == 0
    else:
        assert len(on_route) >= want and len(scenario.junctions) >= want


def test_wall_follower_drives_the_synthetic_straight_drift_end_to_end() -> None:
    """Algorithm 1 alone, from the start to 6 m before the capped far end, on the scan."""
    scenario = resolve_scenario(scenario_config("straight"))
    env = EpisodeHistory(
        LhdTunnelEnv(scenario="straight", resolved=scenario, action_set="tcb", follower_action=True)
    )
    env.reset(seed=0)
    far_end = 60.0  # the scan stops at x = 60 m, where the importer capped the drift
    crashes, steps = 0, 0
    while env.unwrapped.front_axle()[0] < far_end - 10.0 and steps < 60:
        _, _, _, _, info = env.step(env.unwrapped.follow_action)
        crashes += info["crashed"]
        steps += 1
    assert crashes == 0
    assert env.unwrapped.front_axle()[0] > far_end - 10.0  # the whole drift, not just the goal
    assert max(abs(math.degrees(s.articulation)) for s in env.steps) <= 10.5


def test_tcb_hands_over_at_the_intersection() -> None:
    env = TcbEnv(scenario="intersection")
    _, info = env.reset(seed=0)
    junction = env.lhd.scenario.junctions[0]
    assert info["follower_steps"] >= 10  # the wall-follower drove the approach
    assert np.linalg.norm(env.lhd.front_axle() - junction) < 12.0


def _first_decision(experiment: str, start: PointRef | None = None) -> tuple[TcbEnv, dict]:
    """A network experiment's TCB stack after reset: the follower drove to the first decision."""
    cfg = load_experiment(experiment).env
    if start is not None:
        cfg = dataclasses.replace(cfg, scenario=dataclasses.replace(cfg.scenario, start=start))
    env = TcbEnv(config=cfg)
    _, info = env.reset(seed=0)
    return env, info


def test_lookahead_handover_gives_control_before_the_network_junctions() -> None:
    """The paper's hand-over on the network is where it was (its rows unchanged); the
    ``lookahead`` hand-over (forward-looking side rays) gives the agent its first decision
    earlier before intersection 1, and earlier before intersection 2 (from the decline)."""
    paper, info = _first_decision("tcb_dqn_network")
    assert paper.lhd.reading.lookahead is None  # the paper's radar: no extra rays
    # measured with this round's limited-slip differentials (before them: 17 steps, 23.2 m,
    # y = -36.5: the machine now gets up to speed without a wheel spinning)
    assert info["follower_steps"] == 15
    route = paper.lhd.scenario.route
    s_paper = route.project(paper.lhd.front_axle())
    first_junction = paper.lhd.scenario.junctions_along_route()[0]
    assert s_paper == pytest.approx(23.8, abs=0.3) and s_paper < first_junction
    ahead, info = _first_decision(EXP_LA)
    assert ahead.lhd.reading.opening_ahead and ahead.lhd.reading.straight_pattern
    s_ahead = route.project(ahead.lhd.front_axle())
    assert s_ahead < s_paper - 3.0 and info["follower_steps"] < 15
    # the second intersection, from 12 m down the decline heading south (y falls)
    south = PointRef(xy=(39.9, -12.0), yaw=-90.0)
    (paper, _), (ahead, _) = (_first_decision(e, south) for e in ("tcb_dqn_network", EXP_LA))
    y_paper, y_ahead = paper.lhd.front_axle()[1], ahead.lhd.front_axle()[1]
    assert y_paper == pytest.approx(-35.8, abs=0.5)
    assert y_ahead > y_paper + 4.0  # at least 4 m before the paper's hand-over


def test_route_handover_is_the_papers_at_the_first_junction_and_early_at_the_second() -> None:
    """``tcb_dqn_network_route``: the route turns 90 degrees right at intersection 1 and about
    107 left at intersection 2 (``Scenario.junction_turns``); the agent gets its first decision
    where the paper's hand-over gives it before the first, and about 3 m (front axle) earlier
    before the second, from 12 m down the decline heading south."""
    paper, paper_info = _first_decision("tcb_dqn_network")
    route, info = _first_decision(EXP_ROUTE)
    turns = route.lhd.scenario.junction_turns()
    assert [t for _, t in turns] == [pytest.approx(-90, abs=1), pytest.approx(107, abs=2)]
    assert [s for s, _ in turns] == route.lhd.scenario.junctions_along_route()
    assert route.lhd.next_turn() == pytest.approx(turns[0][1])
    assert info["follower_steps"] == paper_info["follower_steps"] == 15
    np.testing.assert_allclose(route.lhd.front_axle(), paper.lhd.front_axle(), atol=1e-9)
    assert route.lhd.reading.opening_ahead  # the rays see intersection 1 and do not count
    south = PointRef(xy=(39.9, -12.0), yaw=-90.0)
    (paper, _), (route, _) = (_first_decision(e, south) for e in ("tcb_dqn_network", EXP_ROUTE))
    assert route.lhd.next_turn() == pytest.approx(turns[1][1], abs=1.0)
    y_paper, y_route = paper.lhd.front_axle()[1], route.lhd.front_axle()[1]
    assert y_route == pytest.approx(-32.4, abs=0.5)
    assert y_route > y_paper + 2.5
    assert route.lhd.reading.opening_on("radar_left")


def test_route_within_gives_control_only_near_the_routes_next_junction() -> None:
    """``follower.route_within``: where the straight-drift pattern breaks farther than that
    ahead of the route's next junction, the machine nearly straight, the follower keeps
    control; nearer, or with the machine still turned (finishing a turn), or with the setting
    off, the pattern decides as the route hand-over always did."""
    base = load_experiment(EXP_ROUTE).env
    env = LhdTunnelEnv(config=base, follower_action=True)
    env.reset(seed=0)
    s_j, _ = env.next_junction()
    ahead = s_j - env.scenario.route.project(env.front_axle())
    assert ahead > 10.0  # the network's start lies well before intersection 1
    broken = dataclasses.replace(env.reading, front_detected=True)  # a wall ahead
    assert not broken.straight_pattern

    def in_control(route_within: float, articulation_deg: float = 0.0) -> bool:
        cfg = dataclasses.replace(
            base, follower=dataclasses.replace(base.follower, route_within=route_within)
        )
        lhd = LhdTunnelEnv(config=cfg, follower_action=True)
        lhd.reset(seed=0)
        lhd.data.qpos[lhd.handles.articulation_qpos] = math.radians(articulation_deg)
        lhd.reading = broken
        return lhd.follower_in_control()

    assert in_control(ahead - 1.0)  # far: the follower drives on
    assert in_control(ahead - 1.0, articulation_deg=9.0)
    assert not in_control(ahead - 1.0, articulation_deg=12.0)  # still turned: the agent
    assert not in_control(ahead + 1.0)  # near: the agent
    assert not in_control(math.inf)  # the setting off: the pattern decides
    with pytest.raises(ValueError, match=r"follower\.route_within"):
        make_config(
            follower={"handover": "route", "route_within": 0.0}, radar={"lookahead_range": 6.0}
        )


def test_route_configs_differ_from_the_paper_row_only_in_the_handover_and_learner() -> None:
    """``tcb_dqn_network_route``: the paper row's environment and learner but the hand-over
    (and its rays); ``..._stable``: that with the stable preset and the squared loss."""
    paper, route = load_experiment("tcb_dqn_network"), load_experiment(EXP_ROUTE)
    stable = load_experiment(f"{EXP_ROUTE}_stable")
    assert route.dqn == paper.dqn and stable.env == route.env
    assert route.env.follower.handover == "route" and route.env.radar.lookahead_range == 6.0
    same = dataclasses.replace(
        route.env,
        follower=paper.env.follower,
        radar=dataclasses.replace(route.env.radar, lookahead_range=0.0, lookahead_angle=30.0),
    )
    assert same == paper.env
    assert stable.dqn.loss == "mse" and stable.dqn.double and stable.dqn.memory == 20000
    assert stable.dqn.epsilon_decay == paper.dqn.epsilon_decay == 3000


def test_handover_config_is_checked() -> None:
    with pytest.raises(ValueError, match="lookahead_range"):
        make_config(follower={"handover": "lookahead"})
    with pytest.raises(ValueError, match="lookahead_range"):
        make_config(follower={"handover": "route"})
    with pytest.raises(ValueError, match=r"follower\.handover"):
        make_config(follower={"handover": "early"})
    with pytest.raises(ValueError, match=r"follower\.handover"):
        WallFollower(WallFollowerCfg(handover="early"))


# --- scenarios on the real scans (skip when the scans are absent) ----------------------------
def _scan_present(name: str) -> bool:
    from lhd_mujoco.envs.scenario import scan_path

    return scan_path(scenario_config(name).tunnel.partition(":")[2]).is_file()


real_drift = pytest.mark.skipif(
    not _scan_present("jinchuan_drift"), reason="the real drift scan is not present"
)


def _resolves_and_starts_clear(name: str, junctions: int, machine: str | None = None) -> None:
    scenario = resolve_scenario(scenario_config(name))
    assert scenario.route is not None
    assert np.linalg.norm(scenario.route.points[0] - scenario.start[:2]) < 1.0
    assert np.linalg.norm(scenario.route.points[-1] - scenario.goal[:2]) < 1.0
    assert len(scenario.junctions_along_route()) >= junctions
    extra = {} if machine is None else {"lhd": preset(machine)}
    env = LhdTunnelEnv(scenario=name, resolved=scenario, action_set="tcb", **extra)
    _, info = env.reset(seed=0)  # raises when the machine at the start touches the tunnel
    assert not info["crashed"]
    assert not env.start_clearance().touching


@real_drift
def test_real_drift_scenario_resolves_and_starts_clear() -> None:
    _resolves_and_starts_clear("jinchuan_drift", junctions=1, machine="lhd_3t")


@real_drift
def test_wall_follower_drives_the_real_drift_to_the_junction() -> None:
    """The 3-t class from the bundled start: the wall-follower drives the 12 m of the
    southern drift up to junction 4 without contact (where the handheld scanner's operator
    left his trail: removed), at the 6 km/h limit once up to speed (the uneven floor does not
    stop it: the limited-slip differentials)."""
    env = LhdTunnelEnv(scenario="jinchuan_drift", lhd=preset("lhd_3t"), follower_action=True)
    env.reset(seed=0)
    junction = env.scenario.junctions_along_route()[0]
    route, speeds = env.scenario.route, []
    while route.project(env.front_axle()) < junction:
        _, _, terminated, truncated, info = env.step(env.follow_action)
        assert not info["crashed"], env.front_axle()
        assert not (terminated or truncated)
        speeds.append(info["speed"])
    assert len(speeds) <= 10 and max(speeds[3:]) == pytest.approx(6 / 3.6, abs=0.08)


#: The layered front radar the ``centre`` follower drives the whole main drift with.
VOLUME_FRONT = {"front_rays": 33, "front_layers": (0.2, 0.45, 0.9)}


def _follow(
    scenario: object, resolved: object, steering: str, radar: dict, min_travel: float = 0.0
) -> str:
    """Drive the wall-follower (3-t class) until the episode ends or it touches: ``goal``
    (reached, after more than ``min_travel`` m), ``crash`` or ``short``."""
    env = LhdTunnelEnv(
        scenario=scenario,
        resolved=resolved,
        lhd=preset("lhd_3t"),
        follower_action=True,
        follower={"steering": steering},
        radar=radar,
    )
    env.reset(seed=0)
    start, terminated, truncated = env.front_axle()[:2].copy(), False, False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(env.follow_action)
        if info["crashed"]:
            return "crash"
    far = np.linalg.norm(env.front_axle()[:2] - start) > min_travel
    return "goal" if info["is_success"] and far else "short"


@real_drift
def test_centre_steering_drives_the_main_drift_east_of_junction_1() -> None:
    """The 3-t class with the follower's ``centre`` steering drives the main drift from
    8.5-11.5 m past junction 1 (7 starts, 0.5 m apart) through junctions 4 and 5 to 4 m
    short of its east end (about 40 m) without contact, past the fence and rubble at the
    mouth of the north-east side drift (junction 5: out to 2.4 m from the north wall at
    x = 50-51). Algorithm 1, turning only away from a side nearer than its safe distance,
    touches the rubble from some of them. (West of junction 1 the handheld map holds traces
    at bucket height 1.6 m off the north wall, x = 20-28, that this radar's one front fan
    passes under: the whole main drift takes the layered front radar, below.)"""
    from lhd_mujoco.config import PointRef, ScenarioCfg

    outcomes: dict[str, list[str]] = {"centre": [], "paper": []}
    for s0 in np.arange(8.5, 11.51, 0.5):
        cfg = ScenarioCfg(
            tunnel=scenario_config("jinchuan_drift").tunnel,
            start=PointRef(along=(1, 4), s=float(s0)),
            via=(PointRef(node=4), PointRef(node=5)),
            goal=PointRef(along=(5, 7), s=-4.0),
            max_steps=40,
        )
        resolved = resolve_scenario(cfg)
        for steering, seen in outcomes.items():
            seen.append(_follow(cfg, resolved, steering, {}, min_travel=35.0))
    assert outcomes["centre"] == ["goal"] * 7, outcomes
    assert "crash" in outcomes["paper"], outcomes


@real_drift
def test_layered_front_radar_drives_the_whole_main_drift() -> None:
    """``jinchuan_main_drift``: from the first clear start east of the parked machine to 4 m
    short of the east end (68 m, junctions 1, 4 and 5) without contact. The handheld map's
    traces 1.6 m off the north wall at x = 20-28 hang at bucket height, above the front
    radar's one fan: with it the same follower's bucket touches them; with the front fan
    cast at three more heights (the paper's front box trace is a volume) it steers past."""
    cfg = scenario_config("jinchuan_main_drift")
    resolved = resolve_scenario(cfg)
    assert _follow(cfg, resolved, "centre", VOLUME_FRONT) == "goal"
    assert _follow(cfg, resolved, "centre", {}) == "crash"


@pytest.mark.slow
@real_drift
def test_layered_front_radar_drives_the_main_drift_from_14_starts() -> None:
    """The same from 14 starts 0.25 m apart (14-17.25 m from node 0). Measured: 13 reach the
    goal; from 15.25 m the rear hood, swinging out as the front frame turns back from the
    traces at x = 20.9, touches them (the radar is on the front frame). Algorithm 1's
    steering with the same radar touches from every start tried."""
    from lhd_mujoco.config import PointRef

    base = scenario_config("jinchuan_main_drift")
    outcomes = {"centre": [], "paper": []}
    for s0 in np.arange(14.0, 17.26, 0.25):
        cfg = dataclasses.replace(base, start=PointRef(along=(0, 1), s=float(s0)))
        resolved = resolve_scenario(cfg)
        outcomes["centre"].append(_follow(cfg, resolved, "centre", VOLUME_FRONT))
        if s0 % 1.0 == 0.0:
            outcomes["paper"].append(_follow(cfg, resolved, "paper", VOLUME_FRONT))
    assert outcomes["centre"].count("goal") >= 13, outcomes
    assert outcomes["paper"] == ["crash"] * 4, outcomes


def test_scan_tunnel_names_a_missing_scan() -> None:
    from lhd_mujoco.config import PointRef, ScenarioCfg

    cfg = ScenarioCfg(tunnel="scan:no_such_folder/none.pcd", start=PointRef(node=0))
    with pytest.raises(ValueError, match=r"scan:no_such_folder/none.pcd: no such scan file"):
        resolve_scenario(cfg)


def test_via_points_are_passed_in_order() -> None:
    from lhd_mujoco.config import PointRef

    base = scenario_config("network")
    direct = resolve_scenario(base)
    junction = direct.junctions_along_route()
    j2 = direct.route.position(junction[-1])
    via = resolve_scenario(
        dataclasses.replace(base, via=(PointRef(near=(float(j2[0]), float(j2[1]))),))
    )
    # the route through the second junction is the same route
    assert via.route.length == pytest.approx(direct.route.length, rel=0.05)
    assert np.linalg.norm(via.route.points - j2, axis=1).min() < 1.0


mine_map = pytest.mark.skipif(
    not _scan_present("jinchuan_mine"), reason="the mine map scan is not present"
)


@pytest.mark.slow
@mine_map
def test_mine_map_scenario_resolves_and_starts_clear() -> None:
    """Through four junctions and up the ramp (the whole-map import: ~90 s and 3 GB)."""
    _resolves_and_starts_clear("jinchuan_mine", junctions=4)


@pytest.mark.slow
@mine_map
def test_centre_steering_drives_the_mine_maps_haulage_drift() -> None:
    """The 14-t class with ``centre`` steering from the bundled start: 80 m and more of the
    west haulage drift without contact, through junctions 1, 4 and 5 to the foot of the
    ramp (measured: 91 m, to (96, -10), where the bucket touches at the grade change;
    Algorithm 1's steering, which touched within 35 m on earlier imports of the map, now
    drives 90 m as well)."""
    reached = {}
    for steering in ("centre", "paper"):
        env = LhdTunnelEnv(
            scenario="jinchuan_mine", follower_action=True, follower={"steering": steering}
        )
        env.reset(seed=0)
        route, terminated, truncated = env.scenario.route, False, False
        while not (terminated or truncated):
            _, _, terminated, truncated, info = env.step(env.follow_action)
            if info["crashed"]:
                break
        reached[steering] = route.project(env.front_axle())
    assert reached["centre"] > 80.0, reached
