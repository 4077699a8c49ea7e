r"""Online MPC solver plugin built on cvxpy (entry point ``empc.solvers: cvxpy``).

The MPC problem is formulated **directly** from the :class:`~empc_cli.problem.Problem`
— states ``x_0..x_N`` and inputs ``u_0..u_{N−1}`` are cvxpy Variables, the
dynamics are equality constraints — and *not* through
:mod:`empc_cli.compile`, so that comparing this solver with the condensed
program (or with an explicit law computed from it) is an independent check.

Speed
    The cvxpy problem is built once per Problem object (cache keyed by
    ``id`` and validated with a weak reference) with a ``cp.Parameter`` for θ;
    it is DPP-compliant, so repeated solves skip canonicalisation. (The cached
    model is mutated per solve: not thread-safe — use processes for parallel
    verification.)

Problem kinds
    ``lti-quadratic`` (2-norm, a QP) and ``lti-linear`` (1/∞ norms written
    directly as ``cp.norm1``/``cp.norm_inf`` of ``W (v_k − r)`` per step — no
    slack variables of ours — an LP). Hybrid problems are not handled here.

Solver
    QPs: ``DAQP`` when cvxpy has it (exact active-set solutions), else
    ``CLARABEL`` with tolerances 1e-10; CLARABEL is also the fallback when the
    first answer does not pass the re-check. LPs: ``HIGHS`` (simplex: a vertex
    solution; silent), else/fallback ``CLARABEL`` (tight tolerances).

Fixed first input
    ``solve(problem, θ, u0=v)`` adds the equality ``u_0 = v`` (in Δu form
    this is ``Δu_0 = v − u_prev``); the returned trajectory has ``u_0 = v``
    exactly, and the re-check, the phase-1 LP and the cost all include it
    (``u_0`` is not relaxed). An infeasible ``v`` gives INFEASIBLE.

Re-check (the solver's status is not trusted)
    From the returned input sequence the trajectory is re-simulated with the
    model, every constraint is evaluated on it and the cost J is recomputed
    (no ½ factor, exactly the Problem's definition; ``‖W e‖_1``/``‖W e‖_∞``
    terms for norm 1/∞). A row ``g ≤ h`` counts as
    satisfied when ``(g − h) / scale ≤ FEAS_TOL`` with ``scale = max(1, |h|)``
    (polytope rows: ``max(1, |e_i|, ‖[Ex_i Eu_i]‖_∞)``) and ``FEAS_TOL = 1e-7``.

Feasibility decision (what ``verify`` compares NaNs against)
    θ is **feasible** iff some input sequence violates no constraint by more
    than ``FEAS_TOL`` (scaled as above). The witness is the QP solution when
    it passes the re-check (→ OPTIMAL). Otherwise — the solver said
    infeasible, was inaccurate, or its answer fails the re-check — a phase-1
    LP ``min t s.t. (g − h)/scale ≤ t, t ≥ −1`` (CLARABEL, else HiGHS) decides:
    its re-simulated maximal scaled violation ``t̂`` > FEAS_TOL → INFEASIBLE;
    otherwise the QP is re-solved with every row relaxed by ``t̂`` and that
    solution is returned (OPTIMAL if it passes the re-check at FEAS_TOL). So
    near the boundary of the feasible set the answer is the same whichever
    QP solver was used, and it is decided by one documented number.
    :func:`feasibility_margin` returns ``t̂`` itself (negative inside the
    feasible set, positive outside), so a verifier can leave out θ within a
    band of the boundary.

Also :func:`solve_mpqp` solves a canonical :class:`~empc_cli.program.MPQP` at
θ with the ``daqp`` package directly (fallback cvxpy/CLARABEL) — the online
QP of the condensed form, used by tests and benchmarks.
"""

from __future__ import annotations

import importlib.util
import warnings
import weakref
from collections import OrderedDict

import numpy as np

