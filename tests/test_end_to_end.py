"""The exported drone controller, imported on its own, against an independent online solve.

The online reference is the cvxpy plugin's direct (non-condensed) formulation
of the MPC problem, so this exercises loader → compile → backend → exporter
against a formulation that shares none of the condensing code.
"""

import numpy as np
import pytest

from empc_cli.api import export_partition, load_module, solve_problem
from empc_cli.loader import load_problem
from empc_cli.plugin_api import Status
from empc_solver_cvxpy import solver as online

from conftest import PROBLEMS


@pytest.fixture(scope="module")
def drone(tmp_path_factory):
    out = tmp_path_factory.mktemp("out")
    problem = load_problem(PROBLEMS / "drone.yaml")
    partition = solve_problem(problem)
    modules = {}
    for tiebreak in ("obj", "first-region"):
        d = out / tiebreak
        (path,) = export_partition(partition, "python", tiebreak=tiebreak, out_dir=d)
        modules[tiebreak] = load_module(path)
    return problem, partition, modules


def test_drone_region_count(drone):
    _, partition, _ = drone
    # 271-273 with PPOPT, whose extra regions have Chebyshev radii below 1e-8 (slivers thinner
    # than the containment tolerance); everything thicker must be found.
    assert 265 <= partition.n_regions <= 273


@pytest.mark.parametrize("tiebreak", ["obj", "first-region"])
def test_exported_drone_matches_online(drone, tiebreak):
    problem, partition, modules = drone
    fn = modules[tiebreak].drone
    rng = np.random.default_rng(7)
    lb, ub = problem.theta_lb, problem.theta_ub
    thetas = lb + rng.random((1500, len(lb))) * (ub - lb)
    feasible = 0
    for theta in thetas:
        u = fn(list(theta))
        res = online.solve(problem, theta)
        assert res.status in (Status.OPTIMAL, Status.INFEASIBLE), res.message
        if res.status == Status.INFEASIBLE:
            assert np.isnan(u).all(), theta
            continue
        feasible += 1
        assert not np.isnan(u).any(), theta
        assert np.max(np.abs(u - res.u0)) <= 1e-6, (theta, u, res.u0)
        i = partition.select(theta, tiebreak)
        assert abs(partition.regions[i].cost(theta) - res.cost) <= 1e-6 * max(1.0, abs(res.cost))
    assert 300 < feasible < 1400  # both branches exercised


def test_module_constants(drone):
    problem, partition, modules = drone
    m = modules["obj"]
    assert m.PARAMETERS == ("psi_dot", "psi", "u_prev", "psi_dot_ref", "psi_ref")
    assert m.INPUTS == ("u",)
    assert m.SOURCE_SHA256 == problem.source_sha256
    assert m.N_REGIONS == partition.n_regions
    doc = m.__doc__
    assert all(name in doc for name in m.PARAMETERS) and "rad/s" in doc
