"""The route as the machine is told it (``lhd_mujoco.envs.centring``): in the middle of the room
at the machine's height, against drifts whose walls are known exactly and the real mine map's
knob between junctions 8 and 9 (what its plan view and cross-sections show)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import trimesh

from lhd_mujoco.config import RouteCentreCfg, ScenarioCfg
from lhd_mujoco.envs.centring import centre_route, surface_scene
from lhd_mujoco.envs.scenario import Scenario, resolve_scenario, scan_path, scenario_config
from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv, make_config
from lhd_mujoco.tunnel.mjcf import VISUAL_FILE
from lhd_mujoco.tunnel.pipeline import room_to_sides
from lhd_mujoco.util.polyline import Polyline

LENGTH, HALF, HEIGHT = 30.0, 2.0, 4.0  # the box drift: along x, walls at y = +-2 m [m]
KNOB = (14.0, 16.0, 0.6, 1.6, 2.0)  # x from, x to, standing out [m], from z, to z [m]
SHARP = RouteCentreCfg(enabled=True, smooth=0.0, ends=2.0)


def _drift(folder, knob=KNOB, opening: tuple[float, float] | None = None) -> Scenario:
    """A box drift's surface in ``folder`` (its visual.obj), a knob standing out of its right
    wall, optionally an opening in its left wall (x from, x to), and a scenario along its
    middle on a floor at z = 0."""
    parts = [
        trimesh.creation.box(bounds=[[-1, -HALF - 1, -1], [LENGTH + 1, -HALF, HEIGHT + 1]]),
        trimesh.creation.box(bounds=[[-1, -HALF - 1, HEIGHT], [LENGTH + 1, HALF + 1, HEIGHT + 1]]),
    ]
    left = (
        [(-1.0, LENGTH + 1.0)]
        if opening is None
        else [(-1.0, opening[0]), (opening[1], LENGTH + 1.0)]
    )
    parts += [
        trimesh.creation.box(bounds=[[a, HALF, -1], [b, HALF + 1, HEIGHT + 1]]) for a, b in left
    ]
    if knob is not None:
        x0, x1, out, z0, z1 = knob
        parts.append(trimesh.creation.box(bounds=[[x0, -HALF - 0.1, z0], [x1, -HALF + out, z1]]))
    trimesh.util.concatenate(parts).export(folder / VISUAL_FILE)
    line = np.column_stack([np.linspace(0.0, LENGTH, 61), np.zeros(61)])
    return Scenario(
        ScenarioCfg(tunnel=str(folder)),
        folder / "tunnel.xml",
        np.array([0.0, 0.0, 0.0]),
        0.0,
        np.array([LENGTH, 0.0, 0.0]),
        None,
        Polyline(line),
        np.array([[LENGTH, 0.0]]),
        np.zeros((0, 2)),
        floor=lambda xy: 0.0,
    )


def _y_at(route: Polyline, x: float) -> float:
    pts = route.points
    return float(np.interp(x, pts[:, 0], pts[:, 1]))


def test_a_knob_at_the_machines_height_moves_the_route_to_the_middle_of_the_room(tmp_path):
    sc = _drift(tmp_path)
    told = centre_route(sc, SHARP)
    # beside the knob: 2 m to the left, 2 - 0.6 m to the right -> the middle is 0.3 m left
    assert _y_at(told.route, 15.0) == pytest.approx(0.3, abs=0.01)
    # away from it the walls stand 2 m either side: the floor's middle is the room's
    for x in (5.0, 10.0, 20.0, 25.0):
        assert _y_at(told.route, x) == pytest.approx(0.0, abs=0.01)
    # the start and the goal stay where the scenario puts them
    assert told.route.points[0] == pytest.approx([0.0, 0.0])
    assert told.route.points[-1] == pytest.approx([LENGTH, 0.0])
    assert sc.route.points[:, 1] == pytest.approx(0.0)  # the scenario given is not changed


def test_a_knob_above_the_heights_measured_and_an_opening_do_not_pull_the_route(tmp_path):
    high = (14.0, 16.0, 0.6, 2.6, 3.0)  # above the highest height measured (2.3 m)
    told = centre_route(_drift(tmp_path, knob=high, opening=(8.0, 12.0)), SHARP)
    # the opening's side counts up to `room` (2.2 m): the route moves by (2.2 - 2) / 2
    assert _y_at(told.route, 10.0) == pytest.approx(0.1, abs=0.01)
    assert _y_at(told.route, 15.0) == pytest.approx(0.0, abs=0.01)


def test_the_move_is_smoothed_along_the_route(tmp_path):
    told = centre_route(_drift(tmp_path), dataclasses.replace(SHARP, smooth=1.0))
    y = np.array([_y_at(told.route, x) for x in np.arange(10.0, 20.0, 0.25)])
    assert 0.1 < y.max() < 0.3  # a 2 m knob smoothed over 1 m: less than the full 0.3
    assert np.abs(np.diff(y)).max() < 0.05  # no step in the line the machine steers by


def test_room_to_sides_measures_at_every_height(tmp_path):
    _drift(tmp_path)
    scene = surface_scene(tmp_path)
    xy = np.array([[15.0, 0.0], [5.0, 0.0]])
    lateral = np.array([[0.0, 1.0], [0.0, 1.0]])
    left, right = room_to_sides(scene, xy, np.zeros(2), lateral, (0.5,))
    assert left == pytest.approx([2.0, 2.0], abs=1e-4)
    assert right == pytest.approx([2.0, 2.0], abs=1e-4)  # the knob is above 0.5 m
    _, right = room_to_sides(scene, xy, np.zeros(2), lateral, (0.5, 1.8))
    assert right == pytest.approx([1.4, 2.0], abs=1e-4)


def test_a_tunnel_folder_without_its_surface_is_refused(tmp_path):
    sc = _drift(tmp_path)
    (tmp_path / VISUAL_FILE).unlink()
    with pytest.raises(ValueError, match=r"visual\.obj: no scanned surface"):
        centre_route(sc, SHARP)


def test_procedural_tunnels_keep_their_route():
    sc = resolve_scenario(scenario_config("procedural_t_junction"))
    assert centre_route(sc, SHARP) is sc


def test_the_environment_steers_by_the_centred_route_and_scales_its_step_limit(tmp_path):
    sc = _drift(tmp_path)
    env = LhdTunnelEnv.__new__(LhdTunnelEnv)  # only the route bookkeeping, no scene
    env.cfg = dataclasses.replace(
        make_config(None, route_centre={"enabled": True}, step_limit_scale=1.5),
        scenario=ScenarioCfg(max_steps=41),
    )
    env._told = {}
    told = env._route_told(sc)
    assert told is env._route_told(sc)  # centred once per scenario
    assert _y_at(told.route, 15.0) > 0.1
    assert env.step_limit == math.ceil(41 * 1.5)
    with pytest.raises(ValueError, match="step_limit_scale"):
        LhdTunnelEnv(step_limit_scale=0.0)
    with pytest.raises(ValueError, match="route_horizon"):
        LhdTunnelEnv(route_horizon=-1.0)


MINE_ROUTE = "configs/routes/jinchuan_mine_map/jinchuan_mine_map_7_10.toml"


@pytest.mark.skipif(
    not scan_path(scenario_config(MINE_ROUTE).tunnel.partition(":")[2]).is_file(),
    reason="mine map not present",
)
def test_mine_map_route_keeps_clear_of_the_knob_between_junctions_8_and_9():
    """The scan's south wall between junctions 8 and 9 has a knob 1.8 m up (x 124.0-124.4),
    standing 0.6 m out of it; the floor's centre line passes 1.2 m from it at that height."""
    sc = resolve_scenario(scenario_config(MINE_ROUTE))
    told = centre_route(sc, RouteCentreCfg(enabled=True))
    scene = surface_scene(sc.tunnel.parent)

    def least_room(route: Polyline) -> float:
        s = np.arange(route.project([120.0, -23.5]), route.project([130.0, -26.5]), 0.1)
        xy = np.array([route.position(v) for v in s])
        heading = np.array([route.heading_at(v) for v in s])
        lateral = np.column_stack([-np.sin(heading), np.cos(heading)])
        z = np.array([sc.floor(p) for p in xy])
        left, right = room_to_sides(scene, xy, z, lateral, RouteCentreCfg().heights)
        return float(np.minimum(left, right).min())

    before, after = least_room(sc.route), least_room(told.route)
    assert before < 1.3  # the knob, on the floor's centre line
    assert after > before + 0.15  # the centred route gives the machine's side that much more
