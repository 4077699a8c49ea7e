"""The LP oracle: the true mpLP at one θ, solved with HiGHS.

:class:`LPOracle` loads ``min (Fθ + c)'z  s.t.  A z ≤ b + Sθ`` (equality rows
as ``lo = up``) once and, for each θ, only changes the costs and the row
bounds, so every solve is a warm-started dual simplex.  Tolerances are set
tight (1e-10) because the values it returns are the reference that the
regularised law is checked against to 1e-9 relative.

:func:`recession_test` decides whether the LP can be unbounded: the recession
directions ``{d : A_in d ≤ 0, A_eq d = 0}`` do not depend on θ.
"""

from __future__ import annotations

import highspy
import numpy as np

from empc_cli.highs import load_dense, new_highs  # silent HiGHS construction, shared with the core

INF = highspy.kHighsInf

OPTIMAL, INFEASIBLE, UNBOUNDED, FAILED = "optimal", "infeasible", "unbounded", "failed"

#: HiGHS primal/dual feasibility tolerances of the reference LPs.
LP_TOL = 1e-10


def _load(h, cost, lo, up, A, rlo, rup):
    """Load ``min cost'x  s.t. rlo ≤ A x ≤ rup, lo ≤ x ≤ up`` (A dense, row-wise)."""
    load_dense(h, cost, lo, up, A, rlo, rup)


def _configure(h):
    h.setOptionValue("presolve", "off")  # clear infeasible / unbounded statuses
    h.setOptionValue("primal_feasibility_tolerance", LP_TOL)
    h.setOptionValue("dual_feasibility_tolerance", LP_TOL)


class LPOracle:
    """The LP of ``program`` (an :class:`~empc_cli.program.MPLP`) at any θ."""

    def __init__(self, program):
        self.P = program
        self.h = new_highs()
        _configure(self.h)
        n, m = program.n_z, program.n_constraints
        self.n, self.m = n, m
        self.cols = np.arange(n, dtype=np.int32)
        self.rows = np.arange(m, dtype=np.int32)
        self.eq = np.asarray(program.eq, bool)
        A = np.asarray(program.A, float) if m else np.zeros((0, n))
        w = np.asarray(program.b, float)
        _load(self.h, program.c, np.full(n, -INF), np.full(n, INF), A,
              np.where(self.eq, w, -INF), w)
        self.count = 0

    def solve(self, theta: np.ndarray):
        """(status, J, z): J is the full LP cost q(θ)'z + ½θ'Yθ + d'θ + r (None unless optimal)."""
        P, h = self.P, self.h
        theta = np.asarray(theta, float)
        q = P.F @ theta + P.c
        w = P.b + P.S @ theta
        h.changeColsCost(self.n, self.cols, q)
        if self.m:
            h.changeRowsBounds(self.m, self.rows, np.where(self.eq, w, -INF), w)
        self.count += 1
        h.run()
        st = h.getModelStatus()
        if st == highspy.HighsModelStatus.kOptimal:
            z = np.array(h.getSolution().col_value)
            return OPTIMAL, P.objective(z, theta), z
        if st == highspy.HighsModelStatus.kInfeasible:
            return INFEASIBLE, None, None
        if st == highspy.HighsModelStatus.kUnbounded:
            return UNBOUNDED, None, None
        if st == highspy.HighsModelStatus.kUnboundedOrInfeasible:
            # Decide with a zero cost: feasible ⇒ the LP itself was unbounded.
            h.changeColsCost(self.n, self.cols, np.zeros(self.n))
            h.clearSolver()
            h.run()
            st2 = h.getModelStatus()
            h.clearSolver()
            if st2 == highspy.HighsModelStatus.kOptimal:
                return UNBOUNDED, None, None
            if st2 == highspy.HighsModelStatus.kInfeasible:
                return INFEASIBLE, None, None
        h.clearSolver()  # do not warm-start the next θ from a failed state
        return FAILED, None, None


def recession_test(program):
    """Directions along which the feasible set of every θ is unbounded.

    Returns ``(cone_is_zero, descent)``: ``cone_is_zero`` is True when
    {d : A_in d ≤ 0, A_eq d = 0} = {0} (every nonempty P(θ) is bounded, so the
    LP is bounded for every θ); ``descent`` is min c'd over that cone ∩
    [−1, 1]^n with F'd = 0 — negative means the cost decreases without bound
    along d for *every* feasible θ.
    """
    P = program
    n, m = P.n_z, P.n_constraints
    eq = np.asarray(P.eq, bool)
    A = np.asarray(P.A, float) if m else np.zeros((0, n))
    nrm = np.linalg.norm(A, axis=1)
    A = A / np.where(nrm > 0, nrm, 1.0)[:, None]
    h = new_highs()
    _configure(h)
    lo, up = -np.ones(n), np.ones(n)
    rlo = np.where(eq, 0.0, -INF)
    rup = np.zeros(m)

    def lp(cost, Aextra=None):
        Am, rl, ru = A, rlo, rup
        if Aextra is not None and Aextra.shape[0]:
            Am = np.vstack([A, Aextra])
            rl = np.concatenate([rlo, np.zeros(Aextra.shape[0])])
            ru = np.concatenate([rup, np.zeros(Aextra.shape[0])])
        _load(h, cost, lo, up, Am.reshape(-1, n), rl, ru)
        h.run()
        if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
            return 0.0
        return float(h.getInfo().objective_function_value)

    zero = True
    for i in range(n):
        e = np.zeros(n)
        e[i] = 1.0
        if lp(e) < -1e-9 or lp(-e) < -1e-9:
            zero = False
            break
    if zero:
        return True, 0.0
    F = np.asarray(P.F, float)
    Fnz = F[:, np.abs(F).max(axis=0, initial=0.0) > 0]
    descent = lp(np.asarray(P.c, float), Fnz.T if Fnz.size else None)
    return False, descent


def feasible_parameter(program):
    """Some θ ∈ Θ at which the LP is feasible (one LP in (z, θ)), or None."""
    P = program
    n, p, m = P.n_z, P.n_theta, P.n_constraints
    eq = np.asarray(P.eq, bool)
    A = np.hstack([np.asarray(P.A, float).reshape(m, n), -np.asarray(P.S, float).reshape(m, p)])
    T = np.hstack([np.zeros((P.CRa.shape[0], n)), np.asarray(P.CRa, float)])
    M = np.vstack([A, T])
    rup = np.concatenate([P.b, P.CRb])
    rlo = np.concatenate([np.where(eq, P.b, -INF), np.full(P.CRa.shape[0], -INF)])
    lo = np.concatenate([np.full(n, -INF), P.theta_lb])
    up = np.concatenate([np.full(n, INF), P.theta_ub])
    h = new_highs()
    _configure(h)
    _load(h, np.zeros(n + p), lo, up, M, rlo, rup)
    h.run()
    if h.getModelStatus() != highspy.HighsModelStatus.kOptimal:
        return None
    return np.array(h.getSolution().col_value)[n:]
