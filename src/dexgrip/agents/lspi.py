"""Least-squares policy iteration (Lagoudakis & Parr, JMLR 2003) over sparse features.

``phi(s, a)`` is the state's sparse feature vector placed in the block of action ``a``, so
``Q(s, a) = w[a] . phi(s)`` exactly as in :mod:`dexgrip.agents.linear`.

**LSTDQ** (their Fig. 5, with ridge regularisation ``reg``) solves for a policy ``pi``::

    A = sum_n phi(s_n, a_n) (phi(s_n, a_n) - gamma * (1 - term_n) * phi(s'_n, pi(s'_n)))^T
    b = sum_n phi(s_n, a_n) r_n ,        w = (A + reg * I)^-1 b .

Only (feature, action) pairs that occur in some ``phi(s_n, a_n)`` get a row of ``A``; for every
other pair the regularised equation reads ``reg * w = 0``, so those weights are exactly zero and
are left out of the solve. The reduced system is solved densely (numpy) up to
``dense_limit`` unknowns and with scipy's sparse LU beyond (or GMRES, ``solver="gmres"``;
scipy is then required).

**Policy iteration** starts from ``w = 0`` (or the current weights), and each iteration sets
``pi`` greedy in ``w`` (ties: lowest action index) and re-solves. It stops at the first of:
``||w_new - w||_2 < tol`` (``"converged"``), a greedy policy on the samples' next states that
occurred before (``"policy repeated"``: a fixed point or a cycle), or ``max_iterations``.

As an agent (the ``start``/``step`` protocol of :mod:`dexgrip.agents.base`) LSPI acts
epsilon-greedily in its current weights, stores every transition (the newest
``max_samples``), and refits from scratch after every ``refit_every`` episodes.
:func:`collect_samples` gathers samples from any Gymnasium env and behaviour policy for a
batch :meth:`LSPI.fit`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from dexgrip.agents.base import BaseAgent
from dexgrip.agents.features import SparseFeatures
from dexgrip.agents.linear import checked_weights, make_features
from dexgrip.agents.schedules import Schedule

__all__ = ["LSPI", "FitResult", "Samples", "collect_samples", "lstdq"]


@dataclass(frozen=True)
class Samples:
    """Transitions ``(s, a, r, s', terminated)`` as arrays over ``N`` samples.

    ``obs``/``next_obs`` are ``(N, n_dims)`` float64; ``actions`` int64; ``rewards`` float64;
    ``terminated`` bool (a time-limit truncation is *not* terminal: it bootstraps).
    """

    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray

    def __len__(self) -> int:
        return int(self.actions.size)

    @classmethod
    def from_transitions(cls, transitions: Sequence[tuple[Any, int, float, Any, bool]]) -> Samples:
        """Samples of ``(obs, action, reward, next_obs, terminated)`` tuples (at least one)."""
        o, a, r, n, t = zip(*transitions, strict=True)
        return cls(
            obs=np.asarray(o),
            actions=np.asarray(a, dtype=np.int64),
            rewards=np.asarray(r, dtype=np.float64),
            next_obs=np.asarray(n),
            terminated=np.asarray(t, dtype=bool),
        )


def collect_samples(
    env: Any,
    n_samples: int,
    *,
    seed: int | None,
    policy: Callable[[np.ndarray], int] | None = None,
    max_steps: int | None = None,
) -> Samples:
    """``n_samples`` transitions from ``env`` under ``policy`` (default: uniform random).

    The env is reset with ``seed`` once and then continues its stream; the random policy draws
    from ``env.action_space`` seeded from ``seed`` too. ``max_steps`` truncates long episodes.
    """
    if n_samples < 1:
        raise ValueError(f"n_samples must be >= 1, got {n_samples}")
    if policy is None:
        env.action_space.seed(seed)

        def policy(_: np.ndarray) -> int:
            return int(env.action_space.sample())

    obs_l: list[np.ndarray] = []
    act_l: list[int] = []
    rew_l: list[float] = []
    nxt_l: list[np.ndarray] = []
    term_l: list[bool] = []
    obs, _ = env.reset(seed=seed)
    steps = 0
    while len(act_l) < n_samples:
        a = int(policy(obs))
        nxt, r, terminated, truncated, _ = env.step(a)
        steps += 1
        obs_l.append(np.asarray(obs, dtype=np.float64).reshape(-1))
        act_l.append(a)
        rew_l.append(float(r))
        nxt_l.append(np.asarray(nxt, dtype=np.float64).reshape(-1))
        term_l.append(bool(terminated))
        if terminated or truncated or (max_steps is not None and steps >= max_steps):
            obs, _ = env.reset()
            steps = 0
        else:
            obs = nxt
    return Samples(
        obs=np.asarray(obs_l),
        actions=np.asarray(act_l, dtype=np.int64),
        rewards=np.asarray(rew_l),
        next_obs=np.asarray(nxt_l),
        terminated=np.asarray(term_l, dtype=bool),
    )


def _encode_all(features: SparseFeatures, xs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sparse features of ``N`` states, padded to a common width with value 0."""
    if hasattr(features, "batch"):
        idx = features.batch(xs)
        return idx, np.ones(idx.shape)
    rows = [features.sparse(x) for x in xs]
    width = max(r[0].size for r in rows)
    idx = np.zeros((len(rows), width), dtype=np.int64)
    val = np.zeros((len(rows), width))
    for i, (ri, rv) in enumerate(rows):
        idx[i, : ri.size] = ri
        val[i, : rv.size] = rv
    return idx, val


def lstdq(
    idx: np.ndarray,
    val: np.ndarray,
    actions: np.ndarray,
    rewards: np.ndarray,
    next_idx: np.ndarray,
    next_val: np.ndarray,
    next_actions: np.ndarray,
    not_terminal: np.ndarray,
    *,
    n_features: int,
    n_actions: int,
    gamma: float,
    reg: float,
    dense_limit: int = 4096,
    solver: str = "lu",
    w0: np.ndarray | None = None,
    rtol: float = 1e-8,
) -> np.ndarray:
    """LSTDQ weights ``(n_actions, n_features)`` for the policy given by ``next_actions``.

    ``idx``/``val`` (and ``next_*``) are the padded sparse features of ``s_n`` (and ``s'_n``),
    shape ``(N, m)``. See the module docstring for the equations. Above ``dense_limit``
    unknowns the system is solved with a sparse LU (``solver="lu"``, scipy's SuperLU with a
    minimum-degree ordering) or with GMRES (``"gmres"``: restart 20, incomplete-LU
    preconditioner, relative residual ``rtol``, started from ``w0``; LU if it fails).
    """
    left = actions[:, None] * n_features + idx  # (N, m) flat (action, feature) of phi(s, a)
    right = next_actions[:, None] * n_features + next_idx
    keep = val != 0.0
    cols = np.unique(left[keep])
    k = cols.size
    li = np.clip(np.searchsorted(cols, left), 0, k - 1)  # padded entries (value 0) clipped
    ri = np.clip(np.searchsorted(cols, right), 0, k - 1)
    r_ok = cols[ri] == right
    rv = np.where(r_ok, -gamma * next_val * not_terminal[:, None], 0.0)
    m, m2 = left.shape[1], right.shape[1]
    # A = sum_n phi_n (phi_n - gamma phi'_n)^T, as (row, col, value) triplets.
    rows = np.concatenate([np.repeat(li, m, axis=1).ravel(), np.repeat(li, m2, axis=1).ravel()])
    cols_ = np.concatenate([np.tile(li, (1, m)).ravel(), np.tile(ri, (1, m)).ravel()])
    vals = np.concatenate(
        [
            (np.repeat(val, m, axis=1) * np.tile(val, (1, m))).ravel(),
            (np.repeat(val, m2, axis=1) * np.tile(rv, (1, m))).ravel(),
        ]
    )
    nz = vals != 0.0
    rows, cols_, vals = rows[nz], cols_[nz], vals[nz]
    b = np.bincount(li.ravel(), weights=(val * rewards[:, None]).ravel(), minlength=k)
    if k <= dense_limit:
        counts = np.bincount(rows * k + cols_, weights=vals, minlength=k * k)
        a_mat = counts.reshape(k, k).astype(np.float64, copy=False)  # float64 already (weights)
        a_mat[np.diag_indices(k)] += reg
        try:
            w_c = np.linalg.solve(a_mat, b)
        except np.linalg.LinAlgError:
            w_c = np.linalg.lstsq(a_mat, b, rcond=None)[0]
    else:
        try:  # scipy is optional (the lspi extra): imported only for a large system
            from scipy import sparse
            from scipy.sparse import linalg as sla
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError(
                f"LSTDQ with {k} unknowns (> dense_limit={dense_limit}) needs scipy: "
                "pip install scipy"
            ) from exc
        a_sp = sparse.coo_matrix((vals, (rows, cols_)), shape=(k, k)).tocsc()
        a_sp = (a_sp + reg * sparse.identity(k, format="csc")).tocsc()
        if solver == "gmres":
            try:  # incomplete LU preconditioner
                ilu = sla.spilu(a_sp, drop_tol=1e-4, fill_factor=5)
                precond: Any = sla.LinearOperator((k, k), ilu.solve)
            except RuntimeError:  # singular factor: Jacobi instead
                diag = np.abs(a_sp.diagonal())
                precond = sparse.diags(1.0 / np.where(diag > 0.0, diag, 1.0))
            x0 = None if w0 is None else np.asarray(w0, dtype=np.float64).reshape(-1)[cols]
            w_c, info = sla.gmres(
                a_sp, b, x0=x0, M=precond, rtol=rtol, atol=0.0, restart=20, maxiter=500
            )
            if info == 0:
                solver = "done"
        if solver != "done":
            # Direct sparse LU; the minimum-degree ordering on A^T + A keeps the fill small
            # (1.1 s for 79k unknowns from a 5k-sample 12-D walk; COLAMD took 9-15 s).
            w_c = sla.spsolve(a_sp, b, permc_spec="MMD_AT_PLUS_A")
    w = np.zeros(n_actions * n_features)
    w[cols] = w_c
    return w.reshape(n_actions, n_features)


@dataclass
class FitResult:
    """Outcome of :meth:`LSPI.fit`: iterations run, stop reason, weight-change norms."""

    iterations: int
    reason: str
    changes: list[float] = field(default_factory=list)


class LSPI(BaseAgent):
    """Least-squares policy iteration with sparse features (see the module docstring).

    Args:
        observation_space: a Gymnasium ``Box``.
        action_space: a ``Discrete`` space.
        features: feature map, its config, or ``None`` (the paper's 16 x 8 tile coder).
        gamma: discount factor in [0, 1].
        epsilon: exploration of the behaviour policy when used as an online agent.
        reg: ridge regularisation added to the diagonal of A (> 0).
        tol: stop when the 2-norm of the weight change falls below this.
        max_iterations: cap on policy-iteration steps per fit.
        refit_every: online use: refit after this many episodes.
        max_samples: online use: keep the newest this many transitions.
        dense_limit: largest reduced system solved densely.
        solver: sparse solver beyond ``dense_limit``: ``"lu"`` (direct) or ``"gmres"``.
        seed: seed of the agent's ``np.random.Generator``.
    """

    algorithm: ClassVar[str] = "LSPI"

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        *,
        features: SparseFeatures | dict[str, Any] | None = None,
        gamma: float = 0.9,
        epsilon: float | Schedule = 0.1,
        reg: float = 1e-3,
        tol: float = 1e-6,
        max_iterations: int = 20,
        refit_every: int = 1,
        max_samples: int = 5_000,
        dense_limit: int = 4096,
        solver: str = "lu",
        seed: int | None = None,
    ) -> None:
        feats = make_features(observation_space, features)
        if solver not in ("lu", "gmres"):
            raise ValueError(f"solver must be 'lu' or 'gmres', got {solver!r}")
        self.solver = solver
        super().__init__(
            observation_space, action_space, alpha=0.0, gamma=gamma, epsilon=epsilon, seed=seed
        )
        if not (np.isfinite(reg) and reg > 0.0):
            raise ValueError(f"reg must be > 0, got {reg!r}")
        if not (np.isfinite(tol) and tol >= 0.0):
            raise ValueError(f"tol must be >= 0, got {tol!r}")
        for name, v in (
            ("max_iterations", max_iterations),
            ("refit_every", refit_every),
            ("max_samples", max_samples),
            ("dense_limit", dense_limit),
        ):
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise ValueError(f"{name} must be a positive integer, got {v!r}")
        self.features = feats
        self.reg, self.tol = float(reg), float(tol)
        self.max_iterations = int(max_iterations)
        self.refit_every = int(refit_every)
        self.max_samples = int(max_samples)
        self.dense_limit = int(dense_limit)
        self.n_features = feats.n_features
        self._n_dims = feats.n_dims
        self.weights = np.zeros((self.n_actions, self.n_features))
        self.last_fit: FitResult | None = None
        self._buf: list[tuple[np.ndarray, int, float, np.ndarray, bool]] = []
        self._obs: np.ndarray | None = None
        self._action = 0

    # --- policy ---------------------------------------------------------------------------
    def _x(self, obs: Any) -> np.ndarray:
        x = np.asarray(obs, dtype=np.float64).reshape(-1)
        if x.size != self._n_dims:
            raise ValueError(
                f"observation has {x.size} values, the feature map expects {self._n_dims}"
            )
        return x

    def q_values(self, obs: Any) -> np.ndarray:
        """``Q(obs, a)`` for every action."""
        idx, val = self.features.sparse(self._x(obs))
        return self.weights[:, idx] @ val

    def greedy_action(self, obs: Any) -> int:
        """Greedy action, lowest index among ties (the policy LSPI evaluates)."""
        return int(np.argmax(self.q_values(obs)))

    def act(self, obs: Any, greedy: bool = False) -> int:
        """Greedy (lowest-index ties) or epsilon-greedy action; no learning.

        The observation is checked on both branches, so a bad one never slips through as a
        random action.
        """
        explore = not greedy and self.epsilon > 0.0 and self.rng.random() < self.epsilon
        best = self.greedy_action(obs)
        return int(self.rng.integers(self.n_actions)) if explore else best

    # --- batch learning -------------------------------------------------------------------
    def fit(self, samples: Samples, *, warm_start: bool = False) -> FitResult:
        """Policy iteration on ``samples``; sets :attr:`weights`, returns a :class:`FitResult`."""
        if len(samples) == 0:
            raise ValueError("no samples to fit")
        acts = np.asarray(samples.actions, dtype=np.int64)
        if acts.min() < 0 or acts.max() >= self.n_actions:
            raise ValueError(f"sample actions must lie in [0, {self.n_actions})")
        obs = np.asarray(samples.obs, dtype=np.float64).reshape(len(samples), -1)
        nxt = np.asarray(samples.next_obs, dtype=np.float64).reshape(len(samples), -1)
        idx, val = _encode_all(self.features, obs)
        nidx, nval = _encode_all(self.features, nxt)
        not_term = ~np.asarray(samples.terminated, dtype=bool)
        rewards = np.asarray(samples.rewards, dtype=np.float64)
        w = self.weights if warm_start else np.zeros_like(self.weights)
        seen: set[bytes] = set()
        changes: list[float] = []
        reason = "max_iterations"
        for _ in range(self.max_iterations):
            q_next = np.einsum("anm,nm->na", w[:, nidx], nval)
            pi = np.argmax(q_next, axis=1)
            key = pi.astype(np.int8 if self.n_actions < 128 else np.int64).tobytes()
            if key in seen:
                reason = "policy repeated"
                break
            seen.add(key)
            w_new = lstdq(
                idx, val, acts, rewards, nidx, nval, pi, not_term,
                n_features=self.n_features, n_actions=self.n_actions,
                gamma=self.gamma, reg=self.reg, dense_limit=self.dense_limit, solver=self.solver,
                w0=w,
            )  # fmt: skip
            change = float(np.linalg.norm(w_new - w))
            changes.append(change)
            w = w_new
            if change < self.tol:
                reason = "converged"
                break
        self.weights = np.array(w)
        self.last_fit = FitResult(iterations=len(changes), reason=reason, changes=changes)
        return self.last_fit

    # --- online protocol ------------------------------------------------------------------
    def _start(self, obs: Any) -> int:
        self._obs = self._x(obs).copy()
        self._action = self.act(self._obs)
        return self._action

    def _step(self, reward: float, next_obs: Any, terminated: bool, done: bool) -> int | None:
        x2 = self._x(next_obs).copy()
        assert self._obs is not None
        self._buf.append((self._obs, self._action, reward, x2, terminated))
        if len(self._buf) > self.max_samples:
            del self._buf[: len(self._buf) - self.max_samples]
        if done:
            if (self.episodes + 1) % self.refit_every == 0:
                self.fit(self.samples())
            return None
        self._obs = x2
        self._action = self.act(x2)
        return self._action

    def _clear_episode(self) -> None:
        self._obs = None

    def samples(self) -> Samples:
        """The stored online transitions as :class:`Samples`."""
        if not self._buf:
            raise ValueError("no transitions stored yet")
        return Samples.from_transitions(self._buf)

    # --- files ----------------------------------------------------------------------------
    def memory_bytes(self) -> int:
        """Bytes of the weights and the stored transitions."""
        per = 2 * self._n_dims * 8 + 8 + 8 + 1
        return int(self.weights.nbytes + per * len(self._buf))

    def hyperparameters(self) -> dict[str, Any]:
        """Constructor arguments (no ``alpha``: LSPI has no step size)."""
        hyper = super().hyperparameters()
        hyper.pop("alpha")
        return {
            **hyper,
            "features": self.features.config(),
            "reg": self.reg,
            "tol": self.tol,
            "max_iterations": self.max_iterations,
            "refit_every": self.refit_every,
            "max_samples": self.max_samples,
            "dense_limit": self.dense_limit,
            "solver": self.solver,
        }

    def _arrays(self) -> dict[str, np.ndarray]:
        return {"weights": self.weights}

    def _load_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        self.weights = checked_weights(arrays, self.weights)