from empc_cli.arrays import as_vector
from empc_cli.plugin_api import Capabilities, OnlineResult, Status
from empc_cli.problem import penalty_value

__all__ = ["solver", "CvxpySolver", "solve_mpqp", "feasibility_margin", "FEAS_TOL"]

__version__ = "0.1.0"

FEAS_TOL = 1e-7
"""Scaled constraint-violation tolerance of the re-check and the feasibility decision."""

_CLARABEL_OPTS = dict(tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10, tol_ktratio=1e-8,
                      tol_infeas_abs=1e-10, tol_infeas_rel=1e-10, max_iter=500)
_DAQP_OPTS = dict(primal_tol=1e-10, dual_tol=1e-12, iter_limit=10_000)
_CACHE_SIZE = 32


# ------------------------------------------------------------------ helpers
def _sqrt_psd(W, label):
    """L with L'L = (W + W')/2; raises ValueError if W is not positive semidefinite."""
    W = np.asarray(W, dtype=float)
    Ws = 0.5 * (W + W.T)
    lam, V = np.linalg.eigh(Ws)
    scale = max(1.0, float(np.abs(lam).max(initial=0.0)))
    if lam.min(initial=0.0) < -1e-9 * scale:
        raise ValueError(f"{label}: weight is not positive semidefinite (eigenvalue {lam.min():.3g})")
    keep = lam > 1e-14 * scale
    return (np.sqrt(lam[keep])[:, None] * V[:, keep].T)


def _bound_rows(bounds, n):
    lb = np.asarray(bounds.lb, dtype=float).reshape(-1)
    ub = np.asarray(bounds.ub, dtype=float).reshape(-1)
    if lb.shape != (n,) or ub.shape != (n,):
        raise ValueError(f"bounds: expected {n} entries, got {lb.shape[0]} / {ub.shape[0]}")
    return lb, ub


def _simulate(problem, parts, U):
    m = problem.model
    N = int(problem.horizon)
    X = np.zeros((N + 1, m.n_x))
    X[0] = parts["x0"]
    for k in range(N):
        X[k + 1] = m.A @ X[k] + m.B @ U[k] + m.f
    Yo = X[:N] @ m.C.T + U @ m.D.T
    DU = np.diff(np.vstack([parts["u_prev"][None, :], U]), axis=0)
    return X, Yo, DU


def _max_violation(problem, parts, U) -> float:
    """Largest scaled violation of any constraint along the re-simulated trajectory (−inf if none)."""
    X, Yo, DU = _simulate(problem, parts, U)
    cons = problem.constraints
    m = problem.model
    sig = {"states": X, "inputs": U, "outputs": Yo, "delta_u": DU}
    dims = {"states": m.n_x, "inputs": m.n_u, "outputs": m.n_y, "delta_u": m.n_u}
    worst = -np.inf
    for name in ("states", "inputs", "outputs", "delta_u"):
        b = getattr(cons, name)
        if b is None:
            continue
        lb, ub = _bound_rows(b, dims[name])
        ks = list(b.steps.steps())
        if not ks:
            continue
        S = sig[name][ks]
        fu, fl = np.isfinite(ub), np.isfinite(lb)
        if fu.any():
            worst = max(worst, float(((S[:, fu] - ub[fu]) / np.maximum(1.0, np.abs(ub[fu]))).max()))
        if fl.any():
            worst = max(worst, float(((lb[fl] - S[:, fl]) / np.maximum(1.0, np.abs(lb[fl]))).max()))
    N = int(problem.horizon)
    for poly in cons.polytopes:
        Ex = np.asarray(poly.Ex, dtype=float).reshape(-1, m.n_x)
        Eu = np.asarray(poly.Eu, dtype=float).reshape(Ex.shape[0], m.n_u)
        e = np.asarray(poly.e, dtype=float).reshape(-1)
        sc = np.maximum.reduce([np.ones_like(e), np.abs(e), np.abs(np.hstack([Ex, Eu])).max(axis=1, initial=0.0)])
        for k in poly.steps.steps():
            g = Ex @ X[k] + (Eu @ U[k] if k < N else 0.0)
            worst = max(worst, float(((g - e) / sc).max(initial=-np.inf)))
    return worst


