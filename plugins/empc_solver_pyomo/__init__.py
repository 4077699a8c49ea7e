"""Online solver ``pyomo``: the MPC problem as a mixed-integer LP, solved by HiGHS.

Handles 1- and ∞-norm costs on LTI and hybrid problems (PWA models, binary and
integer inputs). PWA dynamics enter through binary mode indicators δ_{k,m}
(Σ_m δ_{k,m} = 1) in the standard big-M form::

    x_{k+1} = Σ_m z_{k,m},   L δ ≤ z_{k,m} ≤ U δ,   w − U(1−δ) ≤ z_{k,m} ≤ w − L(1−δ)
    w = A_m x_k + B_m u_k + f_m,    Ex_m x_k + Eu_m u_k ≤ e_m + M (1 − δ_{k,m})

with the bounds L, U, M derived by interval arithmetic from the parameter box
and the problem's own constraints (a problem whose variables cannot be bounded
that way is refused with a clear message). 1/∞-norm terms become slack
variables. The model is built once per problem with θ as mutable parameters
and solved by HiGHS's persistent interface (relative and absolute MIP gaps
1e-9), so repeated solves only update θ.

Every answer is re-checked: the trajectory is re-simulated from the returned
inputs with the mode whose domain contains (x_k, u_k), the constraints are
checked and the cost recomputed. Quadratic (2-norm) hybrid problems need a
mixed-integer QP solver and are not handled here.
"""

from __future__ import annotations

import importlib.util
import logging
import math
import weakref

import numpy as np

from empc_cli import __version__
from empc_cli.arrays import as_vector
from empc_cli.plugin_api import Capabilities, OnlineResult, Status
from empc_cli.problem import model_modes, penalty_value

FEAS_TOL = 1e-7
_BIG = 1e7  # refuse big-M constants beyond this: the relaxation would be numerically meaningless


class UnsupportedProblem(ValueError):
    """The problem is outside what this MILP formulation handles."""


def _modes(problem) -> tuple:
    return model_modes(problem.model)


def _interval_affine(M, lo, hi, c):
    """Bounds of M v + c over the box lo ≤ v ≤ hi (inf-safe)."""
    Mp, Mn = np.clip(M, 0, None), np.clip(M, None, 0)
    with np.errstate(invalid="ignore"):
        low = np.nan_to_num(Mp @ np.where(Mp.any(0), lo, 0) + Mn @ np.where(Mn.any(0), hi, 0), nan=-np.inf) + c
        up = np.nan_to_num(Mp @ np.where(Mp.any(0), hi, 0) + Mn @ np.where(Mn.any(0), lo, 0), nan=np.inf) + c
    return low, up


def _bounds_at(b, k, n):
    if b is None or k not in b.steps.steps():
        return np.full(n, -np.inf), np.full(n, np.inf)
    return np.asarray(b.lb, float), np.asarray(b.ub, float)


