"""The paper's experiments in quick mode (one seed, a few episodes), so the machinery cannot
rot: every study runs, the report and its figures are written, and the results do not depend on
how the runs were scheduled."""

from __future__ import annotations

import numpy as np
import pytest

from lhd_mujoco.cli.experiment import main
from lhd_mujoco.recording.runs import Run
from lhd_mujoco.studies.paper import Plan, converged_at, plan_runs, run_all


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper") / "docs"
    path = main(out, quick=True, jobs=2, ray_address=None, log=lambda *_: None)
    return out, path


def test_quick_mode_writes_the_report_and_figures(quick_report) -> None:
    out, path = quick_report
    text = path.read_text()
    for heading in ("## 1. Hidden-layer sweep", "## 2. Turning", "## 3. Robustness"):
        assert heading in text
    assert "| neurons | mean |" in text and "manual (wall-follower)" in text
    assert "paper" in text and "95 %" in text and "Versions:" in text
    for fig in (
        "sweep_boxplot",
        "sweep_curves",
        "turning_success",
        "network_curves",
        "network_trajectories",
    ):
        assert (out / "figures" / f"{fig}.png").stat().st_size > 5000, fig
    assert not list(out.parent.glob(".docs.tmp*"))  # written aside and moved into place


def test_runs_are_the_same_however_they_are_scheduled(quick_report, tmp_path) -> None:
    out, _ = quick_report
    specs = [s for s in plan_runs(Plan.quick()) if s.study == "turning"]
    run_all(specs, tmp_path, jobs=1, ray_address=None, log=lambda *_: None)
    for spec in specs:
        mine = Run(tmp_path / spec.name).rows()
        theirs = Run(out.parent / "docs-runs" / spec.name).rows()
        strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]  # noqa: E731
        assert strip(mine) == strip(theirs) and len(mine) == 6


def test_convergence_criterion() -> None:
    import numpy as np

    s = np.array([0] * 30 + [1] * 40, dtype=float)
    assert converged_at(s, window=20, level=0.8) == 26  # 16 of 20 from episode 26 on
    assert converged_at(s, window=20, level=0.8, to_the_end=True) == 26
    fell_back = np.r_[s, np.zeros(20)]
    assert converged_at(fell_back, window=20) == 26  # it got there...
    assert converged_at(fell_back, window=20, to_the_end=True) is None  # ...but did not stay
    wobble = np.r_[s, [0] * 5, [1] * 40]  # a dip below 80 %, then stable again
    assert converged_at(wobble, window=20, to_the_end=True) == 71  # 4 of the 5 misses in 20
    assert converged_at(np.ones(10), window=20) is None  # too short to tell


def test_map_jobs_returns_each_call_in_order_whatever_the_processes() -> None:
    """The reports' drives (``map_jobs``): the same results, in the order of the calls, from
    one process or several, each reported as it finishes; a call that fails fails the map."""
    import math

    from lhd_mujoco.studies.paper import map_jobs

    calls = [(n, k) for n in range(9, 5, -1) for k in range(4)]
    expect = [math.comb(n, k) for n, k in calls]
    assert map_jobs(math.comb, calls, jobs=1) == expect
    seen: dict[int, int] = {}  # the progress callback: each call once, with its result
    assert map_jobs(math.comb, calls, jobs=2, on_done=seen.__setitem__) == expect
    assert seen == dict(enumerate(expect))
    with pytest.raises(ValueError):
        map_jobs(math.comb, [(3, 1), (3, -1)], jobs=2)


