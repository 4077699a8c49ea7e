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


def parallel_map(fn: Callable[[Any, Any], Any], shared, items: Sequence, *, jobs: int = 1,
                 executor: str = "local", scheduler: str | None = None) -> Iterator:
    """``fn(shared, item)`` for every item, yielded in item order."""
    items = list(items)
    if executor not in EXECUTORS:
        raise PluginError(f"--executor: must be one of {', '.join(EXECUTORS)}, got {executor!r}")
    if executor == "dask":
        yield from _dask_map(fn, shared, items, scheduler)
        return
    if scheduler:
        raise PluginError("--scheduler: only with --executor dask")
    jobs = max(1, int(jobs or 1))
    if jobs == 1 or len(items) <= 1:
        for item in items:
            yield fn(shared, item)
        return
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        yield from pool.map(partial(_call, fn, shared), items, chunksize=max(1, len(items) // (4 * jobs)))


def _dask_map(fn, shared, items, scheduler):
    if not scheduler:
        raise PluginError("--executor dask: needs --scheduler tcp://HOST:PORT (a dask.distributed scheduler)")
    try:
        from distributed import Client
    except ImportError:
        raise PluginError(f"--executor dask needs dask.distributed: {DASK_INSTALL}") from None
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        raise BackendError(f"--scheduler {scheduler}: cannot connect to the Dask scheduler "
                           f"({type(exc).__name__}: {exc})") from None
    try:
        if not items:
            return
        remote = client.scatter(shared, broadcast=True, hash=False)
        futures = client.map(_call, [fn] * len(items), [remote] * len(items), items, pure=False)
        for future in futures:
            yield future.result()
    finally:
        client.close()


__all__ = ["parallel_map", "EXECUTORS", "DASK_INSTALL"]
