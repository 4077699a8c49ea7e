r"""Condensing: an MPC :class:`~empc_cli.problem.Problem` → a canonical :class:`~empc_cli.program.MPQP`.

Decision vector
---------------
``z = [v_0; v_1; …; v_{N−1}]`` (length ``N·n_u``, step-major: entry ``k·n_u + i``
is input ``i`` at step ``k``) where

* plain form:  ``v_k = u_k``;
* Δu form (the problem has an ``input_prev`` parameter): ``v_k = Δu_k`` and
  ``u_k = u_prev + Σ_{j≤k} Δu_j``.

Every signal is an affine function of ``(z, θ)``
-------------------------------------------------
θ enters through :meth:`Problem.split_theta`, which is affine in θ; it is
turned into matrices once, ``x_0 = M_x θ + m_x``, ``u_prev = M_p θ + m_p``,
``r_x = M_rx θ + m_rx``, ``r_y = …``, ``r_u = …`` (columns ``split_theta(e_i) −
split_theta(0)``, offsets ``split_theta(0)`` = the fixed references). Then,
with ``E_k`` the selector of ``v_k`` out of ``z``::

    u_k  = E_k z                                   (plain)
    u_k  = M_p θ + m_p + Σ_{j≤k} E_j z             (Δu form)
    Δu_k = u_k − u_{k−1},  u_{−1} = u_prev
    x_0  = M_x θ + m_x
    x_{k+1} = A x_k + B u_k + f                    (forward recursion on the
                                                    coefficient matrices)
    y_k  = C x_k + D u_k

Each is stored as a triple ``(L, M, c)`` meaning ``L z + M θ + c``. The
forward recursion only multiplies by A and B — no inverses, no powers of A
formed separately.

Cost (no ½ factor in the MPC problem)
-------------------------------------
Every penalty term is ``e'We`` with residual ``e = L z + M θ + c`` (for
example ``e = x_k − r_x`` gives ``L = Xz_k``, ``M = Xt_k − M_rx``, ``c = Xc_k −
m_rx``). With ``W_s = (W + W')/2``::

    e'We = z'L'W_sLz + 2 (Mθ + c)'W_sL z + θ'M'W_sMθ + 2 c'W_sMθ + c'W_sc

so, summing over all terms, the MPQP objective
``½ z'Hz + (Fθ + c)'z + ½ θ'Yθ + d'θ + r`` equals the MPC cost J exactly with::

    H = 2 Σ L'W_sL,  F = 2 Σ L'W_sM,  c = 2 Σ L'W_s c,
    Y = 2 Σ M'W_sM,  d = 2 Σ M'W_s c,  r = Σ c'W_s c.

Constraints
-----------
A bound ``lb ≤ s_k ≤ ub`` on a signal ``s_k = L z + M θ + c`` gives, for every
finite side and every step in its :class:`StepRange`, one row::

    upper:   L_i z ≤  ub_i − c_i − M_i θ      (b = ub_i − c_i,  S = −M_i)
    lower:  −L_i z ≤ −lb_i + c_i + M_i θ      (b = c_i − lb_i,  S =  M_i)

and a polytope ``Ex x_k + Eu u_k ≤ e`` gives ``(Ex Xz_k + Eu Uz_k) z ≤ e − Ex Xc_k −
Eu Uc_k − (Ex Xt_k + Eu Ut_k) θ``. Rows whose z-part is zero (constraints on
``x_0``, or on Δu_0 in plain form) are kept: they restrict θ only, and the
backend settles them. Row order: state bounds, input bounds, output bounds,
Δu bounds, polytopes; within each, step by step, upper sides before lower
sides, signal index ascending (see :func:`constraint_labels`).

Step ranges
-----------
Signals indexed like x may use steps ``0..N``; signals that involve ``u_k``
(u, Δu, y, polytopes with a non-zero ``Eu``) only ``0..N−1``. Penalties follow
the same rule, so a state penalty may include step N (in addition to the
terminal weight). Anything outside raises :class:`DimensionError`.

In plain form ``u_{−1}`` is ``split_theta(θ)["u_prev"]``, i.e. zero — a Δu
penalty or bound at step 0 then acts on ``u_0`` itself. (Problems built by the
loader are in Δu form whenever Δu is penalised or bounded.)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .arrays import as_matrix, as_vector
from .errors import DimensionError
from .problem import Bounds, Penalty, Problem
from .program import MPQP, AffineMap

__all__ = [
    "compile_problem",
    "predict",
    "cost",
    "constraint_residuals",
    "constraint_labels",
    "theta_maps",
]


# ----------------------------------------------------------------- θ → signals
def theta_maps(problem: Problem) -> dict:
    """Affine maps from θ to x0, u_prev and the references (see :meth:`Problem.theta_maps`)."""
    return problem.theta_maps()


@dataclass
class _Signals:
    """Affine coefficient stacks: signal_k = Lz[k] @ z + Lt[k] @ θ + c[k]."""

    Xz: np.ndarray  # (N+1, nx, nz)
    Xt: np.ndarray  # (N+1, nx, p)
    Xc: np.ndarray  # (N+1, nx)
    Uz: np.ndarray  # (N, nu, nz)
    Ut: np.ndarray
    Uc: np.ndarray
    DUz: np.ndarray  # (N, nu, nz)
    DUt: np.ndarray
    DUc: np.ndarray
    Yz: np.ndarray  # (N, ny, nz)
    Yt: np.ndarray
    Yc: np.ndarray
    maps: dict


def _check_problem(problem: Problem) -> None:
    if problem.kind != "lti-quadratic":
        raise DimensionError(f"compile: unsupported problem kind {problem.kind!r}")
    if problem.objective.norm != 2:
        raise DimensionError(f"objective.norm: only the 2-norm is supported, got {problem.objective.norm}")
    if int(problem.horizon) < 1:
        raise DimensionError(f"horizon: expected N ≥ 1, got {problem.horizon}")


def _signals(problem: Problem) -> _Signals:
    m = problem.model
    N = int(problem.horizon)
    nx, nu, ny, p = m.n_x, m.n_u, m.n_y, problem.n_theta
    nz = N * nu
    maps = theta_maps(problem)
    Mx, mx = maps["x0"]
    Mp, mp = maps["u_prev"]
    A, B, C, D, f = m.A, m.B, m.C, m.D, m.f

    E = np.zeros((N, nu, nz))
    for k in range(N):
        E[k, :, k * nu:(k + 1) * nu] = np.eye(nu)

    Uz = np.zeros((N, nu, nz))
    Ut = np.zeros((N, nu, p))
    Uc = np.zeros((N, nu))
    DUz = np.zeros((N, nu, nz))
    DUt = np.zeros((N, nu, p))
    DUc = np.zeros((N, nu))
    if problem.delta_u_form:
        acc = np.zeros((nu, nz))
        for k in range(N):
            acc = acc + E[k]
            Uz[k], Ut[k], Uc[k] = acc, Mp, mp
            DUz[k] = E[k]
    else:
        for k in range(N):
            Uz[k] = E[k]
        # Δu_k = u_k − u_{k−1} with u_{−1} = u_prev (split_theta semantics).
        DUz[0], DUt[0], DUc[0] = Uz[0], -Mp, -mp
        for k in range(1, N):
            DUz[k] = Uz[k] - Uz[k - 1]

    Xz = np.zeros((N + 1, nx, nz))
    Xt = np.zeros((N + 1, nx, p))
    Xc = np.zeros((N + 1, nx))
    Xt[0], Xc[0] = Mx, mx
    for k in range(N):
        Xz[k + 1] = A @ Xz[k] + B @ Uz[k]
        Xt[k + 1] = A @ Xt[k] + B @ Ut[k]
        Xc[k + 1] = A @ Xc[k] + B @ Uc[k] + f

    Yz = np.einsum("ij,kjz->kiz", C, Xz[:N]) + np.einsum("ij,kjz->kiz", D, Uz)
    Yt = np.einsum("ij,kjt->kit", C, Xt[:N]) + np.einsum("ij,kjt->kit", D, Ut)
    Yc = Xc[:N] @ C.T + Uc @ D.T
    return _Signals(Xz, Xt, Xc, Uz, Ut, Uc, DUz, DUt, DUc, Yz, Yt, Yc, maps)


def _steps(rng, last_allowed: int, label: str) -> range:
    steps = rng.steps()
    if len(steps) and (steps.start < 0 or steps.stop - 1 > last_allowed):
        raise DimensionError(
            f"{label}.steps: {rng.first}..{rng.last} outside the allowed steps 0..{last_allowed}"
        )
    return steps


def _signal_table(problem: Problem, sig: _Signals):
    """name → (stack triple, dimension, last allowed step)."""
    m, N = problem.model, int(problem.horizon)
    return {
        "states": ((sig.Xz, sig.Xt, sig.Xc), m.n_x, N),
        "inputs": ((sig.Uz, sig.Ut, sig.Uc), m.n_u, N - 1),
        "outputs": ((sig.Yz, sig.Yt, sig.Yc), m.n_y, N - 1),
        "delta_u": ((sig.DUz, sig.DUt, sig.DUc), m.n_u, N - 1),
    }


# ------------------------------------------------------------------ compiling
def _cost_terms(problem: Problem, sig: _Signals):
    """Yield (L, M, c, W) residual terms of J: Σ (Lz + Mθ + c)' W (Lz + Mθ + c)."""
    obj = problem.objective
    N = int(problem.horizon)
    table = _signal_table(problem, sig)
    refs = {"states": "r_states", "outputs": "r_outputs", "inputs": "r_inputs", "delta_u": None}
    for name in ("states", "outputs", "inputs", "delta_u"):
        pen: Penalty | None = getattr(obj, name)
        if pen is None:
            continue
        (Lz, Lt, Lc), n, last = table[name]
        W = as_matrix(pen.weight, n, n, name=f"objective.{name}.weight")
        steps = _steps(pen.steps, last, f"objective.{name}")
        if refs[name] is not None:
            Mr, mr = sig.maps[refs[name]]
        else:
            Mr, mr = np.zeros((n, problem.n_theta)), np.zeros(n)
        for k in steps:
            yield Lz[k], Lt[k] - Mr, Lc[k] - mr, W
    if obj.terminal is not None:
        n = problem.model.n_x
        P = as_matrix(obj.terminal, n, n, name="objective.terminal")
        Mr, mr = sig.maps["r_states"]
        yield sig.Xz[N], sig.Xt[N] - Mr, sig.Xc[N] - mr, P


