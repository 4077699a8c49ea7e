"""The mpqp backend's neighbour filter (:mod:`empc_backend_mpqp.vertices`).

A full-dimensional region moves only along rows that touch it, and its
vertices settle which rows are redundant and which hold facets.  Checked
here: the vertex facts on polytopes drawn by hand, and that the filter finds
exactly the partition the unfiltered exploration finds — same active sets,
same laws — on the conformance problems and on seeded degenerate ones.
"""

from __future__ import annotations

import numpy as np
import pytest

import conformance_problems as cp
from empc_backend_mpqp import backend
from empc_backend_mpqp.vertices import touching
from empc_cli.plugin_api import SolveOptions
from empc_cli.program import MPQP

SQUARE_G = np.array([[1.0, 0], [-1, 0], [0, 1], [0, -1]])


def _unit(G, g):
    n = np.linalg.norm(G, axis=1)
    return G / n[:, None], g / n


def test_square_with_weak_duplicate_and_far_rows():
    # the square |t| ≤ ½ plus: x + y ≤ 1 through the corner (½, ½) only; a copy of x ≤ ½;
    # x ≤ 0.9 (never touches); x − y ≤ 1 + 1e-8 (slack 1e-8 at a corner: touches, holds no facet)
    G = np.vstack([SQUARE_G, [[1, 1], [1, 0], [1, 0], [1, -1]]])
    g = np.r_[0.5 * np.ones(4), 1.0, 0.5, 0.9, 1.0 + 1e-8]
    G, g = _unit(G, g)
    touch, facet, redundant = touching(G, g, np.zeros(2), 0.5)
    assert touch.tolist() == [True, True, True, True, True, True, False, True]
    assert redundant.tolist() == [False, False, False, False, True, False, True, True]
    # of the two copies of x ≤ ½ Qhull keeps one, the facet; the other is left to the builder (which merges it)
    assert facet.tolist() == [True, True, True, True, False, False, False, False]


def test_triangle_in_three_dimensions():
    # the simplex t ≥ 0, Σt ≤ 1, with t₃ ≤ 0.5 cutting a facet and t₁ ≤ 2 far away
    G = np.vstack([-np.eye(3), np.ones((1, 3)), [[0, 0, 1], [1, 0, 0]]])
    g = np.r_[0, 0, 0, 1, 0.5, 2]
    G, g = _unit(G, g)
    touch, facet, redundant = touching(G, g, np.full(3, 0.2), 0.1)
    assert facet.tolist() == [True, True, True, True, True, False]
    assert touch.tolist() == [True] * 5 + [False]
    assert redundant.tolist() == [False] * 5 + [True]


def test_interval():
    G = np.array([[1.0], [-1.0], [1.0], [-1.0]])
    g = np.array([0.5, 0.5, 0.5 + 1e-3, 2.0])
    touch, facet, redundant = touching(G, g, np.zeros(1), 0.5)
    assert touch.tolist() == [True, True, False, False]
    assert facet.tolist() == [True, True, False, False]
    assert redundant.tolist() == [False, False, True, True]


@pytest.mark.parametrize("seed", range(4))
def test_polygon_vertices_match_qhull(seed):
    """In the plane the vertices come from a Graham scan of the dual points, not Qhull: the same
    vertices as Qhull's halfspace intersection on seeded polygons with repeated rows and rows
    through a vertex, each kept row on exactly two of them, no row through a vertex only kept."""
    from scipy.spatial import HalfspaceIntersection

    from empc_backend_mpqp.vertices import vertices

    rng = np.random.default_rng(seed)
    for _ in range(200):
        m = int(rng.integers(1, 30))
        G = rng.standard_normal((m, 2))
        G /= np.linalg.norm(G, axis=1)[:, None]
        g = rng.uniform(0.05, 1.5, m)
        G, g = np.vstack([G, np.eye(2), -np.eye(2)]), np.concatenate([g, np.full(4, 2.0)])
        k = rng.integers(0, len(g), 2)
        G, g = np.vstack([G, G[k]]), np.concatenate([g, g[k]])  # repeated rows
        c = np.zeros(2)
        ref = HalfspaceIntersection(np.column_stack([G, -g]), c).intersections
        V0, _ = vertices(G, g, c)
        # a row through one vertex only (its normal between the two edges meeting there)
        e = np.flatnonzero(np.abs(g - G @ V0[0]) <= 1e-12)
        a = G[e[:2]].sum(axis=0)
        G, g = np.vstack([G, a / np.linalg.norm(a)]), np.concatenate([g, [a @ V0[0] / np.linalg.norm(a)]])
        V, kept = vertices(G, g, c)
        key = lambda P: np.unique(np.round(P, 9), axis=0)
        assert np.array_equal(key(V), key(ref))
        slack = g[:, None] - G @ V.T
        assert slack.min() >= -1e-9
        assert np.all((slack[kept] <= 1e-9).sum(axis=1) == 2) and kept.sum() == len(V)
        assert not kept[-1]


