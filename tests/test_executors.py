"""Parallel solves: --jobs (local processes) and --executor dask (a LocalCluster on loopback) give the serial partition."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import PROBLEMS
from empc_cli.api import solve_problem
from empc_cli.errors import BackendError, PluginError
from empc_cli.executors import parallel_map
from empc_cli.loader import load_problem
from empc_cli.plugin_api import SolveOptions


def _square(shared, item):
    return shared * item * item


def assert_same_partition(a, b):
    assert a.n_regions == b.n_regions
    for ra, rb in zip(a.regions, b.regions):
        assert ra.sequence == rb.sequence
        for field in ("H", "h", "F", "g", "gamma", "alpha"):
            np.testing.assert_array_equal(getattr(ra, field), getattr(rb, field))
        assert ra.beta == rb.beta


@pytest.fixture(scope="module")
def flappy():
    return load_problem(PROBLEMS / "flappy.yaml")


@pytest.fixture(scope="module")
def serial(flappy):
    return solve_problem(flappy, options=SolveOptions())


def test_parallel_map_orders_results():
    items = list(range(20))
    assert list(parallel_map(_square, 3, items)) == [3 * i * i for i in items]
    assert list(parallel_map(_square, 3, items, jobs=2)) == [3 * i * i for i in items]
    assert list(parallel_map(_square, 3, [], jobs=2)) == []


def test_parallel_map_bad_choices():
    with pytest.raises(PluginError, match="--executor: must be one of local, dask"):
        list(parallel_map(_square, 1, [1], executor="mpi"))
    with pytest.raises(PluginError, match="needs --scheduler"):
        list(parallel_map(_square, 1, [1], executor="dask"))
    with pytest.raises(PluginError, match="only with --executor dask"):
        list(parallel_map(_square, 1, [1], scheduler="tcp://127.0.0.1:1"))


def test_jobs_identical(flappy, serial):
    parallel = solve_problem(flappy, options=SolveOptions(jobs=2))
    assert_same_partition(serial, parallel)
    assert parallel.metadata["stats"]["jobs"] == 2


def test_dask_local_cluster_identical(flappy, serial):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        opts = SolveOptions(executor="dask", scheduler=cluster.scheduler_address)
        on_dask = solve_problem(flappy, options=opts)
    assert_same_partition(serial, on_dask)
    assert on_dask.metadata["stats"]["executor"] == "dask"


def test_dask_cli(workdir, cli, serial):
    distributed = pytest.importorskip("distributed")
    from empc_cli.partition import Partition

    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        res = cli("solve", "problems/flappy.yaml", "--executor", "dask", "--scheduler", cluster.scheduler_address,
                  "-q")
    assert res.exit_code == 0, res.output
    assert_same_partition(serial, Partition.load(workdir / "out" / "flappy.partition.npz"))


def test_dask_unreachable_scheduler(flappy, monkeypatch):
    pytest.importorskip("distributed")
    import empc_cli.executors

    monkeypatch.setattr(empc_cli.executors, "CONNECT_TIMEOUT", "1s")
    with pytest.raises(BackendError, match="cannot connect to the Dask scheduler"):
        solve_problem(flappy, options=SolveOptions(executor="dask", scheduler="tcp://127.0.0.1:9"))


def test_cli_usage_errors(workdir, cli):
    for args, what in ((("--executor", "mpi"), "--executor: must be one of"),
                       (("--executor", "dask"), "needs --scheduler"),
                       (("--scheduler", "tcp://127.0.0.1:9"), "only with --executor dask")):
        res = cli("solve", "problems/flappy.yaml", *args)
        assert res.exit_code == 2 and what in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
        assert not (workdir / "out").exists()


# ---------------------------------------------------------------- mpQP frontier in batches (--jobs)
def _random_mpqp(n_z, p, m, seed):
    """The seeded random mpQP of benchmarks/solve.py (H = M'M + I; b = 1 + U(0, 1); Θ = [−1, 1]^p)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from solve import _random_mpqp as make

    return make(n_z, p, m, seed)


def assert_same_regions(a, b):
    assert [r.active for r in a] == [r.active for r in b]
    for ra, rb in zip(a, b):
        for field in ("H", "h", "K", "k", "point"):
            np.testing.assert_array_equal(getattr(ra, field), getattr(rb, field))
        assert ra.radius == rb.radius


def test_worker_pool_reuses_workers():
    from empc_cli.executors import WorkerPool

    with WorkerPool(jobs=2) as pool:
        assert pool.parallel
        assert pool.map(_square, 2, range(7)) == [2 * i * i for i in range(7)]
        assert list(pool.imap(_square, 1, [3, 4])) == [9, 16]
        assert pool.map(_square, 1, []) == []
    assert not WorkerPool().parallel
    with pytest.raises(PluginError, match="only with --executor dask"):
        WorkerPool(scheduler="tcp://127.0.0.1:1")


@pytest.mark.parametrize("size", [(12, 3, 36, 12)])
def test_mpqp_jobs_identical(size, monkeypatch):
    """Batched frontier (factorizations and LDP tests in 2 workers) and parallel build == the serial run."""
    import empc_backend_mpqp
    import empc_backend_mpqp.explore as explore
    from empc_cli.registry import default_registry

    # small batches, so that this ~1500-region problem runs many of them
    monkeypatch.setattr(explore, "BATCH_PER_JOB", 32)
    monkeypatch.setattr(explore, "MIN_BATCH", 8)
    monkeypatch.setattr(empc_backend_mpqp, "PARALLEL_MIN_REGIONS", 1)
    backend = default_registry().get("backend", "mpqp")
    prog = _random_mpqp(*size)
    serial = backend.solve(prog, SolveOptions())
    parallel = backend.solve(prog, SolveOptions(jobs=2))
    assert len(serial.regions) > 1000
    assert parallel.stats["batches"] > 10
    assert_same_regions(serial.regions, parallel.regions)
    assert parallel.stats["candidates"] == serial.stats["candidates"]


def test_mpqp_max_regions_parallel_identical(monkeypatch):
    """Truncation (max_regions) stops at the same set when the frontier runs in batches."""
    import empc_backend_mpqp.explore as explore
    from empc_cli.registry import default_registry

    monkeypatch.setattr(explore, "BATCH_PER_JOB", 16)
    monkeypatch.setattr(explore, "MIN_BATCH", 4)
    backend = default_registry().get("backend", "mpqp")
    prog = _random_mpqp(10, 3, 30, 2)
    serial = backend.solve(prog, SolveOptions(max_regions=200))
    parallel = backend.solve(prog, SolveOptions(max_regions=200, jobs=2))
    assert len(serial.regions) == 200
    assert_same_regions(serial.regions, parallel.regions)


def test_mpqp_dask_identical(monkeypatch):
    distributed = pytest.importorskip("distributed")
    import empc_backend_mpqp
    import empc_backend_mpqp.explore as explore
    from empc_cli.registry import default_registry

    monkeypatch.setattr(explore, "BATCH_PER_JOB", 64)
    monkeypatch.setattr(explore, "MIN_BATCH", 8)
    monkeypatch.setattr(empc_backend_mpqp, "PARALLEL_MIN_REGIONS", 1)
    backend = default_registry().get("backend", "mpqp")
    prog = _random_mpqp(10, 3, 30, 2)
    serial = backend.solve(prog, SolveOptions())
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        on_dask = backend.solve(prog, SolveOptions(executor="dask", scheduler=cluster.scheduler_address))
    assert on_dask.stats["batches"] >= 1
    assert_same_regions(serial.regions, on_dask.regions)