def _cost(problem, parts, U) -> float:
    """J recomputed from the re-simulated trajectory (no ½ factor)."""
    X, Yo, DU = _simulate(problem, parts, U)
    obj = problem.objective
    norm = _norm_of(problem)
    total = 0.0
    for name, traj, ref in (("states", X, parts["r_states"]), ("outputs", Yo, parts["r_outputs"]),
                            ("inputs", U, parts["r_inputs"]), ("delta_u", DU, None)):
        pen = getattr(obj, name)
        if pen is None:
            continue
        W = np.asarray(pen.weight, dtype=float).reshape(-1, traj.shape[1])
        for k in pen.steps.steps():
            e = traj[k] - ref if ref is not None else traj[k]
            total += _term(e, W, norm)
    if obj.terminal is not None:
        e = X[int(problem.horizon)] - parts["r_states"]
        total += _term(e, np.asarray(obj.terminal, dtype=float).reshape(-1, X.shape[1]), norm)
    return total


def _norm_of(problem):
    """2, 1 or inf; ValueError otherwise."""
    norm = problem.objective.norm
    try:
        val = float(norm)
    except (TypeError, ValueError):
        raise ValueError(f"objective.norm: expected 1, 2 or inf, got {norm!r}") from None
    if val in (1.0, 2.0):
        return int(val)
    if np.isinf(val) and val > 0:
        return np.inf
    raise ValueError(f"objective.norm: expected 1, 2 or inf, got {norm!r}")


_term = penalty_value  # the data model defines what one cost term is


