"""Where independent pieces of a solve run: in this process, local worker processes, or a Dask cluster.

Backends call :func:`parallel_map` with a module-level function, one shared
argument (sent once per worker, not once per item) and the items; results come
back **in item order** whatever the executor, so a partition is identical to
the serial run's. The choice is :class:`~empc_cli.plugin_api.SolveOptions`'
``jobs``, ``executor`` and ``scheduler`` (``empc solve --jobs N``,
``--executor dask --scheduler tcp://HOST:PORT``):

* ``local`` with ``jobs == 1``: a plain loop;
* ``local`` with ``jobs > 1``: a :class:`concurrent.futures.ProcessPoolExecutor`;
* ``dask``: a ``dask.distributed`` :class:`~distributed.Client` connected to the
  scheduler (``pip install 'empc[dask]'``); the shared argument is scattered to
  every worker once, the items are submitted as one task each. The workers
  must have empc and its plugins installed (the same versions), as every
  worker imports the backend by name.

:class:`WorkerPool` keeps the processes (or the Dask client) for several maps,
so a backend that works in rounds (the mpQP frontier, batch by batch) pays
the start-up once.
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from functools import partial
from typing import Any, Callable, Iterator, Sequence

from .errors import BackendError, PluginError

EXECUTORS = ("local", "dask")
DASK_INSTALL = "pip install 'empc[dask]'"
CONNECT_TIMEOUT = "10s"


def _call(fn, shared, item):
    return fn(shared, item)


def _check(executor: str, scheduler) -> None:
    if executor not in EXECUTORS:
        raise PluginError(f"--executor: must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    if executor == "dask" and not scheduler:
        raise PluginError("--executor dask: needs --scheduler tcp://HOST:PORT (a dask.distributed scheduler)")
    if executor != "dask" and scheduler:
        raise PluginError("--scheduler: only with --executor dask")


class WorkerPool:
    """Workers kept for several :meth:`map` calls (one process pool or one Dask client for a whole solve).

    ``map(fn, shared, items)`` is :func:`parallel_map`'s contract: ``fn(shared,
    item)`` for every item, returned as a list **in item order**. With
    ``jobs == 1`` (local) it is a plain loop and no process is started; the
    pool or client is created at the first map that needs it and closed by
    :meth:`close` (or on leaving a ``with`` block).
    """

    def __init__(self, jobs: int = 1, executor: str = "local", scheduler: str | None = None):
        executor = executor or "local"
        _check(executor, scheduler)
        self.executor, self.scheduler = executor, scheduler
        self.jobs = max(1, int(jobs or 1))
        self._pool = None
        self._client = None

    @property
    def parallel(self) -> bool:
        """Whether maps run outside this process."""
        return self.executor == "dask" or self.jobs > 1

    def map(self, fn: Callable[[Any, Any], Any], shared, items: Sequence, chunksize: int | None = None) -> list:
        """``[fn(shared, item) for item in items]``, computed by the workers."""
        return list(self.imap(fn, shared, items, chunksize))

    def imap(self, fn: Callable[[Any, Any], Any], shared, items: Sequence, chunksize: int | None = None) -> Iterator:
        """As :meth:`map`, yielding each result (in item order) as soon as it is there."""
        items = list(items)
        if not items:
            return
        if self.executor == "dask":
            yield from self._dask_map(fn, shared, items)
            return
        if self.jobs == 1 or len(items) == 1:
            for item in items:
                yield fn(shared, item)
            return
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.jobs)
        if chunksize is None:
            chunksize = max(1, len(items) // (4 * self.jobs))
        yield from self._pool.map(partial(_call, fn, shared), items, chunksize=chunksize)

    def _dask_map(self, fn, shared, items):
        if self._client is None:
            try:
                from distributed import Client
            except ImportError:
                raise PluginError(f"--executor dask needs dask.distributed: {DASK_INSTALL}") from None
            try:
                self._client = Client(self.scheduler, timeout=CONNECT_TIMEOUT, set_as_default=False)
            except (OSError, TimeoutError, ValueError) as exc:
                raise BackendError(f"--scheduler {self.scheduler}: cannot connect to the Dask scheduler "
                                   f"({type(exc).__name__}: {exc})") from None
        client = self._client
        remote = client.scatter(shared, broadcast=True, hash=False)
        futures = client.map(_call, [fn] * len(items), [remote] * len(items), items, pure=False)
        for future in futures:
            yield future.result()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
        if self._client is not None:
            self._client.close()
            self._client = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def parallel_map(fn: Callable[[Any, Any], Any], shared, items: Sequence, *, jobs: int = 1,
                 executor: str = "local", scheduler: str | None = None) -> Iterator:
    """``fn(shared, item)`` for every item, yielded in item order."""
    items = list(items)
    _check(executor, scheduler)
    if executor == "dask":
        yield from _dask_map(fn, shared, items, scheduler)
        return
    jobs = max(1, int(jobs or 1))
    if jobs == 1 or len(items) <= 1:
        for item in items:
            yield fn(shared, item)
        return
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        yield from pool.map(partial(_call, fn, shared), items, chunksize=max(1, len(items) // (4 * jobs)))


def _dask_map(fn, shared, items, scheduler):
    pool = WorkerPool(executor="dask", scheduler=scheduler)
    try:
        yield from pool._dask_map(fn, shared, items) if items else ()
    finally:
        pool.close()


__all__ = ["parallel_map", "WorkerPool", "EXECUTORS", "DASK_INSTALL"]
