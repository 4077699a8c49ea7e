"""Geometric exploration of an mpLP whose cost does not depend on θ (F = 0).

The least-norm optimiser (ALGORITHMS.md (b)1) of ``min c'z s.t. A z ≤ b + Sθ``
is, on a region, ``z(θ) = A_A⁺ w_A(θ)`` for an *active set* A (rows linearly
independent, equalities always in A) with

1. c = −A_Aᵀ λ, λ_i ≥ 0 on the inequalities of A (LP dual feasibility; with
   F = 0 this does not depend on θ, so it is one check per set),
2. the inactive rows primal feasible: A_I z(θ) ≤ w_I(θ),
3. ν(θ) = (A_A A_Aᵀ)⁻¹ w_A(θ) ≤ 0 on the inequalities of A with λ_i = 0
   (the multipliers of the norm term: z = A_Aᵀν minimises ‖z‖ on the optimal face),
4. θ ∈ Θ.

These are the ε → 0 limits of the KKT conditions of the regularised QP
``min ½ε‖z‖² + c'z`` (λ_ε = λ − εν), so the region and the law are exact on
the exact data and independent of ε: ε is used only to *find* an active set
at a point (:meth:`Geometry.set_at`, one DAQP solve of the regularised QP with
right-hand sides perturbed by ~1e-9 so that the set is nondegenerate; a set
that fails 1. means ε was too large there and it is divided by 100).

Exploration (:meth:`Geometry.explore`), in scaled parameters θ̃ ∈ [−1, 1]^p
with unit rows:

* seeds: the centre of the box and ±½ along each axis (or one feasible θ);
* each facet of each region is first tested against the feasible parameter
  set Θ_feas (one LP in (z, θ): max a'θ over Θ_feas ≤ h means the whole facet
  lies on its boundary);
* otherwise the facet is *covered* piece by piece: a piece (a polytope in the
  facet's hyperplane, at first the whole facet) gives a point near its
  Chebyshev centre, a point ``step`` beyond it is located in a known region
  or, if none contains it, solved (new region); the region found must touch
  the piece (else the step is shortened: a thin region was jumped over) and
  is subtracted from the piece (polyhedral difference inside the
  hyperplane); the leftover pieces are processed the same way until pieces
  are thinner than ``facet_tol``. A step point outside Θ_feas is retried
  with shorter steps and, at the shortest step, counted as boundary.
* audit: every facet's Chebyshev centre, stepped ``audit_step`` outward,
  must be outside Θ_feas or in a region; a failing point seeds a new round.

LPs that a bound answers are not solved: a facet with ‖a‖₁ ≤ h lies on the
box (the facet LP's θ columns are the box); when the LP is feasible at the
2^p box vertices Θ_feas is the whole box (it is convex), so every facet LP
is ‖a‖₁ ≤ h and every feasibility LP inside the box is "feasible"
(:meth:`Geometry.whole_box`). A facet LP's maximiser is a point of Θ_feas:
every later facet that such a point lies beyond (by more than the LP
tolerances) is not on the boundary, without its LP — after a few LPs these
points are the vertices of Θ_feas, so only facets that are on the boundary
still take an LP. Chebyshev balls are certified DAQP LPs
(:mod:`empc_cli.ball`), HiGHS only when DAQP's answer is not certified. The
audit reuses each covered facet's centre and skips facets on Θ's own rows (a
step beyond them leaves Θ).

When every facet of every region is on the boundary of Θ_feas or covered by
other regions, the union of the regions is Θ_feas (a segment from a covered
to an uncovered interior point would leave the union through a covered
facet), so the no-gap property is established by construction and then
re-checked by the audit.
"""

from __future__ import annotations

from collections import deque

import daqp
import numpy as np
from scipy.linalg import qr

from empc_cli.highs import DenseLP, load_dense, new_highs

from .lp import LP_TOL
from .polish import solve_triangular

