"""Linear TD control over sparse features: SARSA(lambda) (incl. true online) and Watkins Q(lambda).

``Q(s, a) = sum_k w[a, i_k] * v_k`` for the sparse features ``(i, v)`` of ``s`` from a
:class:`~dexgrip.agents.features.TileCoder` (binary) or
:class:`~dexgrip.agents.features.RBFFeatures` (real values). The weights are one dense row of
``n_features`` float64 per action; eligibility traces are kept sparse (an active-entry list over
a trace array) and entries whose magnitude falls below ``trace_tol`` are dropped, so a step costs
time proportional to the features touched, not to ``n_features``.

``alpha`` is the step size of one update, *not* divided by the number of active features: for
``n`` tilings use e.g. ``alpha = 0.5 / n`` (Sutton & Barto, Example 10.1). Weights start at
``q_init / max_active``, so with tile coding every ``Q(s, a)`` starts exactly at ``q_init``.

Both agents follow the protocol of :mod:`dexgrip.agents.base` (``start``/``step``/``act``,
``save``/``load``), so :func:`dexgrip.training.train` and ``evaluate`` drive them.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from dexgrip.agents.base import BaseAgent
from dexgrip.agents.features import SparseFeatures, TileCoder, features_from_config
from dexgrip.agents.schedules import Schedule, check_unit_interval

__all__ = ["LinearAgent", "LinearQLambda", "LinearSarsaLambda", "make_features"]


def make_features(
    observation_space: spaces.Space, features: SparseFeatures | dict[str, Any] | None
) -> SparseFeatures:
    """Feature map for a ``Box`` observation space (``None``: the paper's 16 x 8 tile coder).

    ``TypeError`` for non-Box spaces, ``ValueError`` if the map's dimension does not match.
    """
    if not isinstance(observation_space, spaces.Box):
        raise TypeError(
            f"unsupported observation space {observation_space!r}: linear agents support Box "
            "observation spaces only (use the tabular agents for Discrete/MultiDiscrete)"
        )
    n_dims = int(np.prod(observation_space.shape))
    if features is None:
        feats: SparseFeatures = TileCoder.from_space(observation_space)
    elif isinstance(features, dict):
        feats = features_from_config(features)
    elif isinstance(features, SparseFeatures):
        feats = features
    else:
        raise TypeError(f"features must be a SparseFeatures map or its config, got {features!r}")
    if feats.n_dims != n_dims:
        raise ValueError(
            f"feature map has {feats.n_dims} input dimensions, observation space has {n_dims}"
        )
    return feats


def checked_weights(arrays: dict[str, np.ndarray], like: np.ndarray) -> np.ndarray:
    """``arrays["weights"]`` of a loaded agent file as float64, if it has ``like``'s shape."""
    w = arrays.get("weights")
    if w is None or w.shape != like.shape or not np.issubdtype(w.dtype, np.floating):
        got = None if w is None else (w.shape, str(w.dtype))
        raise ValueError(f"weights must be float {like.shape}, got {got}")
    return np.array(w, dtype=np.float64)


class _SparseTrace:
    """Eligibility trace over the flat weight array, stored sparsely.

    ``z`` is a dense array the size of the weights, but only entries listed in ``active`` are
    ever non-zero, and every operation touches only those.
    """

    def __init__(self, size: int, tol: float) -> None:
        self.z = np.zeros(size)
        self.mask = np.zeros(size, dtype=bool)
        self.active = np.zeros(0, dtype=np.int64)
        self.tol = tol

    def clear(self) -> None:
        self.z[self.active] = 0.0
        self.mask[self.active] = False
        self.active = np.zeros(0, dtype=np.int64)

    def _register(self, idx: np.ndarray) -> None:
        new = idx[~self.mask[idx]]
        if new.size:
            new = np.unique(new)
            self.mask[new] = True
            self.active = np.concatenate([self.active, new])

    def scale(self, factor: float) -> None:
        """``z *= factor``, dropping entries that fall below ``tol`` in magnitude."""
        if factor == 0.0:
            self.clear()
            return
        a = self.active
        vals = self.z[a] * factor
        small = np.abs(vals) < self.tol
        if small.any():
            vals[small] = 0.0
            self.mask[a[small]] = False
            self.active = a[~small]
        self.z[a] = vals

    def accumulate(self, idx: np.ndarray, val: np.ndarray) -> None:
        self._register(idx)
        np.add.at(self.z, idx, val)

    def replace(self, idx: np.ndarray, val: np.ndarray) -> None:
        """``z[idx] = max(z[idx], val)`` (replacing traces; ``val = 1`` for binary features)."""
        self._register(idx)
        np.maximum.at(self.z, idx, val)

    def dot(self, idx: np.ndarray, val: np.ndarray) -> float:
        return float(self.z[idx] @ val)

    def nbytes(self) -> int:
        return int(self.z.nbytes + self.mask.nbytes + self.active.nbytes)


class LinearAgent(BaseAgent):
    """Shared machinery of the linear agents (features, weights, epsilon-greedy, files).

    Args:
        observation_space: a Gymnasium ``Box`` (flattened to the feature map's dimension).
        action_space: a ``Discrete`` space.
        features: the feature map, its ``config()`` dict, or ``None`` for
            ``TileCoder.from_space(observation_space)`` (16 tilings x 8 partitions, as the paper).
        alpha: step size per update (float or schedule), see the module docstring.
        gamma: discount factor in [0, 1].
        epsilon: exploration rate of the epsilon-greedy behaviour policy (float or schedule).
        lam: trace decay lambda in [0, 1].
        trace: trace kind (per subclass).
        q_init: initial action value (optimistic if above the returns to expect).
        trace_tol: trace entries below this magnitude are dropped (>= 0).
        seed: seed of the agent's ``np.random.Generator`` (exploration and tie-breaking).
    """

    TRACES: ClassVar[tuple[str, ...]] = ()

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Space,
        *,
        features: SparseFeatures | dict[str, Any] | None = None,
        alpha: float | Schedule,
        gamma: float,
        epsilon: float | Schedule,
        lam: float = 0.9,
        trace: str | None = None,
        q_init: float = 0.0,
        trace_tol: float = 1e-4,
        seed: int | None = None,
    ) -> None:
        feats = make_features(observation_space, features)
        super().__init__(
            observation_space, action_space, alpha=alpha, gamma=gamma, epsilon=epsilon, seed=seed
        )
        self.features = feats
        self.lam = check_unit_interval("lam", lam)
        trace = self.TRACES[0] if trace is None else trace
        if trace not in self.TRACES:
            raise ValueError(f"trace must be one of {self.TRACES}, got {trace!r}")
        self.trace = trace
        if not np.isfinite(q_init):
            raise ValueError(f"q_init must be finite, got {q_init!r}")
        self.q_init = float(q_init)
        if not (np.isfinite(trace_tol) and trace_tol >= 0.0):
            raise ValueError(f"trace_tol must be >= 0, got {trace_tol!r}")
        self.trace_tol = float(trace_tol)
        self.n_features = feats.n_features
        self.weights = np.full(
            (self.n_actions, self.n_features), self.q_init / feats.max_active, dtype=np.float64
        )
        self._flat = self.weights.reshape(-1)
        self._z = _SparseTrace(self._flat.size, self.trace_tol)
        self._n_dims = feats.n_dims
        # Per-episode state: features and action of the current state.
        self._idx = np.zeros(0, dtype=np.int64)
        self._val = np.zeros(0)
        self._action = 0

    # --- values and policy ----------------------------------------------------------------
    def _phi(self, obs: Any) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(obs, dtype=np.float64).reshape(-1)
        if x.size != self._n_dims:
            raise ValueError(
                f"observation has {x.size} values, the feature map expects {self._n_dims}"
            )
        return self.features.sparse(x)

    def _q(self, idx: np.ndarray, val: np.ndarray) -> np.ndarray:
        return self.weights[:, idx] @ val

    def q_values(self, obs: Any) -> np.ndarray:
        """``Q(obs, a)`` for every action (float64 array of ``n_actions``)."""
        return self._q(*self._phi(obs))

    def _choose(self, q: np.ndarray, greedy: bool) -> int:
        if not greedy and self.epsilon > 0.0 and self.rng.random() < self.epsilon:
            return int(self.rng.integers(self.n_actions))
        best = np.flatnonzero(q == q.max())
        return int(best[0] if best.size == 1 else best[self.rng.integers(best.size)])

    def act(self, obs: Any, greedy: bool = False) -> int:
        """Greedy (random tie-break) or epsilon-greedy action; no learning."""
        return self._choose(self.q_values(obs), greedy)

    def greedy_action(self, obs: Any) -> int:
        """Deterministic greedy action (lowest index among ties), for comparisons."""
        return int(np.argmax(self.q_values(obs)))

    # --- episode hooks --------------------------------------------------------------------
    def _start(self, obs: Any) -> int:
        self._idx, self._val = self._phi(obs)
        self._action = self._choose(self._q(self._idx, self._val), greedy=False)
        return self._action

    def _clear_episode(self) -> None:
        self._z.clear()

    def _flat_idx(self, action: int, idx: np.ndarray) -> np.ndarray:
        return action * self.n_features + idx

    def _mark(self, fi: np.ndarray, val: np.ndarray) -> None:
        if self.trace == "replacing":
            self._z.replace(fi, val)
        else:
            self._z.accumulate(fi, val)

    # --- files ----------------------------------------------------------------------------
    def memory_bytes(self) -> int:
        """Bytes of the weights, the trace buffers and the feature map's lookup arrays."""
        feat = getattr(self.features, "memory_bytes", lambda: 0)()
        return int(self.weights.nbytes + self._z.nbytes() + feat)

    def hyperparameters(self) -> dict[str, Any]:
        """Constructor arguments (the feature map as its JSON config)."""
        return {
            **super().hyperparameters(),
            "features": self.features.config(),
            "lam": self.lam,
            "trace": self.trace,
            "q_init": self.q_init,
            "trace_tol": self.trace_tol,
        }

    def _arrays(self) -> dict[str, np.ndarray]:
        return {"weights": self.weights}

    def _load_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        self.weights[...] = checked_weights(arrays, self.weights)


