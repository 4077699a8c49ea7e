"""Binary search tree over hyperplanes for ``--search tree`` (built offline, at export).

Shared by the exporters: :func:`build` returns a :class:`Tree` (planes, nodes,
leaves); each exporter renders it in its language.

Every internal node holds a hyperplane ``a'θ ≤ b``; θ goes left when it holds.
The tree is grown over *cells* (the parameter box cut by the path's
half-spaces). Each cell keeps

* its **core** candidates: regions that meet the cell with positive width
  (they decide the law), each with the vertices of ``R_i ∩ cell``;
* its **fringe**: regions within ``reach`` of the cell that are not core
  (thin slivers, lower-dimensional regions, neighbours across a face). They
  only matter within the containment tolerance of a boundary.

Classification is by vertices, not LPs: every region's vertices are computed
once — by clipping the box of its axis-aligned rows with its few other rows
(:func:`_box_vertices`: no qhull, no LP; the usual case of hybrid laws), else
by ``scipy.spatial.HalfspaceIntersection`` (within a wide box: a region
none of whose vertices touches it is bounded, an LP decides the others), and
a cut by a hyperplane clips a vertex set exactly into both of its sides (the
kept vertices plus the crossing points of the edges — pairs of vertices whose
common active constraints no third vertex shares, the combinatorial
adjacency test). So scoring a hyperplane is one matrix product of the
stacked vertices.

Leaves name **laws**, not regions: laws ``(F_i, g_i)`` equal within
``LAW_RTOL`` (relative to the size of u over the box) are one law. Candidates
that cannot win in the cell are dropped first (*dominance*): when region ``i``
contains the whole cell, a later region (``first-region``) or one whose affine
cost is higher on the whole cell (``obj``, equal quadratic terms) never wins
there; in a continuous (non-overlapping) partition a region containing the
cell leaves no other core candidate — the flag is checked where it is used: a
second candidate that shares a ball of radius ``reach`` with the containing
region (a facet test, else an LP) makes the build start again treating the
partition as overlapping. Cost-difference hyperplanes ``J_i = J_j`` are split
candidates of overlapping partitions, so dominance can resolve the tiebreak.

**Cells whose candidates share one law.** One candidate containing the cell
(within tol/2) makes a law leaf with nothing to test. Otherwise the leaf's
*guard* is the candidates' *outer facets*: their rows that every candidate's
vertices satisfy and that cut the cell, less those implied there (not facets
of ``P = cell ∩ outer facets``); θ that passes them gets the law when the
candidates provably **cover** ``P``: walking from inside a piece to a point of
``P`` outside every piece, one leaves the last piece through one of its facets
inside ``P``, so it is enough that each such facet (a region row active at ≥ p
of the piece's vertices, not an outer facet nor a plane of the cell) lies,
within tol/2, in the candidates beyond it — one containing it, or their union
by a region difference in the facet (the same clipping, at most
``PROOF_CLIPS`` clips). A single candidate covers ``P`` by construction. A
covered cell is split further while that shortens the guard: by the sampled
cost (a share ``GUARD_GAIN`` saved) or, for a guard costing more than
``GUARD_LONG``, its worst case; the candidate planes are the coordinate
mid-planes, the candidates' facets and the bisectors of adjacent outer facets
(one of the two is implied on each side), and each part is guarded by the
outer facets that are facets of ``P`` ∩ its side (no new proof). A leaf whose
cover is not proven (a hole, a non-convex union, the work limit) tests its
candidates' rows not implied by the cell; such a cell with samples is split
further instead while a split helps. A cell that still has several laws
(limits or no reducing split: at most ``LIST_LEAF_MAX`` candidates, else a
``vec`` leaf; or no sample and at most ``LIST_SMALL`` candidates) is a list
leaf: its candidates, each by its **sole certificate** cut to the cell, then
the exact search. A region's sole certificate (:meth:`_Builder._sole`, made
once per region) shows that θ lies in it, as the sequential search decides,
and in no region of another law: its rows within tol, and where a row's value
comes within a bound of the sliver of another law's region grown by tol, that
region's own test fails. Cut to a cell, it keeps the rows the cell may
violate and the rivals the cell may reach. The closed loops that spend their
time in thin regions (a rate limit's) are answered there without the exact
search.

**NaN exactly where the other searches give NaN.** The root check rejects θ
outside the regions' bounding box (grown by ``reach``; NaN and inf too; θ
within the larger box of the regions grown by tol goes to the exact search). A
cell without core candidates is a NaN leaf, or a ``vec`` leaf when its fringe
is not empty. Where a leaf's own test fails (a guard row, or no candidate
contains θ), its ``fallback`` lists the regions that can contain θ there —
its candidates and its fringe (up to ``FALLBACK_MAX``; else the vectorized
search after the candidates); they are tested with the tiebreak, all NaN when
none contains θ.

**Identical to the sequential search, facets included.** Containment is
``H_i θ − h_i ≤ tol`` row by row, so near a vertex whose rows are
ill-conditioned a region grown by tol reaches much further than tol: every
region's reach is measured (how far its vertices move when each row is
relaxed by tol) and the fringe is taken by it. A law leaf also lists its
**rivals**: fringe regions of another law that may contain θ of the cell
within tol and win the tiebreak there (``first-region``: a lower index than
one of its candidates; ``obj``: not costlier on the whole cell). For each
rival the part of the region grown by tol that lies in the cell is computed
by clipping (none: no rival), and a few cheap necessary conditions for θ to
lie in it are chosen by how many points of the cell (and around that part)
they reject per unit of cost - a coordinate bound, the value of a guard plane
the leaf computes anyway or of one of the ``PATH_VALUES`` node planes above
it (the code keeps such a value where most leaves below read it), or one row
of the rival. θ that passes them and the
rival's own test goes to the exact search. Where a leaf's own test fails, the
fallback regions are tested as the sequential search tests them. Laws equal
within ``LAW_RTOL`` are one: the exporters write each law class's first law in
every search (:func:`law_representatives`), so the same choice gives the same
bits.

**Split choice.** The pool is the candidates' facets (unit normals,
de-duplicated, only those cutting the cell; at most ``POOL`` evenly spaced),
the coordinate mid-planes of the cell's bounding box and, for ``obj`` on
overlapping partitions, cost-difference planes. A fixed sample of
``SAMPLES`` points of the box (seeded; each with the law the tiebreak picks
there, NaN points weighted ``NAN_WEIGHT``) estimates where θ lands: a plane's
score is its evaluation cost (by its non-zero coefficients) for the cell's
samples plus, per child, their weight times (the entropy of their laws +
log2 of the child's number of laws), plus ``NODE_COST`` per node the children
still need — so likely θ reach their leaves in few, cheap comparisons. Ties,
and cells with fewer than ``MIN_SAMPLES`` samples, go to (the larger child's
number of laws after dominance, the larger child's number of candidates, the
sum, pool order); cells without samples split by (the larger child's number
of candidates, the sum, the laws). A split must reduce the laws or the
candidates of the larger child.

**Large partitions** (hybrid laws: thousands of regions, most of them boxes
in integer parameters cut by a few planes) are built without O(regions²)
work. A partition not flagged continuous is checked for overlaps once
(:meth:`_Builder._disjoint`: only pairs whose bounding boxes overlap, found on
a grid, each separated by a facet of one of them, else by an LP); when no two
regions overlap it is treated as a partition (a region containing a cell
leaves no other candidate). A cell with at least ``AXIS_MIN`` candidates
first tries the coordinate planes at the bounds of its pieces' bounding boxes
(exact, from their vertices; all positions at once by sorting): one that cuts
at most ``AXIS_CUT`` of them and leaves at most ``AXIS_BALANCE`` on each side
is taken without scoring, and needs no clipping of the pieces it does not
cut. With more than ``LARGE`` regions every cell tries such planes (cutting
none) first, and the guard refinements (guard splits, implied guard rows)
that only straight-line Python code uses are skipped.

Everything is deterministic: no clock decides anything, the work budget
(``MAX_CLIPS`` vertex-set clips, ``MAX_NODES`` nodes, both grown by a fixed
amount per region beyond ``BUDGET_FREE`` regions) is a count, and large matrix
products run in blocks small enough for single-threaded BLAS.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

LAW_RTOL = 1e-9
POOL = 64
LIST_MAX = 8       # an overlapping cell this small whose split reduces no law becomes a list leaf
LIST_LEAF_MAX = 16  # larger unresolved leaves hand θ to the vectorized search
LIST_SMALL = 24    # a cell without sampled points and at most this many candidates becomes a list leaf
SCORED = 8         # planes scored with dominance per node (overlapping partitions)
MAX_DEPTH = 48
MAX_NODES = 20000
#: Work budget: vertex-set clips (each a matrix product over one polytope's vertices, both
#: sides at once). A count, not a clock, so the same partition gives the same tree (or the
#: same refusal) on any machine; the drone partition of 269 regions needs about 10,000.
MAX_CLIPS = 150_000
#: Beyond BUDGET_FREE regions both budgets grow by so much per region (large partitions).
BUDGET_FREE = 2000
#: Partitions with more regions skip the guard splits (their trees are too large for straight-line code,
#: and only that uses a leaf's guard).
LARGE = 2000
CLIPS_PER_REGION = 20
NODES_PER_REGION = 4
#: Clips one cover proof (a law leaf's region difference) may use before the leaf is left unproven.
PROOF_CLIPS = 300
#: Sample points that estimate where θ lands (split scores only; never decide a law).
SAMPLES = 1 << 14
NAN_WEIGHT = 0.25
MIN_SAMPLES = 8    # cells with fewer sampled points are split by the combinatorial criterion
NODE_COST = 1e-5   # expected comparisons per θ that one more node is worth (tree size against speed)
GUARD_GAIN = 0.95  # a covered cell is split further when that saves this share of its guard's sampled cost,
GUARD_LONG = 3.0   # or when its guard costs more than this many dense comparisons and a split of the
GUARD_STEP = 1.0   # GUARD_TRIES best planes shortens the longer part's guard by this much
GUARD_TRIES = 8
FALLBACK_MAX = 24  # a longer fringe is not listed (the vectorized search after the candidates)
DISJOINT_PAIRS = 4_000_000  # bounding-box pairs the disjointness check of an overlapping-flagged partition may test
DISJOINT_LPS = 2000        # and LPs it may solve
AXIS_MIN = 64      # cells with this many candidates (any in large partitions: then cutting none) try
                   # coordinate planes by bounding boxes first:
AXIS_CUT = 0.02    # one cutting at most this share of them,
AXIS_BALANCE = 0.75  # whose larger side keeps at most this share,
AXIS_CUT_WEIGHT = 4  # the best by (cut · this + the larger side)
#: Rival tests may read the values of this many node planes nearest the leaf (kept in locals on the way down).
PATH_VALUES = 3
SOLE_MIN = 0.5     # a region gets no sole certificate when a rival's sliver reaches deeper into it along every row
SOLE_CLIP = 0.9    # a rival's sliver is clipped to the region when the unclipped bound excludes less of it
SOLE_CLIPS = 200   # clips per region the sole certificates may spend (beyond: the remaining regions get none)
BOX_GENERAL = 6    # regions with at most this many non-axis rows (and a box of axis rows): vertices by clipping


def rounding_bound(Hs, hs, lo, hi) -> float:
    """A bound on the rounding of one row's value ``H_i θ − h_i`` at any θ of the box [lo, hi], however it is
    summed (1e-12 of the largest magnitude a row's terms reach there, plus 1e-12)."""
    tmax = np.maximum(np.abs(np.asarray(lo, float)), np.abs(np.asarray(hi, float)))
    tmax = np.where(np.isfinite(tmax), tmax, 0.0)       # a trivial tree tests no row
    mag = 0.0
    for H, h in zip(Hs, hs):
        H, h = np.asarray(H, float), np.asarray(h, float)
        if len(h):
            mag = max(mag, float(np.max(np.abs(H.reshape(len(h), -1)) @ tmax + np.abs(h))))
    return 1e-12 * (1.0 + mag)


class TreeUnavailable(Exception):
    """The tree cannot be built within limits (the exporter falls back to vectorized search)."""


class _Overlapping(Exception):
    """The partition is flagged continuous, but two regions overlap: build again as overlapping."""


@dataclass
class Leaf:
    kind: str                 # "nan" | "vec" | "law" | "list"
    region: int = -1          # law leaf: the representative region
    checks: tuple = ()        # law leaf: ("cands", ((i, rows), ...)), largest piece first, rows not implied by the
                              # cell (() when covered); () when one region holds the cell
    cands: tuple = ()         # list leaf: ((i, rows), ...) in partition order
    sole: tuple = ()          # list leaf: ((i, tests, others), ...) the candidates' sole certificates (Tree.sole) cut
                              # to the cell: tests ((k, c, rivals), ...) per row of i that θ of the cell may fail
                              # (c None: containment only), others the entries of its others still needed
    covered: bool = False     # law leaf: θ in the cell that satisfies ``guard`` lies in a candidate (no test needed)
    guard: tuple = ()         # covered law leaf: ((a, b), ...) outer facets a'θ ≤ b (as emitted) θ must satisfy
    fallback: tuple = ()      # (candidates, fringe): where the leaf's test fails, the regions that may contain θ;
                              # fringe None: too many (the vectorized search after the candidates); (): not listed
    rivals: tuple = ()        # law leaf: ((j, row, box), ...) regions of other laws that may contain θ in the cell
                              # within tol and win the tiebreak there; row: the one of j's rows that best separates
                              # it from the cell (-1: none); box: ((axis, lo, hi), ...) j grown by tol lies in
                              # lo <= θ_axis <= hi (None: no bound), the most selective axis first. θ in one of them
                              # goes to the exact search.


@dataclass
class Tree:
    planes: list              # (a, b) as emitted: a'θ ≤ b, max |a_j| = 1
    nodes: list               # [plane, left, right]; child ≥ 0 node, < 0 leaf -c-1
    leaves: list
    root: int
    lo: np.ndarray            # root check box
    hi: np.ndarray
    reach: float
    tol: float = 0.0          # the containment tolerance it was built for
    outer_lo: np.ndarray = None   # θ in this box but outside [lo, hi] may lie in a region grown by tol
    outer_hi: np.ndarray = None   # (the exact search decides); None: the same as [lo, hi]
    law_rep: np.ndarray = None    # per region, the first region of its law class (:func:`law_representatives`)
    outside_nan: bool = True  # False: θ outside [lo, hi] may lie in an unbounded region (vectorized search there)
    stats: dict = field(default_factory=dict)
    continuous: bool = False  # the regions do not overlap (a fallback list may stop at its first containing region)
    row_order: list = field(default_factory=list)  # per region, its rows by the size of their facet (a test of the
                                                   # region fails soonest when it tries these first)
    sole: list = field(default_factory=list)       # per region, None or its sole certificate (:meth:`_Builder._sole`)


# ---------------------------------------------------------------- products
_MM_BLOCK = 1 << 17   # multiply-adds per BLAS call: below OpenBLAS's threading threshold


def _mm(X, Y):
    """X @ Y in blocks small enough for single-threaded BLAS (threads cost more than they save here,
    above all on a loaded machine; the blocks do not change the result)."""
    m, k = X.shape
    n = Y.shape[1] if Y.ndim == 2 else 1
    if m * n * max(k, 1) <= _MM_BLOCK or m == 0:
        return X @ Y
    if m >= n or Y.ndim == 1:
        step = max(1, _MM_BLOCK // (n * max(k, 1)))
        return np.concatenate([X[i:i + step] @ Y for i in range(0, m, step)])
    step = max(1, _MM_BLOCK // (m * max(k, 1)))
    return np.concatenate([X @ Y[:, j:j + step] for j in range(0, n, step)], axis=1)


# --------------------------------------------------------------- polytopes
def _incidence(V, H, h, eps):
    return (np.abs(V @ H.T - h) <= eps).astype(np.float32)


def _vertices(H, h, point, eps, scale):
    """Vertices (n, p) of {Hθ ≤ h} and their incidence with its rows, or None (degenerate/empty)."""
    from scipy.optimize import linprog
    from scipy.spatial import HalfspaceIntersection

    p = H.shape[1]
    if p == 1:
        a = H[:, 0]
        up = h[a > 0] / a[a > 0]
        dn = h[a < 0] / a[a < 0]
        if np.any((a == 0) & (h < 0)) or not len(up) or not len(dn):
            return None
        lo, hi = float(dn.max()), float(up.min())
        if hi - lo < 1e-7 * scale:
            return None
        V = np.array([[lo], [hi]])
        return V, _incidence(V, H, h, 100 * eps)
    c = None
    if point is not None and np.all(np.isfinite(point)) and np.max(H @ point - h) < -1e-7 * scale:
        c = np.asarray(point, float)
    else:
        norms = np.linalg.norm(H, axis=1)
        res = linprog(np.r_[np.zeros(p), -1.0], A_ub=np.c_[H, norms], b_ub=h,
                      bounds=[(None, None)] * p + [(0, scale)], method="highs")
        if res.status != 0 or res.x[-1] < 1e-7 * scale:
            return None
        c = res.x[:p]
    try:
        hs = HalfspaceIntersection(np.c_[H, -h], c)
        V = np.asarray(hs.intersections, float)
    except Exception:
        return None
    if not np.all(np.isfinite(V)) or len(V) < p + 1:
        return None
    V = _dedupe(V, scale)
    return V, _incidence(V, H, h, 100 * eps)


_CORNERS = {}


def _corners(p):
    """The corners of the unit box in R^p as 0/1 rows (the first coordinate slowest) and their incidence
    with the box's faces (columns 2j: x_j = lo_j, 2j + 1: x_j = hi_j); shared, read-only."""
    if p not in _CORNERS:
        bits = np.array(list(np.ndindex(*([2] * p))), float).reshape(-1, p)
        inc = np.zeros((len(bits), 2 * p), np.float32)
        inc[:, 0::2] = bits == 0
        inc[:, 1::2] = bits == 1
        bits.flags.writeable = inc.flags.writeable = False
        _CORNERS[p] = (bits, inc)
    return _CORNERS[p]


def _box_vertices(H, h, point, eps, scale, wlo, whi, max_general=BOX_GENERAL):
    """Vertices and incidence of {Hθ ≤ h} (unit rows) by clipping, when its axis-aligned rows bound a box
    and at most ``max_general`` rows are not axis-aligned: the box's corners clipped by those rows
    (no qhull, no LP; a bound missing from the axis rows is taken from the wide box ``[wlo, whi]``,
    and a result touching it is left to the general path). ``False``: not applicable (use
    :func:`_vertices`); None: empty or lower-dimensional."""
    m, p = H.shape
    if p > 8 or point is None or not np.all(np.isfinite(point)):
        return False
    nz = np.abs(H) > 1e-15
    axis = nz.sum(1) == 1
    if m - int(axis.sum()) > max_general:
        return False
    if np.max(H @ point - h) >= -1e-7 * scale:
        return False                                 # not clearly interior: the general path decides
    lo, hi = np.full(p, -np.inf), np.full(p, np.inf)
    ar = np.flatnonzero(axis)
    jj = np.argmax(nz[ar], axis=1)
    c = H[ar, jj]
    bound = h[ar] / c
    up = c > 0
    np.minimum.at(hi, jj[up], bound[up])
    np.maximum.at(lo, jj[~up], bound[~up])
    wide = np.r_[~np.isfinite(lo), ~np.isfinite(hi)]          # the wide box stands in for a missing bound
    lo, hi = np.where(np.isfinite(lo), lo, wlo), np.where(np.isfinite(hi), hi, whi)
    if np.any(hi - lo < 1e-7 * scale):
        return None
    bits, inc = _corners(p)
    V = np.where(bits > 0, hi, lo)
    for r in np.flatnonzero(~axis):
        left, _right = _clip2(V, inc, V @ H[r] - h[r], eps, p)
        if left is None:
            return None
        V, inc = left
    cols = np.r_[2 * np.arange(p), 2 * np.arange(p) + 1][wide]
    if len(cols) and inc[:, cols].any():
        return False                                 # touches the wide box: maybe unbounded
    V = _dedupe(V, scale)
    if len(V) < p + 1:
        return None
    return V, _incidence(V, H, h, 100 * eps)


def _dedupe(V, scale):
    """V without repeated points (equal on a grid of 1e-10·scale), first occurrences in order."""
    key = np.round(V / (1e-10 * scale)).astype(np.int64)
    o = np.lexsort(key.T[::-1])
    ks = key[o]
    dup = np.all(ks[1:] == ks[:-1], axis=1)
    if not dup.any():
        return V
    return V[np.sort(o[np.r_[True, ~dup]])]


def _clip2(V, inc, s, eps, p):
    """Both parts ({s ≤ 0}, {s ≥ 0}) of the polytope with vertices V (incidence inc, values s of the new row).

    ``inc`` is a float32 0/1 matrix (vertices × constraints). Each part is ``(V, inc)`` or
    None when no vertex lies strictly on its side. The new vertices are the crossings of
    the edges: pairs (inside, outside) sharing ≥ p − 1 active constraints such that no
    third vertex has all of them active (the combinatorial adjacency test, exact for
    degenerate polytopes too). A supporting plane (no vertex strictly beyond it) leaves the
    polytope as it is.
    """
    inn = s < -eps
    out = s > eps
    if not out.any():
        return ((V, inc) if inn.any() else None), None
    if not inn.any():
        return None, (V, inc)
    on = ~(inn | out)
    ia, ob = np.flatnonzero(inn), np.flatnonzero(out)
    a, b = np.nonzero(inc[ia] @ inc[ob].T >= p - 1.5)
    a, b = ia[a], ob[b]
    C = inc[a] * inc[b]
    if len(a):
        # vertices having every common constraint of the pair: only the pair itself for an edge
        edge = ((C @ inc.T) >= C.sum(1)[:, None] - 0.5).sum(1) == 2
        a, b, C = a[edge], b[edge], C[edge]
    si, so = s[a], s[b]
    W = V[a] + (si / (si - so))[:, None] * (V[b] - V[a])
    w, n_new = inc.shape[1], len(a)
    parts = []
    for keep in (inn | on, out | on):
        k = int(keep.sum())
        PV = np.empty((k + n_new, p))
        PV[:k] = V[keep]
        PV[k:] = W
        PI = np.empty((k + n_new, w + 1), np.float32)
        PI[:k, :w] = inc[keep]
        PI[:k, w] = on[keep]
        PI[k:, :w] = C
        PI[k:, w] = 1.0
        parts.append((PV, PI))
    return parts[0], parts[1]


def _bounded(H):
    """{Hθ ≤ h} (if non-empty) is bounded: H has full column rank and Hd ≤ 0, 1'(−Hd) ≥ 1 is infeasible."""
    from scipy.optimize import linprog

    p = H.shape[1]
    if np.linalg.matrix_rank(H) < p:
        return False
    res = linprog(np.zeros(p), A_ub=np.vstack([H, H.sum(0)[None, :]]), b_ub=np.r_[np.zeros(len(H)), -1.0],
                  bounds=[(None, None)] * p, method="highs")
    return res.status == 2


def _group_pairs(key, limit):
    """All pairs (x < y in position) of items with equal ``key``, or None beyond ``limit`` pairs."""
    order = np.argsort(key, kind="stable")
    ks = key[order]
    bounds = np.r_[0, np.flatnonzero(ks[1:] != ks[:-1]) + 1, len(ks)]
    size = np.diff(bounds)
    pos = np.arange(len(ks)) - np.repeat(bounds[:-1], size)
    cnt = np.repeat(size, size) - pos - 1
    total = int(cnt.sum())
    if total > limit:
        return None
    a = np.repeat(np.arange(len(ks)), cnt)
    starts = np.r_[0, np.cumsum(cnt)[:-1]]
    b = np.arange(total) - np.repeat(starts, cnt) + a + 1
    return order[a], order[b]


def _box_pairs(lo, hi, r2, limit):
    """Index pairs (i < j) of boxes [lo, hi] that overlap by more than ``r2`` in every coordinate, or None when
    finding them needs more than ``limit`` candidate pairs. Candidates: boxes sharing a cell of a grid over
    two coordinates (the two whose box extents are smallest against their spread; cells of the median
    extent), each box entered in every cell it meets."""
    n, p = lo.shape
    if n < 2:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    ext = hi - lo
    spread = np.maximum(hi.max(0) - lo.min(0), 1e-300)
    axes = np.argsort(np.median(ext, axis=0) / spread, kind="stable")[:min(2, p)]
    span, first = [], []
    for j in axes:
        g = max(float(np.median(ext[:, j])), float(spread[j]) / (4 * n))
        c0 = np.floor((lo[:, j] - lo[:, j].min()) / g).astype(np.int64)
        c1 = np.floor((hi[:, j] - lo[:, j].min()) / g).astype(np.int64)
        first.append(c0)
        span.append(c1 - c0 + 1)
    reps = np.prod(span, axis=0)
    if int(reps.sum()) > limit:
        return None
    box = np.repeat(np.arange(n), reps)
    k = np.arange(int(reps.sum())) - np.repeat(np.r_[0, np.cumsum(reps)[:-1]], reps)
    key = np.zeros(len(box), np.int64)
    for d in range(len(axes)):
        sd = span[d][box]
        cd = first[d][box] + k % sd
        k = k // sd
        key = key * (int(first[d].max() + span[d].max()) + 1) + cd
    found = _group_pairs(key, limit)
    if found is None:
        return None
    a, b = box[found[0]], box[found[1]]
    a, b = np.minimum(a, b), np.maximum(a, b)
    pair = np.unique(a * n + b)
    a, b = pair // n, pair % n
    ov = np.all((np.minimum(hi[a], hi[b]) - np.maximum(lo[a], lo[b])) > r2, axis=1)
    return a[ov], b[ov]


def _law_classes(F, g, lb, ub):
    """One id per law, laws equal within LAW_RTOL · size of u over the box are one; first seen wins."""
    M = len(F)
    if M == 0:
        return np.zeros(0, np.int64)
    tmax = np.maximum(np.abs(lb), np.abs(ub))
    umax = np.abs(F) @ tmax + np.abs(g)                         # (M, nu)
    scale = 1.0 + float(umax.max())
    thr = LAW_RTOL * scale
    reps, ids = [], np.empty(M, np.int64)
    for i in range(M):
        if reps:
            r = np.array(reps)
            d = np.abs(F[r] - F[i]) @ tmax + np.abs(g[r] - g[i])          # (n_reps, nu)
            hit = np.flatnonzero(np.all(d <= thr, axis=1))
            if len(hit):
                ids[i] = int(hit[0])
                continue
        ids[i] = len(reps)
        reps.append(i)
    return ids


def law_representatives(partition) -> np.ndarray:
    """Per region, the region whose law (F, g) stands for its own: the first region of its law class (laws
    equal within ``LAW_RTOL`` of the size of u over the parameter box). Every search of an exporter writes
    these laws, so a tree that names laws, not regions, returns the same numbers."""
    R = partition.regions
    if not R:
        return np.zeros(0, np.int64)
    F = np.array([np.asarray(r.F, float) for r in R])
    g = np.array([np.asarray(r.g, float) for r in R])
    lb, ub = np.asarray(partition.theta_lb, float), np.asarray(partition.theta_ub, float)
    if not (np.all(np.isfinite(lb)) and np.all(np.isfinite(ub))):
        return np.arange(len(R), dtype=np.int64)      # no size of u to compare with (and no tree)
    ids = _law_classes(F, g, lb, ub)
    first = {}
    return np.array([first.setdefault(int(c), i) for i, c in enumerate(ids)], np.int64)


def _xlogx(c):
    c = np.asarray(c, float)
    return np.where(c > 0, c * np.log2(np.maximum(c, 1e-300)), 0.0)


# ----------------------------------------------------------------- builder
class _Builder:
    def __init__(self, partition, tiebreak, tol, max_nodes, max_clips):
        self.t0 = time.perf_counter()
        P = partition
        # the budgets grow with the partition (a count of regions: still the same on any machine)
        self.max_clips = max_clips + CLIPS_PER_REGION * max(0, P.n_regions - BUDGET_FREE)
        self.clips = 0
        self.max_nodes = max_nodes + NODES_PER_REGION * max(0, P.n_regions - BUDGET_FREE)
        self.p = p = P.n_theta
        self.M = M = P.n_regions
        self.tol = tol = float(tol)
        self.obj = tiebreak == "obj"
        self.continuous = bool(P.continuous)
        if M == 0:
            raise TreeUnavailable("the partition has no regions")
        if p == 0 or p > 12:
            raise TreeUnavailable(f"{p} parameters (the tree handles 1 to 12)")
        lb, ub = np.asarray(P.theta_lb, float), np.asarray(P.theta_ub, float)
        self.scale = scale = max(1.0, float(np.max(np.abs(np.r_[lb, ub][np.isfinite(np.r_[lb, ub])]), initial=1.0)))
        self.eps_v = 1e-11 * scale                       # a vertex is on a plane
        self.eps_core = max(1e-12 * scale, min(1e-9 * scale, 0.1 * tol)) if tol > 0 else 1e-11 * scale
        self.reach = max(100.0 * tol, 1e-8 * scale)
        self.cover = 0.5 * tol if tol > 0 else 1e-12 * scale
        R = P.regions
        self.H = [np.asarray(r.H, float).reshape(-1, p) for r in R]
        self.h = [np.asarray(r.h, float).reshape(-1) for r in R]
        self.F = np.array([np.asarray(r.F, float) for r in R])
        self.g = np.array([np.asarray(r.g, float) for r in R])
        self.gamma = np.array([np.asarray(r.gamma, float) for r in R]).reshape(M, p, p)
        self.alpha = np.array([np.asarray(r.alpha, float) for r in R]).reshape(M, p)
        self.beta = np.array([float(r.beta) for r in R])
        self.law = _law_classes(self.F, self.g, lb, ub)
        gkeys = {}
        self.gid = np.array([gkeys.setdefault(self.gamma[i].tobytes(), len(gkeys)) for i in range(M)])
        self.n_gamma = len(gkeys)
        # Heavily overlapping regions whose costs differ by non-affine terms cannot be told apart by
        # hyperplanes: the tree is then one leaf that hands θ to the vectorized search.
        self.trivial = None
        if not self.continuous and len(gkeys) > 1:
            lb0, ub0 = np.nan_to_num(lb, neginf=-1.0), np.nan_to_num(ub, posinf=1.0)
            pts = np.random.default_rng(0).uniform(lb0, ub0, size=(256, p))              # deterministic
            if all(len(h) for h in self.h):
                Hs, hs = np.vstack(self.H), np.concatenate(self.h)
                offs = np.cumsum([0] + [len(h) for h in self.h])[:-1]
                count = np.logical_and.reduceat(pts @ Hs.T - hs <= tol, offs, axis=1).sum(1)
                degree = float(count[count > 0].mean()) if np.any(count > 0) else 0.0
                if degree > 2.0:
                    self.trivial = f"regions overlap {degree:.0f}-fold with different quadratic costs"
        if self.trivial is not None:
            return
        if not (np.all(np.isfinite(lb)) and np.all(np.isfinite(ub))):
            raise TreeUnavailable("the parameter box is unbounded")
        self.Hn, self.hn = [], []
        for H, h in zip(self.H, self.h):
            n = np.linalg.norm(H, axis=1)
            if np.any(n <= 1e-12) or not np.all(np.isfinite(h)):
                raise TreeUnavailable("a region has a zero row or an infinite bound")
            self.Hn.append(H / n[:, None])
            self.hn.append(h / n)
        # Vertices within a wide box: a region none of whose vertices touches the box is bounded
        # (the box rows are redundant there); the others are decided by an LP. Unbounded (or
        # row-less) regions are cut to a box that holds the parameter box and every bounded
        # region; outside it the function uses the vectorized search (so nothing is lost there).
        span = np.maximum(ub - lb, scale)
        wlo, whi = lb - span, ub + span
        self.wlo, self.whi = wlo, whi
        self.grown = {}                 # region -> vertices (and incidence) of the region grown by tol, or None
        self.cell_planes = []           # the path's half-spaces a'θ ≤ b down to the cell being grown
        self.unbounded = np.zeros(M, bool)
        self.V, self.inc, self.degenerate = [None] * M, [None] * M, np.zeros(M, bool)
        pending = []
        for i, r in enumerate(R):
            m = len(self.h[i])
            if m == 0:
                self.unbounded[i] = True
                pending.append(i)
                continue
            point = None if r.point is None else np.asarray(r.point, float)
            res = _box_vertices(self.Hn[i], self.hn[i], point, self.eps_v, scale, wlo, whi)
            if res is not False:
                if res is None:
                    self.degenerate[i] = True
                else:
                    self.V[i], self.inc[i] = res
                continue
            Hb = np.vstack([self.Hn[i], np.eye(p), -np.eye(p)])
            hb = np.r_[self.hn[i], whi, -wlo]
            res = _vertices(Hb, hb, point, self.eps_v, scale)
            if res is not None and res[1][:, m:].any():
                if not _bounded(self.Hn[i]):
                    self.unbounded[i] = True
                    pending.append(i)
                    continue
                res = _vertices(self.Hn[i], self.hn[i], point, self.eps_v, scale)
            elif res is not None:
                res = (res[0], res[1][:, :m])
            if res is None:
                self.degenerate[i] = True
            else:
                self.V[i], self.inc[i] = res
        good = [i for i in range(M) if not self.degenerate[i] and not self.unbounded[i]]
        # per region, how far it may contain θ within tol (H θ ≤ h + tol): at an ill-conditioned vertex, or for
        # rows of small norm, further than reach (which stays the scale of numerical slivers)
        self.rreach = np.full(M, self.reach)
        self.rreach[good] = np.maximum(self.reach, 2.0 * self._inflation(good))
        self.degen_box = {}
        for i in np.flatnonzero(self.degenerate):
            box = self._grown_box(int(i), None if R[i].point is None else np.asarray(R[i].point, float))
            if box is not None:
                self.degen_box[int(i)] = box
        if good:
            allV = np.vstack([self.V[i] for i in good])
            blo, bhi = allV.min(0), allV.max(0)
        else:
            blo, bhi = np.full(p, np.inf), np.full(p, -np.inf)
        for lo_i, hi_i in self.degen_box.values():
            blo, bhi = np.minimum(blo, lo_i), np.maximum(bhi, hi_i)
        if pending:
            blo, bhi = np.minimum(blo, lb), np.maximum(bhi, ub)
        if not np.all(blo <= bhi):
            raise TreeUnavailable("every region is lower-dimensional or empty")
        self.lo, self.hi = blo - self.reach, bhi + self.reach
        # regions grown by tol beyond that box (ill-conditioned vertices): θ between the two boxes goes to the
        # exact search
        self.outer_lo, self.outer_hi = blo - self.rreach.max(), bhi + self.rreach.max()
        for i in pending:
            Hb, hb = self._rows_for_vertices(i)
            res = _vertices(Hb, hb, None, self.eps_v, scale)
            if res is None:
                self.degenerate[i] = True
                self.degen_box[i] = (self.lo.copy(), self.hi.copy())   # conservative: fringe everywhere
            else:
                self.V[i], self.inc[i] = res
        # piece bounding boxes (exact: from the vertices) for axis-aligned reasoning
        self.blo, self.bhi = np.full((M, p), np.inf), np.full((M, p), -np.inf)
        for i in range(M):
            if self.V[i] is not None:
                self.blo[i], self.bhi[i] = self.V[i].min(0), self.V[i].max(0)
        # stacked vertices (fringe tests, disjointness)
        self.fv_len = np.array([0 if self.V[i] is None else len(self.V[i]) for i in range(M)])
        self.fv_off = np.r_[0, np.cumsum(self.fv_len)]
        self.fv = np.vstack([self.V[i] for i in range(M) if self.V[i] is not None] or [np.zeros((0, p))])
        self.disjoint = False
        if not self.continuous and self._disjoint():
            # not flagged continuous, but no two regions overlap: a region containing a cell leaves
            # no other candidate there (as in a continuous partition)
            self.continuous = self.disjoint = True
        # facet pool: canonical planes of every row (unit normal, first non-zero coefficient positive),
        # numbered in order of first appearance
        n_rows = [len(h) for h in self.hn]
        Ha = np.vstack(self.Hn) if sum(n_rows) else np.zeros((0, p))
        ha = np.concatenate(self.hn) if sum(n_rows) else np.zeros(0)
        nrm = np.sqrt(np.sum(Ha * Ha, axis=1))
        Ca, cb = Ha / nrm[:, None], ha / nrm
        first = np.argmax(np.abs(Ca) > 1e-14, axis=1)
        sgn = np.where(Ca[np.arange(len(Ca)), first] < 0, -1, 1)
        Ca, cb = Ca * sgn[:, None], cb * sgn
        key = np.round(np.c_[Ca, cb / scale] / 1e-10).astype(np.int64)
        if len(key):
            _u, first_row, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
            inv = inv.reshape(-1)
            rank = np.empty(len(first_row), np.int64)
            rank[np.argsort(first_row, kind="stable")] = np.arange(len(first_row))
            rid = rank[inv]
            keep = np.sort(first_row)
            self.A, self.b = Ca[keep], cb[keep]
        else:
            rid = np.zeros(0, np.int64)
            self.A, self.b = np.zeros((0, p)), np.zeros(0)
        offs = np.r_[0, np.cumsum(n_rows)]
        rid_l, sgn_l = rid.tolist(), sgn.tolist()
        self.row_plane = [list(zip(rid_l[offs[i]:offs[i + 1]], sgn_l[offs[i]:offs[i + 1]])) for i in range(M)]
        nz = np.abs(self.A) > 1e-15 * np.abs(self.A).max(1, keepdims=True)
        self.A_cost = self._plane_cost(nz.sum(1))
        self.row_key = [rid[offs[i]:offs[i + 1]] for i in range(M)]
        self.facets = [np.unique(k) for k in self.row_key]
        # every region's rows stacked (raw and unit), for vectorized tests over candidate lists
        self.n_rows = np.array([len(h) for h in self.h])
        self.roff = np.r_[0, np.cumsum(self.n_rows)]
        self.H_all = np.vstack(self.H) if self.roff[-1] else np.zeros((0, p))
        self.h_all = np.concatenate(self.h) if self.roff[-1] else np.zeros(0)
        self.Hn_all = np.vstack(self.Hn) if self.roff[-1] else np.zeros((0, p))
        self.hn_all = np.concatenate(self.hn) if self.roff[-1] else np.zeros(0)
        # fringe tests, vectorized: stacked vertices (regions with vertices) and boxes (the others)
        self.pair_thick = {}
        self._samples(P)

    def _inflation(self, regions):
        """Per region, how far a vertex moves when every row is relaxed by tol (raw units): solved at each
        vertex from its active rows (least squares where more than p are active)."""
        out = np.zeros(len(regions))
        if self.tol <= 0:
            return out
        p = self.p
        for n, i in enumerate(regions):
            far = 0.0
            V, inc = self.V[i], self.inc[i]
            m = len(self.h[i])
            act = inc[:, :m] > 0
            shift = self.tol / np.linalg.norm(self.H[i], axis=1)            # per row, in unit-row terms
            simple = act.sum(1) == p
            if simple.any():
                rows = np.nonzero(act[simple])[1].reshape(-1, p)
                A = self.Hn[i][rows]                                          # (k, p, p)
                ok = np.abs(np.linalg.det(A)) > 1e-12
                if ok.any():
                    d = np.linalg.solve(A[ok], shift[rows[ok]][..., None])[..., 0]
                    far = max(far, float(np.sqrt((d * d).sum(1)).max()))
            for k in np.flatnonzero(~simple & (act.sum(1) > p)):
                r = np.flatnonzero(act[k])
                d = np.linalg.lstsq(self.Hn[i][r], shift[r], rcond=None)[0]
                far = max(far, float(np.linalg.norm(d)))
            out[n] = far
        return out

    @staticmethod
    def _plane_cost(nnz):
        """Relative cost of evaluating a plane with nnz non-zero coefficients (a dense one of 5 is 1)."""
        return 0.2 + 0.2 * (np.asarray(nnz, float) - 1)

    def _samples(self, P):
        """Sample points of the root box with the class of the law the tiebreak picks (NaN: the last class)."""
        p, M = self.p, self.M
        X = np.random.default_rng(20240607).uniform(self.lo, self.hi, size=(SAMPLES, p))
        # the tiebreak's pick, region by region over the samples in its bounding box (partition order: ties
        # go to the lower index)
        pick = np.full(SAMPLES, -1, np.int64)
        best = np.full(SAMPLES, np.inf)
        tieb = self.obj and not self.continuous
        boxes = []
        for i in range(M):
            if self.V[i] is not None:
                boxes.append((i, self.blo[i] - self.reach, self.bhi[i] + self.reach))
            elif i in self.degen_box:
                boxes.append((i, *self.degen_box[i]))
        # the samples sorted along the axis that leaves the fewest in the regions' slabs
        if boxes:
            blo = np.array([bx[1] for bx in boxes])
            bhi = np.array([bx[2] for bx in boxes])
            work = []
            for j in range(p):
                xs = np.sort(X[:, j])
                work.append(int(np.sum(np.searchsorted(xs, bhi[:, j]) - np.searchsorted(xs, blo[:, j]))))
            ax = int(np.argmin(work))
        else:
            ax = 0
        by0 = np.argsort(X[:, ax], kind="stable")
        x0 = X[by0, ax]
        for i, lo, hi in boxes:
            a, b = np.searchsorted(x0, [lo[ax], hi[ax]])
            m = by0[a:b]
            m = m[np.all((X[m] >= lo) & (X[m] <= hi), axis=1)]
            if not tieb:
                m = m[pick[m] < 0]
            if not len(m) or not len(self.h[i]):
                continue
            m = m[np.all(X[m] @ self.H[i].T - self.h[i] <= self.tol, axis=1)]
            if tieb:
                Xm = X[m]
                J = Xm @ self.alpha[i] + self.beta[i] + np.einsum("ni,ij,nj->n", Xm, self.gamma[i], Xm)
                better = J < best[m]
                m, J = m[better], J[better]
                best[m] = J
            pick[m] = i
        _u, cls = np.unique(np.where(pick >= 0, self.law[np.maximum(pick, 0)], -1), return_inverse=True)
        # class ids: laws in order, NaN (−1) is class 0 when present: put it last
        nan_present = bool(np.any(pick < 0))
        n_cls = len(_u)
        if nan_present:
            cls = np.where(cls == 0, n_cls - 1, cls - 1)
        order = np.argsort(cls, kind="stable")      # by class: a cell's samples (any subset, in order) stay grouped
        self.X = X[order]
        self.cls = cls.astype(np.int64)[order]
        self.n_cls = n_cls
        self.cls_w = np.ones(n_cls)
        self.nan_cls = n_cls - 1 if nan_present else -1
        if nan_present:
            self.cls_w[-1] = NAN_WEIGHT
        self.pt_w = self.cls_w[self.cls]
        self.W_total = float(self.pt_w.sum())

    def _disjoint(self):
        """No two regions share a ball of radius ``reach``: pairs whose bounding boxes overlap (found on a grid,
        :func:`_box_pairs`) are separated by a facet of one of them, else by an LP; False when that is too
        much work (``DISJOINT_PAIRS`` candidate pairs, ``DISJOINT_LPS`` LPs)."""
        from scipy.optimize import linprog

        p, r2 = self.p, 2.0 * self.reach
        idx = np.array([i for i in range(self.M) if self.V[i] is not None], np.int64)
        if len(idx) < 2:
            return True
        lo, hi = self.blo[idx], self.bhi[idx]
        found = _box_pairs(lo, hi, r2, DISJOINT_PAIRS)
        if found is None:
            return False
        a, b = found
        ov = np.all((np.minimum(hi[a], hi[b]) - np.maximum(lo[a], lo[b])) > r2, axis=1)
        a, b = idx[a[ov]], idx[b[ov]]
        if not len(a):
            return True
        # a facet of one separates the other's vertices (within eps_core: touching is separate)
        sep = np.zeros(len(a), bool)
        for x, y in ((a, b), (b, a)):
            o = np.argsort(x, kind="stable")
            xs, ys = x[o], y[o]
            bounds = np.r_[0, np.flatnonzero(np.diff(xs)) + 1, len(xs)]
            for s0, s1 in zip(bounds[:-1], bounds[1:]):
                i = int(xs[s0])
                part = ys[s0:s1]
                todo = ~sep[o[s0:s1]]
                if not todo.any():
                    continue
                part = part[todo]
                Hx, hx = self._rows_for_vertices(i)
                lens = self.fv_len[part]
                rows, offs = self._ranges(self.fv_off[part], lens)
                S = self.fv[rows] @ Hx.T - hx
                smin = np.minimum.reduceat(S, offs, axis=0)
                hit = np.any(smin >= -self.eps_core, axis=1)
                sep[o[s0:s1][todo]] |= hit
        rest = np.flatnonzero(~sep)
        if len(rest) > DISJOINT_LPS:
            return False
        for k in rest:
            i, j = int(a[k]), int(b[k])
            Hi, hi_ = self._rows_for_vertices(i)
            Hj, hj = self._rows_for_vertices(j)
            G, g = np.vstack([Hi, Hj]), np.r_[hi_, hj]
            res = linprog(np.r_[np.zeros(p), -1.0], A_ub=np.c_[G, np.ones(len(g))], b_ub=g,
                          bounds=[(None, None)] * p + [(0, self.scale)], method="highs")
            if res.status == 0 and res.x[-1] > self.reach:
                return False
        return True

    def _thick(self, i, j):
        """Regions i and j share a ball of radius ``reach`` (a facet of one separates most pairs; an LP the rest)."""
        key = (min(i, j), max(i, j))
        if key in self.pair_thick:
            return self.pair_thick[key]
        from scipy.optimize import linprog

        out = True
        if self.V[i] is not None and self.V[j] is not None:
            for x, y in ((i, j), (j, i)):
                Hx, hx = self._rows_for_vertices(x)
                if np.any((self.V[y] @ Hx.T - hx).min(0) >= -self.eps_core):
                    out = False
        if out:
            p = self.p
            Hi, hi = self._rows_for_vertices(i)
            Hj, hj = self._rows_for_vertices(j)
            G, g = np.vstack([Hi, Hj]), np.r_[hi, hj]
            res = linprog(np.r_[np.zeros(p), -1.0], A_ub=np.c_[G, np.ones(len(g))], b_ub=g,
                          bounds=[(None, None)] * p + [(0, self.scale)], method="highs")
            out = bool(res.status == 0 and res.x[-1] > self.reach)   # numerical slivers (radius ~ tol) do not count
        self.pair_thick[key] = out
        return out

    def _rows_for_vertices(self, i):
        if not self.unbounded[i]:
            return self.Hn[i], self.hn[i]
        p = self.p
        return (np.vstack([self.Hn[i].reshape(-1, p), np.eye(p), -np.eye(p)]),
                np.r_[self.hn[i], self.hi, -self.lo])

    def _grown_box(self, i, point):
        """A box around the lower-dimensional (or thin) region i: the vertices of the region grown by ``reach``,
        else LPs (None: empty)."""
        from scipy.spatial import HalfspaceIntersection

        Hn, hn = self.Hn[i], self.hn[i]
        if point is not None and np.all(np.isfinite(point)) and np.max(Hn @ point - hn) <= self.tol:
            try:
                V = np.asarray(HalfspaceIntersection(np.c_[Hn, -(hn + self.reach)], point).intersections, float)
                if len(V) > self.p and np.all(np.isfinite(V)) and np.ptp(V, 0).max() < 1e3 * self.scale:
                    return V.min(0), V.max(0)
            except Exception:
                pass
        return self._lp_box(i)

    def _lp_box(self, i):
        from scipy.optimize import linprog

        p = self.p
        lo, hi = np.empty(p), np.empty(p)
        for j in range(p):
            e = np.zeros(p)
            e[j] = 1.0
            r1 = linprog(e, A_ub=self.Hn[i], b_ub=self.hn[i], bounds=[(None, None)] * p, method="highs")
            r2 = linprog(-e, A_ub=self.Hn[i], b_ub=self.hn[i], bounds=[(None, None)] * p, method="highs")
            if r1.status == 2 or r2.status == 2:
                return None             # empty
            if r1.status != 0 or r2.status != 0:
                raise TreeUnavailable(f"region {i} is unbounded")
            lo[j], hi[j] = r1.fun, -r2.fun
        return lo, hi

    # ------------------------------------------------------------- helpers
    @staticmethod
    def _ranges(starts, lens):
        """Concatenated aranges [starts[k], starts[k] + lens[k]) and the offset of each in the result."""
        lens = np.asarray(lens, np.int64)
        offs = np.r_[0, np.cumsum(lens)[:-1]] if len(lens) else np.zeros(0, np.int64)
        idx = np.arange(int(lens.sum()), dtype=np.int64) + np.repeat(np.asarray(starts, np.int64) - offs, lens)
        return idx, offs

    def _rows_max(self, pts, cands, raw=True, lowest=False):
        """Per candidate and row of it, max (``lowest``: min) over ``pts`` of (row value − bound):
        (values, offsets, lens)."""
        cands = np.asarray(cands, np.int64)
        lens = self.n_rows[cands]
        idx, offs = self._ranges(self.roff[cands], lens)
        if not len(idx):
            return np.zeros(0), offs, lens
        if raw:
            S = _mm(pts, self.H_all[idx].T) - self.h_all[idx]
        else:
            S = _mm(pts, self.Hn_all[idx].T) - self.hn_all[idx]
        return (S.min(0) if lowest else S.max(0)), offs, lens

    def _cut(self, V, inc, s):
        """:func:`_clip2` counted against the work budget."""
        self.clips += 1
        return _clip2(V, inc, s, self.eps_v, self.p)

    def _check_work(self):
        if self.clips > self.max_clips:
            raise TreeUnavailable(f"the tree needs more than {self.max_clips} vertex clips (the work budget)")

    def _cost_at(self, V, idx):
        """Costs (n_v, len(idx)) of regions idx at points V."""
        lin = V @ self.alpha[idx].T + self.beta[idx]
        quad = np.einsum("vi,kij,vj->vk", V, self.gamma[idx], V)
        return lin + quad

    def _covers(self, cellV, cands):
        """Boolean per candidate: the cell lies in the region (within ``cover``)."""
        v, offs, lens = self._rows_max(cellV, cands)
        out = np.ones(len(cands), bool)
        has = lens > 0
        if has.any():
            out[has] = np.maximum.reduceat(v, offs[has]) <= self.cover
        return out

    def _dominate(self, cands, cellV):
        """Candidates that can still win in the cell (partition order kept) and the covering flags."""
        if not cands:
            return cands, np.zeros(0, bool)
        cov = self._covers(cellV, cands)
        if not cov.any():
            return cands, cov
        if self.continuous or not self.obj:
            first = int(np.flatnonzero(cov)[0])
            if self.continuous:
                for j in cands:
                    if j != cands[first] and self._thick(cands[first], j):
                        raise _Overlapping
                return [cands[first]], np.ones(1, bool)
            return cands[:first + 1], cov[:first + 1]
        # obj on an overlapping partition: i covering drops j whose cost is higher on the whole cell
        idx = np.array(cands)
        J = self._cost_at(cellV, idx)                              # (n_v, n)
        alive = np.ones(len(cands), bool)
        ej = 1e-12 * (1.0 + np.abs(J).max())
        for a in np.flatnonzero(cov):
            if not alive[a]:
                continue
            same = np.all(self.gamma[idx] == self.gamma[idx[a]], axis=(1, 2))
            D = (J - J[:, [a]]).min(axis=0)                        # min over the cell of J_j − J_a (affine if same γ)
            drop = same & ((D > ej) | ((D >= -ej) & (np.arange(len(cands)) > a)))
            drop[a] = False
            alive &= ~drop
        keep = np.flatnonzero(alive)
        return [cands[j] for j in keep], cov[keep]

    def _residuals(self, cands, cellV):
        """Per candidate, its rows not implied by the cell."""
        v, offs, lens = self._rows_max(cellV, cands)
        out = []
        for o, n in zip(offs.tolist(), lens.tolist()):
            out.append(tuple(np.flatnonzero(v[o:o + n] > self.cover).tolist()))
        return out

    def _stack(self, core, clipped):
        Vall = np.vstack([clipped[i][0] for i in core])
        offs = np.cumsum([0] + [len(clipped[i][0]) for i in core])[:-1]
        return Vall, offs

    # --------------------------------------------------------------- build
    def build(self):
        p = self.p
        if self.trivial is not None:
            self.planes, self.nodes, self.leaves, self.depth = [], [], [Leaf("vec")], 0
            return Tree(planes=[], nodes=[], leaves=self.leaves, root=-1, lo=np.full(p, -np.inf),
                        hi=np.full(p, np.inf), reach=0.0, outside_nan=False,
                        stats={"nodes": 0, "leaves": 1, "depth": 0, "laws": int(len(np.unique(self.law))),
                               "planes": 0, "build_s": time.perf_counter() - self.t0, "degenerate": 0,
                               "trivial": self.trivial})
        # root cell: the box, vertices = corners
        corners = np.array(np.meshgrid(*[[self.lo[j], self.hi[j]] for j in range(p)], indexing="ij")).reshape(p, -1).T
        cinc = np.zeros((len(corners), 2 * p), np.float32)
        for j in range(p):
            cinc[:, 2 * j] = corners[:, j] == self.lo[j]
            cinc[:, 2 * j + 1] = corners[:, j] == self.hi[j]
        core = [i for i in range(self.M) if not self.degenerate[i]]
        clipped = {i: (self.V[i], self.inc[i]) for i in core}
        fringe = [i for i in range(self.M) if self.degenerate[i] and i in self.degen_box]
        pts = np.arange(SAMPLES)
        self.sole = self._sole()
        while True:
            self.planes, self.nodes, self.leaves = [], [], []
            self.cell_planes = []
            self.cell_nodes = []
            self.near_cache = [{}]
            self.depth = 0
            self.proofs = [0, 0]
            try:
                self.root = self._grow(core, clipped, fringe, (corners, cinc), pts, 0)
                break
            except _Overlapping:
                self.continuous = False     # the flag claims a partition; the regions overlap: treat as such
        return Tree(planes=self.planes, nodes=self.nodes, leaves=self.leaves, root=self.root, lo=self.lo,
                    hi=self.hi, reach=self.reach, tol=self.tol, outside_nan=not bool(self.unbounded.any()),
                    outer_lo=self.outer_lo, outer_hi=self.outer_hi, law_rep=self._law_rep(),
                    continuous=self.continuous, row_order=self._row_order(), sole=self.sole,
                    stats={"nodes": len(self.nodes), "leaves": len(self.leaves), "depth": self.depth,
                           "laws": int(len(np.unique(self.law))), "planes": len(self.planes),
                           "build_s": time.perf_counter() - self.t0, "clips": self.clips,
                           "degenerate": int(self.degenerate.sum()), "disjoint": self.disjoint,
                           "lists": sum(lf.kind == "list" for lf in self.leaves), "covered": self.proofs[0],
                           "unproven": self.proofs[1]})

    def _grow(self, core, clipped, fringe, cell, pts, depth, path=frozenset(), guard=None):
        self._check_work()
        self.depth = max(self.depth, depth)
        cellV = cell[0]
        before = core
        core, cov = self._dominate(core, cellV)
        if self.continuous and len(core) < len(before):
            # the thin regions a covering one displaced may still contain θ within tol near the cell's boundary
            kept = set(core)
            fringe = sorted(set(fringe) | {i for i in before if i not in kept})
        if not core:
            return self._leaf(Leaf("vec", fallback=self._fallback((), fringe)) if fringe else Leaf("nan"))
        laws = {int(self.law[i]) for i in core}
        rare = not len(pts)        # no sampled point: a small cell, kept small in the tree
        limit = depth >= MAX_DEPTH or len(self.nodes) >= self.max_nodes
        leaf = None
        if len(laws) == 1:
            if cov.any():
                self.proofs[0] += 1
                a = core[int(np.flatnonzero(cov)[0])]
                return self._leaf(Leaf("law", region=a, covered=True, fallback=self._fallback(core, fringe),
                                       rivals=self._rivals(core, fringe, cellV, pts, cover=a)))
            order = self._by_size(core, clipped)          # largest pieces first
            P = None
            if guard is not None:
                outer, P = guard                          # a part of a covered cell: covered by its candidates
            else:
                outer = self._law_cover(core, clipped, cell, pts, path, order, prove=not rare or len(core) == 1)
            if outer is not None:
                if self.M <= LARGE:
                    outer, P = self._essential(outer, cell, P)   # else all: a guard of implied rows too
                if outer and not limit and self.M <= LARGE:
                    found = self._guard_split(core, clipped, cell, pts, outer, P)
                    if found is not None:
                        a, b, smin, smax, parts = found
                        return self._node(core, clipped, fringe, cell, pts, depth, a, b, smin, smax, path,
                                          guard=[(outer, parts[0]), (outer, parts[1])])
                self.proofs[0] += 1
                gplanes = tuple(self._emit(a, b) for _k, a, b in outer)
                return self._leaf(Leaf("law", region=order[0], checks=("cands", tuple((i, ()) for i in order)),
                                       covered=True, guard=gplanes, fallback=self._fallback(order, fringe),
                                       rivals=self._rivals(order, fringe, cellV, pts, guard=gplanes)))
            leaf = Leaf("law", region=order[0], checks=("cands", tuple(zip(order, self._residuals(order, cellV)))),
                        fallback=self._fallback(order, fringe), rivals=self._rivals(order, fringe, cellV, pts))
            if rare:
                self.proofs[1] += 1
                return self._leaf(leaf)
        elif rare and len(core) <= LIST_SMALL:
            return self._list_leaf(core, clipped, fringe, cellV)
        found = None
        if not limit and (len(core) >= AXIS_MIN or (self.M > LARGE and len(core) >= 2)):
            found = self._axis_split(core, clipped, cellV, exact=len(core) < AXIS_MIN)
        if found is None and not limit:
            found = self._split(core, clipped, cell, pts, len(laws))
        if found is None:
            if leaf is not None:
                self.proofs[1] += 1
                return self._leaf(leaf)
            if len(self.nodes) >= self.max_nodes:
                raise TreeUnavailable(f"the tree exceeds {self.max_nodes} nodes")
            if len(core) > LIST_LEAF_MAX:
                return self._leaf(Leaf("vec"))
            return self._list_leaf(core, clipped, fringe, cellV)
        a, b, smin, smax, key = found
        return self._node(core, clipped, fringe, cell, pts, depth, a, b, smin, smax,
                          path if key < 0 else path | {key})

    def _law_rep(self):
        """Per region, the first region with its law (the builder's classes: :func:`law_representatives`)."""
        first = {}
        return np.array([first.setdefault(int(c), i) for i, c in enumerate(self.law)], np.int64)

    def _row_order(self):
        out = []
        for i in range(self.M):
            m = len(self.h[i])
            if self.inc[i] is None or not m:
                out.append(tuple(range(m)))
            else:
                size = self.inc[i][:, :m].sum(0)
                out.append(tuple(int(r) for r in np.lexsort((np.arange(m), -size))))
        return out

    def _sole(self):
        """Per region i, None or its *sole certificate* ``(bounds, others)``, tests that θ lies in i as the
        sequential search decides it and in no region of another law - so every search returns i's law class
        there, whatever the tiebreak. With ρ the bound of :func:`rounding_bound` and values computed in floats:

        * every row of i is at most tol − ρ;
        * ``bounds``: ``((k, c, ((j, c_j), ...)), ...)`` - where row k of i is not below c (the lowest c_j), each
          rival j listed with c_j at most that value must fail its own test (a row beyond tol + ρ);
        * ``others``: ``((j, r), ...)`` - row r of the lower-dimensional or unbounded rival j exceeds tol + ρ,
          or j fails its own test.

        A rival j is a region of another law whose part grown by tol + ρ and a margin σ meets i grown by tol + σ
        (``Q``). For a rival with vertices, ``c_j = min_Q (H_ik θ − h_ik) − ρ`` on the row k of i along which ``Q``
        leaves the largest share of i (taken over j's grown vertices, clipped to i's grown rows when that leaves
        less than ``SOLE_CLIP``, the rows it crosses furthest first). A lower-dimensional or unbounded rival gets
        the one of its own rows that i's grown vertices violate most. A region gets no certificate when it has no
        vertices, when a rival leaves less than ``SOLE_MIN`` of it, or when ``SOLE_CLIPS`` clips per region are
        spent (a count: the same on every machine)."""
        M, p = self.M, self.p
        out = [None] * M
        if self.trivial is not None or self.tol <= 0 or M > LARGE:
            return out
        rho = rounding_bound(self.H, self.h, self.lo, self.hi)
        sig = 1e-10 * self.scale
        tol = self.tol
        norms = [np.linalg.norm(H, axis=1) for H in self.H]
        grown = [None] * M
        glo, ghi = np.full((M, p), -np.inf), np.full((M, p), np.inf)
        for j in range(M):
            res = self._relaxed_vertices(j, self.hn[j] + (tol + rho) / norms[j] + sig)
            if res:
                grown[j] = res
                glo[j], ghi[j] = res[0].min(0), res[0].max(0)
        has_v = np.array([g is not None for g in grown], bool)
        gv_len = np.array([0 if g is None else len(g[0]) for g in grown], np.int64)
        gv_off = np.r_[0, np.cumsum(gv_len)[:-1]]
        gv = np.vstack([g[0] for g in grown if g is not None] or [np.zeros((0, p))])
        clips = 0
        for i in range(M):
            if grown[i] is None:
                continue
            if clips > SOLE_CLIPS * M:
                break                                    # work budget spent: no certificate for the rest
            H, h, n = self.H[i], self.h[i], norms[i]
            m = len(h)
            bound = tol + sig * n                        # i grown by tol + σ, raw units per row
            depth = np.maximum(-(self.V[i] @ H.T - h).min(0), 1e-300)    # how far each row reaches into i
            Vg = grown[i][0]
            near = np.all(glo <= ghi[i], axis=1) & np.all(ghi >= glo[i], axis=1)
            near &= self.law != self.law[i]
            groups = {}
            others = []
            ok = True
            cand = np.flatnonzero(near)
            for j in cand[~has_v[cand]].tolist():          # lower-dimensional or unbounded: by one of j's rows
                if self.V[j] is None and j not in self.degen_box and not self.unbounded[j]:
                    continue                             # empty
                if not len(self.h[j]):
                    ok = False                           # a region without rows contains every θ
                    break
                W = Vg @ self.H[j].T - self.h[j]          # i's grown vertices against j's rows
                lo_w, hi_w = W.min(0), W.max(0)
                if np.any(lo_w > tol + rho + sig * norms[j]):
                    continue                             # one row of j fails on all of i grown
                share = (hi_w - (tol + rho + sig * norms[j])) / np.maximum(hi_w - lo_w, 1e-300)
                r = int(np.argmax(share))
                if share[r] < SOLE_MIN:
                    ok = False
                    break
                others.append((j, r))
            cand = cand[has_v[cand]]
            if ok and len(cand):
                idx, offs = self._ranges(gv_off[cand], gv_len[cand])
                S = _mm(gv[idx], H.T) - h
                mks = np.minimum.reduceat(S, offs, axis=0)
                tops = np.maximum.reduceat(S, offs, axis=0)
                live = ~np.any(mks > bound, axis=1)      # else j grown lies beyond a row of i grown
                for n_j in np.flatnonzero(live).tolist():
                    j = int(cand[n_j])
                    mk = mks[n_j]
                    share = (mk + depth) / depth
                    if share.max() < SOLE_CLIP:
                        # clip j grown by i's grown rows, the one it crosses furthest first, until the bound
                        # leaves enough of i (a superset of the sliver: its bound holds all along)
                        V, inc = grown[j]
                        cut = tops[n_j] - bound
                        done = np.zeros(m, bool)          # each row clips once
                        while True:
                            k = int(np.argmax(np.where(done, -np.inf, cut / n)))
                            if done[k] or cut[k] <= self.eps_v * n[k]:
                                break
                            done[k] = True
                            clips += 1
                            left, _right = _clip2(V, inc, V @ H[k] - h[k] - bound[k], 0.0, p)
                            if left is None:
                                V = None
                                break
                            V, inc = left
                            Sv = V @ H.T - h
                            mk, cut = Sv.min(0), Sv.max(0) - bound
                            share = (mk + depth) / depth
                            if share.max() >= SOLE_CLIP:
                                break
                        if V is None:
                            continue                     # j grown misses i grown
                    if np.any(mk > tol + 0.1 * sig * n):
                        continue                         # no θ within tol of i lies there
                    k = int(np.argmax(share))
                    if share[k] < SOLE_MIN:
                        ok = False
                        break
                    groups.setdefault(k, []).append((float(mk[k] - rho - 0.1 * sig * n[k]), j))
            if ok:
                bounds = []
                for k in sorted(groups):
                    g = sorted(groups[k])
                    bounds.append((k, g[0][0], tuple((j, c) for c, j in g)))
                out[i] = (tuple(bounds), tuple(others))
        return out

    def _rivals(self, lcands, fringe, cellV, pts, cover=None, guard=()):
        """The law leaf's rivals: regions of the fringe with another law than its candidates ``lcands`` that may
        contain θ of the cell within tol and may win the tiebreak there (``first-region``: a lower index than
        some candidate; ``obj``: not costlier on the whole cell than the covering candidate ``cover``).

        ((j, tests), ...): necessary conditions for θ of the cell to lie in j grown by tol, cheapest and most
        selective first (sampled in the cell and around j's part of it), each ("t", axis, lo, hi)
        (lo ≤ θ_axis ≤ hi, None: no bound), ("g", k, c) (the value of guard plane k ≥ c), ("s", node, sign, c)
        (the value of a node plane of the path ≥ c for sign +1, ≤ c for −1) or ("r", row) (j's row within
        tol); the exact containment test of j follows them."""
        law = int(self.law[lcands[0]])
        ext = np.array(sorted(set(int(i) for i in fringe) - set(int(i) for i in lcands)), np.int64)
        if len(ext):
            ext = ext[self.law[ext] != law]
        if len(ext) and not self.obj:
            ext = ext[ext < max(lcands)]
        if not len(ext):
            return ()
        if self.obj and cover is not None:
            J = self._cost_at(cellV, np.r_[cover, ext])
            ej = 1e-12 * (1.0 + np.abs(J).max())
            same = np.all(self.gamma[ext] == self.gamma[cover], axis=(1, 2))
            ext = ext[~(same & ((J[:, 1:] - J[:, [0]]).min(0) > ej))]
            if not len(ext):
                return ()
        raw, offs, lens = self._rows_max(cellV, ext, raw=True, lowest=True)
        unit, _o, _l = self._rows_max(cellV, ext, raw=False, lowest=True)
        margin = 1e-6 * self.tol + 1e-12 * self.scale
        pad = 1e-9 * self.scale
        clo, chi = cellV.min(0), cellV.max(0)
        if self.M > LARGE:
            return self._rivals_large(ext, raw, unit, offs, lens, clo, chi, margin, pad)
        Xc = self._cell_points(cellV, pts)
        rng = np.random.default_rng(len(self.leaves) + 7919)        # seeded by the leaf: deterministic
        # the planes whose values the code has at hand: the guard's
        planes = [("g", k, 1, np.asarray(ga, float)) for k, (ga, _gb) in enumerate(guard)]
        # and the nearest few node planes of the path (θ that passes them mostly reaches this leaf)
        for node, sign in self.cell_nodes[-PATH_VALUES:]:
            planes.append(("s", node, sign, np.asarray(self.planes[self.nodes[node][0]][0], float)))
        PV = np.array([pl[3] for pl in planes]).reshape(-1, self.p)
        out = []
        for n, j in enumerate(ext.tolist()):
            o, m = int(offs[n]), int(lens[n])
            if m and raw[o:o + m].max() > self.tol + margin:
                continue                         # a row of j is violated beyond tol on the whole cell
            near = self._near_part(j)
            if near is False:
                continue                         # j grown by tol misses the cell
            cands = []                           # (cost, pass mask over X, test)
            X = Xc
            VN = None
            if near is not None:
                VN, lo, hi = near
                lo, hi = np.maximum(lo - pad, clo), np.minimum(hi + pad, chi)
                if np.any(lo > hi):
                    continue                     # ... or the cell's bounding box
                X = np.vstack([Xc, self._in_cell(self._near_points(VN, rng), clo, chi)])  # and around j's part
                for ax in range(self.p):
                    tlo = float(lo[ax]) if lo[ax] > clo[ax] else None
                    thi = float(hi[ax]) if hi[ax] < chi[ax] else None
                    if tlo is None and thi is None:
                        continue
                    ok = np.ones(len(X), bool)
                    if tlo is not None:
                        ok &= X[:, ax] >= tlo
                    if thi is not None:
                        ok &= X[:, ax] <= thi
                    cands.append((1.5 if tlo is not None and thi is not None else 1.0, ok, ("t", ax, tlo, thi)))
                if planes:
                    vals = VN @ PV.T
                    Xp = X @ PV.T
                    for k, pl in enumerate(planes):
                        if pl[2] > 0:
                            c = float(vals[:, k].min() - pad)
                            ok = Xp[:, k] >= c
                        else:
                            c = float(vals[:, k].max() + pad)
                            ok = Xp[:, k] <= c
                        cands.append((1.0, ok, ("g", pl[1], c) if pl[0] == "g" else ("s", pl[1], pl[2], c)))
            if m:
                if VN is None:
                    X = Xc
                r = int(np.argmax(unit[o:o + m]))
                H, h = self.H[j][r], self.h[j][r]
                ok = X @ H - h <= self.tol + margin
                cands.append((1.0 + np.count_nonzero(H), ok, ("r", r)))
            out.append((j, self._order_tests(cands, len(X))))
        return tuple(out)

    def _rivals_large(self, ext, raw, unit, offs, lens, clo, chi, margin, pad):
        """:meth:`_rivals` for large partitions, without clipping or sampling: each rival's box grown by its
        reach, cut by the cell's box, most selective axis first, then its row nearest to separating."""
        width = np.maximum(chi - clo, 1e-300)
        out = []
        for n, j in enumerate(ext.tolist()):
            o, m = int(offs[n]), int(lens[n])
            if m and raw[o:o + m].max() > self.tol + margin:
                continue
            if self.V[j] is not None:
                jlo, jhi = self.blo[j] - self.rreach[j] - pad, self.bhi[j] + self.rreach[j] + pad
            elif j in self.degen_box:
                jlo, jhi = self.degen_box[j][0] - self.rreach[j], self.degen_box[j][1] + self.rreach[j]
            else:
                jlo, jhi = np.full(self.p, -np.inf), np.full(self.p, np.inf)
            keep = (np.minimum(chi, jhi) - np.maximum(clo, jlo)) / width
            if np.any(keep < 0):
                continue
            tests = []
            for ax in np.argsort(keep, kind="stable")[:2].tolist():
                tlo = float(jlo[ax]) if jlo[ax] > clo[ax] else None
                thi = float(jhi[ax]) if jhi[ax] < chi[ax] else None
                if tlo is not None or thi is not None:
                    tests.append(("t", ax, tlo, thi))
            if m:
                tests.append(("r", int(np.argmax(unit[o:o + m]))))
            out.append((j, tuple(tests)))
        return tuple(out)

    @staticmethod
    def _order_tests(cands, n, most=3):
        """Greedy: up to ``most`` tests, each the cheapest per point it rejects among those still passing
        (``cands``: (cost, pass mask over n points, test)); stop when no point is left or none is rejected."""
        if not cands:
            return ()
        cost = np.array([c for c, _ok, _t in cands])
        masks = np.array([ok for _c, ok, _t in cands], np.float32)           # (k, n)
        alive = np.ones(n, np.float32)
        tests, used = [], np.zeros(len(cands), bool)
        while len(tests) < most:
            na = float(alive.sum())
            if na <= 0:
                break
            passed = masks @ alive
            score = np.where(used, np.inf, cost / (1.0 - passed / na + 1e-3))
            k = int(np.argmin(score))
            if used[k] or (tests and passed[k] >= na):
                break                           # no point rejected: not worth its cost
            tests.append(cands[k][2])
            used[k] = True
            alive *= masks[k]
        return tuple(tests)

    def _near_points(self, VN, rng, n=64):
        """Points around a polytope with vertices VN (convex combinations moved by about its size)."""
        w = rng.random((n, len(VN))) ** 3
        w /= w.sum(1, keepdims=True)
        ext = VN.max(0) - VN.min(0) + 1e-12 * self.scale
        return w @ VN + rng.normal(size=(n, self.p)) * ext

    def _in_cell(self, X, clo, chi):
        """The points of X in the cell (its path's half-spaces and its bounding box)."""
        keep = np.all((X >= clo) & (X <= chi), axis=1)
        for a, b in self.cell_planes:
            keep &= X @ a <= b
        return X[keep]

    def _cell_points(self, cellV, pts, n=64):
        """Points of the cell to rank rival tests by: its sampled points and random convex combinations of its
        vertices (seeded by the cell, so the tree is deterministic)."""
        rng = np.random.default_rng(len(self.leaves))
        w = rng.random((n, len(cellV))) ** 3
        w /= w.sum(1, keepdims=True)
        return np.vstack([self.X[pts], w @ cellV])

    def _grown_vertices(self, j):
        """Vertices and incidence of region j grown by tol ({H θ ≤ h + tol}), cached; None when they are not
        available (unbounded or lower-dimensional regions)."""
        if j in self.grown:
            return self.grown[j]
        out = None
        if self.tol > 0:
            out = self._relaxed_vertices(j, self.hn[j] + self.tol / np.linalg.norm(self.H[j], axis=1))
        self.grown[j] = out
        return out

    def _relaxed_vertices(self, j, hn):
        """Vertices and incidence of {Hn_j θ ≤ hn} (region j's unit rows with relaxed bounds hn), or None: not
        available (unbounded or lower-dimensional regions)."""
        if self.V[j] is None or self.unbounded[j]:
            return None
        pt = self.V[j].mean(0)
        res = _box_vertices(self.Hn[j], hn, pt, self.eps_v, self.scale, self.wlo, self.whi)
        if res is False:
            res = _vertices(self.Hn[j], hn, pt, self.eps_v, self.scale)
        return res if res else None

    def _near_part(self, j):
        """(V, lo, hi): vertices of region j grown by tol, cut by the path's general half-spaces (each moved out by
        a margin), and the box of its part of the cell; False when that is empty; None when the grown region's
        vertices are not available."""
        cache = self.near_cache                 # cache[d]: region -> its grown part cut by the first d planes
        # (axis-aligned planes only bound its box: cheaper than clipping, and all a box needs)
        d = len(self.cell_planes)
        while d > 0 and j not in cache[d]:
            d -= 1
        if d == 0:
            g = self._grown_vertices(j)
            if g is None:
                return None
            cache[0][j] = g
        part = cache[d][j]
        if part is not False and len(part) == 2:
            part = (part[0], part[1], np.full(self.p, -np.inf), np.full(self.p, np.inf))
        margin = 1e-9 * self.scale
        for k in range(d, len(self.cell_planes)):
            if part is not False:
                V, inc, lo, hi = part
                a, b = self.cell_planes[k]
                nz = np.flatnonzero(a)
                if len(nz) == 1:
                    ax = int(nz[0])
                    if a[ax] > 0:
                        hi = hi.copy()
                        hi[ax] = min(hi[ax], (b + margin) / a[ax])
                    else:
                        lo = lo.copy()
                        lo[ax] = max(lo[ax], (b + margin) / a[ax])
                    part = False if lo[ax] > hi[ax] else (V, inc, lo, hi)
                else:
                    s = V @ a - b - margin
                    if s.max() > 0:
                        self.clips += 1
                        left, _right = _clip2(V, inc, s, 0.0, self.p)
                        part = False if left is None else (left[0], left[1], lo, hi)
            cache[k + 1][j] = part
        if part is False:
            return False
        V, _inc, lo, hi = part
        lo, hi = np.maximum(V.min(0), lo), np.minimum(V.max(0), hi)
        return False if np.any(lo > hi) else (V, lo, hi)

    def _list_leaf(self, core, clipped, fringe, cellV):
        fb = self._fallback(self._by_size(core, clipped), fringe)
        return self._leaf(Leaf("list", cands=tuple(zip(core, self._residuals(core, cellV))), fallback=fb,
                               sole=self._sole_in_cell(fb[0], cellV)))

    def _sole_in_cell(self, cands, cellV):
        """The candidates' sole certificates cut to the cell (:attr:`Leaf.sole`): a row whose value stays within
        ``cover`` on the cell needs no containment test, and one that stays below its rivals' bound less
        ``cover`` none of theirs; a rival whose bound the row's value never reaches there is not tested."""
        out = []
        for i in cands:
            cert = self.sole[i] if self.sole else None
            if cert is None:
                continue
            bounds, others = cert
            top = (cellV @ self.H[i].T - self.h[i]).max(0)
            group = {k: (c, rivals) for k, c, rivals in bounds}
            tests = []
            for k in range(len(self.h[i])):
                c, rivals = group.get(k, (None, ()))
                rivals = tuple((j, cj) for j, cj in rivals if top[k] >= cj - self.cover)
                if rivals:
                    tests.append((k, rivals[0][1], rivals))
                elif top[k] > self.cover:
                    tests.append((k, None, ()))
            keep = tuple(n for n, (j, r) in enumerate(others)
                         if (cellV @ self.H[j][r] - self.h[j][r]).min() <= self.tol + 2.0 * self.cover)
            out.append((int(i), tuple(tests), keep))
        return tuple(out)

    def _fallback(self, core, fringe):
        """(candidates, fringe) as tuples: the regions that may contain θ in the cell; the candidates in the order
        given (largest first) when regions do not overlap, else both in partition order; fringe None when longer
        than FALLBACK_MAX."""
        core = [int(i) for i in core] if self.continuous else sorted(int(i) for i in core)
        rest = sorted(int(i) for i in set(fringe) - set(core))
        return tuple(core), (tuple(rest) if len(rest) <= FALLBACK_MAX else None)

    def _by_size(self, core, clipped):
        """The candidates, largest piece first (by the product of the principal extents of its vertices;
        of its bounding box's for large partitions)."""
        if len(core) < 2:
            return list(core)
        vol = {}
        for i in core:
            V = clipped[i][0]
            if len(V) < 2:
                vol[i] = 0.0
            elif self.M > LARGE:
                vol[i] = float(np.prod(V.max(0) - V.min(0) + 1e-300))
            else:
                vol[i] = float(np.prod(np.linalg.svd(V - V.mean(0), compute_uv=False) + 1e-300))
        return sorted(core, key=lambda i: (-vol[i], i))

    def _node(self, core, clipped, fringe, cell, pts, depth, a, b, smin, smax, path, guard=None):
        """Split the cell by a'θ ≤ b (a unit normal) and grow both children."""
        node = len(self.nodes)
        self.nodes.append([self._plane(a, b), None, None])
        kids = {1: ([], {}, []), 2: ([], {}, [])}
        for n, i in enumerate(core):
            lo_s, hi_s = smin[n], smax[n]
            V, inc = clipped[i]
            if lo_s < -self.eps_v and hi_s > self.eps_v:
                # the parts of a covered cell need only know which candidates may meet them: no clip
                left, right = ((V, inc), (V, inc)) if guard is not None else self._cut(V, inc, V @ a - b)
            else:
                left, right = ((V, inc), None) if hi_s <= self.eps_v else (None, (V, inc))
            rr = self.rreach[i]
            for side, part, inside, near in ((1, left, lo_s < -self.eps_core, lo_s <= rr),
                                             (2, right, hi_s > self.eps_core, -hi_s <= rr)):
                if inside and part is not None:
                    kids[side][0].append(i)
                    kids[side][1][i] = part
                elif near:
                    kids[side][2].append(i)
        if fringe:
            fl, fr = self._fringe_split(fringe, a, b)
            kids[1][2].extend(fl)
            kids[2][2].extend(fr)
        cl, cr = self._cut(cell[0], cell[1], cell[0] @ a - b)
        x = _mm(self.X[pts], a) - b if len(pts) else np.zeros(0)
        for side, ccell, sel in ((1, cl, x <= 0), (2, cr, x > 0)):
            new_core, new_clip, new_fringe = kids[side]
            new_fringe = sorted(set(new_fringe))
            if ccell is None:
                child = self._leaf(Leaf("vec", fallback=self._fallback(self._by_size(new_core, new_clip), new_fringe))
                                   if (new_core or new_fringe) else Leaf("nan"))
            else:
                self.cell_planes.append((a, b) if side == 1 else (-a, -b))
                self.cell_nodes.append((node, 1 if side == 1 else -1))
                self.near_cache.append({})
                try:
                    child = self._grow(new_core, new_clip, new_fringe, ccell, pts[sel], depth + 1, path,
                                       None if guard is None else guard[side - 1])
                finally:
                    self.cell_planes.pop()
                    self.cell_nodes.pop()
                    self.near_cache.pop()
            self.nodes[node][side] = child
        return node

    def _fringe_split(self, fringe, a, b):
        """Fringe regions within reach of each side of a'θ ≤ b."""
        fr = np.array(fringe)
        smin = np.full(len(fr), np.inf)
        smax = np.full(len(fr), -np.inf)
        hasv = self.fv_len[fr] > 0
        if hasv.any():
            ids = fr[hasv]
            rows, offs = self._ranges(self.fv_off[ids], self.fv_len[ids])
            S = _mm(self.fv[rows], a) - b
            smin[hasv] = np.minimum.reduceat(S, offs)
            smax[hasv] = np.maximum.reduceat(S, offs)
        for n in np.flatnonzero(~hasv):
            lo, hi = self.degen_box[int(fr[n])]
            smin[n] = np.sum(np.where(a > 0, a * lo, a * hi)) - b
            smax[n] = np.sum(np.where(a > 0, a * hi, a * lo)) - b
        rr = self.rreach[fr]
        return fr[smin <= rr].tolist(), fr[-smax <= rr].tolist()

    @staticmethod
    def _emit(a, b):
        """The plane a'θ ≤ b as emitted: scaled so that max |a_j| = 1 (that coefficient exactly ±1)."""
        j = int(np.argmax(np.abs(a)))
        ea, eb = a / abs(a[j]), b / abs(a[j])
        ea[j] = math.copysign(1.0, a[j])
        ea[np.abs(ea) < 1e-15] = 0.0
        return ea, float(eb)

    def _plane(self, a, b):
        self.planes.append(self._emit(a, b))
        return len(self.planes) - 1

    def _leaf(self, leaf):
        self.leaves.append(leaf)
        return -len(self.leaves)

    # ------------------------------------------------------- one-law cells
    def _outer(self, core, clipped, cell, pts):
        """The candidates' outer facets that cut the cell: [(key, a, b)] (unit a'θ ≤ b; most samples beyond
        first)."""
        cellV = cell[0]
        keys = sorted({ko for i in core for ko in self.row_plane[i]})
        if not keys:
            return []
        A = np.array([o * self.A[k] for k, o in keys])
        b = np.array([o * self.b[k] for k, o in keys])
        sc = cellV @ A.T - b
        cut = (sc.max(0) > self.eps_core) & (sc.min(0) < -self.eps_core)
        if not cut.any():
            return []
        Vall, _offs = self._stack(core, clipped)
        ok = cut & ((_mm(Vall, A.T) - b).max(0) <= self.eps_core)
        idx = np.flatnonzero(ok)
        if not len(idx):
            return []
        A, b = A[idx], b[idx]
        if len(pts):
            beyond = ((_mm(self.X[pts], A.T) - b) > 0).astype(float).T @ self.pt_w[pts]
        else:
            beyond = np.zeros(len(b))
        far = (cellV @ A.T - b).max(0)
        order = np.lexsort((np.arange(len(b)), -far, -beyond))
        return [(keys[idx[k]], A[k], float(b[k])) for k in order]

    def _law_cover(self, core, clipped, cell, pts, path, order, prove=True):
        """The outer facets [(key, a, b)] of a one-law cell whose candidates provably cover the rest of it,
        else None."""
        if not prove:
            return None
        outer = self._outer(core, clipped, cell, pts)
        # one candidate: the cell cut by its rows is its piece
        if len(core) == 1 or self._proved(order, clipped, {key for key, _a, _b in outer}, path, cell):
            return outer
        return None

    def _essential(self, outer, cell, P=None):
        """The outer facets that are facets of P = cell ∩ outer (the others are implied there), and P."""
        if P is None:
            P = cell
            for _k, a, b in outer:
                left, _right = self._cut(P[0], P[1], P[0] @ a - b)
                if left is None:
                    break
                P = left
        if not outer:
            return outer, P
        Ag = np.array([a for _k, a, _b in outer])
        bg = np.array([b for _k, _a, b in outer])
        active = (np.abs(P[0] @ Ag.T - bg) <= self.eps_core).sum(0) >= self.p
        return [g for g, on in zip(outer, active) if on], P

    def _guard_split(self, core, clipped, cell, pts, outer, P):
        """A plane that shortens a covered cell's guard, or None. Each part is guarded by those outer facets that
        are facets of P ∩ its side (P = cell ∩ outer facets). Candidates: the cell's coordinate mid-planes, the
        candidates' facets and the bisectors of pairs of outer facets (one of the two is implied on each side).
        With samples: the plane that lowers their cost by a share GUARD_GAIN; else, for a guard costing more
        than GUARD_LONG, the one that shortens the longer part's guard (with the plane) by GUARD_STEP."""
        cellV = cell[0]
        p = self.p
        Ag = np.array([a for _k, a, _b in outer])
        bg = np.array([b for _k, _a, b in outer])
        pg = self._plane_cost((np.abs(Ag) > 1e-15 * np.abs(Ag).max(1, keepdims=True)).sum(1))
        G = float(pg.sum())
        lo, hi = cellV.min(0), cellV.max(0)
        planes = [(np.eye(p)[j], 0.5 * (lo[j] + hi[j])) for j in range(p) if hi[j] - lo[j] > 1e3 * self.eps_core]
        pool = np.unique(np.concatenate([self.facets[i] for i in core]))
        A, b = self.A[pool], self.b[pool]
        if len(b) > POOL:
            sel = np.unique(np.linspace(0, len(b) - 1, POOL).round().astype(int))
            A, b = A[sel], b[sel]
        # bisectors of outer facets adjacent in P (sharing p - 1 vertices)
        act = (np.abs(P[0] @ Ag.T - bg) <= self.eps_core).astype(np.float32)
        shared = act.T @ act
        for x, y in zip(*np.nonzero(np.triu(shared >= p - 1, 1))):
            d = Ag[x] - Ag[y]
            n = np.linalg.norm(d)
            if n > 1e-9:
                planes.append((d / n, float(bg[x] - bg[y]) / n))
        if planes:
            A = np.vstack([A] + [e[None, :] for e, _c in planes])
            b = np.r_[b, [c for _e, c in planes]]
        sc = P[0] @ A.T - b
        keep = (sc.min(0) < -self.eps_core) & (sc.max(0) > self.eps_core)      # planes that cut P
        A, b = A[keep], b[keep]
        if not len(b):
            return None
        pc = self._plane_cost((np.abs(A) > 1e-15 * np.abs(A).max(1, keepdims=True)).sum(1))

        split = {}

        def guards(k):          # exact: each part's guard cost
            cl, cr = _clip2(P[0], P[1], P[0] @ A[k] - b[k], self.eps_v, p)
            self.clips += 1
            if cl is None or cr is None:
                return None
            split[k] = (cl, cr)
            return [float(pg[(np.abs(part[0] @ Ag.T - bg) <= self.eps_core).sum(0) >= p].sum()) for part in (cl, cr)]

        best = None
        if len(pts) >= MIN_SAMPLES:
            X = self.X[pts]
            W = float(self.pt_w[pts].sum())
            feas = (self.cls[pts] != self.nan_cls).astype(float)
            left = (_mm(X, A.T) <= b).astype(np.float32)                   # (n, K)
            fL = feas @ left
            fR = feas.sum() - fL
            leaf_cost = float(feas.sum()) * G
            # estimate: a part keeps the outer facets that some of its samples lie beyond
            beyond = (_mm(X, Ag.T) > bg).astype(np.float32)                # (n, G)
            est = W * pc + fL * (((left.T @ beyond) > 0) @ pg) + fR * ((((1 - left).T @ beyond) > 0) @ pg)
            order = np.lexsort((np.arange(len(b)), est))
            for k in order[:GUARD_TRIES]:
                g = guards(k)
                if g is None:
                    continue
                cost = W * pc[k] + fL[k] * g[0] + fR[k] * g[1]
                if cost < GUARD_GAIN * leaf_cost and (best is None or cost < best[0]):
                    best = (cost, k)
        if best is None and G > GUARD_LONG and len(pts):
            # worst case first: the bisectors (last), then the rest
            for k in list(range(len(b) - 1, -1, -1))[:GUARD_TRIES]:
                g = guards(k)
                if g is None:
                    continue
                worst = pc[k] + max(g)
                if worst <= G - GUARD_STEP and (best is None or (worst, sum(g)) < best[0]):
                    best = ((worst, sum(g)), k)
        if best is None:
            return None
        k = best[1]
        Vall, offs = self._stack(core, clipped)
        S = Vall @ A[k] - b[k]
        return A[k], float(b[k]), np.minimum.reduceat(S, offs), np.maximum.reduceat(S, offs), split[k]

    def _proved(self, order, clipped, outer, path, cell):
        """The pieces cover P = cell ∩ outer facets: every facet of a piece inside P is covered from beyond.

        Walking from inside a piece to a point of P outside every piece, one leaves the last
        piece through a facet inside P; when every such facet (a region row, not an outer facet
        nor a plane of the cell, active at ≥ p of the piece's vertices) lies, within cover, in
        the candidates beyond it (those with the same plane, the other way round) — one
        containing it, or their union by a region difference in the facet — there is no such
        point. Candidates overlapping each other are fine; fringe regions do not count.
        """
        p = self.p
        by_plane = {}
        for i in order:
            for ko in self.row_plane[i]:
                by_plane.setdefault(ko, []).append(i)
        used = [0]
        cellV = cell[0]
        for i in order:
            V, inc = clipped[i]
            m = len(self.h[i])
            cols = inc[:, m:]
            for r, (k, o) in enumerate(self.row_plane[i]):
                if (k, o) in outer or k in path:
                    continue                          # on the boundary of P
                on = inc[:, r] > 0
                if on.sum() < p:
                    continue                          # not a facet of the piece
                if cols.shape[1] and np.any(cols[on].min(0) > 0):
                    continue                          # on a plane of the cell
                if (o * (cellV @ self.A[k] - self.b[k])).max() <= self.eps_core:
                    continue                          # the cell lies on the piece's side: on its boundary
                common = inc[on].min(0) > 0
                common[r] = False
                common[:m][self.row_key[i] == k] = False      # rows of i on the same plane
                if common.any():
                    continue                          # in two facets: a lower-dimensional face
                FV = V[on]
                beyond = [j for j in by_plane.get((k, -o), ()) if j != i]
                if not beyond:
                    return False
                if any(np.max(FV @ self.H[j].T - self.h[j]) <= self.cover for j in beyond):
                    continue
                if not self._covered_face((FV, inc[on]), beyond, k, used):
                    return False
        return True

    def _covered_face(self, face, cands, plane, used):
        """The face (vertices, incidence) minus each candidate in turn (its rows on ``plane`` skipped) leaves
        only pieces within cover of the candidate subtracted."""
        parts = [face]
        for i in cands:
            rows = [r for r, (k, _o) in enumerate(self.row_plane[i]) if k != plane]
            Hn, hn, H, h = self.Hn[i][rows], self.hn[i][rows], self.H[i], self.h[i]
            new = []
            for Q in parts:
                S = Q[0] @ Hn.T - hn
                if np.any(S.min(0) > self.eps_core):
                    new.append(Q)          # i misses Q
                    continue
                cur = Q
                for r in np.flatnonzero(S.max(0) > self.eps_v):
                    s = cur[0] @ Hn[r] - hn[r]
                    if s.max() <= self.eps_v:
                        continue
                    inside, outside = self._cut(cur[0], cur[1], s)
                    used[0] += 1
                    if outside is not None and np.max(outside[0] @ H.T - h) > self.cover:
                        new.append(outside)
                    cur = inside
                    if cur is None:
                        break
                if used[0] > PROOF_CLIPS:
                    return False
            parts = new
            if not parts:
                return True
        return False

    # ------------------------------------------------------------ splitting
    def _split(self, core, clipped, cell, pts, n_laws):
        cellV = cell[0]
        p = self.p
        pool = np.unique(np.concatenate([self.facets[i] for i in core]))
        A, b, pc = self.A[pool], self.b[pool], self.A_cost[pool]
        sc = cellV @ A.T - b
        cuts = (sc.min(0) < -self.eps_core) & (sc.max(0) > self.eps_core)
        A, b, pc, pool = A[cuts], b[cuts], pc[cuts], pool[cuts]
        if len(b) > POOL:
            sel = np.unique(np.linspace(0, len(b) - 1, POOL).round().astype(int))
            A, b, pc, pool = A[sel], b[sel], pc[sel], pool[sel]
        lo, hi = cellV.min(0), cellV.max(0)
        extra = []
        for j in range(p):
            if hi[j] - lo[j] > 1e3 * self.eps_core:
                e = np.zeros(p)
                e[j] = 1.0
                extra.append((e, 0.5 * (lo[j] + hi[j])))
        if self.obj and not self.continuous:
            extra += self._cost_planes(core, cellV)
        if extra:
            Ae = np.array([e[0] for e in extra])
            A = np.vstack([A, Ae])
            b = np.r_[b, [e[1] for e in extra]]
            pc = np.r_[pc, self._plane_cost((np.abs(Ae) > 1e-15 * np.abs(Ae).max(1, keepdims=True)).sum(1))]
        if not len(b):
            return None
        Vall, offs = self._stack(core, clipped)
        S = _mm(Vall, A.T) - b
        smin = np.minimum.reduceat(S, offs, axis=0)
        smax = np.maximum.reduceat(S, offs, axis=0)
        inL, inR = smin < -self.eps_core, smax > self.eps_core        # (n, K)
        lawv = np.array([self.law[i] for i in core])
        _u, inv = np.unique(lawv, return_inverse=True)
        onehot = np.zeros((len(core), len(_u)), np.float32)
        onehot[np.arange(len(core)), inv] = 1
        lawsL = ((inL.T.astype(np.float32) @ onehot) > 0).sum(1)
        lawsR = ((inR.T.astype(np.float32) @ onehot) > 0).sum(1)
        nL, nR = inL.sum(0), inR.sum(0)
        n = len(core)
        big_laws = np.maximum(lawsL, lawsR)
        # dominance-aware law counts for the most promising planes (overlapping partitions)
        if not self.continuous:
            order = np.lexsort((np.arange(len(b)), nL + nR, np.maximum(nL, nR), big_laws))[:SCORED]
            for k in order:
                lawsL[k] = self._laws_after(core, inL[:, k], cell, A[k], b[k], 1.0)
                lawsR[k] = self._laws_after(core, inR[:, k], cell, A[k], b[k], -1.0)
                big_laws[k] = max(lawsL[k], lawsR[k])
        ok = (big_laws < n_laws) | (np.maximum(nL, nR) < n)
        if not self.continuous and self.n_gamma == 1:
            ok |= nL + nR < 2 * n      # overlapping, affine cost differences: shrink cells until one covers
        if not self.continuous and self.n_gamma > 1:
            # overlapping regions with non-affine cost differences: a split must resolve a law,
            # or cut the candidates by a quarter
            ok &= (big_laws < n_laws) | ((np.maximum(nL, nR) <= 0.75 * n) & (n > LIST_MAX))
        if not ok.any():
            return None
        # estimated cost: the sampled θ's comparisons, plus NODE_COST per node the children will still need
        if len(pts) >= MIN_SAMPLES:
            grow = 1.0 + np.where(lawsL >= 2, nL - 1, 0) + np.where(lawsR >= 2, nR - 1, 0)
            score = np.round(self._sample_score(pts, A, b, pc, lawsL, lawsR) + NODE_COST * grow, 12)
        else:
            score = np.zeros(len(b))
        if len(pts):
            key = np.lexsort((np.arange(len(b)), nL + nR, np.maximum(nL, nR), big_laws, score))
        else:       # a cell without samples: get to list leaves in few, balanced splits
            key = np.lexsort((np.arange(len(b)), big_laws, nL + nR, np.maximum(nL, nR)))
        key = [k for k in key if ok[k]]
        k = key[0]
        return A[k], float(b[k]), smin[:, k], smax[:, k], int(pool[k]) if k < len(pool) else -1

    def _sample_score(self, pts, A, b, pc, lawsL, lawsR):
        """Estimated cost per plane: its evaluation for the cell's samples plus their remaining depth per child."""
        cls = self.cls[pts]                      # sorted: the samples are ordered by class
        starts = np.r_[0, np.flatnonzero(np.diff(cls)) + 1]
        cw = self.cls_w[cls[starts]][:, None]
        left = (_mm(self.X[pts], A.T) <= b).astype(np.float32)         # (n, K)
        cL = np.add.reduceat(left, starts, axis=0) * cw                # (classes present, K) weighted counts
        tot = np.diff(np.r_[starts, len(pts)])[:, None] * cw
        cR = tot - cL
        W = float(tot.sum())
        out = W * pc
        for c, laws in ((cL, lawsL), (cR, lawsR)):
            nW = c.sum(0)
            ent = _xlogx(nW) - _xlogx(c).sum(0)                       # nW · entropy
            out = out + ent + nW * np.log2(np.maximum(laws, 1))
        return out / self.W_total

    def _axis_split(self, core, clipped, cellV, exact=False):
        """A coordinate plane x_j = c that cuts few of many candidates and halves them, or None.

        By the pieces' bounding boxes alone (exact: from their vertices), every position at once
        (sorted bounds): the candidates left and right of x_j = c and those cut. The best plane
        minimises (cut candidates · AXIS_CUT_WEIGHT + the larger side); it is taken when it cuts at
        most AXIS_CUT of them and its larger side keeps at most AXIS_BALANCE of them.
        """
        n, p, e = len(core), self.p, self.eps_core
        lo, hi = self.blo[core], self.bhi[core]
        moved = [k for k, i in enumerate(core) if clipped[i][0] is not self.V[i]]
        if moved:
            lo, hi = lo.copy(), hi.copy()
            for k in moved:
                V = clipped[core[k]][0]
                lo[k], hi[k] = V.min(0), V.max(0)
        clo, chi = cellV.min(0) + 1e3 * e, cellV.max(0) - 1e3 * e
        slo, shi = np.sort(lo, axis=0), np.sort(hi, axis=0)
        best = None
        for j in range(p):
            cs = np.concatenate([slo[:, j], shi[:, j]])      # every bound (repeats score alike)
            cs = cs[(cs > clo[j]) & (cs < chi[j])]
            if not len(cs):
                continue
            nL = np.searchsorted(slo[:, j], cs - e, side="left")
            nR = n - np.searchsorted(shi[:, j], cs + e, side="right")
            cut = np.maximum(nL + nR - n, 0)
            score = cut * AXIS_CUT_WEIGHT + np.maximum(nL, nR)
            k = int(np.lexsort((cs, score))[0])     # the lowest c of the best score
            if best is None or score[k] < best[0]:
                best = (int(score[k]), j, float(cs[k]), int(cut[k]), int(max(nL[k], nR[k])))
        if best is None:
            return None
        _score, j, c, cut, big = best
        if cut > (0 if exact else AXIS_CUT * n) or big > AXIS_BALANCE * n:
            return None
        a = np.zeros(p)
        a[j] = 1.0
        return a, c, lo[:, j] - c, hi[:, j] - c, -1

    def _laws_after(self, core, mask, cell, a, b, sgn):
        cands = [c for c, m in zip(core, mask) if m]
        s = sgn * (cell[0] @ a - b)
        cc, _r = _clip2(cell[0], cell[1], s, self.eps_v, self.p)
        self.clips += 1
        if cc is None or not cands:
            return 0
        kept, _cov = self._dominate(cands, cc[0])
        return len({int(self.law[i]) for i in kept})

    def _cost_planes(self, core, cellV, limit=16):
        """Planes J_i = J_j (equal γ, different laws) that cut the cell, for covering pairs first."""
        idx = np.array(core)
        cov = self._covers(cellV, core)
        out = []
        order = list(np.flatnonzero(cov)) + list(np.flatnonzero(~cov))
        for x in range(len(order)):
            for y in range(x + 1, len(order)):
                i, j = idx[order[x]], idx[order[y]]
                if self.law[i] == self.law[j] or self.gid[i] != self.gid[j]:
                    continue
                a = self.alpha[i] - self.alpha[j]
                c = self.beta[j] - self.beta[i]
                n = np.linalg.norm(a)
                if n <= 1e-12 * (1 + np.abs(self.alpha[i]).max()):
                    continue
                a, c = a / n, c / n
                s = cellV @ a - c
                if s.min() < -self.eps_core and s.max() > self.eps_core:
                    out.append((a, float(c)))
                    if len(out) >= limit:
                        return out
        return out


def build(partition, tiebreak, tol, *, max_nodes=MAX_NODES, max_clips=MAX_CLIPS) -> Tree:
    """The search tree of ``partition`` for ``tiebreak`` and containment tolerance ``tol``.

    Raises :class:`TreeUnavailable` when it cannot be built within the limits.
    """
    b = _Builder(partition, tiebreak, tol, max_nodes, max_clips)
    tree = b.build()
    return tree