#: Relative size of the right-hand-side perturbation used to pick a nondegenerate set at a point.
PERTURB = 1e-9
#: Step (scaled units) beyond a facet piece; shortened by 10× down to ``MIN_STEP`` when needed.
STEP = 1e-6
MIN_STEP = 1e-9
#: Step of the final audit.
AUDIT_STEP = 1e-6
#: Containment slack (scaled units) when locating a point in a region.
INSIDE_TOL = 1e-10
#: How far (scaled units) the point on a piece may be outside a region that is said to touch it.
TOUCH_TOL = 1e-8
#: Relative tolerance on λ (dual feasibility) and for "λ_i = 0".
DUAL_TOL = 1e-9
ZERO_ROW = 1e-10
#: A facet LP's earlier maximiser θ* answers "not on the boundary" when a'θ* exceeds h by this
#: much more (times ‖a‖₁) than the LP test's own 1e-9: far above HiGHS' feasibility tolerance.
WITNESS_MARGIN = 1e-7


class GeometryError(RuntimeError):
    """The geometric explorer could not proceed (the caller may fall back)."""


def _unit(G, g, zero=ZERO_ROW, slack=1e-9):
    """Unit rows; constant rows are dropped when satisfied. Returns (G, g, ok)."""
    nrm = np.linalg.norm(G, axis=1)
    const = nrm <= zero
    if np.any(g[const] < -slack):
        return G[:0], g[:0], False
    keep = ~const
    return G[keep] / nrm[keep, None], g[keep] / nrm[keep], True


def _dedupe(G, g):
    """Rows with the same (rounded) normal merged into the tightest one; first-occurrence order."""
    best = {}
    for i, key in enumerate(map(bytes, np.round(G, 9) + 0.0)):
        j = best.get(key)
        if j is None or g[i] < g[j]:
            best[key] = i
    idx = np.sort(np.fromiter(best.values(), int, len(best)))
    return G[idx], g[idx]


def _clip(V, a, b):
    """Convex polygon V (vertices in order) intersected with {a·y ≤ b}; None when (nearly) empty."""
    sv = V @ a - b
    inside = sv <= 0.0
    if inside.all():
        return V
    if not inside.any():
        return None
    # Plain floats: the same IEEE operations as the numpy expression V[i] + w (V[j] − V[i]),
    # without the per-element cost of numpy scalars (this runs ~10⁵ times in a hybrid solve).
    P, s = V.tolist(), sv.tolist()
    out = []
    k = len(P)
    for i in range(k):
        j = i + 1 if i + 1 < k else 0
        si, sj = s[i], s[j]
        pi = P[i]
        if si <= 0.0:
            out.append(pi)
        if (si <= 0.0) != (sj <= 0.0):
            w = si / (si - sj)
            pj = P[j]
            out.append([a_ + w * (b_ - a_) for a_, b_ in zip(pi, pj)])
    if len(out) < 3:
        return None
    return np.array(out)


class _Region:
    __slots__ = ("act", "H", "h", "K", "k", "centre", "radius", "lam")

    def __init__(self, act, H, h, K, k, centre, radius, lam):
        self.act, self.H, self.h, self.K, self.k = act, H, h, K, k
        self.centre, self.radius, self.lam = centre, radius, lam


