"""The DQN learner's replay memory: uniform and prioritised sampling, priorities after
learning, DQfD's demonstration memory and large-margin loss, checkpoints of them, and
multi-step returns."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from lhd_mujoco.config import DQNCfg
from lhd_mujoco.learning.dqn import PRIORITY_EPS, DQNAgent, ReplayMemory
from lhd_mujoco.learning.workers import Explorer


def filled(n: int) -> ReplayMemory:
    mem = ReplayMemory(n, 2)
    for i in range(n):
        mem.add(np.array([i, 0.0]), 0, 0.0, np.array([i, 1.0]), False)
    return mem


def test_prioritised_draws_follow_the_priorities_and_weigh_them_back() -> None:
    mem = filled(4)
    mem.update_priorities(np.arange(4), np.array([1.0, 1.0, 1.0, 7.0]) - PRIORITY_EPS)
    assert mem.max_prio == pytest.approx(7.0)
    rng = np.random.default_rng(0)
    idx, w, batch = mem.sample_prioritised(rng, 20_000, alpha=1.0, beta=0.5)
    share = np.bincount(idx, minlength=4) / len(idx)
    np.testing.assert_allclose(share, [0.1, 0.1, 0.1, 0.7], atol=0.01)
    # (N P(i)) ** -beta over the largest: the rare ones weigh 1, the frequent one less
    expected = {0: 1.0, 3: (4 * 0.7) ** -0.5 / (4 * 0.1) ** -0.5}
    for i, value in expected.items():
        assert float(w[idx == i][0]) == pytest.approx(value, rel=1e-5)
    np.testing.assert_array_equal(batch[0].numpy()[:, 0], idx)  # the batch is those rows
    # alpha 0: every transition as likely as any other, whatever its priority
    idx0, w0, _ = mem.sample_prioritised(rng, 20_000, alpha=0.0, beta=0.5)
    np.testing.assert_allclose(np.bincount(idx0) / len(idx0), 0.25, atol=0.01)
    assert torch.all(w0 == 1.0)


def test_a_new_transition_gets_the_largest_priority_so_far() -> None:
    mem = filled(3)
    mem.update_priorities(np.array([1]), np.array([-5.0]))
    mem.add(np.zeros(2), 1, 1.0, np.zeros(2), True)  # overwrites slot 0 (ring)
    assert mem.prio[0] == pytest.approx(5.0 + PRIORITY_EPS) == mem.prio[1]


def learn_steps_to_value(priority: float) -> int:
    """Learning steps until the one rewarding transition among 500 is valued within 1 of its
    reward (10, terminal), with a learner that draws uniformly or by priority."""
    cfg = DQNCfg(hidden=16, batch_size=16, learning_rate=0.01, memory=500, learn_start=1,
                 priority=priority, priority_beta=0.5)  # fmt: skip
    agent = DQNAgent(2, 2, cfg, seed=0, scale=None)
    rare = np.array([1.0, 1.0], dtype=np.float32)
    for i in range(499):
        s = np.array([0.0, i / 499], dtype=np.float32)
        agent.memory.add(s, 0, 0.0, s, True)
    agent.memory.add(rare, 1, 10.0, rare, True)
    for step in range(1, 3000):
        agent.learn()
        if abs(agent.q_values(rare)[1] - 10.0) < 1.0:
            return step
    return 3000


def test_prioritised_replay_learns_the_rare_transition_sooner() -> None:
    uniform, prioritised = learn_steps_to_value(0.0), learn_steps_to_value(0.6)
    assert prioritised < uniform / 2, (prioritised, uniform)


def test_priorities_survive_a_checkpoint_and_old_checkpoints_load() -> None:
    cfg = dataclasses.replace(DQNCfg(), memory=8, learn_start=1, batch_size=4, priority=0.6)
    a = DQNAgent(2, 2, cfg, seed=1, scale=None)
    for i in range(8):
        a.observe(np.array([i, 0.0]), i % 2, float(i), np.array([i, 1.0]), i == 7)
    b = DQNAgent(2, 2, cfg, seed=2, scale=None)
    b.load_state_dict(a.state_dict())
    np.testing.assert_array_equal(a.memory.prio, b.memory.prio)
    assert b.memory.max_prio == a.memory.max_prio > 1.0
    state = a.state_dict()
    old = {k: v for k, v in state["memory"].items() if k not in ("prio", "max_prio")}
    c = DQNAgent(2, 2, cfg, seed=3, scale=None)
    c.load_state_dict({**state, "memory": old})
    np.testing.assert_array_equal(c.memory.s, a.memory.s)
    assert c.memory.max_prio == 1.0


def demonstrations(rng: np.random.Generator, n: int) -> list[tuple]:
    """Terminal transitions whose scripted action is 1 where the first state is positive and 0
    elsewhere, every reward 0: the TD loss alone has nothing to prefer either action by."""
    out = []
    for _ in range(n):
        s = rng.uniform(-1.0, 1.0, size=2).astype(np.float32)
        out.append((s, int(s[0] > 0), 0.0, s, True, 1))
    return out


def agrees(agent: DQNAgent, rng: np.random.Generator, n: int = 400) -> float:
    """The share of fresh states where the greedy action is the scripted one."""
    states = rng.uniform(-1.0, 1.0, size=(n, 2)).astype(np.float32)
    return float(np.mean([agent.act(s, greedy=True)[0] == int(s[0] > 0) for s in states]))


def dqfd(**over) -> DQNCfg:
    base = dict(hidden=16, batch_size=32, learning_rate=0.01, memory=50, learn_start=32,
                demo_fraction=0.25, demo_pretrain=400)  # fmt: skip
    return DQNCfg(**{**base, **over})


def test_dqfd_pretraining_teaches_the_scripted_actions_and_they_stay() -> None:
    """Pre-trained on demonstrations, the greedy policy takes the scripted action on states it
    never saw, by the margin; with the margin loss weighed 0 it does not. Its own transitions
    (here all with the other action, rewarded 0 as well) then overwrite the replay memory many
    times, and the demonstrations, drawn into every batch, still hold the policy."""
    rng = np.random.default_rng(0)
    demos = demonstrations(rng, 300)
    taught = DQNAgent(2, 2, dqfd(), seed=0, scale=None)
    taught.store_demonstrations(demos)
    assert taught.demos is not None and taught.demos.size == 300 and taught.memory.size == 0
    assert taught.learn_steps == 400
    assert agrees(taught, np.random.default_rng(1)) > 0.95
    q = np.array([taught.q_values(s) for s, a, *_ in demos])
    a = np.array([t[1] for t in demos])
    gap = q[np.arange(300), a] - q[np.arange(300), 1 - a]
    assert np.median(gap) > 0.5 * dqfd().demo_margin
    untaught = DQNAgent(2, 2, dqfd(demo_weight=0.0), seed=0, scale=None)
    untaught.store_demonstrations(demos)
    assert agrees(untaught, np.random.default_rng(1)) < 0.8
    for _ in range(400):  # 8 times the replay memory
        s = rng.uniform(-1.0, 1.0, size=2).astype(np.float32)
        taught.decisions += 1
        taught.observe(s, int(s[0] <= 0), 0.0, s, True)
    assert taught.demos.size == 300 and taught.memory.size == 50
    assert agrees(taught, np.random.default_rng(2)) > 0.9


def test_without_dqfd_demonstrations_go_into_the_replay_memory() -> None:
    agent = DQNAgent(2, 2, DQNCfg(memory=500), seed=0, scale=None)
    demos = demonstrations(np.random.default_rng(0), 20)
    agent.store_demonstrations(demos)
    assert agent.demos is None and agent.memory.size == 20
    np.testing.assert_array_equal(agent.memory.a[:20], [t[1] for t in demos])
    with pytest.raises(ValueError, match="at least one demonstration"):
        DQNAgent(2, 2, dqfd(), seed=0, scale=None).store_demonstrations([])


def test_demonstrations_survive_a_checkpoint() -> None:
    """A resumed DQfD run holds the same demonstrations and learns the same next step."""
    a = DQNAgent(2, 2, dqfd(demo_pretrain=5, learn_start=4), seed=1, scale=None)
    a.store_demonstrations(demonstrations(np.random.default_rng(0), 40))
    for i in range(6):
        a.observe(np.array([i, 0.0]), i % 2, float(i), np.array([i, 1.0]), i == 5)
    b = DQNAgent(2, 2, dqfd(demo_pretrain=5, learn_start=4), seed=2, scale=None)
    b.load_state_dict(a.state_dict())
    assert b.demos is not None
    np.testing.assert_array_equal(a.demos.s, b.demos.s)
    np.testing.assert_array_equal(a.demos.a, b.demos.a)
    assert a.learn().loss == b.learn().loss


def test_self_imitation_keeps_the_learners_episodes_at_the_goal_and_teaches_them() -> None:
    """``self_imitation``: nothing is kept without it; with it an episode handed to
    ``imitate`` goes into the demonstration memory, a ring of that many transitions (the
    oldest overwritten, the scripted ones first); until then the batches are all the
    learner's own, which (the other action, rewarded 0 as well) teach no action. The kept
    episodes, whose actions follow one rule, teach it on states never seen while the
    learner's own transitions fill its replay memory many times over."""
    rng = np.random.default_rng(0)
    off = DQNAgent(2, 2, DQNCfg(), seed=0, scale=None)
    off.imitate(tuple(zip(*demonstrations(rng, 5), strict=True)))
    assert off.demos is None
    agent = DQNAgent(2, 2, dqfd(self_imitation=120, demo_pretrain=0), seed=0, scale=None)
    assert agent.demos is None
    for _ in range(400):  # the learner's own: the wrong action, before any goal
        s = rng.uniform(-1.0, 1.0, size=2).astype(np.float32)
        agent.decisions += 1
        agent.observe(s, int(s[0] <= 0), 0.0, s, True)
    assert agent.demos is None and agrees(agent, np.random.default_rng(1)) < 0.8
    episodes = [demonstrations(rng, 50) for _ in range(3)]
    for ep in episodes:
        agent.imitate(tuple(zip(*ep, strict=True)))
    assert agent.demos is not None and agent.demos.size == 120 and agent.demos.capacity == 120
    kept = np.concatenate([[t[0] for t in ep] for ep in episodes])[-120:]
    np.testing.assert_array_equal(np.sort(agent.demos.s[:, 0]), np.sort(kept[:, 0]))
    for _ in range(400):
        s = rng.uniform(-1.0, 1.0, size=2).astype(np.float32)
        agent.decisions += 1
        agent.observe(s, int(s[0] <= 0), 0.0, s, True)
    assert agent.demos.size == 120 and agrees(agent, np.random.default_rng(2)) > 0.9
    scripted = DQNAgent(2, 2, dqfd(self_imitation=60, demo_pretrain=0), seed=0, scale=None)
    scripted.store_demonstrations(demonstrations(rng, 20))
    assert scripted.demos is not None and scripted.demos.capacity == 60
    scripted.imitate(tuple(zip(*demonstrations(rng, 10), strict=True)))
    assert scripted.demos.size == 30


