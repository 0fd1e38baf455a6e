"""Executors: run the per-file function over many files, isolating each file.

``LocalExecutor`` keeps its own worker processes (one task at a time each,
over a pipe) rather than a ``ProcessPoolExecutor``: a pool breaks as a
whole when one worker dies and cannot kill one hung task, while here a
worker that segfaults, aborts, is OOM-killed or runs past the per-file
timeout costs only its current file (``loader_crash`` / ``out_of_memory``
/ ``timeout``) and is replaced. ``RayExecutor`` runs the same function as
Ray tasks. Both yield results in completion order; the caller sorts.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import time
from collections import deque
from collections.abc import Callable, Collection, Iterator, Sequence
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any

from ..errors import RigbenchError
from .cache import ResultCache
from .prestart import PRELOAD
from .work import FileResult, FileTask, WorkConfig, failure, process_file, warm_up

__all__ = ["LocalExecutor", "RayExecutor", "make_executor"]

Work = Callable[[FileTask, WorkConfig], FileResult]

_READY = "ready"  # a worker's first message: it started, so a later death is its file's fault
_MAX_START_FAILURES = 3
_START_TIMEOUT = 120.0  # seconds a fresh worker may take to import rigbench and say it is ready

def _worker_main(conn: Connection, fn: Work, config: WorkConfig, memory_limit: int | None,
                 cache: ResultCache | None) -> None:
    if memory_limit:
        import resource

        # An address-space cap makes a runaway allocation a MemoryError in
        # this worker (recorded as out_of_memory) instead of an OOM kill.
        resource.setrlimit(resource.RLIMIT_AS, (memory_limit, memory_limit))
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    if fn is process_file:
        warm_up(config)
    conn.send(_READY)
    while True:
        try:
            task = conn.recv()
        except EOFError:
            return
        if task is None:
            return
        try:
            result = fn(task, config)
        except MemoryError:
            result = failure(task, "out_of_memory", "ran out of memory while processing")
        if cache is not None and result.status != "failed":
            # Written here, not by the parent: the row never crosses the pipe
            # and the parent's work per file stays tiny however many workers run.
            try:
                cache.put(result)
                result.row = None
            except OSError:
                pass  # the parent writes it instead
        conn.send(result)


def _death(exitcode: int | None, killed_by_us: bool) -> tuple[str, str]:
    if exitcode is not None and exitcode < 0:
        sig = -exitcode
        name = signal.Signals(sig).name if sig in signal.valid_signals() else str(sig)
        if sig == signal.SIGKILL and not killed_by_us:
            # Nothing in rigbench sends SIGKILL to a busy worker except the
            # timeout path; the kernel's OOM killer does.
            return "out_of_memory", "worker was killed (SIGKILL, most likely out of memory) while processing"
        return "loader_crash", f"worker died with {name} while processing"
    return "loader_crash", f"worker exited with status {exitcode} while processing"


@dataclass
class _Slot:
    process: Any
    conn: Connection
    task: FileTask | None = None
    started: float = 0.0
    done: int = 0
    ready: bool = False


class LocalExecutor:
    """Crash-isolated local worker processes.

    workers: number of processes; timeout: seconds per file (None: no limit);
    max_tasks_per_child: recycle a worker after this many files (bounds
    leaks in native libraries); memory_limit: bytes of address space per
    worker (None: no cap).
    """

    def __init__(self, workers: int | None = None, timeout: float | None = 120.0,
                 max_tasks_per_child: int = 200, memory_limit: int | None = None) -> None:
        self.workers = max(1, workers or os.cpu_count() or 1)
        self.timeout = timeout
        self.max_tasks_per_child = max_tasks_per_child
        self.memory_limit = memory_limit
        self._cache: ResultCache | None = None
        # forkserver: workers fork from a clean, single-threaded server that
        # has rigbench and numpy imported, so starting (and restarting after a
        # crash) is cheap and never inherits the parent's threads (progress bar).
        self._ctx = mp.get_context("forkserver")
        self._ctx.set_forkserver_preload(list(PRELOAD))

    def prestart(self, formats: Collection[str] | None = None, inputs: int | None = None) -> None:
        """Start the fork server (its imports take seconds) in the background, e.g. while inputs are hashed.

        ``formats``: the loader formats the run will see (None: all);
        ``inputs``: how many files it has; the fork server then preloads
        only what such a run needs (``prestart.preload_for``). A fork server
        that is already running is reused as it is.
        """
        from .prestart import start

        start(formats, inputs)

    def _spawn(self, fn: Work, config: WorkConfig) -> _Slot:
        parent, child = self._ctx.Pipe(duplex=True)
        proc = self._ctx.Process(target=_worker_main, args=(child, fn, config, self.memory_limit, self._cache),
                                 daemon=True)
        proc.start()
        child.close()
        return _Slot(proc, parent)

    @staticmethod
    def _stop(slot: _Slot, kill: bool = False) -> None:
        if kill and slot.process.is_alive():
            slot.process.kill()
        else:
            try:
                slot.conn.send(None)
            except (OSError, BrokenPipeError):
                pass
        slot.process.join(5)
        if slot.process.is_alive():
            slot.process.kill()
            slot.process.join()
        slot.conn.close()

    def map(self, tasks: Sequence[FileTask], config: WorkConfig, fn: Work = process_file,
            cache: ResultCache | None = None) -> Iterator[FileResult]:
        """Yield one ``FileResult`` per task, in completion order.

        With ``cache``, workers store each verdict and row themselves and
        yield results without their row (``row_bytes`` set).

        A task's clock starts when its worker is ready, so the timeout never
        counts a worker's start-up. A worker that dies before it is ready
        (a broken environment, not a bad file) hands its file to a fresh
        worker; after a few such deaths in a row the run stops with a
        ``RigbenchError``.
        """
        self._cache = cache
        pending = deque(tasks)
        slots = [self._spawn(fn, config) for _ in range(min(self.workers, len(pending)))]
        start_failures = 0
        try:
            while pending or any(s.task is not None for s in slots):
                for i, slot in enumerate(slots):
                    if slot.task is None and pending:
                        if slot.done >= self.max_tasks_per_child or not slot.process.is_alive():
                            self._stop(slot)
                            slot = slots[i] = self._spawn(fn, config)
                        slot.task, slot.started = pending.popleft(), time.monotonic()
                        try:
                            slot.conn.send(slot.task)
                        except OSError:  # died while idle: the next wait sees it, the file is retried
                            pass
                busy = [s for s in slots if s.task is not None]
                deadlines = [s.started + (self.timeout if s.ready else _START_TIMEOUT) for s in busy
                             if s.ready is False or self.timeout is not None]
                wait_s = max(0.0, min(deadlines) - time.monotonic()) if deadlines else None
                ready = set(wait([s.conn for s in busy] + [s.process.sentinel for s in busy], timeout=wait_s))
                for i, slot in enumerate(slots):
                    task = slot.task
                    if task is None:
                        continue
                    result = None
                    while result is None and (slot.conn in ready or slot.conn.poll()):
                        ready.discard(slot.conn)
                        try:
                            message = slot.conn.recv()
                        except (EOFError, OSError):
                            break
                        if message == _READY:
                            slot.ready, slot.started, start_failures = True, time.monotonic(), 0
                        else:
                            result = message
                    if result is not None:
                        slot.task, slot.done = None, slot.done + 1
                        yield result
                        continue
                    now = time.monotonic()
                    dead = slot.process.sentinel in ready or not slot.process.is_alive()
                    if not slot.ready and (dead or now - slot.started >= _START_TIMEOUT):
                        start_failures += 1
                        if start_failures > _MAX_START_FAILURES:
                            raise RigbenchError(
                                f"worker processes fail to start (exit code {slot.process.exitcode}); "
                                "run curation from a script or the rigbench command, not from stdin")
                        pending.appendleft(task)
                    elif dead:
                        slot.process.join()
                        reason, detail = _death(slot.process.exitcode, killed_by_us=False)
                        yield failure(task, reason, detail, total_s=now - slot.started)
                    elif slot.ready and self.timeout is not None and now - slot.started >= self.timeout:
                        yield failure(task, "timeout", f"no result within the {self.timeout:g} s per-file timeout",
                                      total_s=now - slot.started)
                    else:
                        continue
                    self._stop(slot, kill=True)
                    slots[i] = self._spawn(fn, config)
        finally:
            for slot in slots:
                if not slot.conn.closed:
                    self._stop(slot, kill=slot.task is not None)


class RayExecutor:
    """The same per-file function as Ray tasks (``pip install 'rigbench[ray]'``).

    address: a Ray cluster address (None: connect to the one this process
    already initialised, else start a local one); timeout: seconds per file.
    """

    def __init__(self, address: str | None = None, timeout: float | None = 120.0) -> None:
        try:
            import ray
        except ImportError as err:
            raise RigbenchError("--executor ray needs Ray: pip install 'rigbench[ray]'") from err
        self._ray = ray
        if not ray.is_initialized():
            if address and address != "auto":
                _check_reachable(address)
            try:
                ray.init(address=address, include_dashboard=False, log_to_driver=False)
            except Exception as err:  # connection refused, bad address: one line
                raise RigbenchError(f"cannot start or reach Ray at {address or 'local'}: {err}") from err
        self.timeout = timeout

    def map(self, tasks: Sequence[FileTask], config: WorkConfig, fn: Work = process_file,
            cache: ResultCache | None = None) -> Iterator[FileResult]:
        """Yield one ``FileResult`` per task, rows included: Ray workers may not see OUT, the caller caches."""
        ray = self._ray
        remote = ray.remote(max_retries=0, num_cpus=1)(fn)
        # Keep about one task per CPU in flight so a task's submit time is its
        # start time and the per-file timeout means what it says.
        limit = max(1, int(ray.cluster_resources().get("CPU", 1)))
        pending = deque(tasks)
        config_ref = ray.put(config)
        running: dict[Any, tuple[FileTask, float]] = {}
        while pending or running:
            while pending and len(running) < limit:
                task = pending.popleft()
                running[remote.remote(task, config_ref)] = (task, time.monotonic())
            wait_s = None
            if self.timeout is not None:
                wait_s = max(0.0, min(t for _, t in running.values()) + self.timeout - time.monotonic())
            done, _ = ray.wait(list(running), num_returns=1, timeout=wait_s)
            for ref in done:
                task, started = running.pop(ref)
                yield self._get(ray, ref, task, started)
            now = time.monotonic()
            for ref, (task, started) in list(running.items()):
                if self.timeout is not None and now - started >= self.timeout:
                    ray.cancel(ref, force=True)
                    running.pop(ref)
                    yield failure(task, "timeout", f"no result within the {self.timeout:g} s per-file timeout",
                                  total_s=now - started)

    @staticmethod
    def _get(ray: Any, ref: Any, task: FileTask, started: float) -> FileResult:
        elapsed = time.monotonic() - started
        try:
            return ray.get(ref)
        except ray.exceptions.OutOfMemoryError:
            return failure(task, "out_of_memory", "Ray killed the task for using too much memory", total_s=elapsed)
        except (ray.exceptions.WorkerCrashedError, ray.exceptions.LocalRayletDiedError) as err:
            return failure(task, "loader_crash", f"Ray worker died while processing ({type(err).__name__})",
                           total_s=elapsed)
        except ray.exceptions.RayError as err:
            return failure(task, "loader_crash", f"Ray task failed: {str(err).splitlines()[0][:200]}",
                           total_s=elapsed)


def _check_reachable(address: str, timeout: float = 5.0) -> None:
    """Fail fast with one line: ``ray.init`` retries an unreachable address for minutes."""
    import socket

    hostport = address.split("://", 1)[-1]
    host, _, port = hostport.rpartition(":")
    try:
        socket.create_connection((host or "127.0.0.1", int(port)), timeout=timeout).close()
    except (OSError, ValueError) as err:
        raise RigbenchError(f"cannot reach Ray at {address}: {err}") from err


def make_executor(kind: str, workers: int | None, timeout: float | None, ray_address: str | None = None,
                  memory_limit: int | None = None) -> LocalExecutor | RayExecutor:
    """The executor named by ``--executor`` (local | ray)."""
    if kind == "local":
        return LocalExecutor(workers, timeout, memory_limit=memory_limit)
    if kind == "ray":
        return RayExecutor(ray_address, timeout)
    raise RigbenchError(f"unknown executor {kind!r} (choose local or ray)")
