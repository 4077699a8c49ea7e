"""Named mpQP test problems (ALGORITHMS.md (f)) with the facts known about them.

Each builder returns a :class:`Case`: the :class:`~empc_cli.program.MPQP` plus
what a correct backend must reproduce (region counts, hand-derived laws,
whether brute-force enumeration is cheap).  Problems are written as
A z ≤ b + S θ; F = c = 0 unless given.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from empc_cli.program import MPQP


@dataclass
class Case:
    """A conformance problem.

    Attributes
    ----------
    name : identifier used in test ids.
    program : the mpQP.
    n_regions : exact number of full-dimensional regions, when known.
    laws : hand-derived facts ``[(θ, z*, J*)]`` (J* may be None).
    brute : enumerate every active set |A| ≤ n_z and compare (m ≤ 12).
    singular : H is only positive semidefinite (compare costs, not z).
    samples : number of uniform samples for the sampled checks.
    """

    name: str
    program: MPQP
    n_regions: int | None = None
    laws: list = field(default_factory=list)
    brute: bool = False
    singular: bool = False
    samples: int = 2000


A1_H = np.array([[1.5064, 0.4838], [0.4838, 1.5258]])
A1_F = np.array([[9.6652, 5.2115], [7.0732, -7.0879]])
A1_A = np.array([[1.0, 0], [-1, 0], [0, 1], [0, -1]])


def a1_bemporad02() -> Case:
    """Baseline 2-variable, 2-parameter mpQP of Bemporad et al. (PD README)."""
    P = MPQP.create(A1_H, A1_F, None, A1_A, 2 * np.ones(4), None, [-1.5, -1.5], [1.5, 1.5])
    # At θ = 0 nothing is active: z* = −H⁻¹Fθ = 0, J* = 0.
    return Case("a1_bemporad02", P, laws=[(np.zeros(2), np.zeros(2), 0.0)], brute=True)


def a2_ahmadi18() -> Case:
    """Full-dimensional regions next to sets that violate LICQ (4 rows of rank 3)."""
    A = np.array([[1, 0, -1, 0.5], [-1, 0, -1, 0.5], [0, 1, -1, 0.5], [0, -1, -1, 0.5]])
    S = np.array([[1, 0], [-1, 0], [0, -1], [1, 1]], float)
    P = MPQP.create(np.eye(4), None, None, A, -np.ones(4), S, [-2, -2], [2, 2])
    return Case("a2_ahmadi18", P, brute=True)


def a3_f2f_violated() -> Case:
    """Facet-to-facet property fails; 27 optimal sets, 12 full-dimensional."""
    A = np.array([[1, 0, -1], [-1, 0, -1], [0, 1, -1], [0, -1, -1], [0.75, 16 / 25, -1], [-0.75, -16 / 25, -1]])
    S = np.array([[1, 0], [-1, 0], [0, -1], [0, 1], [1, 0], [-1, 0]], float)
    P = MPQP.create(np.eye(3), None, None, A, -np.ones(6), S, [-1.5, -1.5], [1.5, 1.5])
    return Case("a3_f2f_violated", P, n_regions=12, brute=True)


def a4_lowdim_scs() -> Case:
    """Regions connected only through lower-dimensional (non-SCS) sets; p = 1."""
    A = np.array([[0, -1], [-1, 0], [0, -1], [1, 1], [-1, 0]], float)
    b = np.array([0, 0, -1, 3, -1], float)
    S = np.array([[-0.5], [-0.5], [0], [0], [0]])
    P = MPQP.create(np.eye(2), None, None, A, b, S, [1.0], [5.0])
    return Case("a4_lowdim_scs", P, brute=True)


def a5_dup_rows() -> Case:
    """a1 plus a repeated row, twice that row and 0·z ≤ 1 + θ₁ (Θ: θ₁ ≥ −1)."""
    A = np.vstack([A1_A, A1_A[0], 2 * A1_A[0], np.zeros(2)])
    b = np.array([2, 2, 2, 2, 2, 4, 1.0])
    S = np.zeros((7, 2))
    S[6, 0] = 1.0
    P = MPQP.create(A1_H, A1_F, None, A, b, S, [-1.5, -1.5], [1.5, 1.5])
    return Case("a5_dup_rows", P)


A6_FIXED = 0.5


def a6_fixed_equality(reduced: bool = False) -> Case:
    """a1 with θ₂ fixed (lb = ub) and the equality z₁ + z₂ = ½θ₁ + ½θ₂.

    ``reduced=True`` gives the same problem with θ₂ substituted (p = 1).
    """
    A = np.vstack([A1_A, [1.0, 1.0]])
    b = 2 * np.ones(5)
    b[4] = 0.0
    S = np.zeros((5, 2))
    S[4] = [0.5, 0.5]
    eq = [False] * 4 + [True]
    if reduced:
        P = MPQP.create(A1_H, A1_F[:, :1], A1_F[:, 1] * A6_FIXED, A, b + S[:, 1] * A6_FIXED, S[:, :1],
                        [-1.5], [1.5], eq=eq)
        return Case("a6_reduced", P, brute=True)
    P = MPQP.create(A1_H, A1_F, None, A, b, S, [-1.5, A6_FIXED], [1.5, A6_FIXED], eq=eq)
    return Case("a6_fixed_equality", P, brute=True)


def a7_random(seed: int = 7, nz: int = 5, rows: int = 6, p: int = 6) -> Case:
    """Seeded random mpQP with two-sided rows −l ≤ A z − S θ ≤ u (after PD's generator).

    PD uses 20 two-sided rows; with p = 6 that gives tens of thousands of
    regions, so the conformance default is 6 rows (240 regions, m = 12, brute
    force still cheap).  The benchmark script runs larger sizes.
    """
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((nz, nz))
    H = M @ M.T + 0.5 * np.eye(nz)
    F = rng.standard_normal((nz, p))
    c = rng.standard_normal(nz)
    A = rng.standard_normal((rows, nz))
    S = rng.standard_normal((rows, p))
    upper = 1.0 + rng.random(rows)
    lower = 1.0 + rng.random(rows)
    P = MPQP.create(H, F, c, np.vstack([A, -A]), np.concatenate([upper, lower]), np.vstack([S, -S]),
                    -np.ones(p), np.ones(p))
    return Case(f"a7_random_s{seed}", P, samples=1500, brute=2 * rows <= 12)


def a8_singular() -> Case:
    """PSD Hessian (PPOPT #19 style): H = diag(.2, 0, 0), linear cost on the zero block."""
    H = np.diag([0.2, 0.0, 0.0])
    F = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, -1.0]])
    c = np.array([0.0, 0.1, 0.3])
    A = np.vstack([np.eye(3), -np.eye(3), [[1.0, 1.0, 1.0]]])
    b = np.concatenate([np.ones(6), [1.0]])
    S = np.zeros((7, 2))
    S[6] = [0.5, 0.0]
    P = MPQP.create(H, F, c, A, b, S, [-1, -1], [1, 1])
    return Case("a8_singular", P, brute=True, singular=True, samples=400)