# -------------------------------------------------------------- formulation
class _Formulation:
    """The cvxpy model of one Problem: the QP/LP and (lazily) its phase-1 LP, each with and without u_0 fixed."""

    def __init__(self, problem):
        import cvxpy as cp

        self.cp = cp
        self.ref = weakref.ref(problem)
        m = problem.model
        N = int(problem.horizon)
        if N < 1:
            raise ValueError(f"horizon: expected N ≥ 1, got {N}")
        self.norm = _norm_of(problem)
        self.linear = self.norm != 2
        self.N, self.nx, self.nu = N, m.n_x, m.n_u
        p = problem.n_theta
        maps = problem.theta_maps()
        if p == 0:  # keep a (dummy) parameter so the problem stays parametric
            maps = {k: (np.zeros((M.shape[0], 1)), c) for k, (M, c) in maps.items()}
        self.p = p
        self.theta = cp.Parameter(max(p, 1), name="theta")
        self.relax = cp.Parameter(nonneg=True, name="relax", value=0.0)
        self.u0fix = cp.Parameter(m.n_u, name="u0_fixed", value=np.zeros(m.n_u))
        self.maps = maps
        self._problem = problem
        self.built = {}  # (which, fixed) -> (cvxpy Problem, U variable); built on first need
        self.built[("qp", False)] = self._build(mode="qp")
        self.qp, self.U = self.built[("qp", False)]
        self.solvers = cp.installed_solvers()
        self._problem = None  # do not keep the problem alive through the cache

    def _affine(self, key):
        M, c = self.maps[key]
        return M @ self.theta + c

    def _build(self, mode, fixed=False):
        cp = self.cp
        prob = self._problem
        m, N = prob.model, self.N
        X = cp.Variable((N + 1, m.n_x), name="x")
        U = cp.Variable((N, m.n_u), name="u")
        cons = [X[0] == self._affine("x0"),
                X[1:] == X[:-1] @ m.A.T + U @ m.B.T + np.tile(m.f, (N, 1))]
        if fixed:
            cons.append(U[0] == self.u0fix)
        uprev = cp.reshape(self._affine("u_prev"), (1, m.n_u), order="C")
        DU = U - (uprev if N == 1 else cp.vstack([uprev, U[:-1]]))
        Yo = X[:N] @ m.C.T + U @ m.D.T
        sig = {"states": X, "inputs": U, "outputs": Yo, "delta_u": DU}
        dims = {"states": m.n_x, "inputs": m.n_u, "outputs": m.n_y, "delta_u": m.n_u}
        last = {"states": N, "inputs": N - 1, "outputs": N - 1, "delta_u": N - 1}

        t = cp.Variable(name="t") if mode == "lp" else None
        slack = t if mode == "lp" else self.relax

        def ineq(expr, h, scale):  # expr ≤ h (+ slack · scale)
            cons.append(expr <= h + slack * scale)

        c = prob.constraints
        for name in ("states", "inputs", "outputs", "delta_u"):
            b = getattr(c, name)
            if b is None:
                continue
            lb, ub = _bound_rows(b, dims[name])
            ks = b.steps.steps()
            if not len(ks):
                continue
            if ks.start < 0 or ks.stop - 1 > last[name]:
                raise ValueError(f"constraints.{name}.steps: {b.steps.first}..{b.steps.last} outside 0..{last[name]}")
            S = sig[name][ks.start:ks.stop]
            n_k = len(ks)
            fu = np.flatnonzero(np.isfinite(ub))
            fl = np.flatnonzero(np.isfinite(lb))
            if len(fu):
                h = np.tile(ub[fu], (n_k, 1))
                ineq(S[:, fu], h, np.maximum(1.0, np.abs(h)))
            if len(fl):
                h = np.tile(-lb[fl], (n_k, 1))
                ineq(-S[:, fl], h, np.maximum(1.0, np.abs(h)))
        for j, poly in enumerate(c.polytopes):
            Ex = np.asarray(poly.Ex, dtype=float).reshape(-1, m.n_x)
            Eu = np.asarray(poly.Eu, dtype=float).reshape(Ex.shape[0], m.n_u)
            e = np.asarray(poly.e, dtype=float).reshape(-1)
            sc = np.maximum.reduce([np.ones_like(e), np.abs(e), np.abs(np.hstack([Ex, Eu])).max(axis=1, initial=0.0)])
            for k in poly.steps.steps():
                if k < 0 or k > N or (k == N and np.any(Eu)):
                    raise ValueError(f"constraints.polytopes[{j}].steps: step {k} outside the horizon")
                g = Ex @ X[k] + (Eu @ U[k] if k < N else 0)
                ineq(g, e, sc)

        if mode == "lp":
            # t ≥ −1 keeps the LP bounded when the constraints can be made slack
            return cp.Problem(cp.Minimize(t), cons + [t >= -1.0]), U

        obj = prob.objective
        terms = []
        refs = {"states": "r_states", "outputs": "r_outputs", "inputs": "r_inputs", "delta_u": None}
        last_pen = {"states": N, "inputs": N - 1, "outputs": N - 1, "delta_u": N - 1}
        for name in ("states", "outputs", "inputs", "delta_u"):
            pen = getattr(obj, name)
            if pen is None:
                continue
            ks = pen.steps.steps()
            if not len(ks):
                continue
            if ks.start < 0 or ks.stop - 1 > last_pen[name]:
                raise ValueError(f"objective.{name}.steps: {pen.steps.first}..{pen.steps.last} outside 0..{last_pen[name]}")
            if self.linear:
                L = np.asarray(pen.weight, dtype=float)
                if L.ndim != 2 or L.shape[1] != dims[name]:
                    raise ValueError(f"objective.{name}.weight: expected m×{dims[name]}, got shape {L.shape}")
                L = L[np.any(L != 0.0, axis=1)]
            else:
                L = _sqrt_psd(pen.weight, f"objective.{name}")
            if L.shape[0] == 0:
                continue
            E = sig[name][ks.start:ks.stop]
            if refs[name] is not None:
                r = cp.reshape(self._affine(refs[name]), (1, dims[name]), order="C")
                E = E - np.ones((len(ks), 1)) @ r
            if not self.linear:
                terms.append(cp.sum_squares(E @ L.T))
            elif self.norm == 1:
                terms.append(cp.sum(cp.abs(E @ L.T)))
            else:  # Σ_k ‖W e_k‖_∞
                terms.append(cp.sum(cp.max(cp.abs(E @ L.T), axis=1)))
        if obj.terminal is not None:
            if self.linear:
                L = np.asarray(obj.terminal, dtype=float)
                if L.ndim != 2 or L.shape[1] != m.n_x:
                    raise ValueError(f"objective.terminal: expected m×{m.n_x}, got shape {L.shape}")
                L = L[np.any(L != 0.0, axis=1)]
            else:
                L = _sqrt_psd(obj.terminal, "objective.terminal")
            if L.shape[0]:
                e = L @ (X[N] - self._affine("r_states"))
                terms.append(cp.sum_squares(e) if not self.linear else cp.norm(e, 1 if self.norm == 1 else "inf"))
        objective = cp.Minimize(cp.sum(cp.hstack(terms)) if terms else cp.Constant(0.0))
        qp = cp.Problem(objective, cons)
        if not qp.is_dcp(dpp=True):  # pragma: no cover - defensive
            raise ValueError("internal: the cvxpy formulation is not DPP")
        return qp, U

    def get(self, problem, which, fixed=False):
        """(cvxpy Problem, U variable) of ``which`` ("qp": the MPC problem, "lp": phase 1), u_0 fixed or not."""
        key = (which, bool(fixed))
        if key not in self.built:
            self._problem = problem
            try:
                self.built[key] = self._build(mode=which, fixed=fixed)
            finally:
                self._problem = None
        return self.built[key]

    def ensure_lp(self, problem):
        return self.get(problem, "lp")[0]


