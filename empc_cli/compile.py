r"""Condensing: an MPC :class:`~empc_cli.problem.Problem` → a canonical program.

=======================  =====================================================
problem kind             :func:`compile_problem` returns
=======================  =====================================================
``lti-quadratic``        :class:`~empc_cli.program.MPQP`
``lti-linear``           :class:`~empc_cli.program.MPLP` (slack formulation)
``hybrid-*``             :class:`~empc_cli.program.SequenceFamily`, whose
                         fixed-sequence programs come from :func:`compile_sequence`
=======================  =====================================================

Decision vector
---------------
``z = [v_0; v_1; …; v_{N−1}; slacks]`` where the first ``N·n_c`` entries are
step-major (entry ``k·n_c + j`` is the j-th *continuous* input at step k; in
LTI problems every input is continuous, n_c = n_u) and

* plain form:  ``v_k = u_k``;
* Δu form (the problem has an ``input_prev`` parameter): ``v_k = Δu_k`` and
  ``u_k = u_prev + Σ_{j≤k} Δu_j``.

Slacks exist only for 1/∞ norms (see *Linear cost* below). In a fixed
sequence (hybrid problems) the binary/integer inputs are constants, so they
are not part of z; a problem whose inputs are all integer has no v at all.

Every signal is an affine function of ``(z, θ)``
-------------------------------------------------
θ enters through :meth:`Problem.split_theta`, which is affine in θ; it is
turned into matrices once, ``x_0 = M_x θ + m_x``, ``u_prev = M_p θ + m_p``,
``r_x = M_rx θ + m_rx``, ``r_y = …``, ``r_u = …`` (columns ``split_theta(e_i) −
split_theta(0)``, offsets ``split_theta(0)`` = the fixed references). Then,
with ``E_k`` the selector of ``v_k`` out of z (placing it in the continuous
input rows) and ``ū_k`` the fixed integer values (zero in the continuous rows)::

    u_k  = E_k z + ū_k                             (plain)
    u_k  = M_p θ + m_p + Σ_{j≤k} E_j z             (Δu form, continuous rows;
                                                    integer rows: ū_k)
    Δu_k = u_k − u_{k−1},  u_{−1} = u_prev         (so Δu_0 of an integer input
                                                    is ū_0 − u_prev, affine in θ)
    x_0  = M_x θ + m_x
    x_{k+1} = A_k x_k + B_k u_k + f_k              (forward recursion on the
                                                    coefficient matrices)
    y_k  = C_k x_k + D_k u_k

with (A_k, B_k, f_k, C_k, D_k) the model (LTI) or the mode fixed at step k
(hybrid). Each is stored as a triple ``(L, M, c)`` meaning ``L z + M θ + c``.
The forward recursion only multiplies by A and B — no inverses, no powers of
A formed separately.

Quadratic cost (norm 2, no ½ factor in the MPC problem)
-------------------------------------------------------
Every penalty term is ``e'We`` with residual ``e = L z + M θ + c`` (for
example ``e = x_k − r_x`` gives ``L = Xz_k``, ``M = Xt_k − M_rx``, ``c = Xc_k −
m_rx``). With ``W_s = (W + W')/2``::

    e'We = z'L'W_sLz + 2 (Mθ + c)'W_sL z + θ'M'W_sMθ + 2 c'W_sMθ + c'W_sc

so, summing over all terms, the MPQP objective
``½ z'Hz + (Fθ + c)'z + ½ θ'Yθ + d'θ + r`` equals the MPC cost J exactly with::

    H = 2 Σ L'W_sL,  F = 2 Σ L'W_sM,  c = 2 Σ L'W_s c,
    Y = 2 Σ M'W_sM,  d = 2 Σ M'W_s c,  r = Σ c'W_s c.

Linear cost (norm 1 or ∞): slack formulation
--------------------------------------------
Each term ``‖W e‖_p`` (W m×n, e as above, one term per penalty and step, plus
the terminal one) gets slack variables appended to z, in term order (states,
outputs, inputs, Δu — step by step — then the terminal term):

* p = 1: ``s ∈ R^m`` (one per non-zero row i of W), rows ``±W_i e ≤ s_i``,
  cost ``Σ_i s_i``; named ``s_<signal>[k][i]`` (``s_terminal[i]``);
* p = ∞: one ``t``, rows ``±W_i e ≤ t`` for every non-zero row i, cost ``t``;
  named ``s_<signal>[k]`` (``s_terminal``).

Rows of W that are zero contribute nothing and get no slack/rows; a zero W no
term at all. The MPLP cost is ``(Fθ + c)'z`` with ``F = 0``, ``c`` = 1 on the
slacks, ``Y = d = r = 0``; for fixed ``z_v`` the minimum over the slacks is
exactly ``Σ ‖W e‖_p = J(θ, v)``.

Constraints
-----------
A bound ``lb ≤ s_k ≤ ub`` on a signal ``s_k = L z + M θ + c`` gives, for every
finite side and every step in its :class:`StepRange`, one row::

    upper:   L_i z ≤  ub_i − c_i − M_i θ      (b = ub_i − c_i,  S = −M_i)
    lower:  −L_i z ≤ −lb_i + c_i + M_i θ      (b = c_i − lb_i,  S =  M_i)

and a polytope ``Ex x_k + Eu u_k ≤ e`` gives ``(Ex Xz_k + Eu Uz_k) z ≤ e − Ex Xc_k −
Eu Uc_k − (Ex Xt_k + Eu Ut_k) θ``. Rows whose z-part is zero (constraints on
``x_0``, on Δu_0 in plain form, on fixed integer inputs) are kept: they
restrict θ only, and the backend settles them. Row order: state bounds, input
bounds, output bounds, Δu bounds, polytopes, then (fixed sequences) the
domain rows ``Ex x_k + Eu u_k ≤ e`` of the mode chosen at each step k, then
(1/∞ norms) the slack rows, term by term, for each W row its upper side
then its lower side. Within each constraint group: step by step, upper sides
before lower sides, signal index ascending (see :func:`constraint_labels`).
So :func:`constraint_residuals` equals the first rows of the program.

Step ranges
-----------
Signals indexed like x may use steps ``0..N``; signals that involve ``u_k``
(u, Δu, y, polytopes with a non-zero ``Eu``) only ``0..N−1``. Penalties follow
the same rule, so a state penalty may include step N (in addition to the
terminal weight). Anything outside raises :class:`DimensionError`.

In plain form ``u_{−1}`` is ``split_theta(θ)["u_prev"]``, i.e. zero — a Δu
penalty or bound at step 0 then acts on ``u_0`` itself. (Problems built by the
loader are in Δu form whenever Δu is penalised or bounded.)

Hybrid problems: sequences
--------------------------
:func:`sequence_choices` lists, for every step k, the discrete choices as
labels ``(mode_index, values)``: ``mode_index`` indexes ``model.modes`` (0 for
an LTI model with binary/integer inputs) and ``values`` is the tuple of the
binary/integer inputs' values, in input order (``()`` without such inputs).
Binary inputs take {0, 1}, integer inputs every integer within their input
bounds at step k (finite bounds required). A combination is dropped when one
small LP shows it cannot occur at step k whatever the rest of the trajectory
is: the mode domain with the integers fixed, intersected with the step-k
state, input, output bounds and polytopes (and, at k = 0, the range of x_0
over the θ box), is empty (tolerance 1e-7, relative). :func:`compile_sequence`
compiles one sequence σ (entries: indices into ``choices[k]``, or the labels
themselves) as described above; with ``prefix=True`` only the dynamics and
constraints of steps < len(σ) (and of the states up to x_{len(σ)}) are kept,
with zero cost, as an :class:`MPLP` whose feasibility for some θ ∈ Θ is what
pruning needs.

Ground truth
------------
:func:`predict`, :func:`cost` and :func:`constraint_residuals` evaluate a
decision sequence directly (forward simulation; for PWA models the mode of
step k is the first whose domain contains (x_k, u_k), or the ``modes`` given).
For them ``v_sequence`` holds *every* input (or every Δu), integer ones too.
"""