class LinearSarsaLambda(LinearAgent):
    """Linear SARSA(lambda) over sparse features (Sutton & Barto, 2nd ed., sections 12.7-12.8).

    ``trace="dutch"`` (default) is true online SARSA(lambda) (van Seijen et al. 2016);
    ``"accumulating"`` and ``"replacing"`` are the classic semi-gradient SARSA(lambda).
    With ``lam = 0`` all three are one-step semi-gradient SARSA (Example 10.1).
    """

    algorithm: ClassVar[str] = "LinearSarsaLambda"
    TRACES: ClassVar[tuple[str, ...]] = ("dutch", "accumulating", "replacing")

    def _start(self, obs: Any) -> int:
        self._q_old = 0.0
        return super()._start(obs)

    def _step(self, reward: float, next_obs: Any, terminated: bool, done: bool) -> int | None:
        alpha, gl = self.alpha, self.gamma * self.lam
        fi = self._flat_idx(self._action, self._idx)
        val = self._val
        q = float(self._flat[fi] @ val)
        if terminated:
            q_next, fi2, val2, a2 = 0.0, None, None, None
        else:
            idx2, val2 = self._phi(next_obs)
            a2 = self._choose(self._q(idx2, val2), greedy=False)
            fi2 = self._flat_idx(a2, idx2)
            q_next = float(self._flat[fi2] @ val2)
        delta = reward + self.gamma * q_next - q
        z = self._z
        if self.trace == "dutch":
            zx = z.dot(fi, val)
            z.scale(gl)
            z.accumulate(fi, (1.0 - alpha * gl * zx) * val)
            a = z.active
            self._flat[a] += alpha * (delta + q - self._q_old) * z.z[a]
            np.add.at(self._flat, fi, -alpha * (q - self._q_old) * val)
            self._q_old = q_next
        else:
            self._mark(fi, val)
            a = z.active
            self._flat[a] += alpha * delta * z.z[a]
            z.scale(gl)
        if done or a2 is None or val2 is None:  # a2 and val2 are None together (terminated)
            return None
        self._idx, self._val, self._action = idx2, val2, a2
        return a2