_cache: "OrderedDict[int, _Formulation]" = OrderedDict()


def _formulation(problem) -> _Formulation:
    key = id(problem)
    form = _cache.get(key)
    if form is not None and form.ref() is problem:
        _cache.move_to_end(key)
        return form
    form = _Formulation(problem)
    _cache[key] = form
    while len(_cache) > _CACHE_SIZE:
        _cache.popitem(last=False)
    return form


_highs_quiet = False


def _quiet_highs() -> None:
    """highspy prints a banner to stdout when its first ``Highs()`` is built; build that one silently."""
    global _highs_quiet
    if _highs_quiet:
        return
    _highs_quiet = True
    try:
        from empc_cli.highs import new_highs

        new_highs()
    except ImportError:  # cvxpy's HIGHS interface will report it
        return


def _run(form: _Formulation, problem, which: str, solver: str, fixed: bool = False):
    """Solve the QP or LP with ``solver``; returns (cvxpy status or 'exception: …', U or None)."""
    cp = form.cp
    prob, Uvar = form.get(problem, which, fixed)
    opts = {"DAQP": _DAQP_OPTS, "CLARABEL": _CLARABEL_OPTS}.get(solver, {})
    if solver == "HIGHS":
        _quiet_highs()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "may be inaccurate": we re-check anyway
            prob.solve(solver=solver, warm_start=False, **dict(opts))
    except (cp.error.SolverError, ValueError, ArithmeticError) as exc:
        return f"exception: {exc}", None
    U = Uvar.value
    if U is None or not np.all(np.isfinite(U)):
        U = None
    elif fixed:  # u_0 = given is an equality of the model: snap the solver's rounding
        U = np.array(U, dtype=float).reshape(form.N, form.nu)
        U[0] = form.u0fix.value
    return str(prob.status), U


