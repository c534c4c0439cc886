"""Tabular TD control: Q-learning, SARSA, Watkins's Q(lambda) and SARSA(lambda).

Sutton & Barto (2nd ed.), sections 6.4, 6.5 and 12.7, 12.10 (1st ed. figures 7.11 and 7.14).
Q values live in a :mod:`~dexgrip.agents.tables` table (sparse by default for large spaces),
so a ``MultiDiscrete([5] * 12)`` x 49 problem costs memory only for visited states.

Order of work in one ``step(r, s', terminated, truncated)`` (current pair ``(s, a)``):

- SARSA / SARSA(lambda): choose ``a'`` epsilon-greedily from ``Q(s', .)`` (unless terminated),
  ``delta = r + gamma Q(s', a') - Q(s, a)``, update, decay traces by ``gamma lambda``.
- Q-learning / Q(lambda): ``delta = r + gamma max_b Q(s', b) - Q(s, a)``, update, then choose
  ``a'`` epsilon-greedily from the updated ``Q(s', .)``. Watkins's Q(lambda) decays the traces
  by ``gamma lambda`` if ``a'`` is greedy (ties with the maximum count as greedy) and cuts them
  to zero otherwise: the cut uses the action actually taken next.

On termination the target is ``r``; on truncation it bootstraps from ``s'``. Traces are
cleared at the end of every episode, truncated ones included.

Every agent also counts how often it took each action in each state (:meth:`TabularAgent.visits`,
a second table of the same kind): online steps, and demonstration transitions once each
(:meth:`TabularAgent.count_visit`). The counts change no action; they tell a frozen policy where
its values rest on data (``dexgrip.hierarchy.conservative``).

Eligibility traces are sparse: arrays of ``(row, action, e)`` entries. A visited pair gets
``e <- e + 1`` (accumulating), ``e <- 1`` (replacing) or ``e <- (1 - alpha) e + 1`` (dutch,
the tabular form of true-online/dutch traces, without the true-online value correction).
After every step ``e <- gamma lambda e`` and entries with ``e < trace_cutoff`` (default 1e-4,
i.e. 1e-4 of a fresh visit) are dropped, so at most ``log(cutoff) / log(gamma lambda)`` entries
are held (88 for gamma lambda = 0.9). The Q update over all entries is one vectorised numpy op.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from dexgrip.agents.base import BaseAgent
from dexgrip.agents.schedules import Schedule, check_unit_interval
from dexgrip.agents.spaces import StateIndexer
from dexgrip.agents.tables import DenseQTable, SparseQTable, make_table

__all__ = [
    "TRACE_KINDS",
    "QLambda",
    "QLearning",
    "Sarsa",
    "SarsaLambda",
    "SparseTraces",
    "TabularAgent",
    "epsilon_greedy",
    "greedy_action",
    "mark_trace",
    "td_error",
]

TRACE_KINDS = ("accumulating", "replacing", "dutch")


# --- small pure functions -------------------------------------------------------------------
def td_error(reward: float, gamma: float, next_value: float, value: float, terminal: bool) -> float:
    """``r + gamma * next_value - value``, or ``r - value`` at a terminal transition."""
    if terminal:
        return reward - value
    return reward + gamma * next_value - value


def greedy_action(q: np.ndarray, rng: np.random.Generator) -> int:
    """Index of the largest entry of ``q``; ties broken uniformly with ``rng``.

    ``rng`` is consumed only when there is a tie.
    """
    best = np.flatnonzero(q == q.max())
    if best.size == 1:
        return int(best[0])
    return int(best[rng.integers(best.size)])


def epsilon_greedy(q: np.ndarray, epsilon: float, rng: np.random.Generator) -> int:
    """A uniformly random action with probability ``epsilon``, else :func:`greedy_action`.

    Always draws one uniform number first, so the random stream does not depend on ``q``.
    """
    if rng.random() < epsilon:
        return int(rng.integers(q.size))
    return greedy_action(q, rng)


def mark_trace(e: float, kind: str, alpha: float) -> float:
    """Trace of a just-visited pair: accumulating ``e + 1``, replacing ``1``, dutch
    ``(1 - alpha) e + 1``."""
    if kind == "accumulating":
        return e + 1.0
    if kind == "replacing":
        return 1.0
    if kind == "dutch":
        return (1.0 - alpha) * e + 1.0
    raise ValueError(f"trace must be one of {TRACE_KINDS}, got {kind!r}")


class SparseTraces:
    """Eligibility traces as parallel arrays of ``(row, action, e)`` for non-negligible ``e``."""

    def __init__(self, kind: str, n_actions: int, cutoff: float = 1e-4, capacity: int = 64):
        if kind not in TRACE_KINDS:
            raise ValueError(f"trace must be one of {TRACE_KINDS}, got {kind!r}")
        if not 0.0 < cutoff < 1.0:
            raise ValueError(f"trace_cutoff must lie in (0, 1), got {cutoff!r}")
        self.kind = kind
        self.cutoff = float(cutoff)
        self._na = int(n_actions)
        self.n = 0
        self.keys = np.empty(capacity, dtype=np.int64)
        self.rows = np.empty(capacity, dtype=np.int64)
        self.actions = np.empty(capacity, dtype=np.int64)
        self.e = np.empty(capacity, dtype=np.float64)

    def __len__(self) -> int:
        return self.n

    def clear(self) -> None:
        self.n = 0

    def mark(self, row: int, action: int, alpha: float) -> None:
        """Apply the visit rule of ``kind`` to ``(row, action)``."""
        key = row * self._na + action
        n = self.n
        if n:
            hit = np.flatnonzero(self.keys[:n] == key)
            if hit.size:
                i = int(hit[0])
                self.e[i] = mark_trace(float(self.e[i]), self.kind, alpha)
                return
        if n == self.keys.size:
            self._grow()
        self.keys[n] = key
        self.rows[n] = row
        self.actions[n] = action
        self.e[n] = mark_trace(0.0, self.kind, alpha)
        self.n = n + 1

    def apply(self, table: SparseQTable | DenseQTable, step: float) -> None:
        """``Q[row, action] += step * e`` for every entry."""
        n = self.n
        if n:
            table.add(self.rows[:n], self.actions[:n], step * self.e[:n])

    def decay(self, factor: float) -> None:
        """``e <- factor * e``; drop entries below the cut-off (``factor = 0`` clears)."""
        n = self.n
        if n == 0:
            return
        if factor == 0.0:
            self.n = 0
            return
        e = self.e[:n]
        e *= factor
        keep = e >= self.cutoff
        if not keep.all():
            m = int(keep.sum())
            for arr in (self.keys, self.rows, self.actions, self.e):
                arr[:m] = arr[:n][keep]
            self.n = m

    def nbytes(self) -> int:
        return self.keys.nbytes + self.rows.nbytes + self.actions.nbytes + self.e.nbytes

    def _grow(self) -> None:
        size = 2 * self.keys.size
        for name in ("keys", "rows", "actions", "e"):
            old = getattr(self, name)
            new = np.empty(size, dtype=old.dtype)
            new[: old.size] = old
            setattr(self, name, new)


# --- agents -----------------------------------------------------------------------------------
class TabularAgent(BaseAgent):
    """Shared part of the tabular agents (see the module docstring for the update order).

    Args:
        observation_space: ``Discrete`` or ``MultiDiscrete`` (else ``TypeError``).
        action_space: ``Discrete``.
        alpha, gamma, epsilon, seed: see :class:`~dexgrip.agents.base.BaseAgent`.
        q_init: initial Q value of every pair (optimistic values encourage exploration).
        table: ``"auto"`` (dense up to 16 MiB, else sparse), ``"sparse"`` or ``"dense"``.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        *,
        alpha: float | Schedule,
        gamma: float,
        epsilon: float | Schedule,
        q_init: float = 0.0,
        seed: int | None = None,
        table: str = "auto",
    ) -> None:
        self.indexer = StateIndexer(observation_space)
        super().__init__(
            observation_space, action_space, alpha=alpha, gamma=gamma, epsilon=epsilon, seed=seed
        )
        if not math.isfinite(float(q_init)):
            raise ValueError(f"q_init must be finite, got {q_init!r}")
        self.q_init = float(q_init)
        self.table_kind = table
        self.table = make_table(table, self.indexer.n_states, self.n_actions, self.q_init)
        self.visit_table = make_table(table, self.indexer.n_states, self.n_actions, 0.0)
        self._s = -1
        self._a = -1

    @property
    def n_states(self) -> int:
        return self.indexer.n_states

    def q_values(self, obs: Any) -> np.ndarray:
        """Copy of ``Q(obs, .)`` (``q_init`` everywhere for a never-updated state)."""
        return self.table.values(self.table.find(self.indexer(obs))).copy()

    def visits(self, obs: Any) -> np.ndarray:
        """How often each action was taken in ``obs`` while learning (int64, zeros for a state
        never visited): online steps and demonstration transitions."""
        return self.visit_table.values(self.visit_table.find(self.indexer(obs))).astype(np.int64)

    def count_visit(self, state: int, action: int) -> None:
        """Count one visit of ``(state, action)`` (``state``: an :attr:`indexer` index)."""
        self.visit_table.add_one(self.visit_table.row(state), action, 1.0)

    def act(self, obs: Any, greedy: bool = False) -> int:
        q = self.table.values(self.table.find(self.indexer(obs)))
        if greedy:
            return greedy_action(q, self.rng)
        return epsilon_greedy(q, self.epsilon, self.rng)

    def step(self, reward: float, next_obs: Any, terminated: bool, truncated: bool) -> int | None:
        state, action = self._s, self._a  # the pair whose outcome this step reports
        next_action = super().step(reward, next_obs, terminated, truncated)
        if state >= 0:  # counted once the step was learned from (a refused reward is not)
            self.count_visit(state, action)
        return next_action

    def memory_bytes(self) -> int:
        return self.table.memory_bytes() + self.visit_table.memory_bytes()

    def q_learning_backup(
        self,
        state: int,
        action: int,
        reward: float,
        next_state: int,
        terminated: bool,
        alpha: float,
    ) -> None:
        """One offline one-step Q-learning update (S&B 6.5) of ``Q(state, action)`` with step
        ``alpha`` towards ``reward + gamma max_b Q(next_state, b)`` (``reward`` if
        ``terminated``); states are :attr:`indexer` indices. Replays demonstrations."""
        row = self.table.row(state)
        q = float(self.table.values(row)[action])
        nxt = 0.0 if terminated else float(self.table.values(self.table.find(next_state)).max())
        self.table.add_one(row, action, alpha * (reward + self.gamma * nxt - q))

    def add_bonus(self, action: int, bonus: float) -> int:
        """Add ``bonus`` to ``Q(s, action)`` in every stored state ``s`` where it still equals
        ``q_init`` (a tie-break towards ``action`` where nothing was learned for it); returns
        the number of states changed."""
        changed = 0
        for state in self.table.states():  # visited states in row order
            row = self.table.find(int(state))
            if self.table.values(row)[action] == np.float32(self.q_init):
                self.table.add_one(row, action, bonus)
                changed += 1
        return changed

    def hyperparameters(self) -> dict[str, Any]:
        return {**super().hyperparameters(), "q_init": self.q_init, "table": self.table_kind}

    def _start(self, obs: Any) -> int:
        s = self.indexer(obs)
        a = epsilon_greedy(self.table.values(self.table.find(s)), self.epsilon, self.rng)
        self._s, self._a = s, a
        return a

    def _clear_episode(self) -> None:
        self._s = self._a = -1

    def _arrays(self) -> dict[str, np.ndarray]:
        counts = self.visit_table.to_array()
        rows, actions = np.nonzero(counts)  # few actions per state: stored as pairs
        return {
            "states": self.table.states(),
            "q": self.table.to_array(),
            "visit_states": self.visit_table.states()[rows],
            "visit_actions": actions.astype(np.int32),
            "visit_counts": counts[rows, actions].astype(np.int32),
        }

    def _load_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        visit_keys = {"visit_states", "visit_actions", "visit_counts"}
        if set(arrays) not in ({"states", "q"}, {"states", "q", *visit_keys}):
            raise ValueError(
                "expected arrays 'states' and 'q' (and 'visit_states', 'visit_actions', "
                f"'visit_counts'), got {sorted(arrays)}"
            )
        if arrays["q"].dtype != np.float32 or arrays["states"].dtype != np.int64:
            raise ValueError("expected int64 'states' and float32 'q'")
        self.table.load(arrays["states"], arrays["q"])
        if "visit_counts" in arrays:  # files saved before agents counted visits have none
            self._load_visits(
                arrays["visit_states"], arrays["visit_actions"], arrays["visit_counts"]
            )

    def _load_visits(self, states: np.ndarray, actions: np.ndarray, counts: np.ndarray) -> None:
        """Rebuild the visit table from ``(state, action, count)`` triples."""
        if states.dtype != np.int64 or actions.dtype != np.int32 or counts.dtype != np.int32:
            raise ValueError("expected int64 'visit_states', int32 'visit_actions', 'visit_counts'")
        if not states.shape == actions.shape == counts.shape or states.ndim != 1:
            raise ValueError("'visit_states', 'visit_actions', 'visit_counts' differ in shape")
        if counts.size and (
            counts.min() < 1 or actions.min() < 0 or actions.max() >= self.n_actions
        ):
            raise ValueError("visit counts must be >= 1 for actions in the action space")
        if np.unique(np.stack([states, actions.astype(np.int64)]), axis=1).shape[1] != states.size:
            raise ValueError("'visit_states', 'visit_actions' name a pair twice")
        unique, inverse = np.unique(states, return_inverse=True)
        table = np.zeros((unique.size, self.n_actions), dtype=np.float32)
        table[inverse, actions] = counts
        self.visit_table.load(unique, table)


