"""Named mpLP test problems (ALGORITHMS.md (b), (f)) with the facts known about them.

Each builder returns an :class:`LPCase`: the :class:`~empc_cli.program.MPLP`
plus hand-derived facts.  Problems are written as A z ≤ b + S θ (F = 0).

* ``b1_dual_degenerate`` — PD's dual-degenerate LP (data in ALGORITHMS (f)).
* ``b2_primal_degenerate`` — constructed (seed 3): 4 variables, 12 rows,
  Θ = [−2.5, 2.5]².  Rows 0–7 are random rows with margins b ∈ [1, 2] and a
  θ-dependence S (0.3·N(0,1)).  B are the four rows active at the LP optimum
  of c = −A_Bᵀμ (μ > 0) at θ = 0; rows 8–9 are positive combinations of the B
  rows and rows 10–11 mixed-sign ones, each through the vertex v(θ) =
  A_B⁻¹(b_B + S_B θ) for *every* θ (b and S are the same combinations of
  b_B, S_B).  So wherever B's vertex is optimal, 6–8 rows are active at it in
  R⁴: primal degeneracy on a full-dimensional set of θ.
* ``b3_cone`` — PPOPT #74: max i+j+k s.t. pairwise sums ≤ m, 0 ≤ i, j, k ≤ n,
  θ = (n, m) ∈ [0, 10]²: J* = −min(3n, 1.5m), z* = min(n, m/2)·(1, 1, 1),
  two regions split by m = 2n.
* ``lp_1d`` — min z₁ + z₂ s.t. z₁ + z₂ ≥ θ, 0 ≤ z ≤ 3, θ ∈ [−1, 8]: dual
  degenerate for θ > 0.  J* = max(θ, 0); least-norm z* = 0 for θ ≤ 0 and
  (θ/2, θ/2) for 0 ≤ θ ≤ 6; infeasible for θ > 6.
* ``di_inf`` — double integrator x⁺ = [[1,1],[0,1]]x + [0.5; 1]u, |u_k| ≤ 1,
  ‖x_k‖∞ ≤ 5 (k = 1..N), cost Σ_{k=1}^{N} ‖x_k‖∞ + Σ_{k=0}^{N−1} |u_k|,
  condensed by hand with slacks: z = [u_0..u_{N−1}, t_1..t_N, s_0..s_{N−1}],
  θ = x₀ ∈ [−5, 5]² (rows in :func:`di_inf_rows`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from empc_cli.program import MPLP


@dataclass
class LPCase:
    """An mpLP conformance problem.

    ``n_regions``: exact region count of the least-norm partition, if known;
    ``laws``: ``[(θ, z*, J*)]`` hand-derived (z* the least-norm optimiser,
    None if only J* is known); ``samples``: uniform samples for sampled checks.
    """

    name: str
    program: MPLP
    n_regions: int | None = None
    laws: list = field(default_factory=list)
    samples: int = 5000


def b1_dual_degenerate() -> LPCase:
    """min −2z₁ − z₂; z₁+3z₂ ≤ 9−2θ₁+θ₂; 2z₁+z₂ ≤ 8+θ₁−2θ₂; z₁ ≤ 4+θ₁+θ₂; z ≥ 0; Θ = [−10, 10]²."""
    A = np.array([[1, 3], [2, 1], [1, 0], [-1, 0], [0, -1]], float)
    b = np.array([9, 8, 4, 0, 0], float)
    S = np.array([[-2, 1], [1, -2], [1, 1], [0, 0], [0, 0]], float)
    P = MPLP.create(None, [-2, -1], A, b, S, [-10, -10], [10, 10])
    # θ = 0: the cost is parallel to row 2 (2z₁ + z₂ ≤ 8), whose optimal face is
    # the segment from (2.6, 2.8) (row 0) to (4, 0) (row 2). J* = −8; the
    # least-norm point of the segment is the projection of 0 onto 2z₁+z₂ = 8,
    # (3.2, 1.6), which lies inside it.
    return LPCase("b1_dual_degenerate", P, laws=[(np.zeros(2), np.array([3.2, 1.6]), -8.0)])


def b2_primal_degenerate(seed: int = 3) -> LPCase:
    """Constructed primal-degenerate LP (module docstring)."""
    rng = np.random.default_rng(seed)
    A0 = rng.standard_normal((8, 4))
    b0 = 1.0 + rng.uniform(size=8)
    S0 = 0.3 * rng.standard_normal((8, 2))
    # The optimal vertex at θ = 0 for some cost; pick B as four rows whose
    # vertex is feasible, then c = −A_Bᵀμ makes it optimal.
    import itertools

    best = None
    for B in itertools.combinations(range(8), 4):
        AB = A0[list(B)]
        if abs(np.linalg.det(AB)) < 0.1:
            continue
        v = np.linalg.solve(AB, b0[list(B)])
        if np.all(A0 @ v <= b0 + 1e-9):
            best = list(B)
            break
    assert best is not None
    AB, bB, SB = A0[best], b0[best], S0[best]
    mu = 0.5 + rng.uniform(size=4)
    c = -AB.T @ mu
    L = np.vstack([0.5 + rng.uniform(size=(2, 4)), rng.standard_normal((2, 4))])
    L[2:, 0] = -np.abs(L[2:, 0]) - 0.2  # certainly mixed signs
    A = np.vstack([A0, L @ AB])
    b = np.concatenate([b0, L @ bB])
    S = np.vstack([S0, L @ SB])
    P = MPLP.create(None, c, A, b, S, [-2.5, -2.5], [2.5, 2.5])
    v0 = np.linalg.solve(AB, bB)
    return LPCase("b2_primal_degenerate", P, laws=[(np.zeros(2), v0, float(c @ v0))])


def b3_cone() -> LPCase:
    """max i+j+k, pairwise sums ≤ m, 0 ≤ i, j, k ≤ n; θ = (n, m) ∈ [0, 10]²."""
    A = np.array([[1, 1, 0], [1, 0, 1], [0, 1, 1], [1, 0, 0], [0, 1, 0], [0, 0, 1],
                  [-1, 0, 0], [0, -1, 0], [0, 0, -1]], float)
    S = np.zeros((9, 2))
    S[:3, 1] = 1.0
    S[3:6, 0] = 1.0
    P = MPLP.create(None, [-1, -1, -1], A, np.zeros(9), S, [0, 0], [10, 10], theta_names=("n", "m"))
    laws = []
    for n, m in [(2.0, 7.0), (4.0, 3.0), (1.0, 9.5), (9.0, 1.0), (5.0, 6.0)]:
        laws.append((np.array([n, m]), np.full(3, min(n, m / 2)), -min(3 * n, 1.5 * m)))
    return LPCase("b3_cone", P, n_regions=2, laws=laws)


def lp_1d() -> LPCase:
    """min z₁ + z₂ s.t. z₁ + z₂ ≥ θ, 0 ≤ z ≤ 3, θ ∈ [−1, 8]."""
    A = np.array([[-1, -1], [-1, 0], [0, -1], [1, 0], [0, 1]], float)
    b = np.array([0, 0, 0, 3, 3], float)
    S = np.array([[-1], [0], [0], [0], [0]], float)
    P = MPLP.create(None, [1, 1], A, b, S, [-1], [8])
    laws = [(np.array([t]), np.zeros(2) if t <= 0 else np.full(2, t / 2), max(t, 0.0))
            for t in (-1.0, -0.5, 0.25, 1.0, 3.0, 5.5, 6.0)]
    return LPCase("lp_1d", P, n_regions=2, laws=laws, samples=5000)


def di_inf_rows(N: int = 5):
    """(c, A, b, S) of the condensed ∞-norm double integrator (module docstring)."""
    Ad = np.array([[1.0, 1.0], [0.0, 1.0]])
    Bd = np.array([0.5, 1.0])
    nz = 3 * N
    iu = lambda k: k               # u_k, k = 0..N−1
    it = lambda k: N + k - 1       # t_k, k = 1..N
    isl = lambda k: 2 * N + k      # s_k, k = 0..N−1
    # x_k = Ak x0 + G_k u: predictions for k = 1..N.
    preds = []
    Ak, G = np.eye(2), np.zeros((2, N))
    for k in range(1, N + 1):
        G = Ad @ G
        G[:, k - 1] += Bd
        Ak = Ad @ Ak
        preds.append((k, Ak.copy(), G.copy()))
    A, b, S = [], [], []

    def row(a, rhs, s):
        A.append(a)
        b.append(rhs)
        S.append(s)

    for k in range(N):  # |u_k| ≤ 1
        for sg in (1.0, -1.0):
            a = np.zeros(nz)
            a[iu(k)] = sg
            row(a, 1.0, np.zeros(2))
    for k, Ak, G in preds:  # ±x_k,i ≤ 5  ⇔  ±G_i u ≤ 5 ∓ (Ak x0)_i
        for i in range(2):
            for sg in (1.0, -1.0):
                a = np.zeros(nz)
                a[:N] = sg * G[i]
                row(a, 5.0, -sg * Ak[i])
    for k, Ak, G in preds:  # ±x_k,i ≤ t_k
        for i in range(2):
            for sg in (1.0, -1.0):
                a = np.zeros(nz)
                a[:N] = sg * G[i]
                a[it(k)] = -1.0
                row(a, 0.0, -sg * Ak[i])
    for k in range(N):  # ±u_k ≤ s_k
        for sg in (1.0, -1.0):
            a = np.zeros(nz)
            a[iu(k)] = sg
            a[isl(k)] = -1.0
            row(a, 0.0, np.zeros(2))
    c = np.concatenate([np.zeros(N), np.ones(2 * N)])
    return c, np.array(A), np.array(b), np.array(S)


def di_inf(N: int = 5) -> LPCase:
    """∞-norm double integrator, horizon N, θ = x₀ ∈ [−5, 5]²."""
    c, A, b, S = di_inf_rows(N)
    names = tuple(f"u{k}" for k in range(N)) + tuple(f"t{k}" for k in range(1, N + 1)) + tuple(f"s{k}" for k in range(N))
    P = MPLP.create(None, c, A, b, S, [-5, -5], [5, 5], theta_names=("x1", "x2"), z_names=names)
    # At x0 = 0 nothing needs to move: z* = 0, J* = 0.
    return LPCase(f"di_inf_N{N}", P, laws=[(np.zeros(2), np.zeros(3 * N), 0.0)])


def all_cases(di_horizon: int = 5) -> list:
    return [b1_dual_degenerate(), b2_primal_degenerate(), b3_cone(), lp_1d(), di_inf(di_horizon)]