def _plain_epsilon_greedy(rng: np.random.Generator, q: np.ndarray, epsilon: float) -> int:
    """The paper's DQN's choice, written out: a coin, then a random or the greedy action."""
    return int(rng.integers(len(q))) if rng.random() < epsilon else int(np.argmax(q))


def test_plain_exploration_draws_as_epsilon_greedy_and_holds_nothing() -> None:
    q = np.array([0.0, 2.0, 1.0, -1.0])
    explorer = Explorer(DQNCfg(), np.random.default_rng(3))
    reference = np.random.default_rng(3)
    for epsilon in np.linspace(1.0, 0.05, 200):
        assert explorer.choose(q, epsilon) == _plain_epsilon_greedy(reference, q, epsilon)
    assert explorer.left == 0


def test_extended_exploration_keeps_a_random_action_for_zeta_distributed_runs() -> None:
    """ez-greedy at epsilon 1: every decision explores, so the choices fall into runs of one
    action whose lengths are the zeta(2) draws (capped). Consecutive runs may pick the same
    action, so the runs are read from the explorer's own record of each draw."""
    cfg = DQNCfg(explore_hold=2.0, explore_hold_max=6)
    explorer = Explorer(cfg, np.random.default_rng(0))
    q = np.zeros(4)
    lengths, choices = [], []
    for _ in range(20000):
        fresh = explorer.left == 0
        choices.append(explorer.choose(q, 1.0))
        if fresh:
            lengths.append(explorer.left + 1)
        else:
            assert choices[-1] == choices[-2]  # held: the same action again
    lengths = np.array(lengths)
    assert lengths.max() == 6 and lengths.min() == 1
    # zeta(2): P(1) = 6 / pi^2 = 0.608, P(2) = 0.152; P(>= 6) = 1 - sum_{n<6} = 0.120
    p1 = 6 / np.pi**2
    assert np.mean(lengths == 1) == pytest.approx(p1, abs=0.015)
    assert np.mean(lengths == 2) == pytest.approx(p1 / 4, abs=0.015)
    tail = 1 - p1 * sum(1 / n**2 for n in range(1, 6))
    assert np.mean(lengths == 6) == pytest.approx(tail, abs=0.015)
    # a new episode drops what is held; greedy choices (epsilon 0) then follow the Q-values
    explorer.left, explorer.held = 3, 0
    explorer.new_episode()
    assert explorer.choose(np.array([0.0, 0.0, 5.0, 0.0]), 0.0) == 2


