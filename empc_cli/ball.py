"""Chebyshev balls by a DAQP LP, used only with a KKT certificate.

A HiGHS model costs about half a millisecond to pass and solve; DAQP solves
the same small LP in tens of microseconds, but by proximal-point iterations,
so its answer is taken only when it proves itself optimal: primal feasible,
multipliers of the right sign that reproduce the cost gradient, and a
duality gap of at most 1e-9.  Otherwise the caller solves the LP with HiGHS.
"""

from __future__ import annotations

from functools import lru_cache

import daqp
import numpy as np

_BIG = 1e30
#: DAQP settings for the ball LP (tight primal tolerance, proximal-point LP mode).
SETTINGS = dict(primal_tol=1e-10, eps_prox=1e-2, iter_limit=5000)
#: Proximal weight of the one retry when the first answer is not certified (degenerate optima).
RETRY_PROX = 1e-6
#: The radius is bounded below by −RADIUS_FLOOR so that the LP stays bounded when the set is empty.
RADIUS_FLOOR = 1e6


@lru_cache(maxsize=16)
def _zeros(k: int) -> np.ndarray:
    return np.zeros((k, k))


def certified_ball(G: np.ndarray, g: np.ndarray, cap: float = np.inf, settings: dict = SETTINGS):
    """``(radius, centre)`` of the largest ball in {x : G x ≤ g} (radius ≤ ``cap``), or None if not certified.

    Rows may have any norm (the ball is Euclidean).  The radius is negative
    when the set is empty (by that margin, down to −1e6).
    """
    m, p = G.shape
    nrm = np.linalg.norm(G, axis=1)
    A = np.empty((m, p + 1))
    A[:, 0] = nrm
    A[:, 1:] = G
    top = cap if np.isfinite(cap) else _BIG
    bup = np.concatenate([[top], g])
    blo = np.concatenate([[-RADIUS_FLOOR], np.full(m, -_BIG)])
    f = np.zeros(p + 1)
    f[0] = -1.0
    found = _certified(A, bup, blo, f, g, top, settings)
    if found is None and settings.get("eps_prox") != RETRY_PROX:
        # a degenerate optimum the proximal iterations left short of the certificate: once more, closer
        found = _certified(A, bup, blo, f, g, top, dict(settings, eps_prox=RETRY_PROX))
    return found


def _certified(A, bup, blo, f, g, top, settings):
    """One DAQP solve of the ball LP and its KKT certificate: ``(radius, centre)`` or None."""
    x, _, flag, info = daqp.solve(_zeros(A.shape[1]), f, A, bup, blo, **settings)
    if flag != 1:
        return None
    r = float(x[0])
    lam = np.asarray(info["lam"])
    slack = g - A @ x
    l0, lr = lam[0], lam[1:]  # multipliers of the bound on r, then of the rows
    grad = A.T @ lr + f  # stationarity: f + Aᵀλ_rows + λ_0 e_r = 0
    grad[0] += l0
    bound_gap = l0 * (top - r) if l0 > 0 else -l0 * (r + RADIUS_FLOOR)
    if (slack.min(initial=0.0) >= -1e-9 and lr.min(initial=0.0) >= -1e-12
            and np.abs(grad).max() <= 1e-9 and float(lr @ np.maximum(slack, 0.0)) + bound_gap <= 1e-9
            and r <= top + 1e-12):
        return r, x[1:]
    return None
