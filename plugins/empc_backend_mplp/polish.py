"""Recompute each region's law without the 1/ε rounding of the regularised QP.

On an active set A the regularised optimiser is

    z(θ) = A_A⁺ w_A(θ) − P_N q(θ) / ε,     P_N = I − A_A⁺ A_A,

where A_A⁺ w_A is the least-norm solution of A_A z = w_A.  The mpQP backend
evaluates it in a form whose terms are O(‖q‖/ε) and cancel, so its K, k carry
errors ≈ 1e-16·‖q‖/ε — visible at the 1e-9 LP-optimality check, and growing
as ε is halved.  When q(θ) lies in the row space of A_A for every θ
(P_N F = 0 and P_N c = 0 — the LP dual with support A exists, which is the
case on every LP-optimal region), the law is exactly A_A⁺ w_A(θ), independent
of ε: we compute it from a QR factorisation of A_Aᵀ.  Otherwise the region is
left as it is (the LP check will then decide).
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import qr

#: Up to this size triangular systems are solved by substitution in numpy: OpenBLAS's threaded
#: trsm (behind scipy's solve_triangular) costs milliseconds per tiny call on a busy machine.
_SMALL = 64


def solve_triangular(R, B, trans="N", lower=False):
    """Solve R X = B (trans "N") or Rᵀ X = B (trans "T") for upper-triangular R (``lower`` must be False)."""
    assert not lower
    n = R.shape[0]
    if n > _SMALL:
        from scipy.linalg import solve_triangular as st

        return st(R, B, trans=trans, lower=False)
    B = np.asarray(B, float)
    X = np.array(B, dtype=float, copy=True)
    vec = X.ndim == 1
    if vec:
        X = X[:, None]
    if trans == "T":  # Rᵀ lower-triangular: forward substitution
        for i in range(n):
            if i:
                X[i] -= R[:i, i] @ X[:i]
            X[i] /= R[i, i]
    else:  # back substitution
        for i in range(n - 1, -1, -1):
            if i < n - 1:
                X[i] -= R[i, i + 1:] @ X[i + 1:]
            X[i] /= R[i, i]
    return X[:, 0] if vec else X

#: ‖P_N [F, c]‖_max below this (relative to the cost scale) counts as zero.
RANGE_TOL = 1e-9


def polished_law(program, active, cost_scale: float):
    """(K, k) of A_A⁺ w_A(θ), or None when q(θ) is not in the row space of A_A."""
    P = program
    act = np.asarray(active, dtype=int)
    n = P.n_z
    if act.size == 0:
        QF = np.column_stack([P.F, P.c])
        if np.abs(QF).max(initial=0.0) > RANGE_TOL * max(cost_scale, 1e-300):
            return None
        return np.zeros((n, P.n_theta)), np.zeros(n)
    AA = np.asarray(P.A)[act]
    Q, R = qr(AA.T, mode="economic")
    d = np.abs(np.diag(R))
    if d.size == 0 or d.min() <= 1e-12 * max(1.0, d.max()):
        return None  # rank-deficient active set: leave it to the mpQP law
    QF = np.column_stack([P.F, P.c])
    resid = QF - Q @ (Q.T @ QF)
    if np.abs(resid).max(initial=0.0) > RANGE_TOL * max(cost_scale, 1e-300):
        return None
    W = np.column_stack([np.asarray(P.S)[act], np.asarray(P.b)[act]])
    Z = Q @ solve_triangular(R, W, trans="T", lower=False)
    return Z[:, :-1], Z[:, -1]


def exact_rows(program, active, K, k, eps: float, cost_scale: float):
    """Candidate region rows (unit, in θ) computed without 1/ε amplification.

    Primal rows A_j z(θ) ≤ w_j(θ) of the inactive rows with the polished law,
    and the sign rows of λ(θ) = −M A_A (Fθ + c) − ε M w_A(θ), M = (A_A A_Aᵀ)⁻¹,
    for the active inequalities (LP parts below 1e-12·cost scale snapped to 0).
    """
    P = program
    act = np.asarray(active, dtype=int)
    m = P.n_constraints
    inact = np.setdiff1d(np.arange(m), act)
    A, S, b = np.asarray(P.A), np.asarray(P.S), np.asarray(P.b)
    G = [A[inact] @ K - S[inact]]
    g = [b[inact] - A[inact] @ k]
    ine = ~np.asarray(P.eq)[act]
    if act.size and ine.any():
        AA = A[act]
        Q, R = qr(AA.T, mode="economic")
        # M X = solve(R, solve(Rᵀ, X)).
        def M(X):
            return solve_triangular(R, solve_triangular(R, X, trans="T", lower=False), lower=False)

        lp = -M(AA @ np.column_stack([P.F, P.c]))
        lp[np.abs(lp) <= 1e-12 * max(cost_scale, 1e-300)] = 0.0
        lam = lp - eps * M(np.column_stack([S[act], b[act]]))  # λ = lam[:, :-1] θ + lam[:, -1]
        G.append(-lam[ine, :-1])
        g.append(lam[ine, -1])
    G = np.vstack(G)
    g = np.concatenate(g)
    nrm = np.linalg.norm(G, axis=1)
    keep = nrm > 1e-12
    return G[keep] / nrm[keep, None], g[keep] / nrm[keep]


def snap_rows(H, h, Gc, gc, tol: float = 1e-6):
    """Replace each row of H θ ≤ h by the exact candidate with the same normal and a nearby offset."""
    if Gc.shape[0] == 0:
        return H, h, 0
    H, h = H.copy(), h.copy()
    dots = H @ Gc.T
    count = 0
    for i in range(H.shape[0]):
        cand = np.flatnonzero((dots[i] >= 1.0 - 1e-9) & (np.abs(gc - h[i]) <= tol * max(1.0, abs(h[i]))))
        if cand.size:
            j = cand[np.argmin(np.abs(gc[cand] - h[i]))]
            H[i], h[i] = Gc[j], gc[j]
            count += 1
    return H, h, count


def rebuild_exact(program, regions, eps: float, cost_scale: float, min_radius: float):
    """Regions rebuilt from their active sets on the exact (unperturbed) data.

    Used after exploring a problem whose right-hand sides were perturbed to
    break primal degeneracy: the perturbation only decides *which* active sets
    are found; every law and every row here comes from the original program.
    Each region is {θ ∈ Θ : inactive rows primal feasible, λ_A(θ) ≥ 0} for
    the polished least-norm law, with redundant rows removed; regions whose
    exact Chebyshev radius is at most ``min_radius`` (the slivers the
    perturbation created at degenerate points), repeated active sets and
    repeated (region, law) pairs are dropped. Returns (regions, dropped count).
    """
    from empc_cli.overlaps import _irredundant
    from empc_cli.highs import DenseLP

    from empc_cli.program import CriticalRegion

    lp = DenseLP()
    out, seen, shapes, dropped = [], set(), set(), 0
    for reg in regions:
        key = tuple(reg.active)
        if key in seen:
            dropped += 1
            continue
        seen.add(key)
        law = polished_law(program, reg.active, cost_scale)
        if law is None:
            dropped += 1
            continue
        K, k = law
        G, g = exact_rows(program, reg.active, K, k, eps, cost_scale)
        G, g = np.vstack([G, program.CRa]), np.concatenate([g, program.CRb])
        centre, radius = lp.chebyshev(G, g)
        if radius <= min_radius:
            dropped += 1
            continue
        G, g = _irredundant(G, g)
        # primal degenerate sets: several active sets can give the same region and law
        sig = (np.round(np.column_stack([G, g]), 9).tobytes(), np.round(np.column_stack([K, k]), 9).tobytes())
        if sig in shapes:
            dropped += 1
            continue
        shapes.add(sig)
        centre, radius = lp.chebyshev(G, g)
        out.append(CriticalRegion(G, g, K, k, key, centre, radius, dict(reg.extra, polished=True, rebuilt=True)))
    return out, dropped
