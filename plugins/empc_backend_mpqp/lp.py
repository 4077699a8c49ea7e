"""The small solvers the explorer and the region builder call: an LDP feasibility test and LPs.

* :class:`FeasibilityTest` decides, for unit rows G t ≤ g, whether the
  polyhedron is empty, lower-dimensional or full-dimensional.  It solves
  least-distance problems min ½‖t‖² s.t. G t ≤ g ± δ with DAQP
  (ALGORITHMS.md (a)3, (a)7: PD solves the candidate test as an LDP, and
  per-call overhead decides speed: ~5 µs on a reused DAQP workspace against
  ~300 µs for a HiGHS LP).  Anything DAQP does not settle cleanly goes to a
  HiGHS Chebyshev LP.
* :class:`LinearPrograms` keeps one reusable ``highspy.Highs`` object for the
  true LPs (Chebyshev fallbacks, redundancy tests with ``redundancy="highs"``,
  the feasibility LP in (z, θ)); :meth:`LinearPrograms.ball` solves the
  regions' Chebyshev LPs with DAQP first and accepts the answer only with a
  KKT certificate.
"""

from __future__ import annotations

import daqp
import highspy
import numpy as np

from empc_cli.ball import SETTINGS as BALL_SETTINGS, certified_ball  # the DAQP ball, shared with the mpLP backend
from empc_cli.highs import load_dense, new_highs  # silent HiGHS construction, shared with the core

INF = highspy.kHighsInf
_BIG = 1e30

EMPTY, LOWDIM, FULL = 0, 1, 2





class LinearPrograms:
    """Dense LPs on one reusable HiGHS instance (output switched off)."""

    def __init__(self):
        self._h = None
        self.count = 0
        self.daqp_lps = 0
        self.ball_fallbacks = 0
        self.lp_settings = dict(BALL_SETTINGS)

    @property
    def h(self):
        """The HiGHS instance, made on first use (most explorations need no true LP)."""
        if self._h is None:
            self._h = new_highs()
            self._h.setOptionValue("output_flag", False)
        return self._h

    def _pass(self, cost, lo, up, A, rlo, rup, maximize: bool):
        """Load the LP  opt cost'x  s.t. rlo ≤ A x ≤ rup, lo ≤ x ≤ up (A dense)."""
        load_dense(self.h, cost, lo, up, A, rlo, rup, maximize)

    def _run(self):
        self.count += 1
        self.h.run()
        st = self.h.getModelStatus()
        if st != highspy.HighsModelStatus.kOptimal:
            return None, None
        return self.h.getInfo().objective_function_value, np.array(self.h.getSolution().col_value)

    def chebyshev(self, G: np.ndarray, g: np.ndarray, cap: float = 1.0):
        """Largest ball in {x : G x ≤ g} (rows of any norm), radius ≤ cap.

        Returns (radius, centre); radius may be negative (the system is empty
        by that margin).  ``(None, None)`` if HiGHS fails.
        """
        m, p = G.shape
        nrm = np.linalg.norm(G, axis=1)
        A = np.column_stack([G, nrm])
        cost = np.zeros(p + 1)
        cost[-1] = 1.0
        lo = np.full(p + 1, -INF)
        up = np.full(p + 1, INF)
        up[-1] = cap
        # r is bounded below so the LP stays bounded even when G has no rows.
        lo[-1] = -1e6
        self._pass(cost, lo, up, A, np.full(m, -INF), g, maximize=True)
        obj, x = self._run()
        if obj is None:
            return None, None
        return float(obj), x[:p]

    def ball(self, G: np.ndarray, g: np.ndarray, cap: float = 1.0):
        """:meth:`chebyshev` by a DAQP LP (~30 µs instead of ~0.5 ms), HiGHS when DAQP's answer is not certified.

        DAQP solves the LP by proximal-point iterations; its answer is used
        only with a KKT certificate: primal feasible, multipliers of the right
        sign that reproduce the cost gradient, and a duality gap ≤ 1e-9.
        """
        self.daqp_lps += 1
        found = certified_ball(G, g, cap, self.lp_settings)
        if found is not None:
            return found
        self.ball_fallbacks += 1
        return self.chebyshev(G, g, cap=cap)

    def feasible_point(self, Aineq, bineq, Aeq, beq, Gt, gt, n: int):
        """max s s.t. Aineq x + s ≤ bineq, Aeq x = beq, Gt x + s ≤ gt, s ≤ 1.

        x = (z, t); returns (s, x) or (None, None).  s ≥ 0 means feasible.
        """
        rows = [np.column_stack([Aineq, np.ones(len(bineq))]),
                np.column_stack([Aeq, np.zeros(len(beq))]),
                np.column_stack([Gt, np.ones(len(gt))])]
        A = np.vstack(rows)
        rup = np.concatenate([bineq, beq, gt])
        rlo = np.concatenate([np.full(len(bineq), -INF), beq, np.full(len(gt), -INF)])
        ncol = A.shape[1]
        cost = np.zeros(ncol)
        cost[-1] = 1.0
        lo = np.full(ncol, -INF)
        up = np.full(ncol, INF)
        lo[-1], up[-1] = -1e6, 1.0
        self._pass(cost, lo, up, A, rlo, rup, maximize=True)
        obj, x = self._run()
        if obj is None:
            return None, None
        return float(obj), x[:-1]

    def max_linear(self, c: np.ndarray, G: np.ndarray, g: np.ndarray, cap: float) -> float:
        """max cᵀx s.t. G x ≤ g, cᵀx ≤ cap (``cap`` if HiGHS fails)."""
        A = np.vstack([G, c[None, :]])
        rup = np.concatenate([g, [cap]])
        p = c.size
        self._pass(c, np.full(p, -INF), np.full(p, INF), A, np.full(A.shape[0], -INF), rup, maximize=True)
        obj, _ = self._run()
        return cap if obj is None else float(obj)

    def nonredundant(self, G: np.ndarray, g: np.ndarray, check: np.ndarray, tol: float):
        """Indices among ``check`` of rows that are NOT redundant in G t ≤ g.

        Row i is redundant when max G_i t over the other remaining rows is
        ≤ g_i + tol.  Redundant rows are dropped as they are found (removing a
        redundant row never changes the set), so mutually redundant copies go
        one at a time.  One model is loaded and modified in place, so each test
        is a warm-started simplex solve.
        """
        m, p = G.shape
        if not len(check):
            return np.zeros(0, int)
        self._pass(np.zeros(p), np.full(p, -INF), np.full(p, INF), G, np.full(m, -INF), g, maximize=True)
        h = self.h
        cols = np.arange(p, dtype=np.int32)
        kept = []
        for i in check:
            h.changeColsCost(p, cols, G[i])
            # Relaxing the row by 1 keeps the LP bounded; the answer only
            # matters up to g_i + tol.
            h.changeRowBounds(int(i), -INF, float(g[i]) + 1.0)
            obj, _ = self._run()
            if obj is not None and obj <= g[i] + tol:
                h.changeRowBounds(int(i), -INF, INF)  # drop it for good
            else:
                h.changeRowBounds(int(i), -INF, float(g[i]))
                kept.append(int(i))
        return np.asarray(kept, int)


