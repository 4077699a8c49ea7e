"""The cvxpy online-solver plugin (plugins/empc_solver_cvxpy)."""

from __future__ import annotations

import numpy as np
import pytest

import empc_solver_cvxpy as plugin
from empc_cli.plugin_api import Capabilities, OnlineResult, OnlineSolver, Status
from empc_cli.problem import (
    Bounds,
    Constraints,
    LTIModel,
    Objective,
    Parameter,
    Penalty,
    Problem,
    StepRange,
)
from empc_solver_cvxpy import FEAS_TOL, feasibility_margin, solve_mpqp, solver


def scalar_problem(u_bound=None, x1_ub=None, x0_ub=None) -> Problem:
    """x⁺ = x + u, N = 1, J = u₀² + x₁² (terminal weight 1), θ = x ∈ [−2, 2].

    J(u) = u² + (x + u)², dJ/du = 4u + 2x = 0 ⇒ u* = −x/2, J* = x²/4 + x²/4 = x²/2.
    """
    model = LTIModel.create([[1.0]], [[1.0]], state_names=("x",), input_names=("u",))
    obj = Objective(inputs=Penalty(np.eye(1), StepRange(0, 0), np.zeros(1)), terminal=np.eye(1))
    states = None
    if x1_ub is not None or x0_ub is not None:
        first = 0 if x0_ub is not None else 1
        ub = x0_ub if x0_ub is not None else x1_ub
        states = Bounds(np.array([-np.inf]), np.array([ub]), StepRange(first, 1))
    inputs = None if u_bound is None else Bounds(np.array([-u_bound]), np.array([u_bound]), StepRange(0, 0))
    return Problem("scalar", model, Constraints(states=states, inputs=inputs), obj, 1,
                   (Parameter("x", -2.0, 2.0, "state", 0),))


def test_protocol_and_capabilities():
    assert isinstance(solver, OnlineSolver)
    assert solver.name == "cvxpy"
    assert isinstance(solver.version, str) and solver.version
    assert isinstance(solver.capabilities, Capabilities)
    assert solver.capabilities.problems == frozenset({"lti-quadratic", "lti-linear"})
    assert solver.capabilities.requires == ("cvxpy",)
    assert solver.available() is True


@pytest.mark.parametrize("x", [-1.7, -0.3, 0.0, 0.9, 2.0])
def test_hand_derived_unconstrained(x):
    """u* = −x/2 and J* = x²/2 (derivation in :func:`scalar_problem`)."""
    res = solver.solve(scalar_problem(), np.array([x]))
    assert isinstance(res, OnlineResult)
    assert res.status is Status.OPTIMAL, res.message
    assert res.u0.shape == (1,) and res.inputs.shape == (1, 1)
    assert res.u0[0] == pytest.approx(-x / 2, abs=1e-8)
    assert res.cost == pytest.approx(x * x / 2, rel=1e-9, abs=1e-12)


def test_hand_derived_input_bound_active():
    """|u| ≤ 0.5 at x = 2: u* = −1 is clipped to −0.5, J = 0.25 + 1.5² = 2.5."""
    res = solver.solve(scalar_problem(u_bound=0.5), np.array([2.0]))
    assert res.status is Status.OPTIMAL
    assert res.u0[0] == pytest.approx(-0.5, abs=1e-8)
    assert res.cost == pytest.approx(2.5, rel=1e-9)


def test_infeasible():
    """|u| ≤ 1 and x₁ ≤ 0.5: feasible iff x − 1 ≤ 0.5, i.e. x ≤ 1.5."""
    problem = scalar_problem(u_bound=1.0, x1_ub=0.5)
    res = solver.solve(problem, np.array([1.9]))
    assert res.status is Status.INFEASIBLE
    assert res.u0 is None and res.cost is None and res.inputs is None
    ok = solver.solve(problem, np.array([1.4]))
    assert ok.status is Status.OPTIMAL
    assert ok.u0[0] == pytest.approx(-0.9, abs=1e-8)  # −x/2 = −0.7 would give x₁ = 0.7: x₁ ≤ .5 active
    # x = 1.5: x₁ ≤ 0.5 needs u = −1 exactly
    edge = solver.solve(problem, np.array([1.5]))
    assert edge.status is Status.OPTIMAL
    assert edge.u0[0] == pytest.approx(-1.0, abs=1e-7)


