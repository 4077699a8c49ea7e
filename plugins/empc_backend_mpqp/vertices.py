"""Which rows of a full-dimensional region touch it: the explorer's neighbour filter.

For an optimal set A with full-dimensional region P_A, a neighbour B (A∖{i},
A∪{j} or a swap A∖{i}∪{j}) is optimal at a parameter of P_A only where the
region row of the moved constraint vanishes there: λ_i = 0 for a removal,
μ_j = 0 for an addition or a swap (the multipliers of an LICQ set are unique).
At every θ the LICQ sets optimal there are connected by single moves between
sets optimal at θ (they are the independent supports of the vertices of the
multiplier polyhedron, joined by its edges), so walking only the moves whose
row touches P_A — whose hyperplane meets the closed polytope — still reaches
every optimal set: take a path between two regions through Θ and chain the
sets optimal at the points where it crosses from one region to the next.

A row touches when its slack is (nearly) zero at a vertex of P_A, and the
vertices come from one halfspace intersection around the Chebyshev centre:
a Graham scan of the dual points in the plane, Qhull in three and four
dimensions.  A row that does not touch is strictly redundant too, which the
region builder uses instead of a solve.  Anything doubtful — a thin region,
a Qhull error, vertices that do not satisfy every row — answers ``None`` and
the explorer tests every neighbour, as without the filter.
"""

from __future__ import annotations

from itertools import chain

import numpy as np
from scipy.spatial import HalfspaceIntersection
from scipy.spatial import QhullError

#: A row touches P_A when its slack at some vertex is at most this (unit rows,
#: t in [−1, 1]^p): far above the explorer's slack (1e-8) and Qhull's rounding,
#: so a neighbour that meets P_A within the tolerances is never skipped.
TOUCH = 1e-6
#: Regions with a smaller Chebyshev radius get no filter (every neighbour is tested).
MIN_RADIUS = 1e-9
#: Vertices may violate a row by at most this (else the filter is not used).
VERTEX_TOL = 1e-8
#: A vertex lies on a row's facet when the row's slack there is at most this.
FACET_TIGHT = 1e-9
#: A row with fewer than p vertices this close holds no facet (it is redundant).
FACET_NEAR = 1e-7
#: ... and only when its tight vertices extend this far in p − 1 directions.
FACET_EXTENT = 1e-7
#: Parameter dimensions the filter is used for (Qhull's cost and vertex counts grow fast beyond).
MAX_DIM = 4


