"""The content-keyed stage cache of ``twin run`` on toy stages: a re-run reuses every stage, a
changed late-stage key rebuilds that stage and the ones after it only, a source change
changes the key, and an interrupted or failed build never looks finished."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from twin.pipeline.stage_cache import MARKER, PARTIAL, StageCache, StageSpec, source_hash


def _pipeline(cache: StageCache, cfg: dict[str, int], calls: list[str]) -> dict[str, object]:
    """a → b → c, each writing one file and counting its builds in ``calls``."""

    def build(name: str, value: int):  # type: ignore[no-untyped-def]
        def b(folder):  # type: ignore[no-untyped-def]
            calls.append(name)
            (folder / "out.txt").write_text(str(value))
            return {"value": value}

        return b

    a = cache.run(StageSpec("a", {"x": cfg["a"]}), build("a", cfg["a"]))
    b = cache.run(StageSpec("b", {"x": cfg["b"]}, inputs=(a,)), build("b", cfg["b"]))
    c = cache.run(StageSpec("c", {"x": cfg["c"]}, inputs=(b,)), build("c", cfg["c"]))
    return {"a": a, "b": b, "c": c}


def test_rerun_reuses_and_a_late_change_rebuilds_only_the_late_stages(tmp_path) -> None:
    calls: list[str] = []
    cfg = {"a": 1, "b": 2, "c": 3}
    first = _pipeline(StageCache(tmp_path), cfg, calls)
    assert calls == ["a", "b", "c"]
    again = _pipeline(StageCache(tmp_path), cfg, calls)
    assert calls == ["a", "b", "c"]  # nothing rebuilt
    assert all(o.reused for o in again.values())  # type: ignore[attr-defined]
    assert {k: o.key for k, o in again.items()} == {k: o.key for k, o in first.items()}  # type: ignore[attr-defined]
    _pipeline(StageCache(tmp_path), {**cfg, "c": 30}, calls)
    assert calls == ["a", "b", "c", "c"]
    _pipeline(StageCache(tmp_path), {**cfg, "b": 20}, calls)
    assert calls == ["a", "b", "c", "c", "b", "c"]  # b's new key changes c's too
    # the earlier configuration is still cached beside the new one
    _pipeline(StageCache(tmp_path), cfg, calls)
    assert calls == ["a", "b", "c", "c", "b", "c"]
    marker = json.loads((again["c"].path / MARKER).read_text())  # type: ignore[attr-defined]
    assert marker["inputs"] == {"b": again["b"].key}  # type: ignore[attr-defined]
    assert (again["c"].path / "out.txt").read_text() == "3"  # type: ignore[attr-defined]


@pytest.mark.parametrize("exc", [KeyboardInterrupt, RuntimeError])
def test_an_interrupted_stage_never_looks_finished(tmp_path, exc) -> None:
    cache = StageCache(tmp_path)
    spec = StageSpec("s", {"x": 1})

    def boom(folder):  # type: ignore[no-untyped-def]
        (folder / "half.txt").write_text("half")
        raise exc()

    with pytest.raises(exc):
        cache.run(spec, boom)
    assert cache.lookup(spec) is None
    finished = [p for p in tmp_path.iterdir() if p.name != PARTIAL]
    assert finished == []  # only the partial folder exists
    calls = []

    def ok(folder):  # type: ignore[no-untyped-def]
        calls.append(sorted(p.name for p in folder.iterdir()))
        return {}

    out = cache.run(spec, ok)
    assert calls == [[]]  # rebuilt from an empty folder, not on the half-written one
    assert not out.reused and (out.path / MARKER).is_file()


def test_a_folder_without_its_marker_is_rebuilt(tmp_path) -> None:
    cache = StageCache(tmp_path)
    spec = StageSpec("s", {"x": 1})
    out = cache.run(spec, lambda f: {"n": 1})
    (out.path / MARKER).unlink()
    assert cache.lookup(spec) is None
    again = cache.run(spec, lambda f: {"n": 2})
    assert not again.reused and again.metrics == {"n": 2}


def test_source_hash_follows_the_contents(tmp_path) -> None:
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "m.py").write_text("x = 1\n")
    (tmp_path / "one.py").write_text("y = 1\n")
    h1 = source_hash(["pkg", "one.py"], tmp_path)
    assert source_hash(["one.py", "pkg"], tmp_path) == h1  # order-free
    (tmp_path / "pkg" / "m.py").write_text("x = 2\n")
    assert source_hash(["pkg", "one.py"], tmp_path) != h1
    with pytest.raises(Exception, match="does not exist"):
        source_hash(["nope.py"], tmp_path)


def test_a_source_change_changes_the_stage_key(tmp_path) -> None:
    a = StageSpec("s", {"x": 1}, sources=("twin/pipeline/stage_cache.py",))
    b = StageSpec("s", {"x": 1}, sources=("twin/pipeline/mpc.py",))
    assert a.key() != b.key()
    assert a.key() == StageSpec("s", {"x": 1}, sources=("twin/pipeline/stage_cache.py",)).key()


def _write_pid(value: int, folder):  # type: ignore[no-untyped-def]
    """A picklable stage build (module level) for the worker processes: its process id."""
    import os

    (folder / "out.txt").write_text(str(value))
    return {"value": value, "pid": os.getpid()}


def _fail_after(delay_s: float, folder):  # type: ignore[no-untyped-def]
    import time

    time.sleep(delay_s)
    raise RuntimeError("stage build failed on purpose")


def test_independent_stages_built_on_workers_equal_the_serial_build(tmp_path) -> None:
    import functools
    import os

    jobs = [(StageSpec(f"s{i}", {"x": i}), functools.partial(_write_pid, i)) for i in range(3)]
    serial = StageCache(tmp_path / "serial").run_all(jobs, workers=1)
    parallel = StageCache(tmp_path / "parallel").run_all(jobs, workers=2)
    assert [o.name for o in parallel] == ["s0", "s1", "s2"]  # in the jobs' order
    assert [o.key for o in parallel] == [o.key for o in serial]
    assert [o.metrics["value"] for o in parallel] == [0, 1, 2]
    assert all(o.metrics["pid"] == os.getpid() for o in serial)
    assert all(o.metrics["pid"] != os.getpid() for o in parallel)  # built on the workers
    assert all((o.path / MARKER).is_file() and not o.reused for o in parallel)
    again = StageCache(tmp_path / "parallel").run_all(jobs, workers=2)
    assert all(o.reused for o in again)


def test_a_failed_worker_build_raises_and_keeps_the_finished_stages(tmp_path) -> None:
    import functools

    cache = StageCache(tmp_path)
    jobs = [
        (StageSpec("ok", {"x": 0}), functools.partial(_write_pid, 0)),
        (StageSpec("bad", {"x": 1}), functools.partial(_fail_after, 0.5)),
    ]
    with pytest.raises(RuntimeError, match="on purpose"):
        cache.run_all(jobs, workers=2)
    assert StageCache(tmp_path).lookup(jobs[0][0]) is not None  # kept: a re-run reuses it
    assert StageCache(tmp_path).lookup(jobs[1][0]) is None
    assert not list(tmp_path.glob("bad-*"))  # the failed stage never looks finished


def test_pool_workers_die_with_their_parent(tmp_path) -> None:
    """A parent killed by SIGKILL (no chance to clean up) takes its pool's busy workers with
    it (Linux: PR_SET_PDEATHSIG), instead of leaving them running their task."""
    import os
    import signal
    import subprocess
    import sys
    import time

    if not sys.platform.startswith("linux"):
        pytest.skip("PR_SET_PDEATHSIG is Linux's")
    pid_file = tmp_path / "worker.pid"
    code = (
        "import os, time, sys\n"
        "from twin.process_pool import spawn_pool\n"
        "from tests.test_stage_cache import _sleep_and_report\n"
        f"pool = spawn_pool(1)\nf = pool.submit(_sleep_and_report, {str(pid_file)!r})\n"
        "time.sleep(600)\n"
    )
    root = Path(__file__).resolve().parents[1]
    env = {**os.environ, "PYTHONPATH": f"{root}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    parent = subprocess.Popen([sys.executable, "-c", code], cwd=root, env=env)
    try:
        t0 = time.monotonic()
        while not pid_file.is_file() and time.monotonic() - t0 < 60:
            time.sleep(0.1)
        assert pid_file.is_file(), "the worker never started"
        worker = int(pid_file.read_text())
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait()
        t0 = time.monotonic()
        while _alive(worker) and time.monotonic() - t0 < 10:
            time.sleep(0.05)
        assert not _alive(worker), "the worker outlived its parent"
    finally:
        if parent.poll() is None:
            parent.kill()


def _thread_caps() -> tuple[list[str | None], int]:
    """In a worker: the thread variables and the most threads numpy's BLAS would use."""
    import numpy as np  # noqa: F401  (its BLAS loaded)
    from threadpoolctl import threadpool_info

    from twin.process_pool import THREAD_VARIABLES

    blas = [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]
    return [os.environ.get(v) for v in THREAD_VARIABLES], max(blas)