class _Model:
    """The pyomo model of one problem (θ mutable) and its big-M data."""

    def __init__(self, problem):
        # pyomo logs an ERROR line before re-raising when an expression's evaluation is interrupted
        # (Ctrl-C); the exception itself is what empc reports, on one line
        logging.getLogger("pyomo.core").setLevel(logging.CRITICAL)
        import pyomo.environ as pyo
        from pyomo.contrib.appsi.solvers.highs import Highs

        if problem.objective.norm == 2 and problem.hybrid:
            raise UnsupportedProblem("2-norm hybrid problems need a mixed-integer QP solver (not available here)")
        if problem.objective.norm == 2:
            raise UnsupportedProblem("2-norm problems: use the cvxpy solver")
        self.problem = problem
        P, N = problem, problem.horizon
        modes = _modes(problem)
        nx, nu = modes[0].A.shape[0], modes[0].B.shape[1]
        C, D = modes[0].C, modes[0].D
        if any(not (np.array_equal(md.C, C) and np.array_equal(md.D, D)) for md in modes):
            raise UnsupportedProblem("modes with different output maps C, D are not supported")
        kinds = problem.input_kinds or ("continuous",) * nu
        maps = problem.theta_maps()
        lbt, ubt = problem.theta_lb, problem.theta_ub
        cons = problem.constraints
        pwa = len(modes) > 1

        m = pyo.ConcreteModel()
        p = problem.n_theta
        m.theta = pyo.Param(range(p), mutable=True, initialize=0.0)

        def affine_theta(key, i):
            M, c = maps[key]
            return sum(float(M[i, j]) * m.theta[j] for j in range(p) if M[i, j] != 0.0) + float(c[i])

        # ---- input bounds (constraints ∩ kinds) per step
        u_lo, u_hi = np.zeros((N, nu)), np.zeros((N, nu))
        for k in range(N):
            lo, hi = _bounds_at(cons.inputs, k, nu)
            for i, kind in enumerate(kinds):
                if kind == "binary":
                    lo[i], hi[i] = max(lo[i], 0.0), min(hi[i], 1.0)
            u_lo[k], u_hi[k] = lo, hi
        # ---- state intervals by propagation (for big-M)
        x_lo, x_hi, _ = _propagate(modes, cons, *_interval_affine(maps["x0"][0], lbt, ubt, maps["x0"][1]),
                                   u_lo, u_hi, N)

        def domain(kind, i):
            if kind == "binary":
                return pyo.Binary
            if kind == "integer":
                return pyo.Integers
            return pyo.Reals

        m.x = pyo.Var(range(N + 1), range(nx))
        m.u = pyo.Var(range(N), range(nu))
        for k in range(N):
            for i in range(nu):
                m.u[k, i].domain = domain(kinds[i], i)
                m.u[k, i].setlb(None if not np.isfinite(u_lo[k, i]) else float(u_lo[k, i]))
                m.u[k, i].setub(None if not np.isfinite(u_hi[k, i]) else float(u_hi[k, i]))
        m.c = pyo.ConstraintList()
        for i in range(nx):
            m.c.add(m.x[0, i] == affine_theta("x0", i))

        def lin(row, vars_):
            return sum(float(a) * v for a, v in zip(row, vars_) if a != 0.0)

        xs = lambda k: [m.x[k, i] for i in range(nx)]  # noqa: E731
        us = lambda k: [m.u[k, i] for i in range(nu)]  # noqa: E731
        if pwa:
            m.delta = pyo.Var(range(N), range(len(modes)), domain=pyo.Binary)
            m.z = pyo.Var(range(N), range(len(modes)), range(nx))
        for k in range(N):
            if not pwa:
                md = modes[0]
                for i in range(nx):
                    m.c.add(m.x[k + 1, i] == lin(md.A[i], xs(k)) + lin(md.B[i], us(k)) + float(md.f[i]))
                continue
            m.c.add(sum(m.delta[k, j] for j in range(len(modes))) == 1)
            box_lo, box_hi = np.r_[x_lo[k], u_lo[k]], np.r_[x_hi[k], u_hi[k]]
            for j, md in enumerate(modes):
                wl, wh = _interval_affine(np.hstack([md.A, md.B]), box_lo, box_hi, md.f)
                if not (np.all(np.isfinite(wl)) and np.all(np.isfinite(wh))):
                    raise UnsupportedProblem(f"cannot bound the successor state of mode {md.name!r} at step {k}: "
                                             "give finite bounds on states and inputs")
                if max(np.max(np.abs(wl)), np.max(np.abs(wh))) > _BIG:
                    raise UnsupportedProblem(f"big-M bound above {_BIG:g} for mode {md.name!r}: tighten the bounds")
                d = m.delta[k, j]
                for i in range(nx):
                    w = lin(md.A[i], xs(k)) + lin(md.B[i], us(k)) + float(md.f[i])
                    z = m.z[k, j, i]
                    m.c.add(z <= float(wh[i]) * d)
                    m.c.add(z >= float(wl[i]) * d)
                    m.c.add(z <= w - float(wl[i]) * (1 - d))
                    m.c.add(z >= w - float(wh[i]) * (1 - d))
                G = np.hstack([md.Ex, md.Eu])
                lo_r, hi_r = _interval_affine(G, box_lo, box_hi, np.zeros(G.shape[0]))
                for r in range(G.shape[0]):
                    big = float(hi_r[r] - md.e[r])
                    if not np.isfinite(big):
                        raise UnsupportedProblem(f"cannot bound the domain of mode {md.name!r}: give finite bounds")
                    m.c.add(lin(md.Ex[r], xs(k)) + lin(md.Eu[r], us(k)) <= float(md.e[r]) + max(big, 0.0) * (1 - d))
            for i in range(nx):
                m.c.add(m.x[k + 1, i] == sum(m.z[k, j, i] for j in range(len(modes))))

        def y(k, i):
            return lin(C[i], xs(k)) + (lin(D[i], us(k)) if k < N else 0.0)

        def du(k, i):
            prev = affine_theta("u_prev", i) if k == 0 else m.u[k - 1, i]
            return m.u[k, i] - prev

        # ---- constraints
        for b, n, expr, kmax in ((cons.states, nx, lambda k, i: m.x[k, i], N), (cons.outputs, C.shape[0], y, N),
                                 (cons.delta_u, nu, du, N - 1)):
            if b is None:
                continue
            for k in b.steps.steps():
                for i in range(n):
                    if np.isfinite(b.lb[i]):
                        m.c.add(expr(k, i) >= float(b.lb[i]))
                    if np.isfinite(b.ub[i]):
                        m.c.add(expr(k, i) <= float(b.ub[i]))
        for poly in cons.polytopes:
            for k in poly.steps.steps():
                for r in range(poly.e.shape[0]):
                    m.c.add(lin(poly.Ex[r], xs(k)) + (lin(poly.Eu[r], us(k)) if k < N else 0.0) <= float(poly.e[r]))
        # ---- cost: slack per 1-norm row, one slack per ∞-norm term
        obj = P.objective
        terms = []
        for key, pen, n, sig in (("r_states", obj.states, nx, lambda k, i: m.x[k, i]), ("r_outputs", obj.outputs, C.shape[0], y),
                                 ("r_inputs", obj.inputs, nu, lambda k, i: m.u[k, i]), (None, obj.delta_u, nu, du)):
            if pen is None:
                continue
            for k in pen.steps.steps():
                vec = [sig(k, i) - (affine_theta(key, i) if key else 0.0) for i in range(n)]
                terms.append((np.asarray(pen.weight, float), vec))
        if obj.terminal is not None:
            terms.append((np.asarray(obj.terminal, float), [m.x[N, i] - affine_theta("r_states", i) for i in range(nx)]))
        m.s = pyo.VarList()
        cost = 0.0
        for W, vec in terms:
            rows = [lin(W[r], vec) for r in range(W.shape[0])]
            if obj.norm == 1:
                for e in rows:
                    s = m.s.add()
                    m.c.add(s >= e)
                    m.c.add(s >= -e)
                    cost = cost + s
            else:
                t = m.s.add()
                for e in rows:
                    m.c.add(t >= e)
                    m.c.add(t >= -e)
                cost = cost + t
        m.obj = pyo.Objective(expr=cost)
        self.m, self.nx, self.nu, self.N, self.modes = m, nx, nu, N, modes
        self.u_lo, self.u_hi, self.pwa = u_lo, u_hi, pwa
        self.pyo = pyo
        self.solver = Highs()
        self.solver.config.load_solution = False
        self.solver.highs_options = {"mip_rel_gap": 1e-9, "mip_abs_gap": 1e-9, "mip_feasibility_tolerance": 1e-9,
                                     "primal_feasibility_tolerance": 1e-9, "output_flag": False}