def test_a_held_action_is_kept_even_where_the_greedy_action_differs() -> None:
    explorer = Explorer(DQNCfg(explore_hold=1.5, explore_hold_max=10), np.random.default_rng(1))
    q = np.array([0.0, 0.0, 0.0, 9.0])  # greedy: action 3
    while True:  # explore until a draw that holds an action other than the greedy one
        a = explorer.choose(q, 1.0)
        if explorer.left and a != 3:
            break
        explorer.new_episode()
    held = [explorer.choose(q, 0.0) for _ in range(explorer.left)]
    assert held == [a] * len(held)
    assert explorer.choose(q, 0.0) == 3  # the hold over, greedy again


def n_step_memory(n_step: int, rewards: list[float], ks: list[int], terminated: bool):
    """The memory after one episode of ``len(rewards)`` decisions (state i = [i, 0])."""
    cfg = DQNCfg(memory=16, learn_start=10_000, gamma=0.5, n_step=n_step)
    agent = DQNAgent(2, 2, cfg, seed=0, scale=None)
    last = len(rewards) - 1
    for i, (r, k) in enumerate(zip(rewards, ks, strict=True)):
        s, s2 = np.array([i, 0.0]), np.array([i + 1, 0.0])
        agent.observe(s, i % 2, r, s2, terminated and i == last, k)
    held = agent.memory.size
    agent.end_episode()
    m = agent.memory
    return held, m.s[: m.size, 0], m.a[: m.size], m.r[: m.size], m.s2[: m.size, 0], \
        m.done[: m.size], m.k[: m.size]  # fmt: skip


