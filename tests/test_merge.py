"""Exact region merging: known answers by hand, random partitions, the shipped problems."""

import json

import numpy as np
import pytest

from empc_cli.api import solve_problem
from empc_cli.errors import EmpcError
from empc_cli.loader import load_problem
from empc_cli.merge import merge_regions
from empc_cli.partition import Partition, Region
from empc_cli.verify import sample_parameters

from conftest import PROBLEMS


def polytope(H, h, u, alpha, beta=0.0, slope=None):
    """Region {Hθ ≤ h} (rows normalised), u = slope·θ + u, J = α'θ + β."""
    H, h = np.asarray(H, float), np.asarray(h, float)
    nrm = np.linalg.norm(H, axis=1)
    H, h = H / nrm[:, None], h / nrm
    p = H.shape[1]
    F = np.zeros((1, p)) if slope is None else np.asarray(slope, float).reshape(1, p)
    from empc_cli.overlaps import _chebyshev

    centre, _ = _chebyshev(H, h)
    return Region(H, h, F, np.array([float(u)]), np.zeros((p, p)), np.asarray(alpha, float), float(beta),
                  np.vstack([F, F]), np.r_[u, 0.0], point=centre, sequence=(int(u),))


def box(lo, hi, u, alpha=(0.0, 0.0), beta=0.0, slope=None):
    p = len(lo)
    return polytope(np.vstack([np.eye(p), -np.eye(p)]), np.r_[hi, -np.asarray(lo, float)], u, alpha, beta, slope)


def part(regions, lb=(0.0, 0.0), ub=(2.0, 2.0), continuous=True):
    return Partition("hand", tuple(regions), ("a", "b"), ("u",), np.array(lb), np.array(ub), continuous=continuous,
                     metadata={"backend": "hand"})


def grid(lb, ub, n=101):
    a, b = np.meshgrid(np.linspace(lb[0], ub[0], n), np.linspace(lb[1], ub[1], n))
    return np.column_stack([a.ravel(), b.ravel()])


def off_facets(partitions, thetas, margin=1e-7):
    """The θ farther than ``margin`` from every facet hyperplane of every region of ``partitions``."""
    keep = np.ones(len(thetas), bool)
    for P in partitions:
        H, h, _ = P._stacked()
        keep &= np.all(np.abs(thetas @ H.T - h) > margin, axis=1)
    return thetas[keep]


def outcomes(P, thetas, tiebreak):
    """(u0, J) of the region Partition.select picks at each θ (NaN outside)."""
    U, J = np.full((len(thetas), P.n_u), np.nan), np.full(len(thetas), np.nan)
    for n, th in enumerate(thetas):
        i = P.select(th, tiebreak)
        if i is not None:
            U[n], J[n] = P.regions[i].law(th), P.regions[i].cost(th)
    return U, J