class FeasibilityTest:
    """Empty / lower-dimensional / full-dimensional test of unit rows G t ≤ g.

    Parameters
    ----------
    shrink : radius a ball must have for FULL (all rows tightened by it).
    slack : rows relaxed by this for the non-emptiness test.
    lps : :class:`LinearPrograms` used as fallback.
    """

    def __init__(self, shrink: float, slack: float, lps: LinearPrograms):
        self.shrink = shrink
        self.slack = slack
        self.lps = lps
        self.calls = 0
        self.fallbacks = 0
        # DAQP's primal tolerance must sit well below the shrink, otherwise a
        # "feasible" tightened system could still be lower-dimensional.
        self.settings = dict(primal_tol=min(1e-10, 1e-3 * shrink), iter_limit=2000)
        self._ws = {}

    def _workspace(self, rows: int, p: int):
        """(G buffer, g buffer, DAQP model, cold-start senses) holding at least ``rows`` rows.

        One DAQP workspace per dimension is reused for every test: the system
        is copied into fixed-size buffers, padded with the void rows 0·t ≤ 1
        (never active), and every solve starts cold, so the answer is the one
        ``daqp.solve`` gives on the unpadded rows.
        """
        ws = self._ws.get(p)
        if ws is None or ws[0].shape[0] < rows:
            cap = max(rows, 8)
            Gp, gp = np.zeros((cap, p)), np.ones(cap)
            model = daqp.Model()
            model.setup(np.eye(p), np.zeros(p), Gp, gp)
            model.settings = self.settings
            ws = self._ws[p] = (Gp, gp, model, np.zeros(cap, np.int32))
        return ws

    def test(self, G: np.ndarray, g: np.ndarray) -> int:
        """Classify {t : G t ≤ g}; rows must have unit norm, or be the void row 0·t ≤ 1.

        The relaxed system (g + slack) is tried first: most candidates are
        empty, and then one solve settles them; only non-empty ones pay the
        second (tightened, g − shrink) solve.
        """
        if G.shape[0] == 0:
            return FULL
        k, p = G.shape
        Gp, gp, model, cold = self._workspace(k, p)
        Gp[:k] = G
        Gp[k:] = 0.0
        gp[:k] = g + self.slack
        gp[k:] = 1.0
        self.calls += 1
        model.update(A=Gp, bupper=gp, sense=cold)
        flag = model.solve()[2]
        if flag == -1:
            return EMPTY
        if flag in (1, 2):
            gp[:k] = g - self.shrink
            self.calls += 1
            model.update(bupper=gp, sense=cold)
            flag = model.solve()[2]
            if flag in (1, 2):
                return FULL
            if flag == -1:
                return LOWDIM
        G = np.ascontiguousarray(G)
        # DAQP cycled or hit a limit: ask HiGHS for the Chebyshev radius.
        self.fallbacks += 1
        r, _ = self.lps.chebyshev(G, g, cap=1.0)
        if r is None:
            return EMPTY
        if r > self.shrink:
            return FULL
        return LOWDIM if r >= -self.slack else EMPTY
