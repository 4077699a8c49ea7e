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
* ``dup_rows`` — b1 with row 0 repeated, row 1 doubled (same half-space,
  scaled rows) and the parameter row 0·z ≤ 8 + θ₁ (tightens Θ to θ₁ ≥ −8):
  the same laws as b1.
* ``face_3d`` — min −(z₁+z₂+z₃) s.t. z₁+z₂+z₃ ≤ 3 + θ₁, 0 ≤ z_i ≤ u(θ) =
  1.5 + ½θ₂, and the implied z_i + z_j ≤ 2u(θ) (tight at the vertex u·1:
  primal degenerate there); Θ = [−1, 1]².  Dual degenerate: the whole 2-D
  face of the sum row is optimal where it is not cut by the bounds.
  J* = −min(3 + θ₁, 3u); least-norm z* = min(1 + θ₁/3, u)·(1, 1, 1); two
  regions split by θ₁ = 1.5 + 1.5θ₂.
* ``mpc1_2in`` — 1-norm MPC, two states and two inputs: x⁺ = [[1, 1], [0, 1]]x
  + [[0.5, 0.2], [1, −0.4]]u, |u_k,j| ≤ 1, ‖x_k‖∞ ≤ 5, cost Σ_{k=1}^{3} ‖x_k‖₁ +
  Σ_{k=0}^{2} ‖u_k‖₁ (one slack per component), θ = x₀ ∈ [−4, 4]².
* ``mpc1_track`` — 1-norm tracking with a free reference (p = 3): the double
  integrator, cost Σ_{k=1}^{2} |x_k,1 − r| + 0.1 Σ_{k=0}^{1} |u_k|, |u| ≤ 1,
  ‖x_k‖∞ ≤ 5, θ = (x₁, x₂, r) ∈ [−3, 3]³.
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


def dup_rows() -> LPCase:
    """b1 plus a repeated row, a doubled row and a parameter-only row (module docstring)."""
    base = b1_dual_degenerate().program
    A = np.vstack([base.A, base.A[0], 2.0 * base.A[1], np.zeros(2)])
    b = np.concatenate([base.b, [base.b[0], 2.0 * base.b[1], 8.0]])
    S = np.vstack([base.S, base.S[0], 2.0 * base.S[1], [1.0, 0.0]])
    P = MPLP.create(None, base.c, A, b, S, [-10, -10], [10, 10])
    return LPCase("dup_rows", P, laws=[(np.zeros(2), np.array([3.2, 1.6]), -8.0)])


def face_3d() -> LPCase:
    """A whole 2-D face optimal, primal degenerate at the bound vertex (module docstring)."""
    A, b, S = [[1, 1, 1]], [3.0], [[1.0, 0.0]]
    for i in range(3):
        e = np.eye(3)[i]
        A += [e, -e]
        b += [1.5, 0.0]
        S += [[0.0, 0.5], [0.0, 0.0]]
    for i, j in ((0, 1), (0, 2), (1, 2)):
        A.append(np.eye(3)[i] + np.eye(3)[j])
        b.append(3.0)
        S.append([0.0, 1.0])
    P = MPLP.create(None, [-1, -1, -1], np.array(A, float), np.array(b), np.array(S, float), [-1, -1], [1, 1])
    laws = []
    for t1, t2 in [(0.0, 0.0), (-0.8, 0.3), (0.9, -0.6), (1.0, -1.0), (0.5, 0.9), (-1.0, -1.0)]:
        u = 1.5 + 0.5 * t2
        v = min(1 + t1 / 3, u)
        laws.append((np.array([t1, t2]), np.full(3, v), -3 * v))
    return LPCase("face_3d", P, n_regions=2, laws=laws)