_cache: "weakref.WeakKeyDictionary" = weakref.WeakKeyDictionary()


def _propagate(modes, cons, lo, hi, u_lo, u_hi, N, prune=False):
    """Intervals of x_0..x_N reachable from x_0 ∈ [lo, hi] (each step: the modes' images, then the state bounds).

    Returns ``(x_lo, x_hi, possible)``. With ``prune`` only modes whose domain
    the interval box can meet are followed, ``possible[k]`` marks them, and
    the result is None when at some step no mode can apply or the interval
    is empty (then the problem is infeasible); without it every mode counts.
    """
    x_lo, x_hi, possible = [lo], [hi], []
    for k in range(N):
        box_lo, box_hi = np.r_[x_lo[k], u_lo[k]], np.r_[x_hi[k], u_hi[k]]
        ok = np.ones(len(modes), bool)
        los, his = [], []
        for j, md in enumerate(modes):
            G = np.hstack([md.Ex, md.Eu])
            if prune and G.shape[0]:
                rlo, _ = _interval_affine(G, box_lo, box_hi, np.zeros(G.shape[0]))
                if np.any(rlo > np.asarray(md.e, float) + 1e-9):
                    ok[j] = False
                    continue
            wl, wh = _interval_affine(np.hstack([md.A, md.B]), box_lo, box_hi, md.f)
            los.append(wl)
            his.append(wh)
        if not ok.any():
            return None
        possible.append(ok)
        slo, shi = _bounds_at(cons.states, k + 1, len(lo))
        x_lo.append(np.maximum(np.min(los, axis=0), slo))
        x_hi.append(np.minimum(np.max(his, axis=0), shi))
        if prune and np.any(x_lo[-1] > x_hi[-1] + 1e-9):
            return None
    return x_lo, x_hi, possible