from __future__ import annotations

import itertools
import math
import weakref
from dataclasses import dataclass

import numpy as np

from .arrays import as_matrix, as_vector
from .errors import DimensionError, EmpcError
from .problem import Bounds, LTIModel, Mode, Penalty, Problem, PWAModel, penalty_value
from .program import MPLP, MPQP, AffineMap, SequenceFamily

__all__ = [
    "compile_problem",
    "compile_sequence",
    "sequence_choices",
    "sequence_inputs",
    "predict",
    "cost",
    "constraint_residuals",
    "constraint_labels",
    "theta_maps",
]

_KINDS = ("continuous", "binary", "integer")
_MAX_CHOICES = 10_000  # per step; more means the problem is not meant for enumeration
_STRUCT_TOL = 1e-7


# ----------------------------------------------------------------- θ → signals
def theta_maps(problem: Problem) -> dict:
    """Affine maps from θ to x0, u_prev and the references (see :meth:`Problem.theta_maps`)."""
    return problem.theta_maps()


@dataclass
class _Signals:
    """Affine coefficient stacks: signal_k = Lz[k] @ z + Lt[k] @ θ + c[k] (z = the v part)."""

    Xz: np.ndarray  # (n+1, nx, nv)
    Xt: np.ndarray  # (n+1, nx, p)
    Xc: np.ndarray  # (n+1, nx)
    Uz: np.ndarray  # (n, nu, nv)
    Ut: np.ndarray
    Uc: np.ndarray
    DUz: np.ndarray  # (n, nu, nv)
    DUt: np.ndarray
    DUc: np.ndarray
    Yz: np.ndarray  # (n, ny, nv)
    Yt: np.ndarray
    Yc: np.ndarray
    maps: dict
    n_steps: int  # steps with inputs (N, or len(prefix))
    n_v: int


def _norm(problem: Problem):
    """2, 1 or math.inf (validated)."""
    norm = problem.objective.norm
    try:
        val = float(norm)
    except (TypeError, ValueError):
        raise DimensionError(f"objective.norm: expected 1, 2 or inf, got {norm!r}") from None
    if val == 2.0:
        return 2
    if val == 1.0:
        return 1
    if math.isinf(val) and val > 0:
        return math.inf
    raise DimensionError(f"objective.norm: expected 1, 2 or inf, got {norm!r}")


def _input_kinds(problem: Problem) -> tuple:
    nu = problem.model.n_u
    kinds = tuple(problem.input_kinds) if problem.input_kinds else ("continuous",) * nu
    if len(kinds) != nu:
        raise DimensionError(f"input_kinds: expected {nu} entries, got {len(kinds)}")
    for k in kinds:
        if k not in _KINDS:
            raise DimensionError(f"input_kinds: unknown kind {k!r} (expected one of {', '.join(_KINDS)})")
    return kinds


