"""Importing the synthetic scenes: the MJCF contract, the route graph, the quality figures, the
floor, caching, determinism, and a machine standing in the tunnel."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re

import mujoco
import numpy as np
import pytest
from scipy.spatial import ConvexHull, cKDTree
from tunnel_fixtures import tube_points, write_xyz

from lhd_mujoco import names as C
from lhd_mujoco.machine.envelope import envelope, import_params
from lhd_mujoco.tunnel import quality, synth
from lhd_mujoco.tunnel.errors import TunnelImportError
from lhd_mujoco.tunnel.params import ImportParams
from lhd_mujoco.tunnel.pipeline import cache_key, ensure_synthetic_tunnel, import_tunnel
from lhd_mujoco.tunnel.topology import RouteGraph


@pytest.fixture(scope="module")
def straight():
    return ensure_synthetic_tunnel("straight", import_params())


@pytest.fixture(scope="module")
def intersection():
    return ensure_synthetic_tunnel("intersection", import_params())


# --- files and the MJCF contract -------------------------------------------------------------


def test_output_and_manifest(intersection):
    out, m = intersection.out_dir, intersection.manifest
    for name in ("tunnel.xml", "visual.obj", "floor.bin", "route.json", "manifest.json"):
        assert (out / name).is_file()
    assert json.loads((out / "manifest.json").read_text()) == m
    for rel in m["files"]["all"]:
        assert (out / rel).is_file(), rel
    import hashlib

    scan = synth_scan("intersection")
    assert m["source"]["sha256"] == hashlib.sha256(scan.read_bytes()).hexdigest()
    assert m["params"] == json.loads(json.dumps(import_params().to_dict()))
    assert {"lhd_mujoco", "mujoco", "open3d", "coacd", "numpy"} <= set(m["versions"])
    hulls = list((out / "hulls").glob("wall_*.obj"))
    assert len(hulls) == m["counts"]["hulls"] > 100
    steps = [s["step"] for s in m["steps"]]
    assert steps == [
        "load",
        "clean",
        "floor",
        "surface",
        "topology",
        "decompose",
        "mjcf",
        "quality",
    ]
    assert all(s["seconds"] >= 0 and s["peak_rss_mb"] > 0 for s in m["steps"])


def synth_scan(name):
    from lhd_mujoco import paths

    return paths.SCANS_DIR / f"{name}.ply"


def test_mjcf_contract(intersection, tmp_path, monkeypatch):
    xml_text = intersection.tunnel_xml.read_text()
    assert re.search(r'<mujoco model="tunnel-intersection">', xml_text)
    for tag in ("<option", "<light", "<camera", "<joint", "<body", "<freejoint"):
        assert tag not in xml_text
    for f in re.findall(r'file="([^"]+)"', xml_text):
        assert not os.path.isabs(f)
    monkeypatch.chdir(tmp_path)  # loads from any working directory
    spec = mujoco.MjSpec.from_file(str(intersection.tunnel_xml))
    model = spec.compile()
    assert model.nbody == 1 and model.njnt == 0 and model.nlight == 0 and model.ncam == 0
    walls = floors = radars = 0
    classes = {g.name: g.classname.name for g in spec.geoms}
    for g in range(model.ngeom):
        name = model.geom(g).name
        bits = (int(model.geom_contype[g]), int(model.geom_conaffinity[g]))
        rgba = model.geom_rgba[g]
        if name.startswith(C.TUNNEL_WALL_PREFIX):
            walls += 1
            assert classes[name] == C.TUNNEL_WALL_CLASS
            assert bits == (C.TUNNEL_CONTYPE, C.TUNNEL_CONAFFINITY)
            assert model.geom_group[g] == C.TUNNEL_COLLISION_GROUP and rgba[3] == 0
            assert model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH
        elif name.startswith(C.TUNNEL_FLOOR_PREFIX):
            floors += 1
            assert classes[name] == C.TUNNEL_FLOOR_CLASS
            assert bits == (C.TUNNEL_CONTYPE, C.TUNNEL_CONAFFINITY)
            assert model.geom_group[g] == C.TUNNEL_COLLISION_GROUP and rgba[3] == 0
            assert model.geom_type[g] == mujoco.mjtGeom.mjGEOM_HFIELD
        elif name.startswith(C.TUNNEL_RADAR_PREFIX):
            radars += 1
            assert classes[name] == C.TUNNEL_RADAR_CLASS
            assert bits == (0, 0) and model.geom_group[g] == C.RADAR_GEOM_GROUP and rgba[3] == 1
        else:
            pytest.fail(f"unexpected geom {name!r}")
    assert walls == intersection.manifest["counts"]["hulls"] and floors == 1 and radars == 1
    parent = mujoco.MjSpec()
    parent.attach(spec, frame=parent.worldbody.add_frame(), prefix="tunnel/")
    assert parent.compile().ngeom == model.ngeom


# --- the route graph ---------------------------------------------------------------------------


def test_straight_graph(straight):
    g = RouteGraph.load(straight.route_json)
    assert g.junctions() == [] and len(g.ends()) == 2 and len(g.edges) == 1
    (e,) = g.edges.values()
    xs = sorted(n.xyz[0] for n in g.nodes.values())
    assert xs[0] == pytest.approx(2.4, abs=1.0) and xs[1] == pytest.approx(57.6, abs=1.0)
    assert np.abs(e.polyline[:, 1]).max() < 0.4  # on the centre line
    assert np.median(e.widths) == pytest.approx(4.8, abs=0.25)
    assert all(n.capped for n in g.nodes.values())  # both ends were open in the scan


def test_intersection_graph_and_route(intersection):
    g = RouteGraph.load(intersection.route_json)
    layout = synth.LAYOUTS["intersection"]
    assert len(g.junctions()) == 1 and len(g.ends()) == 4
    j = g.nodes[g.junctions()[0]]
    assert math.hypot(j.xyz[0] - 40.0, j.xyz[1]) < 1.0
    start = g.nearest_node(layout.start, kind="end")
    goal = g.nearest_node(layout.goal, kind="end")
    assert g.nodes[start].capped and not g.nodes[goal].capped  # open end, drift face
    route = g.path(start, goal)
    assert route.nodes == [start, j.id, goal]
    s_j = route.node_distances[1]
    assert s_j == pytest.approx(37.5, abs=1.5)
    before = route.heading_at(s_j - 5.0)
    after = route.heading_at(s_j + 5.0)
    turn = (after - before + math.pi) % (2 * math.pi) - math.pi
    assert turn == pytest.approx(-math.pi / 2, abs=0.15)  # the route turns right
    xyz, heading = route.point_at(route.project(layout.start))
    assert math.hypot(xyz[0] - layout.start[0], xyz[1] - layout.start[1]) < 0.5
    assert heading == pytest.approx(0.0, abs=0.1)
    assert 4.6 < route.width_at(10.0) < 5.3


# --- quality -----------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["straight", "intersection"])
def test_quality_thresholds(name, straight, intersection):
    result = {"straight": straight, "intersection": intersection}[name]
    q = result.manifest["quality"]
    assert q["fidelity"]["rays"] > 1000
    assert q["fidelity"]["median"] <= 0.10
    assert q["fidelity"]["p95"] <= 0.30
    assert q["leaks"]["leaking"] == 0 and q["leaks"]["escaping_scanned_surface"] == 0
    assert q["leaks"]["ends_closed"] == q["leaks"]["ends"] >= 2
    assert set(q["clearance"]["vehicles"]) == {"lhd_3t", "lhd_10t", "lhd_14t", "lhd_18t"}
    assert q["clearance"]["placements"] > 10 and q["clearance"]["touching"] == 0
    assert q["surface_to_scan"]["median"] < 0.05
    assert result.quality_passed


def test_coacd_decomposition(straight, tmp_path):
    """CoACD (``--preset coacd``) on the same scan: its hulls are kept for a patch only where
    they keep to the tolerance, so the tunnel meets the same quality figures."""
    from lhd_mujoco import paths
    from lhd_mujoco.tunnel.params import load_params

    params = import_params(load_params("coacd"))
    res = import_tunnel(paths.SCANS_DIR / "straight.ply", tmp_path / "s", params, progress=False)
    d, q = res.manifest["decomposition"], res.manifest["quality"]
    assert d["method"] == "coacd" and 0 < d["coacd_kept"] <= 1
    dp = params.decompose
    assert d["max_intrusion_m"] <= max(dp.tolerance, dp.far_tolerance) / 2 + 1e-9
    assert q["fidelity"]["p95"] <= 0.30 and q["leaks"]["leaking"] == 0
    assert q["clearance"]["touching"] == 0 and res.quality_passed
    assert res.manifest["counts"]["hulls"] != straight.manifest["counts"]["hulls"]


def test_quality_recomputed_from_the_files(intersection):
    g = RouteGraph.load(intersection.route_json)
    figures = quality.fidelity_and_leaks(intersection.tunnel_xml, g, ImportParams().quality)
    assert figures["fidelity"] == intersection.manifest["quality"]["fidelity"]
    assert figures["leaks"]["leaking"] == 0


def test_hulls_enclose_the_open_space(intersection):
    """Points 10 cm behind the scanned wall lie inside the rock hulls: nothing to slip into."""
    model = mujoco.MjModel.from_xml_path(str(intersection.tunnel_xml))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    eqs, boxes = [], []
    for g in range(model.ngeom):
        if not model.geom(g).name.startswith(C.TUNNEL_WALL_PREFIX):
            continue
        mid = model.geom_dataid[g]
        v = model.mesh_vert[
            model.mesh_vertadr[mid] : model.mesh_vertadr[mid] + model.mesh_vertnum[mid]
        ]
        v = v @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
        eqs.append(ConvexHull(v).equations)
        boxes.append((v.min(axis=0), v.max(axis=0)))
    radar = model.geom(f"{C.TUNNEL_RADAR_PREFIX}0")
    mid = radar.dataid[0]
    rv = model.mesh_vert[
        model.mesh_vertadr[mid] : model.mesh_vertadr[mid] + model.mesh_vertnum[mid]
    ]
    rv = rv @ data.geom_xmat[radar.id].reshape(3, 3).T + data.geom_xpos[radar.id]
    rn = model.mesh_normal[
        model.mesh_normaladr[mid] : model.mesh_normaladr[mid] + model.mesh_normalnum[mid]
    ]
    assert len(rn) == len(rv)
    rn = rn @ data.geom_xmat[radar.id].reshape(3, 3).T
    walls = np.abs(rn[:, 2]) < 0.5  # wall and roof, not floor (the height field holds that)
    rng = np.random.default_rng(0)
    pick = rng.choice(np.flatnonzero(walls), 2000, replace=False)
    probe = rv[pick] - 0.10 * rn[pick]
    centres = np.array([(a + b) / 2 for a, b in boxes])
    tree = cKDTree(centres)
    inside = np.zeros(len(probe), bool)
    for i, p in enumerate(probe):
        for k in tree.query_ball_point(p, 3.0):
            lo, hi = boxes[k]
            if (p >= lo - 1e-6).all() and (p <= hi + 1e-6).all():
                if (eqs[k][:, :3] @ p + eqs[k][:, 3] <= 1e-6).all():
                    inside[i] = True
                    break
    assert inside.mean() > 0.995, f"{(~inside).sum()} of {len(probe)} points outside every hull"


# --- the floor --------------------------------------------------------------------------------


def test_floor_follows_the_grade_without_debris(straight):
    model = mujoco.MjModel.from_xml_path(str(straight.tunnel_xml))
    floor = model.geom(f"{C.TUNNEL_FLOOR_PREFIX}0").id
    model.geom_rgba[floor, 3] = 1.0
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    layout = synth.LAYOUTS["straight"]
    rng = np.random.default_rng(3)
    xy = np.column_stack([rng.uniform(4, 56, 300), rng.uniform(-1.5, 1.5, 300)])
    group = np.zeros(6, np.uint8)
    group[C.TUNNEL_COLLISION_GROUP] = 1
    gid = np.zeros(1, np.int32)
    z = []
    for x, y in xy:
        d = mujoco.mj_ray(
            model, data, np.array([x, y, 10.0]), np.array([0, 0, -1.0]), group, 1, -1, gid
        )
        assert gid[0] == floor
        z.append(10.0 - d)
    err = np.array(z) - layout.floor(xy[:, 0], xy[:, 1])
    assert np.median(np.abs(err)) < 0.03 and np.abs(err).max() < 0.08
    # the drift falls 0.9 m over 60 m and the floor follows it
    assert z[int(np.argmax(xy[:, 0]))] < z[int(np.argmin(xy[:, 0]))] - 0.5


# --- caching, determinism, bad input ------------------------------------------------------------


def test_cached_reimport(intersection):
    import time

    stamp = intersection.tunnel_xml.stat().st_mtime_ns
    t0 = time.perf_counter()
    again = ensure_synthetic_tunnel("intersection", import_params())
    assert again.cached and time.perf_counter() - t0 < 2.0
    assert again.manifest["cache_key"] == intersection.manifest["cache_key"]
    assert intersection.tunnel_xml.stat().st_mtime_ns == stamp
    sha = intersection.manifest["source"]["sha256"]
    other = import_params().with_overrides({"decompose": {"tolerance": 0.06}})
    assert cache_key(sha, import_params()) == intersection.manifest["cache_key"]
    assert cache_key(sha, other) != cache_key(sha, import_params())
    assert cache_key(sha, ImportParams()) != cache_key(sha, import_params())  # machines count


def test_same_input_same_output(straight, tmp_path, monkeypatch):
    import lhd_mujoco.tunnel.decompose as dec

    monkeypatch.setattr(dec, "CACHE_DIR", tmp_path / "cache")  # decompose again, too
    again = import_tunnel(synth_scan("straight"), tmp_path / "straight", progress=False, force=True)
    hulls = sorted(f"hulls/{p.name}" for p in (straight.out_dir / "hulls").iterdir())
    for rel in ["tunnel.xml", "route.json", "floor.bin", "visual.obj", *hulls]:
        assert (again.out_dir / rel).read_bytes() == (straight.out_dir / rel).read_bytes(), rel


def test_not_a_tunnel_leaves_nothing(tmp_path):
    trench = tube_points()
    trench = trench[trench[:, 2] < 4.4]  # floor and walls but no roof: an open cut
    scan = write_xyz(tmp_path / "ground.xyz", trench)
    out = tmp_path / "meshes" / "ground"
    with pytest.raises(TunnelImportError, match="does not look like a tunnel") as err:
        import_tunnel(scan, out, progress=False)
    assert err.value.path == scan
    assert not out.exists()
    assert list((tmp_path / "meshes").iterdir()) == []


# --- a machine in the tunnel ----------------------------------------------------------------------


def test_lhd_stands_on_the_floor_at_the_start(intersection):
    from lhd_mujoco.machine.lhd import reset_actuator_state
    from lhd_mujoco.machine.scene import ContactClassifier, Pose, build_scene

    g = RouteGraph.load(intersection.route_json)
    layout = synth.LAYOUTS["intersection"]
    route = g.path(
        g.nearest_node(layout.start, kind="end"), g.nearest_node(layout.goal, kind="end")
    )
    xyz, heading = route.point_at(route.project(layout.start))
    model = build_scene(intersection.tunnel_xml, Pose(xyz[0], xyz[1], heading, xyz[2]))
    data = mujoco.MjData(model)
    reset_actuator_state(model, data)
    mujoco.mj_forward(model, data)
    mujoco.mj_step(model, data, nstep=round(1.5 / model.opt.timestep))
    assert np.isfinite(data.qpos).all()
    assert not ContactClassifier(model).crashed(data)
    tyres = {model.geom(n).id for n in C.TYRE_GEOMS}
    touching = {int(g) for c in data.contact[: data.ncon] for g in c.geom} & tyres
    assert len(touching) >= 3  # on the floor (a rigid frame rests on three where it twists)
    hinge_z = data.qpos[2] - 0.875
    assert hinge_z == pytest.approx(xyz[2], abs=0.05)


def test_lhd_drives_the_right_turn(intersection):
    """The paper's Fig. 7 route: the machine follows the drivable path through the junction
    to the goal without touching a wall."""
    from lhd_mujoco.studies.route_drive import drive_route

    g = RouteGraph.load(intersection.route_json)
    layout = synth.LAYOUTS["intersection"]
    route = g.path(
        g.nearest_node(layout.start, kind="end"), g.nearest_node(layout.goal, kind="end")
    )
    xy = route.drivable_xy(radius=7.0)
    a = int(np.argmin(np.linalg.norm(xy - layout.start, axis=1)))
    b = int(np.argmin(np.linalg.norm(xy - layout.goal, axis=1)))
    report = drive_route(
        intersection.tunnel_xml,
        xy[a : b + 1],
        speed=1.6,
        z=route.point_at(route.project(layout.start))[0][2],
        max_time=120,
    )
    assert report.crash_steps == 0
    assert report.progress > 0.95 * report.route_length


def test_clearance_per_machine_class(intersection):
    """Each machine class gets its own figures: the project's machine fits the 5 m drifts, one
    4.8 m wide fits nowhere (the scan leaves no room), and neither touches where it fits."""
    g = RouteGraph.load(intersection.route_json)
    zs = np.concatenate([e.polyline for e in g.edges.values()])
    tree = cKDTree(zs[:, :2])

    def floor_z(xy):
        return zs[tree.query(np.asarray(xy)[:, :2])[1], 2]

    lhd = envelope()
    wide = dataclasses.replace(lhd, name="wide", width=4.8)
    params = dataclasses.replace(ImportParams().quality, vehicles=(lhd, wide))
    out = quality.clearance(intersection.tunnel_xml, g, floor_z, params)
    assert set(out["vehicles"]) == {"lhd", "wide"} and out["pass"]
    fits, none = out["vehicles"]["lhd"], out["vehicles"]["wide"]
    assert fits["placements"] == intersection.manifest["quality"]["clearance"]["placements"] > 10
    assert fits["fits_m"] > 30 and fits["touching"] == 0
    assert none["placements"] == 0 and none["fits_m"] == 0 and none["too_narrow_m"] > 30
    # no machine class given: nothing is checked, and it says so
    assert (
        "not checked"
        in quality.clearance(intersection.tunnel_xml, g, floor_z, ImportParams().quality)["note"]
    )
