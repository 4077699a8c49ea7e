"""Combinatorial active-set exploration (ALGORITHMS.md (a), [AA24]).

Every candidate active set A is tested once (a hash set of bitmasks):

* LICQ broken (|A| > n_z or a tiny Cholesky/QR pivot): no LP, queue A∖{i};
* optimiser not unique on A (singular reduced Hessian): queue A∪{j} only;
* otherwise classify P_A = {t ∈ Θ : λ_A ≥ 0, μ_I ≥ 0}: empty → prune;
  non-empty → queue A∖{i} and, if |A| ≤ n_z, A∪{j}; full-dimensional → store.

Lower-dimensional optimal sets are kept as bridges (strict complementarity
can fail on them) but not stored.  [AA24] shows the optimal LICQ sets are
connected under single add/remove moves, so starting from one optimal set
reaches all of them — no facet-to-facet assumption.
"""

from __future__ import annotations

import time
from collections import deque

import daqp
import numpy as np

from .kkt import LICQ_FAIL, NONUNIQUE
from .lp import EMPTY, FULL, LOWDIM
from .preprocess import _unit_rows

#: How often (in candidates) the progress callback is called.
PROGRESS_EVERY = 25


class Explorer:
    """Explore the active sets of a :class:`ScaledProgram`.

    Parameters
    ----------
    sp : scaled program; ev : KKT evaluator; tester : :class:`FeasibilityTest`;
    lps : :class:`LinearPrograms`; slack : zero-row tolerance;
    max_regions : stop after this many full-dimensional sets (None: all);
    progress : optional ``progress(regions_found, frontier_size)``.
    """

    def __init__(self, sp, ev, tester, lps, slack, max_regions=None, progress=None, seeds="axes"):
        self.sp, self.ev, self.tester, self.lps = sp, ev, tester, lps
        self.seeds = seeds
        self.slack = slack
        self.max_regions = max_regions
        self.progress = progress
        self.stats = dict(candidates=0, licq_failures=0, nonunique=0, optimal_lowdim=0, empty=0, seeds=0)
        m = sp.m
        self.bits = [1 << i for i in range(m)]
        # Exclusion masks (ALGORITHMS.md (a)1): parallel rows A_j = s·A_i are
        # both active only where w_i(t) = s·w_j(t).  When that affine function
        # cannot vanish on the box (e.g. the two sides of |z| ≤ 2) the pair is
        # never generated.  Parallel rows whose right-hand sides can meet are
        # NOT masked: they are the lower-dimensional bridges of a4.
        C = sp.A @ sp.A.T if m else np.zeros((0, 0))
        self.excl = []
        for i in range(m):
            mask = 0
            for j in np.flatnonzero(np.abs(C[i]) >= 1.0 - 1e-12):
                if j == i:
                    continue
                phi = sp.W[i] - np.sign(C[i, j]) * sp.W[j]
                reach = float(np.abs(phi[1:]).sum())
                if abs(phi[0]) > reach + 1e-9:
                    mask |= 1 << int(j)
            self.excl.append(mask)
        self.eq_idx = tuple(int(i) for i in np.flatnonzero(sp.eq))

    # ---------------------------------------------------------------- tests
    def classify(self, act: tuple):
        """(status, payload): status is LICQ_FAIL, NONUNIQUE, EMPTY, LOWDIM or FULL."""
        sp = self.sp
        if len(act) > sp.n:
            return LICQ_FAIL, None
        arr = np.fromiter(act, dtype=np.intp, count=len(act))
        status, G, g, X = self.ev.rows(arr)
        if status in (LICQ_FAIL, NONUNIQUE):
            return status, None
        G, g, ok = _unit_rows(np.vstack([G, sp.TG]), np.concatenate([g, sp.Tg]), self.slack)
        if not ok:
            return EMPTY, None
        return self.tester.test(G, g), (arr, G, g, X)

    # ---------------------------------------------------------------- seeds
    def _qp(self, t):
        """Online QP at scaled parameter t (DAQP); returns (z, λ) or None."""
        sp = self.sp
        q = sp.Q[:, 0] + sp.Q[:, 1:] @ t
        w = sp.W[:, 0] + sp.W[:, 1:] @ t
        blo = np.where(sp.eq, w, -1e30)
        sense = np.where(sp.eq, 5, 0).astype(np.int32)
        H = sp.H
        if not getattr(self.ev, "positive_definite", False):
            # Singular H: a small proximal term only picks one optimiser; the
            # sets it suggests are then checked exactly like any candidate.
            H = H + 1e-8 * max(1.0, float(np.abs(H).max(initial=0.0))) * np.eye(sp.n)
        z, _, flag, info = daqp.solve(H, q, sp.A, w, blo, sense)
        if flag not in (1, 2):
            return None
        return np.asarray(z), np.asarray(info["lam"])

    def seed_sets(self):
        """Start sets from QPs at the centre and (seeds="axes") at ±½ along each axis.

        Returns a list of sorted tuples: for each feasible seed point, the
        dual active set {λ_i > 0} ∪ equalities and the primal one
        {slack ≈ 0} ∪ equalities (its subsets contain every optimal set there).
        """
        sp = self.sp
        pf = sp.pf
        pts = [np.zeros(pf)]
        # Extra seeds cost one QP each and make the search robust to numerical
        # breaks in connectivity; "centre" uses the single seed of [AA24].
        for j in range(pf if self.seeds == "axes" else 0):
            for s in (0.5, -0.5):
                e = np.zeros(pf)
                e[j] = s
                pts.append(e)
        pts = [t for t in pts if np.all(sp.TG @ t <= sp.Tg + 1e-12)]
        sols = [(t, self._qp(t)) for t in pts]
        sols = [(t, s) for t, s in sols if s is not None]
        if not sols:
            t = self._feasible_t()
            if t is None:
                return []
            s = self._qp(t)
            sols = [(t, s)] if s is not None else []
        sets = []
        for t, (z, lam) in sols:
            w = sp.W[:, 0] + sp.W[:, 1:] @ t
            slack = w - sp.A @ z
            lam_tol = 1e-9 * max(1.0, float(np.abs(lam).max(initial=0.0)))
            dual = set(self.eq_idx) | {int(i) for i in np.flatnonzero(lam > lam_tol)}
            primal = set(self.eq_idx) | {int(i) for i in np.flatnonzero(slack <= 1e-9)}
            sets.append(tuple(sorted(dual)))
            sets.append(tuple(sorted(primal | dual)))
        self.stats["seeds"] = len(sols)
        return sets

    def _feasible_t(self):
        """A parameter where the QP is feasible (one LP in (z, t)), or None."""
        sp = self.sp
        n, pf = sp.n, sp.pf
        ine, eq = ~sp.eq, sp.eq
        Ain = np.column_stack([sp.A[ine], -sp.W[ine, 1:]])
        Aeq = np.column_stack([sp.A[eq], -sp.W[eq, 1:]])
        Gt = np.column_stack([np.zeros((sp.TG.shape[0], n)), sp.TG])
        s, x = self.lps.feasible_point(Ain, sp.W[ine, 0], Aeq, sp.W[eq, 0], Gt, sp.Tg, n)
        if s is None or s < -self.slack:
            return None
        return x[n:]

    # ---------------------------------------------------------------- search
    def run(self):
        """Explore; returns the sorted list of full-dimensional active sets (tuples)."""
        sp = self.sp
        n = sp.n
        bits, excl = self.bits, self.excl
        eqset = set(self.eq_idx)
        allrows = range(sp.m)
        stats = self.stats
        queue = deque()
        seen = set()

        def push(tup, mask):
            if mask not in seen:
                seen.add(mask)
                queue.append((tup, mask))

        def push_subsets(tup, mask, only=None):
            for pos, i in enumerate(tup):
                if i not in eqset and (only is None or i in only):
                    push(tup[:pos] + tup[pos + 1:], mask ^ bits[i])

        def dependent_rows(tup):
            """Rows of a LICQ-violating set that take part in a linear dependence.

            Removing any other row leaves the set dependent, so only these
            removals can lead to a LICQ set (each removal lowers the nullity by
            one). Without this, degenerate vertices (many rows active at once,
            e.g. slack rows of 1/∞-norm costs) make the subset lattice explode.
            """
            rows = sp.A[list(tup)]
            if rows.shape[1] == 0:
                return set(tup)
            u, sv, _ = np.linalg.svd(rows, full_matrices=True)
            tol = max(rows.shape) * np.finfo(float).eps * (sv[0] if sv.size else 0.0) * 1e3
            rank = int(np.sum(sv > max(tol, 1e-10)))
            null = u[:, rank:]
            if null.shape[1] == 0:  # numerically independent (pivot test was stricter): all removals
                return set(tup)
            support = np.linalg.norm(null, axis=1) > 1e-9
            return {i for i, keep in zip(tup, support) if keep}

        def push_supersets(tup, mask):
            for j in allrows:
                if not (mask & bits[j]) and not (excl[j] & mask):
                    push(tuple(sorted(tup + (j,))), mask | bits[j])

        for tup in self.seed_sets():
            mask = 0
            for i in tup:
                mask |= bits[i]
            push(tup, mask)

        found = []
        t0 = time.perf_counter()
        while queue:
            tup, mask = queue.popleft()
            stats["candidates"] += 1
            if self.progress is not None and stats["candidates"] % PROGRESS_EVERY == 0:
                self.progress(len(found), len(queue))
            status, _ = self.classify(tup)
            if status == LICQ_FAIL:
                stats["licq_failures"] += 1
                push_subsets(tup, mask, dependent_rows(tup))
            elif status == NONUNIQUE:
                stats["nonunique"] += 1
                if len(tup) < n:
                    push_supersets(tup, mask)
            elif status == EMPTY:
                stats["empty"] += 1
            else:
                push_subsets(tup, mask)
                if len(tup) <= n:
                    push_supersets(tup, mask)
                if status == FULL:
                    found.append(tup)
                    if self.max_regions is not None and len(found) >= self.max_regions:
                        stats["truncated"] = True
                        break
                else:
                    stats["optimal_lowdim"] += 1
        stats["explore_seconds"] = time.perf_counter() - t0
        stats["visited"] = len(seen)
        if self.progress is not None:
            self.progress(len(found), len(queue))
        return sorted(found)
