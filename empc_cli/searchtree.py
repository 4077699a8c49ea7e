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

Classification is by vertices, not LPs: every region's vertices come from
``scipy.spatial.HalfspaceIntersection`` once, and a cut by a hyperplane
clips a vertex set exactly (the kept vertices plus the crossing points of
the segments whose end points share ``p − 1`` active constraints — a superset
of the edges, whose crossings all lie in the polytope). So scoring a
hyperplane is one matrix product of the stacked vertices.

Leaves name **laws**, not regions: laws ``(F_i, g_i)`` equal within
``LAW_RTOL`` (relative to the size of u over the box) are one law. A cell is
a leaf when its core candidates share one law. Candidates that cannot win in
the cell are dropped first (*dominance*): when region ``i`` contains the whole
cell, a later region (``first-region``) or one whose affine cost is higher on
the whole cell (``obj``, equal quadratic terms) never wins there; in a
continuous (non-overlapping) partition a region containing the cell leaves no
other core candidate. Cost-difference hyperplanes ``J_i = J_j`` are split
candidates of overlapping partitions, so dominance can resolve the tiebreak.

Outside the feasible set the result must be NaN exactly where the other
searches return NaN. The root check rejects θ outside the regions' bounding
box (grown by ``reach``; NaN and inf too). A leaf whose cell lies in one of
its candidates (within tol/2) needs no test. Otherwise the leaf tests its
candidates' remaining rows, largest piece first (they share one law, so any
containing one gives it), and falls back to the exact vectorized search when
none contains θ — that is where θ is outside the feasible set, or within
``reach`` of a boundary. A leaf that still has several laws (depth or size
limit, or no reducing split) evaluates its candidates like the sequential
search, with the same fallback.

Split choice: the pool is the candidates' facets (unit normals, de-duplicated,
only those cutting the cell), the coordinate mid-planes of the cell's
bounding box and, for ``obj`` on overlapping partitions, cost-difference
planes; at most ``POOL`` evenly spaced ones are scored by (the larger child's
number of laws after dominance, the larger child's number of candidates, the
sum, pool order). Everything is deterministic.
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
SCORED = 8         # planes scored with dominance per node (overlapping partitions)
MAX_DEPTH = 48
MAX_NODES = 20000
#: Work budget: vertex-set clips (each a matrix product over one region's vertices). A
#: count, not a clock, so the same partition gives the same tree (or the same refusal)
#: on any machine; the drone partition of 269 regions needs about 39,000.
MAX_CLIPS = 150_000


class TreeUnavailable(Exception):
    """The tree cannot be built within limits (the exporter falls back to vectorized search)."""


@dataclass
class Leaf:
    kind: str                 # "nan" | "vec" | "law" | "list"
    region: int = -1          # law leaf: the representative region
    checks: tuple = ()        # law leaf: ("cands", ((i, rows), ...)) or () when one region holds the cell
    cands: tuple = ()         # list leaf: ((i, rows), ...) in partition order


@dataclass
class Tree:
    planes: list              # (a, b) as emitted: a'θ ≤ b, max |a_j| = 1
    nodes: list               # [plane, left, right]; child ≥ 0 node, < 0 leaf -c-1
    leaves: list
    root: int
    lo: np.ndarray            # root check box
    hi: np.ndarray
    reach: float
    outside_nan: bool = True  # False: θ outside [lo, hi] may lie in an unbounded region (vectorized search there)
    stats: dict = field(default_factory=dict)


# --------------------------------------------------------------- polytopes
def _incidence(V, H, h, eps):
    return np.abs(V @ H.T - h) <= eps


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


def _dedupe(V, scale):
    key = np.round(V / (1e-10 * scale)).astype(np.int64)
    _u, idx = np.unique(key, axis=0, return_index=True)
    return V[np.sort(idx)]