# ------------------------------------------------------------------ plugin
class CvxpySolver:
    """Online MPC solver (direct sparse formulation in cvxpy); see the module docstring."""

    name = "cvxpy"
    version = __version__
    capabilities = Capabilities(
        problems=frozenset({"lti-quadratic", "lti-linear"}),
        requires=("cvxpy",),
        notes=(f"direct formulation; QPs: DAQP (else CLARABEL), LPs (1/inf norms): HIGHS (else CLARABEL); "
               f"optional fixed u0; feasibility tolerance {FEAS_TOL:g} (scaled)"),
    )
    feas_tol = FEAS_TOL

    def available(self) -> bool:
        return importlib.util.find_spec("cvxpy") is not None

    def feasibility_margin(self, problem, theta, u0=None) -> float:
        """Signed scaled constraint margin at θ (see :func:`feasibility_margin`); verify uses it at boundaries."""
        return feasibility_margin(problem, theta, u0=u0)

    def _qp_solvers(self, form):
        if form.linear:
            order = [s for s in ("HIGHS", "CLARABEL") if s in form.solvers]
            return order or [s for s in ("SCIPY", "SCS") if s in form.solvers][:1]
        order = [s for s in ("DAQP", "CLARABEL") if s in form.solvers]
        return order or [s for s in ("OSQP", "SCS") if s in form.solvers][:1]

    def _relaxed_solvers(self, form):
        order = self._qp_solvers(form)
        return order if form.linear else order[::-1]  # QPs: CLARABEL first then; LPs: HiGHS still

    @staticmethod
    def _accept(form, problem, parts, U):
        if U is None:
            return None
        U = np.asarray(U, dtype=float).reshape(form.N, form.nu)
        viol = _max_violation(problem, parts, U)
        return (U, viol) if viol <= FEAS_TOL else None

    def solve(self, problem, theta, u0=None) -> OnlineResult:
        """Solve the MPC problem at θ (with ``u0``: u_0 fixed to it); see the module docstring."""
        if getattr(problem, "kind", None) not in self.capabilities.problems:
            return OnlineResult(Status.ERROR, message=f"cvxpy solver: unsupported problem kind {getattr(problem, 'kind', None)!r}")
        try:
            theta = as_vector(theta, problem.n_theta, name="theta")
        except ValueError as exc:
            return OnlineResult(Status.ERROR, message=str(exc))
        if not np.all(np.isfinite(theta)):
            return OnlineResult(Status.ERROR, message="theta: contains NaN or inf")
        fixed = u0 is not None
        if fixed:
            try:
                u0 = as_vector(u0, problem.model.n_u, name="u0")
            except ValueError as exc:
                return OnlineResult(Status.ERROR, message=str(exc))
            if not np.all(np.isfinite(u0)):
                return OnlineResult(Status.ERROR, message="u0: contains NaN or inf")
        try:
            form = _formulation(problem)
        except ValueError as exc:
            return OnlineResult(Status.ERROR, message=f"cvxpy solver: {exc}")
        parts = problem.split_theta(theta)
        form.theta.value = theta if form.p else np.zeros(1)
        form.relax.value = 0.0
        if fixed:
            form.u0fix.value = u0

        notes = []
        for solver_name in self._qp_solvers(form):
            status, U = _run(form, problem, "qp", solver_name, fixed)
            notes.append(f"{solver_name}: {status}")
            if status in ("optimal", "optimal_inaccurate"):
                ok = self._accept(form, problem, parts, U)
                if ok is not None:
                    return self._result(problem, parts, ok[0], ", ".join(notes))
                notes[-1] += " (failed the re-check)"
            if status in ("infeasible", "infeasible_inaccurate"):
                break  # the phase-1 LP confirms or overrides it below

        # Decide feasibility with the phase-1 LP.
        t_hat, why = self._phase1(form, problem, parts, fixed)
        notes.append(why)
        if t_hat is None:
            return OnlineResult(Status.ERROR, message="; ".join(notes))
        if t_hat > FEAS_TOL:
            return OnlineResult(Status.INFEASIBLE, message="; ".join(notes))
        form.relax.value = min(max(t_hat, 0.0), FEAS_TOL)
        try:
            for solver_name in self._relaxed_solvers(form):  # QPs: CLARABEL first now
                status, U = _run(form, problem, "qp", solver_name, fixed)
                notes.append(f"{solver_name} (relaxed by {form.relax.value:.1e}): {status}")
                if status in ("optimal", "optimal_inaccurate"):
                    ok = self._accept(form, problem, parts, U)
                    if ok is not None:
                        return self._result(problem, parts, ok[0], "; ".join(notes))
        finally:
            form.relax.value = 0.0
        return OnlineResult(Status.ERROR, message="feasible within tolerance but no solution passed the re-check; "
                            + "; ".join(notes))

    def _phase1(self, form, problem, parts, fixed=False):
        lp_solvers = [s for s in ("CLARABEL", "HIGHS") if s in form.solvers]
        best = None
        msgs = []
        for s in lp_solvers:
            status, U = _run(form, problem, "lp", s, fixed)
            msgs.append(f"phase-1 {s}: {status}")
            if U is not None and status in ("optimal", "optimal_inaccurate"):
                U = np.asarray(U, dtype=float).reshape(form.N, form.nu)
                v = _max_violation(problem, parts, U)
                best = v if best is None else min(best, v)
                msgs[-1] += f", max scaled violation {v:.3e}"
                if v <= FEAS_TOL or status == "optimal":
                    break
        return best, "; ".join(msgs)

    def _result(self, problem, parts, U, message):
        return OnlineResult(
            Status.OPTIMAL,
            u0=U[0].copy(),
            cost=_cost(problem, parts, U),
            inputs=U.copy(),
            message=message,
        )


