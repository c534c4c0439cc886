"""Minari datasets of dexgrip episodes: the step layout, writing and opening.

`Minari <https://minari.farama.org>`_ is Farama's format for offline RL. A dexgrip dataset
holds, per episode, Minari's arrays (``N`` actions, rewards, terminations and truncations;
``N + 1`` observations and infos, the first from the reset) and:

- ``infos``: the env's own info (numbers, flags, names, arrays and dicts of them, such as
  ``reward_terms``; an entry an env leaves out at some step, e.g. the reward terms at the
  reset, is NaN for floats, -1 for integers, False for flags, "" for names; a tuple of names
  is one comma-joined name), plus ``infos["sensors"]``: the
  :class:`~dexgrip.backends.GripperState` the observation was computed from, and, where the
  backend has ground truth (simulation), ``infos["truth"]``: the
  :class:`~dexgrip.backends.base.GroundTruth` at the same instant. A dict of numeric
  entries (``sensors``, ``truth``, ``reward_terms``) is stored as one structured array, a
  field per entry: ``infos["sensors"]["ball_height"]`` reads as for a dict, and
  ``infos["sensors"].dtype.names`` lists the fields (layout 2; layout 1 had a dict).
- episode metadata (``dataset.storage.get_episode_metadata``): Minari's ``seed`` of the reset,
  and ``policy``, ``env`` (``skill`` or ``orient``), ``skill``, ``sensors`` (profile name),
  ``randomized``, ``physics`` (the gripper drawn at the reset, ``None`` fields left out),
  ``return`` and ``length``.
- dataset metadata (``dataset.storage.metadata["dexgrip"]``): the dexgrip version, the env id
  and arguments, the policy, the sensor profile's values, the randomisation ranges and the
  recording seed. The env spec itself is Minari's (``dataset.recover_environment()``).

Data are HDF5 (h5py) and JSON; nothing is pickled. The episodes are written here in Minari's
HDF5 layout (one group per episode), without Minari's writer: its chunked, resizable datasets
are slower to create and to read, and a short episode is mostly such overhead. ``minari`` is
an optional dependency (``pip install "dexgrip[dataset]"``); datasets live under
``MINARI_DATASETS_PATH`` (default ``~/.minari/datasets``), as Minari's own.
"""

from __future__ import annotations

import dataclasses
import math
import os
import shutil
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from dexgrip._atomic import jsonable
from dexgrip._version import __version__

__all__ = [
    "LAYOUT_VERSION",
    "DatasetError",
    "EpisodeRecord",
    "check_new",
    "dataset_path",
    "datasets_root",
    "info_column",
    "open_dataset",
    "require_minari",
    "write_dataset",
]

#: Version of the step layout above (``metadata["dexgrip"]["layout"]``).
LAYOUT_VERSION = 2
#: The spaces whose episodes :func:`write_dataset` stores as plain arrays.
_FLAT_SPACES = (spaces.Discrete, spaces.MultiDiscrete, spaces.Box)
#: Minari's HDF5 file in a dataset's ``data/`` folder.
_MAIN_FILE = "main_data.hdf5"
_MINARI_HINT = 'pip install "dexgrip[dataset]"'


class DatasetError(ValueError):
    """A dataset that does not exist, exists already, or does not fit its use."""


def require_minari() -> Any:
    """The ``minari`` module, or a :class:`DatasetError` with the install hint."""
    try:
        import h5py  # noqa: F401  (Minari's HDF5 storage)
        import minari
        import PIL  # noqa: F401  (imported by that storage, undeclared)
    except ImportError:
        raise DatasetError(f"datasets need Minari with HDF5: {_MINARI_HINT}") from None
    return minari


# --- one episode ------------------------------------------------------------------------------
#: numpy kinds of stored arrays -> their dtype.
_DTYPES = {"b": np.dtype(np.bool_), "i": np.dtype(np.int64), "u": np.dtype(np.int64)}
_DTYPES["f"] = np.dtype(np.float64)


