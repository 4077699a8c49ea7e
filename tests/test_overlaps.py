"""Exact overlap removal for linear costs: same optimal cost everywhere, no overlaps left."""

import numpy as np
import pytest

from empc_cli.api import solve_problem
from empc_cli.errors import EmpcError
from empc_cli.overlaps import remove_overlaps
from empc_cli.partition import Partition, Region

from hybrid_problems import flappy


def region(lo, hi, alpha, beta, u):
    p = len(lo)
    H = np.vstack([np.eye(p), -np.eye(p)])
    h = np.r_[hi, -np.asarray(lo)]
    z = np.zeros((1, p))
    return Region(H, h, z, np.array([u]), np.zeros((p, p)), np.array(alpha, float), float(beta), z, np.zeros(1),
                  point=(np.asarray(lo) + np.asarray(hi)) / 2)


def two_overlapping():
    # R0 = [0, 2] with J = θ, R1 = [1, 3] with J = 3 − θ: they cross at θ = 1.5
    regs = (region([0.0], [2.0], [1.0], 0.0, 0.0), region([1.0], [3.0], [-1.0], 3.0, 1.0))
    return Partition("two", regs, ("th",), ("u",), np.array([0.0]), np.array([3.0]), continuous=False)


def test_hand_case():
    part = remove_overlaps(two_overlapping())
    # [0,1], [1,1.5] from R0 and [1.5,2], [2,3] from R1: differences give convex pieces (merging is separate)
    assert part.metadata["overlaps_removed"] and 2 <= part.n_regions <= 4
    for th in np.linspace(0, 3, 61):
        want = min(th, 3 - th) if 1 <= th <= 2 else (th if th < 1 else 3 - th)
        assert part.cost([th], "first-region") == pytest.approx(want)
        if min(abs(th - b) for b in (1.0, 1.5, 2.0)) > 1e-6:  # off the pieces' shared facets
            assert len(part.containing([th])) == 1
    assert part.evaluate([1.2], "first-region")[0] == 0.0 and part.evaluate([1.8], "first-region")[0] == 1.0


def test_quadratic_costs_refused():
    part = two_overlapping()
    r = part.regions[0]
    bad = Region(r.H, r.h, r.F, r.g, np.eye(1), r.alpha, r.beta, r.K, r.k, point=r.point)
    with pytest.raises(EmpcError, match="linear costs"):
        remove_overlaps(Partition("q", (bad,), ("th",), ("u",), np.zeros(1), np.ones(1)))


def test_flappy_short_horizon():
    prob = flappy(3)
    part = solve_problem(prob)
    clean = remove_overlaps(part)
    assert clean.n_regions <= part.n_regions
    rng = np.random.default_rng(3)
    for _ in range(600):
        th = prob.theta_lb + rng.random(3) * (prob.theta_ub - prob.theta_lb)
        assert clean.cost(th, "first-region") == pytest.approx(part.cost(th, "obj"), rel=1e-9, abs=1e-9)
        assert len(clean.containing(th)) == 1