def _constraint_rows(problem: Problem, sig: _Signals):
    """Yield (a, b, s, label) rows ``a z ≤ b + s θ`` in the documented order."""
    cons = problem.constraints
    table = _signal_table(problem, sig)
    N = int(problem.horizon)
    m = problem.model
    names = {"states": m.state_names, "inputs": m.input_names, "outputs": m.output_names,
             "delta_u": tuple(f"delta_{u}" for u in m.input_names)}
    for name in ("states", "inputs", "outputs", "delta_u"):
        bnd: Bounds | None = getattr(cons, name)
        if bnd is None:
            continue
        (Lz, Lt, Lc), n, last = table[name]
        lb = as_vector(bnd.lb, n, name=f"constraints.{name}.lb")
        ub = as_vector(bnd.ub, n, name=f"constraints.{name}.ub")
        if np.any(np.isnan(lb)) or np.any(np.isnan(ub)):
            raise DimensionError(f"constraints.{name}: NaN bound")
        steps = _steps(bnd.steps, last, f"constraints.{name}")
        for k in steps:
            for i in range(n):
                if np.isfinite(ub[i]):
                    yield Lz[k][i], ub[i] - Lc[k][i], -Lt[k][i], f"{names[name][i]}[{k}] <= {ub[i]:g}"
            for i in range(n):
                if np.isfinite(lb[i]):
                    yield -Lz[k][i], Lc[k][i] - lb[i], Lt[k][i], f"{names[name][i]}[{k}] >= {lb[i]:g}"
    for j, poly in enumerate(cons.polytopes):
        Ex = as_matrix(poly.Ex, None, m.n_x, name=f"constraints.polytopes[{j}].Ex")
        q = Ex.shape[0]
        Eu = as_matrix(poly.Eu, q, m.n_u, name=f"constraints.polytopes[{j}].Eu")
        e = as_vector(poly.e, q, name=f"constraints.polytopes[{j}].e")
        last = N if not np.any(Eu) else N - 1
        steps = _steps(poly.steps, last, f"constraints.polytopes[{j}]")
        for k in steps:
            if k < N:
                Lz = Ex @ sig.Xz[k] + Eu @ sig.Uz[k]
                Lt = Ex @ sig.Xt[k] + Eu @ sig.Ut[k]
                Lc = Ex @ sig.Xc[k] + Eu @ sig.Uc[k]
            else:  # k = N, only when Eu == 0
                Lz, Lt, Lc = Ex @ sig.Xz[k], Ex @ sig.Xt[k], Ex @ sig.Xc[k]
            for i in range(q):
                yield Lz[i], e[i] - Lc[i], -Lt[i], f"polytope{j}[{k}] row {i}"