class LinearQLambda(LinearAgent):
    """Watkins' Q(lambda) with linear function approximation over sparse features.

    Target ``r + gamma * max_a Q(s', a)``; traces decay by ``gamma * lambda`` after a greedy
    next action and are cut to zero after an exploratory one (the action actually chosen next
    decides; a tie with the maximum counts as greedy). With ``lam = 0``: linear Q-learning.
    """

    algorithm: ClassVar[str] = "LinearQLambda"
    TRACES: ClassVar[tuple[str, ...]] = ("replacing", "accumulating")

    def _step(self, reward: float, next_obs: Any, terminated: bool, done: bool) -> int | None:
        fi = self._flat_idx(self._action, self._idx)
        val = self._val
        delta = reward - float(self._flat[fi] @ val)
        self._mark(fi, val)
        z = self._z
        if terminated:
            a = z.active
            self._flat[a] += self.alpha * delta * z.z[a]
            return None
        idx2, val2 = self._phi(next_obs)
        q2 = self._q(idx2, val2)
        a2 = self._choose(q2, greedy=False)
        q_max = float(q2.max())
        delta += self.gamma * q_max
        a = z.active
        self._flat[a] += self.alpha * delta * z.z[a]
        if q2[a2] == q_max:
            z.scale(self.gamma * self.lam)
        else:
            z.clear()
        if done:
            return None
        self._idx, self._val, self._action = idx2, val2, a2
        return a2