def _check_problem(problem: Problem) -> None:
    m = problem.model
    if not isinstance(m, (LTIModel, PWAModel)):
        raise DimensionError(f"compile: unsupported model type {type(m).__name__}")
    if isinstance(m, PWAModel) and not m.modes:
        raise DimensionError("model.modes: a PWA model needs at least one mode")
    _norm(problem)
    _input_kinds(problem)
    if int(problem.horizon) < 1:
        raise DimensionError(f"horizon: expected N ≥ 1, got {problem.horizon}")


def _modes(problem: Problem) -> tuple:
    """The model as a tuple of shape-checked :class:`Mode` (an LTI model: one mode, no domain rows)."""
    m = problem.model
    nx, nu = m.n_x, m.n_u
    if isinstance(m, LTIModel):
        return (Mode(m.A, m.B, m.f, m.C, m.D, np.zeros((0, nx)), np.zeros((0, nu)), np.zeros(0), "lti"),)
    ny = m.n_y
    out = []
    for i, mode in enumerate(m.modes):
        lab = f"model.modes[{i}]"
        Ex = as_matrix(mode.Ex, None, nx, name=f"{lab}.Ex") if np.size(mode.Ex) else np.zeros((0, nx))
        q = Ex.shape[0]
        Eu = as_matrix(mode.Eu, q, nu, name=f"{lab}.Eu") if np.size(mode.Eu) else np.zeros((q, nu))
        e = as_vector(mode.e, q, name=f"{lab}.e") if q else np.zeros(0)
        out.append(Mode(
            as_matrix(mode.A, nx, nx, name=f"{lab}.A"), as_matrix(mode.B, nx, nu, name=f"{lab}.B"),
            as_vector(mode.f, nx, name=f"{lab}.f"), as_matrix(mode.C, ny, nx, name=f"{lab}.C"),
            as_matrix(mode.D, ny, nu, name=f"{lab}.D"), Ex, Eu, e, mode.name or f"mode{i}",
        ))
    return tuple(out)


def _signals(problem: Problem, step_modes=None, fixed=None) -> _Signals:
    """Coefficient stacks for ``len(step_modes)`` steps (default: the LTI model, all N steps).

    ``fixed[k]`` is a (n_u,) array with the integer inputs' values at step k and
    NaN in the continuous rows (default: every input continuous).
    """
    m = problem.model
    N = int(problem.horizon)
    if step_modes is None:
        if not isinstance(m, LTIModel):
            raise DimensionError("internal: a PWA model needs the modes of a sequence")
        step_modes = _modes(problem) * N
    n = len(step_modes)
    nx, nu, ny, p = m.n_x, m.n_u, m.n_y, problem.n_theta
    if fixed is None:
        fixed = [np.full(nu, np.nan)] * n
    cont = np.isnan(fixed[0]) if n else np.ones(nu, bool)
    ci = np.flatnonzero(cont)
    nc = len(ci)
    nv = n * nc
    maps = theta_maps(problem)
    Mx, mx = maps["x0"]
    Mp, mp = maps["u_prev"]

    E = np.zeros((n, nu, nv))
    for k in range(n):
        for j, i in enumerate(ci):
            E[k, i, k * nc + j] = 1.0

    Uz = np.zeros((n, nu, nv))
    Ut = np.zeros((n, nu, p))
    Uc = np.zeros((n, nu))
    for k in range(n):
        fk = np.where(cont, 0.0, fixed[k])
        if problem.delta_u_form:
            Uz[k] = E[k] + (Uz[k - 1] if k else 0.0)
            Ut[k][cont], Uc[k][cont] = Mp[cont], mp[cont]
            Uc[k][~cont] = fk[~cont]
        else:
            Uz[k], Uc[k] = E[k], fk
    # Δu_k = u_k − u_{k−1} with u_{−1} = u_prev (split_theta semantics).
    DUz = np.zeros((n, nu, nv))
    DUt = np.zeros((n, nu, p))
    DUc = np.zeros((n, nu))
    for k in range(n):
        if k == 0:
            DUz[0], DUt[0], DUc[0] = Uz[0], Ut[0] - Mp, Uc[0] - mp
        else:
            DUz[k], DUt[k], DUc[k] = Uz[k] - Uz[k - 1], Ut[k] - Ut[k - 1], Uc[k] - Uc[k - 1]
    if problem.delta_u_form:  # exact zeros/selectors as in the LTI condensing
        for k in range(n):
            DUz[k][cont] = E[k][cont]
            DUt[k][cont] = 0.0
            DUc[k][cont] = 0.0

    Xz = np.zeros((n + 1, nx, nv))
    Xt = np.zeros((n + 1, nx, p))
    Xc = np.zeros((n + 1, nx))
    Xt[0], Xc[0] = Mx, mx
    Yz = np.zeros((n, ny, nv))
    Yt = np.zeros((n, ny, p))
    Yc = np.zeros((n, ny))
    for k, md in enumerate(step_modes):
        A, B, f, C, D = md.A, md.B, md.f, md.C, md.D
        Xz[k + 1] = A @ Xz[k] + B @ Uz[k]
        Xt[k + 1] = A @ Xt[k] + B @ Ut[k]
        Xc[k + 1] = A @ Xc[k] + B @ Uc[k] + f
        Yz[k] = C @ Xz[k] + D @ Uz[k]
        Yt[k] = C @ Xt[k] + D @ Ut[k]
        Yc[k] = C @ Xc[k] + D @ Uc[k]
    return _Signals(Xz, Xt, Xc, Uz, Ut, Uc, DUz, DUt, DUc, Yz, Yt, Yc, maps, n, nv)