def scalar_clip() -> Case:
    """min ½z² − θz s.t. z ≤ 1, θ ∈ [−2, 2]: z = θ (θ ≤ 1), z = 1 (θ ≥ 1).

    J* = −½θ² on θ ≤ 1 and ½ − θ on θ ≥ 1.
    """
    P = MPQP.create([[1.0]], [[-1.0]], None, [[1.0]], [1.0], None, [-2.0], [2.0])
    laws = [(np.array([t]), np.array([min(t, 1.0)]), (-0.5 * t * t if t <= 1 else 0.5 - t))
            for t in (-2.0, -0.5, 0.3, 0.99, 1.01, 1.7, 2.0)]
    return Case("scalar_clip", P, n_regions=2, laws=laws, brute=True)


def double_integrator(N: int = 3) -> Case:
    """Condensed MPC of a double integrator, |u| ≤ 1, |x_k| ≤ 5, θ = x₀ ∈ [−5, 5]²."""
    Ad = np.array([[1.0, 1.0], [0.0, 1.0]])
    Bd = np.array([[0.5], [1.0]])
    Q, R = np.eye(2), 0.1 * np.eye(1)
    # x_k = Φ_k x0 + Γ_k U  for k = 1..N.
    Phi = [np.linalg.matrix_power(Ad, k) for k in range(1, N + 1)]
    Gam = []
    for k in range(1, N + 1):
        row = np.zeros((2, N))
        for j in range(k):
            row[:, j:j + 1] = np.linalg.matrix_power(Ad, k - 1 - j) @ Bd
        Gam.append(row)
    H = 2 * R[0, 0] * np.eye(N)
    F = np.zeros((N, 2))
    Y = 2 * Q.copy()
    for Pk, Gk in zip(Phi, Gam):
        H += 2 * Gk.T @ Q @ Gk
        F += 2 * Gk.T @ Q @ Pk
        Y += 2 * Pk.T @ Q @ Pk
    Gs = np.vstack(Gam)
    Ps = np.vstack(Phi)
    A = np.vstack([np.eye(N), -np.eye(N), Gs, -Gs])
    b = np.concatenate([np.ones(2 * N), 5 * np.ones(4 * N)])
    S = np.vstack([np.zeros((2 * N, 2)), -Ps, Ps])
    P = MPQP.create(H, F, None, A, b, S, [-5, -5], [5, 5], Y=Y)
    return Case("double_integrator", P, samples=1500)


def all_cases() -> list:
    """Every named case, in a fixed order."""
    return [a1_bemporad02(), a2_ahmadi18(), a3_f2f_violated(), a4_lowdim_scs(), a5_dup_rows(),
            a6_fixed_equality(), a6_fixed_equality(reduced=True), a7_random(), a8_singular(),
            scalar_clip(), double_integrator()]
