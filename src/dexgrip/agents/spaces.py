"""Gymnasium space handling for tabular and linear agents.

Agents see Gymnasium spaces only. Observations from a ``Discrete`` or ``MultiDiscrete`` space are
mapped to one flat state index in ``[0, n_states)`` (mixed radix, last element fastest, like
``numpy.ravel_multi_index``); actions must come from a ``Discrete`` space.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

__all__ = [
    "StateIndexer",
    "check_action_space",
    "space_from_dict",
    "space_to_dict",
]

SUPPORTED_OBSERVATION = "Discrete or MultiDiscrete"
SUPPORTED_ACTION = "Discrete"
_INT64_MAX = np.iinfo(np.int64).max


def check_action_space(space: Any) -> int:
    """Return the number of actions of a ``Discrete`` action space; ``TypeError`` otherwise."""
    if not isinstance(space, spaces.Discrete):
        raise TypeError(
            f"unsupported action space {space!r}: agents support {SUPPORTED_ACTION} action "
            "spaces only"
        )
    return int(space.n)


class StateIndexer:
    """Flat state index of observations from a ``Discrete`` or ``MultiDiscrete`` space.

    ``indexer(obs)`` returns a Python ``int`` in ``[0, n_states)`` and raises ``ValueError`` for
    an observation outside the space. ``n_states`` may be far larger than what fits in memory
    (``MultiDiscrete([5] * 12)`` has 5**12 = 244,140,625 states).
    """

    def __init__(self, space: Any) -> None:
        if isinstance(space, spaces.Discrete):
            self._multi = False
            self._start = int(space.start)
            self.n_states = int(space.n)
            self._nvec = np.array([space.n], dtype=np.int64)
            self._strides = np.ones(1, dtype=np.int64)
        elif isinstance(space, spaces.MultiDiscrete):
            self._multi = True
            nvec = np.asarray(space.nvec, dtype=np.int64).ravel()
            self._nvec = nvec
            self._start_vec = np.asarray(space.start, dtype=np.int64).ravel()
            n_states = 1
            for n in nvec.tolist():
                n_states *= int(n)
            if n_states > _INT64_MAX:
                raise TypeError(f"MultiDiscrete space {space!r} has more than 2**63 states")
            self.n_states = n_states
            strides = np.ones(nvec.size, dtype=np.int64)
            for i in range(nvec.size - 2, -1, -1):
                strides[i] = strides[i + 1] * nvec[i + 1]
            self._strides = strides
        else:
            raise TypeError(
                f"unsupported observation space {space!r}: agents support {SUPPORTED_OBSERVATION} "
                "observation spaces only"
            )
        self.space = space

    def __call__(self, obs: Any) -> int:
        """Flat state index of ``obs`` (integers; NaN or fractions are a ``ValueError``)."""
        if not self._multi:
            if not isinstance(obs, (int, np.integer)):
                obs = self._integral(obs)
            s = int(obs) - self._start
            if not 0 <= s < self.n_states:
                raise ValueError(f"observation {obs!r} outside {self.space!r}")
            return s
        a = np.asarray(obs)
        if a.dtype.kind not in "iub":
            a = self._integral(obs)
        d = a.astype(np.int64, copy=False).reshape(-1)
        if d.shape != self._nvec.shape:
            raise ValueError(f"observation {obs!r} outside {self.space!r} (wrong size)")
        d = d - self._start_vec
        if d.min() < 0 or (d >= self._nvec).any():
            raise ValueError(f"observation {obs!r} outside {self.space!r}")
        return int(d @ self._strides)

    def _integral(self, obs: Any) -> Any:
        """``obs`` if its values are whole numbers, else a ``ValueError`` naming it."""
        try:
            a = np.asarray(obs, dtype=np.float64)
        except (TypeError, ValueError):
            raise ValueError(
                f"observation {obs!r} is not numeric; {self.space!r} expected"
            ) from None
        if not (np.isfinite(a).all() and (a == np.round(a)).all()):
            raise ValueError(
                f"observation {obs!r} is not whole numbers (NaN, inf, None or a fraction); "
                f"{self.space!r} expected"
            )
        if not (np.abs(a) < 2.0**62).all():
            raise ValueError(f"observation {obs!r} outside {self.space!r}")
        return a.astype(np.int64) if a.ndim else int(a)

    def observation(self, index: int) -> np.ndarray | int:
        """Inverse of ``__call__``: the observation with flat index ``index``."""
        if not 0 <= index < self.n_states:
            raise ValueError(f"state index {index} outside [0, {self.n_states})")
        if not self._multi:
            return index + self._start
        digits = np.empty(self._nvec.size, dtype=np.int64)
        rest = int(index)
        for i in range(self._nvec.size - 1, -1, -1):
            rest, digits[i] = divmod(rest, int(self._nvec[i]))
        shape = np.shape(self.space.nvec)
        return (digits + self._start_vec).reshape(shape)


def space_to_dict(space: Any) -> dict[str, Any]:
    """JSON-ready description of a ``Discrete``, ``MultiDiscrete`` or ``Box`` space (metadata)."""
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    if isinstance(space, spaces.MultiDiscrete):
        return {
            "type": "MultiDiscrete",
            "nvec": np.asarray(space.nvec).tolist(),
            "start": np.asarray(space.start).tolist(),
        }
    if isinstance(space, spaces.Box):
        return {
            "type": "Box",
            "low": space.low.tolist(),
            "high": space.high.tolist(),
            "shape": list(space.shape),
            "dtype": str(space.dtype),
        }
    raise TypeError(
        f"unsupported space {space!r}: only Discrete, MultiDiscrete and Box spaces can be described"
    )


def space_from_dict(data: dict[str, Any]) -> spaces.Space:
    """Inverse of :func:`space_to_dict`."""
    kind = data.get("type")
    if kind == "Discrete":
        return spaces.Discrete(int(data["n"]), start=int(data.get("start", 0)))
    if kind == "MultiDiscrete":
        return spaces.MultiDiscrete(
            np.asarray(data["nvec"], dtype=np.int64),
            start=np.asarray(data.get("start", 0), dtype=np.int64),
        )
    if kind == "Box":
        dtype = np.dtype(data["dtype"])
        shape = tuple(data["shape"])
        low = np.asarray(data["low"], dtype=dtype).reshape(shape)
        high = np.asarray(data["high"], dtype=dtype).reshape(shape)
        return spaces.Box(low, high, shape=shape, dtype=dtype)
    raise ValueError(f"unknown space description {data!r}")
