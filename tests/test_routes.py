"""Many routes, one environment (``EnvCfg.routes``, ``lhd_mujoco.envs.routes``): each episode
drives the route its seed draws, from that route's start; the same seed gives the same route
and trajectory; a tunnel's routes share one compiled scene; bad route sets are refused."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from lhd_mujoco.cli.main import main
from lhd_mujoco.config import PointRef
from lhd_mujoco.envs.make import for_episode, inner, make_env
from lhd_mujoco.envs.rollout import rollout
from lhd_mujoco.envs.routes import RouteMix
from lhd_mujoco.envs.scenario import resolve_scenario, scenario_config
from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv, make_config
from lhd_mujoco.machine.presets import PRESETS

LHD_3T = dataclasses.asdict(PRESETS["lhd_3t"])


@pytest.fixture(scope="module")
def route_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("routes") / "intersection"
    assert main(["scenario", "routes", "synthetic:intersection", "--machine", "lhd_3t", "-o",
                 str(out)]) == 0  # fmt: skip
    return out


def test_each_episode_starts_at_its_routes_start(route_dir) -> None:
    cfg = make_config(routes=[str(route_dir)], lhd=LHD_3T, action_set="tcb")
    env = make_env(cfg, "dqn")
    mix = env.unwrapped
    assert isinstance(mix, RouteMix) and len(mix.routes) == 12
    seen = set()
    for seed in range(12):
        lhd = for_episode(env, seed)
        env.reset(seed=seed)
        assert inner(env) is lhd  # the stack read before the reset is the episode's
        start = resolve_scenario(mix.routes[mix.index]).start
        assert np.linalg.norm(lhd.front_axle() - start[:2]) < 0.3
        assert lhd.scenario.cfg == mix.routes[mix.index]
        seen.add(mix.index)
    assert len(seen) >= 6  # the draw spreads over the routes
    assert len(mix._stacks) == 1  # one tunnel: one compiled scene for all its routes


def test_same_seed_same_route_and_trajectory(route_dir) -> None:
    cfg = make_config(routes=[str(route_dir)], lhd=LHD_3T, action_set="tcb")
    runs = []
    for _ in range(2):
        env = make_env(cfg, "tcb_dqn")
        eps = [rollout(env, lambda obs: (0, None), seed) for seed in (3, 5, 3)]
        runs.append([(e.final_info["route"], [s.front_axle for s in e.steps]) for e in eps])
    (a3, a5, a3b), (b3, b5, _) = runs
    assert a3[0] == b3[0] and a5[0] == b5[0]
    np.testing.assert_allclose(a3[1], b3[1], atol=1e-9)
    np.testing.assert_allclose(a3[1], a3b[1], atol=1e-9)  # a route revisited drives the same


def test_a_route_of_another_tunnel_or_other_observations_is_refused(route_dir) -> None:
    env = LhdTunnelEnv(scenario="intersection", action_set="tcb")
    with pytest.raises(ValueError, match="is not this environment's"):
        env.use_scenario(resolve_scenario(scenario_config("network")))
    base = scenario_config("intersection")
    with_mid = dataclasses.replace(base, mid=PointRef(node=1))
    with pytest.raises(ValueError, match="observations"):
        env.use_scenario(resolve_scenario(with_mid))
    assert env.scenario.cfg == base  # unchanged
    empty = route_dir.parent / "empty"
    empty.mkdir()
    with pytest.raises(ValueError, match="without scenario files"):
        make_config(routes=[str(empty)])


def test_route_task_tells_the_turn_at_the_next_junction(route_dir) -> None:
    """``tcb_route``: at the hand-over the states hold the route's turn at the junction ahead
    (the angle between the drifts in and out, from the route graph's node positions: left
    positive, about 0 straight on), the exit drift's heading relative to the machine (the
    same, as it still heads along its drift) and the distance to the junction along the
    route; once the machine is 5 m past the junction, no turn is left and the heading is the
    route's at the goal."""
    import math

    from lhd_mujoco.tunnel.topology import RouteGraph

    cfg = make_config(
        routes=[str(route_dir)], route_draw="cycle", lhd=LHD_3T, action_set="tcb_route"
    )
    env = make_env(cfg, "tcb_dqn")
    mix = env.unwrapped
    names = inner(env).observation_names()
    i_turn, i_ahead = names.index("next_turn"), names.index("distance_to_junction")
    i_exit = names.index("exit_heading")
    folder = inner(env).scenario.tunnel
    g = RouteGraph.load(Path(folder).parent / "route.json")
    kinds = {"left": 0, "right": 0, "straight": 0}
    for seed in range(12):
        obs, _ = env.reset(seed=seed)
        lhd = inner(env)
        sc = mix.routes[mix.index]
        (junction,) = g.junctions()
        ends = (sc.start.along[0], junction, sc.goal.along[1])
        a, j, b = (np.asarray(g.nodes[n].xyz[:2]) for n in ends)
        h_in, h_out = math.atan2(*(j - a)[::-1]), math.atan2(*(b - j)[::-1])
        expected = math.remainder(h_out - h_in, math.tau)
        assert obs[i_turn] == pytest.approx(expected, abs=math.radians(12))
        # the machine still heads along the drift it came by: all of the turn is to come
        assert obs[i_exit] == pytest.approx(expected, abs=math.radians(15))
        s_j = lhd.scenario.junctions_along_route()[0]
        s_now = lhd.scenario.route.project(lhd.front_axle())
        assert obs[i_ahead] == pytest.approx(max(s_j - s_now, 0.0), abs=1e-4)
        kinds["left" if expected > 0.5 else "right" if expected < -0.5 else "straight"] += 1
        # drive on with hold (straight on) until past the junction: no turn left to tell
        while lhd.scenario.route.project(lhd.front_axle()) < s_j + 6.0:
            obs, _, term, trunc, _ = env.step(2)
            if term or trunc:
                break
        else:
            assert obs[i_turn] == 0.0 and obs[i_ahead] == 0.0
            route = lhd.scenario.route
            heading = lhd.handles.front_heading(lhd.data)
            to_goal = math.remainder(route.heading_at(route.length) - heading, math.tau)
            assert obs[i_exit] == pytest.approx(to_goal, abs=1e-4)
    assert kinds == {"left": 4, "right": 4, "straight": 4}  # cycle: each route once