def test_n_step_transitions_sum_the_discounted_rewards_and_bootstrap_n_on() -> None:
    rewards, ks = [1.0, 2.0, 4.0, 8.0, 16.0], [1, 2, 1, 1, 3]
    held, s, a, r, s2, done, k = n_step_memory(3, rewards, ks, terminated=False)
    assert held == 3  # decisions 0-2 complete their 3 steps within the episode
    np.testing.assert_array_equal(s, [0, 1, 2, 3, 4])
    np.testing.assert_array_equal(a, [0, 1, 0, 1, 0])
    # each reward discounted by gamma ** (environment steps before it); gamma = 0.5
    np.testing.assert_allclose(r, [1 + 0.5 * 2 + 0.125 * 4, 2 + 0.25 * 4 + 0.125 * 8,
                                   4 + 0.5 * 8 + 0.25 * 16, 8 + 0.5 * 16, 16])  # fmt: skip
    np.testing.assert_array_equal(s2, [3, 4, 5, 5, 5])  # truncated: the tail bootstraps
    np.testing.assert_array_equal(k, [4, 4, 5, 4, 3])
    assert not done.any()
    # terminated: the tail's transitions end the episode and do not bootstrap
    held, *_, done, _ = n_step_memory(3, rewards, ks, terminated=True)
    assert held == 5
    np.testing.assert_array_equal(done, [0, 0, 1, 1, 1])


def test_one_step_is_the_plain_transition() -> None:
    held, s, a, r, s2, done, k = n_step_memory(1, [1.0, 2.0], [1, 3], terminated=True)
    assert held == 2
    np.testing.assert_array_equal(r, [1.0, 2.0])
    np.testing.assert_array_equal(s2, [1, 2])
    np.testing.assert_array_equal(k, [1, 3])
    np.testing.assert_array_equal(done, [0, 1])
