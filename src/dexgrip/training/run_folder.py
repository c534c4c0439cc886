"""Run folders: one folder per run that loses nothing, written atomically, resumable.

Layout (``dexgrip run`` writes all of it; other commands a subset)::

    RUN/
      run.json            format, dexgrip version, command, status ("running" / "done")
      config.toml         the config layer of this run (``dexgrip run --config RUN/config.toml``)
      config.json         the resolved config (every skill's training config spelled out)
      skills/SKILL.npz    learned skill agents (+ SKILL.json metrics, SKILL.csv curve)
      options/            the frozen OptionSet (manifest.json + agent files)
      checkpoint/         state.json + agent-NNNNNN.npz (high level; RNG states included)
      orient_agent.npz    the trained high-level agent
      curves/*.csv        per-episode curves (skills, high-level training and evaluation)
      plots/*.png         learning curves (Fig. 5 / Fig. 7 style)
      summary.json        the headline numbers

Every file is written to a temporary file in the same folder, flushed, and moved over the
target with ``os.replace``: a crash (even ``kill -9``) leaves the old file or the new one,
never half of one. Stray temporary files of a killed run are removed on resume.

A folder has one writer: ``dexgrip run`` holds an exclusive lock on ``RUN/.lock``
(:meth:`RunFolder.lock`, ``fcntl.flock``) for the run's life, and a second writer is refused
with :class:`RunFolderBusy` naming the pid that holds it. The kernel drops the lock when its
holder dies, so the ``.lock`` file a killed run leaves behind blocks nobody.
"""

from __future__ import annotations

import csv
import io
import json
import os
import shutil
import time
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from dexgrip._atomic import (
    atomic_write_bytes,
    atomic_write_csv,
    atomic_write_json,
    atomic_write_text,
    read_format_json,
)
from dexgrip._version import __version__

__all__ = [
    "CHECKPOINT_FORMAT",
    "LOCK_FILE",
    "RUN_FORMAT",
    "CheckpointError",
    "RunFolder",
    "RunFolderBusy",
    "RunFolderError",
    "atomic_write_bytes",
    "atomic_write_csv",
    "atomic_write_json",
    "atomic_write_text",
    "block_means",
    "default_run_dir",
    "get_rng_state",
    "plot_high_level",
    "plot_skill_curves",
    "pyplot",
    "read_csv",
    "read_json",
    "save_figure",
    "set_rng_state",
]

RUN_FORMAT = "dexgrip.run"
CHECKPOINT_FORMAT = "dexgrip.checkpoint"
FORMAT_VERSION = 1


class RunFolderError(ValueError):
    """A run folder cannot be created, reused or read."""


class CheckpointError(RunFolderError):
    """A checkpoint is missing, corrupt or from another format."""


class RunFolderBusy(RunFolderError):
    """Another process holds the run folder's lock (it is writing there)."""


#: The lock file of a run folder (holds the pid of the process that holds the lock).
LOCK_FILE = ".lock"


# --- atomic writes (shared with the layers below: dexgrip._atomic) -------------------------
def read_json(path: str | os.PathLike[str], what: str = "file") -> Any:
    """Read JSON; a one-line :class:`RunFolderError` naming the file if it is missing/corrupt."""
    p = Path(path)
    if not p.is_file():
        raise RunFolderError(f"{p}: {what} not found")
    try:
        return json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RunFolderError(f"{p}: corrupt {what} ({exc})") from exc