def test_a_killed_study_reuses_finished_runs_and_resumes_the_interrupted(tmp_path) -> None:
    """``lhd experiment paper`` SIGKILLed in its second run, then started again: the first run
    is reused, the second resumed from its checkpoint, and both equal an uninterrupted study."""
    import os
    import signal
    import subprocess
    import sys
    from pathlib import Path

    from lhd_mujoco.recording.runs import KILL_ENV
    from lhd_mujoco.studies.paper import RunSpec

    specs = [
        RunSpec("crash", "short", "tcb_dqn_procedural", ("episodes=3",), 0),
        RunSpec("crash", "long", "tcb_dqn_procedural", ("episodes=6",), 1),  # checkpoints 1, 3
    ]
    run_all(specs, tmp_path / "ref", jobs=1, ray_address=None, log=lambda *_: None)
    repo = Path(__file__).resolve().parents[1]
    code = (
        "from pathlib import Path; from lhd_mujoco.studies.paper import RunSpec, run_all;"
        f"run_all({specs!r}, Path({str(tmp_path / 'study')!r}), 1, None)"
    )
    env = {**os.environ, "PYTHONPATH": str(repo), KILL_ENV: "csv:4"}  # the long run's row 4
    p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, timeout=300)
    assert p.returncode == -signal.SIGKILL, p.stderr[-2000:]
    results = run_all(specs, tmp_path / "study", jobs=1, ray_address=None, log=lambda *_: None)
    assert results[0]["cached"] and results[1]["resumed"]
    strip = lambda rows: [{k: v for k, v in r.items() if k != "wall_time"} for r in rows]  # noqa: E731
    for spec in specs:
        mine, theirs = (Run(tmp_path / d / spec.name) for d in ("study", "ref"))
        assert strip(mine.rows()) == strip(theirs.rows())
        assert mine.logs.read_bytes() == theirs.logs.read_bytes()


def test_network_summary_counts_convergence_as_the_papers_rows_do() -> None:
    """``studies.network.summary``: the first episode from which 16 of 20 reach the goal (the
    window from episode 36 holds episodes 40-55), and from which that holds to the end (None
    where a run falls back)."""
    from lhd_mujoco.studies.network import summary

    def rows(success: np.ndarray) -> dict[str, np.ndarray]:
        n = len(success)
        return {"success": success, "progress": 80.0 * success, "wall_time": np.ones(n)}

    held = np.r_[np.zeros(40), np.ones(60)]
    held[90] = 0  # one miss in a window still leaves 19 of 20
    s = summary(rows(held), [28.8, 70.3])
    assert (s["converged"], s["stable_from"], s["goal_first"]) == (36, 36, 40)
    fell = np.r_[np.zeros(40), np.ones(30), np.zeros(30)]
    s = summary(rows(fell), [28.8, 70.3])
    assert (s["converged"], s["stable_from"]) == (36, None)
    assert s["j2_first"] == 40 and s["goals_per_200"] == [30]


def test_network_study_quick_mode_writes_its_report(tmp_path) -> None:
    """``lhd experiment network --quick``: one seed of a few episodes of
    ``tcb_dqn_network_dispatch``, its report, figure and JSON written aside and moved into
    place; run again, the finished run is reused (the same numbers)."""
    import json

    from lhd_mujoco.cli.experiment import network_main

    out = tmp_path / "docs"
    path = network_main(out, quick=True, jobs=1, ray_address=None, log=lambda *_: None)
    text = path.read_text()
    assert path.name == "network_dispatch.md" and "| seed | 1st intersection" in text
    assert "lhd experiment network --quick" in text and "Versions:" in text
    data = json.loads((out / "network_dispatch.json").read_text())
    (seed,) = data["seeds"]
    assert seed["episodes"] == 4 and len(data["junctions_m"]) == 2
    assert set(seed["greedy"]) == {"goal", "crash", "return"}
    assert (out / "figures" / "network_dispatch.png").stat().st_size > 5000
    assert not list(tmp_path.glob(".docs.tmp*"))
    logs: list[str] = []
    network_main(out, quick=True, jobs=1, ray_address=None, log=logs.append)
    assert any("cached" in line for line in logs)
    assert json.loads((out / "network_dispatch.json").read_text()) == data