def _steps(rng, last_allowed: int, label: str) -> range:
    steps = rng.steps()
    if len(steps) and (steps.start < 0 or steps.stop - 1 > last_allowed):
        raise DimensionError(
            f"{label}.steps: {rng.first}..{rng.last} outside the allowed steps 0..{last_allowed}"
        )
    return steps


def _signal_table(problem: Problem, sig: _Signals):
    """name → (stack triple, dimension, last allowed step, last available step)."""
    m, N, n = problem.model, int(problem.horizon), sig.n_steps
    return {
        "states": ((sig.Xz, sig.Xt, sig.Xc), m.n_x, N, n),
        "inputs": ((sig.Uz, sig.Ut, sig.Uc), m.n_u, N - 1, n - 1),
        "outputs": ((sig.Yz, sig.Yt, sig.Yc), m.n_y, N - 1, n - 1),
        "delta_u": ((sig.DUz, sig.DUt, sig.DUc), m.n_u, N - 1, n - 1),
    }


# ------------------------------------------------------------------ compiling
def _cost_terms(problem: Problem, sig: _Signals):
    """Yield (label, L, M, c, W) residual terms of J: Σ e'We (norm 2) or Σ ‖We‖_p, e = Lz + Mθ + c.

    ``label`` is ``"<signal>[k]"`` or ``"terminal"``. W is n×n for norm 2, m×n otherwise.
    """
    obj = problem.objective
    N = int(problem.horizon)
    square = _norm(problem) == 2
    table = _signal_table(problem, sig)
    refs = {"states": "r_states", "outputs": "r_outputs", "inputs": "r_inputs", "delta_u": None}
    for name in ("states", "outputs", "inputs", "delta_u"):
        pen: Penalty | None = getattr(obj, name)
        if pen is None:
            continue
        (Lz, Lt, Lc), n, last, _avail = table[name]
        W = as_matrix(pen.weight, n if square else None, n, name=f"objective.{name}.weight")
        steps = _steps(pen.steps, last, f"objective.{name}")
        if refs[name] is not None:
            Mr, mr = sig.maps[refs[name]]
        else:
            Mr, mr = np.zeros((n, problem.n_theta)), np.zeros(n)
        for k in steps:
            yield f"{name}[{k}]", Lz[k], Lt[k] - Mr, Lc[k] - mr, W
    if obj.terminal is not None:
        n = problem.model.n_x
        P = as_matrix(obj.terminal, n if square else None, n, name="objective.terminal")
        Mr, mr = sig.maps["r_states"]
        yield "terminal", sig.Xz[N], sig.Xt[N] - Mr, sig.Xc[N] - mr, P


def _constraint_rows(problem: Problem, sig: _Signals, step_modes=None):
    """Yield (a, b, s, label) rows ``a z_v ≤ b + s θ`` in the documented order.

    Steps beyond the signals' horizon (prefix programs) are left out; the
    step ranges are still validated against the problem's horizon N.
    """
    cons = problem.constraints
    table = _signal_table(problem, sig)
    N, n_avail = int(problem.horizon), sig.n_steps
    m = problem.model
    names = {"states": m.state_names, "inputs": m.input_names, "outputs": m.output_names,
             "delta_u": tuple(f"delta_{u}" for u in m.input_names)}
    for name in ("states", "inputs", "outputs", "delta_u"):
        bnd: Bounds | None = getattr(cons, name)
        if bnd is None:
            continue
        (Lz, Lt, Lc), n, last, avail = table[name]
        lb = as_vector(bnd.lb, n, name=f"constraints.{name}.lb")
        ub = as_vector(bnd.ub, n, name=f"constraints.{name}.ub")
        if np.any(np.isnan(lb)) or np.any(np.isnan(ub)):
            raise DimensionError(f"constraints.{name}: NaN bound")
        steps = _steps(bnd.steps, last, f"constraints.{name}")
        for k in steps:
            if k > avail:
                continue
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
        uses_u = bool(np.any(Eu))
        last = N if not uses_u else N - 1
        steps = _steps(poly.steps, last, f"constraints.polytopes[{j}]")
        for k in steps:
            if k > n_avail or (uses_u and k >= n_avail):
                continue
            if k < n_avail:
                Lz = Ex @ sig.Xz[k] + Eu @ sig.Uz[k]
                Lt = Ex @ sig.Xt[k] + Eu @ sig.Ut[k]
                Lc = Ex @ sig.Xc[k] + Eu @ sig.Uc[k]
            else:  # k = n_avail, only when Eu == 0
                Lz, Lt, Lc = Ex @ sig.Xz[k], Ex @ sig.Xt[k], Ex @ sig.Xc[k]
            for i in range(q):
                yield Lz[i], e[i] - Lc[i], -Lt[i], f"polytope{j}[{k}] row {i}"
    if step_modes is not None:
        for k, md in enumerate(step_modes):
            Lz = md.Ex @ sig.Xz[k] + md.Eu @ sig.Uz[k]
            Lt = md.Ex @ sig.Xt[k] + md.Eu @ sig.Ut[k]
            Lc = md.Ex @ sig.Xc[k] + md.Eu @ sig.Uc[k]
            for i in range(md.e.shape[0]):
                yield Lz[i], md.e[i] - Lc[i], -Lt[i], f"mode {md.name}[{k}] row {i}"


