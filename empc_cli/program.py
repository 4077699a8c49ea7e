"""Canonical parametric programs: what backends see.

A backend never sees YAML or MPC concepts, only an :class:`MPQP`::

    J*(θ) = min_z  ½ z'Hz + (Fθ + c)'z  +  ½ θ'Yθ + d'θ + r
            s.t.   A z ≤ b + S θ          (rows with ``eq[i]`` are equalities)
                   θ ∈ Θ = {θ : CRa θ ≤ CRb},   theta_lb ≤ θ ≤ theta_ub ⊆ Θ-box

The θ-only terms (Y, d, r) do not change the optimiser but keep J*(θ) equal
to the MPC cost, so explicit costs can be compared with online solves.

``u0`` is the affine read-out of the control to apply from (z, θ)::

    u0 = Uz z + Ut θ + uc

(in Δu formulations z holds Δu and ``Ut`` picks u_prev out of θ). This is the
inverse half of the condensing reduction: it remembers θ's layout and which
entries of z form u₀.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .arrays import as_matrix, as_vector, freeze
from .errors import DimensionError


@dataclass(frozen=True)
class AffineMap:
    """``u0 = Uz z + Ut θ + uc`` — the applied input read out of (z, θ)."""

    Uz: np.ndarray
    Ut: np.ndarray
    uc: np.ndarray

    @classmethod
    def create(cls, Uz, Ut, uc) -> "AffineMap":
        Uz = as_matrix(Uz, name="Uz")
        Ut = as_matrix(Ut, rows=Uz.shape[0], name="Ut")
        uc = as_vector(uc, Uz.shape[0], name="uc")
        return cls(freeze(Uz), freeze(Ut), freeze(uc))

    def __call__(self, z: np.ndarray, theta: np.ndarray) -> np.ndarray:
        return self.Uz @ z + self.Ut @ theta + self.uc


@dataclass(frozen=True)
class MPQP:
    """Multi-parametric QP (see module docstring for the formula).

    Attributes
    ----------
    H : (n_z, n_z) symmetric positive semidefinite Hessian.
    F : (n_z, p) parameter-dependent linear cost; ``c`` (n_z,) constant part.
    A, b, S : constraint rows ``A z ≤ b + S θ``, shapes (m, n_z), (m,), (m, p).
    eq : (m,) bool, rows that hold with equality.
    CRa, CRb : the parameter set Θ, including the box rows.
    theta_lb, theta_ub : the finite parameter box (always part of Θ).
    Y, d, r : θ-only cost terms ½θ'Yθ + d'θ + r.
    theta_names, z_names, input_names : labels, in order.
    u0 : :class:`AffineMap` reading the applied input out of (z, θ).
    """

    H: np.ndarray
    F: np.ndarray
    c: np.ndarray
    A: np.ndarray
    b: np.ndarray
    S: np.ndarray
    eq: np.ndarray
    CRa: np.ndarray
    CRb: np.ndarray
    theta_lb: np.ndarray
    theta_ub: np.ndarray
    Y: np.ndarray
    d: np.ndarray
    r: float
    theta_names: tuple
    z_names: tuple
    input_names: tuple
    u0: AffineMap

    kind = "mpqp"

    @classmethod
    def create(
        cls,
        H,
        F,
        c,
        A,
        b,
        S,
        theta_lb,
        theta_ub,
        *,
        eq=None,
        CRa=None,
        CRb=None,
        Y=None,
        d=None,
        r: float = 0.0,
        theta_names=None,
        z_names=None,
        input_names=None,
        u0: AffineMap | None = None,
    ) -> "MPQP":
        """Build and shape-check an MPQP.

        ``CRa``/``CRb`` are *extra* parameter constraints; the box rows
        ``±θ ≤ ±bounds`` are always added first. ``u0`` defaults to the whole z.
        """
        H = as_matrix(H, name="H")
        nz = H.shape[0]
        H = as_matrix(H, nz, nz, name="H")
        if not np.allclose(H, H.T, atol=1e-10 * max(1.0, np.abs(H).max(initial=0.0))):
            raise DimensionError("H: must be symmetric")
        H = 0.5 * (H + H.T)
        lb = as_vector(theta_lb, name="theta_lb")
        p = lb.shape[0]
        ub = as_vector(theta_ub, p, name="theta_ub")
        if not (np.all(np.isfinite(lb)) and np.all(np.isfinite(ub))):
            raise DimensionError("theta box: every parameter needs finite bounds")
        if np.any(lb > ub):
            raise DimensionError("theta box: lower bound above upper bound")
        F = as_matrix(F, nz, p, name="F") if F is not None else np.zeros((nz, p))
        c = as_vector(c, nz, name="c") if c is not None else np.zeros(nz)
        A = as_matrix(A, None, nz, name="A")
        m = A.shape[0]
        b = as_vector(b, m, name="b")
        S = as_matrix(S, m, p, name="S") if S is not None else np.zeros((m, p))
        eqm = np.zeros(m, bool) if eq is None else np.asarray(eq, bool).reshape(-1)
        if eqm.shape != (m,):
            raise DimensionError(f"eq: expected length {m}, got {eqm.shape[0]}")
        box_A = np.vstack([np.eye(p), -np.eye(p)])
        box_b = np.concatenate([ub, -lb])
        if CRa is not None:
            CRa = as_matrix(CRa, None, p, name="CRa")
            CRb = as_vector(CRb, CRa.shape[0], name="CRb")
            box_A, box_b = np.vstack([box_A, CRa]), np.concatenate([box_b, CRb])
        Y = as_matrix(Y, p, p, name="Y") if Y is not None else np.zeros((p, p))
        d = as_vector(d, p, name="d") if d is not None else np.zeros(p)
        theta_names = tuple(theta_names) if theta_names is not None else tuple(f"theta{i}" for i in range(p))
        z_names = tuple(z_names) if z_names is not None else tuple(f"z{i}" for i in range(nz))
        if len(theta_names) != p or len(z_names) != nz:
            raise DimensionError("names: length does not match the dimensions")
        if u0 is None:
            u0 = AffineMap.create(np.eye(nz), np.zeros((nz, p)), np.zeros(nz))
        if u0.Uz.shape[1] != nz or u0.Ut.shape[1] != p:
            raise DimensionError("u0 map: dimensions do not match z and θ")
        nu = u0.Uz.shape[0]
        input_names = tuple(input_names) if input_names is not None else tuple(f"u{i}" for i in range(nu))
        if len(input_names) != nu:
            raise DimensionError(f"input_names: expected {nu}, got {len(input_names)}")
        arrays = [freeze(np.ascontiguousarray(a)) for a in (H, F, c, A, b, S, eqm, box_A, box_b, lb, ub, 0.5 * (Y + Y.T), d)]
        return cls(*arrays, float(r), theta_names, z_names, input_names, u0)

    # -- sizes -------------------------------------------------------------
    @property
    def n_z(self) -> int:
        return self.H.shape[0]

    @property
    def n_theta(self) -> int:
        return self.theta_lb.shape[0]

    @property
    def n_constraints(self) -> int:
        return self.A.shape[0]

    @property
    def n_u(self) -> int:
        return self.u0.Uz.shape[0]

    # -- evaluation --------------------------------------------------------
    def objective(self, z: np.ndarray, theta: np.ndarray) -> float:
        """The full cost ½z'Hz + (Fθ+c)'z + ½θ'Yθ + d'θ + r at (z, θ)."""
        return float(
            0.5 * z @ self.H @ z
            + (self.F @ theta + self.c) @ z
            + 0.5 * theta @ self.Y @ theta
            + self.d @ theta
            + self.r
        )

    def law_cost(self, K: np.ndarray, k: np.ndarray):
        """PWQ cost of the affine optimiser z = Kθ + k: (γ, α, β) with J = θ'γθ + α'θ + β."""
        H, F, c = self.H, self.F, self.c
        gamma = 0.5 * K.T @ H @ K + F.T @ K + 0.5 * self.Y
        gamma = 0.5 * (gamma + gamma.T)
        alpha = K.T @ H @ k + K.T @ c + F.T @ k + self.d
        beta = 0.5 * k @ H @ k + c @ k + self.r
        return gamma, alpha, float(beta)

    def u0_law(self, K: np.ndarray, k: np.ndarray):
        """Affine law of the applied input, u0 = Fu θ + gu, from z = Kθ + k."""
        return self.u0.Uz @ K + self.u0.Ut, self.u0.Uz @ k + self.u0.uc

    def theta_feasible_box(self, theta: np.ndarray, tol: float = 1e-9) -> bool:
        """Whether θ satisfies CRa θ ≤ CRb (within ``tol``)."""
        return bool(np.all(self.CRa @ theta <= self.CRb + tol))


@dataclass(frozen=True)
class MPLP(MPQP):
    """Multi-parametric LP: an :class:`MPQP` whose Hessian is zero::

        J*(θ) = min_z (Fθ + c)'z + ½θ'Yθ + d'θ + r   s.t.  A z ≤ b + S θ,  θ ∈ Θ

    (1/∞-norm MPC through slack variables). The optimiser may be non-unique
    (dual degeneracy); backends choose one, e.g. the least-norm optimiser.
    """

    kind = "mplp"

    @classmethod
    def create(cls, F, c, A, b, S, theta_lb, theta_ub, **kwargs) -> "MPLP":
        """Build an MPLP; arguments as :meth:`MPQP.create` without ``H``."""
        c = as_vector(c, name="c")
        base = MPQP.create(np.zeros((c.shape[0], c.shape[0])), F, c, A, b, S, theta_lb, theta_ub, **kwargs)
        return cls(**{f: getattr(base, f) for f in base.__dataclass_fields__})


@dataclass(frozen=True)
class CriticalRegion:
    """One critical region as a backend returns it, in original θ units.

    ``{θ : Hθ ≤ h}`` (rows normalised to unit 2-norm, redundant rows removed)
    on which the optimiser is ``z*(θ) = Kθ + k`` with active set ``active``
    (indices into the program's constraint rows). ``point`` is an interior
    point (a Chebyshev centre) and ``radius`` its ball radius.
    """

    H: np.ndarray
    h: np.ndarray
    K: np.ndarray
    k: np.ndarray
    active: tuple
    point: np.ndarray
    radius: float
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class SequenceFamily:
    """A hybrid problem as a family of fixed-sequence programs (program kind ``"sequences"``).

    A *sequence* σ = (σ_0, …, σ_{N−1}) fixes, at every prediction step k, one
    discrete choice ``choices[k][σ_k]``: the PWA mode and the values of the
    binary/integer inputs. With σ fixed the problem is convex again:
    :meth:`program` returns its :class:`MPQP` (2-norm) or :class:`MPLP`
    (1/∞-norm) over the remaining continuous variables, with the chosen modes'
    domains as constraints, in the same θ as the family. :meth:`prefix_program`
    returns the program of a prefix (constraints of steps < len(prefix) only),
    whose feasibility for some θ ∈ Θ decides whether the prefix's subtree can
    hold any feasible sequence — one LP prunes it.

    ``problem`` is the source :class:`~empc_cli.problem.Problem`; building is
    delegated to :mod:`empc_cli.compile` so that backends never see MPC terms.
    Every program of the family shares ``theta_names``, ``theta_lb``/``theta_ub``
    and ``input_names``; its ``u0`` map returns all inputs (the fixed integer
    ones as constants).
    """

    problem: object
    choices: tuple
    theta_names: tuple
    theta_lb: np.ndarray
    theta_ub: np.ndarray
    input_names: tuple
    inner_kind: str

    kind = "sequences"

    @property
    def horizon(self) -> int:
        return len(self.choices)

    @property
    def n_theta(self) -> int:
        return len(self.theta_names)

    def program(self, sequence):
        """The convex program with the choices of ``sequence`` (length N) fixed."""
        from .compile import compile_sequence

        return compile_sequence(self.problem, tuple(sequence))

    def prefix_program(self, prefix):
        """The program of the first ``len(prefix)`` steps with their choices fixed (for pruning)."""
        from .compile import compile_sequence

        return compile_sequence(self.problem, tuple(prefix), prefix=True)