def _clip(V, inc, s, eps, p):
    """The part {s ≤ 0} of the polytope with vertices V (incidence inc, values s of the new row).

    The new vertices are the crossings of the edges: pairs (inside, outside)
    sharing ≥ p − 1 active constraints such that no third vertex has all of
    them active (the combinatorial adjacency test, exact for degenerate
    polytopes too).
    """
    on = np.abs(s) <= eps
    inn = s < -eps
    out = s > eps
    keep = inn | on
    if not out.any():
        if not on.any():
            return V, inc      # the row is active nowhere: it cannot matter for adjacency
        return V, np.concatenate([inc, on[:, None]], axis=1)
    if not keep.any():
        return None
    ia, ob = np.flatnonzero(inn), np.flatnonzero(out)
    new_V, new_I = [V[keep]], [np.concatenate([inc[keep], on[keep, None]], axis=1)]
    if len(ia):
        inc32 = inc.astype(np.int32)
        common = inc32[ia] @ inc32[ob].T
        a, b = np.nonzero(common >= p - 1)
        if len(a):
            C = inc[ia[a]] & inc[ob[b]]
            sup = C.astype(np.int32) @ inc32.T
            full = sup == C.sum(1)[:, None]
            r = np.arange(len(a))
            full[r, ia[a]] = False
            full[r, ob[b]] = False
            edge = ~full.any(1)
            a, b, C = a[edge], b[edge], C[edge]
        if len(a):
            si, so = s[ia[a]], s[ob[b]]
            w = (si / (si - so))[:, None]
            Vi, Vo = V[ia[a]], V[ob[b]]
            new_V.append(Vi + w * (Vo - Vi))
            new_I.append(np.concatenate([C, np.ones((len(a), 1), bool)], axis=1))
    return np.vstack(new_V), np.vstack(new_I)


def _bounded(H):
    """{Hθ ≤ h} (if non-empty) is bounded: H has full column rank and Hd ≤ 0, 1'(−Hd) ≥ 1 is infeasible."""
    from scipy.optimize import linprog

    p = H.shape[1]
    if np.linalg.matrix_rank(H) < p:
        return False
    res = linprog(np.zeros(p), A_ub=np.vstack([H, H.sum(0)[None, :]]), b_ub=np.r_[np.zeros(len(H)), -1.0],
                  bounds=[(None, None)] * p, method="highs")
    return res.status == 2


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


def _canon(a, b):
    n = np.linalg.norm(a)
    a, b = a / n, b / n
    j = int(np.flatnonzero(np.abs(a) > 1e-14)[0])
    if a[j] < 0:
        a, b = -a, -b
    return a, b


