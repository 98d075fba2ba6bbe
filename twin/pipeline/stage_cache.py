"""Content-keyed stage cache of ``twin run`` (issue 13): a finished stage is kept, keyed by
what it was computed from, and reused by a later run that would compute the same thing.

A stage's **key** is the SHA-256 of (stage name, the resolved configuration the stage reads,
the keys of the stages whose outputs it reads, the code version: the package version and a
hash of the contents of the stage's source files). A change to a late stage's configuration
or code gives it (and every stage that reads it) a new key, while the earlier stages keep
theirs and are reused.

Layout under the cache root (``OUT/stages``):

* ``<name>-<key[:16]>/``: a finished stage: its outputs and ``stage.json`` (name, key, the
  configuration and inputs it was keyed on, its metrics, build time), written last, inside the
  folder, before the folder is renamed into place;
* ``.partial/<name>-<key[:16]>/``: a stage being built. A stage writes only here; on success
  ``stage.json`` is written (atomically) and the folder is renamed to its final name in one
  ``os.replace``, so an interrupted or failed stage never looks finished and is rebuilt from
  scratch by the next run (its partial folder is removed first).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
import shutil
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from twin.errors import TwinError
from twin.outputs import atomic_write

__all__ = [
    "MARKER",
    "Builder",
    "StageCache",
    "StageNode",
    "StageOutput",
    "StageSpec",
    "build_stage",
    "source_hash",
]

MARKER = "stage.json"
PARTIAL = ".partial"
REPO_ROOT = Path(__file__).resolve().parents[2]
"""The folder holding the ``twin`` and ``algorithms`` packages (source paths are relative)."""


def _package_version() -> str:
    try:
        from importlib.metadata import version

        return version("phenotwin")
    except Exception:  # not installed (a checkout on PYTHONPATH)
        return "unknown"


def source_hash(sources: Sequence[str], root: Path = REPO_ROOT) -> str:
    """SHA-256 of the contents of ``sources`` (files, or folders: every ``*.py`` in them),
    paths relative to ``root``, in sorted order. A missing source is an error (a typo in a
    stage's source list would otherwise key it on nothing)."""
    files: list[Path] = []
    for s in sources:
        p = root / s
        if p.is_dir():
            files.extend(sorted(p.rglob("*.py")))
        elif p.is_file():
            files.append(p)
        else:
            raise TwinError(f"stage source {s!r} does not exist under {root}")
    h = hashlib.sha256()
    for f in sorted(set(files)):
        h.update(str(f.relative_to(root)).encode())
        h.update(b"\0")
        h.update(f.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


@dataclass(frozen=True)
class StageOutput:
    """A finished stage: where its outputs are, its key, its metrics, whether this run reused
    it and how long it took to build [s] (when it was built, in whichever run built it:
    ``build_time_s`` wall, ``build_cpu_s`` CPU)."""

    name: str
    key: str
    path: Path
    metrics: dict[str, object]
    reused: bool
    build_time_s: float
    build_cpu_s: float = float("nan")
    """CPU time of the process that built it, over the build [s] (its own threads; a
    stage's own worker processes are not counted): with stages built in parallel a steadier
    measure of a stage's work than its wall time."""

    def file(self, name: str) -> Path:
        return self.path / name


@dataclass(frozen=True)
class StageSpec:
    """What a stage is keyed on: ``config`` (JSON-able resolved settings it reads), ``inputs``
    (the finished stages it reads) and ``sources`` (its code, paths relative to the repo)."""

    name: str
    config: Mapping[str, object]
    inputs: Sequence[StageOutput] = ()
    sources: Sequence[str] = ()
    extra_version: str = field(default="")

    def key(self, root: Path = REPO_ROOT) -> str:
        blob = {
            "name": self.name,
            "config": self.config,
            "inputs": {i.name: i.key for i in self.inputs},
            "code": {
                "package_version": _package_version(),
                "sources_sha256": source_hash(self.sources, root),
                "extra": self.extra_version,
            },
        }
        text = json.dumps(blob, sort_keys=True, separators=(",", ":"), default=str)
        return hashlib.sha256(text.encode()).hexdigest()


class StageCache:
    """Stages under ``root`` (module docstring). ``on_event(name, what)`` is told
    ``"reused"``, ``"building"`` and ``"built"`` per stage (a progress display)."""

    def __init__(
        self, root: str | Path, on_event: Callable[[str, str], None] | None = None
    ) -> None:
        self.root = Path(root)
        self.on_event = on_event or (lambda _n, _w: None)
        self.outputs: list[StageOutput] = []

    def _folder(self, name: str, key: str) -> Path:
        return self.root / f"{name}-{key[:16]}"

    def lookup(self, spec: StageSpec) -> StageOutput | None:
        """The finished stage of ``spec``'s key, or None (missing, or no marker: unfinished)."""
        key = spec.key()
        folder = self._folder(spec.name, key)
        try:
            marker = json.loads((folder / MARKER).read_text())
        except (OSError, json.JSONDecodeError):
            return None
        if marker.get("key") != key:
            return None
        return StageOutput(
            spec.name,
            key,
            folder,
            dict(marker.get("metrics", {})),
            True,
            marker["build_time_s"],
            float(marker.get("build_cpu_s", float("nan"))),
        )

    def run(self, spec: StageSpec, build: Builder) -> StageOutput:
        """Reuse the finished stage of ``spec``'s key, or build it: ``build(folder)`` writes
        its outputs into an empty partial folder and returns its flat metrics."""
        return self.run_all([(spec, build)])[0]

    def run_all(
        self, jobs: Sequence[tuple[StageSpec, Builder]], workers: int = 1
    ) -> list[StageOutput]:
        """:meth:`run` for independent stages (none reads another's output), in order
        (:meth:`run_graph` without dependencies)."""
        nodes = [
            StageNode(spec.name, (), functools.partial(_given, spec, build)) for spec, build in jobs
        ]
        done = self.run_graph(nodes, workers)
        return [done[spec.name] for spec, _ in jobs]

    def run_graph(self, nodes: Sequence[StageNode], workers: int = 1) -> dict[str, StageOutput]:
        """Every stage of ``nodes`` once the stages it reads (``after``) are finished: the
        finished ones reused, the others built here (``workers`` ≤ 1) or on up to ``workers``
        spawned processes (each ``build`` then must be picklable: a module-level function or
        a ``functools.partial`` of one). When a worker frees, the first ready node in
        ``nodes``' order is built next, so the order is the priority (e.g. a long stage that
        others wait for first). A failed build raises after the builds already running have
        finished, and each of those is kept (a re-run reuses them); the builds not yet
        started are not run. Returns the finished stages by name; :attr:`outputs` gets them
        in ``nodes``' order."""
        from concurrent.futures import FIRST_COMPLETED, Future, wait

        names = [n.name for n in nodes]
        if len(set(names)) != len(names):
            raise ValueError(f"stage names repeat: {names}")
        for n in nodes:
            missing = [d for d in n.after if d not in names]
            if missing:
                raise ValueError(f"stage {n.name!r} reads unknown stages {missing}")
        done: dict[str, StageOutput] = {}
        pending = list(nodes)
        specs: dict[str, tuple[StageSpec, Builder]] = {}
        running: dict[Future[StageOutput], str] = {}
        error: BaseException | None = None
        pool = spawn_pool_if(workers)
        try:
            while pending or running:
                started = True
                while started and error is None:  # start every node that can start now
                    started = False
                    for node in [n for n in pending if all(d in done for d in n.after)]:
                        if node.name not in specs:
                            specs[node.name] = node.make(done)
                        spec, build = specs[node.name]
                        found = self.lookup(spec)
                        if found is not None:
                            self.on_event(spec.name, "reused")
                            done[node.name] = found
                        elif pool is None:
                            self.on_event(spec.name, "building")
                            done[node.name] = build_stage(self.root, spec, build)
                            self.on_event(spec.name, "built")
                        elif len(running) < workers:
                            running[pool.submit(build_stage, self.root, spec, build)] = node.name
                            self.on_event(spec.name, "building")
                        else:
                            continue  # no free worker: a later node may still be reusable
                        pending.remove(node)
                        started = True
                        break  # readiness changed: scan again from the first node
                if not running:
                    if error is not None:
                        raise error
                    if pending:
                        raise ValueError(
                            f"stages {[n.name for n in pending]} wait on each other (a cycle)"
                        )
                    break
                finished, _ = wait(running, return_when=FIRST_COMPLETED)
                for f in finished:
                    name = running.pop(f)
                    exc = f.exception()
                    if exc is not None:
                        error = error or exc
                    else:
                        done[name] = f.result()
                        self.on_event(name, "built")
        finally:
            if pool is not None:
                pool.shutdown(wait=True, cancel_futures=True)
        if error is not None:
            raise error
        self.outputs.extend(done[n] for n in names)
        return done


@dataclasses.dataclass(frozen=True)
class StageNode:
    """A stage of a graph (:meth:`StageCache.run_graph`): ``make(done)`` gives its spec and
    build from the finished stages it reads (``after``, by name)."""

    name: str
    after: tuple[str, ...]
    make: Callable[[Mapping[str, StageOutput]], tuple[StageSpec, Builder]]


def _given(
    spec: StageSpec, build: Builder, _done: Mapping[str, StageOutput]
) -> tuple[StageSpec, Builder]:
    return spec, build


def spawn_pool_if(workers: int) -> Any:
    """A :func:`twin.process_pool.spawn_pool` of ``workers``, or None for ``workers`` ≤ 1."""
    if workers <= 1:
        return None
    from twin.process_pool import spawn_pool

    return spawn_pool(workers)


Builder = Callable[[Path], Mapping[str, object]]
"""A stage's build: ``build(folder)`` writes its outputs into ``folder`` and returns its flat
metrics."""


def build_stage(root: Path, spec: StageSpec, build: Builder) -> StageOutput:
    """Build ``spec``'s stage under the cache ``root``: in an empty partial folder, its marker
    written last, then renamed into place in one ``os.replace`` (module docstring)."""
    key = spec.key()
    final = root / f"{spec.name}-{key[:16]}"
    partial = root / PARTIAL / final.name
    if partial.exists():
        shutil.rmtree(partial)  # an interrupted earlier build of the same key
    partial.mkdir(parents=True)
    t0, c0 = time.perf_counter(), time.process_time()
    metrics = dict(build(partial))
    dt, cpu = time.perf_counter() - t0, time.process_time() - c0
    marker = {
        "name": spec.name,
        "key": key,
        "config": spec.config,
        "inputs": {i.name: i.key for i in spec.inputs},
        "sources": list(spec.sources),
        "build_time_s": dt,
        "build_cpu_s": cpu,
        "completed_unix_s": time.time(),
        "metrics": metrics,
    }
    text = json.dumps(marker, indent=1, sort_keys=True, default=str)
    atomic_write(partial / MARKER, lambda p: p.write_text(text))
    if final.exists():  # a stale folder without a valid marker
        shutil.rmtree(final)
    os.replace(partial, final)
    return StageOutput(spec.name, key, final, metrics, False, dt, cpu)
