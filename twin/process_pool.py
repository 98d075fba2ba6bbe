"""The project's one way to start worker processes (``twin run``'s parallel stages, ``twin
bench nbv``'s local executor): a :class:`~concurrent.futures.ProcessPoolExecutor` on the
``spawn`` context (no state inherited from the parent: MuJoCo, EGL and OpenMP are not
fork-safe) whose workers die with their parent.

A worker busy on a long task only notices a dead parent when it asks for the next one, so a
parent killed by a signal other than SIGINT (which reaches the whole process group) would
leave its workers running for minutes; on Linux each worker asks the kernel to send it SIGTERM
when its parent exits (``prctl(PR_SET_PDEATHSIG)``). Elsewhere the workers finish their task
first, as before.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
from concurrent.futures import ProcessPoolExecutor

__all__ = ["spawn_pool"]

_PR_SET_PDEATHSIG = 1


def _die_with_parent(parent_pid: int) -> None:
    """Worker initializer: SIGTERM to this process when its parent exits (Linux)."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        except (OSError, AttributeError):  # no prctl: the workers finish their task first
            return
    if os.getppid() != parent_pid:  # the parent died before the request took effect
        os._exit(1)


def spawn_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` ≥ 1 spawned processes that die with this one."""
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    return ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_die_with_parent,
        initargs=(os.getpid(),),
    )
