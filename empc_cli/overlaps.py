"""Exact overlap removal for laws with linear costs (hybrid problems with 1/∞-norm costs).

The union of the regions of every mode sequence overlaps; at θ the optimal law
is the one of least cost J_i(θ) among the regions containing θ (ties to the
lower index — the ``obj`` tiebreak). With linear costs J_i = α_i'θ + β_i the
set where region j beats region i inside both,

    D_ij = R_j ∩ {θ : (α_j − α_i)'θ ≤ β_i − β_j},

is a polyhedron, so each region can be cut down exactly: R_i minus the union
of its D_ij, computed by repeated polyhedral difference into convex pieces
(MPT's ``PolyUnion/min``). Pieces thinner than ``region_tol`` (Chebyshev
radius) are dropped. The result has no full-dimensional overlaps, so
``first-region`` search and search trees become valid for discontinuous laws,
and regions that are never optimal disappear.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .arrays import freeze
from .errors import EmpcError
from .highs import DenseLP

_LP = None


def _lp() -> DenseLP:
    global _LP
    if _LP is None:
        _LP = DenseLP()
    return _LP


def _chebyshev(G: np.ndarray, g: np.ndarray, cap: float = 1e3):
    """(centre, radius) of the largest ball in {Gx ≤ g}; radius −1 if empty."""
    return _lp().chebyshev(G, g, cap)


def _difference(G, g, D, d, tol):
    """Convex pieces of {Gx ≤ g} minus {Dx ≤ d} (full-dimensional ones only)."""
    _, r = _chebyshev(np.vstack([G, D]), np.r_[g, d])
    if r <= tol:
        return [(G, g)]
    pieces = []
    accG, accg = G, g
    for k in range(D.shape[0]):
        qG, qg = np.vstack([accG, -D[k:k + 1]]), np.r_[accg, -d[k]]
        _, rq = _chebyshev(qG, qg)
        if rq > tol:
            pieces.append((qG, qg))
        accG, accg = np.vstack([accG, D[k:k + 1]]), np.r_[accg, d[k]]
    return pieces


def _irredundant(G, g, tol=1e-9):
    """Unit rows, duplicates merged, LP-redundant rows removed."""
    nrm = np.linalg.norm(G, axis=1)
    keep = nrm > 1e-12
    G, g = G[keep] / nrm[keep, None], g[keep] / nrm[keep]
    order = np.lexsort((g, *np.round(G, 9).T[::-1]))
    G, g = G[order], g[order]
    uniq = np.ones(len(g), bool)
    uniq[1:] = np.any(np.abs(np.diff(G, axis=0)) > 1e-9, axis=1)
    G, g = G[uniq], g[uniq]
    active = np.ones(len(g), bool)
    for i in range(len(g)):
        others = active.copy()
        others[i] = False
        x, obj = _lp().solve(-G[i], np.vstack([G[others], G[i:i + 1]]), np.r_[g[others], g[i] + 1.0])
        if x is not None and -obj <= g[i] + tol:
            active[i] = False
    return G[active], g[active]


def _bbox(G, g):
    p = G.shape[1]
    lo, hi = np.empty(p), np.empty(p)
    for j in range(p):
        e = np.zeros(p)
        e[j] = 1.0
        x, v = _lp().solve(e, G, g)
        lo[j] = v if x is not None else -np.inf
        x, v = _lp().solve(-e, G, g)
        hi[j] = -v if x is not None else np.inf
    return lo, hi


def remove_overlaps(partition, region_tol: float = 1e-8, progress=None):
    """A partition without overlaps that applies, at every θ, the least-cost law (ties to the lower index).

    Raises :class:`EmpcError` unless every region's cost is linear (γ = 0).
    """
    regions = partition.regions
    if any(np.any(r.gamma != 0.0) for r in regions):
        raise EmpcError("--remove-overlaps needs linear costs (1- or ∞-norm); quadratic costs overlap along curves")
    boxes = [_bbox(r.H, r.h) for r in regions]
    out = []
    for i, ri in enumerate(regions):
        pieces = [(np.asarray(ri.H), np.asarray(ri.h))]
        lo_i, hi_i = boxes[i]
        for j, rj in enumerate(regions):
            if j == i or not pieces:
                continue
            lo_j, hi_j = boxes[j]
            if np.any(lo_j > hi_i + 1e-9) or np.any(lo_i > hi_j + 1e-9):
                continue
            da, db = rj.alpha - ri.alpha, ri.beta - rj.beta
            same = np.allclose(da, 0.0, atol=1e-12) and abs(db) <= 1e-12 * max(1.0, abs(ri.beta))
            if same and j > i:
                continue  # equal costs: the lower index keeps the tie
            if same:
                D, d = np.asarray(rj.H), np.asarray(rj.h)
            else:
                D, d = np.vstack([rj.H, da[None, :]]), np.r_[rj.h, db]
            pieces = [q for P in pieces for q in _difference(P[0], P[1], D, d, region_tol / 2)]
        for G, g in pieces:
            G, g = _irredundant(G, g)
            centre, radius = _chebyshev(G, g)
            if radius <= region_tol / 2:
                continue
            out.append(dataclasses.replace(ri, H=freeze(G), h=freeze(g), point=freeze(centre)))
        if progress is not None:
            progress(len(out), len(regions) - i - 1)
    meta = dict(partition.metadata)
    meta["overlaps_removed"] = True
    meta["regions_before_overlap_removal"] = len(regions)
    return dataclasses.replace(partition, regions=tuple(out), metadata=meta)