def test_learner_study_quick_mode_writes_its_report_and_section(tmp_path) -> None:
    """``lhd experiment learner --quick``: one seed of pure DQN and of TCB-DQN with
    ``dqn=multistep``, its report, figure and JSON, and its section of ``results.md`` replaced
    with the rest of that file left as it was."""
    import json

    from lhd_mujoco.cli.experiment import learner_main
    from lhd_mujoco.studies.learner import RESULTS_HEAD

    out = tmp_path / "docs"
    out.mkdir()
    before, after = "# Results\n\nThe paper's rows.\n\n", "\n## Another study\n\nIts rows.\n"
    (out / "results.md").write_text(before + RESULTS_HEAD + "\nstale numbers\n" + after)
    path = learner_main(out, quick=True, jobs=1, ray_address=None, log=lambda *_: None)
    text = path.read_text()
    assert path.name == "learner.md" and "lhd experiment learner --quick" in text
    data = json.loads((out / "learner.json").read_text())
    assert data["preset"] == "multistep"
    assert [(r["label"], r["episodes"]) for r in data["runs"]] == [("dqn", 4), ("tcb", 4)]
    for r in data["runs"]:
        assert r["greedy"]["episodes"] == 1 and r["goals"] == sum(r["goals_per_250"])
    assert (out / "figures" / "learner.png").stat().st_size > 5000
    results = (out / "results.md").read_text()
    assert results.startswith(before + RESULTS_HEAD) and results.endswith(after)
    assert "stale" not in results and "pure DQN (Eq. 8), `dqn=multistep`, 4 episodes" in results


def _scans_present(*scenarios: str) -> bool:
    from lhd_mujoco.envs.scenario import scan_path, scenario_config

    return all(scan_path(scenario_config(n).tunnel.partition(":")[2]).is_file() for n in scenarios)


@pytest.mark.slow
@pytest.mark.skipif(
    not _scans_present("jinchuan_mine", "jinchuan_drift"), reason="the real scans are not present"
)
def test_routes_study_quick_mode_writes_its_report(tmp_path) -> None:
    """``lhd experiment routes --quick``: one seed of a few episodes of ``tcb_dqn_any_route``,
    judged greedily on every mine-map route it did not train on and beside the scripted
    agent on the same routes; its report, figure and JSON written aside and moved into
    place (slow: about 25 minutes on 2 cores, the 9 drives compiling the mine map's tiles)."""
    import json

    from lhd_mujoco.cli.experiment import routes_main
    from lhd_mujoco.envs.scenario import route_configs
    from lhd_mujoco.learning.experiment import load_experiment
    from lhd_mujoco.studies.any_route import (
        EVAL_ROUTES,
        EXPERIMENT,
        HELD_OUT_ROUTES,
        results_section,
    )

    trained = load_experiment(EXPERIMENT).env.routes
    unseen = [r.description for r in route_configs([EVAL_ROUTES]) if r not in trained]
    assert 0 < len(unseen) < len(route_configs([EVAL_ROUTES]))
    out = tmp_path / "docs"
    path = routes_main(out, quick=True, jobs=2, ray_address=None, log=lambda *_: None)
    text = path.read_text()
    assert path.name == "any_route.md" and "lhd experiment routes --quick" in text
    data = json.loads((out / "any_route.json").read_text())
    (seed,) = data["seeds"]
    assert seed["episodes"] == 4
    assert sorted(d["route"] for d in seed["unseen"]) == sorted(unseen)  # in the eval's order
    assert [d["route"] for d in data["scripted"]] == unseen
    assert {d["outcome"] for d in seed["unseen"]} <= {"goal", "crash", "time out"}
    assert len(seed["seen_synthetic"]) == 30
    # the hand-over as deployed, on the same routes; the held-out routes, none trained on
    held = [r.description for r in route_configs([HELD_OUT_ROUTES])]
    assert not set(held) & {r.description for r in trained} and len(held) == 28
    assert sorted(d["route"] for d in seed["unseen_deployed"]) == sorted(unseen)
    for name in ("held_out", "held_out_deployed"):
        assert sorted(d["route"] for d in seed[name]) == sorted(held)
    assert [d["route"] for d in data["scripted_held_out"]] == held
    assert "follower.route_within=12" in text and HELD_OUT_ROUTES in text
    assert (out / "figures" / "any_route.png").stat().st_size > 5000
    assert not list(tmp_path.glob(".docs.tmp*"))
    goals = sum(d["outcome"] == "goal" for d in seed["unseen"])
    section = results_section(out)  # what docs/results.md says of it
    assert f"| 0 | {goals} of {len(unseen)} |" in section and "any_route.md" in section
    assert "Not run yet" in results_section(tmp_path)


