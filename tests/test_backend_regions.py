"""The ``mpqp`` region builder's redundancy steps (:mod:`empc_backend_mpqp.regions`) against plain references.

* ``_merge_parallel`` must keep exactly the rows of the sequential rule
  (visit rows in order; a row replaces its group's kept row only when its
  bound is lower by more than 1e-15), on systems full of equal rows, rows a
  rounding apart, ties and hash-sharing groups;
* ``_ray_certified`` must certify only rows that are the first, clear hit
  of some ray, and each such row must hold a facet (an LP says it is not
  redundant);
* ``minimal_rows`` must return exactly the irredundant rows, one per group
  of equal rows, as a HiGHS LP per row decides (on rows equal or clearly
  apart, where that answer is unique).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog

from empc_backend_mpqp.lp import LinearPrograms
from empc_backend_mpqp.regions import HASH_QUANTUM, _merge_parallel, _ray_certified, minimal_rows


def _merge_reference(G, g):
    """The rule, spelled out: per key (the row rounded to the quantum), the first row unless a later one is lower."""
    keys = [tuple(k) for k in np.round(G / HASH_QUANTUM).astype(np.int64).tolist()]
    kept = {}
    for i, key in enumerate(keys):
        if key not in kept or g[i] < g[kept[key]] - 1e-15:
            kept[key] = i
    return np.array(sorted(kept.values()), dtype=int)


def _system(rng, m, p, box=True, jitter=(0.0, 1e-13, 3e-9)):
    """Unit rows around the origin with repeats: exact copies, copies ``jitter`` apart, equal bounds."""
    G = rng.normal(size=(m, p))
    G /= np.linalg.norm(G, axis=1, keepdims=True)
    g = rng.uniform(0.2, 1.5, size=m)
    k = int(rng.integers(0, m))
    src = rng.integers(0, m, size=k)
    Gd = G[src] + rng.choice(jitter, size=(k, 1)) * rng.normal(size=(k, p))
    gd = np.where(rng.random(k) < 0.4, g[src], g[src] + rng.choice([-1e-16, 0.0, -0.1, 0.1], size=k))
    G, g = np.vstack([G, Gd]), np.concatenate([g, gd])
    perm = rng.permutation(G.shape[0])
    G, g = G[perm], g[perm]
    if box:
        G, g = np.vstack([np.eye(p), -np.eye(p), G]), np.concatenate([np.ones(2 * p), g])
    return G, g


def _cases(seed, count, max_rows, box=True, jitter=(0.0, 1e-13, 3e-9)):
    """``count`` seeded systems ``(p, G, g)`` of :func:`_system`, 1–5 parameters (``box=None``: box or not at random)."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        p = int(rng.integers(1, 6))
        with_box = bool(rng.integers(0, 2)) if box is None else box
        yield p, *_system(rng, int(rng.integers(1, max_rows)), p, box=with_box, jitter=jitter)


@pytest.mark.parametrize("seed", range(4))
def test_merge_parallel_is_the_sequential_rule(seed):
    merged = 0
    for _, G, g in _cases(seed, 150, 40, box=None):
        got = _merge_parallel(G, g)
        ref = _merge_reference(G, g)
        assert got.dtype == ref.dtype and np.array_equal(got, ref)
        merged += ref.size < G.shape[0]
    assert merged >= 50  # the systems do have equal rows


def test_merge_parallel_small_and_distinct():
    assert _merge_parallel(np.zeros((0, 3)), np.zeros(0)).size == 0
    assert np.array_equal(_merge_parallel(np.ones((1, 2)), np.ones(1)), [0])
    G = np.vstack([np.eye(3), -np.eye(3)])
    assert np.array_equal(_merge_parallel(G, np.ones(6)), np.arange(6))


def _holds_facet(G, g, i):
    """An LP: max G_i t over the other rows exceeds g_i (row i cuts the polytope)."""
    others = np.arange(G.shape[0]) != i
    res = linprog(-G[i], A_ub=G[others], b_ub=g[others], bounds=[(None, None)] * G.shape[1], method="highs")
    return res.status == 3 or (res.status == 0 and -res.fun > g[i] + 1e-7)


@pytest.mark.parametrize("seed", range(3))
def test_ray_certified_rows_hold_facets(seed):
    certified = 0
    for p, G, g in _cases(seed, 40, 25):
        idx = _merge_parallel(G, g)
        G, g = G[idx], g[idx]
        dirs = np.vstack([G, np.eye(p), -np.eye(p)])
        rows = _ray_certified(G, g, np.zeros(p), dirs)
        speed = G @ dirs.T
        with np.errstate(divide="ignore", invalid="ignore"):
            steps = np.where(speed > 1e-12, (g - G @ np.zeros(p))[:, None] / speed, np.inf)
        for i in rows:
            assert isinstance(i, int)
            hit = np.flatnonzero(np.argmin(steps, axis=0) == i)
            assert hit.size and np.isfinite(steps[i, hit]).any()
            assert _holds_facet(G, g, i)
        certified += len(rows)
    assert certified > 0


@pytest.mark.parametrize("seed", range(3))
def test_minimal_rows_are_the_irredundant_rows(seed):
    lps = LinearPrograms()
    # copies exact or clearly apart: which of two rows a rounding apart survives is the merge test's
    for p, G, g in _cases(seed, 25, 25, jitter=(0.0, 0.05)):
        keep = minimal_rows(G, g, 2 * p, np.zeros(p), lps)
        # the reference: one row per group of equal rows (the sequential rule), then an LP per row
        idx = _merge_reference(G, g)
        Gm, gm = G[idx], g[idx]
        ref = [int(idx[i]) for i in range(idx.size) if _holds_facet(Gm, gm, i)]
        assert sorted(keep.tolist()) == ref
