"""Scaling and row clean-up that every candidate test relies on.

The explorer works on a *scaled* program in t ∈ [−1, 1]^p_free, where
θ = mid + half ⊙ t for the free parameters and fixed parameters (lb = ub) are
substituted.  Constraint rows are normalised to unit 2-norm in z, so one
absolute tolerance means the same thing on every row (ALGORITHMS.md (a)1, (e)).

Affine functions of t are stored as matrices with ``1 + p_free`` columns:
column 0 is the constant, columns 1: the coefficients of t.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from empc_cli.errors import BackendError

#: |A_i| / |[A_i, b_i, S_i]| below this makes a row a parameter-only row.
ZERO_ROW = 1e-12
#: Rows whose normalised data differ by less than this are duplicates.
DUPLICATE = 1e-9


@dataclass
class ScaledProgram:
    """The program in scaled parameters with merged, normalised rows.

    Attributes
    ----------
    H : (n, n) Hessian (unchanged).
    Q : (n, 1+pf) linear cost q(t) = Q[:, 0] + Q[:, 1:] t.
    A : (m, n) unit-norm constraint rows (after merging).
    W : (m, 1+pf) right-hand sides w(t); row i reads A_i z ≤ w_i(t).
    eq : (m,) bool, equality rows.
    groups : per merged row, the tuple of original row indices it stands for
        (first entry is the representative, ``scale`` its norm ‖A_r‖).
    scale : (m,) norm of the representative original row (to un-scale λ).
    TG, Tg : Θ in t as unit rows TG t ≤ Tg; the first ``2 pf`` rows are the box.
    free : indices of the free parameters; ``mid``, ``half`` (p,) the scaling.
    infeasible : True when some parameter-only row fails for every θ.
    """

    H: np.ndarray
    Q: np.ndarray
    A: np.ndarray
    W: np.ndarray
    eq: np.ndarray
    groups: list
    scale: np.ndarray
    TG: np.ndarray
    Tg: np.ndarray
    free: np.ndarray
    mid: np.ndarray
    half: np.ndarray
    infeasible: bool = False

    @property
    def n(self) -> int:
        return self.H.shape[0]

    @property
    def m(self) -> int:
        return self.A.shape[0]

    @property
    def pf(self) -> int:
        return self.free.shape[0]

    def to_t(self, theta: np.ndarray) -> np.ndarray:
        """Scaled coordinates of an original parameter vector."""
        return (theta[self.free] - self.mid[self.free]) / self.half[self.free]

    def to_theta(self, t: np.ndarray) -> np.ndarray:
        """Original parameter vector of scaled coordinates (fixed entries = mid)."""
        theta = self.mid.copy()
        theta[self.free] += self.half[self.free] * t
        return theta


def _unit_rows(G: np.ndarray, g: np.ndarray, tol: float):
    """Normalise rows; settle zero rows by their constant.

    Returns (G, g, ok): ``ok`` is False when a zero row has a constant < −tol
    (that system is empty whatever t is).
    """
    nrm = np.linalg.norm(G, axis=1)
    zero = nrm <= ZERO_ROW * np.maximum(1.0, np.abs(g))
    ok = not np.any(g[zero] < -tol)
    keep = ~zero
    return G[keep] / nrm[keep, None], g[keep] / nrm[keep], ok


def scale_program(program, tol_abs: float = 1e-8) -> ScaledProgram:
    """Scale θ to [−1, 1], substitute fixed parameters, clean the rows.

    Zero rows (A_i ≈ 0) become parameter constraints or are settled by their
    constant; duplicate rows (equal after normalisation, including positive
    multiples) are merged and remembered in ``groups``.

    Raises
    ------
    BackendError
        An equality row with no z part that still depends on θ (it would make
        Θ lower-dimensional: eliminate a parameter instead).
    """
    lb = np.asarray(program.theta_lb, float)
    ub = np.asarray(program.theta_ub, float)
    mid = 0.5 * (lb + ub)
    half = 0.5 * (ub - lb)
    free = np.flatnonzero(half > 1e-12 * np.maximum(1.0, np.abs(mid)))
    isfree = np.zeros(lb.size, bool)
    isfree[free] = True
    half = np.where(isfree, half, 0.0)
    D = half[free]

    H = np.array(program.H, float)
    # q(t) = F θ + c with θ = mid + D t on the free block.
    Q = np.column_stack([program.F @ mid + program.c, program.F[:, free] * D])
    Araw = np.array(program.A, float)
    Wraw = np.column_stack([program.b + program.S @ mid, program.S[:, free] * D])
    eqraw = np.asarray(program.eq, bool)

    infeasible = False
    extra_G, extra_g = [], []
    # Θ rows other than the box: CRa θ ≤ CRb in t.
    CRa = np.asarray(program.CRa, float)
    CRb = np.asarray(program.CRb, float)
    if CRa.shape[0]:
        G = CRa[:, free] * D
        g = CRb - CRa @ mid
        G, g, ok = _unit_rows(G, g, tol_abs)
        infeasible |= not ok
        # Rows implied by the box (the box rows of CRa themselves) go now.
        box_red = np.abs(G).sum(axis=1) <= g + 1e-12
        extra_G.append(G[~box_red])
        extra_g.append(g[~box_red])

    anorm = np.linalg.norm(Araw, axis=1)
    full = np.linalg.norm(np.column_stack([Araw, Wraw]), axis=1)
    zero = anorm <= ZERO_ROW * np.maximum(full, 1e-300)
    for i in np.flatnonzero(zero):
        # 0 ≤ w_i(t): a parameter constraint −W_i[1:] t ≤ W_i[0].
        if eqraw[i]:
            if np.linalg.norm(Wraw[i, 1:]) <= ZERO_ROW * max(1.0, abs(Wraw[i, 0])):
                infeasible |= abs(Wraw[i, 0]) > tol_abs
                continue
            raise BackendError(
                f"constraint row {i} is an equality without z terms that depends on θ; "
                "it makes the parameter set lower-dimensional — eliminate a parameter instead"
            )
        G, g, ok = _unit_rows(-Wraw[i : i + 1, 1:], Wraw[i : i + 1, 0], tol_abs)
        infeasible |= not ok
        extra_G.append(G)
        extra_g.append(g)

    idx = np.flatnonzero(~zero)
    An = Araw[idx] / anorm[idx, None]
    Wn = Wraw[idx] / anorm[idx, None]
    eqn = eqraw[idx]
    data = np.column_stack([An, Wn])
    # Equalities have no orientation: compare them with both signs.
    groups, keep = [], []
    assigned = np.full(idx.size, -1)
    order = np.concatenate([np.flatnonzero(eqn), np.flatnonzero(~eqn)])  # equalities absorb first
    # Rows within DUPLICATE of each other (max-abs) project within ‖v‖₁·DUPLICATE on any v: only
    # rows whose projections are that close are compared entry by entry (usually none).
    v = np.linspace(1.0, 2.0, data.shape[1])
    proj = data @ v
    reach = DUPLICATE * float(v.sum()) * (1 + 1e-6) + 1e-13 * float(np.abs(proj).max(initial=0.0))
    sorted_proj = np.sort(proj)
    by_proj = np.argsort(proj)

    def near(value):
        return by_proj[np.searchsorted(sorted_proj, value - reach):np.searchsorted(sorted_proj, value + reach, "right")]

    # a row whose projection is near no other row's (nor, for an equality, the negated projections) is alone
    width = np.searchsorted(sorted_proj, proj + reach, "right") - np.searchsorted(sorted_proj, proj - reach)
    width_neg = np.searchsorted(sorted_proj, -proj + reach, "right") - np.searchsorted(sorted_proj, -proj - reach)
    alone = (width == 1) & (~eqn | (width_neg == 0))
    for pos in order:
        if assigned[pos] >= 0:
            continue
        assigned[pos] = len(keep)
        if alone[pos]:
            keep.append(pos)
            groups.append((int(idx[pos]),))
            continue
        cand = near(proj[pos])
        if eqn[pos]:
            cand = np.concatenate([cand, near(-proj[pos])])
        diff = np.abs(data[cand] - data[pos]).max(axis=1) <= DUPLICATE
        if eqn[pos]:
            diff |= np.abs(data[cand] + data[pos]).max(axis=1) <= DUPLICATE
        # An equality duplicate of an inequality makes the group an equality;
        # handled because equalities come first in `order`.
        members = sorted(set(int(j) for j in cand[diff & (assigned[cand] < 0)]))
        for j in members:
            assigned[j] = len(keep)
        keep.append(pos)
        groups.append(tuple(sorted(int(idx[j]) for j in [pos] + members)))
    # The group's first row (lowest index of its kind) represents it; rows
    # are ordered by representative so results do not depend on merging order.
    groups = [(int(idx[k]),) + tuple(sorted(set(g) - {int(idx[k])})) for k, g in zip(keep, groups)]
    perm = sorted(range(len(keep)), key=lambda i: groups[i][0])
    keep = [keep[i] for i in perm]
    groups = [groups[i] for i in perm]
    n = H.shape[0]
    A = An[keep] if keep else np.zeros((0, n))
    W = Wn[keep] if keep else np.zeros((0, 1 + free.size))
    eq = eqn[keep] if keep else np.zeros(0, bool)
    scale = anorm[idx[keep]] if keep else np.zeros(0)

    pf = free.size
    box_G = np.vstack([np.eye(pf), -np.eye(pf)])
    box_g = np.ones(2 * pf)
    TG = np.vstack([box_G] + extra_G) if extra_G else box_G
    Tg = np.concatenate([box_g] + extra_g) if extra_g else box_g
    return ScaledProgram(H, Q, A, W, eq, groups, scale, TG, Tg, free, mid, half, infeasible)
