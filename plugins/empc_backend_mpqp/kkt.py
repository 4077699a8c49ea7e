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

Neither forms an explicit inverse for the law: everything goes through
Cholesky or triangular solves.  Affine maps are matrices with column 0 the
constant.

Exploration speed (:class:`LDPEvaluator` only): :meth:`LDPEvaluator.node`
evaluates one LICQ set from scratch and keeps K_AA⁻¹ K_A· and K_AA⁻¹ (used
for these updates only, never for a law); :meth:`LDPEvaluator.add_children`,
:meth:`LDPEvaluator.remove_children` and :meth:`LDPEvaluator.swap_children`
then give the region rows of *all* neighbours A∪{j}, A∖{i} and A∖{i}∪{j} at
once by rank-one updates of that solve — no factorization per neighbour.
Only sets that turn out optimal are factorized again (to expand them), so
update errors never accumulate.

LAPACK is called through ``scipy.linalg.lapack`` (``dpotrf``/``dpotrs``):
these matrices are tiny, so wrapper overhead dominates; and OpenBLAS's
threaded ``trtrs`` (behind ``scipy.linalg.solve_triangular``) can take
milliseconds per call on a busy machine, so triangular solves go through
``numpy.linalg.solve`` instead.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import cho_solve
from scipy.linalg.lapack import dpotrf, dpotrs

#: Squared pivot below which rows count as linearly dependent (LICQ broken).
PIVOT = 1e-12

LICQ_FAIL = "licq"
NONUNIQUE = "nonunique"
OK = "ok"


def _chol(K: np.ndarray):
    """Lower Cholesky factor of K, or None if a squared pivot is < PIVOT·scale."""
    if not K.size:
        return np.zeros((0, 0))
    L, info = dpotrf(K, lower=1, clean=1)
    if info != 0:
        return None
    scale = max(1.0, float(K.diagonal().max()))
    if float(L.diagonal().min()) ** 2 < PIVOT * scale:
        return None
    return L