def mpc1_rows(Ad, Bd, N, umax, xmax, Q, R, C=None):
    """(c, A, b, S) of 1-norm MPC: Σ_{k=1}^{N} ‖Q(C x_k − r)‖₁ + Σ_{k=0}^{N−1} ‖R u_k‖₁, |u| ≤ umax, ‖x_k‖∞ ≤ xmax.

    z = [u_0..u_{N−1}, t (N·rows Q), s (N·rows R)], θ = x₀ (C None: no reference) or [x₀; r].
    """
    Ad, Bd, Q, R = (np.atleast_2d(np.asarray(M, float)) for M in (Ad, Bd, Q, R))
    nx, nu = Bd.shape
    nq, nr = Q.shape[0], R.shape[0]
    track = C is not None
    C = np.eye(nx) if C is None else np.atleast_2d(np.asarray(C, float))
    ny = C.shape[0]
    p = nx + (ny if track else 0)
    nz = N * (nu + nq + nr)
    iu = lambda k, j: k * nu + j
    it = lambda k, i: N * nu + (k - 1) * nq + i
    isl = lambda k, j: N * (nu + nq) + k * nr + j
    A, b, S = [], [], []

    def row(a, rhs, s):
        A.append(a)
        b.append(rhs)
        S.append(s)

    Ak, G = np.eye(nx), np.zeros((nx, N * nu))
    for k in range(N):  # |u_k,j| ≤ umax
        for j in range(nu):
            for sg in (1.0, -1.0):
                a = np.zeros(nz)
                a[iu(k, j)] = sg
                row(a, umax, np.zeros(p))
    for k in range(1, N + 1):
        G = Ad @ G
        G[:, (k - 1) * nu:k * nu] += Bd
        Ak = Ad @ Ak
        for i in range(nx):  # ±x_k,i ≤ xmax
            for sg in (1.0, -1.0):
                a = np.zeros(nz)
                a[:N * nu] = sg * G[i]
                row(a, xmax, np.r_[-sg * Ak[i], np.zeros(p - nx)])
        QC = Q @ C
        for i in range(nq):  # ±(Q(C x_k − r))_i ≤ t_k,i
            for sg in (1.0, -1.0):
                a = np.zeros(nz)
                a[:N * nu] = sg * (QC @ G)[i]
                a[it(k, i)] = -1.0
                row(a, 0.0, np.r_[-sg * (QC @ Ak)[i], sg * Q[i] if track else np.zeros(0)])
    for k in range(N):  # ±(R u_k)_j ≤ s_k,j
        for j in range(nr):
            for sg in (1.0, -1.0):
                a = np.zeros(nz)
                a[iu(k, 0):iu(k, 0) + nu] = sg * R[j]
                a[isl(k, j)] = -1.0
                row(a, 0.0, np.zeros(p))
    c = np.concatenate([np.zeros(N * nu), np.ones(N * (nq + nr))])
    return c, np.array(A), np.array(b), np.array(S)


def mpc1_2in() -> LPCase:
    """1-norm MPC with two inputs (module docstring)."""
    c, A, b, S = mpc1_rows([[1, 1], [0, 1]], [[0.5, 0.2], [1, -0.4]], 3, 1.0, 5.0, np.eye(2), np.eye(2))
    P = MPLP.create(None, c, A, b, S, [-4, -4], [4, 4], theta_names=("x1", "x2"))
    return LPCase("mpc1_2in", P, laws=[(np.zeros(2), np.zeros(P.n_z), 0.0)])


def mpc1_track() -> LPCase:
    """1-norm tracking of x₁ with a free reference, θ = (x₁, x₂, r) (module docstring)."""
    c, A, b, S = mpc1_rows([[1, 1], [0, 1]], [[0.5], [1]], 2, 1.0, 5.0, [[1.0]], [[0.1]], C=[[1.0, 0.0]])
    P = MPLP.create(None, c, A, b, S, [-3, -3, -3], [3, 3, 3], theta_names=("x1", "x2", "r"))
    return LPCase("mpc1_track", P, laws=[(np.zeros(3), np.zeros(P.n_z), 0.0)])


def all_cases(di_horizon: int = 5) -> list:
    return [b1_dual_degenerate(), b2_primal_degenerate(), b3_cone(), lp_1d(), di_inf(di_horizon), dup_rows(),
            face_3d(), mpc1_2in(), mpc1_track()]
