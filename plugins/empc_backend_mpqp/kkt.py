"""Affine KKT pieces of one candidate active set.

For an active set A the optimiser z(t), the multipliers λ_A(t) and the slacks
μ_I(t) of the inactive rows are affine in t.  The critical region is
P_A = {t ∈ Θ : λ_A(t) ≥ 0 (inequalities only), μ_I(t) ≥ 0}.

Two evaluators compute them:

* :class:`LDPEvaluator` (H ≻ 0, ALGORITHMS.md (a)2): with H = LLᵀ and
  u = Lᵀz + L⁻¹q the problem is min ½‖u‖² s.t. M u ≤ d(t), M = A L⁻ᵀ.  With
  unit rows of M and K = M Mᵀ precomputed, one small Cholesky of K_AA gives
  λ_A = −K_AA⁻¹ d_A and μ_I = d_I − K_IA K_AA⁻¹ d_A.
* :class:`NullSpaceEvaluator` (H only positive semidefinite, or badly
  conditioned): QR of A_Aᵀ gives the null-space basis Z; if ZᵀHZ is not
  positive definite the optimiser on A is not unique and the caller explores
  supersets only (ALGORITHMS.md (a)6).

Neither forms an explicit inverse: everything goes through Cholesky or
triangular solves.  Affine maps are matrices with column 0 the constant.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import cho_solve, solve_triangular

#: Squared pivot below which rows count as linearly dependent (LICQ broken).
PIVOT = 1e-12

LICQ_FAIL = "licq"
NONUNIQUE = "nonunique"
OK = "ok"


def _chol(K: np.ndarray):
    """Lower Cholesky factor of K, or None if a squared pivot is < PIVOT·scale."""
    try:
        L = np.linalg.cholesky(K)
    except np.linalg.LinAlgError:
        return None
    scale = max(1.0, float(np.max(np.diag(K)))) if K.size else 1.0
    if K.size and float(np.min(np.diag(L))) ** 2 < PIVOT * scale:
        return None
    return L


class LDPEvaluator:
    """Candidate evaluation through the mpLDP transform (H ≻ 0).

    Parameters
    ----------
    sp : :class:`~empc_backend_mpqp.preprocess.ScaledProgram`
    L : lower Cholesky factor of ``sp.H``.
    """

    positive_definite = True

    def __init__(self, sp, L: np.ndarray):
        self.sp = sp
        self.L = L
        # M = A L⁻ᵀ  ⇔  Mᵀ = L⁻¹ Aᵀ.
        M = solve_triangular(L, sp.A.T, lower=True).T
        self.V = cho_solve((L, True), sp.Q)  # H⁻¹ q(t)
        D = sp.W + sp.A @ self.V  # d(t) = w(t) + A H⁻¹ q(t)
        nrm = np.linalg.norm(M, axis=1)
        self.nrm = nrm
        self.M = M / nrm[:, None]
        self.D = D / nrm[:, None]
        self.K = self.M @ self.M.T
        self.ineq = ~sp.eq

    def rows(self, act: np.ndarray):
        """Region rows G t ≤ g of candidate ``act`` (sorted int array).

        Returns
        -------
        (status, G, g, X) — ``X`` is K_AA⁻¹ d_A (needed for the law), or
        ``(LICQ_FAIL, None, None, None)``.
        """
        K, D = self.K, self.D
        if act.size:
            Lk = _chol(K[np.ix_(act, act)])
            if Lk is None:
                return LICQ_FAIL, None, None, None
            X = cho_solve((Lk, True), D[act])
            inact = np.ones(K.shape[0], bool)
            inact[act] = False
            mu = D[inact] - K[np.ix_(inact, act)] @ X
            lam_rows = self.ineq[act]
            # λ = −X ≥ 0  ⇔  X[1:] t ≤ −X[0];  μ ≥ 0  ⇔  −μ[1:] t ≤ μ[0].
            G = np.vstack([X[lam_rows, 1:], -mu[:, 1:]])
            g = np.concatenate([-X[lam_rows, 0], mu[:, 0]])
        else:
            X = np.zeros((0, D.shape[1]))
            G, g = -D[:, 1:], D[:, 0].copy()
        return OK, G, g, X

    def law(self, act: np.ndarray, X: np.ndarray):
        """z(t) and the multipliers of the merged rows, both affine in t.

        Returns (Z, Lam): Z is (n, 1+pf); Lam is (len(act), 1+pf), the
        multipliers of the unit rows A_i z ≤ w_i(t).
        """
        u = self.M[act].T @ X  # u = −M_Aᵀ λ̂ with λ̂ = −X
        Z = solve_triangular(self.L.T, u, lower=False) - self.V
        Lam = -X / self.nrm[act, None]
        return Z, Lam


class NullSpaceEvaluator:
    """Candidate evaluation by null-space QR (H positive semidefinite).

    Parameters
    ----------
    sp : :class:`~empc_backend_mpqp.preprocess.ScaledProgram`
    """

    positive_definite = False

    def __init__(self, sp):
        self.sp = sp
        self.hscale = max(1.0, float(np.abs(sp.H).max(initial=0.0)))
        self.ineq = ~sp.eq

    def _solve(self, act: np.ndarray):
        sp = self.sp
        n = sp.n
        AA = sp.A[act]
        k = act.size
        if k:
            Qf, R = np.linalg.qr(AA.T, mode="complete")
            Rk = R[:k, :k]
            if float(np.min(np.abs(np.diag(Rk)))) ** 2 < PIVOT:
                return LICQ_FAIL, None, None
            Y, Zb = Qf[:, :k], Qf[:, k:]
            zp = Y @ solve_triangular(Rk.T, sp.W[act], lower=True)
        else:
            Rk = None
            Y, Zb = np.zeros((n, 0)), np.eye(n)
            zp = np.zeros((n, sp.W.shape[1]))
        if Zb.shape[1]:
            Hr = Zb.T @ sp.H @ Zb
            Lr = _chol(Hr / self.hscale)
            if Lr is None:
                return NONUNIQUE, None, None
            w = -cho_solve((Lr, True), Zb.T @ (sp.H @ zp + sp.Q)) / self.hscale
            Z = zp + Zb @ w
        else:
            Z = zp
        if k:
            lam = -solve_triangular(Rk, Y.T @ (sp.H @ Z + sp.Q), lower=False)
        else:
            lam = np.zeros((0, Z.shape[1]))
        return OK, Z, lam

    def rows(self, act: np.ndarray):
        """Region rows G t ≤ g of candidate ``act``; see :meth:`LDPEvaluator.rows`.

        ``X`` returned here is the pair (Z, Lam) of the law.
        """
        sp = self.sp
        status, Z, lam = self._solve(act)
        if status != OK:
            return status, None, None, None
        inact = np.ones(sp.m, bool)
        inact[act] = False
        lam_rows = self.ineq[act]
        # A_I z(t) ≤ w_I(t)  ⇔  (A_I Z[1:] − W_I[1:]) t ≤ W_I[0] − A_I Z[0].
        P = sp.A[inact] @ Z - sp.W[inact]
        G = np.vstack([-lam[lam_rows, 1:], P[:, 1:]])
        g = np.concatenate([lam[lam_rows, 0], -P[:, 0]])
        return OK, G, g, (Z, lam)

    def law(self, act: np.ndarray, X):
        """(Z, Lam) as in :meth:`LDPEvaluator.law`."""
        return X
