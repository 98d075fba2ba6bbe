"""Where ``twin bench nbv`` runs its cells: one interface, three executors.

An executor takes a picklable function and the items (cells) to apply it to, and yields
``(item, result)`` pairs as they finish, in any order; ``result`` is the function's return
value or the exception that ended the call (a worker that died included), so the caller
(:func:`twin.pipeline.bench_nbv.sweep`) applies the same resume, write and failure rules to
every executor:

- :class:`InProcessExecutor`: one item after another in this process (``--workers 1``);
- :class:`LocalProcessExecutor`: a pool of ``workers`` spawned processes (the default);
- :class:`RayExecutor`: one Ray task per item (one CPU each) on a Ray cluster: the cluster
  at ``address`` (``ray.init(address=...)``: ``"auto"``, or ``"ray://host:10001"``), a Ray
  session this process already started (``ray.init(...)`` before the sweep), or else a
  single-node cluster that it starts with ``workers`` CPUs and shuts down at the end. Ray is
  an optional extra (``pip install 'phenotwin[ray]'``); on a remote cluster, the project
  must be importable on every node (installed there, or shipped with Ray's ``runtime_env``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import as_completed
from typing import Any, Protocol, TypeVar

from twin.errors import ConfigError

_T = TypeVar("_T")
EXECUTORS = ("local", "ray")
"""The names ``--executor`` accepts (``local``: in-process for one worker, else a pool)."""


class CellExecutor(Protocol):
    """Applies ``fn`` to every item; yields ``(item, return value or exception)`` as each
    call finishes."""

    def run(
        self, fn: Callable[[_T], Any], items: Sequence[_T]
    ) -> Iterator[tuple[_T, Any | BaseException]]: ...


class InProcessExecutor:
    """Every item in this process, in order."""

    def run(
        self, fn: Callable[[_T], Any], items: Sequence[_T]
    ) -> Iterator[tuple[_T, Any | BaseException]]:
        for item in items:
            try:
                yield item, fn(item)
            except Exception as exc:  # handed to the caller as that item's failure
                yield item, exc


class LocalProcessExecutor:
    """A pool of ``workers`` processes (:func:`twin.process_pool.spawn_pool`: spawned, so no
    state inherited from this one, and gone with this process), each with one OpenMP and one
    BLAS thread: the workers are the parallelism (a Ray task gets one thread from Ray)."""

    def __init__(self, workers: int) -> None:
        if workers < 1:
            raise ConfigError(f"--workers {workers}; allowed: >= 1")
        self.workers = workers

    def run(
        self, fn: Callable[[_T], Any], items: Sequence[_T]
    ) -> Iterator[tuple[_T, Any | BaseException]]:
        if not items:
            return
        from twin.process_pool import spawn_pool

        with spawn_pool(self.workers, threads_per_worker=1) as pool:
            futures = {pool.submit(fn, item): item for item in items}
            for f in as_completed(futures):
                exc = f.exception()
                yield futures[f], (exc if exc is not None else f.result())


RAY_START_ATTEMPTS = 3
"""Tries at starting a single-node Ray cluster: Ray gives its raylet a fixed 30 s to
register, which a heavily loaded machine can miss."""


def start_local_ray(num_cpus: int, attempts: int = RAY_START_ATTEMPTS) -> None:
    """``ray.init(num_cpus=num_cpus)``: a new single-node cluster (not Ray's local mode),
    tried up to ``attempts`` times when its node times out during start-up."""
    import ray

    for attempt in range(attempts):
        try:
            ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
            return
        except Exception as exc:  # Ray raises a bare Exception for the start-up timeout
            ray.shutdown()
            if "timed out during startup" not in str(exc) or attempt == attempts - 1:
                raise


class RayExecutor:
    """One Ray task per item (module docstring). ``address``: the cluster to join (``None``:
    the running Ray session, or a new single-node one with ``workers`` CPUs)."""

    def __init__(self, address: str | None = None, workers: int = 2) -> None:
        self.address = address
        self.workers = workers

    def run(
        self, fn: Callable[[_T], Any], items: Sequence[_T]
    ) -> Iterator[tuple[_T, Any | BaseException]]:
        try:
            import ray
        except ImportError:
            raise ConfigError(
                "--executor ray needs Ray: pip install 'phenotwin[ray]' (or pip install ray)"
            ) from None
        if not items:
            return
        started = False
        if not ray.is_initialized():
            if self.address is None:
                start_local_ray(self.workers)
            else:
                ray.init(address=self.address, log_to_driver=False)
            started = True
        try:
            task = ray.remote(num_cpus=1, max_retries=0)(fn)
            pending = {task.remote(item): item for item in items}
            while pending:
                done, _ = ray.wait(list(pending), num_returns=1)
                for ref in done:
                    item = pending.pop(ref)
                    try:
                        yield item, ray.get(ref)
                    except Exception as exc:  # the task's error, or its worker died
                        yield item, exc
        finally:
            if started:
                ray.shutdown()


def make_executor(name: str, workers: int, ray_address: str | None = None) -> CellExecutor:
    """The executor ``--executor name`` selects (module docstring)."""
    if name not in EXECUTORS:
        raise ConfigError(f"--executor {name!r}; allowed: {', '.join(EXECUTORS)}")
    if ray_address is not None and name != "ray":
        raise ConfigError(f"--ray-address {ray_address!r} needs --executor ray")
    if workers < 1:
        raise ConfigError(f"--workers {workers}; allowed: >= 1")
    if name == "ray":
        return RayExecutor(ray_address, workers)
    return InProcessExecutor() if workers == 1 else LocalProcessExecutor(workers)
