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


THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
"""The environment variables that size the OpenMP and BLAS thread pools of the libraries
loaded after they are set (open3d's OpenMP, numba's, numpy's OpenBLAS)."""


def _start_worker(parent_pid: int, threads: int | None) -> None:
    """Worker initializer: die with the parent (:func:`_die_with_parent`) and, given
    ``threads``, cap the worker's OpenMP and BLAS pools at that many threads: in the
    environment for the libraries loaded later and, through ``threadpoolctl``, in those the
    worker's start-up already loaded."""
    _die_with_parent(parent_pid)
    if threads is not None:
        for name in THREAD_VARIABLES:
            os.environ[name] = str(threads)
        from threadpoolctl import threadpool_limits

        threadpool_limits(limits=threads)


def _die_with_parent(parent_pid: int) -> None:
    """SIGTERM to this process when its parent exits (Linux)."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        except (OSError, AttributeError):  # no prctl: the workers finish their task first
            return
    if os.getppid() != parent_pid:  # the parent died before the request took effect
        os._exit(1)


def spawn_pool(workers: int, threads_per_worker: int | None = None) -> ProcessPoolExecutor:
    """A pool of ``workers`` ≥ 1 spawned processes that die with this one.

    ``threads_per_worker``: cap each worker's OpenMP and BLAS thread pools (None: the
    libraries' defaults, one thread per core each). Workers that already fill the cores
    should run one thread each: their pools' threads otherwise spin-wait beside the other
    workers (``twin bench nbv``'s cells: 16 % less CPU with one thread, ``BENCHMARKS.md``)."""
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    if threads_per_worker is not None and threads_per_worker < 1:
        raise ValueError(f"threads_per_worker must be at least 1, got {threads_per_worker}")
    return ProcessPoolExecutor(
        max_workers=workers,
        mp_context=multiprocessing.get_context("spawn"),
        initializer=_start_worker,
        initargs=(os.getpid(), threads_per_worker),
    )