def test_undecided_regions_get_no_filter():
    G, g = _unit(SQUARE_G, 0.5 * np.ones(4))
    assert touching(G, g, np.zeros(2), 1e-12) is None  # thinner than the filter trusts
    assert touching(np.zeros((2, 7)), np.ones(2), np.zeros(7), 1.0) is None  # beyond its dimensions


def _same_partition(P):
    a = backend.solve(P, SolveOptions(extra={"neighbours": "all"}))
    b = backend.solve(P, SolveOptions())
    assert [r.active for r in a.regions] == [r.active for r in b.regions]
    for x, y in zip(a.regions, b.regions):
        assert np.allclose(x.K, y.K, atol=1e-9) and np.allclose(x.k, y.k, atol=1e-9)
        assert abs(x.radius - y.radius) <= 1e-9 * max(1.0, x.radius)
    return a, b


@pytest.mark.parametrize("case", [c for c in cp.all_cases() if c.program.n_theta <= 4], ids=lambda c: c.name)
def test_filter_finds_the_unfiltered_partition(case):
    _same_partition(case.program)


def _degenerate(seed):
    """Seeded mpQPs with repeated, opposite and scaled rows and integer data (many rows meet at vertices)."""
    rng = np.random.default_rng(seed)
    nz, p, m = int(rng.integers(2, 7)), int(rng.integers(1, 5)), int(rng.integers(6, 22))
    M = rng.standard_normal((nz, nz))
    A, S = rng.standard_normal((m, nz)), rng.standard_normal((m, p))
    A[1], S[1] = A[0], S[0]
    A[2] = -A[0]
    A[3], S[3] = 2 * A[0], 2 * S[0]
    b = 1 + rng.random(m)
    b[1], b[3] = b[0], 2 * b[0]
    if seed % 2:
        b[:] = 1.0
        S = np.round(S)
    return MPQP.create(M.T @ M + 0.1 * np.eye(nz), rng.standard_normal((nz, p)), rng.standard_normal(nz),
                       A, b, S, -np.ones(p), np.ones(p))


@pytest.mark.parametrize("seed", range(12))
def test_filter_on_degenerate_problems(seed):
    _same_partition(_degenerate(seed))


def test_filter_tests_fewer_candidates():
    P = cp.double_integrator(6).program
    a, b = _same_partition(P)
    assert b.stats["candidates"] < a.stats["candidates"] / 2
    assert "unfiltered" not in b.stats


@pytest.mark.parametrize("which", ["double_integrator", "degenerate-1", "degenerate-6"])
def test_settled_regions_are_built_as_from_their_rows(monkeypatch, which):
    """A region whose rows the vertices settled is built from the vertex facts directly: the same
    rows, in the same order, and the same law as the general builder gives from the region's rows."""
    import empc_backend_mpqp as mpqp
    from empc_backend_mpqp import regions

    P = cp.double_integrator(6).program if which == "double_integrator" else _degenerate(int(which[-1]))
    used = []
    from_facts = regions.region_from_facts
    monkeypatch.setattr(regions, "region_from_facts", lambda *a: used.append(1) or from_facts(*a))
    fast = backend.solve(P, SolveOptions())
    assert used  # the direct path was taken
    monkeypatch.setattr(mpqp, "build_region", lambda sp, ev, ex, act, lps, method="daqp":
                        regions.region_from_rows(sp, ev, regions.build_inputs(ex, act), lps, method))
    general = backend.solve(P, SolveOptions())
    assert [r.active for r in fast.regions] == [r.active for r in general.regions]
    for x, y in zip(fast.regions, general.regions):
        assert x.H.shape == y.H.shape
        assert np.allclose(x.H, y.H, rtol=0, atol=1e-13) and np.allclose(x.h, y.h, rtol=0, atol=1e-13)
        assert np.array_equal(x.K, y.K) and np.array_equal(x.k, y.k) and np.array_equal(x.point, y.point)
        assert x.radius == y.radius


def test_unknown_neighbours_option():
    from empc_cli.errors import BackendError

    with pytest.raises(BackendError, match="neighbours"):
        backend.solve(cp.scalar_clip().program, SolveOptions(extra={"neighbours": "some"}))
