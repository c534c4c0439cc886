"""Worker processes that die with the process that started them.

A pool worker whose parent is killed (``kill -9``) must not go on training and writing into
a run folder that a resumed run is now working on. :func:`worker_pool` makes a spawned
:class:`~concurrent.futures.ProcessPoolExecutor` whose workers end when their parent ends:

- on Linux the kernel sends them ``SIGKILL`` the moment the parent exits
  (``prctl(PR_SET_PDEATHSIG)``, set in the worker's initializer);
- everywhere, a daemon thread in each worker checks ``os.getppid()`` every
  :data:`PARENT_POLL_S` seconds and ends the worker once the parent is gone (other systems,
  and a parent that died before the initializer ran).

A progress queue, if any, is handed to the workers at their start (no ``Manager`` process,
which would outlive a killed parent), and read in the workers as :func:`progress_queue`.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

__all__ = [
    "PARENT_POLL_S",
    "die_with_parent",
    "new_progress_queue",
    "progress_queue",
    "worker_pool",
]

#: Seconds between two checks of a worker that its parent still lives.
PARENT_POLL_S = 0.25
_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
_progress: Any = None


def die_with_parent(parent_pid: int, poll_s: float = PARENT_POLL_S) -> None:
    """End this process when the process ``parent_pid`` (its parent) ends.

    Linux: ``SIGKILL`` from the kernel when the parent exits; all systems: a daemon thread
    that polls ``os.getppid()`` every ``poll_s`` seconds and exits the process.
    """
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # no libc symbol: the thread below still watches
            pass
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)
    watcher = threading.Thread(
        target=_watch_parent, args=(parent_pid, poll_s), name="dexgrip-parent-watch", daemon=True
    )
    watcher.start()


def _watch_parent(parent_pid: int, poll_s: float) -> None:
    while True:
        time.sleep(poll_s)
        if os.getppid() != parent_pid:
            os._exit(1)


def _init_worker(parent_pid: int, queue: Any) -> None:
    """Pool initializer: die with the parent; keep the progress queue for the jobs."""
    global _progress
    die_with_parent(parent_pid)
    if queue is not None:
        queue.cancel_join_thread()  # an unread progress report never blocks a worker's exit
    _progress = queue


def progress_queue() -> Any:
    """In a worker of :func:`worker_pool`: the queue it was given (or None)."""
    return _progress


def worker_pool(max_workers: int, *, progress: Any = None) -> ProcessPoolExecutor:
    """A spawned process pool whose workers die with this process.

    ``progress``: a queue made by :func:`new_progress_queue`, readable in the jobs with
    :func:`progress_queue`.
    """
    return ProcessPoolExecutor(
        max_workers=max_workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_init_worker,
        initargs=(os.getpid(), progress),
    )


def new_progress_queue() -> Any:
    """A queue for :func:`worker_pool`'s ``progress`` (a spawn-context ``Queue``)."""
    return multiprocessing.get_context("spawn").Queue()
