"""Crash isolation of the local executor: a bad file costs one record, never the run."""

from __future__ import annotations

import os
import signal
import time

import pytest

from rigbench.curation.executors import LocalExecutor, make_executor
from rigbench.curation.work import FileResult, FileTask, WorkConfig


def behave(task: FileTask, config: WorkConfig) -> FileResult:
    """A stand-in for the per-file work whose behaviour is named by the file."""
    name = task.path
    if name == "abort":
        os.abort()
    if name == "exit":
        os._exit(3)
    if name == "hang":
        time.sleep(3600)
    if name == "oomkill":
        os.kill(os.getpid(), signal.SIGKILL)
    if name == "segv":
        os.kill(os.getpid(), signal.SIGSEGV)
    if name == "alloc":
        bytearray(1 << 40)  # 1 TiB: MemoryError under any sane limit
    return FileResult(task.path, task.content_id, "accepted", asset_id=f"pid{os.getpid()}")


def _tasks(names: list[str]) -> list[FileTask]:
    return [FileTask(n, n, "fbx", f"id-{n}") for n in names]


def _run(executor: LocalExecutor, names: list[str]) -> dict[str, FileResult]:
    results = list(executor.map(_tasks(names), WorkConfig(), fn=behave))
    assert len(results) == len(names)
    return {r.path: r for r in results}


def test_crashes_hangs_and_oom_cost_one_file_each():
    names = ["a", "abort", "b", "exit", "c", "hang", "d", "oomkill", "e", "segv", "f", "alloc", "g"]
    t0 = time.monotonic()
    out = _run(LocalExecutor(workers=2, timeout=1.0, memory_limit=4 << 30), names)
    assert time.monotonic() - t0 < 20
    expected = {"abort": "loader_crash", "exit": "loader_crash", "segv": "loader_crash", "hang": "timeout",
                "oomkill": "out_of_memory", "alloc": "out_of_memory"}
    for name, reason in expected.items():
        assert out[name].status == "failed", name
        assert out[name].reason == reason, (name, out[name].detail)
    for name in "abcdefg":
        assert out[name].status == "accepted"
    assert "SIGABRT" in out["abort"].detail and "status 3" in out["exit"].detail


def test_workers_are_recycled_after_max_tasks():
    out = _run(LocalExecutor(workers=1, timeout=None, max_tasks_per_child=2), list("abcde"))
    pids = [out[n].asset_id for n in "abcde"]
    assert pids[0] == pids[1] != pids[2] == pids[3] != pids[4]


def test_unknown_executor_is_a_one_line_error():
    from rigbench.errors import RigbenchError

    with pytest.raises(RigbenchError, match="unknown executor 'spark'"):
        make_executor("spark", 1, None)


def test_unreachable_ray_address_fails_fast_with_one_line():
    ray = pytest.importorskip("ray", reason="ray is an optional extra: pip install 'rigbench[ray]'")
    from rigbench.errors import RigbenchError

    if ray.is_initialized():
        pytest.skip("a Ray instance is already running in this process")
    t0 = time.monotonic()
    with pytest.raises(RigbenchError, match=r"cannot reach Ray at 127\.0\.0\.1:1"):
        make_executor("ray", None, 10.0, ray_address="127.0.0.1:1")
    assert time.monotonic() - t0 < 10