class QLearning(TabularAgent):
    """One-step Q-learning (off-policy TD control, S&B section 6.5)."""

    algorithm: ClassVar[str] = "QLearning"

    def _step(self, reward: float, next_obs: Any, terminated: bool, done: bool) -> int | None:
        table = self.table
        row = table.row(self._s)
        q_sa = float(table.values(row)[self._a])
        s2 = -1 if terminated else self.indexer(next_obs)
        nxt = 0.0 if terminated else float(table.values(table.find(s2)).max())
        delta = td_error(reward, self.gamma, nxt, q_sa, terminated)
        table.add_one(row, self._a, self.alpha * delta)
        if done:
            return None
        a2 = epsilon_greedy(table.values(table.find(s2)), self.epsilon, self.rng)
        self._s, self._a = s2, a2
        return a2


class Sarsa(TabularAgent):
    """One-step SARSA (on-policy TD control, S&B section 6.4)."""

    algorithm: ClassVar[str] = "Sarsa"

    def _step(self, reward: float, next_obs: Any, terminated: bool, done: bool) -> int | None:
        table = self.table
        row = table.row(self._s)
        q_sa = float(table.values(row)[self._a])
        a2, s2, nxt = -1, -1, 0.0
        if not terminated:
            s2 = self.indexer(next_obs)
            q2 = table.values(table.find(s2))
            a2 = epsilon_greedy(q2, self.epsilon, self.rng)
            nxt = float(q2[a2])
        delta = td_error(reward, self.gamma, nxt, q_sa, terminated)
        table.add_one(row, self._a, self.alpha * delta)
        if done:
            return None
        self._s, self._a = s2, a2
        return a2