def test_a_report_moves_into_place_only_the_files_it_wrote(tmp_path) -> None:
    """``lhd experiment``'s reports are written aside and moved into place file by file: a
    file of the folder edited while the report was being made (its greedy drives take
    minutes) keeps the edit; a report that fails leaves the folder as it was."""
    from lhd_mujoco.cli.experiment import _write_aside

    out = tmp_path / "docs"
    out.mkdir()
    (out / "notes.md").write_text("before")
    (out / "report.md").write_text("old report")

    def write(tmp):
        (out / "notes.md").write_text("edited meanwhile")
        (tmp / "report.md").write_text("new report")
        (tmp / "figures").mkdir()
        (tmp / "figures" / "curve.png").write_bytes(b"png")
        return tmp / "report.md"

    assert _write_aside(out, write, log=lambda _: None) == out / "report.md"
    assert (out / "report.md").read_text() == "new report"
    assert (out / "notes.md").read_text() == "edited meanwhile"
    assert (out / "figures" / "curve.png").read_bytes() == b"png"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["docs"]

    def fail(tmp):
        (tmp / "report.md").write_text("half")
        raise RuntimeError("the drives failed")

    with pytest.raises(RuntimeError):
        _write_aside(out, fail, log=lambda _: None)
    assert (out / "report.md").read_text() == "new report"


def test_the_routes_study_refreshes_its_section_of_results_md(tmp_path) -> None:
    """``lhd experiment routes`` puts its seeds' numbers into ``results.md``'s section of it
    (the file ``lhd experiment paper`` writes), and leaves the rest of the file as it was."""
    import json

    from lhd_mujoco.studies.any_route import RESULTS_HEAD, refresh_results

    assert not refresh_results(tmp_path)  # no results.md: nothing written
    drive = {"goal": {"outcome": "goal"}, "crash": {"outcome": "crash"}}
    data = {
        "experiment": "tcb_dqn_any_route",
        "eval_routes": "configs/routes/jinchuan_mine_map",
        "held_out_routes": "configs/routes/jinchuan_mine_map_3_junctions",
        "deployed": ["follower.route_within=12"],
        "scripted": [drive["goal"]] * 3 + [drive["crash"]],
        "scripted_held_out": [drive["goal"]] * 6,
        "seeds": [
            {"seed": 0, "unseen": [drive["goal"]] * 2 + [drive["crash"]] * 2,
             "unseen_deployed": [drive["goal"]] * 3 + [drive["crash"]],
             "held_out_deployed": [drive["goal"]] * 5 + [drive["crash"]],
             "seen_synthetic": [drive["goal"]] * 5},
        ],
    }  # fmt: skip
    (tmp_path / "any_route.json").write_text(json.dumps(data))
    before = "# Results\n\nThe paper's rows.\n\n"
    after = "\n## Another study\n\nIts rows.\n"
    old = RESULTS_HEAD + "\nstale numbers\n\n| 0 | 13 of 24 | 11 | 29 of 30 |\n"
    (tmp_path / "results.md").write_text(before + old + after)
    assert refresh_results(tmp_path)
    text = (tmp_path / "results.md").read_text()
    assert text.startswith(before + RESULTS_HEAD) and text.endswith(after)
    row = "| 0 | 2 of 4 | 2 | 3 of 4 | 5 of 6 | 5 of 5 |"
    assert row in text and "drives 3 of them" in text and "6 routes through 3" in text
    assert "13 of 24" not in text and "stale" not in text
    (tmp_path / "results.md").write_text(before + old)  # the section last in the file
    assert refresh_results(tmp_path)
    text = (tmp_path / "results.md").read_text()
    assert text.startswith(before) and text.endswith(row + "\n")
