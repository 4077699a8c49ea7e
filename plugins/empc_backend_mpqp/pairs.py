"""Which constraint rows can be active together somewhere in Θ (exclusion masks).

ALGORITHMS.md (a)1: a pair of rows that can never both be active rules out
every active set containing it — the O(1) form of Gupta et al.'s rule that
supersets of an infeasible set are infeasible.  A pair (i, j) is tested once,
when the explorer first wants to add j to a set holding i, by one small
feasibility problem in x = (t, z):

    A z − W₁ t ≤ w₀ + δ (all rows),  |A_r z − W_r(t)| ≤ δ (r ∈ {i, j} and the
    equalities),  t ∈ Θ relaxed by δ,

solved as a least-distance problem by DAQP (about 10 µs).  The same test with
one row gives *dead* rows, active nowhere in Θ.  The relaxation δ (1e-6,
relative to the row's data) is far above the explorer's tolerances, so a pair
is excluded only when it is clearly never co-active: any set containing it
is primal infeasible everywhere (EMPTY), and a swap through it would connect
two regions that cannot touch.

Structurally excluded pairs (the two sides of one bounded row, found without
any solve) are handled by the explorer itself.
"""

from __future__ import annotations

import daqp
import numpy as np

#: Relaxation of the co-activity test, relative to max(1, |row data|).
DELTA = 1e-6
_BIG = 1e30

UNKNOWN, POSSIBLE, IMPOSSIBLE = 0, 1, -1


class CoActivity:
    """Lazily computed, cached co-activity of constraint rows.

    Parameters
    ----------
    sp : :class:`~empc_backend_mpqp.preprocess.ScaledProgram`
    """

    def __init__(self, sp):
        self.sp = sp
        m, n, pf = sp.m, sp.n, sp.pf
        self.pf = pf
        extra = sp.TG.shape[0] - 2 * pf  # Θ rows beyond the box
        A = np.zeros((m + extra, pf + n))
        A[:m, :pf] = -sp.W[:, 1:]
        A[:m, pf:] = sp.A
        A[m:, :pf] = sp.TG[2 * pf:]
        self.A = np.ascontiguousarray(A)
        scale = np.maximum(1.0, np.abs(sp.W).max(axis=1)) if m else np.zeros(0)
        self.delta = DELTA * scale
        w0 = sp.W[:, 0]
        d_box = DELTA * np.ones(pf)
        self.bup = np.concatenate([1.0 + d_box, w0 + self.delta, sp.Tg[2 * pf:] + DELTA])
        self.blo = np.concatenate([-1.0 - d_box, np.full(m, -_BIG), np.full(extra, -_BIG)])
        eq = np.flatnonzero(sp.eq)
        self.blo[pf + eq] = w0[eq] - self.delta[eq]
        self.H = np.eye(pf + n)
        self.f = np.zeros(pf + n)
        self.settings = dict(primal_tol=1e-9, iter_limit=5000)
        self.state = np.zeros((m, m), np.int8)
        self.solves = 0
        self.highs_solves = 0
        self._h = None
        self._dead = None

    @property
    def dead(self) -> np.ndarray:
        """Inequality rows that can be active nowhere in Θ (bool per row), tested on first use."""
        if self._dead is None:
            dead = np.zeros(self.sp.m, bool)
            for j in np.flatnonzero(~self.sp.eq):
                dead[j] = not self._feasible((int(j),))
            self.state[dead, :] = IMPOSSIBLE
            self.state[:, dead] = IMPOSSIBLE
            self._dead = dead
        return self._dead

    @property
    def dead_known(self) -> bool:
        """Whether :attr:`dead` has been computed (the explorer's statistics do not force it)."""
        return self._dead is not None

    def _feasible(self, rows) -> bool:
        """Can all ``rows`` be active (within δ) at one t ∈ Θ?  Undecided counts as yes.

        DAQP answers first; since DAQP can call a degenerate system
        infeasible when it is not, a "never" is only believed once a HiGHS
        simplex solve of the same LP agrees (one model, only row bounds change).
        """
        blo = self.blo.copy()
        for r in rows:
            blo[self.pf + r] = self.sp.W[r, 0] - self.delta[r]
        self.solves += 1
        _, _, flag, _ = daqp.solve(self.H, self.f, self.A, self.bup, blo, **self.settings)
        if flag != -1:
            return True
        return self._highs_feasible(rows, blo)

    def _highs_feasible(self, rows, blo) -> bool:
        import highspy

        from empc_cli.highs import load_dense, new_highs

        pf = self.pf
        if self._h is None:
            self._h = new_highs()
            self._h.setOptionValue("presolve", "off")  # keep the warm start between the bound changes
            k = self.A.shape[1]
            lo = np.concatenate([-1.0 - DELTA * np.ones(pf), np.full(k - pf, -highspy.kHighsInf)])
            up = np.concatenate([1.0 + DELTA * np.ones(pf), np.full(k - pf, highspy.kHighsInf)])
            rlo = np.where(self.blo[pf:] <= -_BIG, -highspy.kHighsInf, self.blo[pf:])
            load_dense(self._h, np.zeros(k), lo, up, self.A, rlo, self.bup[pf:])
        h = self._h
        for r in rows:
            h.changeRowBounds(int(r), float(blo[pf + r]), float(self.bup[pf + r]))
        self.highs_solves += 1
        h.run()
        ok = h.getModelStatus() != highspy.HighsModelStatus.kInfeasible
        for r in rows:
            lo_r = self.blo[pf + r]
            h.changeRowBounds(int(r), -highspy.kHighsInf if lo_r <= -_BIG else float(lo_r), float(self.bup[pf + r]))
        return ok

    def mark_possible(self, rows) -> None:
        """Rows seen active together (an optimal set): no test needed for their pairs."""
        if len(rows) > 1:
            idx = np.asarray(rows, dtype=np.intp)
            self.state[np.ix_(idx, idx)] = POSSIBLE

    def allowed(self, cand: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """``cand`` (bool over all rows) narrowed to rows that can be co-active with every row of ``rows``.

        ``rows`` are inequality rows; unknown pairs are tested now (and cached).
        """
        ok = cand & ~self.dead
        if rows.size == 0:
            return ok
        st = self.state[:, rows]
        ok &= ~(st == IMPOSSIBLE).any(axis=1)
        unknown = (st == UNKNOWN) & ok[:, None]
        if unknown.any():
            for j, b in np.argwhere(unknown):
                if not ok[j]:  # already ruled out by an earlier pair
                    continue
                i = int(rows[b])
                v = POSSIBLE if self._feasible((i, int(j))) else IMPOSSIBLE
                self.state[i, j] = self.state[j, i] = v
                if v == IMPOSSIBLE:
                    ok[j] = False
        return ok