# ----------------------------------------------------------------- builder
class _Builder:
    def __init__(self, partition, tiebreak, tol, max_nodes, max_clips):
        self.t0 = time.perf_counter()
        self.max_clips = max_clips
        self.clips = 0
        self.max_nodes = max_nodes
        P = partition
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
        # Unbounded (or row-less) regions are cut to a box that holds the parameter box and every bounded
        # region; outside it the function uses the vectorized search (so nothing is lost there).
        self.unbounded = np.array([len(self.h[i]) == 0 or not _bounded(self.Hn[i]) for i in range(M)])
        self.V, self.inc, self.degenerate = [], [], np.zeros(M, bool)
        pending = []
        for i, r in enumerate(R):
            if self.unbounded[i]:
                self.V.append(None)
                self.inc.append(None)
                pending.append(i)
                continue
            res = _vertices(self.Hn[i], self.hn[i], None if r.point is None else np.asarray(r.point, float),
                            self.eps_v, scale)
            if res is None:
                self.degenerate[i] = True
                self.V.append(None)
                self.inc.append(None)
            else:
                self.V.append(res[0])
                self.inc.append(res[1])
        good = [i for i in range(M) if not self.degenerate[i] and not self.unbounded[i]]
        self.degen_box = {}
        for i in np.flatnonzero(self.degenerate):
            box = self._lp_box(int(i))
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
        for i in pending:
            Hb = np.vstack([self.Hn[i].reshape(-1, p), np.eye(p), -np.eye(p)])
            hb = np.r_[self.hn[i], self.hi, -self.lo]
            res = _vertices(Hb, hb, None, self.eps_v, scale)
            if res is None:
                self.degenerate[i] = True
                self.degen_box[i] = (self.lo.copy(), self.hi.copy())   # conservative: fringe everywhere
            else:
                self.V[i], self.inc[i] = res
        if self.continuous and self._overlapping():
            self.continuous = False     # the flag claims a partition; the regions overlap: treat as such
        # facet pool: canonical planes of every row
        keys, self.A, self.b = {}, [], []
        self.row_plane = []
        for i in range(M):
            ent = []
            for a, c in zip(self.Hn[i], self.hn[i]):
                ca, cb = _canon(a, c)
                key = tuple(np.round(np.r_[ca, cb / scale] / 1e-10).astype(np.int64).tolist())
                k = keys.get(key)
                if k is None:
                    k = keys[key] = len(self.A)
                    self.A.append(ca)
                    self.b.append(cb)
                ent.append((k, 1 if np.dot(ca, a) > 0 else -1))
            self.row_plane.append(ent)
        self.A, self.b = np.array(self.A).reshape(-1, p), np.array(self.b)
        self.facets = [np.array(sorted({k for k, _o in ent}), np.int64) for ent in self.row_plane]
        self.n_lp = 0

    def _overlapping(self):
        """True when two regions share a ball of radius ``reach`` (a facet of one separates most pairs; an LP the rest)."""
        from scipy.optimize import linprog

        idx = [i for i in range(self.M) if self.V[i] is not None]
        if len(idx) < 2:
            return False
        allV = np.vstack([self.V[i] for i in idx])
        offs = np.cumsum([0] + [len(self.V[i]) for i in idx])[:-1]
        sep = np.zeros((len(idx), len(idx)), bool)
        for a, i in enumerate(idx):
            Hb, hb = self._rows_for_vertices(i)
            smin = np.minimum.reduceat(allV @ Hb.T - hb, offs, axis=0)      # (regions, rows of i)
            sep[a] = np.any(smin >= -self.eps_core, axis=1)
        sep |= sep.T
        np.fill_diagonal(sep, True)
        p = self.p
        for a, b in zip(*np.nonzero(np.triu(~sep, 1))):
            i, j = idx[a], idx[b]
            Hi, hi = self._rows_for_vertices(i)
            Hj, hj = self._rows_for_vertices(j)
            G, g = np.vstack([Hi, Hj]), np.r_[hi, hj]
            res = linprog(np.r_[np.zeros(p), -1.0], A_ub=np.c_[G, np.ones(len(g))], b_ub=g,
                          bounds=[(None, None)] * p + [(0, self.scale)], method="highs")
            if res.status == 0 and res.x[-1] > self.reach:     # numerical slivers (radius ~ tol) do not count
                return True
        return False

    def _rows_for_vertices(self, i):
        if not self.unbounded[i]:
            return self.Hn[i], self.hn[i]
        p = self.p
        return (np.vstack([self.Hn[i].reshape(-1, p), np.eye(p), -np.eye(p)]),
                np.r_[self.hn[i], self.hi, -self.lo])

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
    def _cut(self, V, inc, s):
        """:func:`_clip` counted against the work budget."""
        self.clips += 1
        return _clip(V, inc, s, self.eps_v, self.p)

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
        out = np.zeros(len(cands), bool)
        for n, i in enumerate(cands):
            out[n] = len(self.h[i]) == 0 or np.max(cellV @ self.H[i].T - self.h[i]) <= self.cover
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

    def _residual(self, i, cellV):
        """Rows of region i not implied by the cell."""
        if len(self.h[i]) == 0:
            return ()
        v = np.max(cellV @ self.H[i].T - self.h[i], axis=0)
        return tuple(int(r) for r in np.flatnonzero(v > self.cover))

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
        cinc = np.zeros((len(corners), 2 * p), bool)
        for j in range(p):
            cinc[:, 2 * j] = corners[:, j] == self.lo[j]
            cinc[:, 2 * j + 1] = corners[:, j] == self.hi[j]
        core = [i for i in range(self.M) if not self.degenerate[i]]
        clipped = {i: (self.V[i], self.inc[i]) for i in core}
        fringe = [i for i in range(self.M) if self.degenerate[i] and i in self.degen_box]
        self.planes, self.plane_key = [], {}
        self.nodes, self.leaves = [], []
        self.depth = 0
        self.root = self._grow(core, clipped, fringe, (corners, cinc), 0)
        return Tree(planes=self.planes, nodes=self.nodes, leaves=self.leaves, root=self.root, lo=self.lo,
                    hi=self.hi, reach=self.reach, outside_nan=not bool(self.unbounded.any()),
                    stats={"nodes": len(self.nodes), "leaves": len(self.leaves), "depth": self.depth,
                           "laws": int(len(np.unique(self.law))), "planes": len(self.planes),
                           "build_s": time.perf_counter() - self.t0, "clips": self.clips,
                           "degenerate": int(self.degenerate.sum())})

    def _grow(self, core, clipped, fringe, cell, depth):
        self._check_work()
        self.depth = max(self.depth, depth)
        p = self.p
        cellV = cell[0]
        core, cov = self._dominate(core, cellV)
        laws = {int(self.law[i]) for i in core}
        if not core:
            return self._leaf(Leaf("nan") if not fringe else Leaf("vec"))
        if len(laws) == 1:
            return self._leaf(self._law_leaf(core, cov, cellV, clipped))
        found = None
        if depth < MAX_DEPTH and len(self.nodes) < self.max_nodes:
            found = self._split(core, clipped, cell, len(laws))
        if found is None:
            if len(self.nodes) >= self.max_nodes:
                raise TreeUnavailable(f"the tree exceeds {self.max_nodes} nodes")
            if len(core) > LIST_LEAF_MAX:
                return self._leaf(Leaf("vec"))
            return self._leaf(Leaf("list", cands=tuple((i, self._residual(i, cellV)) for i in core)))
        a, b, sL, sR = found
        node = len(self.nodes)
        self.nodes.append([self._plane(a, b), None, None])
        for side, sgn, s_of in ((1, 1.0, sL), (2, -1.0, sR)):
            # side 1: a'θ ≤ b (s = a'θ − b ≤ 0); side 2: a'θ > b
            new_core, new_clip, new_fringe = [], {}, []
            for i in core:
                V, inc = clipped[i]
                s = sgn * (V @ a - b)
                if s.min() < -self.eps_core:
                    res = self._cut(V, inc, s)
                    if res is not None:
                        new_core.append(i)
                        new_clip[i] = res
                        continue
                if s.min() <= self.reach:
                    new_fringe.append(i)
            for i in fringe:
                if self._fringe_near(i, a, b, sgn):
                    new_fringe.append(i)
            # dropped (dominated) candidates of the parent are not needed
            s = sgn * (cellV @ a - b)
            ccell = self._cut(cellV, cell[1], s)
            if ccell is None:
                child = self._leaf(Leaf("vec") if (new_core or new_fringe) else Leaf("nan"))
            else:
                child = self._grow(new_core, new_clip, sorted(set(new_fringe)), ccell, depth + 1)
            self.nodes[node][side] = child
        return node

    def _fringe_near(self, i, a, b, sgn):
        if self.V[i] is not None:
            return (sgn * (self.V[i] @ a - b)).min() <= self.reach
        lo, hi = self.degen_box[i]
        c = sgn * a
        smin = np.sum(np.where(c > 0, c * lo, c * hi)) - sgn * b
        return smin <= self.reach

    def _plane(self, a, b):
        m = np.max(np.abs(a))
        j = int(np.argmax(np.abs(a)))
        ea, eb = a / abs(a[j]), b / abs(a[j])
        ea[j] = math.copysign(1.0, a[j])
        ea[np.abs(ea) < 1e-15] = 0.0
        del m
        self.planes.append((ea, float(eb)))
        return len(self.planes) - 1

    def _leaf(self, leaf):
        self.leaves.append(leaf)
        return -len(self.leaves)

    def _law_leaf(self, core, cov, cellV, clipped=None):
        rep = core[0]
        if cov.any():
            return Leaf("law", region=rep)
        # every candidate has the same law: test the largest pieces first (then the fewest rows)
        order = list(core)
        if clipped is not None:
            vol = {i: float(np.prod(np.ptp(clipped[i][0], axis=0) + 1e-300)) for i in core}
            order.sort(key=lambda i: (-vol[i], i))
        return Leaf("law", region=rep, checks=("cands", tuple((i, self._residual(i, cellV)) for i in order)))

    def _split(self, core, clipped, cell, n_laws):
        cellV = cell[0]
        p = self.p
        pool = np.unique(np.concatenate([self.facets[i] for i in core]))
        A, b = self.A[pool], self.b[pool]
        sc = cellV @ A.T - b
        cuts = (sc.min(0) < -self.eps_core) & (sc.max(0) > self.eps_core)
        A, b = A[cuts], b[cuts]
        if len(b) > POOL:
            sel = np.unique(np.linspace(0, len(b) - 1, POOL).round().astype(int))
            A, b = A[sel], b[sel]
        lo, hi = cellV.min(0), cellV.max(0)
        mid = []
        for j in range(p):
            if hi[j] - lo[j] > 1e3 * self.eps_core:
                e = np.zeros(p)
                e[j] = 1.0
                mid.append((e, 0.5 * (lo[j] + hi[j])))
        extra = [m for m in mid]
        if self.obj and not self.continuous:
            extra += self._cost_planes(core, cellV)
        if extra:
            A = np.vstack([A] + [e[0][None, :] for e in extra])
            b = np.r_[b, [e[1] for e in extra]]
        if not len(b):
            return None
        Vall = np.vstack([clipped[i][0] for i in core])
        offs = np.cumsum([0] + [len(clipped[i][0]) for i in core])[:-1]
        S = Vall @ A.T - b
        smin = np.minimum.reduceat(S, offs, axis=0)
        smax = np.maximum.reduceat(S, offs, axis=0)
        inL, inR = smin < -self.eps_core, smax > self.eps_core        # (n, K)
        lawv = np.array([self.law[i] for i in core])
        _u, inv = np.unique(lawv, return_inverse=True)
        onehot = np.zeros((len(core), len(_u)), np.int32)
        onehot[np.arange(len(core)), inv] = 1
        lawsL = ((inL.T.astype(np.int32) @ onehot) > 0).sum(1)
        lawsR = ((inR.T.astype(np.int32) @ onehot) > 0).sum(1)
        nL, nR = inL.sum(0), inR.sum(0)
        n = len(core)
        big_laws = np.maximum(lawsL, lawsR)
        # dominance-aware law counts for the most promising planes (overlapping partitions)
        if not self.continuous:
            order = np.lexsort((np.arange(len(b)), nL + nR, np.maximum(nL, nR), big_laws))[:SCORED]
            for k in order:
                big_laws[k] = max(self._laws_after(core, inL[:, k], cell, A[k], b[k], 1.0),
                                  self._laws_after(core, inR[:, k], cell, A[k], b[k], -1.0))
        ok = (big_laws < n_laws) | (np.maximum(nL, nR) < n)
        if not self.continuous and len(np.unique(self.gid)) == 1:
            ok |= nL + nR < 2 * n      # overlapping, affine cost differences: shrink cells until one covers
        if not self.continuous and len(np.unique(self.gid)) > 1:
            # overlapping regions with non-affine cost differences: a split must resolve a law,
            # or cut the candidates by a quarter
            ok &= (big_laws < n_laws) | ((np.maximum(nL, nR) <= 0.75 * n) & (n > LIST_MAX))
        if not ok.any():
            return None
        key = np.lexsort((np.arange(len(b)), nL + nR, np.maximum(nL, nR), big_laws))
        key = [k for k in key if ok[k]]
        k = key[0]
        return A[k], float(b[k]), inL[:, k], inR[:, k]

    def _laws_after(self, core, mask, cell, a, b, sgn):
        cands = [c for c, m in zip(core, mask) if m]
        s = sgn * (cell[0] @ a - b)
        cc = self._cut(cell[0], cell[1], s)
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