def constraint_labels(problem: Problem) -> tuple:
    """Human-readable label of each constraint row of :func:`compile_problem`, in order."""
    _check_problem(problem)
    return tuple(row[3] for row in _constraint_rows(problem, _signals(problem)))


def compile_problem(problem: Problem) -> MPQP:
    """Condense an LTI MPC problem into the canonical mpQP.

    Parameters
    ----------
    problem : Problem
        A fully resolved LTI, 2-norm MPC problem.

    Returns
    -------
    MPQP
        With ``z = [v_0; …; v_{N−1}]`` (v = u, or Δu in Δu form), the rows
        ``A z ≤ b + S θ`` of every constraint (see the module docstring), and
        the objective ``½z'Hz + (Fθ+c)'z + ½θ'Yθ + d'θ + r`` equal to the
        problem's J for every (z, θ). ``u0`` reads ``u_0 = v_0`` (plain) or
        ``u_0 = u_prev + Δu_0`` (Δu form). θ box from the parameters' bounds.

    Raises
    ------
    DimensionError
        Wrong shapes, step ranges outside the horizon, unsupported norm.
    """
    _check_problem(problem)
    m = problem.model
    N = int(problem.horizon)
    nu, p = m.n_u, problem.n_theta
    nz = N * nu
    sig = _signals(problem)

    H = np.zeros((nz, nz))
    F = np.zeros((nz, p))
    c = np.zeros(nz)
    Y = np.zeros((p, p))
    d = np.zeros(p)
    r = 0.0
    for L, M, c0, W in _cost_terms(problem, sig):
        Ws = 0.5 * (W + W.T)
        WL, WM, Wc = Ws @ L, Ws @ M, Ws @ c0
        H += 2.0 * (L.T @ WL)
        F += 2.0 * (L.T @ WM)
        c += 2.0 * (L.T @ Wc)
        Y += 2.0 * (M.T @ WM)
        d += 2.0 * (M.T @ Wc)
        r += float(c0 @ Wc)
    H = 0.5 * (H + H.T)
    Y = 0.5 * (Y + Y.T)

    rows = list(_constraint_rows(problem, sig))
    if rows:
        Aq = np.array([row[0] for row in rows], dtype=float).reshape(len(rows), nz)
        bq = np.array([row[1] for row in rows], dtype=float)
        Sq = np.array([row[2] for row in rows], dtype=float).reshape(len(rows), p)
    else:
        Aq, bq, Sq = np.zeros((0, nz)), np.zeros(0), np.zeros((0, p))

    if problem.delta_u_form:
        Mp, mp = sig.maps["u_prev"]
        u0 = AffineMap.create(sig.Uz[0], Mp, mp)
        z_names = tuple(f"delta_{name}[{k}]" for k in range(N) for name in m.input_names)
    else:
        u0 = AffineMap.create(sig.Uz[0], np.zeros((nu, p)), np.zeros(nu))
        z_names = tuple(f"{name}[{k}]" for k in range(N) for name in m.input_names)

    return MPQP.create(
        H, F, c, Aq, bq, Sq, problem.theta_lb, problem.theta_ub,
        Y=Y, d=d, r=r,
        theta_names=problem.theta_names,
        z_names=z_names,
        input_names=m.input_names,
        u0=u0,
    )