def read_csv(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """A CSV written by :func:`atomic_write_csv` as ``column -> array`` (numbers parsed)."""
    p = Path(path)
    with open(p, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows:
        raise RunFolderError(f"{p}: empty CSV file")
    header, body = rows[0], rows[1:]
    out: dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        col = [r[j] for r in body]
        try:
            out[name] = np.asarray([float(c) for c in col], dtype=np.float64)
        except ValueError:
            out[name] = np.asarray(col)
    return out


# --- RNG states ------------------------------------------------------------------------------
def get_rng_state(gen: np.random.Generator) -> dict[str, Any]:
    """The bit generator state of ``gen`` (JSON-ready: Python ints are unbounded)."""
    return dict(gen.bit_generator.state)


def set_rng_state(state: Mapping[str, Any]) -> np.random.Generator:
    """A new ``Generator`` in ``state`` (PCG64 and the other numpy bit generators)."""
    name = state.get("bit_generator")
    bitgen_cls = getattr(np.random, str(name), None)
    if bitgen_cls is None or not isinstance(bitgen_cls, type):
        raise CheckpointError(f"unknown bit generator {name!r} in checkpoint")
    bg = bitgen_cls()
    bg.state = dict(state)
    return np.random.Generator(bg)


# --- run folders -----------------------------------------------------------------------------
def default_run_dir(root: str | os.PathLike[str] = "runs") -> Path:
    """``runs/<UTC timestamp>`` (a suffix if that exists)."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime())
    base = Path(root) / stamp
    path, k = base, 1
    while path.exists():
        k += 1
        path = Path(f"{base}-{k}")
    return path


class RunFolder:
    """A run folder (see the module docstring for its layout)."""

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = Path(path)

    # paths
    @property
    def skills_dir(self) -> Path:
        return self.path / "skills"

    @property
    def options_dir(self) -> Path:
        return self.path / "options"

    @property
    def checkpoint_dir(self) -> Path:
        return self.path / "checkpoint"

    @property
    def curves_dir(self) -> Path:
        return self.path / "curves"

    @property
    def plots_dir(self) -> Path:
        return self.path / "plots"

    @property
    def summary_path(self) -> Path:
        return self.path / "summary.json"

    @property
    def agent_path(self) -> Path:
        return self.path / "orient_agent.npz"

    @property
    def timing_path(self) -> Path:
        """``timing.json``: wall seconds of the phases that are not checkpointed."""
        return self.path / "timing.json"

    # lifecycle
    def prepare(self, *, resume: bool = False, force: bool = False) -> None:
        """Create the folder; refuse a non-empty one unless ``resume`` or ``force``.

        ``force`` removes the outputs of an earlier run (the names of the layout only; other
        files stay) so that the run starts over. ``resume`` only checks the folder: the caller
        removes stray temporaries (:meth:`clean_temporaries`) once it has accepted the resume,
        so that a refused one leaves the folder as it was.
        """
        p = self.path
        if p.exists() and not p.is_dir():
            raise RunFolderError(f"{p} is a file; give a folder for --out")
        nonempty = p.is_dir() and any(f.name != LOCK_FILE for f in p.iterdir())
        if resume:
            if not (p / "run.json").is_file():
                raise RunFolderError(
                    f"{p} is not a dexgrip run folder (no run.json); --resume needs the folder "
                    "of an earlier run"
                )
            self.check()
            return
        if nonempty and not force:
            raise RunFolderError(
                f"{p} is not empty; use --resume to continue the run there, --force to "
                "overwrite it, or another --out"
            )
        p.mkdir(parents=True, exist_ok=True)
        if force:
            self.remove_outputs()

    @contextmanager
    def lock(self) -> Iterator[None]:
        """Hold the folder's exclusive lock (``RUN/.lock``) while the block runs.

        Creates the folder if needed. A folder locked by another process raises
        :class:`RunFolderBusy` naming the folder and the holder's pid; a lock file left by a
        dead process does not block (the kernel released its lock). The lock file is removed
        when the block ends, so a refused command leaves the folder as it was.
        """
        try:  # (imported here: fcntl exists on POSIX only)
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX: no lock
            yield
            return
        p = self.path
        if p.exists() and not p.is_dir():
            raise RunFolderError(f"{p} is a file; give a folder for --out")
        p.mkdir(parents=True, exist_ok=True)
        path = p / LOCK_FILE
        while True:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
                os.close(fd)
                raise RunFolderBusy(
                    f"{p} is in use by another dexgrip process (pid {holder}, lock {path}); "
                    "wait for it to end or stop it, or choose another --out"
                ) from None
            try:  # a holder that ended meanwhile removed the file we opened: lock the new one
                st = os.stat(path)
                same = (st.st_dev, st.st_ino) == (os.fstat(fd).st_dev, os.fstat(fd).st_ino)
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
            yield
        finally:
            path.unlink(missing_ok=True)  # while still held: no one can lock a file now gone
            os.close(fd)

    #: What a run writes (``remove_outputs`` deletes these names only, never other files).
    OUTPUT_FILES = (
        "run.json",
        "config.toml",
        "config.json",
        "timing.json",
        "summary.json",
        "orient_agent.npz",
    )
    OUTPUT_DIRS = ("skills", "options", "checkpoint", "curves", "plots")

    def remove_outputs(self) -> None:
        """Delete the files and folders of an earlier run here (for ``--force``)."""
        for name in self.OUTPUT_FILES:
            (self.path / name).unlink(missing_ok=True)
        for name in self.OUTPUT_DIRS:
            d = self.path / name
            if d.is_dir() and not d.is_symlink():
                shutil.rmtree(d)

    def check(self) -> dict[str, Any]:
        """Read ``run.json``; :class:`RunFolderError` if it is not a run of this format."""
        path = self.path / "run.json"
        if not path.is_file():
            raise RunFolderError(f"{path}: run metadata not found")
        return read_format_json(
            path, fmt=RUN_FORMAT, version=FORMAT_VERSION, what="run folder", error=RunFolderError
        )

    def write_meta(self, command: str, status: str, **extra: Any) -> None:
        """``run.json``."""
        meta = {
            "format": RUN_FORMAT,
            "format_version": FORMAT_VERSION,
            "dexgrip_version": __version__,
            "command": command,
            "status": status,
            "updated": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
            **extra,
        }
        atomic_write_json(self.path / "run.json", meta)

    def clean_temporaries(self) -> int:
        """Remove ``.NAME.*.tmp`` files a killed writer left behind; returns how many."""
        n = 0
        for f in self.path.rglob(".*.tmp"):
            f.unlink(missing_ok=True)
            n += 1
        return n

    # checkpoints
    def save_checkpoint(self, state: Mapping[str, Any], agent: Any) -> Path:
        """Save ``agent`` as ``agent-NNNNNN.npz`` then ``state.json`` pointing at it.

        The state file is replaced last, so a kill at any point leaves a consistent pair;
        older agent files are removed afterwards.
        """
        d = self.checkpoint_dir
        d.mkdir(parents=True, exist_ok=True)
        step = int(state["step"])
        name = f"agent-{step:06d}.npz"
        agent.save(d / name)
        body = {
            "format": CHECKPOINT_FORMAT,
            "format_version": FORMAT_VERSION,
            "dexgrip_version": __version__,
            "agent_file": name,
            **state,
        }
        atomic_write_json(d / "state.json", body)
        for old in d.glob("agent-*.npz"):
            if old.name != name:
                old.unlink(missing_ok=True)
        return d / "state.json"

    def load_checkpoint(self) -> dict[str, Any] | None:
        """The last checkpoint's state (``None`` if there is none); checks the agent file."""
        path = self.checkpoint_dir / "state.json"
        if not path.exists():
            return None
        fix = f"delete {self.checkpoint_dir} to redo the high level, or rerun with --force"
        state = read_format_json(
            path,
            fmt=CHECKPOINT_FORMAT,
            version=FORMAT_VERSION,
            what="checkpoint",
            error=CheckpointError,
            fix=f"; {fix}",
        )
        for key in ("agent_file", "step", "phase", "env_rng", "rows"):
            if key not in state:
                raise CheckpointError(f"{path}: checkpoint lacks {key!r}; {fix}")
        agent = self.checkpoint_dir / str(state["agent_file"])
        if not agent.is_file():
            raise CheckpointError(f"{agent}: agent file of the checkpoint is missing; {fix}")
        state["agent_path"] = str(agent)
        return state


# --- plots (matplotlib, Agg) -----------------------------------------------------------------
def pyplot() -> Any:
    """pyplot on the Agg backend (imported here: matplotlib is an optional dependency)."""
    try:
        import matplotlib
    except ImportError as exc:
        raise ImportError('plots need matplotlib: pip install "dexgrip[plot]"') from exc
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def block_means(values: np.ndarray, block: int) -> tuple[np.ndarray, np.ndarray]:
    """``(episode at block end, mean)`` over full blocks of ``block`` (all, if fewer)."""
    v = np.asarray(values, dtype=np.float64)
    block = max(1, min(block, v.size))
    full = v.size // block
    means = v[: full * block].reshape(full, block).mean(axis=1) if full else np.array([])
    return (np.arange(1, full + 1) * block), means


def plot_skill_curves(
    curves: Mapping[str, Mapping[str, np.ndarray]], path: str | os.PathLike[str], block: int = 25
) -> Path:
    """Fig. 5 style: reward per step, mean over blocks of ``block`` episodes, one line each."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for label, c in curves.items():
        x, y = block_means(c["reward_per_step"], block)
        ax.plot(x, y, marker="o", ms=3, label=label)
    ax.set_xlabel("episode")
    ax.set_ylabel(f"reward per step (mean of {block} episodes)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return save_figure(fig, plt, path)


def plot_high_level(
    curves: Mapping[str, Mapping[str, np.ndarray]], path: str | os.PathLike[str]
) -> Path:
    """Fig. 7 style: high-level actions per learning episode, one line per run."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for label, c in curves.items():
        ep = np.asarray(c["episode"]) + 1
        ax.plot(ep, c["high_level_actions"], marker=".", label=label or None)
    ax.set_xlabel("learning episode")
    ax.set_ylabel("high-level actions")
    ax.grid(alpha=0.3)
    if any(curves):
        ax.legend(fontsize=7)
    return save_figure(fig, plt, path)


def save_figure(fig: Any, plt: Any, path: str | os.PathLike[str]) -> Path:
    buf = io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png", dpi=120)
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue())