def _slack_rows(problem: Problem, sig: _Signals):
    """Slack variables and rows of the 1/∞-norm terms.

    Returns ``(names, rows)`` with rows ``(a_v, a_s, b, s, label)`` meaning
    ``a_v z_v + a_s z_s ≤ b + s θ`` (a_s a dense row over the slacks).
    """
    norm = _norm(problem)
    terms = list(_cost_terms(problem, sig))
    names, pending = [], []
    for label, L, M, c0, W in terms:
        nz_rows = np.flatnonzero(np.any(W != 0.0, axis=1))
        if not len(nz_rows):
            continue
        WL, WM, Wc = W @ L, W @ M, W @ c0
        sname = f"s_{label}"
        if norm == 1:
            for i in nz_rows:
                idx = len(names)
                names.append(f"{sname}[{i}]")
                pending.append((WL[i], idx, -Wc[i], -WM[i], f"{sname}[{i}] >= +row {i} of |W e|_1 ({label})"))
                pending.append((-WL[i], idx, Wc[i], WM[i], f"{sname}[{i}] >= -row {i} of |W e|_1 ({label})"))
        else:
            idx = len(names)
            names.append(sname)
            for i in nz_rows:
                pending.append((WL[i], idx, -Wc[i], -WM[i], f"{sname} >= +row {i} of |W e|_inf ({label})"))
                pending.append((-WL[i], idx, Wc[i], WM[i], f"{sname} >= -row {i} of |W e|_inf ({label})"))
    ns = len(names)
    rows = []
    for a_v, idx, b, s, lab in pending:
        a_s = np.zeros(ns)
        a_s[idx] = -1.0
        rows.append((a_v, a_s, b, s, lab))
    return tuple(names), rows


def _assemble(problem: Problem, sig: _Signals, step_modes, *, with_cost: bool, linear: bool,
              v_names: tuple):
    """Build the program (MPQP for a quadratic cost, else MPLP) from the signal stacks."""
    m = problem.model
    p, nv = problem.n_theta, sig.n_v
    rows = list(_constraint_rows(problem, sig, step_modes))
    s_names, s_rows = (_slack_rows(problem, sig) if (with_cost and linear) else ((), []))
    ns = len(s_names)
    nz = nv + ns
    A_rows, b_rows, S_rows = [], [], []
    for a, b, s, _lab in rows:
        A_rows.append(np.concatenate([a, np.zeros(ns)]))
        b_rows.append(b)
        S_rows.append(s)
    for a_v, a_s, b, s, _lab in s_rows:
        A_rows.append(np.concatenate([a_v, a_s]))
        b_rows.append(b)
        S_rows.append(s)
    if A_rows:
        Aq = np.array(A_rows, dtype=float).reshape(len(A_rows), nz)
        bq = np.array(b_rows, dtype=float)
        Sq = np.array(S_rows, dtype=float).reshape(len(A_rows), p)
    else:
        Aq, bq, Sq = np.zeros((0, nz)), np.zeros(0), np.zeros((0, p))

    nu = m.n_u
    if sig.n_steps:
        Uz0 = np.hstack([sig.Uz[0], np.zeros((nu, ns))])
        u0 = AffineMap.create(Uz0, sig.Ut[0], sig.Uc[0])
    else:  # a prefix of length 0: no input is fixed yet
        u0 = AffineMap.create(np.zeros((nu, nz)), np.zeros((nu, p)), np.zeros(nu))
    common = dict(theta_names=problem.theta_names, z_names=tuple(v_names) + s_names,
                  input_names=m.input_names, u0=u0)

    if not with_cost:
        return MPLP.create(np.zeros((nz, p)), np.zeros(nz), Aq, bq, Sq, problem.theta_lb, problem.theta_ub,
                           **common)
    if linear:
        c = np.concatenate([np.zeros(nv), np.ones(ns)])
        return MPLP.create(np.zeros((nz, p)), c, Aq, bq, Sq, problem.theta_lb, problem.theta_ub, **common)

    H = np.zeros((nz, nz))
    F = np.zeros((nz, p))
    c = np.zeros(nz)
    Y = np.zeros((p, p))
    d = np.zeros(p)
    r = 0.0
    for _label, L, M, c0, W in _cost_terms(problem, sig):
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
    return MPQP.create(H, F, c, Aq, bq, Sq, problem.theta_lb, problem.theta_ub, Y=Y, d=d, r=r, **common)


def _v_names(problem: Problem, n_steps: int, cont) -> tuple:
    names = [problem.model.input_names[i] for i in range(problem.model.n_u) if cont[i]]
    pre = "delta_" if problem.delta_u_form else ""
    return tuple(f"{pre}{name}[{k}]" for k in range(n_steps) for name in names)


def _row_labels(problem, sig, step_modes, with_cost, linear):
    labels = [row[3] for row in _constraint_rows(problem, sig, step_modes)]
    if with_cost and linear:
        labels += [row[4] for row in _slack_rows(problem, sig)[1]]
    return tuple(labels)


def constraint_labels(problem: Problem, sequence=None, prefix: bool = False) -> tuple:
    """Human-readable label of each constraint row of the compiled program, in order.

    LTI problems: the rows of :func:`compile_problem`; hybrid problems: the rows
    of :func:`compile_sequence` ``(problem, sequence, prefix)``.
    """
    _check_problem(problem)
    linear = _norm(problem) != 2
    if not problem.hybrid:
        return _row_labels(problem, _signals(problem), None, True, linear)
    if sequence is None:
        raise DimensionError("constraint_labels: a hybrid problem needs a sequence")
    step_modes, fixed = _resolve_sequence(problem, sequence, prefix)
    return _row_labels(problem, _signals(problem, step_modes, fixed), step_modes, not prefix, linear)


