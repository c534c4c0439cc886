"""SMDP Q-learning: Q-learning over temporally extended actions (options).

After an option that ran for ``tau`` primitive steps and returned the reward ``r``:

    Q(s, o) <- Q(s, o) + alpha * (r + gamma ** tau * max_{o' in A(s')} Q(s', o') - Q(s, o))

(Sutton, Precup & Singh 1999), where ``A(s')`` are the options that can start in ``s'`` (their
initiation sets; all actions when no mask is given). With ``tau = 1`` for every option and no
masks this is exactly one-step Q-learning. The agent knows nothing of the gripper: durations and
masks come with each call.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from dexgrip.agents.tabular import QLearning, epsilon_greedy, greedy_action, td_error


class SMDPQLearning(QLearning):
    """Q-learning whose bootstrap is discounted by ``gamma ** duration``, with action masks.

    ``start(obs, action_mask=None)``, ``step(reward, next_obs, terminated, truncated,
    duration=1, action_mask=None)`` and ``act(obs, greedy, action_mask=None)``: ``action_mask``
    is a 0/1 array over the actions that may be chosen in that observation. Without durations
    and masks the agent is plain Q-learning and works in the ordinary training loop.
    """

    algorithm: ClassVar[str] = "SMDPQLearning"

    def start(self, obs: Any, action_mask: np.ndarray | None = None) -> int:
        self._mask = self._check_mask(action_mask)
        return super().start(obs)

    def step(
        self,
        reward: float,
        next_obs: Any,
        terminated: bool,
        truncated: bool,
        duration: int = 1,
        action_mask: np.ndarray | None = None,
    ) -> int | None:
        if not (isinstance(duration, (int, np.integer)) and duration >= 1):
            raise ValueError(
                f"duration must be an integer >= 1 (primitive steps), got {duration!r}"
            )
        self._duration = int(duration)
        self._mask = self._check_mask(action_mask)
        return super().step(reward, next_obs, terminated, truncated)

    def act(self, obs: Any, greedy: bool = False, action_mask: np.ndarray | None = None) -> int:
        mask = self._check_mask(action_mask)
        q = self._masked(self.table.values(self.table.find(self.indexer(obs))), mask)
        if greedy:
            return greedy_action(q, self.rng)
        return epsilon_greedy_masked(q, self.epsilon, self.rng)

    # --- internals ------------------------------------------------------------------------
    def _check_mask(self, mask: np.ndarray | None) -> np.ndarray | None:
        if mask is None:
            return None
        m = np.asarray(mask).astype(bool)
        if m.shape != (self.n_actions,) or not m.any():
            raise ValueError(
                f"action_mask must be {self.n_actions} flags with at least one set, got {mask!r}"
            )
        return m

    @staticmethod
    def _masked(q: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
        if mask is None:
            return q
        allowed = np.asarray(mask, dtype=bool)
        out = np.full(q.shape, -np.inf, dtype=np.float64)
        out[allowed] = q[allowed]
        return out

    def _start(self, obs: Any) -> int:
        s = self.indexer(obs)
        q = self._masked(self.table.values(self.table.find(s)), getattr(self, "_mask", None))
        a = epsilon_greedy_masked(q, self.epsilon, self.rng)
        self._s, self._a = s, a
        return a

    def _step(self, reward: float, next_obs: Any, terminated: bool, done: bool) -> int | None:
        table = self.table
        row = table.row(self._s)
        q_sa = float(table.values(row)[self._a])
        s2 = -1 if terminated else self.indexer(next_obs)
        mask = getattr(self, "_mask", None)
        q2 = None if terminated else self._masked(table.values(table.find(s2)), mask)
        nxt = 0.0 if q2 is None else float(q2.max())
        discount = self.gamma ** getattr(self, "_duration", 1)
        delta = td_error(reward, discount, nxt, q_sa, terminated)
        table.add_one(row, self._a, self.alpha * delta)
        self._duration = 1
        if done:
            return None
        a2 = epsilon_greedy_masked(
            self._masked(table.values(table.find(s2)), mask), self.epsilon, self.rng
        )
        self._s, self._a = s2, a2
        return a2


#: Value of a never-tried option in the exploitation plan (ruled out, but finite).
_UNTRIED = -1e9


def epsilon_greedy_masked(q: np.ndarray, epsilon: float, rng: np.random.Generator) -> int:
    """Epsilon-greedy over the finite entries of ``q`` (masked actions are -inf).

    Without masked entries it draws exactly like :func:`dexgrip.agents.tabular.epsilon_greedy`,
    so the unmasked agent is bit-for-bit Q-learning.
    """
    allowed = np.isfinite(q)
    if allowed.all():
        return epsilon_greedy(q, epsilon, rng)
    if rng.random() < epsilon:
        return int(rng.choice(np.flatnonzero(allowed)))
    return greedy_action(q, rng)


@dataclass(frozen=True, eq=False)
class Symmetry:
    """A symmetry of a discrete SMDP: a permutation of the states and one of the actions under
    which every transition keeps its probability, reward and duration,
    ``P(g(s'), r, tau | g(s), g(a)) = P(s', r, tau | s, a)``, and ``g(a)`` can start in
    ``g(s)`` exactly where ``a`` can start in ``s``.

    Attributes:
        states: ``states[s]`` is the image of state ``s`` (a permutation of ``range(n)``).
        actions: ``actions[a]`` is the image of action ``a`` (a permutation).
    """

    states: np.ndarray
    actions: np.ndarray

    def __post_init__(self) -> None:
        for name in ("states", "actions"):
            perm = np.asarray(getattr(self, name))
            if perm.ndim != 1 or sorted(perm.tolist()) != list(range(perm.size)):
                raise ValueError(f"Symmetry.{name} must be a permutation of 0..n-1, got {perm!r}")
            object.__setattr__(self, name, perm.astype(np.int64))

    def to_dict(self) -> dict[str, list[int]]:
        """JSON form (the agent file's hyper-parameters)."""
        return {"states": self.states.tolist(), "actions": self.actions.tolist()}

    @classmethod
    def coerce(cls, value: Symmetry | Mapping[str, Any]) -> Symmetry:
        """A :class:`Symmetry` from itself or from :meth:`to_dict`'s form."""
        if isinstance(value, Symmetry):
            return value
        if isinstance(value, Mapping) and set(value) == {"states", "actions"}:
            return cls(**{k: np.asarray(v) for k, v in value.items()})
        raise ValueError(
            f"a symmetry must be a Symmetry or a dict with states and actions, got {value!r}"
        )


def _symmetry_group(
    symmetries: Sequence[Symmetry], n_states: int, n_actions: int
) -> list[Symmetry]:
    """The identity followed by ``symmetries``; checks sizes and that they form a group."""
    identity = Symmetry(np.arange(n_states), np.arange(n_actions))
    group = [identity, *symmetries]
    for g in symmetries:
        if g.states.size != n_states or g.actions.size != n_actions:
            raise ValueError(
                f"a symmetry maps {g.states.size} states and {g.actions.size} actions; the "
                f"agent has {n_states} and {n_actions}"
            )
    keys = {(g.states.tobytes(), g.actions.tobytes()) for g in group}
    if len(keys) != len(group):
        raise ValueError("symmetries must be distinct and not the identity")
    for g in group:
        for h in group:
            composed = (g.states[h.states].tobytes(), g.actions[h.actions].tobytes())
            if composed not in keys:
                raise ValueError(
                    "symmetries must form a group with the identity (add their compositions)"
                )
    return group


class SMDPDynaQ(SMDPQLearning):
    """Model-based SMDP Q-learning (Dyna-style planning to convergence on a learned model).

    For a small, discrete high level (33 states x 8 options) each real transition is also
    stored in an empirical model: visit counts ``N(s, o, s')``, mean reward ``R(s, o)`` and mean
    discount ``E[gamma ** tau | s, o, s']``; after every step the agent solves that model by
    value iteration,

        Q(s, o) = R(s, o) + sum_s' P(s' | s, o) E[gamma ** tau] max_{o' in A(s')} Q(s', o'),

    with pairs tried fewer than ``known_after`` times kept at ``q_init`` (optimism in the face
    of uncertainty, the R-max idea: with negative rewards and ``q_init = 0`` every option is
    tried that often in every state it can start in before the model is trusted). ``alpha``
    is unused by the planner (the model averages); ``epsilon`` still explores. ``sweeps``
    bounds the value-iteration sweeps per step. ``bonus`` > 0 adds an exploration bonus
    ``bonus / sqrt(N(s, o))`` to the reward of known pairs in the optimistic plan (MBIE-EB,
    Strehl & Littman 2008), capped at 0 (rewards here are costs): an option that looked bad
    after its first ``known_after`` tries is tried again while it is within the bonus of the
    best one, instead of being dropped on a few unlucky episodes.

    Optimism is for exploring only: the greedy policy (``act(obs, greedy=True)``, what a frozen
    or evaluated agent does) comes from a second plan on the same model in which every option
    tried at least once is valued by its data and never-tried options are ruled out.

    ``symmetries`` (:class:`Symmetry`, forming a group with the identity) are known
    symmetries of the SMDP: each real transition ``(s, o, r, tau, s')`` is also a sample of
    its image ``(g(s), g(o), r, tau, g(s'))``, so the model of an option is
    learned from its own tries and its images' (data augmentation by an MDP homomorphism,
    Ravindran & Barto 2002). A pair that is its own image (``g(s), g(o) = s, o``) gets its
    sample split between ``s'`` and ``g(s')``, weight 1 in all: it is still one sample.
    Action masks seen in a state are also recorded for its images.
    """

    algorithm: ClassVar[str] = "SMDPDynaQ"

    def __init__(
        self,
        *args: Any,
        sweeps: int = 200,
        known_after: int = 2,
        bonus: float = 0.0,
        symmetries: Sequence[Symmetry | Mapping[str, Any]] = (),
        **kwargs: Any,
    ) -> None:
        super().__init__(*args, table="dense", **kwargs)
        if sweeps < 1 or known_after < 1:
            raise ValueError(f"sweeps={sweeps} and known_after={known_after} must be >= 1")
        if not (np.isfinite(bonus) and bonus >= 0):
            raise ValueError(f"bonus={bonus!r} must be a finite number >= 0")
        self.sweeps = int(sweeps)
        self.known_after = int(known_after)
        self.bonus = float(bonus)
        s, a = self.n_states, self.n_actions
        self.symmetries = tuple(Symmetry.coerce(g) for g in symmetries)
        self._group = _symmetry_group(self.symmetries, s, a)
        # state images with the terminal column (index s) mapped to itself
        self._state_images = [np.append(g.states, s) for g in self._group]
        self._count = np.zeros((s, a, s + 1), dtype=np.float64)  # last column: terminal
        self._discount = np.zeros((s, a, s + 1), dtype=np.float64)
        self._reward = np.zeros((s, a), dtype=np.float64)
        self._allowed = np.ones((s, a), dtype=bool)
        self._planned = np.full((s, a), self.q_init, dtype=np.float64)
        self._exploit = np.full((s, a), self.q_init, dtype=np.float64)

    def start(self, obs: Any, action_mask: np.ndarray | None = None) -> int:
        mask = self._check_mask(action_mask)
        if mask is not None:
            self._record_mask(self.indexer(obs), mask)
        return super().start(obs, action_mask=action_mask)

    def greedy_values(self, obs: Any) -> np.ndarray:
        """Q of the exploitation plan (never-tried options at -1e9)."""
        return self._exploit[self.indexer(obs)].copy()

    def act(self, obs: Any, greedy: bool = False, action_mask: np.ndarray | None = None) -> int:
        if not greedy:
            return super().act(obs, greedy=False, action_mask=action_mask)
        mask = self._check_mask(action_mask)
        q = self._masked(self._exploit[self.indexer(obs)], mask)
        return greedy_action(q, self.rng)

    def hyperparameters(self) -> dict[str, Any]:
        params = {**super().hyperparameters(), "sweeps": self.sweeps}
        params["known_after"] = self.known_after
        params["bonus"] = self.bonus
        if self.symmetries:
            params["symmetries"] = [g.to_dict() for g in self.symmetries]
        params.pop("table", None)  # always dense
        return params

    def memory_bytes(self) -> int:
        model = self._count.nbytes + self._discount.nbytes + self._reward.nbytes
        return super().memory_bytes() + int(model + self._allowed.nbytes)

    def _step(self, reward: float, next_obs: Any, terminated: bool, done: bool) -> int | None:
        s, a = self._s, self._a
        s2 = self.n_states if terminated else self.indexer(next_obs)
        mask = getattr(self, "_mask", None)
        if not terminated and mask is not None:
            self._record_mask(s2, mask)
        self._record(s, a, s2, reward, self.gamma ** getattr(self, "_duration", 1))
        self._duration = 1
        self._plan()
        if done:
            return None
        q2 = self._masked(self.table.values(self.table.find(s2)), mask)
        a2 = epsilon_greedy_masked(q2, self.epsilon, self.rng)
        self._s, self._a = s2, a2
        return a2

    def _record(self, s: int, a: int, s2: int, reward: float, discount: float) -> None:
        """Count one transition (``s2 = n_states``: terminal) and its images."""
        images: dict[tuple[int, int], list[int]] = {}
        for g, states in zip(self._group, self._state_images, strict=True):
            images.setdefault((int(states[s]), int(g.actions[a])), []).append(int(states[s2]))
        for (gs, ga), outcomes in images.items():
            weight = 1.0 / len(outcomes)  # one sample per pair, however many g map onto it
            for gs2 in outcomes:
                self._count[gs, ga, gs2] += weight
                self._discount[gs, ga, gs2] += weight * discount
            self._reward[gs, ga] += reward

    def _record_mask(self, s: int, mask: np.ndarray) -> None:
        """The options that can start in ``s``, and (by symmetry) in its images."""
        for g in self._group:
            image = np.zeros_like(mask)
            image[g.actions] = mask
            self._allowed[g.states[s]] = image

    def _plan(self) -> None:
        """Value iteration on the empirical SMDP: the optimistic plan goes into the table
        (behaviour), the exploitation plan into ``_exploit`` (greedy policy)."""
        n = self._count.sum(axis=2)
        safe = np.where(n > 0, n, 1.0)
        r = self._reward / safe
        weight = self._discount / safe[:, :, None]  # P(s'|s,a) E[gamma^tau]
        # the bonus never makes an option better than free: a loop of options with positive
        # rewards would grow without bound at gamma = 1 (and outrank untried options)
        optimistic = np.minimum(r + self.bonus / np.sqrt(safe), 0.0) if self.bonus else r
        known = n >= self.known_after - 1e-9  # image samples may weigh 1/k
        self._planned = self._solve(optimistic, weight, known, self.q_init, self._planned)
        self._exploit = self._solve(r, weight, n > 0, _UNTRIED, self._exploit)
        visited = np.flatnonzero((n > 0).any(axis=1))
        self.table.load(visited, self._planned[visited].astype(np.float32))

    def _solve(
        self,
        r: np.ndarray,
        weight: np.ndarray,
        known: np.ndarray,
        unknown_value: float,
        start: np.ndarray,
    ) -> np.ndarray:
        """Value iteration with mean rewards ``r`` and discounted transition weights."""
        q = np.where(known, start, unknown_value)
        for _ in range(self.sweeps):
            v = np.where(self._allowed, q, -np.inf).max(axis=1)
            v = np.where(np.isfinite(v), v, unknown_value)
            v = np.append(v, 0.0)  # terminal
            new = np.where(known, r + weight @ v, unknown_value)
            if np.max(np.abs(new - q)) < 1e-6:
                return new
            q = new
        return q

    def _arrays(self) -> dict[str, np.ndarray]:
        return {
            **super()._arrays(),
            "model_count": self._count,
            "model_discount": self._discount,
            "model_reward": self._reward,
            "model_allowed": self._allowed,
            # the plans too: value iteration warm-starts from them with at most ``sweeps``
            # sweeps, so a plan rebuilt from q_init can break ties otherwise
            "plan_optimistic": self._planned,
            "plan_exploit": self._exploit,
        }

    def _load_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        model = {k: arrays.pop(k) for k in list(arrays) if k.startswith("model_")}
        plans = {k: arrays.pop(k) for k in list(arrays) if k.startswith("plan_")}
        super()._load_arrays(arrays)
        shapes = {
            "model_count": self._count.shape,
            "model_discount": self._discount.shape,
            "model_reward": self._reward.shape,
            "model_allowed": self._allowed.shape,
        }
        for key, shape in shapes.items():
            if key not in model or model[key].shape != shape:
                raise ValueError(f"expected array {key!r} of shape {shape}")
        self._count = model["model_count"].astype(np.float64)
        self._discount = model["model_discount"].astype(np.float64)
        self._reward = model["model_reward"].astype(np.float64)
        self._allowed = model["model_allowed"].astype(bool)
        if set(plans) == {"plan_optimistic", "plan_exploit"}:
            for key, plan in plans.items():
                if plan.shape != self._reward.shape or not np.isfinite(plan).all():
                    raise ValueError(f"expected finite array {key!r} of shape {self._reward.shape}")
            self._planned = plans["plan_optimistic"].astype(np.float64)
            self._exploit = plans["plan_exploit"].astype(np.float64)
        else:  # a file from before the plans were saved: plan afresh
            self._planned = np.full(self._reward.shape, self.q_init, dtype=np.float64)
            self._exploit = np.full(self._reward.shape, self.q_init, dtype=np.float64)
            self._plan()