def _array(key: str, value: Any) -> np.ndarray:
    arr = np.asarray(value)
    dtype = _DTYPES.get(arr.dtype.kind)
    if dtype is None:
        raise TypeError(f"info entry {key!r} = {value!r} cannot be stored in a dataset")
    return arr.astype(dtype, copy=False)  # readings and infos are fresh arrays every step


def _leaf(key: str, value: Any) -> Any:
    """A value as Minari stores it: numpy scalar or array, or str; None = absent."""
    if isinstance(value, np.ndarray):
        return _array(key, value)
    if value is None or isinstance(value, str):
        return value
    if isinstance(value, bool | np.bool_):
        return np.bool_(value)
    if isinstance(value, int | np.integer):
        return np.int64(value)
    if isinstance(value, float | np.floating):
        return np.float64(value)
    if isinstance(value, tuple | list) and value and all(isinstance(v, str) for v in value):
        return ",".join(value)
    return _array(key, value)


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``{"a": {"b": 1}}`` -> ``{"a/b": np.int64(1)}`` (leaves as :func:`_leaf`, dataclasses
    as dicts of their fields; None dropped)."""
    flat: dict[str, Any] = {}
    for k, v in tree.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            flat.update(flatten(v, key + "/"))
        elif hasattr(v, "__dataclass_fields__") and not isinstance(v, type):
            fields = {f.name: getattr(v, f.name) for f in dataclasses.fields(v)}
            flat.update(flatten(fields, key + "/"))
        else:
            leaf = _leaf(key, v)
            if leaf is not None:
                flat[key] = leaf
    return flat


_MISSING = object()


def _blank(template: Any) -> Any:
    """The "not given" value of ``template``'s type and shape."""
    if isinstance(template, str):
        return ""
    arr = np.asarray(template)
    fill: Any = {"f": math.nan, "b": False}.get(arr.dtype.kind, -1)
    out = np.full(arr.shape, fill, dtype=arr.dtype)
    return out if arr.shape else out[()]


def _nest(flat: Mapping[str, Any]) -> dict[str, Any]:
    tree: dict[str, Any] = {}
    for key, value in flat.items():
        *parents, leaf = key.split("/")
        node = tree
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return tree


def _column(values: list[Any]) -> Any:
    return values if isinstance(values[0], str) else np.asarray(values)


class EpisodeRecord:
    """One episode in the making: the reset, then one :meth:`add` per step."""

    def __init__(self, observation: Any, info: Mapping[str, Any]) -> None:
        self.observations = [np.asarray(observation)]
        self.infos = [flatten(info)]
        self.actions: list[Any] = []
        self.rewards: list[float] = []
        self.terminations: list[bool] = []
        self.truncations: list[bool] = []

    def add(
        self,
        action: Any,
        observation: Any,
        reward: float,
        terminated: bool,
        truncated: bool,
        info: Mapping[str, Any],
    ) -> None:
        self.actions.append(np.asarray(action))
        self.observations.append(np.asarray(observation))
        self.rewards.append(float(reward))
        self.terminations.append(bool(terminated))
        self.truncations.append(bool(truncated))
        self.infos.append(flatten(info))

    def __len__(self) -> int:
        return len(self.actions)

    def infos_columns(self) -> dict[str, Any]:
        """Infos as nested dict of (N + 1, ...) columns; missing entries as :func:`_blank`."""
        templates: dict[str, Any] = {}
        for step in self.infos:
            for k, v in step.items():
                templates.setdefault(k, v)
        cols = {}
        for k, template in templates.items():
            values = [step.get(k, _MISSING) for step in self.infos]
            if any(v is _MISSING for v in values):
                blank = _blank(template)
                values = [blank if v is _MISSING else v for v in values]
            cols[k] = _column(values)
        return _nest(cols)

    def arrays(self) -> dict[str, np.ndarray]:
        """Minari's five step arrays of this episode."""
        return {
            "observations": np.stack(self.observations),
            "actions": np.stack(self.actions),
            "rewards": np.asarray(self.rewards, dtype=np.float64),
            "terminations": np.asarray(self.terminations, dtype=np.bool_),
            "truncations": np.asarray(self.truncations, dtype=np.bool_),
        }