def compile_problem(problem: Problem):
    """Condense an MPC problem into its canonical program.

    Parameters
    ----------
    problem : Problem
        A fully resolved MPC problem.

    Returns
    -------
    MPQP
        ``lti-quadratic``: ``z = [v_0; …; v_{N−1}]`` (v = u, or Δu in Δu form),
        the rows ``A z ≤ b + S θ`` of every constraint (see the module
        docstring), and the objective ``½z'Hz + (Fθ+c)'z + ½θ'Yθ + d'θ + r``
        equal to the problem's J for every (z, θ). ``u0`` reads ``u_0 = v_0``
        (plain) or ``u_0 = u_prev + Δu_0`` (Δu form). θ box from the
        parameters' bounds.
    MPLP
        ``lti-linear``: the same v part followed by the slacks of the 1/∞-norm
        terms; for every ``z_v`` the minimum of the objective over the
        slacks equals J(θ, v).
    SequenceFamily
        ``hybrid-*``: ``choices`` from :func:`sequence_choices`, programs from
        :func:`compile_sequence`, ``inner_kind`` ``"mpqp"`` or ``"mplp"``.

    Raises
    ------
    DimensionError
        Wrong shapes, step ranges outside the horizon, unsupported norm.
    """
    _check_problem(problem)
    linear = _norm(problem) != 2
    if problem.hybrid:
        choices = sequence_choices(problem)
        if all(len(c) for c in choices):  # surface shape errors now, not in the backend
            compile_sequence(problem, tuple(0 for _ in choices))
        return SequenceFamily(
            problem=problem, choices=choices, theta_names=problem.theta_names,
            theta_lb=problem.theta_lb, theta_ub=problem.theta_ub,
            input_names=problem.model.input_names, inner_kind="mplp" if linear else "mpqp",
        )
    sig = _signals(problem)
    return _assemble(problem, sig, None, with_cost=True, linear=linear,
                     v_names=_v_names(problem, int(problem.horizon), np.ones(problem.model.n_u, bool)))


# -------------------------------------------------------------- hybrid problems
_choices_cache: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _bounds_at(bnd: Bounds | None, n: int, k: int):
    """(lb, ub) of a bound at step k (±inf when it does not apply there)."""
    if bnd is None or k not in bnd.steps.steps():
        return np.full(n, -np.inf), np.full(n, np.inf)
    return (np.asarray(bnd.lb, dtype=float).reshape(n), np.asarray(bnd.ub, dtype=float).reshape(n))


def _value_sets(problem: Problem, k: int, kinds) -> list:
    nu = problem.model.n_u
    lb, ub = _bounds_at(problem.constraints.inputs, nu, k)
    sets = []
    for i, kind in enumerate(kinds):
        if kind == "continuous":
            continue
        lo = max(lb[i], 0.0) if kind == "binary" else lb[i]
        hi = min(ub[i], 1.0) if kind == "binary" else ub[i]
        if not (np.isfinite(lo) and np.isfinite(hi)):
            raise EmpcError(
                f"input {problem.model.input_names[i]!r} is integer but has no finite bounds at step {k}: "
                "integer inputs need constraints.inputs bounds on every step"
            )
        vals = list(range(int(math.ceil(lo - 1e-9)), int(math.floor(hi + 1e-9)) + 1))
        sets.append(vals)
    return sets


def _structurally_possible(problem: Problem, k: int, mode: Mode, kinds, values) -> bool:
    """Whether (mode, integer values) can hold at step k: one LP over domain ∩ step-k bounds."""
    from scipy.optimize import linprog

    m = problem.model
    nx, nu = m.n_x, m.n_u
    cont = np.array([kd == "continuous" for kd in kinds])
    ubar = np.zeros(nu)
    ubar[~cont] = values
    nc = int(cont.sum())
    cons = problem.constraints
    A_rows, b_rows = [], []

    def add(Gx, Gu, h):  # Gx x + Gu u ≤ h  with u = [u_c, ubar]
        Gx = np.atleast_2d(Gx)
        Gu = np.atleast_2d(Gu)
        if Gx.shape[0] == 0:
            return
        A_rows.append(np.hstack([Gx, Gu[:, cont]]))
        b_rows.append(h - Gu[:, ~cont] @ ubar[~cont])

    add(mode.Ex, mode.Eu, mode.e)
    N = int(problem.horizon)
    # state bounds at step k, and the x_0 range over the θ box
    xl, xu = _bounds_at(cons.states, nx, k)
    if k == 0:
        Mx, mx = theta_maps(problem)["x0"]
        lo, hi = problem.theta_lb, problem.theta_ub
        xl = np.maximum(xl, mx + np.minimum(Mx * lo, Mx * hi).sum(axis=1))
        xu = np.minimum(xu, mx + np.maximum(Mx * lo, Mx * hi).sum(axis=1))
    ul, uu = _bounds_at(cons.inputs, nu, k)
    yl, yu = _bounds_at(cons.outputs, m.n_y, k)
    for G, Gu, lo, hi in ((np.eye(nx), np.zeros((nx, nu)), xl, xu), (np.zeros((nu, nx)), np.eye(nu), ul, uu),
                          (mode.C, mode.D, yl, yu)):
        fu, fl = np.isfinite(hi), np.isfinite(lo)
        add(G[fu], Gu[fu], hi[fu])
        add(-G[fl], -Gu[fl], -lo[fl])
    for poly in cons.polytopes:
        if k in poly.steps.steps() and k < N:
            Ex = np.asarray(poly.Ex, dtype=float).reshape(-1, nx)
            add(Ex, np.asarray(poly.Eu, dtype=float).reshape(Ex.shape[0], nu), np.asarray(poly.e, dtype=float).reshape(-1))
    if not A_rows:
        return True
    Aub = np.vstack(A_rows)
    bub = np.concatenate(b_rows)
    bub = bub + _STRUCT_TOL * np.maximum(1.0, np.abs(bub))
    if Aub.shape[1] == 0:
        return bool(np.all(bub >= 0))
    res = linprog(np.zeros(Aub.shape[1]), A_ub=Aub, b_ub=bub, bounds=[(None, None)] * Aub.shape[1], method="highs")
    return res.status != 2  # only a proven infeasibility drops the combination