def test_a_pool_can_cap_its_workers_threads(monkeypatch: pytest.MonkeyPatch) -> None:
    """``threads_per_worker=1``: the workers' OpenMP/BLAS variables say 1 and numpy's BLAS,
    loaded already, runs one thread; without it the workers keep the libraries' defaults."""
    from twin.process_pool import THREAD_VARIABLES, spawn_pool

    for name in THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    with spawn_pool(1, threads_per_worker=1) as pool:
        assert pool.submit(_thread_caps).result(timeout=120) == (["1", "1", "1"], 1)
    with spawn_pool(1) as pool:
        variables, _ = pool.submit(_thread_caps).result(timeout=120)
    assert variables == [None, None, None]
    with pytest.raises(ValueError, match="threads_per_worker"):
        spawn_pool(1, threads_per_worker=0)


def _sleep_and_report(path: str) -> None:
    import os
    import time

    Path(path).write_text(str(os.getpid()))
    time.sleep(600)


def _alive(pid: int) -> bool:
    import os

    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (exited, not yet reaped by init) counts as dead
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def test_a_stage_graph_builds_each_stage_after_what_it_reads(tmp_path) -> None:
    """a, b independent; c reads both; d reads c: on 2 workers as here (1 worker) the same
    keys and values, c's key carrying a's and b's keys, and a re-run reuses all four."""
    import functools

    from twin.pipeline.stage_cache import StageNode

    def nodes(calls: list[str]):  # type: ignore[no-untyped-def]
        def make(name, value, after):  # type: ignore[no-untyped-def]
            def m(done):  # type: ignore[no-untyped-def]
                calls.append(name)
                inputs = tuple(done[a] for a in after)
                vals = [int(i.metrics["value"]) for i in inputs] + [value]
                spec = StageSpec(name, {"v": value}, inputs=inputs)
                return spec, functools.partial(_write_pid, sum(vals))

            return StageNode(name, tuple(after), m)

        return [
            make("d", 1000, ["c"]),
            make("a", 1, []),
            make("b", 10, []),
            make("c", 100, ["a", "b"]),
        ]

    serial = StageCache(tmp_path / "serial").run_graph(nodes([]), workers=1)
    calls: list[str] = []
    par = StageCache(tmp_path / "par").run_graph(nodes(calls), workers=2)
    assert {k: v.metrics["value"] for k, v in par.items()} == {"a": 1, "b": 10, "c": 111, "d": 1111}
    assert {k: v.key for k, v in par.items()} == {k: v.key for k, v in serial.items()}
    assert calls.index("c") > max(calls.index("a"), calls.index("b")) and calls[-1] == "d"
    again = StageCache(tmp_path / "par").run_graph(nodes([]), workers=2)
    assert all(o.reused for o in again.values())
    with pytest.raises(ValueError, match="unknown stages"):
        StageCache(tmp_path / "x").run_graph([StageNode("e", ("nope",), lambda d: None)])  # type: ignore[arg-type,return-value]
