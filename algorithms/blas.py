"""Thread control for numpy's BLAS around thin, many-call numerical kernels."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

_CONTROLLER: list[Any] = []


@contextmanager
def blas_single_threaded() -> Iterator[None]:
    """Run numpy's BLAS single-threaded inside the block.

    OpenBLAS splits even thin products (``(n, 3) @ (3, 3)``) over worker threads that
    spin-wait after each call; on a 2-core machine next to Embree's thread pool or another
    busy process they stall every call (measured: a 921k × 3 by 3 × 3 matmul 4 ms → 200 ms;
    Algorithm 1 on the tomato plant 0.36 s → 0.5-0.6 s). One thread is as fast on an idle
    machine and gives the same numbers. Uses ``threadpoolctl``; the controller is created once,
    on first use (after open3d has loaded its own BLAS).
    """
    from threadpoolctl import ThreadpoolController

    if not _CONTROLLER:
        _CONTROLLER.append(ThreadpoolController())
    with _CONTROLLER[0].limit(limits=1, user_api="blas"):
        yield
