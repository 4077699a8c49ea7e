"""The regularised mpQP of an mpLP and the rule that picks ε.

Least-norm optimiser (ALGORITHMS.md (b)1): for ε ∈ (0, ε̄] the solution of

    min_z  ½ ε‖z‖² + (Fθ + c)'z   s.t.  A z ≤ b + Sθ

is the least-norm LP optimiser (exact regularisation, Mangasarian & Meyer
1979), a continuous PWA law (Spjøtvold, Tøndel & Johansen 2005).  ε̄ is
homogeneous: scaling the cost by α scales it by α, scaling z by β divides it
by β.  So the starting value is

    ε₀ = eps_rel · s_q / s_z,   eps_rel = 1e-6 by default,

with s_q = max over the parameter box of ‖Fθ + c‖∞ (exact: each entry is
affine in θ) and s_z = the largest |z_i| of the LP optima at the seed points
(centre of the box and ±½ half-width along each axis, those inside Θ and
LP-feasible; 1 if there are none or they are all zero).  With s_q = 0 the LP is
a pure feasibility problem and any ε gives the least-norm feasible point; we
use ε = 1.  Why not smaller: the mpQP backend computes z = −(q + Aᵀλ)/ε, so
rounding grows like 1e-16·s_q/ε = 1e-16·s_z/eps_rel — ~1e-10 relative at the
default, still far below the 1e-9 verification tolerance.
"""

from __future__ import annotations

import numpy as np

from empc_cli.program import MPQP

from .lp import OPTIMAL, UNBOUNDED

DEFAULT_EPS_REL = 1e-6


def regularised_program(program, eps: float) -> MPQP:
    """The plain :class:`MPQP` with H = εI and every other field of ``program``.

    Rows keep their order, so active sets index the MPLP's rows.  ``CRa`` of a
    built program starts with the 2p box rows, which :meth:`MPQP.create`
    adds again; only the extra rows are passed on.
    """
    P = program
    p = P.n_theta
    CRa = np.asarray(P.CRa)[2 * p:]
    CRb = np.asarray(P.CRb)[2 * p:]
    return MPQP.create(
        eps * np.eye(P.n_z), np.array(P.F), np.array(P.c), np.array(P.A), np.array(P.b), np.array(P.S),
        np.array(P.theta_lb), np.array(P.theta_ub), eq=np.array(P.eq),
        CRa=CRa if CRa.shape[0] else None, CRb=CRb if CRa.shape[0] else None,
        Y=np.array(P.Y), d=np.array(P.d), r=P.r,
        theta_names=P.theta_names, z_names=P.z_names, input_names=P.input_names, u0=P.u0,
    )


def cost_scale(program) -> float:
    """max over the parameter box of ‖Fθ + c‖∞ (exact)."""
    P = program
    mid = 0.5 * (P.theta_lb + P.theta_ub)
    half = 0.5 * (P.theta_ub - P.theta_lb)
    if P.n_z == 0:
        return 0.0
    return float(np.max(np.abs(P.F @ mid + P.c) + np.abs(P.F) @ half))


def seed_points(program):
    """Centre of the box and ±½ half-width along each axis, those inside Θ."""
    P = program
    mid = 0.5 * (P.theta_lb + P.theta_ub)
    half = 0.5 * (P.theta_ub - P.theta_lb)
    pts = [mid]
    for j in range(P.n_theta):
        if half[j] > 0:
            for s in (0.5, -0.5):
                t = mid.copy()
                t[j] += s * half[j]
                pts.append(t)
    return [t for t in pts if P.theta_feasible_box(t)]


def starting_epsilon(program, oracle, eps_rel: float = DEFAULT_EPS_REL):
    """(ε₀, info) by the rule in the module docstring.

    ``info`` holds s_q, s_z and the seed points at which the LP was unbounded
    (the caller turns those into a :class:`BackendError`).
    """
    s_q = cost_scale(program)
    s_z = 0.0
    unbounded = []
    for t in seed_points(program):
        status, _, z = oracle.solve(t)
        if status == OPTIMAL:
            s_z = max(s_z, float(np.abs(z).max(initial=0.0)))
        elif status == UNBOUNDED:
            unbounded.append(t)
    if s_z <= 0.0:
        s_z = 1.0
    eps = 1.0 if s_q <= 0.0 else eps_rel * s_q / s_z
    return eps, dict(cost_scale=s_q, z_scale=s_z, unbounded_seeds=unbounded)