def _solve_lower(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """L⁻¹ B for lower-triangular L (see the module docstring for why not trtrs)."""
    return np.linalg.solve(L, B)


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
        M = _solve_lower(L, sp.A.T).T
        self.V = cho_solve((L, True), sp.Q)  # H⁻¹ q(t)
        self.LinvT = np.linalg.inv(L.T)  # z from u: one product per region (L is well conditioned, MAX_COND)
        D = sp.W + sp.A @ self.V  # d(t) = w(t) + A H⁻¹ q(t)
        nrm = np.linalg.norm(M, axis=1)
        self.nrm = nrm
        self.M = M / nrm[:, None]
        self.D = D / nrm[:, None]
        self.K = self.M @ self.M.T
        self.Kdiag = self.K.diagonal().copy()
        self.ineq = ~sp.eq
        self.ineq_idx = np.flatnonzero(self.ineq)

    def rows(self, act: np.ndarray):
        """Region rows G t ≤ g of candidate ``act`` (sorted int array).

        Returns
        -------
        (status, G, g, X) — ``X`` is K_AA⁻¹ d_A (needed for the law), or
        ``(LICQ_FAIL, None, None, None)``.
        """
        K, D = self.K, self.D
        if act.size:
            KA = K.take(act, axis=0)
            Lk = _chol(KA.take(act, axis=1))
            if Lk is None:
                return LICQ_FAIL, None, None, None
            X, _ = dpotrs(Lk, D.take(act, axis=0), lower=1)
            inact = np.ones(K.shape[0], bool)
            inact[act] = False
            mu = D[inact] - KA[:, inact].T @ X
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
        Z = self.LinvT @ u - self.V
        Lam = -X / self.nrm[act, None]
        return Z, Lam

    # ------------------------------------------------------- exploration
    def node(self, act: np.ndarray):
        """Affine data of LICQ set ``act`` for :meth:`add_children` / :meth:`remove_children`.

        Returns ``None`` when LICQ fails, else a dict with ``act``, ``X`` =
        K_AA⁻¹ d_A, ``Y`` = K_AA⁻¹ K_A· (|A| × m), ``P`` = K_AA⁻¹ and ``Phi``
        (m × (1+pf)): the affine functions that must be ≥ 0 in the region —
        λ_r = −X_r for active rows, μ_r for inactive ones (equality rows are
        never tested).
        """
        K, D = self.K, self.D
        k = act.size
        m, q = D.shape
        if k == 0:
            return dict(act=act, X=np.zeros((0, q)), Y=np.zeros((0, m)), P=np.zeros((0, 0)), Phi=D.copy())
        KA = K.take(act, axis=0)
        Lk = _chol(KA.take(act, axis=1))
        if Lk is None:
            return None
        sol, info = dpotrs(Lk, np.concatenate([D.take(act, axis=0), KA, np.eye(k)], axis=1), lower=1)
        X, Y, P = sol[:, :q], sol[:, q:q + m], sol[:, q + m:]
        Phi = D - KA.T @ X
        Phi[act] = -X
        return dict(act=act, X=X, Y=Y, P=P, Phi=Phi, KA=KA)

    def add_children(self, nd, J: np.ndarray):
        """Neighbours A∪{j}, j ∈ J (inactive inequality rows) of LICQ node ``nd``.

        Bordering: with y = K_AA⁻¹ K_Aj and s_j = K_jj − K_jA y (the last
        Cholesky pivot²), x_j = μ_j / s_j, X' = X − y x_j and μ'_k = μ_k −
        (K_kj − K_kA y) x_j.  Returns ``(s, Phi)``: ``s`` (|J|,) the pivots
        (−1 when |A| = n_z: LICQ fails by count, and ``Phi`` is None) and
        ``Phi`` (|J|, m, 1+pf), meaningful where s_j is not small.
        """
        act, Y, Phi = nd["act"], nd["Y"], nd["Phi"]
        K = self.K
        nJ = J.size
        if act.size >= self.sp.n:
            return np.full(nJ, -1.0), None
        y = Y[:, J]  # k × |J|
        if act.size:
            s = self.Kdiag[J] - (nd["KA"][:, J] * y).sum(axis=0)
            C = (nd["KA"].T @ y - K[:, J]).T  # −(K_·j − K_·A y), (|J|, m)
            C[:, act] = y.T
        else:
            s = self.Kdiag[J].copy()
            C = -K[J]
        sd = np.where(s < PIVOT, 1.0, s)
        psi = Phi[J] / sd[:, None]  # x_j = μ_j / s_j
        C[np.arange(nJ), J] = -1.0 - sd
        out = Phi[None, :, :] + C[:, :, None] * psi[:, None, :]
        return s, out

    def add_supports(self, nd, J: np.ndarray) -> np.ndarray:
        """Which rows of A take part in the linear dependence of A∪{j}, for each j ∈ J (LICQ failing).

        The dependence is M̂_j = Σ_i y_i M̂_i with y = K_AA⁻¹ K_Aj; in the unit
        z-rows of the program its coefficients are v = (y, −1) / ‖M_r‖, and a
        row takes part when |v_r| > 1e-9 ‖v‖ (the SVD rule of the explorer's
        ``_dependent_rows``; j itself always does).  Returns (|A|, |J|) bool.
        """
        act = nd["act"]
        V = nd["Y"][:, J] / self.nrm[act][:, None]
        vj = 1.0 / self.nrm[J]
        scale = np.sqrt((V * V).sum(axis=0) + vj * vj)
        return np.abs(V) > 1e-9 * scale

    def swap_children(self, nd, pos: np.ndarray, J: np.ndarray):
        """Neighbours A∖{act[i]}∪{j} for pairs (i, j) ∈ zip(pos, J) where M̂_j ∈ span(M̂_A).

        Such a swap keeps the span: M̂_A' = T M̂_A with T the identity whose
        row i is c = K_AA⁻¹ K_Aj, invertible iff c_i ≠ 0.  With ψ = μ_j / c_i
        and w = X + P_·i ψ: the multipliers are X'_l = w_l − c_l w_i / c_i
        (l ≠ i), X'_j = w_i / c_i; the slacks μ'_k = μ_k − (K_AA⁻¹ K_Ak)_i ψ
        and μ'_i = −ψ.  Returns ``(c_i, Phi)`` with ``Phi`` (|pos|, m, 1+pf);
        entries with small |c_i| are not meaningful (the swap is nearly
        dependent: the caller decides it afresh).
        """
        act, X, Y, P, Phi = nd["act"], nd["X"], nd["Y"], nd["P"], nd["Phi"]
        q = pos.size
        ar = np.arange(q)
        c = Y[:, J].T  # (q, k)
        ci = c[ar, pos]
        cs = np.where(np.abs(ci) < PIVOT, 1.0, ci)
        psi = Phi[J] / cs[:, None]
        w = X[None, :, :] + P[:, pos].T[:, :, None] * psi[:, None, :]  # (q, k, 1+pf)
        wi = w[ar, pos] / cs[:, None]
        Xn = w - c[:, :, None] * wi[:, None, :]
        Xn[ar, pos] = wi
        out = Phi[None, :, :] - Y[pos][:, :, None] * psi[:, None, :]
        out[:, act] = -Xn
        out[ar, act[pos]] = -psi
        out[ar, J] = -wi
        return ci, out

    def remove_children(self, nd, pos: np.ndarray):
        """Neighbours A∖{act[i]}, i ∈ pos, of LICQ node ``nd`` (always LICQ).

        Downdating: with P = K_AA⁻¹ and ψ = X_i / P_ii, X'_r = X_r − P_ri ψ,
        μ'_k = μ_k + (K_AA⁻¹ K_Ak)_i ψ and the freed row's slack is μ'_i = ψ.
        Returns ``Phi`` (|pos|, m, 1+pf).
        """
        act, X, Y, P, Phi = nd["act"], nd["X"], nd["Y"], nd["P"], nd["Phi"]
        npos = pos.size
        C = Y[pos].copy()  # (|pos|, m)
        C[:, act] = P[:, pos].T
        rows = act[pos]
        Pii = P[pos, pos]
        C[np.arange(npos), rows] = 1.0 + Pii
        psi = X[pos] / Pii[:, None]
        return Phi[None, :, :] + C[:, :, None] * psi[:, None, :]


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
            zp = Y @ np.linalg.solve(Rk.T, sp.W[act])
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
            lam = -np.linalg.solve(Rk, Y.T @ (sp.H @ Z + sp.Q))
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