def vertices(G: np.ndarray, g: np.ndarray, centre: np.ndarray):
    """(V, kept) of the bounded polytope {t : G t ≤ g} around the interior ``centre``, or None.

    ``V`` (k, p) are its vertices; ``kept`` (bool per row) the rows found
    irredundant (the vertices of the dual hull: a row that only passes
    through a vertex, or repeats another, is not among them) — by Qhull, or
    in the plane by :func:`_polygon`.
    """
    p = G.shape[1]
    kept = np.zeros(G.shape[0], bool)
    if p == 1:
        a = G[:, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = g / a
        pos, neg = np.flatnonzero(a > 0), np.flatnonzero(a < 0)
        if not (pos.size and neg.size):
            return None
        iu, il = pos[np.argmin(ratio[pos])], neg[np.argmax(ratio[neg])]
        if ratio[il] > ratio[iu]:
            return None
        kept[[il, iu]] = True
        return np.array([[ratio[il]], [ratio[iu]]]), kept
    if p == 2:
        return _polygon(G, g, centre)
    try:
        hs = HalfspaceIntersection(np.column_stack([G, -g]), centre)
        V = hs.intersections
        kept[np.fromiter(chain.from_iterable(hs.dual_facets), dtype=np.intp)] = True
    except (QhullError, ValueError):
        return None
    if not np.all(np.isfinite(V)):
        return None
    return V, kept


def _polygon(G: np.ndarray, g: np.ndarray, centre: np.ndarray):
    """:func:`vertices` in the plane, without Qhull: a Graham scan of the dual points.

    With slacks s = g − G c > 0 at the interior ``centre`` c, row i is
    irredundant exactly when its dual point G_i / s_i is a vertex of the
    dual points' convex hull (which holds the origin inside), and two rows
    consecutive on that hull meet at a vertex of the polygon.  The points
    are scanned by angle around the origin from the farthest one (a hull
    vertex), the farther first on equal angles and the first row of equal
    points only; a point that does not turn left (by more than 1e-12 of the
    largest squared radius) is dropped, as Qhull drops a row that only
    passes through a vertex or repeats another.
    In situ this is 2–3× cheaper than a Qhull call.
    """
    s = g - G @ centre
    if s.min() <= 0:
        return None
    D = G / s[:, None]
    x, y = D[:, 0], D[:, 1]
    rad = x * x + y * y
    order = np.lexsort((-rad, np.arctan2(y, x))).tolist()
    start = int(np.argmax(rad[order]))
    order = order[start:] + order[:start]
    X, Y = x.tolist(), y.tolist()
    tol = 1e-12 * float(rad.max())
    hull = []
    for i in order:
        xi, yi = X[i], Y[i]
        if hull and xi == X[hull[-1]] and yi == Y[hull[-1]]:
            continue  # a repeated row: the first copy stays (equal points come in row order)
        while len(hull) >= 2:
            a, b = hull[-2], hull[-1]
            if (X[b] - X[a]) * (yi - Y[a]) - (Y[b] - Y[a]) * (xi - X[a]) > tol:
                break
            hull.pop()
        hull.append(i)
    while len(hull) >= 3:
        a, b, c = hull[-2], hull[-1], hull[0]
        if (X[b] - X[a]) * (Y[c] - Y[a]) - (Y[b] - Y[a]) * (X[c] - X[a]) > tol:
            break
        hull.pop()
    if len(hull) < 3:
        return None
    P, Q = D[hull], D[hull[1:] + hull[:1]]
    det = P[:, 0] * Q[:, 1] - P[:, 1] * Q[:, 0]
    V = centre + np.column_stack([Q[:, 1] - P[:, 1], P[:, 0] - Q[:, 0]]) / det[:, None]
    kept = np.zeros(G.shape[0], bool)
    kept[hull] = True
    return V, kept


def touching(G: np.ndarray, g: np.ndarray, centre: np.ndarray, radius: float):
    """(touch, facet, redundant) per row of unit rows G t ≤ g (the box among them), or None when undecided.

    ``touch``: the row's hyperplane meets the polytope (a vertex within
    :data:`TOUCH`).  ``redundant``: fewer than p vertices lie within
    :data:`FACET_NEAR` of the row (every row that does not touch, and the
    ones touching a lower-dimensional face only), so it holds no facet, not
    even a tiny one, or it has slack above :data:`FACET_TIGHT` at every
    vertex (far above the vertices' rounding): it is redundant.  ``facet``:
    Qhull keeps the row, vertices on it (within :data:`FACET_TIGHT`) span
    p − 1 dimensions by more than :data:`FACET_EXTENT` and no other such
    row lies on the same vertices, so it holds a facet.  Rows the box
    implies with room to spare (‖G_r‖₁ < g_r) are settled before Qhull:
    they neither touch nor hold a facet.
    """
    p = G.shape[1]
    if p < 1 or p > MAX_DIM or radius is None or radius < MIN_RADIUS:
        return None
    m = G.shape[0]
    inside = np.abs(G).sum(axis=1) < g - TOUCH  # never reaches the box's boundary, let alone the polytope's
    rows = np.flatnonzero(~inside)
    Gr, gr = G[rows], g[rows]
    found = vertices(Gr, gr, centre)
    if found is None:
        return None
    V, kept = found
    if V.shape[0] < p + 1:
        return None
    slack = gr[:, None] - Gr @ V.T
    low = slack.min(axis=1)
    if low.min() < -VERTEX_TOL:
        return None
    tight = slack <= FACET_TIGHT
    count = tight.sum(axis=1)
    red = ((slack <= FACET_NEAR).sum(axis=1) < p) | (low > FACET_TIGHT)
    cand = np.flatnonzero(kept & (count >= p) & ~red)
    if cand.size:
        # rows tight at the same vertices share one facet (near-duplicates): neither is settled here
        T = tight[cand].astype(float)
        overlap = T @ T.T
        c = count[cand].astype(float)
        same = (overlap == c[:, None]) & (overlap == c[None, :])
        cand = cand[same.sum(axis=1) == 1]
    if cand.size and p >= 2:
        # the tight vertices must span p − 1 dimensions (a degenerate vertex can be listed more than once):
        # each row's tight vertices relative to its first one, the others zero
        Tc = tight[cand]
        rel = V[None, :, :] - V[Tc.argmax(axis=1)][:, None, :]
        rel[~Tc] = 0.0
        if p == 2:
            span = np.abs(rel).max(axis=(1, 2))
        else:  # the (p − 1)-th singular value, from the p × p Gram matrices
            span = np.sqrt(np.maximum(np.linalg.eigvalsh(np.einsum("cvi,cvj->cij", rel, rel))[:, 1], 0.0))
        cand = cand[span > FACET_EXTENT]
    touch = np.zeros(m, bool)
    touch[rows] = low <= TOUCH
    redundant = np.ones(m, bool)
    redundant[rows] = red
    facet = np.zeros(m, bool)
    facet[rows[cand]] = True
    return touch, facet, redundant