solver = CvxpySolver()


def feasibility_margin(problem, theta, u0=None) -> float:
    """Signed feasibility margin at θ: ``min over inputs of the max scaled violation``.

    Negative: strictly feasible (clipped at −1); ≤ ``FEAS_TOL``: counted as
    feasible by :meth:`CvxpySolver.solve`; larger: infeasible. ``nan`` if the
    LP could not be solved; ``-1.0`` when the problem has no inequality
    constraints at all. With ``u0`` the first input is fixed to it (not relaxed).
    """
    theta = as_vector(theta, problem.n_theta, name="theta")
    form = _formulation(problem)
    form.theta.value = theta if form.p else np.zeros(1)
    fixed = u0 is not None
    if fixed:
        form.u0fix.value = as_vector(u0, problem.model.n_u, name="u0")
    t_hat, _ = solver._phase1(form, problem, problem.split_theta(theta), fixed)
    if t_hat is None:
        return float("nan")
    return float(max(t_hat, -1.0)) if np.isfinite(t_hat) else -1.0


# ------------------------------------------------------- canonical program
def solve_mpqp(program, theta):
    """Solve the canonical program at θ: ``min ½z'Hz + (Fθ+c)'z s.t. A z ≤ b + Sθ``.

    Uses the ``daqp`` package directly (fallback cvxpy/CLARABEL); an
    :class:`~empc_cli.program.MPLP` (or a zero Hessian) with scipy's HiGHS
    (``linprog``), n_z = 0 by checking the rows alone. Rows with a
    zero z-part are decided here (infeasible when ``b + Sθ < −FEAS_TOL·max(1, |b|)``)
    and not passed to the QP solver.

    Returns
    -------
    status : Status
    z : (n_z,) array or None
    cost : float or None
        ``program.objective(z, θ)`` (the MPC cost, θ-only terms included).
    """
    theta = as_vector(theta, program.n_theta, name="theta")
    H, A = program.H, program.A
    q = program.F @ theta + program.c
    rhs = program.b + program.S @ theta
    eq = np.asarray(program.eq, dtype=bool)
    zero = ~np.any(A != 0.0, axis=1)
    tol = FEAS_TOL * np.maximum(1.0, np.abs(program.b))
    if np.any(zero & ~eq & (rhs < -tol)) or np.any(zero & eq & (np.abs(rhs) > tol)):
        return Status.INFEASIBLE, None, None
    keep = ~zero
    Ak, rk, ek = A[keep], rhs[keep], eq[keep]
    if H.shape[0] == 0:
        z = np.zeros(0)
        return Status.OPTIMAL, z, program.objective(z, theta)
    if getattr(program, "kind", "mpqp") == "mplp" or not np.any(H):
        status, z = _solve_lp_highs(q, Ak, rk, ek)
        if status is not Status.OPTIMAL:
            return status, None, None
        return status, z, program.objective(z, theta)
    status, z = _solve_mpqp_daqp(H, q, Ak, rk, ek)
    if status is Status.ERROR:
        status, z = _solve_mpqp_cvxpy(H, q, Ak, rk, ek)
    if status is not Status.OPTIMAL:
        return status, None, None
    return status, z, program.objective(z, theta)