# ------------------------------------------------------- direct evaluation
def _inputs_from(problem: Problem, theta, v_sequence):
    m = problem.model
    N = int(problem.horizon)
    v = np.asarray(v_sequence, dtype=float)
    if v.size != N * m.n_u:
        raise DimensionError(f"v_sequence: expected {N}×{m.n_u} values, got {v.size}")
    v = v.reshape(N, m.n_u)
    parts = problem.split_theta(theta)
    if problem.delta_u_form:
        u = parts["u_prev"][None, :] + np.cumsum(v, axis=0)
    else:
        u = v.copy()
    return parts, u


def predict(problem: Problem, theta, v_sequence):
    """Simulate the prediction model from θ and a decision sequence.

    Parameters
    ----------
    problem : Problem
    theta : (p,) array
    v_sequence : (N, n_u) or (N·n_u,) array
        u_k (plain form) or Δu_k (Δu form), step-major like z.

    Returns
    -------
    x_traj : (N+1, n_x) array — x_0 … x_N
    u_traj : (N, n_u) array — u_0 … u_{N−1}
    y_traj : (N, n_y) array — y_k = C x_k + D u_k, k = 0 … N−1
    """
    m = problem.model
    N = int(problem.horizon)
    parts, u = _inputs_from(problem, theta, v_sequence)
    x = np.zeros((N + 1, m.n_x))
    x[0] = parts["x0"]
    for k in range(N):
        x[k + 1] = m.A @ x[k] + m.B @ u[k] + m.f
    y = x[:N] @ m.C.T + u @ m.D.T
    return x, u, y