def assert_same(P, Q, thetas, tiebreaks=("obj", "first-region"), cache=None):
    for tb in tiebreaks:
        key = (id(P), tb, len(thetas))
        want = cache[key] if cache is not None and key in cache else outcomes(P, thetas, tb)
        if cache is not None:
            cache[key] = want
        got = outcomes(Q, thetas, tb)
        for w, g in zip(want, got):
            assert np.array_equal(np.isnan(w), np.isnan(g)), tb
            np.testing.assert_allclose(g, w, rtol=1e-9, atol=1e-9, err_msg=tb)
        # the Partition methods agree with the selection used above
        th = thetas[len(thetas) // 2]
        np.testing.assert_array_equal(Q.evaluate(th, tb), got[0][len(thetas) // 2])


# ---------------------------------------------------------------- by hand
def test_two_boxes_become_one():
    P = part([box([0, 0], [1, 1], 1.0, slope=[0.5, -1]), box([1, 0], [2, 1], 1.0, slope=[0.5, -1])], ub=(2, 1))
    Q, stats = merge_regions(P)
    assert (stats.before, stats.after, Q.n_regions) == (2, 1, 1)
    r = Q.regions[0]
    assert len(r.h) == 4 and r.contains(r.point) and np.all(r.H @ r.point < r.h - 0.4)
    for corner in ([0, 0], [2, 0], [2, 1], [0, 1]):
        assert r.contains(np.array(corner, float))
    assert not r.contains(np.array([2.1, 0.5])) and not r.contains(np.array([1.0, 1.1]))
    assert Q.metadata["merged"]["before"] == 2 and Q.metadata["merged"]["after"] == 1
    assert_same(P, Q, grid(P.theta_lb - 0.25, P.theta_ub + 0.25, 41))
    # the format is unchanged: the merged partition round-trips
    again = Partition.from_bytes(Q.to_bytes())
    assert again.n_regions == 1 and json.loads(json.dumps(again.metadata))["merged"]["after"] == 1


def test_l_shape_is_not_one_region():
    regs = [box([0, 0], [1, 1], 0.0), box([1, 0], [2, 1], 0.0), box([0, 1], [1, 2], 0.0)]
    P = part(regs)
    Q, stats = merge_regions(P)
    assert Q.n_regions == 2 and stats.merges == 1
    assert_same(P, Q, grid(P.theta_lb - 0.25, P.theta_ub + 0.25, 41))
    assert np.isnan(Q.evaluate([1.5, 1.5])).all()  # the missing corner stays outside


def test_touching_at_a_corner_only_is_not_merged():
    P = part([box([0, 0], [1, 1], 0.0), box([1, 1], [2, 2], 0.0)])
    assert merge_regions(P)[0].n_regions == 2


def test_different_cost_or_law_is_not_merged():
    same_law_other_cost = part([box([0, 0], [1, 1], 0.0, alpha=(1, 0)), box([1, 0], [2, 1], 0.0, alpha=(0, 1))])
    other_law_same_cost = part([box([0, 0], [1, 1], 0.0), box([1, 0], [2, 1], 1.0)])
    other_constant = part([box([0, 0], [1, 1], 0.0, beta=1.0), box([1, 0], [2, 1], 0.0, beta=1.0 + 1e-6)])
    for P in (same_law_other_cost, other_law_same_cost, other_constant):
        assert merge_regions(P)[0].n_regions == 2


def test_triangles_make_a_square_and_an_overlap_is_absorbed():
    lower = polytope([[0, -1], [1, 0], [-1, 1]], [0, 1, 0], 2.0, (0, 0))  # below the diagonal of [0, 1]²
    upper = polytope([[-1, 0], [0, 1], [1, -1]], [0, 1, 0], 2.0, (0, 0))
    inner = box([0.2, 0.2], [0.6, 0.6], 2.0)
    P = part([lower, inner, upper], ub=(1, 1))
    Q, _ = merge_regions(P)
    assert Q.n_regions == 1 and len(Q.regions[0].h) == 4
    assert_same(P, Q, grid([-0.2, -0.2], [1.2, 1.2], 57))


def test_order_of_equal_cost_ties_is_kept():
    # A and B (law 0) form a box; D (law 1, same cost) sits between them and overlaps B:
    # Algorithm 2 ties on B ∩ D and picks the lower index, D. The union must take B's place.
    A, D, B = box([0, 0], [1, 1], 0.0), box([1, 0], [2, 1], 1.0), box([1, 0], [2, 1], 0.0)
    P = part([A, D, B], ub=(2, 1), continuous=False)
    Q, _ = merge_regions(P)
    assert Q.n_regions == 2 and Q.regions[0].g[0] == 1.0 and len(Q.regions[1].h) == 4
    # on the facet θ_a = 1 all three contain θ and A used to win the tie: facet points may change
    assert_same(P, Q, off_facets([P, Q], grid([-0.1, -0.1], [2.1, 1.1], 45)))
    # a D overlapping both members blocks both places: nothing merges
    D2 = box([0.5, 0], [1.5, 1], 1.0)
    P2 = part([A, D2, B], ub=(2, 1), continuous=False)
    assert merge_regions(P2)[0].n_regions == 3
    # a D of another cost never ties on a full-dimensional set: only Algorithm 1 needs it respected
    D3 = box([0.5, 0], [1.5, 1], 1.0, alpha=(1.0, 0.0))
    P3 = part([A, D3, B], ub=(2, 1), continuous=False)
    Q3, _ = merge_regions(P3)
    assert Q3.n_regions == 2
    assert_same(P3, Q3, off_facets([P3, Q3], grid([-0.1, -0.1], [2.1, 1.1], 45)), tiebreaks=("obj",))
    assert merge_regions(P3, preserve="both")[0].n_regions == 3


def test_law_only_merging():
    P = part([box([0, 0], [1, 1], 0.0, alpha=(1, 0)), box([1, 0], [2, 1], 0.0, alpha=(0, 1))], ub=(2, 1))
    Q, _ = merge_regions(P, match_cost=False)
    assert Q.n_regions == 1 and Q.metadata["merged"]["match_cost"] is False
    assert_same(P, Q, grid([0, 0], [2, 1], 21), tiebreaks=())
    for th in grid([0, 0], [2, 1], 21):
        assert Q.evaluate(th)[0] == P.evaluate(th)[0]
    with pytest.raises(EmpcError, match="without overlaps"):
        merge_regions(part(P.regions, continuous=False), match_cost=False)


# ------------------------------------------------------------------ random
def random_partition(seed, overlapping):
    """Triangulated grid cells with few laws and costs (and, overlapping, a coarser layer on top), shuffled."""
    rng = np.random.default_rng(seed)
    laws = [(0.0, (0.0, 0.0)), (1.0, (0.3, -0.2)), (-1.0, (0.0, 0.5))]
    costs = [((1.0, 0.0), 0.0), ((0.0, 1.0), 0.5), ((0.5, 0.5), -0.2)]
    regs = []
    n = 5
    for i in range(n):
        for j in range(n):
            x0, y0 = float(i), float(j)
            # each cell split along its diagonal into two triangles
            tris = [([[0, -1], [1, 0], [-1, 1]], [-y0, x0 + 1, y0 - x0]),
                    ([[-1, 0], [0, 1], [1, -1]], [-x0, y0 + 1, x0 - y0])]
            c = costs[rng.integers(len(costs))]
            for H, h in tris:
                u, slope = laws[rng.integers(2)] if rng.random() < 0.8 else laws[2]
                regs.append(polytope(H, h, u, c[0], c[1], slope))
    if overlapping:
        for i in range(0, n, 2):
            for j in range(0, n, 2):
                u, slope = laws[rng.integers(len(laws))]
                c = costs[rng.integers(len(costs))]
                regs.append(box([i + 0.5, j], [min(i + 2.5, n), min(j + 2, n)], u, c[0], c[1], slope))
    order = rng.permutation(len(regs))
    return Partition("rand", tuple(regs[k] for k in order), ("a", "b"), ("u",), np.zeros(2), np.full(2, float(n)),
                     continuous=not overlapping)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("overlapping", [False, True])
def test_random_partitions_evaluate_identically(seed, overlapping):
    P = random_partition(seed, overlapping)
    rng = np.random.default_rng(100 + seed)
    thetas = off_facets([P], rng.uniform(-0.2, 5.2, size=(5000, 2)))
    merged = {preserve: merge_regions(P, preserve=preserve) for preserve in ("obj", "both")}
    thetas = off_facets([Q for Q, _ in merged.values()], thetas)
    cache = {}
    for preserve, (Q, stats) in merged.items():
        assert stats.after < stats.before and Q.n_regions == stats.after
        tiebreaks = ("obj", "first-region") if preserve == "both" or not overlapping else ("obj",)
        assert_same(P, Q, thetas, tiebreaks, cache)


# ------------------------------------------------------- shipped problems
def samples(P, n, seed):
    lb, ub = P.theta_lb, P.theta_ub
    rng = np.random.default_rng(seed)
    return np.vstack([lb + rng.random((n, P.n_theta)) * (ub - lb), sample_parameters(P, n, seed=seed, facet_fraction=1.0)])


@pytest.mark.parametrize("name", ["flappy", "drone", "double_integrator_inf"])
def test_shipped_problems(name):
    P = solve_problem(load_problem(PROBLEMS / f"{name}.yaml"))
    Q, stats = merge_regions(P)
    assert stats.before == P.n_regions and stats.after == Q.n_regions <= P.n_regions
    if name != "drone":  # the drone's regions of one law all have different costs
        assert Q.n_regions < P.n_regions
    if name == "flappy":
        assert Q.n_regions <= P.n_regions // 2
    tiebreaks = ("obj",) if not P.continuous else ("obj", "first-region")
    assert_same(P, Q, off_facets([P, Q], samples(P, 600, seed=1)), tiebreaks)


def test_law_only_merge_keeps_u0_of_a_continuous_law():
    P = solve_problem(load_problem(PROBLEMS / "double_integrator.yaml"))
    Q, stats = merge_regions(P, match_cost=False)
    assert stats.after < stats.before
    for th in off_facets([P, Q], samples(P, 500, seed=2)):
        np.testing.assert_allclose(Q.evaluate(th), P.evaluate(th), rtol=1e-9, atol=1e-9)


def test_cli_merge_flag(workdir, cli):
    res = cli("solve", "--merge", "problems/flappy.yaml")
    assert res.exit_code == 0, res.output
    saved = Partition.load(workdir / "out" / "flappy.partition.npz")
    meta = saved.metadata
    assert meta["format_version"] == 1 and meta["merged"]["after"] == saved.n_regions < meta["merged"]["before"]
    assert f"merged: {meta['merged']['before']} → {saved.n_regions} regions" in res.stderr
    assert "merge_s" in meta["timing"]
