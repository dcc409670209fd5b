"""DQN (Mnih et al.) as the paper used it: a one-hidden-layer Q-network, a replay memory, a
target network and epsilon-greedy exploration. One readable file, CleanRL style.

For TCB-DQN the transitions are semi-Markov: each stores the number of environment steps ``k``
it spanned, and the TD target discounts the bootstrap by ``gamma ** k``. Multi-step returns
(``DQNCfg.n_step``) use the same field: n decisions summed into one transition span the sum of
their steps.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from torch import nn

from lhd_mujoco.config import DQNCfg
from lhd_mujoco.learning.workers import Explorer, epsilon_at


class QNetwork(nn.Module):
    """state -> Q-value of each action: input scaling, one hidden ReLU layer, linear output."""

    def __init__(self, n_inputs: int, n_actions: int, hidden: int, scale: np.ndarray | None = None):
        super().__init__()
        scale = np.ones(n_inputs, dtype=np.float32) if scale is None else scale.astype(np.float32)
        self.register_buffer("inv_scale", torch.as_tensor(1.0 / scale))
        self.hidden = nn.Linear(n_inputs, hidden)
        self.out = nn.Linear(hidden, n_actions)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        return self.out(torch.relu(self.hidden(state * self.inv_scale)))


#: Added to a transition's |TD error| for its priority (so every transition can be drawn again).
PRIORITY_EPS = 0.01


class ReplayMemory:
    """A ring buffer of (s, a, r, s', done, k) transitions with a seeded sampler, uniform or
    prioritised by each transition's last TD error (``DQNCfg.priority``)."""

    def __init__(self, capacity: int, n_inputs: int) -> None:
        self.capacity = capacity
        self.s = np.zeros((capacity, n_inputs), dtype=np.float32)
        self.a = np.zeros(capacity, dtype=np.int64)
        self.r = np.zeros(capacity, dtype=np.float32)
        self.s2 = np.zeros((capacity, n_inputs), dtype=np.float32)
        self.done = np.zeros(capacity, dtype=np.float32)
        self.k = np.ones(capacity, dtype=np.float32)
        self.prio = np.zeros(capacity, dtype=np.float64)
        self.max_prio = 1.0
        self.size = 0
        self.pos = 0

    def add(self, s, a: int, r: float, s2, done: bool, k: int = 1) -> None:
        i = self.pos
        self.s[i], self.a[i], self.r[i], self.s2[i] = s, a, r, s2
        self.done[i], self.k[i] = float(done), float(k)
        self.prio[i] = self.max_prio
        self.pos = (self.pos + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, rng: np.random.Generator, n: int) -> tuple[torch.Tensor, ...]:
        """``n`` transitions drawn uniformly (with replacement)."""
        return self._batch(rng.integers(0, self.size, size=n))

    def sample_prioritised(
        self, rng: np.random.Generator, n: int, alpha: float, beta: float
    ) -> tuple[np.ndarray, torch.Tensor, tuple[torch.Tensor, ...]]:
        """``n`` transitions drawn in proportion to their priority ** ``alpha``: their
        indices, their importance weights (N P(i)) ** -``beta`` over the largest, the batch."""
        p = self.prio[: self.size] ** alpha
        p /= p.sum()
        idx = rng.choice(self.size, size=n, p=p)
        w = (self.size * p[idx]) ** -beta
        return idx, torch.as_tensor(w / w.max(), dtype=torch.float32), self._batch(idx)

    def update_priorities(self, idx: np.ndarray, td_error: np.ndarray) -> None:
        prio = np.abs(td_error).astype(np.float64) + PRIORITY_EPS
        self.prio[idx] = prio
        self.max_prio = max(self.max_prio, float(prio.max()))

    def _batch(self, idx: np.ndarray) -> tuple[torch.Tensor, ...]:
        return tuple(
            torch.as_tensor(x[idx]) for x in (self.s, self.a, self.r, self.s2, self.done, self.k)
        )

    FIELDS = ("s", "a", "r", "s2", "done", "k", "prio")

    def state_dict(self) -> dict:
        """Tensors and numbers only, so ``torch.load(weights_only=True)`` reads it back."""
        state = {key: torch.from_numpy(getattr(self, key).copy()) for key in self.FIELDS}
        return {**state, "size": self.size, "pos": self.pos, "max_prio": self.max_prio}

    def load_state_dict(self, state: dict) -> None:
        for key in self.FIELDS:
            if key in state:  # checkpoints before prioritised replay hold no priorities
                getattr(self, key)[:] = state[key].numpy()
        self.size, self.pos = int(state["size"]), int(state["pos"])
        self.max_prio = float(state.get("max_prio", 1.0))


@dataclasses.dataclass
class LearnStats:
    loss: float
    q_mean: float


class DQNAgent:
    """The learner: acts epsilon-greedily, stores transitions and learns from the memory."""

    def __init__(
        self, n_inputs: int, n_actions: int, cfg: DQNCfg, seed: int, scale: np.ndarray | None
    ) -> None:
        self.cfg, self.n_actions = cfg, n_actions
        torch.manual_seed(seed)
        self.rng = np.random.default_rng(seed)
        self.explorer = Explorer(cfg, self.rng)
        self.q = QNetwork(n_inputs, n_actions, cfg.hidden, scale if cfg.scale_inputs else None)
        self.target = QNetwork(n_inputs, n_actions, cfg.hidden, scale if cfg.scale_inputs else None)
        self.target.load_state_dict(self.q.state_dict())
        self.optimizer = torch.optim.Adam(self.q.parameters(), lr=cfg.learning_rate)
        self.memory = ReplayMemory(cfg.memory, n_inputs)
        self.n_inputs = n_inputs
        #: DQfD's demonstrations (``DQNCfg.demo_fraction``), kept for the whole run
        self.demos: ReplayMemory | None = None
        self.decisions = 0
        self.learn_steps = 0
        #: the episode's last decisions not yet in the memory (``DQNCfg.n_step`` > 1)
        self._pending: list[tuple] = []

    @property
    def epsilon(self) -> float:
        return epsilon_at(self.cfg, self.decisions)

    def actor_weights(self) -> dict[str, np.ndarray]:
        """The Q-network's parameters as numpy arrays (for :class:`workers.Actor`)."""
        return {k: v.detach().numpy().copy() for k, v in self.q.state_dict().items()}

    def ingest(self, transitions) -> tuple[list[float], list[float]]:
        """Store and learn from an episode acted elsewhere (a worker), transition by transition
        as :meth:`act` and :meth:`observe` would have: the losses and mean Q of its updates."""
        losses, qs = [], []
        for s, a, r, s2, done, k in zip(*transitions, strict=True):
            self.decisions += 1
            stats = self.observe(s, a, r, s2, done, k)
            if stats is not None:
                losses.append(stats.loss)
                qs.append(stats.q_mean)
        self.end_episode()
        return losses, qs

    @torch.no_grad()
    def q_values(self, state: np.ndarray) -> np.ndarray:
        return self.q(torch.as_tensor(state, dtype=torch.float32)[None])[0].numpy()

    def act(self, state: np.ndarray, greedy: bool = False) -> tuple[int, np.ndarray]:
        """An action (epsilon-greedy unless ``greedy``) and the Q-values of ``state``."""
        q = self.q_values(state)
        if greedy:
            return int(np.argmax(q)), q
        action = self.explorer.choose(q, self.epsilon)
        self.decisions += 1
        return action, q

    def store_demonstrations(self, transitions: list[tuple]) -> None:
        """(s, a, r, s', done, k) transitions of a scripted driver. With
        ``DQNCfg.demo_fraction`` > 0 they become the run's demonstration memory (DQfD) and the
        network pre-trains on them for ``demo_pretrain`` steps; else they go into the replay
        memory as the learner's own."""
        if self.cfg.demo_fraction <= 0:
            for t in transitions:
                self.memory.add(*t)
            return
        if not transitions:
            raise ValueError("DQfD (dqn.demo_fraction > 0) needs at least one demonstration")
        self.demos = ReplayMemory(self.cfg.self_imitation or len(transitions), self.n_inputs)
        for t in transitions:
            self.demos.add(*t)
        for _ in range(self.cfg.demo_pretrain):
            self.learn(demos_only=True)

    def imitate(self, transitions) -> None:
        """(s, a, r, s', done, k) columns of one of the learner's own episodes that reached
        the goal: into the demonstration memory (``DQNCfg.self_imitation``; no-op without)."""
        if self.cfg.self_imitation <= 0:
            return
        if self.demos is None:
            self.demos = ReplayMemory(self.cfg.self_imitation, self.n_inputs)
        for t in zip(*transitions, strict=True):
            self.demos.add(*t)

    def observe(self, s, a: int, r: float, s2, done: bool, k: int = 1) -> LearnStats | None:
        """Store a transition (with ``n_step`` > 1: the n-step one it completes) and learn if
        it is time to. Call :meth:`end_episode` when an episode ends, also by truncation."""
        c = self.cfg
        if c.n_step <= 1:
            self.memory.add(s, a, r, s2, done, k)
        else:
            self._pending.append((s, a, r, s2, done, k))
            if done:
                self.end_episode()
            elif len(self._pending) == c.n_step:
                self._store_pending()
        if self.memory.size < max(c.learn_start, c.batch_size) or self.decisions % c.learn_every:
            return None
        return self.learn()

    def end_episode(self) -> None:
        """Store the episode's pending n-step transitions, each summing what is left of it
        (bootstrapping from its last state unless that ended the episode)."""
        while self._pending:
            self._store_pending()

    def _store_pending(self) -> None:
        """The oldest pending decision as one transition over all pending decisions."""
        s, a = self._pending[0][:2]
        ret, steps = 0.0, 0
        for _, _, r, _, _, k in self._pending:
            ret += self.cfg.gamma**steps * r
            steps += k
        _, _, _, s2, done, _ = self._pending[-1]
        self.memory.add(s, a, ret, s2, done, steps)
        self._pending.pop(0)

    def learn(self, demos_only: bool = False) -> LearnStats:
        """One gradient step on a batch of the replay memory (and, with DQfD, of the
        demonstrations: the last ``n_demo`` rows of the batch; all of it if ``demos_only``)."""
        c = self.cfg
        n_demo = 0
        if self.demos is not None:
            n_demo = c.batch_size if demos_only else round(c.batch_size * c.demo_fraction)
        if c.priority > 0:
            idx, weight, batch = self.memory.sample_prioritised(
                self.rng, c.batch_size, c.priority, c.priority_beta
            )
        elif n_demo:
            own = self.memory.sample(self.rng, c.batch_size - n_demo)
            demo = self.demos.sample(self.rng, n_demo)
            batch = tuple(torch.cat(pair) for pair in zip(own, demo, strict=True))
        else:
            batch = self.memory.sample(self.rng, c.batch_size)
        s, a, r, s2, done, k = batch
        with torch.no_grad():
            if c.double:
                pick = self.q(s2).argmax(dim=1, keepdim=True)
                bootstrap = self.target(s2).gather(1, pick)[:, 0]
            else:
                bootstrap = self.target(s2).max(dim=1).values
            target = r + (c.gamma**k) * (1.0 - done) * bootstrap
        q_all = self.q(s)
        q_sa = q_all.gather(1, a[:, None])[:, 0]
        fn = nn.functional.smooth_l1_loss if c.loss == "huber" else nn.functional.mse_loss
        if c.priority > 0:
            loss = (weight * fn(q_sa, target, reduction="none")).mean()
            self.memory.update_priorities(idx, (target - q_sa).detach().numpy())
        else:
            loss = fn(q_sa, target)
        if n_demo:  # DQfD's large-margin loss: the scripted action above the others
            q_demo, a_demo = q_all[-n_demo:], a[-n_demo:, None]
            margin = torch.full_like(q_demo, c.demo_margin).scatter_(1, a_demo, 0.0)
            above = (q_demo + margin).max(dim=1).values - q_demo.gather(1, a_demo)[:, 0]
            loss = loss + c.demo_weight * above.mean()
        self.optimizer.zero_grad()
        loss.backward()
        if c.grad_clip > 0:
            nn.utils.clip_grad_norm_(self.q.parameters(), c.grad_clip)
        self.optimizer.step()
        self.learn_steps += 1
        if self.learn_steps % c.target_update == 0:
            self.target.load_state_dict(self.q.state_dict())
        return LearnStats(float(loss.detach()), float(q_sa.detach().mean()))

    # --- checkpoints ----------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {
            "q": self.q.state_dict(),
            "target": self.target.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "memory": self.memory.state_dict(),
            **({"demos": self.demos.state_dict()} if self.demos is not None else {}),
            "rng": self.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "decisions": self.decisions,
            "learn_steps": self.learn_steps,
        }

    def load_state_dict(self, state: dict) -> None:
        self.q.load_state_dict(state["q"])
        self.target.load_state_dict(state["target"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.memory.load_state_dict(state["memory"])
        if "demos" in state:
            self.demos = ReplayMemory(len(state["demos"]["a"]), self.n_inputs)
            self.demos.load_state_dict(state["demos"])
        self.rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        self.decisions = int(state["decisions"])
        self.learn_steps = int(state["learn_steps"])