def test_route_track_task_tells_the_bearing_of_the_route_ahead() -> None:
    """``tcb_route_track``: the ``tcb_route`` states and the bearing of the route point
    ``ROUTE_LOOKAHEAD`` m ahead of the front axle's nearest one, relative to the front frame's
    heading: on the straight drift's route along y = 0, from starts off the centre line and
    turned (start noise) and while driving, atan2(-y, lookahead) - heading in closed form."""
    import math

    from lhd_mujoco.envs.tasks import ROUTE_LOOKAHEAD

    cfg = make_config(
        scenario="procedural_straight",
        action_set="tcb_route_track",
        start_noise=0.5,
        start_yaw_noise=8.0,
    )
    env = make_env(cfg, "tcb_dqn")
    lhd = inner(env)
    names = lhd.observation_names()
    route_only = make_env(dataclasses.replace(cfg, action_set="tcb_route"), "tcb_dqn")
    assert names[:-1] == inner(route_only).observation_names()
    assert names[-1] == "route_bearing"
    bearings = []
    for seed in range(4):
        obs, _ = env.reset(seed=seed)
        for _ in range(3):
            x, y = lhd.front_axle()
            heading = lhd.handles.front_heading(lhd.data)
            expected = math.remainder(math.atan2(-y, ROUTE_LOOKAHEAD) - heading, math.tau)
            assert obs[-1] == pytest.approx(expected, abs=1e-5)
            bearings.append(expected)
            obs, _, term, trunc, _ = env.step(1)
            if term or trunc:
                break
    assert np.ptp(bearings) > math.radians(5)  # the starts differ: a constant would fail


def test_route_tasks_distance_states_saturate_at_the_route_horizon(route_dir) -> None:
    """``env.route_horizon``: the route tasks' distances to the goal and to the next junction
    are the measured ones up to the horizon and the horizon beyond it; the other states are
    the same."""
    cfg = make_config(
        routes=[str(route_dir)], route_draw="cycle", lhd=LHD_3T, action_set="tcb_route_track"
    )
    far = make_env(cfg, "tcb_dqn")
    near = make_env(dataclasses.replace(cfg, route_horizon=10.0), "tcb_dqn")
    names = inner(far).observation_names()
    dist = [names.index("distance_to_goal"), names.index("distance_to_junction")]
    rest = [i for i in range(len(names)) if i not in dist]
    saturated = measured = 0
    for seed in range(4):
        a, _ = far.reset(seed=seed)
        b, _ = near.reset(seed=seed)
        for _ in range(12):
            assert b[rest] == pytest.approx(a[rest], abs=1e-6)
            assert b[dist] == pytest.approx(np.minimum(a[dist], 10.0), abs=1e-6)
            saturated += int((a[dist] > 10.0).sum())
            measured += int((a[dist] < 10.0).sum())
            a, _, term, trunc, _ = far.step(2)
            b, _, term_b, trunc_b, _ = near.step(2)
            assert (term, trunc) == (term_b, trunc_b)
            if term or trunc:
                break
    assert saturated and measured  # both sides of the horizon were seen