class _LambdaAgent(TabularAgent):
    """Adds ``lam``, ``trace`` and ``trace_cutoff`` to :class:`TabularAgent`."""

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        *,
        alpha: float | Schedule,
        gamma: float,
        epsilon: float | Schedule,
        lam: float = 0.9,
        trace: str = "accumulating",
        trace_cutoff: float = 1e-4,
        q_init: float = 0.0,
        seed: int | None = None,
        table: str = "auto",
    ) -> None:
        super().__init__(
            observation_space,
            action_space,
            alpha=alpha,
            gamma=gamma,
            epsilon=epsilon,
            q_init=q_init,
            seed=seed,
            table=table,
        )
        self.lam = check_unit_interval("lam", lam)
        self.traces = SparseTraces(trace, self.n_actions, trace_cutoff)

    @property
    def trace(self) -> str:
        return self.traces.kind

    def hyperparameters(self) -> dict[str, Any]:
        return {
            **super().hyperparameters(),
            "lam": self.lam,
            "trace": self.traces.kind,
            "trace_cutoff": self.traces.cutoff,
        }

    def memory_bytes(self) -> int:
        return super().memory_bytes() + self.traces.nbytes()

    def _clear_episode(self) -> None:
        super()._clear_episode()
        self.traces.clear()


class SarsaLambda(_LambdaAgent):
    """SARSA(lambda) with sparse accumulating, replacing or dutch traces (S&B section 12.7).

    Extra args: ``lam`` in [0, 1], ``trace`` in ``TRACE_KINDS``, ``trace_cutoff`` (drop
    traces below it, default 1e-4).
    """

    algorithm: ClassVar[str] = "SarsaLambda"

    def _step(self, reward: float, next_obs: Any, terminated: bool, done: bool) -> int | None:
        table = self.table
        row = table.row(self._s)
        q_sa = float(table.values(row)[self._a])
        a2, s2, nxt = -1, -1, 0.0
        if not terminated:
            s2 = self.indexer(next_obs)
            q2 = table.values(table.find(s2))
            a2 = epsilon_greedy(q2, self.epsilon, self.rng)
            nxt = float(q2[a2])
        delta = td_error(reward, self.gamma, nxt, q_sa, terminated)
        tr = self.traces
        tr.mark(row, self._a, self.alpha)
        tr.apply(table, self.alpha * delta)
        if done:
            return None
        tr.decay(self.gamma * self.lam)
        self._s, self._a = s2, a2
        return a2


class QLambda(_LambdaAgent):
    """Watkins's Q(lambda): traces are cut after an exploratory (non-greedy) next action.

    Extra args as :class:`SarsaLambda`.
    """

    algorithm: ClassVar[str] = "QLambda"

    def _step(self, reward: float, next_obs: Any, terminated: bool, done: bool) -> int | None:
        table = self.table
        row = table.row(self._s)
        q_sa = float(table.values(row)[self._a])
        s2 = -1 if terminated else self.indexer(next_obs)
        nxt = 0.0 if terminated else float(table.values(table.find(s2)).max())
        delta = td_error(reward, self.gamma, nxt, q_sa, terminated)
        tr = self.traces
        tr.mark(row, self._a, self.alpha)
        tr.apply(table, self.alpha * delta)
        if done:
            return None
        q2 = table.values(table.find(s2))
        a2 = epsilon_greedy(q2, self.epsilon, self.rng)
        tr.decay(self.gamma * self.lam if q2[a2] == q2.max() else 0.0)
        self._s, self._a = s2, a2
        return a2