def _numeric(value: Any) -> bool:
    return isinstance(value, np.ndarray) and value.dtype.kind in "bif"


def _structured(columns: Mapping[str, np.ndarray]) -> np.ndarray:
    """Equal-length columns as one structured array, a field per column."""
    dtype = np.dtype([(k, c.dtype, c.shape[1:]) for k, c in columns.items()])
    out = np.empty(len(next(iter(columns.values()))), dtype=dtype)
    for k, c in columns.items():
        out[k] = c
    return out


def packed(tree: Mapping[str, Any]) -> dict[str, Any]:
    """``tree``'s sub-dicts (at any depth) whose entries are all numeric columns as structured
    arrays (one HDF5 dataset each instead of one per column); a dict holding names or another
    dict stays a group."""
    out: dict[str, Any] = {}
    for k, v in tree.items():
        if isinstance(v, Mapping):
            v = packed(v)
            if v and all(_numeric(c) for c in v.values()):
                v = _structured(v)
        out[k] = v
    return out


def info_column(infos: Mapping[str, Any], group: str, name: str) -> np.ndarray | None:
    """Column ``infos[group][name]`` of a loaded episode, None where absent; ``infos[group]``
    is a structured array (layout 2) or a dict (layout 1, other writers)."""
    part = infos.get(group)
    if isinstance(part, np.ndarray):
        return np.asarray(part[name]) if name in (part.dtype.names or ()) else None
    column = part.get(name) if isinstance(part, Mapping) else None
    return None if column is None else np.asarray(column)


def _write_tree(group: Any, tree: Mapping[str, Any]) -> None:
    import h5py  # optional: the dataset extra

    for key, value in tree.items():
        if isinstance(value, Mapping):
            _write_tree(group.create_group(key), value)
        elif isinstance(value, list):  # names (see _column)
            group.create_dataset(key, data=value, dtype=h5py.string_dtype("utf-8"))
        else:
            group.create_dataset(key, data=value)


def _write_episode(
    file: Any, episode_id: int, record: EpisodeRecord, seed: int | None, meta: Mapping[str, Any]
) -> None:
    """One episode in Minari's HDF5 layout: group ``episode_{id}`` with attributes ``id``,
    ``seed``, ``total_steps`` and the episode metadata, the five step arrays and ``infos``."""
    group = file.create_group(f"episode_{episode_id}")
    group.attrs.update({"id": episode_id, "total_steps": len(record), **flatten(meta)})
    if seed is not None:
        group.attrs["seed"] = seed
    for key, data in record.arrays().items():
        group.create_dataset(key, data=data)
    _write_tree(group.create_group("infos"), packed(record.infos_columns()))


# --- datasets ---------------------------------------------------------------------------------
def dataset_path(dataset_id: str) -> Path:
    """Folder of ``dataset_id`` under Minari's root (``MINARI_DATASETS_PATH``)."""
    require_minari()
    # here: minari is optional (the dataset extra), checked by require_minari() first
    from minari.dataset.minari_dataset import parse_dataset_id
    from minari.storage.datasets_root_dir import get_dataset_path

    try:
        parse_dataset_id(dataset_id)
    except (ValueError, AssertionError, IndexError):
        raise DatasetError(
            f"dataset id {dataset_id!r} is not a Minari id; use NAMESPACE/NAME-vN, e.g. "
            "dexgrip/rotate_right/gait-v0"
        ) from None
    return Path(get_dataset_path(dataset_id))


def check_new(dataset_id: str, *, force: bool = False) -> Path:
    """Folder for a new dataset ``dataset_id``; a :class:`DatasetError` if the id is not a
    Minari id, or if the dataset exists and not ``force``."""
    final = dataset_path(dataset_id)
    if final.exists() and not force:
        raise DatasetError(
            f"dataset {dataset_id} exists at {final}; pass --force to replace it or choose "
            "another --id"
        )
    return final


def datasets_root() -> Path:
    """Minari's local root: ``MINARI_DATASETS_PATH``, else ``~/.minari/datasets``."""
    require_minari()
    from minari.storage.datasets_root_dir import get_dataset_path  # optional (see above)

    return Path(get_dataset_path())


