"""``lhd scenario new|routes|check`` on the bundled intersection's route graph (a synthetic scan
through the import pipeline): routes by node id, a start where the machine stands clear, the
TOML written atomically and resolvable; bad input is one line and exit 2."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from lhd_mujoco.cli.main import main
from lhd_mujoco.cli.scenario import Placer
from lhd_mujoco.envs.scenario import resolve_scenario, scenario_config
from lhd_mujoco.envs.tunnel_env import LhdTunnelEnv
from lhd_mujoco.machine.envelope import import_params
from lhd_mujoco.machine.presets import PRESETS
from lhd_mujoco.tunnel.pipeline import ensure_synthetic_tunnel
from lhd_mujoco.tunnel.topology import RouteGraph


@pytest.fixture(scope="module")
def network() -> tuple[Path, RouteGraph]:
    folder = Path(ensure_synthetic_tunnel("network", import_params()).out_dir)
    return folder, RouteGraph.load(folder / "route.json")


def test_new_writes_a_clear_scenario_through_two_junctions(network, tmp_path, capsys) -> None:
    folder, g = network
    start = g.nearest_node([2.5, 0.0], kind="end")
    goal = g.nearest_node([61.1, -32.9], kind="end")
    j1 = g.nearest_node([40.0, 0.0], kind="junction")
    j2 = g.nearest_node([40.5, -43.6], kind="junction")
    out = tmp_path / "net.toml"
    rc = main(
        ["scenario", "new", str(folder), "--from", str(start), "--via", str(j1), "--via",
         str(j2), "--to", str(goal), "-o", str(out)]
    )  # fmt: skip
    printed = capsys.readouterr().out
    assert rc == 0, printed
    # the machine's rear would stand in the capped end's face at the end node: the start moved
    assert "start moved along the route" in printed
    cfg = scenario_config(str(out))
    assert len(cfg.via) == 2 and cfg.start.along[0] == start
    scenario = resolve_scenario(cfg)
    assert len(scenario.junctions_along_route()) >= 2
    env = LhdTunnelEnv(scenario=cfg, resolved=scenario, action_set="tcb")
    _, info = env.reset(seed=0)
    assert not info["crashed"]
    assert main(["scenario", "check", str(out)]) == 0
    assert "placements clear" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("args", "problem"),
    [
        (["--from", "0", "--to", "999"], "node 999: no such node"),
        (["--from", "0", "--to", "0"], "node 0: the route visits it twice"),
    ],
)
def test_new_bad_input_is_one_line_exit_2(network, tmp_path, capsys, args, problem) -> None:
    folder, _ = network
    out = tmp_path / "x.toml"
    assert main(["scenario", "new", str(folder), *args, "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and problem in err[0] and err[0].startswith("lhd scenario new: error:")
    assert not out.exists()


def test_new_refuses_a_folder_without_a_tunnel(tmp_path, capsys) -> None:
    assert main(["scenario", "new", str(tmp_path), "--from", "0", "--to", "1", "-o", "x.toml"]) == 2
    assert f"{tmp_path}: not an imported tunnel folder" in capsys.readouterr().err


def test_placements_see_the_tunnel_where_they_are(network) -> None:
    """Placing the machine along a route through the tiled model (only the hulls near the
    machine are loaded) gives the same clearance as the full model, far from the start too."""
    folder, g = network
    cfg = scenario_config("network")
    scenario = resolve_scenario(cfg)
    tiled, full = Placer(scenario), Placer(scenario, tiles=False)
    assert tiled.env.tiles is not None and full.env.tiles is None
    touching = 0
    for s in range(0, int(scenario.route.length), 3):
        a, b = tiled.along_route(float(s)), full.along_route(float(s))
        assert a.touching == b.touching, s
        touching += a.touching
    assert touching > 0  # the route's corners: some placements touch, far from the start


def test_new_checks_the_named_machine_class(network, tmp_path, capsys) -> None:
    folder, g = network
    start = g.nearest_node([2.5, 0.0], kind="end")
    j1 = g.nearest_node([40.0, 0.0], kind="junction")
    starts = {}
    for machine in ("lhd_3t", "lhd_14t"):
        out = tmp_path / f"{machine}.toml"
        rc = main(
            ["scenario", "new", str(folder), "--from", str(start), "--to", str(j1), "--machine",
             machine, "-o", str(out)]
        )  # fmt: skip
        assert rc == 0
        starts[machine] = scenario_config(str(out)).start.s
    # the shorter 3-t machine's rear clears the drift's capped end sooner
    assert 0 < starts["lhd_3t"] < starts["lhd_14t"]
    capsys.readouterr()
    assert main(["scenario", "check", str(out), "--machine", "lhd_nope"]) == 2
    assert "unknown machine (known: ['lhd_10t'" in capsys.readouterr().err


def _around(placer, scenario, lateral: float, turn: float) -> list[bool]:
    """Whether the machine touches at the 8 placements ``lateral`` [m] to either side and
    ``turn`` [deg] either way around ``scenario``'s start (on the floor there)."""
    x, y, z = scenario.start
    yaw = scenario.start_yaw
    out = []
    for dl in (-lateral, 0.0, lateral):
        for dyaw in (-turn, 0.0, turn):
            if dl or dyaw:
                p = np.array([x - dl * math.sin(yaw), y + dl * math.cos(yaw)])
                zp = scenario.floor(p) if scenario.floor else z
                out.append(placer.clearance(p, yaw + math.radians(dyaw), zp).touching)
    return out