def _solve_lp_highs(q, A, rhs, eq):
    """(status, z) of ``min q'z s.t. A z ≤ rhs (= on eq rows)`` with scipy's HiGHS."""
    from scipy.optimize import linprog

    n = q.shape[0]
    kw = {}
    if np.any(~eq):
        kw.update(A_ub=A[~eq], b_ub=rhs[~eq])
    if np.any(eq):
        kw.update(A_eq=A[eq], b_eq=rhs[eq])
    res = linprog(q, bounds=[(None, None)] * n, method="highs", **kw)
    if res.status == 0:
        return Status.OPTIMAL, np.asarray(res.x, dtype=float)
    if res.status == 2:
        return Status.INFEASIBLE, None
    if res.status == 3:
        return Status.UNBOUNDED, None
    return Status.ERROR, None


def _solve_mpqp_daqp(H, q, A, rhs, eq):
    """(status, z) from the daqp package; ERROR when it is missing or fails."""
    try:
        import daqp
    except ImportError:
        return Status.ERROR, None
    n = H.shape[0]
    try:
        np.linalg.cholesky(H)
        definite = True
    except np.linalg.LinAlgError:
        definite = False
    if A.shape[0] == 0:
        if definite:
            return Status.OPTIMAL, -np.linalg.solve(H, q)
        return Status.ERROR, None
    x, _fval, flag, _info = daqp.solve(
        np.array(H, dtype=np.float64, order="C"),
        np.array(q, dtype=np.float64, order="C"),
        np.array(A.reshape(-1, n), dtype=np.float64, order="C"),
        np.array(rhs, dtype=np.float64, order="C"),
        np.array(np.where(eq, rhs, -np.inf), dtype=np.float64, order="C"),
        np.where(eq, 5, 0).astype(np.intc),
        primal_tol=1e-10, eps_prox=0.0 if definite else 1e-6, iter_limit=10_000,
    )
    if flag in (1, 2):
        return Status.OPTIMAL, np.array(x, dtype=float)
    if flag in (-1, -6):
        return Status.INFEASIBLE, None
    return Status.ERROR, None


def _solve_mpqp_cvxpy(H, q, A, rhs, eq):
    import cvxpy as cp

    n = H.shape[0]
    z = cp.Variable(n)
    cons = []
    if np.any(~eq):
        cons.append(A[~eq] @ z <= rhs[~eq])
    if np.any(eq):
        cons.append(A[eq] @ z == rhs[eq])
    prob = cp.Problem(cp.Minimize(0.5 * cp.quad_form(z, cp.psd_wrap(H)) + q @ z), cons)
    try:
        prob.solve(solver="CLARABEL", **_CLARABEL_OPTS)
    except cp.error.SolverError:
        return Status.ERROR, None
    if prob.status in ("optimal", "optimal_inaccurate") and z.value is not None:
        return Status.OPTIMAL, np.asarray(z.value, dtype=float)
    if prob.status in ("infeasible", "infeasible_inaccurate"):
        return Status.INFEASIBLE, None
    return Status.ERROR, None