def _possible_modes(problem, mod, theta):
    """Per step k, which modes' domains the states reachable from this θ can meet (:func:`_propagate`).

    The big-M model is built once for the whole θ box; at a given θ many
    modes are out of reach (a clock state, for instance, is known exactly),
    and fixing their indicators to 0 shrinks the MILP. Returns None when at
    some step no mode can apply (the problem is infeasible at θ).
    """
    x0 = problem.split_theta(theta)["x0"]
    res = _propagate(mod.modes, problem.constraints, x0.copy(), x0.copy(), mod.u_lo, mod.u_hi, mod.N, prune=True)
    return None if res is None else res[2]


def _model(problem) -> _Model:
    model = _cache.get(problem)
    if model is None:
        model = _cache[problem] = _Model(problem)
    return model


def simulate(problem, theta, U):
    """Trajectory from θ and inputs U (N×n_u): the mode whose domain contains (x_k, u_k) applies."""
    parts = problem.split_theta(theta)
    modes = _modes(problem)
    x = [parts["x0"]]
    used = []
    for k in range(problem.horizon):
        u = U[k]
        cand = [j for j, md in enumerate(modes) if md.contains(x[-1], u, 1e-7)] if len(modes) > 1 else [0]
        if not cand:
            return None, None
        md = modes[cand[0]]
        used.append(cand[0])
        x.append(md.A @ x[-1] + md.B @ u + md.f)
    return np.array(x), used


def trajectory_cost_and_violation(problem, theta, U):
    """(J, max scaled violation) of the input sequence U at θ, by direct evaluation."""
    X, _ = simulate(problem, theta, U)
    if X is None:
        return math.inf, math.inf
    parts = problem.split_theta(theta)
    md = _modes(problem)[0]
    N, cons, obj = problem.horizon, problem.constraints, problem.objective
    y = lambda k: md.C @ X[k] + (md.D @ U[k] if k < N else 0.0)  # noqa: E731
    du = lambda k: U[k] - (parts["u_prev"] if k == 0 else U[k - 1])  # noqa: E731
    viol = 0.0
    kinds = problem.input_kinds or ("continuous",) * U.shape[1]
    for k in range(N):
        for i, kind in enumerate(kinds):
            if kind in ("binary", "integer"):
                viol = max(viol, abs(U[k, i] - round(U[k, i])))
    for b, f in ((cons.states, lambda k: X[k]), (cons.inputs, lambda k: U[k]), (cons.outputs, y), (cons.delta_u, du)):
        if b is None:
            continue
        for k in b.steps.steps():
            v = f(k)
            scale = np.maximum(1.0, np.abs(np.where(np.isfinite(b.ub), b.ub, 0.0)))
            viol = max(viol, float(np.max(np.maximum(v - b.ub, b.lb - v) / scale, initial=0.0)))
    for poly in cons.polytopes:
        for k in poly.steps.steps():
            lhs = poly.Ex @ X[k] + (poly.Eu @ U[k] if k < N else 0.0)
            viol = max(viol, float(np.max((lhs - poly.e) / np.maximum(1.0, np.abs(poly.e)), initial=0.0)))
    J = 0.0
    for pen, f, r in ((obj.states, lambda k: X[k], parts["r_states"]), (obj.outputs, y, parts["r_outputs"]),
                      (obj.inputs, lambda k: U[k], parts["r_inputs"]), (obj.delta_u, du, 0.0)):
        if pen is not None:
            for k in pen.steps.steps():
                J += penalty_value(f(k) - r, np.asarray(pen.weight), obj.norm)
    if obj.terminal is not None:
        J += penalty_value(X[N] - parts["r_states"], np.asarray(obj.terminal), obj.norm)
    return J, viol