def sequence_choices(problem: Problem) -> tuple:
    """``choices[k]``: the labels ``(mode_index, values)`` possible at step k (see the module docstring).

    Cached per Problem object.
    """
    cached = _choices_cache.get(problem)
    if cached is not None:
        return cached
    _check_problem(problem)
    kinds = _input_kinds(problem)
    modes = _modes(problem)
    N = int(problem.horizon)
    out = []
    for k in range(N):
        sets = _value_sets(problem, k, kinds)
        n_comb = len(modes) * math.prod(len(s) for s in sets)
        if n_comb > _MAX_CHOICES:
            raise EmpcError(f"step {k}: {n_comb} discrete choices (modes × integer values) is too many to enumerate")
        step = []
        for mi, mode in enumerate(modes):
            for values in itertools.product(*sets):
                if _structurally_possible(problem, k, mode, kinds, values):
                    step.append((mi, tuple(int(v) for v in values)))
        out.append(tuple(step))
    choices = tuple(out)
    _choices_cache[problem] = choices
    return choices


def _resolve_sequence(problem: Problem, sequence, prefix: bool):
    """(step modes, fixed values per step) of a sequence of indices into choices[k] or of labels."""
    N = int(problem.horizon)
    seq = tuple(sequence)
    if prefix:
        if len(seq) > N:
            raise DimensionError(f"prefix: expected at most {N} steps, got {len(seq)}")
    elif len(seq) != N:
        raise DimensionError(f"sequence: expected {N} steps, got {len(seq)}")
    kinds = _input_kinds(problem)
    cont = np.array([kd == "continuous" for kd in kinds])
    n_int = int((~cont).sum())
    modes = _modes(problem)
    choices = None
    step_modes, fixed = [], []
    for k, item in enumerate(seq):
        if isinstance(item, (int, np.integer)) and not isinstance(item, bool):
            if choices is None:
                choices = sequence_choices(problem)
            if not 0 <= int(item) < len(choices[k]):
                raise DimensionError(f"sequence[{k}]: index {item} outside 0..{len(choices[k]) - 1}")
            label = choices[k][int(item)]
        else:
            label = item
        try:
            mi, values = label
            mi = int(mi)
            values = tuple(values)
        except (TypeError, ValueError):
            raise DimensionError(f"sequence[{k}]: expected an index or a (mode_index, values) label, got {item!r}") from None
        if not 0 <= mi < len(modes):
            raise DimensionError(f"sequence[{k}]: mode index {mi} outside 0..{len(modes) - 1}")
        if len(values) != n_int:
            raise DimensionError(f"sequence[{k}]: expected {n_int} integer values, got {len(values)}")
        fk = np.full(problem.model.n_u, np.nan)
        fk[~cont] = np.asarray(values, dtype=float)
        step_modes.append(modes[mi])
        fixed.append(fk)
    if not seq:
        fixed = []
    return tuple(step_modes), fixed


def compile_sequence(problem: Problem, sequence, prefix: bool = False):
    """The convex program of a hybrid problem with the discrete choices of ``sequence`` fixed.

    Parameters
    ----------
    problem : Problem
        A hybrid problem (also accepted: an LTI one, then every label is ``(0, ())``).
    sequence : tuple
        One entry per step: an index into ``sequence_choices(problem)[k]`` or a
        ``(mode_index, values)`` label. Length N, or at most N with ``prefix``.
    prefix : bool
        Keep only the dynamics and the constraints of steps < len(sequence)
        (state constraints up to x_len), with zero cost: an :class:`MPLP`
        feasibility program.

    Returns
    -------
    MPQP (2-norm) or MPLP (1/∞ norm, and every prefix)
        z = the continuous inputs (or their Δu) step-major, then slacks; the
        chosen modes' domains as rows after the problem's constraints; ``u0``
        returns every input in input order (fixed integer values in ``uc``).
        With no continuous input and a 2-norm cost, n_z = 0.
    """
    _check_problem(problem)
    linear = _norm(problem) != 2
    step_modes, fixed = _resolve_sequence(problem, sequence, prefix)
    sig = _signals(problem, step_modes, fixed)
    kinds = _input_kinds(problem)
    cont = np.array([kd == "continuous" for kd in kinds])
    return _assemble(problem, sig, step_modes, with_cost=not prefix, linear=linear,
                     v_names=_v_names(problem, len(step_modes), cont))