def test_infeasible_through_x0_row():
    """A bound on x_0 itself (no decision variable involved) can make θ infeasible."""
    problem = scalar_problem(x0_ub=1.0)
    assert solver.solve(problem, np.array([1.5])).status is Status.INFEASIBLE
    assert solver.solve(problem, np.array([0.5])).status is Status.OPTIMAL


def test_boundary_tolerance_is_documented_and_consistent():
    """Feasible iff the smallest scaled violation is ≤ FEAS_TOL (here the boundary is x = 1.5)."""
    problem = scalar_problem(u_bound=1.0, x1_ub=0.5)
    inside = solver.solve(problem, np.array([1.5 + 0.5 * FEAS_TOL]))
    assert inside.status is Status.OPTIMAL, inside.message
    assert inside.u0[0] == pytest.approx(-1.0, abs=1e-7)
    outside = solver.solve(problem, np.array([1.5 + 20 * FEAS_TOL]))
    assert outside.status is Status.INFEASIBLE, outside.message
    # margin = smallest uniform relaxation t: u = −1 − t, x − 1 − t ≤ 0.5 + t ⇒ t = (x − 1.5)/2
    assert feasibility_margin(problem, np.array([1.5 + 20 * FEAS_TOL])) == pytest.approx(10 * FEAS_TOL, rel=1e-3)
    assert feasibility_margin(problem, np.array([1.0])) < 0
    # repeated calls decide the same way (cached formulation, no state leaks)
    for _ in range(3):
        assert solver.solve(problem, np.array([1.5 + 0.5 * FEAS_TOL])).status is Status.OPTIMAL
        assert solver.solve(problem, np.array([1.5 + 20 * FEAS_TOL])).status is Status.INFEASIBLE


def test_error_statuses():
    problem = scalar_problem()
    assert solver.solve(problem, np.array([1.0, 2.0])).status is Status.ERROR  # wrong θ length
    assert solver.solve(problem, np.array([np.nan])).status is Status.ERROR

    class Other:
        kind = "nonlinear"

    assert solver.solve(Other(), np.zeros(1)).status is Status.ERROR


def test_formulation_is_cached_per_problem():
    problem = scalar_problem(u_bound=1.0)
    solver.solve(problem, np.array([0.3]))
    form = plugin._formulation(problem)
    solver.solve(problem, np.array([-0.3]))
    assert plugin._formulation(problem) is form
    assert form.qp.is_dcp(dpp=True)
    other = scalar_problem(u_bound=1.0)
    assert plugin._formulation(other) is not form


def test_delta_u_form_returns_applied_input():
    """In Δu form u0 is u_prev + Δu_0 (the applied input), inputs the u sequence."""
    model = LTIModel.create([[1.0]], [[1.0]])
    obj = Objective(states=Penalty(np.eye(1), StepRange(0, 2), np.zeros(1)),
                    delta_u=Penalty(np.eye(1), StepRange(0, 2), np.zeros(1)))
    cons = Constraints(delta_u=Bounds(np.array([-0.1]), np.array([0.1]), StepRange(0, 2)))
    params = (Parameter("x", -1, 1, "state", 0), Parameter("u_prev", -1, 1, "input_prev", 0))
    problem = Problem("du", model, cons, obj, 3, params)
    res = solver.solve(problem, np.array([0.0, 0.8]))
    assert res.status is Status.OPTIMAL
    assert res.inputs.shape == (3, 1)
    assert abs(res.u0[0] - 0.8) <= 0.1 + 1e-9
    assert res.u0[0] == pytest.approx(0.7, abs=1e-7)  # x = 0, u_prev = .8: reduce u as fast as allowed
    assert np.all(np.abs(np.diff(np.r_[0.8, res.inputs[:, 0]])) <= 0.1 + 1e-9)


def test_solve_mpqp_hand_derived():
    from empc_cli.program import MPQP

    # min ½·4z² + 2θz  s.t. z ≤ 1 + θ   (the scalar problem plus u ≤ 1 + x)
    prog = MPQP.create([[4.0]], [[2.0]], [0.0], [[1.0]], [1.0], [[1.0]], [-2.0], [2.0], Y=[[2.0]])
    status, z, J = solve_mpqp(prog, np.array([1.0]))
    assert status is Status.OPTIMAL and z[0] == pytest.approx(-0.5) and J == pytest.approx(0.5)
    status, z, J = solve_mpqp(prog, np.array([-1.8]))  # z* = 0.9 > 1 − 1.8 = −0.8: active
    assert status is Status.OPTIMAL and z[0] == pytest.approx(-0.8)
    assert J == pytest.approx(0.5 * 4 * 0.64 + 2 * -1.8 * -0.8 + 0.5 * 2 * 1.8**2)
    infeasible = MPQP.create([[4.0]], None, None, [[1.0], [-1.0]], [0.0, -1.0], None, [-1.0], [1.0])
    assert solve_mpqp(infeasible, np.array([0.0]))[0] is Status.INFEASIBLE


