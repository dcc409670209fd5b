"""Training runs: their files, determinism, identical resumption after an interruption, the
exported policy, the rerun recording checked against the episode logs, and evaluation."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

import lhd_mujoco.learning.train as train_mod
from lhd_mujoco.cli.main import main as lhd
from lhd_mujoco.learning.evaluate import articulation_reversals, evaluate
from lhd_mujoco.learning.experiment import load_experiment
from lhd_mujoco.learning.train import load_policy, train
from lhd_mujoco.recording.runs import Run

QUICK = ["episodes=6", "checkpoint_every=3", "dqn.learn_start=8", "dqn.batch_size=8", "workers=1"]


def rows_without_time(run: Run) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_time"} for r in run.rows()]


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    cfg = load_experiment("tcb_dqn_procedural", QUICK)
    root = tmp_path_factory.mktemp("runs") / "a"
    return train(cfg, root, progress=False)


def test_run_writes_its_files(finished: Run) -> None:
    for f in (
        finished.config,
        finished.csv,
        finished.logs,
        finished.policy,
        finished.onnx,
        finished.curve,
        finished.recording,
    ):
        assert f.is_file() and f.stat().st_size > 0, f
    assert list(finished.tb.glob("events.out.tfevents.*"))
    assert sorted(p.name for p in finished.checkpoints.glob("*.pt")) == [
        "episode_00002.pt",
        "episode_00005.pt",
    ]
    rows = finished.rows()
    assert [int(r["episode"]) for r in rows] == list(range(6))
    for r in rows:
        assert int(r["length"]) == int(r["agent_steps"]) + int(r["follower_steps"])
        assert int(r["follower_steps"]) > 0  # TCB: the wall-follower drove the stem
    assert finished.experiment().episodes == 6
    assert len(finished.episode_logs()) == 6


def test_same_seed_same_training_curve(finished: Run, tmp_path) -> None:
    again = train(finished.experiment(), tmp_path / "b", progress=False, record="none")
    assert rows_without_time(again) == rows_without_time(finished)
    other = train(
        load_experiment("tcb_dqn_procedural", [*QUICK, "seed=5"]),
        tmp_path / "c",
        progress=False,
        record="none",
    )
    assert rows_without_time(other) != rows_without_time(finished)


def test_interrupted_run_resumes_identically(finished: Run, tmp_path, monkeypatch) -> None:
    real = train_mod.run_episode

    def dies_at_4(env, agent, cfg, episode, *a, **k):
        if episode == 4:
            raise KeyboardInterrupt
        return real(env, agent, cfg, episode, *a, **k)

    monkeypatch.setattr(train_mod, "run_episode", dies_at_4)
    root = tmp_path / "interrupted"
    with pytest.raises(KeyboardInterrupt):
        train(finished.experiment(), root, progress=False)
    run = Run(root)
    assert len(run.rows()) == 4  # episodes 0-3 written, checkpoint after episode 2
    from lhd_mujoco.recording.playback import check_recording

    assert check_recording(run.recording) > 0  # the interrupted recording is readable
    monkeypatch.setattr(train_mod, "run_episode", real)
    train(None, root, resume=True, progress=False)
    assert rows_without_time(run) == rows_without_time(finished)
    assert (root / "training_from_00003.rrd").is_file()
    a, _ = load_policy(finished.policy)
    b, _ = load_policy(run.policy)
    for pa, pb in zip(a.state_dict().values(), b.state_dict().values(), strict=True):
        assert torch.equal(pa, pb)


def test_policy_exports_match(finished: Run) -> None:
    import onnxruntime as ort

    q, meta = load_policy(finished.policy)
    assert meta["observation_names"] == [
        "speed",
        "articulation",
        "d_left",
        "d_right",
        "distance_to_goal",
    ]
    assert meta["action_names"] == ["decrease", "increase"]
    states = (
        np.random.default_rng(0)
        .uniform([0, -0.6, 1, 1, 0], [1.7, 0.6, 4, 4, 40], size=(16, 5))
        .astype(np.float32)
    )
    with torch.no_grad():
        expected = q(torch.as_tensor(states)).numpy()
    session = ort.InferenceSession(str(finished.onnx))
    got = session.run(["q_values"], {"state": states})[0]
    np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-5)


def test_recording_matches_the_episode_logs(finished: Run) -> None:
    import rerun.chunk as rc

    axle, reward = [], []
    for chunk in rc.RrdReader(str(finished.recording)).stream():
        batch = chunk.to_record_batch()
        if chunk.entity_path == "/world/lhd/front_axle":
            order = batch.column("decision").to_pylist()
            pts = batch.column("Points3D:positions").to_pylist()
            axle += list(zip(order, pts, strict=True))
        elif chunk.entity_path == "/plots/reward":
            order = batch.column("decision").to_pylist()
            reward += list(
                zip(order, [v[0] for v in batch.column("Scalars:scalars").to_pylist()], strict=True)
            )
    steps = [s for log in finished.episode_logs() for s in log.steps]
    assert len(axle) == len(steps) == len(reward)
    axle.sort(key=lambda t: t[0])
    reward.sort(key=lambda t: t[0])
    recorded = np.array([p[0][:2] for _, p in axle])
    np.testing.assert_allclose(recorded, [s.front_axle for s in steps], atol=1e-4)
    np.testing.assert_allclose([r for _, r in reward], [s.reward for s in steps], atol=1e-5)


def test_evaluate_reports_like_the_papers_tables(finished: Run) -> None:
    report = evaluate(finished.root, episodes=3, record=False, progress=False)
    s = report.summary
    assert s["episodes"] == 3 and 0.0 <= s["success_rate"] <= 1.0
    assert s["success_rate"] + s["crash_rate"] <= 1.0 + 1e-9
    for e in report.episodes:
        assert set(e["actions"]) <= {"decrease", "increase"}
        assert len(e["actions"]) == e["agent_steps"]
        assert e["path_length"] > 20.0  # the follower drove the 30 m stem at least
        assert e["success"] == (not math.isnan(e["time_to_goal"]))
    table = report.table()
    assert table.count("\n") == 3 + 1 and "score" in table
    assert (finished.root / "eval" / "eval.json").is_file()


def test_articulation_reversals_counts_direction_changes() -> None:
    r = math.radians
    assert articulation_reversals([0, r(10), r(20), r(10), r(-5), r(0), r(0)]) == 2
    assert articulation_reversals([0, r(5), r(10), r(38)]) == 0
    assert articulation_reversals([0, r(0.5), r(-0.5), r(0.3)]) == 0  # jitter is not steering


def test_cli_train_and_bad_input(tmp_path, capsys) -> None:
    out = tmp_path / "cli"
    code = lhd(
        [
            "train",
            "--config",
            "tcb_dqn_procedural",
            "episodes=2",
            "--out",
            str(out),
            "--rerun",
            "none",
        ]
    )
    assert code == 0 and len(Run(out).rows()) == 2
    assert lhd(["train", "--config", "tcb_dqn_procedural", "episodes=2", "--out", str(out)]) == 2
    assert "already there" in capsys.readouterr().err
    assert (
        lhd(
            ["train", "--config", "tcb_dqn_procedural", "dqn.hiden=3", "--out", str(tmp_path / "x")]
        )
        == 2
    )
    assert "unknown key" in capsys.readouterr().err
    assert lhd(["train", "--config", str(tmp_path / "nope.toml")]) == 2
    assert "no such file" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_evaluate_on_another_machine_class(finished: Run) -> None:
    """``lhd eval RUN --machine NAME``: the policy drives the 3-t class (its frames are
    shorter: the front axle is nearer the hinge), written to ``eval_lhd_3t/``."""
    from lhd_mujoco.machine.presets import machine

    report = evaluate(finished.root, episodes=1, record=False, progress=False, machine="lhd_3t")
    assert report.summary["episodes"] == 1
    assert (finished.root / "eval_lhd_3t" / "eval.json").is_file()
    assert machine("lhd_3t").front_axle_to_joint < finished.experiment().env.lhd.front_axle_to_joint
    with pytest.raises(ValueError, match="unknown machine 'lhd_9t'"):
        evaluate(finished.root, episodes=1, record=False, progress=False, machine="lhd_9t")


def test_evaluate_on_a_folder_of_routes(finished: Run, tmp_path) -> None:
    """``lhd eval RUN --scenario FOLDER``: every route of a route set in turn, ``episodes``
    each, reported per route, written to ``eval_<folder>/``."""
    routes = tmp_path / "box_routes"
    routes.mkdir()
    base = (Path(__file__).parents[1] / "configs/scenarios/procedural_crossing.toml").read_text()
    for i, y in enumerate((0.0, 0.4)):
        text = base.replace("description = ", f'description = "start y {y}" #', 1)
        (routes / f"r{i}.toml").write_text(
            text.replace("start = { xy = [9.0, 0.0]", f"start = {{ xy = [9.0, {y}]")
        )
    report = evaluate(finished.root, episodes=2, record=False, progress=False, scenario=str(routes))
    assert [e["route"] for e in report.episodes] == ["start y 0.0", "start y 0.4"] * 2
    s = report.summary
    assert s["episodes"] == 4 and s["routes"] == 2
    assert s["routes_at_goal"] == sum(all(v) for v in report.by_route().values())
    assert "routes at the goal" in "\n".join(report.lines())
    assert (finished.root / "eval_box_routes" / "eval.json").is_file()


def test_evaluate_on_the_unseen_routes_of_a_folder(tmp_path) -> None:
    """``lhd eval RUN --scenario FOLDER --unseen``: only the routes of the folder the run did
    not train on, written to ``eval_<folder>_unseen/``; a folder it trained on in full, or
    ``--unseen`` without a folder, is refused."""
    routes = tmp_path / "box_routes"
    routes.mkdir()
    base = (Path(__file__).parents[1] / "configs/scenarios/procedural_crossing.toml").read_text()
    for i, y in enumerate((0.0, 0.4, -0.4)):
        text = base.replace("description = ", f'description = "start y {y}" #', 1)
        (routes / f"r{i}.toml").write_text(
            text.replace("start = { xy = [9.0, 0.0]", f"start = {{ xy = [9.0, {y}]")
        )
    trained = [str(routes / "r0.toml"), str(routes / "r2.toml")]
    cfg = load_experiment("tcb_dqn_procedural", [*QUICK, f"env.routes={trained!r}"])
    run = train(cfg, tmp_path / "run", progress=False)
    report = evaluate(run.root, record=False, progress=False, scenario=str(routes), unseen=True)
    assert [e["route"] for e in report.episodes] == ["start y 0.4"]
    assert report.folder == run.root / "eval_box_routes_unseen"
    assert (report.folder / "eval.json").is_file()
    # under other environment settings than the run's: the folder says which
    moved = ("start_noise=0.3", "radar.noise=0.02")
    noisy = evaluate(run.root, record=False, progress=False, scenario=str(routes), unseen=True,
                     env_overrides=moved)  # fmt: skip
    assert noisy.folder == run.root / "eval_box_routes_unseen_start_noise=0.3_radar.noise=0.02"
    assert noisy.episodes[0]["route"] == "start y 0.4"
    assert noisy.episodes[0]["progress"] != report.episodes[0]["progress"]  # it starts elsewhere
    # the command line: the overrides after the options, as the README writes them
    argv = ["eval", str(run.root), "--scenario", str(routes), "--unseen", "--no-record", *moved]
    assert lhd(argv) == 0
    assert (
        json.loads((noisy.folder / "eval.json").read_text())["episodes"][0]["progress"]
        == (noisy.episodes[0]["progress"])
    )
    with pytest.raises(SystemExit):  # argparse: not KEY=VALUE
        lhd(["eval", str(run.root), "--scenario", str(routes), "stray"])
    with pytest.raises(ValueError, match="evaluation overrides"):
        evaluate(run.root, record=False, progress=False, env_overrides=("start_nois=0",))
    seen = tmp_path / "seen"
    seen.mkdir()
    (seen / "r0.toml").write_text((routes / "r0.toml").read_text())
    with pytest.raises(ValueError, match="trained on every route here"):
        evaluate(run.root, record=False, progress=False, scenario=str(seen), unseen=True)
    with pytest.raises(ValueError, match="give a folder of routes"):
        evaluate(run.root, record=False, progress=False, unseen=True)


def test_demonstrations_fill_the_memory_before_training(tmp_path) -> None:
    """``demo_episodes``: episodes of the scripted route agent fill the replay memory before
    the first training episode, as transitions of the learner's own kind, without touching
    its exploration schedule; seeded from the run's seed, so the same seed gives the same
    curve; a run without a route action set is refused."""
    from lhd_mujoco.envs.make import make_env
    from lhd_mujoco.learning.demonstrations import fill_memory
    from lhd_mujoco.learning.dqn import DQNAgent
    from lhd_mujoco.learning.workers import EnvSpec

    crossing = str(Path(__file__).parents[1] / "configs/scenarios/procedural_crossing.toml")
    route = [*QUICK, "env.action_set='tcb_route_track'", f"env.routes={[crossing]!r}"]
    cfg = load_experiment("tcb_dqn_procedural", [*route, "demo_episodes=2"])
    env = make_env(cfg.env, cfg.algorithm)
    spec = EnvSpec.of(env)
    agent = DQNAgent(spec.n_inputs, spec.n_actions, cfg.dqn, cfg.seed, spec.observation_scale)
    goals, stored = fill_memory(env, agent, [11, 12])
    assert goals == 2  # pure pursuit's decisions drive the box crossing's route
    m = agent.memory
    assert m.size == stored > 2 and agent.decisions == 0
    assert set(m.a[: m.size]) <= {0, 1, 2} and m.done[: m.size].sum() == 2  # two episodes end
    a = train(cfg, tmp_path / "a", progress=False)
    b = train(cfg, tmp_path / "b", progress=False)
    assert rows_without_time(a) == rows_without_time(b)
    plain = train(load_experiment("tcb_dqn_procedural", route), tmp_path / "c", progress=False)
    assert [r["loss"] for r in rows_without_time(plain)] != [
        r["loss"] for r in rows_without_time(a)
    ]
    refused = load_experiment("tcb_dqn_procedural", [*QUICK, "demo_episodes=2"])
    with pytest.raises(ValueError, match="demo_episodes needs a route action set"):
        train(refused, tmp_path / "d", progress=False)


def test_dqfd_keeps_the_scripted_episodes_that_reach_the_goal(tmp_path) -> None:
    """``dqn.demo_fraction``: the scripted episodes that reached the goal, and only those,
    become the run's demonstration memory, kept in its checkpoints; the same seed gives the
    same curve; DQfD without demonstrations, or with prioritised replay, is refused."""
    from lhd_mujoco.envs.make import make_env
    from lhd_mujoco.learning.demonstrations import fill_memory
    from lhd_mujoco.learning.dqn import DQNAgent
    from lhd_mujoco.learning.workers import EnvSpec

    crossing = str(Path(__file__).parents[1] / "configs/scenarios/procedural_crossing.toml")
    route = [*QUICK, "env.action_set='tcb_route_track'", f"env.routes={[crossing]!r}"]
    dqfd = [*route, "demo_episodes=2", "dqn.demo_fraction=0.25", "dqn.demo_pretrain=10"]
    cfg = load_experiment("tcb_dqn_procedural", dqfd)
    env = make_env(cfg.env, cfg.algorithm)
    spec = EnvSpec.of(env)
    agent = DQNAgent(spec.n_inputs, spec.n_actions, cfg.dqn, cfg.seed, spec.observation_scale)
    # a start that crashes at once (turned onto the wall), then one from the route's start
    crash = load_experiment("tcb_dqn_procedural", [*dqfd, "env.start_yaw_noise=80"])
    crash_env = make_env(crash.env, crash.algorithm)
    with pytest.raises(ValueError, match="none of the 1 scripted episodes reached the goal"):
        fill_memory(crash_env, agent, [3])
    assert agent.demos is None and agent.memory.size == 0
    goals, stored = fill_memory(env, agent, [11])
    assert goals == 1 and agent.demos is not None and agent.demos.size == stored > 1
    assert agent.memory.size == 0 and agent.learn_steps == 10
    assert agent.demos.done[:stored].sum() == 1  # one episode, ending at the goal
    a = train(cfg, tmp_path / "a", progress=False)
    b = train(cfg, tmp_path / "b", progress=False)
    assert rows_without_time(a) == rows_without_time(b)
    last = torch.load(sorted(a.checkpoints.glob("*.pt"))[-1])
    assert last["agent"]["demos"]["size"] > 1
    for extra, message in (
        (["dqn.demo_fraction=0.25"], "needs demo_episodes > 0 or dqn.self_imitation"),
        (["dqn.self_imitation=100"], "self_imitation needs dqn.demo_fraction"),
        (["dqn.self_imitation=-1", "dqn.demo_fraction=0.25"], "must be >= 0"),
        (["demo_episodes=2", "dqn.demo_fraction=0.25", "dqn.priority=0.6"], "do not go together"),
        (["dqn.explore_hold=1"], "explore_hold must be 0"),
        (["dqn.explore_hold=2", "dqn.explore_hold_max=0"], "explore_hold_max >= 1"),
        (["dqn.n_step=0"], "n_step must be >= 1"),
    ):
        with pytest.raises(ValueError, match=message):
            train(load_experiment("tcb_dqn_procedural", [*route, *extra]), tmp_path / "x")


@pytest.mark.parametrize("workers", [1, 2])
def test_self_imitation_keeps_the_training_episodes_that_reach_the_goal(tmp_path, workers):
    """``dqn.self_imitation`` on the intersection (the paper's TCB-DQN, 16 episodes): the
    demonstration memory in the last checkpoint holds the transitions of the training
    episodes that reached the goal and no others (one process, and rounds of two workers);
    the same seed gives the same curve."""
    over = ["episodes=16", "checkpoint_every=8", f"workers={workers}", "record=none"]
    over += ["dqn.self_imitation=1000", "dqn.demo_fraction=0.25"]
    cfg = load_experiment("tcb_dqn_intersection", over)
    a = train(cfg, tmp_path / "a", progress=False)
    rows = a.rows()
    goals = [r for r in rows if int(r["success"])]
    assert 0 < len(goals) < len(rows)
    last = torch.load(sorted(a.checkpoints.glob("*.pt"))[-1])
    assert last["agent"]["demos"]["size"] == sum(int(r["agent_steps"]) for r in goals)
    assert rows_without_time(train(cfg, tmp_path / "b", progress=False)) == rows_without_time(a)


@pytest.mark.parametrize("workers", [1, 2])
def test_extended_exploration_trains_deterministically(tmp_path, workers) -> None:
    """``dqn.explore_hold`` (ez-greedy): the same seed and worker count give the same curve,
    and the holds change what the agent does (the run is not the plain epsilon-greedy one)."""
    base = ["episodes=4", "dqn.learn_start=8", "dqn.batch_size=8", f"workers={workers}"]
    held = [*base, "dqn.explore_hold=2", "dqn.explore_hold_max=8"]
    a, b, plain = (
        train(load_experiment("dqn_straight", over), tmp_path / name, progress=False, record="none")
        for name, over in (("a", held), ("b", held), ("plain", base))
    )
    assert rows_without_time(a) == rows_without_time(b)
    assert [log.actions for log in a.episode_logs()] != [
        log.actions for log in plain.episode_logs()
    ]


@pytest.mark.parametrize("workers", [1, 2])
def test_n_step_returns_store_every_decision_once(tmp_path, workers) -> None:
    """``dqn.n_step``: every agent decision of every episode goes into the memory once (the
    episodes' tails too, whether they end at a wall or run out of time), the same seed and
    worker count give the same curve, and the run learns differently from one-step TD."""
    base = ["episodes=10", "dqn.learn_start=8", "dqn.batch_size=8", "dqn.memory=5000"]
    base += [f"workers={workers}", "checkpoint_every=10", "env.scenario.max_steps=4"]
    multi = [*base, "dqn.n_step=4"]
    a, b, plain = (
        train(load_experiment("dqn_straight", over), tmp_path / name, progress=False, record="none")
        for name, over in (("a", multi), ("b", multi), ("plain", base))
    )
    assert rows_without_time(a) == rows_without_time(b)
    rows = a.rows()
    assert {int(r["crash"]) for r in rows} == {0, 1}  # both kinds of episode end
    last = torch.load(sorted(a.checkpoints.glob("*.pt"))[-1])
    assert last["agent"]["memory"]["size"] == sum(int(r["agent_steps"]) for r in rows)
    steps = last["agent"]["memory"]["k"][: last["agent"]["memory"]["size"]]
    assert steps.max() == 4 and steps.min() == 1  # n decisions of one step each; tails fewer
    assert rows_without_time(a) != rows_without_time(plain)


def test_evaluate_runs_together_decides_by_their_mean_q(finished: Run, tmp_path) -> None:
    """``lhd eval RUN --with OTHER``: the runs' Q-networks decide together (the greedy action
    of their mean Q-values), written to ``eval_..._with_<other>/``; a run of other states or
    actions is refused."""
    from lhd_mujoco.learning.evaluate import mean_q

    other = train(
        load_experiment("tcb_dqn_procedural", [*QUICK, "seed=1"]), tmp_path / "b", progress=False
    )
    q_a, _ = load_policy(finished.policy)
    q_b, _ = load_policy(other.policy)
    obs = np.random.default_rng(0).normal(size=(5, q_a.hidden.in_features)).astype(np.float32)
    with torch.no_grad():  # one state at a time, as the greedy policy asks
        a, b = ([net(torch.as_tensor(o)[None])[0].numpy() for o in obs] for net in (q_a, q_b))
    assert not np.allclose(a, b)  # two seeds, two networks
    for i, o in enumerate(obs):
        np.testing.assert_allclose(mean_q([q_a, q_b], o), (a[i] + b[i]) / 2, rtol=1e-6)
        np.testing.assert_array_equal(mean_q([q_a], o), a[i])
    alone = evaluate(finished.root, episodes=2, record=False, progress=False)
    twice = evaluate(
        finished.root, episodes=2, record=False, progress=False, with_runs=(finished.root,)
    )
    assert twice.folder == finished.root / "eval_with_a"
    assert [e["actions"] for e in twice.episodes] == [e["actions"] for e in alone.episodes]
    both = evaluate(
        finished.root, episodes=2, record=False, progress=False, with_runs=(other.root,)
    )
    assert both.folder == finished.root / "eval_with_b" and (both.folder / "eval.json").is_file()
    assert (
        lhd(
            [
                "eval",
                str(finished.root),
                "--episodes",
                "1",
                "--no-record",
                "--with",
                str(other.root),
            ]
        )
        == 0
    )
    pure = train(load_experiment("dqn_straight", [*QUICK]), tmp_path / "pure", progress=False)
    with pytest.raises(ValueError, match="differ from the evaluated run"):
        evaluate(finished.root, episodes=1, record=False, progress=False, with_runs=(pure.root,))
    with pytest.raises(FileNotFoundError, match=r"no policy\.pt"):
        evaluate(finished.root, episodes=1, record=False, progress=False, with_runs=(tmp_path,))