def sequence_inputs(problem: Problem, sequence, z, theta) -> np.ndarray:
    """The (N, n_u) input trajectory u_0..u_{N−1} of a fixed-sequence program's z at θ."""
    step_modes, fixed = _resolve_sequence(problem, sequence, False)
    sig = _signals(problem, step_modes, fixed)
    z = np.asarray(z, dtype=float)[: sig.n_v]
    theta = as_vector(theta, problem.n_theta, name="theta")
    return np.einsum("kiz,z->ki", sig.Uz, z) + np.einsum("kit,t->ki", sig.Ut, theta) + sig.Uc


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


def predict(problem: Problem, theta, v_sequence, modes=None, return_modes: bool = False):
    """Simulate the prediction model from θ and a decision sequence.

    Parameters
    ----------
    problem : Problem
    theta : (p,) array
    v_sequence : (N, n_u) or (N·n_u,) array
        u_k (plain form) or Δu_k (Δu form) of *every* input, step-major.
    modes : sequence of N mode indices, optional
        PWA models: the mode of each step. Default: the first mode whose
        domain contains (x_k, u_k) (:meth:`Mode.contains`, tolerance 1e-9);
        :class:`EmpcError` when none does.
    return_modes : bool
        Also return the (N,) array of the modes used (zeros for LTI).

    Returns
    -------
    x_traj : (N+1, n_x) array — x_0 … x_N
    u_traj : (N, n_u) array — u_0 … u_{N−1}
    y_traj : (N, n_y) array — y_k = C x_k + D u_k, k = 0 … N−1
    (mode_traj : (N,) int array, with ``return_modes``)
    """
    m = problem.model
    N = int(problem.horizon)
    parts, u = _inputs_from(problem, theta, v_sequence)
    x = np.zeros((N + 1, m.n_x))
    y = np.zeros((N, m.n_y))
    x[0] = parts["x0"]
    used = np.zeros(N, dtype=int)
    all_modes = _modes(problem) if isinstance(m, PWAModel) else None
    if modes is not None and len(modes) != N:
        raise DimensionError(f"modes: expected {N} entries, got {len(modes)}")
    for k in range(N):
        if all_modes is None:
            A, B, f, C, D = m.A, m.B, m.f, m.C, m.D
        else:
            if modes is not None:
                mi = int(modes[k])
            else:
                mi = next((i for i, md in enumerate(all_modes) if md.contains(x[k], u[k])), None)
                if mi is None:
                    raise EmpcError(f"predict: no mode of the PWA model contains (x_{k}, u_{k}) = ({x[k]}, {u[k]})")
            used[k] = mi
            md = all_modes[mi]
            A, B, f, C, D = md.A, md.B, md.f, md.C, md.D
        x[k + 1] = A @ x[k] + B @ u[k] + f
        y[k] = C @ x[k] + D @ u[k]
    if return_modes:
        return x, u, y, used
    return x, u, y


def _delta_u(problem: Problem, theta, u: np.ndarray) -> np.ndarray:
    prev = problem.split_theta(theta)["u_prev"]
    return np.diff(np.vstack([prev[None, :], u]), axis=0)


_term = penalty_value  # the data model defines what one cost term is


def cost(problem: Problem, theta, v_sequence, modes=None) -> float:
    """The MPC cost J evaluated directly on the predicted trajectory (no ½ factor).

    norm 2: ``J = Σ_{k∈steps} [‖x_k − r_x‖²_Q + ‖y_k − r_y‖²_Qy + ‖u_k − r_u‖²_R + ‖Δu_k‖²_RΔ] + ‖x_N − r_x‖²_P``;
    norm 1/∞: every ``‖e‖²_W`` becomes ``‖W e‖_p``. ``modes`` as in :func:`predict`.
    """
    obj = problem.objective
    norm = _norm(problem)
    N = int(problem.horizon)
    x, u, y = predict(problem, theta, v_sequence, modes=modes)
    du = _delta_u(problem, theta, u)
    parts = problem.split_theta(theta)
    sigs = {"states": (x, parts["r_states"]), "outputs": (y, parts["r_outputs"]),
            "inputs": (u, parts["r_inputs"]), "delta_u": (du, None)}
    total = 0.0
    for name, (traj, ref) in sigs.items():
        pen = getattr(obj, name)
        if pen is None:
            continue
        W = np.asarray(pen.weight, dtype=float).reshape(-1, traj.shape[1])
        for k in pen.steps.steps():
            e = traj[k] - ref if ref is not None else traj[k]
            total += _term(e, W, norm)
    if obj.terminal is not None:
        e = x[N] - parts["r_states"]
        total += _term(e, np.asarray(obj.terminal, dtype=float).reshape(-1, x.shape[1]), norm)
    return total


def constraint_residuals(problem: Problem, theta, v_sequence, modes=None) -> np.ndarray:
    """Signed residuals ``g − bound`` of every constraint on the predicted trajectory.

    Same rows and order as the problem-constraint rows of :func:`compile_problem`
    / :func:`compile_sequence` (``≤ 0`` means satisfied; mode-domain and slack
    rows, which come after them, are not included), but evaluated directly from
    :func:`predict`, so ``program.A z − b − S θ`` restricted to those rows is a
    check of the condensing. ``modes`` as in :func:`predict`.
    """
    cons = problem.constraints
    m = problem.model
    x, u, y = predict(problem, theta, v_sequence, modes=modes)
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