class PyomoSolver:
    """MILP/LP online solver (pyomo + HiGHS); see the module docstring."""

    name = "pyomo"
    version = __version__
    capabilities = Capabilities(
        problems=frozenset({"hybrid-linear", "lti-linear"}),
        requires=("pyomo", "highspy"),
        notes="big-M MILP through pyomo, solved by HiGHS; 2-norm hybrid (MIQP) not supported",
    )

    def available(self) -> bool:
        return all(importlib.util.find_spec(m) for m in self.capabilities.requires)

    def solve(self, problem, theta, u0=None) -> OnlineResult:
        theta = as_vector(theta, problem.n_theta, name="theta")
        try:
            mod = _model(problem)
        except UnsupportedProblem as exc:
            return OnlineResult(Status.ERROR, message=str(exc))
        from pyomo.contrib.appsi.base import TerminationCondition as TC

        m = mod.m
        for j, v in enumerate(theta):
            m.theta[j].value = float(v)
        fixed = []
        if mod.pwa:
            possible = _possible_modes(problem, mod, theta)
            if possible is None:
                return OnlineResult(Status.INFEASIBLE, message="no mode applies at some step (interval propagation)")
            for k, ok in enumerate(possible):
                for j in np.flatnonzero(~ok):
                    m.delta[k, int(j)].fix(0)
                    fixed.append(m.delta[k, int(j)])
        if u0 is not None:
            for i, v in enumerate(np.asarray(u0, float).reshape(-1)):
                m.u[0, i].fix(float(v))
                fixed.append(m.u[0, i])
        try:
            res = mod.solver.solve(m)
        finally:
            for var in fixed:
                var.unfix()
        tc = res.termination_condition
        if tc in (TC.infeasible, TC.infeasibleOrUnbounded):
            return OnlineResult(Status.INFEASIBLE, message=str(tc))
        if tc == TC.unbounded:
            return OnlineResult(Status.UNBOUNDED, message=str(tc))
        if tc != TC.optimal:
            return OnlineResult(Status.ERROR, message=str(tc))
        res.solution_loader.load_vars()
        U = np.array([[m.u[k, i].value for i in range(mod.nu)] for k in range(mod.N)], dtype=float)
        kinds = problem.input_kinds or ("continuous",) * mod.nu
        for i, kind in enumerate(kinds):
            if kind != "continuous":
                U[:, i] = np.round(U[:, i])
        J, viol = trajectory_cost_and_violation(problem, theta, U)
        if viol > FEAS_TOL:
            return OnlineResult(Status.ERROR, message=f"solution fails the re-check (violation {viol:.2e})")
        if abs(J - res.best_feasible_objective) > 1e-6 * max(1.0, abs(J)):
            return OnlineResult(Status.ERROR, message=f"objective {res.best_feasible_objective} differs from re-computed {J}")
        return OnlineResult(Status.OPTIMAL, u0=U[0].copy(), cost=J, inputs=U)


solver = PyomoSolver()
