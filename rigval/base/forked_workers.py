"""Forked worker processes that import their heavy modules while the caller works on.

A `ForkedWorker` is forked at once, imports its modules (and calls a warm-up function,
e.g. loading compiled code), then runs (module, function, args, kwargs) tasks one at a time: the
caller hands it work later and pays no import. `forked_workers()` forks a named set of them
where `fork` is the platform's way (Linux) and gives None elsewhere: the caller then runs the
tasks in-process (`started(None, ...)`), with the same results.
"""

import contextlib
import importlib
import multiprocessing
import os
import queue
import signal
import sys
from collections.abc import Callable, Iterator
from typing import Any, NamedTuple

from rigval.base.errors import RigvalError

_POLL_S = 0.5

class WorkerSpec(NamedTuple):
    """What a worker does before its first task: import `modules`, then call `warm`
    (module, function: no arguments); `nice` lowers its priority (a worker whose task comes last leaves the cores to the others
    while they are busy, and imports in their idle time)."""

    modules: tuple[str, ...]
    warm: tuple[str, str] | None = None
    nice: int = 0


def call(module: str, function: str, *args: Any, **kwargs: Any) -> Any:
    """module.function(*args, **kwargs), the module imported here: the caller need not."""
    return getattr(importlib.import_module(module), function)(*args, **kwargs)


def _serve(tasks, results, spec: WorkerSpec) -> None:
    """A worker's life: `spec`'s set-up, then run tasks until None. SIGTERM ends it at
    once, whatever handler the forking process had installed."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    os.nice(spec.nice)
    for name in spec.modules:
        importlib.import_module(name)
    if (warm := spec.warm) is not None:
        # a failed warm-up only costs its time: the task that needs it raises the real error
        with contextlib.suppress(Exception):
            call(*warm)
    while (task := tasks.get()) is not None:
        module, function, args, kwargs = task
        try:
            results.put((True, call(module, function, *args, **kwargs)))
        except BaseException as exc:  # noqa: BLE001 - handed to the caller, raised there
            results.put((False, exc))


class ForkedWorker:
    """One forked process with a task queue and a result queue, one task at a time."""

    def __init__(self, ctx, name: str, spec: WorkerSpec):
        self._tasks, self._results = ctx.Queue(), ctx.Queue()
        self._proc = ctx.Process(target=_serve, args=(self._tasks, self._results, spec),
                                 name=f"rigval-worker-{name}", daemon=True)
        self._proc.start()

    def submit(self, module: str, function: str, *args: Any, **kwargs: Any) -> None:
        """Queue module.function(*args, **kwargs): pickled and sent by the queue's feeder
        thread, not waited for."""
        self._tasks.put((module, function, args, kwargs))

    def result(self) -> Any:
        """The oldest submitted task's return value (its exception raised here)."""
        while True:
            try:
                ok, value = self._results.get(timeout=_POLL_S)
            except queue.Empty:
                if not self._proc.is_alive():
                    raise RigvalError(f"worker {self._proc.name} exited with code "
                                      f"{self._proc.exitcode}") from None
                continue
            if not ok:
                raise value
            return value

    def close(self) -> None:
        """Ask the worker to end; ended after _POLL_S if it is still busy (the caller failed
        meanwhile). A task it never read does not hold the caller's exit."""
        self._tasks.put(None)
        self._tasks.close()
        self._tasks.cancel_join_thread()
        self._proc.join(timeout=_POLL_S)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=_POLL_S)
        if self._proc.is_alive():  # stuck past SIGTERM (e.g. flushing a queue no one reads)
            self._proc.kill()
            self._proc.join()


@contextlib.contextmanager
def forked_workers(specs: dict[str, WorkerSpec]) -> Iterator[dict[str, ForkedWorker] | None]:
    """{name: ForkedWorker} forked now, one per `specs` entry, all ended on leaving; None
    where fork is not the platform's way (not Linux)."""
    if not sys.platform.startswith("linux"):
        yield None
        return
    ctx = multiprocessing.get_context("fork")
    workers: dict[str, ForkedWorker] = {}
    try:
        for name, spec in specs.items():
            workers[name] = ForkedWorker(ctx, name, spec)
        yield workers
    finally:
        for worker in workers.values():
            worker.close()


def started(worker: ForkedWorker | None, module: str, function: str, *args: Any,
            **kwargs: Any) -> Callable[[], Any]:
    """Start module.function(*args, **kwargs) on `worker` (in-process now if None); returns
    what gives its result, waiting for it."""
    if worker is None:
        value = call(module, function, *args, **kwargs)
        return lambda: value
    worker.submit(module, function, *args, **kwargs)
    return worker.result
