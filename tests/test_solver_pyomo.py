"""The pyomo MILP online solver against brute-force enumeration on hybrid problems."""

import numpy as np
import pytest

from empc_cli.plugin_api import Status
from empc_solver_pyomo import solver

from hybrid_problems import brute_force, flappy


@pytest.mark.parametrize("N", [3, 5])
def test_flappy_matches_brute_force(N):
    prob = flappy(N)
    rng = np.random.default_rng(N)
    for _ in range(40):
        theta = prob.theta_lb + rng.random(3) * (prob.theta_ub - prob.theta_lb)
        best, seqs = brute_force(prob, theta)
        res = solver.solve(prob, theta)
        assert res.status == Status.OPTIMAL, res.message
        assert res.cost == pytest.approx(best, rel=1e-9, abs=1e-9)
        assert tuple(res.inputs[:, 0]) in seqs
        # fixing u0 to the first input of any optimal sequence keeps the optimum
        for first in {s[0] for s in seqs}:
            fixed = solver.solve(prob, theta, u0=[first])
            assert fixed.status == Status.OPTIMAL and fixed.cost == pytest.approx(best, abs=1e-9)


def test_capabilities_and_refusals():
    assert "hybrid-linear" in solver.capabilities.problems
    assert solver.available()