def test_fixed_u0_quadratic():
    """J(u) = u² + (x + u)²: with u_0 fixed to v the cost is v² + (x + v)²; outside |u| ≤ 1: infeasible."""
    problem = scalar_problem(u_bound=1.0)
    for x, v in ((1.0, 0.0), (-1.5, 0.3), (2.0, -1.0)):
        res = solver.solve(problem, np.array([x]), u0=np.array([v]))
        assert res.status is Status.OPTIMAL, res.message
        assert res.u0[0] == v and res.inputs[0, 0] == v
        assert res.cost == pytest.approx(v * v + (x + v) ** 2, rel=1e-9, abs=1e-12)
    free = solver.solve(problem, np.array([1.0]))
    assert solver.solve(problem, np.array([1.0]), u0=free.u0).cost == pytest.approx(free.cost, rel=1e-9)
    assert solver.solve(problem, np.array([1.0]), u0=[1.2]).status is Status.INFEASIBLE
    assert solver.solve(problem, np.array([1.0]), u0=[1.0 + 0.5 * FEAS_TOL]).status is Status.OPTIMAL
    assert feasibility_margin(problem, np.array([1.0]), u0=[1.2]) == pytest.approx(0.2, rel=1e-6)
    assert solver.solve(problem, np.array([1.0]), u0=[0.0, 1.0]).status is Status.ERROR
    assert solver.solve(problem, np.array([1.0]), u0=[np.nan]).status is Status.ERROR
    # the unfixed solve is unaffected by an earlier fixed one (shared cached formulation)
    assert solver.solve(problem, np.array([1.0])).cost == pytest.approx(0.5)


def test_fixed_u0_delta_u_form():
    """Δu form: u_0 = v means Δu_0 = v − u_prev, so |Δu| ≤ 0.1 makes v = u_prev ± 0.2 infeasible."""
    model = LTIModel.create([[1.0]], [[1.0]])
    obj = Objective(states=Penalty(np.eye(1), StepRange(0, 2), np.zeros(1)),
                    delta_u=Penalty(np.eye(1), StepRange(0, 2), np.zeros(1)))
    cons = Constraints(delta_u=Bounds(np.array([-0.1]), np.array([0.1]), StepRange(0, 2)))
    params = (Parameter("x", -1, 1, "state", 0), Parameter("u_prev", -1, 1, "input_prev", 0))
    problem = Problem("du", model, cons, obj, 3, params)
    theta = np.array([0.0, 0.8])
    free = solver.solve(problem, theta)
    fixed = solver.solve(problem, theta, u0=[0.75])
    assert fixed.status is Status.OPTIMAL and fixed.u0[0] == 0.75
    assert fixed.cost > free.cost
    assert solver.solve(problem, theta, u0=free.u0).cost == pytest.approx(free.cost, rel=1e-7)
    assert solver.solve(problem, theta, u0=[0.6]).status is Status.INFEASIBLE


def test_lti_linear_prints_nothing():
    """HiGHS' banner (printed by highspy's first Highs()) must not reach stdout: fresh process."""
    import subprocess
    import sys

    code = (
        "import numpy as np, math\n"
        "from empc_cli.problem import *\n"
        "from empc_solver_cvxpy import solver\n"
        "m = LTIModel.create([[1.0]], [[1.0]])\n"
        "o = Objective(norm=math.inf, inputs=Penalty(np.eye(1), StepRange(0, 1), np.zeros(1)), terminal=np.eye(1))\n"
        "c = Constraints(inputs=Bounds(np.array([-1.0]), np.array([1.0]), StepRange(0, 1)))\n"
        "p = Problem('p', m, c, o, 2, (Parameter('x', -1, 1, 'state', 0),))\n"
        "r = solver.solve(p, np.array([0.5]))\n"
        "assert r.status.value == 'optimal' and abs(r.cost - 0.5) < 1e-8, r\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout == ""