def _delta_u(problem: Problem, theta, u: np.ndarray) -> np.ndarray:
    prev = problem.split_theta(theta)["u_prev"]
    return np.diff(np.vstack([prev[None, :], u]), axis=0)


def cost(problem: Problem, theta, v_sequence) -> float:
    """The MPC cost J evaluated directly on the predicted trajectory (no ½ factor).

    ``J = Σ_{k∈steps} [‖x_k − r_x‖²_Q + ‖y_k − r_y‖²_Qy + ‖u_k − r_u‖²_R + ‖Δu_k‖²_RΔ] + ‖x_N − r_x‖²_P``
    """
    obj = problem.objective
    N = int(problem.horizon)
    x, u, y = predict(problem, theta, v_sequence)
    du = _delta_u(problem, theta, u)
    parts = problem.split_theta(theta)
    sigs = {"states": (x, parts["r_states"]), "outputs": (y, parts["r_outputs"]),
            "inputs": (u, parts["r_inputs"]), "delta_u": (du, None)}
    total = 0.0
    for name, (traj, ref) in sigs.items():
        pen = getattr(obj, name)
        if pen is None:
            continue
        W = np.asarray(pen.weight, dtype=float)
        for k in pen.steps.steps():
            e = traj[k] - ref if ref is not None else traj[k]
            total += float(e @ W @ e)
    if obj.terminal is not None:
        e = x[N] - parts["r_states"]
        total += float(e @ np.asarray(obj.terminal, dtype=float) @ e)
    return total


def constraint_residuals(problem: Problem, theta, v_sequence) -> np.ndarray:
    """Signed residuals ``g − bound`` of every constraint on the predicted trajectory.

    Same rows and order as :func:`compile_problem` (``≤ 0`` means satisfied),
    but evaluated directly from :func:`predict`, so
    ``max(program.A z − b − S θ) == max(constraint_residuals(...))`` is a check
    of the condensing.
    """
    cons = problem.constraints
    m = problem.model
    x, u, y = predict(problem, theta, v_sequence)
    du = _delta_u(problem, theta, u)
    sigs = {"states": x, "inputs": u, "outputs": y, "delta_u": du}
    out = []
    for name in ("states", "inputs", "outputs", "delta_u"):
        bnd = getattr(cons, name)
        if bnd is None:
            continue
        lb = np.asarray(bnd.lb, dtype=float).reshape(-1)
        ub = np.asarray(bnd.ub, dtype=float).reshape(-1)
        for k in bnd.steps.steps():
            s = sigs[name][k]
            out.extend(float(s[i] - ub[i]) for i in range(len(ub)) if np.isfinite(ub[i]))
            out.extend(float(lb[i] - s[i]) for i in range(len(lb)) if np.isfinite(lb[i]))
    for poly in cons.polytopes:
        Ex = np.asarray(poly.Ex, dtype=float).reshape(-1, m.n_x)
        Eu = np.asarray(poly.Eu, dtype=float).reshape(Ex.shape[0], m.n_u)
        e = np.asarray(poly.e, dtype=float).reshape(-1)
        for k in poly.steps.steps():
            g = Ex @ x[k] + (Eu @ u[k] if k < len(u) else 0.0)
            out.extend((g - e).tolist())
    return np.array(out, dtype=float)