def _check_flat_spaces(env: Any) -> None:
    """A :class:`DatasetError` unless ``env``'s spaces are stored as plain arrays."""
    for name, space in (("observation", env.observation_space), ("action", env.action_space)):
        if not isinstance(space, _FLAT_SPACES) or len(space.shape or ()) > 1:
            raise DatasetError(
                f"the {name} space {space} is not a flat array space; the dataset writer "
                "stores Discrete, MultiDiscrete and 1-d Box spaces"
            )


def write_dataset(
    dataset_id: str,
    episodes: Iterable[tuple[EpisodeRecord, int | None, Mapping[str, Any]]],
    *,
    env: Any,
    metadata: Mapping[str, Any],
    description: str,
    force: bool = False,
) -> Any:
    """Write ``(record, reset seed, episode metadata)`` items as Minari dataset ``dataset_id``.

    The episodes are written as they come, into a temporary folder beside the dataset's, which
    replaces it only when all are written (an interrupted recording leaves no dataset).
    ``env``: the env they were recorded on (its spec and spaces are stored). ``metadata`` goes
    to ``metadata["dexgrip"]``. An existing dataset is a :class:`DatasetError` unless ``force``.
    Returns the :class:`minari.MinariDataset`.
    """
    minari = require_minari()
    # here: minari is optional (the dataset extra), checked by require_minari() first
    from minari.dataset.minari_storage import MinariStorage
    from minari.namespace import create_namespace, list_local_namespaces

    _check_flat_spaces(env)
    final = check_new(dataset_id, force=force)
    namespace = dataset_id.rsplit("/", 1)[0] if "/" in dataset_id else None
    if namespace is not None and namespace not in list_local_namespaces():
        create_namespace(namespace)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}.", dir=final.parent))
    tmp.chmod(final.parent.stat().st_mode & 0o777)  # mkdtemp's 0o700 would stay on the dataset
    try:
        storage = MinariStorage.new(
            tmp / "data",
            observation_space=env.observation_space,
            action_space=env.action_space,
            env_spec=env.spec,
            data_format="hdf5",
        )
        storage.update_metadata(
            {
                "dataset_id": dataset_id,
                "minari_version": minari.__version__,
                "author": {"dexgrip record"},
                "algorithm_name": str(metadata.get("policy", {}).get("name", "")),
                "description": description,
                "requirements": [f"dexgrip=={metadata.get('version', __version__)}"],
                "dexgrip": jsonable(dict(metadata)),
            }
        )
        import h5py  # optional: checked by require_minari()

        episodes_done, steps = 0, 0
        with h5py.File(Path(storage.data_path) / _MAIN_FILE, "a", track_order=True) as file:
            for i, (record, seed, meta) in enumerate(episodes):
                _write_episode(file, i, record, seed, meta)
                episodes_done, steps = i + 1, steps + len(record)
        storage.update_metadata(
            {
                "total_episodes": episodes_done,
                "total_steps": steps,
                "dataset_size": storage.get_size(),
            }
        )
        if final.exists():
            shutil.rmtree(final)
        os.replace(tmp, final)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return minari.MinariDataset(final / "data")


def open_dataset(source: str | os.PathLike[str]) -> Any:
    """A :class:`minari.MinariDataset` from a dataset id (under ``MINARI_DATASETS_PATH``) or a
    dataset's folder (the one holding ``data/``, or ``data/`` itself)."""
    minari = require_minari()
    path = Path(source)
    for candidate in (path / "data", path):
        if (candidate / "metadata.json").is_file():
            return minari.MinariDataset(candidate)
    try:
        found = dataset_path(str(source)) / "data"
    except DatasetError:  # not an id: a folder that is not a dataset
        found = path
    if (found / "metadata.json").is_file():
        return minari.MinariDataset(found)
    raise DatasetError(
        f"no Minari dataset {str(source)!r}: give a dataset id under MINARI_DATASETS_PATH "
        f"({datasets_root()}) or a dataset folder; dexgrip record writes one"
    )