def test_the_start_has_a_margin_around_it(network, tmp_path, capsys) -> None:
    """The 14-t class from the network's west end: where it first stands clear, it touches
    0.25 m aside or turned 5 degrees; the start made with that margin (the default) lies
    further along, where every placement around it is clear."""
    from lhd_mujoco.cli.scenario import START_MARGIN, make_scenario

    folder, g = network
    nodes = [g.nearest_node([2.5, 0.0], kind="end"), g.nearest_node([40.0, 0.0], kind="junction")]
    lhd = PRESETS["lhd_14t"]
    bare, placer = make_scenario("synthetic:network", folder.name, g, nodes, lhd, margin=(0, 0))
    kept, _ = make_scenario("synthetic:network", folder.name, g, nodes, lhd, placer=placer)
    assert START_MARGIN == (0.25, 5.0)
    assert not placer.clearance(*_start(bare.scenario)).touching
    assert any(_around(placer, bare.scenario, *START_MARGIN))
    assert kept.start_s > bare.start_s
    assert not placer.clearance(*_start(kept.scenario)).touching
    assert not any(_around(placer, kept.scenario, *START_MARGIN))
    # the command line: without a margin, the same start, and the flags in the file's comment
    out = tmp_path / "bare.toml"
    args = ["--from", str(nodes[0]), "--to", str(nodes[1]), "--machine", "lhd_14t"]
    margin = ["--margin", "0", "--yaw-margin", "0"]
    assert main(["scenario", "new", str(folder), *args, *margin, "-o", str(out)]) == 0
    assert scenario_config(str(out)).start.s == bare.start_s
    assert "--margin 0 --yaw-margin 0`" in out.read_text().splitlines()[0]
    # `check` judges a start with the same margin: that start is clear alone, not around it
    check = ["scenario", "check", str(out), "--machine", "lhd_14t", "--step", "4"]
    capsys.readouterr()
    assert main([*check, *margin]) == 0
    assert "is clear, 0 m to either side or 0 deg turned" in capsys.readouterr().out
    assert main(check) == 1
    printed = capsys.readouterr().out
    assert "is NOT clear (" in printed and "0.25 m to either side or 5 deg turned" in printed
    assert main([*check, "--margin", "-1"]) == 2
    assert "need >= 0" in capsys.readouterr().err


def _start(scenario) -> tuple:
    return scenario.start[:2], scenario.start_yaw, scenario.start[2]


def test_routes_writes_every_route_between_drift_ends(tmp_path, capsys) -> None:
    """The intersection's four drift ends: 12 ordered routes, each through its one junction,
    each starting where the 3-t class stands clear; the files appear together."""
    out = tmp_path / "routes"
    rc = main(
        ["scenario", "routes", "synthetic:intersection", "--machine", "lhd_3t", "-o", str(out)]
    )
    assert rc == 0, capsys.readouterr().err
    files = sorted(out.glob("*.toml"))
    assert len(files) == 12
    folder = Path(ensure_synthetic_tunnel("intersection", import_params()).out_dir)
    g = RouteGraph.load(folder / "route.json")
    pairs, placer = set(), None
    for f in files:
        cfg = scenario_config(str(f))
        assert cfg.tunnel == "synthetic:intersection"
        scenario = resolve_scenario(cfg)
        assert len(scenario.junctions_along_route()) == 1
        a, b = cfg.start.along[0], cfg.goal.along[1]
        assert {g.nodes[a].kind, g.nodes[b].kind} == {"end"}
        pairs.add((a, b))
        env = LhdTunnelEnv(scenario=cfg, resolved=scenario, lhd=PRESETS["lhd_3t"], action_set="tcb")
        assert not env.reset(seed=0)[1]["crashed"]
        placer = placer or Placer(scenario, PRESETS["lhd_3t"])
        assert not any(_around(placer, scenario, 0.25, 5.0)), f  # the default margin
    assert len(pairs) == 12
    assert not list(tmp_path.glob(".routes.*"))  # the temporary folder is gone
    made_by = "# Made by `lhd scenario routes synthetic:intersection --machine lhd_3t`: route"
    assert all(f.read_text().startswith(made_by) for f in files)


def test_routes_made_by_names_the_flags_that_made_the_set() -> None:
    """A route set's 'Made by' command remakes it: the flags that differ from the defaults."""
    import argparse

    from lhd_mujoco.cli.scenario import _routes_flags

    args = dict(min_junctions=1, max_junctions=2, start_s=4.0, step=0.5, drivable=False)
    assert _routes_flags(argparse.Namespace(**args)) == ""
    args.update(min_junctions=3, max_junctions=3, step=0.25, drivable=True)
    flags = _routes_flags(argparse.Namespace(**args))
    assert flags == " --min-junctions 3 --max-junctions 3 --step 0.25 --drivable"


@pytest.mark.parametrize(
    ("args", "problem"),
    [
        (["--min-junctions", "2", "--max-junctions", "1"], "need 0 <= min <= max"),
        (["--min-junctions", "5", "--max-junctions", "6"], "no route between drift ends"),
        (["--margin", "-0.1"], "--margin -0.1 / --yaw-margin 5: need >= 0"),
    ],
)
def test_routes_bad_input_is_one_line_exit_2(tmp_path, capsys, args, problem) -> None:
    out = tmp_path / "routes"
    rc = main(["scenario", "routes", "synthetic:intersection", *args, "-o", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and problem in err and err.count("\n") == 1, err
    assert not out.exists() and not list(tmp_path.iterdir())