class Geometry:
    """Exact least-norm regions of an F = 0 mpLP in scaled parameters, explored facet by facet."""

    def __init__(self, program, region_tol: float = 1e-8, max_regions=None, progress=None):
        P = program
        self.P = P
        p, n = P.n_theta, P.n_z
        self.p, self.n = p, n
        lb, ub = np.asarray(P.theta_lb, float), np.asarray(P.theta_ub, float)
        self.mid, self.half = 0.5 * (lb + ub), 0.5 * (ub - lb)
        if p == 0 or np.any(self.half <= 0):
            raise GeometryError("fixed parameters")
        D = self.half
        A = np.asarray(P.A, float).reshape(-1, n)
        b = np.asarray(P.b, float) + np.asarray(P.S, float) @ self.mid
        S = np.asarray(P.S, float) * D
        eq = np.asarray(P.eq, bool)
        nrm = np.linalg.norm(A, axis=1)
        zero = nrm <= 1e-12 * max(1.0, float(nrm.max(initial=0.0)))
        if np.any(zero & eq):
            raise GeometryError("equality rows without decision variables")
        self.rows = np.flatnonzero(~zero)  # scaled row r is the program's row rows[r]
        sc = nrm[self.rows]
        self.A = A[self.rows] / sc[:, None]
        self.b = b[self.rows] / sc
        self.S = S[self.rows] / sc[:, None]
        self.eq = eq[self.rows]
        self.m = self.A.shape[0]
        # Θ: the program's rows plus rows with A_i = 0 (parameter constraints 0 ≤ b_i + S_i θ).
        TG = np.vstack([np.asarray(P.CRa, float) * D, -S[zero]])
        Tg = np.concatenate([np.asarray(P.CRb, float) - np.asarray(P.CRa, float) @ self.mid, b[zero]])
        TG, Tg, ok = _unit(TG, Tg)
        self.TG, self.Tg, self.theta_empty = TG, Tg, not ok
        self.c = np.asarray(P.c, float)
        self.cnorm = float(np.abs(self.c).max(initial=0.0))
        self.region_tol = region_tol
        self.max_regions = max_regions
        self.progress = progress
        self.lp = DenseLP()
        self.regions: list[_Region] = []
        self.sets: dict = {}  # active set → region index or None (not full-dimensional)
        self.sigs: dict = {}
        self.stats = dict(point_solves=0, qp_failures=0, lower_dimensional_sets=0, dual_infeasible_sets=0,
                          facets=0, boundary_facets=0, pieces=0, step_retries=0, boundary_by_step=0,
                          unresolved_pieces=0, audit_points=0, audit_reseeds=0, rounds=0, facet_lps=0,
                          facet_bounds=0, facet_witness=0, box_vertex_lps=0, lps_saved=0, audit_box_facets=0)
        self.eps = None
        rng = np.random.default_rng(0)
        self._pert = [PERTURB * rng.random(self.m) * np.maximum(1.0, np.abs(self.b)) for _ in range(3)] + [None]
        self._feas = None
        self._witness, self._nwit = np.empty((16, p)), 0  # maximisers of the facet LPs so far
        self._oracle = None
        self._yu = None
        self._whole = None  # whether Θ_feas is the whole box (decided once, lazily)
        self._facet_geo = {}  # (region, facet) → (U, t0, centre, radius) of the facet, for the audit

    # ------------------------------------------------------------- points
    def theta(self, t):
        """Original parameters of scaled ``t``."""
        return self.mid + self.half * t

    def in_theta(self, t, tol=1e-12):
        return bool(np.all(self.TG @ t <= self.Tg + tol))

    def lp_feasible(self, t):
        """Whether the LP is feasible at scaled ``t`` (HiGHS)."""
        from .lp import INFEASIBLE, LPOracle, UNBOUNDED

        if self._oracle is None:
            self._oracle = LPOracle(self.P)
        if np.all(np.abs(t) <= 1.0) and self.whole_box():
            self.stats["lps_saved"] += 1
            return True
        st, _, _ = self._oracle.solve(self.theta(t))
        if st == UNBOUNDED:
            raise GeometryError(f"unbounded at θ = {self.theta(t)}")
        return st != INFEASIBLE

    #: Largest p for which :meth:`whole_box` tests the 2^p box vertices.
    WHOLE_BOX_MAX_P = 8

    def whole_box(self):
        """Whether the LP is feasible (and bounded) on all of Θ, which must be the box [−1, 1]^p.

        Θ_feas is convex, so feasibility at the 2^p vertices proves it: then
        every θ in the box has a finite LP optimum (with F = 0 boundedness does
        not depend on θ), and the facet and feasibility LPs have known answers.
        Decided once, with 2^p oracle LPs, when p ≤ ``WHOLE_BOX_MAX_P`` and Θ's
        rows are all implied by the box.
        """
        if self._whole is None:
            from itertools import product

            from .lp import OPTIMAL, LPOracle

            ok = (self.p <= self.WHOLE_BOX_MAX_P and not self.theta_empty
                  and bool(np.all(np.abs(self.TG).sum(axis=1) <= self.Tg)))
            if ok:
                if self._oracle is None:
                    self._oracle = LPOracle(self.P)
                for signs in product((-1.0, 1.0), repeat=self.p):
                    self.stats["box_vertex_lps"] += 1
                    st, _, _ = self._oracle.solve(self.theta(np.array(signs)))
                    if st != OPTIMAL:
                        ok = False
                        break
            self._whole = ok
        return self._whole

    def _on_box_facet(self, a, h):
        """Whether a'θ ≤ h is (to 1e-12) a row of Θ's box, with h no smaller than the box's offset."""
        TG, Tg = self.TG, self.Tg
        if not TG.shape[0]:
            return False
        close = np.abs(TG - a).max(axis=1) <= 1e-12
        return bool(np.any(close & (h >= Tg - 1e-8)))

    def _qp(self, t, pert, eps):
        w = self.b + self.S @ t
        if pert is not None:
            w = w + np.where(self.eq, 0.0, pert)
        blo = np.where(self.eq, w, -1e30)
        sense = np.where(self.eq, 5, 0).astype(np.int32)
        f = self.c / eps
        self.stats["point_solves"] += 1
        z, _, flag, info = daqp.solve(np.eye(self.n), f, self.A, w, blo, sense, primal_tol=1e-11,
                                      iter_limit=100000)
        return flag, np.asarray(info["lam"]) if flag in (1, 2) else None

    def set_at(self, t):
        """A region containing scaled ``t`` (index), "infeasible", or None (no set found)."""
        if not self.in_theta(t):
            return "infeasible"
        for attempt in range(5):
            for pert in self._pert:
                flag, lam = self._qp(t, pert, self.eps)
                if flag == -1:
                    if not self.lp_feasible(t):
                        return "infeasible"
                    self.stats["qp_failures"] += 1
                    continue
                if lam is None:
                    self.stats["qp_failures"] += 1
                    continue
                act = tuple(int(i) for i in np.flatnonzero((lam != 0) | self.eq))
                j, why = self.region_of(act)
                if why == "dual":
                    break  # ε too large here
                if j is not None and np.max(self.regions[j].H @ t - self.regions[j].h, initial=-1.0) <= INSIDE_TOL:
                    return j
            else:
                return None
            self.eps *= 0.01
        return None

    # ------------------------------------------------------------ regions
    def region_of(self, act):
        """(region index or None, reason) for active set ``act`` (sorted tuple of scaled rows)."""
        if act in self.sets:
            return self.sets[act]
        out = self._build(act)
        self.sets[act] = out
        return out

    def _build(self, act):
        n, p = self.n, self.p
        ai = np.asarray(act, int)
        if ai.size > n:
            self.stats["lower_dimensional_sets"] += 1
            return None, "licq"
        inact = np.setdiff1d(np.arange(self.m), ai)
        if ai.size:
            AA = self.A[ai]
            Q, R = qr(AA.T, mode="economic")
            d = np.abs(np.diag(R))
            if d.min() <= 1e-10 * max(1.0, d.max()):
                self.stats["lower_dimensional_sets"] += 1
                return None, "licq"
            lam = -solve_triangular(R, Q.T @ self.c)
            resid = self.c + AA.T @ lam
            scale = max(self.cnorm, 1e-300)
            if np.abs(resid).max() > DUAL_TOL * scale or np.any(lam[~self.eq[ai]] < -DUAL_TOL * scale):
                self.stats["dual_infeasible_sets"] += 1
                return None, "dual"
            W = np.column_stack([self.S[ai], self.b[ai]])
            Y = solve_triangular(R, W, trans="T")
            Z = Q @ Y
            K, k = Z[:, :-1], Z[:, -1]
            zero_lam = (~self.eq[ai]) & (np.abs(lam) <= DUAL_TOL * scale)
            if zero_lam.any():
                Nu = solve_triangular(R, Y)[zero_lam]
                GN, gN = Nu[:, :-1], -Nu[:, -1]
            else:
                GN, gN = np.zeros((0, p)), np.zeros(0)
        else:
            if self.cnorm > 0:
                self.stats["dual_infeasible_sets"] += 1
                return None, "dual"
            K, k, lam = np.zeros((n, p)), np.zeros(n), np.zeros(0)
            GN, gN = np.zeros((0, p)), np.zeros(0)
        AI = self.A[inact]
        G = np.vstack([AI @ K - self.S[inact], GN, self.TG])
        g = np.concatenate([self.b[inact] - AI @ k, gN, self.Tg])
        G, g, ok = _unit(G, g)
        if not ok:
            self.stats["lower_dimensional_sets"] += 1
            return None, "empty"
        centre, radius = self.lp.ball(G, g)
        if radius <= self.region_tol / 2:
            self.stats["lower_dimensional_sets"] += 1
            return None, "lowdim"
        G, g = self._irredundant(G, g, centre)
        sig = (np.round(np.column_stack([G, g]), 9).tobytes(), np.round(np.column_stack([K, k]), 9).tobytes())
        if sig in self.sigs:
            return self.sigs[sig], "duplicate"
        self.regions.append(_Region(act, G, g, K, k, centre, radius, lam))
        j = len(self.regions) - 1
        self.sigs[sig] = j
        self._queue.append(j)
        self._stack = None
        if self.progress is not None:
            self.progress(len(self.regions), len(self._queue))
        return j, "new"

    def _irredundant(self, G, g, centre, tol=1e-9):
        """Unit rows without duplicates or redundant rows (box test, then one LP per undecided row)."""
        G, g = _dedupe(G, g)
        # Θ lies in the box [−1, 1]^p: ‖a‖₁ ≤ g is redundant there (keep the box rows themselves).
        keep = np.abs(G).sum(axis=1) > g - 1e-12
        G, g = G[keep], g[keep]
        if self.p == 1:
            up, lo = G[:, 0] > 0, G[:, 0] < 0
            sel = []
            if up.any():
                sel.append(np.flatnonzero(up)[np.argmin(g[up] / G[up, 0])])
            if lo.any():
                sel.append(np.flatnonzero(lo)[np.argmax(g[lo] / G[lo, 0])])
            sel = sorted(sel)
            return G[sel], g[sel]
        if 2 <= self.p <= 6 and len(g) > self.p + 1:
            out = self._irredundant_hull(G, g, centre)
            if out is not None:
                return out
        active = np.ones(len(g), bool)
        for i in range(len(g)):
            others = active.copy()
            others[i] = False
            x, obj = self.lp.solve(-G[i], np.vstack([G[others], G[i:i + 1]]), np.r_[g[others], g[i] + 1.0])
            if x is not None and -obj <= g[i] + tol:
                active[i] = False
        return G[active], g[active]

    def _irredundant_hull(self, G, g, centre, tol=1e-9):
        """Facet rows by polarity around the interior point ``centre``, checked at the vertices; None on doubt.

        With offsets o_i = g_i − G_i·c > 0 the polytope is {x : (G_i / o_i)·(x − c) ≤ 1}; its
        facet-defining rows are the extreme points of conv{G_i / o_i} (Θ is bounded, so 0 is
        inside). Every vertex of the kept rows' polytope (one per hull facet) must satisfy all
        rows, otherwise the LP method decides.
        """
        from scipy.spatial import ConvexHull, QhullError

        off = g - G @ centre
        if np.any(off <= 1e-12):
            return None
        pts = G / off[:, None]
        try:
            hull = ConvexHull(pts)
        except (QhullError, ValueError):
            return None
        # Each hull facet n·y ≤ e (e < 0 in Qhull's convention n·y + e ≤ 0) is the vertex c + n/(−e).
        eqs = hull.equations
        if np.any(eqs[:, -1] >= -1e-14):
            return None
        V = centre + eqs[:, :-1] / (-eqs[:, -1])[:, None]
        if np.max(V @ G.T - g, initial=-1.0) > tol * max(1.0, float(np.abs(g).max())):
            return None
        idx = np.sort(hull.vertices)
        return G[idx], g[idx]

    # --------------------------------------------------------- facet LPs
    def facet_on_boundary(self, a, h):
        """Whether a'θ ≤ h holds on all of Θ_feas (one LP in (z, θ), unless a bound decides).

        The LP's θ columns are bounded by the box, so its value is at most
        ‖a‖₁ (up to HiGHS' 1e-10 feasibility tolerance): ‖a‖₁ ≤ h settles it
        (every facet on the box). When Θ_feas is the whole box
        (:meth:`whole_box`) the LP's value is ‖a‖₁ itself.
        """
        n, p = self.n, self.p
        a1 = float(np.abs(a).sum())
        if a1 * (1.0 + 2e-10) <= h + 1e-9:
            self.stats["facet_bounds"] += 1
            return True
        if self.whole_box():
            self.stats["facet_bounds"] += 1
            return a1 <= h + 1e-9
        W = self._witness[:self._nwit]
        if W.shape[0] and float((W @ a).max()) > h + 1e-9 + WITNESS_MARGIN * a1:
            # an earlier LP's maximiser lies in Θ_feas beyond the facet: this LP's value is larger still
            self.stats["facet_witness"] += 1
            return False
        if self._feas is None:
            hs = new_highs()
            hs.setOptionValue("presolve", "off")
            hs.setOptionValue("primal_feasibility_tolerance", LP_TOL)
            hs.setOptionValue("dual_feasibility_tolerance", LP_TOL)
            M = np.vstack([np.hstack([self.A, -self.S]), np.hstack([np.zeros((self.TG.shape[0], n)), self.TG])])
            rup = np.concatenate([self.b, self.Tg])
            rlo = np.concatenate([np.where(self.eq, self.b, -np.inf), np.full(self.TG.shape[0], -np.inf)])
            import highspy

            inf = highspy.kHighsInf
            rlo = np.where(np.isinf(rlo), -inf, rlo)
            load_dense(hs, np.zeros(n + p), np.r_[np.full(n, -inf), np.full(p, -1.0)], np.r_[np.full(n, inf), np.full(p, 1.0)],
                       M, rlo, rup)
            self._feas = (hs, highspy, np.arange(n + p, dtype=np.int32))
        hs, highspy, cols = self._feas
        hs.changeColsCost(n + p, cols, np.r_[np.zeros(n), -a])
        hs.run()
        self.stats["facet_lps"] += 1
        if hs.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            hs.clearSolver()
            return False
        self._add_witness(np.asarray(hs.getSolution().col_value)[n:])
        return -float(hs.getInfo().objective_function_value) <= h + 1e-9

    def _add_witness(self, t):
        """Keep a facet LP's maximiser (a point of Θ_feas, usually a vertex) for :meth:`facet_on_boundary`."""
        W = self._witness
        if self._nwit and np.abs(W[:self._nwit] - t).max(axis=1).min() <= 1e-12:
            return
        if self._nwit == W.shape[0]:
            self._witness = W = np.vstack([W, np.empty_like(W)])
        W[self._nwit] = t
        self._nwit += 1

    # ----------------------------------------------------------- location
    def _rows_stack(self):
        if self._stack is None:
            if not self.regions:
                self._stack = (np.zeros((0, self.p)), np.zeros(0), np.zeros(0, int))
            else:
                Hs = np.vstack([r.H for r in self.regions])
                hs = np.concatenate([r.h for r in self.regions])
                starts = np.cumsum([0] + [r.H.shape[0] for r in self.regions[:-1]])
                self._stack = (Hs, hs, starts)
        return self._stack

    def containing(self, t, tol=INSIDE_TOL):
        """Indices of regions containing scaled ``t`` (slack ``tol``), most interior first."""
        Hs, hs, starts = self._rows_stack()
        if not self.regions:
            return []
        v = np.maximum.reduceat(Hs @ t - hs, starts)
        idx = np.flatnonzero(v <= tol)
        return list(idx[np.argsort(v[idx], kind="stable")])

    # ------------------------------------------------------------- facets
    def _yunit(self, d):
        if self._yu is None or self._yu.shape[0] != d:
            u = np.array([np.sqrt(2.0) ** (i + 1) % 1.0 + 0.3 for i in range(d)])
            self._yu = u / np.linalg.norm(u) if d else u
        return self._yu

    def _cheb_y(self, Gy, gy):
        """(centre, radius) of a piece {y : Gy y ≤ gy} in the facet hyperplane (dimension p − 1)."""
        return self._centre(self._piece(Gy, gy))

    # A piece of a facet: (Gy, gy, V) in the hyperplane's coordinates y; V are the vertices of
    # the polygon when the hyperplane is 2-D (p = 3), clipped exactly instead of solving LPs.
    def _piece(self, Gy, gy):
        d = Gy.shape[1]
        Gy, gy, ok = _unit(Gy, gy, slack=1e-12)
        if not ok:
            return None
        V = None
        if d == 2:
            L = 4.0 * np.sqrt(self.p)  # the hyperplane meets the box [−1, 1]^p within radius √p
            V = np.array([[-L, -L], [L, -L], [L, L], [-L, L]])
            for k in range(Gy.shape[0]):
                V = _clip(V, Gy[k], gy[k])
                if V is None:
                    return None
        return Gy, gy, V

    def _cut(self, piece, a, b):
        """The piece intersected with {a·y ≤ b} (None if empty)."""
        if piece is None:
            return None
        Gy, gy, V = piece
        na = float(np.linalg.norm(a))
        if na <= ZERO_ROW:
            return piece if b >= -1e-12 else None
        a, b = a / na, b / na
        if V is not None:
            V = _clip(V, a, b)
            if V is None:
                return None
        return np.vstack([Gy, a[None, :]]), np.append(gy, b), V

    def _centre(self, piece):
        """(point, radius): a deep point of the piece and the radius of a ball around it inside."""
        if piece is None:
            return None, -1.0
        Gy, gy, V = piece
        d = Gy.shape[1]
        if d == 0:
            return np.zeros(0), 1.0
        if d == 1:
            up, lo = Gy[:, 0] > 0, Gy[:, 0] < 0
            hi = np.min(gy[up] / Gy[up, 0]) if up.any() else np.inf
            low = np.max(gy[lo] / Gy[lo, 0]) if lo.any() else -np.inf
            if not (np.isfinite(hi) and np.isfinite(low)):
                return None, -1.0
            return np.array([0.5 * (hi + low)]), 0.5 * (hi - low)
        if V is not None:
            # Area centroid: its distance to every supporting line is ≥ width/3 ≥ ⅔·Chebyshev radius.
            X, Y = V[:, 0], V[:, 1]
            Xn, Yn = np.concatenate((X[1:], X[:1])), np.concatenate((Y[1:], Y[:1]))   # np.roll(·, −1)
            cr = X * Yn - Xn * Y
            area = 0.5 * cr.sum()
            if area <= 1e-30:
                return None, -1.0
            cen = np.array([((X + Xn) * cr).sum(), ((Y + Yn) * cr).sum()]) / (6.0 * area)
            r = float(np.min(gy - Gy @ cen)) if Gy.shape[0] else 1.0
            return cen, r
        return self.lp.ball(Gy, gy)

    def _vertices(self, piece, centre):
        """Vertices of a bounded piece of dimension ≥ 3 (polar hull around an interior point), or None."""
        Gy, gy, _ = piece
        d = Gy.shape[1]
        if d < 3 or Gy.shape[0] <= d:
            return None
        from scipy.spatial import ConvexHull, QhullError

        off = gy - Gy @ centre
        if np.any(off <= 1e-12):
            return None
        try:
            hull = ConvexHull(Gy / off[:, None])
        except (QhullError, ValueError):
            return None
        eqs = hull.equations
        if np.any(eqs[:, -1] >= -1e-14):
            return None
        V = centre + eqs[:, :-1] / (-eqs[:, -1])[:, None]
        # Only a superset of the vertices is needed to be safe: keep them if they are in the piece.
        if np.max(V @ Gy.T - gy, initial=-1.0) > 1e-9:
            return None
        return V

    def cover_facet(self, ri, i, step0=STEP, facet_tol=None):
        """Cover facet ``i`` of region ``ri``: every piece beyond it is in a region or outside Θ_feas."""
        reg = self.regions[ri]
        a, h = reg.H[i], reg.h[i]
        p = self.p
        facet_tol = self.region_tol / 2 if facet_tol is None else facet_tol
        Qf, _ = np.linalg.qr(a.reshape(p, 1), mode="complete")
        U = Qf[:, 1:]  # orthonormal basis of a⊥
        t0 = h * a
        rest = np.delete(np.arange(reg.H.shape[0]), i)
        pieces = [self._piece(reg.H[rest] @ U, reg.h[rest] - reg.H[rest] @ t0)]
        first = self._centre(pieces[0])
        self._facet_geo[(ri, i)] = (U, t0) + tuple(first)  # the audit's point, computed once
        u = self._yunit(p - 1)
        guard = 0
        while pieces:
            guard += 1
            if guard > 2000:
                self.stats["unresolved_pieces"] += len(pieces)
                return
            piece = pieces.pop()
            cy, r = first if guard == 1 else self._centre(piece)
            if r <= facet_tol:
                continue
            self.stats["pieces"] += 1
            done = False
            for nudge in (0.25, -0.25, 0.5, 0.0):
                y = cy + nudge * r * u
                x0 = t0 + U @ y
                step = step0
                while step >= MIN_STEP * 0.999:
                    x = x0 + step * a
                    cand = self.containing(x)
                    if not cand:
                        j = self.set_at(x)
                        if j == "infeasible":
                            if step <= MIN_STEP * 1.001:
                                self.stats["boundary_by_step"] += 1
                                done = True
                                break
                            step *= 0.1
                            self.stats["step_retries"] += 1
                            continue
                        cand = [j] if j is not None else []
                    hit = None
                    for j in cand:
                        Rj = self.regions[j]
                        if np.max(Rj.H @ x0 - Rj.h, initial=-1.0) > TOUCH_TOL:
                            continue
                        # The part of the piece inside region j must be (p−1)-dimensional.
                        Jy, jy, ok = _unit(Rj.H @ U, Rj.h - Rj.H @ t0, slack=TOUCH_TOL)
                        if not ok:
                            continue
                        inter = piece
                        for k in range(Jy.shape[0]):
                            inter = self._cut(inter, Jy[k], jy[k])
                        _, rr = self._centre(inter)
                        if rr > facet_tol:
                            hit = (Jy, jy)
                            break
                    if hit is not None:
                        Jy, jy = hit
                        W = piece[2] if piece[2] is not None else self._vertices(piece, cy)
                        if W is not None:  # rows of region j that do not cut the piece add nothing
                            cuts = (W @ Jy.T - jy).max(axis=0) > 0.0
                            Jy, jy = Jy[cuts], jy[cuts]
                        acc = piece
                        for k in range(Jy.shape[0]):
                            out = self._cut(acc, -Jy[k], -jy[k])
                            if out is not None:
                                pieces.append(out)
                            acc = self._cut(acc, Jy[k], jy[k])
                            if acc is None:
                                break
                        done = True
                        break
                    step *= 0.1
                    self.stats["step_retries"] += 1
                if done:
                    break
            if not done:
                self.stats["unresolved_pieces"] += 1

    # ------------------------------------------------------------ driver
    def seeds(self):
        pts = [np.zeros(self.p)]
        for j in range(self.p):
            for s in (0.5, -0.5):
                e = np.zeros(self.p)
                e[j] = s
                pts.append(e)
        return [t for t in pts if self.in_theta(t)]

    def explore(self, eps: float, feasible_theta=None):
        """Run the exploration; returns the list of scaled regions."""
        self.eps = eps
        self._queue = deque()
        self._stack = None
        if self.theta_empty:
            return []
        starts = self.seeds()
        if feasible_theta is not None:
            starts.append((np.asarray(feasible_theta, float) - self.mid) / self.half)
        for t in starts:
            if self._full():
                break
            if not self.containing(t):
                self.set_at(t)
        while True:
            self.stats["rounds"] += 1
            self._drain()
            if self._full():
                break
            missing = self.audit()
            if not missing:
                break
            self.stats["audit_reseeds"] += len(missing)
            before = len(self.regions)
            for t in missing:
                if not self.containing(t):
                    self.set_at(t)
            if len(self.regions) == before:
                raise GeometryError(f"audit: {len(missing)} uncovered feasible point(s) no set could be found for, "
                                    f"e.g. θ = {self.theta(missing[0])}")
        return self.regions

    def _full(self):
        return self.max_regions is not None and len(self.regions) >= self.max_regions

    def _drain(self):
        while self._queue and not self._full():
            ri = self._queue.popleft()
            reg = self.regions[ri]
            for i in range(reg.H.shape[0]):
                self.stats["facets"] += 1
                if self.facet_on_boundary(reg.H[i], reg.h[i]):
                    self.stats["boundary_facets"] += 1
                    continue
                self.cover_facet(ri, i)

    def audit(self):
        """Scaled points just beyond facet centres that are LP-feasible and in no region."""
        missing = []
        p = self.p
        for ri, reg in enumerate(self.regions):
            for i in range(reg.H.shape[0]):
                a, h = reg.H[i], reg.h[i]
                known = self._facet_geo.get((ri, i))
                if known is not None:
                    U, t0, cy, r = known
                elif self._on_box_facet(a, h):
                    # a step beyond a facet of the box leaves Θ wherever the facet's centre is
                    self.stats["audit_box_facets"] += 1
                    continue
                else:
                    rest = np.delete(np.arange(reg.H.shape[0]), i)
                    Qf, _ = np.linalg.qr(a.reshape(p, 1), mode="complete")
                    U = Qf[:, 1:]
                    t0 = h * a
                    cy, r = self._cheb_y(reg.H[rest] @ U, reg.h[rest] - reg.H[rest] @ t0)
                if cy is None or r <= self.region_tol / 2:
                    continue
                x = t0 + U @ cy + AUDIT_STEP * a
                self.stats["audit_points"] += 1
                if not self.in_theta(x) or self.containing(x, tol=1e-9):
                    continue
                if self.lp_feasible(x):
                    missing.append(x)
        return missing
