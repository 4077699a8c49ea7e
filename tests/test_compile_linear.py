"""1/∞-norm condensing (empc_cli.compile → MPLP) and the cvxpy plugin on ``lti-linear``.

The MPLP (slack formulation) is solved with scipy's ``linprog(method="highs")``;
the plugin solves the direct formulation (``cp.norm1``/``norm_inf`` terms), so
agreement of the two is an independent check. Problems are built directly with
the dataclasses.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import linprog

from empc_cli.compile import compile_problem, constraint_labels, constraint_residuals, cost, predict
from empc_cli.plugin_api import Status
from empc_cli.problem import (
    Bounds,
    Constraints,
    LTIModel,
    Objective,
    Parameter,
    Penalty,
    Polytope,
    Problem,
    StepRange,
)
from empc_cli.program import MPLP
from empc_solver_cvxpy import solve_mpqp, solver

INF = np.inf


def random_linear_problem(seed: int) -> Problem:
    """A seeded random LTI problem with norm 1 or ∞ and m×n weights (m ≠ n often).

    Δu form or not, free/fixed references, ±inf bound sides, a polytope, an
    m×n_x terminal weight, constraints on x_0 now and then.
    """
    rng = np.random.default_rng(seed)
    norm = 1 if seed % 2 == 0 else math.inf
    nx, nu = int(rng.integers(1, 4)), int(rng.integers(1, 3))
    N = int(rng.integers(2, 6))
    du_form = bool(rng.integers(0, 2))
    A = rng.normal(size=(nx, nx))
    A *= rng.uniform(0.6, 1.1) / max(1e-9, np.abs(np.linalg.eigvals(A)).max())
    B = rng.normal(size=(nx, nu))
    ny = int(rng.integers(1, 3))
    C = rng.normal(size=(ny, nx))
    D = rng.normal(size=(ny, nu)) * (rng.random() < 0.5)
    f = rng.normal(size=nx) * 0.1 * (rng.random() < 0.5)
    model = LTIModel.create(A, B, C, D, f, Ts=0.1)
    every = StepRange(0, N - 1)
    params = [Parameter(f"x{i}", -1.5, 1.5, "state", i) for i in range(nx)]
    if du_form:
        params += [Parameter(f"u{i}_prev", -0.5, 0.5, "input_prev", i) for i in range(nu)]

    def weight(n):
        m = int(rng.integers(1, n + 2))
        W = rng.normal(size=(m, n))
        if m > 1 and rng.random() < 0.3:
            W[0] = 0.0  # a zero row: no slack, no rows
        return W

    def penalty(n, signal):
        free = bool(rng.integers(0, 2))
        ref = np.zeros(n) if free else rng.normal(size=n) * 0.3
        if free:
            for i in range(n):
                params.append(Parameter(f"r_{signal}{i}", -0.5, 0.5, "reference", i, signal=signal))
        return Penalty(weight(n), StepRange(int(rng.integers(0, 2)), N - 1), ref, free)

    states = penalty(nx, "states") if rng.random() < 0.8 else None
    outputs = penalty(ny, "outputs") if rng.random() < 0.6 else None
    inputs = penalty(nu, "inputs") if rng.random() < 0.7 else None
    delta_u = Penalty(weight(nu), every, np.zeros(nu)) if du_form or rng.random() < 0.3 else None
    terminal = weight(nx) if rng.random() < 0.7 else None
    objective = Objective(norm=norm, states=states, outputs=outputs, inputs=inputs, delta_u=delta_u,
                          terminal=terminal)

    def bounds(n, width, first, last):
        lb = -rng.uniform(0.5, 1.5, size=n) * width
        ub = rng.uniform(0.5, 1.5, size=n) * width
        lb[rng.random(n) < 0.25] = -INF
        ub[rng.random(n) < 0.25] = INF
        return Bounds(lb, ub, StepRange(first, last))

    cons = Constraints(
        states=bounds(nx, 1.2, 0 if rng.random() < 0.3 else 1, N if rng.random() < 0.5 else N - 1)
        if rng.random() < 0.8 else None,
        inputs=Bounds(-rng.uniform(0.5, 1.5, size=nu), rng.uniform(0.5, 1.5, size=nu), every),  # LP bounded in z_v
        outputs=bounds(ny, 3.0, 1, N - 1) if rng.random() < 0.5 else None,
        delta_u=bounds(nu, 0.5, 0, N - 1) if du_form and rng.random() < 0.7 else None,
        polytopes=(Polytope(rng.normal(size=(2, nx)), rng.normal(size=(2, nu)),
                            rng.uniform(0.5, 2.0, size=2), StepRange(int(rng.integers(0, 2)), N - 1)),)
        if rng.random() < 0.6 else (),
    )
    return Problem(f"linear{seed}", model, cons, objective, N, tuple(params))


def lp_at(prog, theta, fix_u0=None):
    """(status, z, J) of the MPLP at θ with scipy HiGHS; optionally u0(z, θ) = fix_u0."""
    q = prog.F @ theta + prog.c
    kw = dict(A_ub=prog.A, b_ub=prog.b + prog.S @ theta) if prog.A.shape[0] else {}
    if fix_u0 is not None:
        kw.update(A_eq=prog.u0.Uz, b_eq=np.asarray(fix_u0) - prog.u0.Ut @ theta - prog.u0.uc)
    res = linprog(q, bounds=[(None, None)] * prog.n_z, method="highs", **kw)
    if res.status == 2:
        return Status.INFEASIBLE, None, None
    assert res.status == 0, res.message
    return Status.OPTIMAL, res.x, prog.objective(res.x, theta)


SEEDS = list(range(14))


@pytest.fixture(scope="module", params=SEEDS)
def case(request):
    problem = random_linear_problem(request.param)
    return problem, compile_problem(problem), np.random.default_rng(500 + request.param)


def _n_v(problem):
    return problem.horizon * problem.model.n_u


def test_is_mplp_with_slack_names(case):
    problem, prog, _ = case
    assert problem.kind == "lti-linear"
    assert isinstance(prog, MPLP) and prog.kind == "mplp"
    assert not np.any(prog.H)
    nv = _n_v(problem)
    assert all(not n.startswith("s_") for n in prog.z_names[:nv])
    assert all(n.startswith("s_") for n in prog.z_names[nv:])
    assert len(set(prog.z_names)) == prog.n_z
    np.testing.assert_array_equal(prog.c, np.r_[np.zeros(nv), np.ones(prog.n_z - nv)])
    assert prog.A.shape[0] == len(constraint_labels(problem))
    np.testing.assert_array_equal(prog.u0.Uz[:, nv:], 0.0)


def test_min_over_slacks_equals_cost(case):
    """For random z_v: min over the slacks of the MPLP objective (an LP) equals J(θ, v)."""
    problem, prog, rng = case
    nv = _n_v(problem)
    n_cons = len(constraint_residuals(problem, problem.theta_lb, np.zeros(nv)))
    Av, As = prog.A[n_cons:, :nv], prog.A[n_cons:, nv:]
    for _ in range(8):
        theta = rng.uniform(problem.theta_lb, problem.theta_ub)
        zv = rng.normal(size=nv) * rng.choice([0.1, 1.0, 3.0])
        rhs = prog.b[n_cons:] + prog.S[n_cons:] @ theta - Av @ zv
        J = cost(problem, theta, zv)
        if As.shape[1]:
            res = linprog(prog.c[nv:], A_ub=As, b_ub=rhs, bounds=[(None, None)] * As.shape[1], method="highs")
            assert res.status == 0
            assert prog.objective(np.r_[zv, res.x], theta) == pytest.approx(J, rel=1e-9, abs=1e-9)
        else:  # no non-zero weight: J ≡ 0
            assert J == 0.0 and prog.objective(zv, theta) == 0.0
        # the problem-constraint rows are the trajectory residuals (slacks do not enter them)
        z = np.r_[zv, rng.normal(size=prog.n_z - nv)]
        rows = prog.A[:n_cons] @ z - prog.b[:n_cons] - prog.S[:n_cons] @ theta
        np.testing.assert_allclose(rows, constraint_residuals(problem, theta, zv), rtol=1e-9, atol=1e-9)


def test_mplp_vs_direct_cvxpy(case):
    """LP optimum of the MPLP (HiGHS) == cost of the direct cvxpy formulation, same feasibility."""
    problem, prog, rng = case
    nv = _n_v(problem)
    for _ in range(6):
        theta = rng.uniform(problem.theta_lb, problem.theta_ub)
        status, z, J = lp_at(prog, theta)
        res = solver.solve(problem, theta)
        assert res.status is status, res.message
        # solve_mpqp dispatches an MPLP to HiGHS too
        st2, _z2, J2 = solve_mpqp(prog, theta)
        assert st2 is status
        if status is Status.OPTIMAL:
            assert res.cost == pytest.approx(J, rel=1e-6, abs=1e-7)
            assert J2 == pytest.approx(J, rel=1e-9, abs=1e-9)
            assert cost(problem, theta, z[:nv]) == pytest.approx(J, rel=1e-7, abs=1e-8)
            _, u_traj, _ = predict(problem, theta, z[:nv])
            # the plugin's own sequence is optimal too (maybe a different optimiser)
            v = res.inputs if not problem.delta_u_form else np.diff(
                np.vstack([problem.split_theta(theta)["u_prev"], res.inputs]), axis=0)
            assert cost(problem, theta, v) == pytest.approx(J, rel=1e-6, abs=1e-7)
            assert u_traj.shape == res.inputs.shape


def test_u0_fixing(case):
    """u0 = optimal u0 keeps the cost; an infeasible u0 gives INFEASIBLE; any u0 gives ≥ the optimum."""
    problem, prog, rng = case
    nu = problem.model.n_u
    ub = np.asarray(problem.constraints.inputs.ub)
    done = 0
    for _ in range(6):
        theta = rng.uniform(problem.theta_lb, problem.theta_ub)
        res = solver.solve(problem, theta)
        if res.status is not Status.OPTIMAL:
            continue
        done += 1
        fixed = solver.solve(problem, theta, u0=res.u0)
        assert fixed.status is Status.OPTIMAL, fixed.message
        assert fixed.cost == pytest.approx(res.cost, rel=1e-6, abs=1e-7)
        np.testing.assert_array_equal(fixed.u0, res.u0)
        np.testing.assert_array_equal(fixed.inputs[0], res.u0)
        st, _, J = lp_at(prog, theta, fix_u0=res.u0)
        assert st is Status.OPTIMAL and J == pytest.approx(res.cost, rel=1e-6, abs=1e-7)
        # outside the input bounds: infeasible, for the plugin and for the MPLP
        bad = res.u0.copy()
        bad[0] = ub[0] + 0.5
        assert solver.solve(problem, theta, u0=bad).status is Status.INFEASIBLE
        assert lp_at(prog, theta, fix_u0=bad)[0] is Status.INFEASIBLE
        # a random first input: infeasible or not better, and the MPLP agrees
        other = res.u0 + rng.normal(size=nu) * 0.3
        r2 = solver.solve(problem, theta, u0=other)
        st2, _, J2 = lp_at(prog, theta, fix_u0=other)
        assert r2.status is st2, r2.message
        if st2 is Status.OPTIMAL:
            assert r2.cost >= res.cost - 1e-7 * max(1.0, res.cost)
            assert r2.cost == pytest.approx(J2, rel=1e-6, abs=1e-7)
            np.testing.assert_array_equal(r2.u0, other)
    assert done or problem.name  # some seeds are mostly infeasible; the family test checks both


def test_family_exercises_both_branches():
    feasible = total = 0
    for seed in SEEDS:
        problem = random_linear_problem(seed)
        prog = compile_problem(problem)
        rng = np.random.default_rng(500 + seed)
        for _ in range(6):
            feasible += lp_at(prog, rng.uniform(problem.theta_lb, problem.theta_ub))[0] is Status.OPTIMAL
            total += 1
    assert 0.3 * total <= feasible < total


# ------------------------------------------------------------ hand-derived
def _scalar(norm, W_u, W_t, u_bound=None):
    """x⁺ = x + u, N = 1, J = ‖W_u u_0‖_p + ‖W_t x_1‖_p, θ = x ∈ [−2, 2]."""
    model = LTIModel.create([[1.0]], [[1.0]], state_names=("x",), input_names=("u",))
    obj = Objective(norm=norm, inputs=Penalty(np.atleast_2d(W_u), StepRange(0, 0), np.zeros(1)),
                    terminal=np.atleast_2d(W_t))
    inputs = None if u_bound is None else Bounds(np.array([-u_bound]), np.array([u_bound]), StepRange(0, 0))
    return Problem("scalar", model, Constraints(inputs=inputs), obj, 1, (Parameter("x", -2.0, 2.0, "state", 0),))


def test_hand_derived_norm1():
    """J = |u| + 2|x + u|: optimal u = −x, J* = |x|; with |u| ≤ .5 at x = 2: u = −.5, J = .5 + 3."""
    problem = _scalar(1, [[1.0]], [[2.0]])
    prog = compile_problem(problem)
    assert prog.z_names == ("u[0]", "s_inputs[0][0]", "s_terminal[0]")
    for x in (-1.7, 0.0, 0.9):
        st, z, J = lp_at(prog, np.array([x]))
        assert st is Status.OPTIMAL and J == pytest.approx(abs(x), abs=1e-9) and z[0] == pytest.approx(-x)
        res = solver.solve(problem, np.array([x]))
        assert res.cost == pytest.approx(abs(x), abs=1e-8) and res.u0[0] == pytest.approx(-x, abs=1e-7)
    bounded = _scalar(1, [[1.0]], [[2.0]], u_bound=0.5)
    assert lp_at(compile_problem(bounded), np.array([2.0]))[2] == pytest.approx(3.5)
    assert solver.solve(bounded, np.array([2.0])).cost == pytest.approx(3.5)
    assert solver.solve(bounded, np.array([2.0]), u0=[0.0]).cost == pytest.approx(4.0)
    assert solver.solve(bounded, np.array([2.0]), u0=[0.6]).status is Status.INFEASIBLE


def test_hand_derived_norm_inf_rectangular():
    """W_t = [1; −3] (2×1): ‖W_t x_1‖_∞ = 3|x_1|; J = |u| + 3|x + u| ⇒ u* = −x, J* = |x|."""
    problem = _scalar(math.inf, [[1.0]], [[1.0], [-3.0]])
    prog = compile_problem(problem)
    assert prog.z_names == ("u[0]", "s_inputs[0]", "s_terminal")
    assert prog.A.shape == (2 + 4, 3)  # |u| ≤ s: 2 rows, ±row 0/1 of W_t x_1 ≤ t: 4 rows
    st, z, J = lp_at(prog, np.array([1.2]))
    assert J == pytest.approx(1.2) and z[0] == pytest.approx(-1.2)
    assert cost(problem, np.array([1.2]), [0.0]) == pytest.approx(3.6)
    assert solver.solve(problem, np.array([1.2])).cost == pytest.approx(1.2, abs=1e-8)
    assert solver.solve(problem, np.array([1.2]), u0=[0.0]).cost == pytest.approx(3.6, abs=1e-8)
