"""Condensing (empc_cli.compile): the MPQP equals the MPC problem it came from.

Problems are built directly with the dataclasses (no YAML loader), through
:func:`random_problem` / :func:`drone_problem`.
"""

from __future__ import annotations

import numpy as np
import pytest

from empc_cli.compile import compile_problem, constraint_labels, constraint_residuals, cost, predict, theta_maps
from empc_cli.errors import DimensionError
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
from empc_solver_cvxpy import solve_mpqp, solver

INF = np.inf


# ------------------------------------------------------------------ fixtures
def _psd(rng, n, lo=0.0):
    M = rng.normal(size=(n, n))
    return M @ M.T / n + lo * np.eye(n)


def random_problem(seed: int) -> Problem:
    """A seeded random LTI MPC problem exercising every feature of the data model.

    n_x 1–3, n_u 1–2, N 2–6; Δu form or not; free/fixed references on states
    and outputs (and inputs); bounds with ±inf sides, a polytope, a terminal
    weight, constraints on x_0 (zero-z rows) now and then.
    """
    rng = np.random.default_rng(seed)
    nx, nu = int(rng.integers(1, 4)), int(rng.integers(1, 3))
    N = int(rng.integers(2, 7))
    du_form = bool(rng.integers(0, 2))
    A = rng.normal(size=(nx, nx))
    A *= rng.uniform(0.6, 1.1) / max(1e-9, np.abs(np.linalg.eigvals(A)).max())
    B = rng.normal(size=(nx, nu))
    ny = int(rng.integers(1, 3))
    C = rng.normal(size=(ny, nx))
    D = rng.normal(size=(ny, nu)) * (rng.random() < 0.5)
    f = rng.normal(size=nx) * 0.1 * (rng.random() < 0.5)
    model = LTIModel.create(A, B, C, D, f, Ts=0.1,
                            state_names=[f"x{i}" for i in range(nx)],
                            input_names=[f"u{i}" for i in range(nu)],
                            output_names=[f"y{i}" for i in range(ny)])
    every = StepRange(0, N - 1)

    params = [Parameter(f"x{i}", -1.5, 1.5, "state", i) for i in range(nx)]
    if du_form:
        params += [Parameter(f"u{i}_prev", -0.5, 0.5, "input_prev", i) for i in range(nu)]

    def penalty(n, signal, lo):
        free = bool(rng.integers(0, 2))
        ref = np.zeros(n) if free else rng.normal(size=n) * 0.3
        if free:
            for i in range(n):
                params.append(Parameter(f"r_{signal}{i}", -0.5, 0.5, "reference", i, signal=signal))
        first = int(rng.integers(0, 2))
        return Penalty(_psd(rng, n, lo), StepRange(first, N - 1), ref, free)

    states = penalty(nx, "states", 0.0) if rng.random() < 0.8 else None
    outputs = penalty(ny, "outputs", 0.0) if rng.random() < 0.6 else None
    # A positive definite weight on the decision variable keeps H ≻ 0 (unique u0).
    if du_form:
        delta_u = Penalty(_psd(rng, nu, 0.1), every, np.zeros(nu))
        inputs = Penalty(_psd(rng, nu, 0.0), every, rng.normal(size=nu) * 0.2) if rng.random() < 0.5 else None
    else:
        inputs = Penalty(_psd(rng, nu, 0.1), every, rng.normal(size=nu) * 0.2)
        delta_u = Penalty(_psd(rng, nu, 0.0), StepRange(1, N - 1), np.zeros(nu)) if rng.random() < 0.3 else None
    terminal = _psd(rng, nx, 0.0) if rng.random() < 0.6 else None
    objective = Objective(states=states, outputs=outputs, inputs=inputs, delta_u=delta_u, terminal=terminal)

    def bounds(n, width, first, last):
        lb = -rng.uniform(0.5, 1.5, size=n) * width
        ub = rng.uniform(0.5, 1.5, size=n) * width
        lb[rng.random(n) < 0.25] = -INF
        ub[rng.random(n) < 0.25] = INF
        return Bounds(lb, ub, StepRange(first, last))

    x_first = 0 if rng.random() < 0.3 else 1
    x_last = N if rng.random() < 0.5 else N - 1
    cons = Constraints(
        states=bounds(nx, 1.2, x_first, x_last) if rng.random() < 0.8 else None,
        inputs=bounds(nu, 1.0, 0, N - 1),
        outputs=bounds(ny, 3.0, 1, N - 1) if rng.random() < 0.5 else None,
        delta_u=bounds(nu, 0.5, 0, N - 1) if du_form and rng.random() < 0.7 else None,
        polytopes=(Polytope(rng.normal(size=(2, nx)), rng.normal(size=(2, nu)),
                            rng.uniform(0.5, 2.0, size=2), StepRange(int(rng.integers(0, 2)), N - 1)),)
        if rng.random() < 0.6 else (),
    )
    return Problem(f"random{seed}", model, cons, objective, N, tuple(params))


def drone_problem() -> Problem:
    """The drone yaw problem of the brief (Δu form, free output references)."""
    Ts = 0.02
    model = LTIModel.create(
        A=[[1 - 3.717 * Ts, 0.0], [Ts, 1.0]], B=[[92.880 * Ts], [0.0]], Ts=Ts,
        state_names=("psi_dot", "psi"), input_names=("u",), output_names=("psi_dot", "psi"),
    )
    N = 5
    every = StepRange(0, N - 1)
    cons = Constraints(
        states=Bounds(np.array([-2.0, -np.pi]), np.array([2.0, np.pi]), StepRange(1, N - 1)),
        inputs=Bounds(np.array([-1.0]), np.array([1.0]), every),
        delta_u=Bounds(np.array([-0.005]), np.array([0.005]), every),
    )
    objective = Objective(
        outputs=Penalty(np.diag([500.0, 2000.0]), every, np.zeros(2), free=True),
        delta_u=Penalty(np.eye(1), every, np.zeros(1)),
    )
    params = (
        Parameter("psi_dot", -2, 2, "state", 0),
        Parameter("psi", -np.pi, np.pi, "state", 1),
        Parameter("u_prev", -1, 1, "input_prev", 0),
        Parameter("psi_dot_ref", -2, 2, "reference", 0, signal="outputs"),
        Parameter("psi_ref", -np.pi, np.pi, "reference", 1, signal="outputs"),
    )
    return Problem("drone", model, cons, objective, N, params)


SEEDS = list(range(16))


@pytest.fixture(scope="module", params=SEEDS)
def case(request):
    problem = random_problem(request.param)
    return problem, compile_problem(problem), np.random.default_rng(1000 + request.param)


# -------------------------------------------------------------------- tests
def test_condensing_identity(case):
    """(b) ½z'Hz + (Fθ+c)'z + ½θ'Yθ + d'θ + r == J(θ, z) for random z (no solver)."""
    problem, prog, rng = case
    for _ in range(20):
        theta = rng.uniform(problem.theta_lb, problem.theta_ub)
        z = rng.normal(size=prog.n_z) * rng.choice([0.1, 1.0, 3.0])
        J = cost(problem, theta, z)
        assert prog.objective(z, theta) == pytest.approx(J, rel=1e-9, abs=1e-9)


def test_constraint_rows(case):
    """(c) rows A z − b − Sθ equal the trajectory residuals, so A z ≤ b + Sθ iff feasible."""
    problem, prog, rng = case
    assert prog.A.shape[0] == len(constraint_labels(problem))
    for _ in range(20):
        theta = rng.uniform(problem.theta_lb, problem.theta_ub)
        z = rng.normal(size=prog.n_z) * rng.choice([0.01, 0.3, 1.0])
        rows = prog.A @ z - prog.b - prog.S @ theta
        direct = constraint_residuals(problem, theta, z)
        np.testing.assert_allclose(rows, direct, rtol=1e-9, atol=1e-9)
        assert bool(np.all(rows <= 0)) == bool(np.all(direct <= 0))
    # feasible points too: the optimiser and nearby points
    for _ in range(10):
        theta = rng.uniform(problem.theta_lb, problem.theta_ub)
        status, z, _ = solve_mpqp(prog, theta)
        if status is not Status.OPTIMAL:
            continue
        for zz in (z, z + 1e-3 * rng.normal(size=z.shape)):
            rows = prog.A @ zz - prog.b - prog.S @ theta
            direct = constraint_residuals(problem, theta, zz)
            assert bool(np.all(rows <= 1e-9)) == bool(np.all(direct <= 1e-9))


def test_condensed_vs_direct(case):
    """(a) condensed QP (daqp) and the direct cvxpy formulation agree."""
    problem, prog, rng = case
    for _ in range(8):
        theta = rng.uniform(problem.theta_lb, problem.theta_ub)
        status, z, J = solve_mpqp(prog, theta)
        res = solver.solve(problem, theta)
        assert res.status is status, res.message
        if status is Status.OPTIMAL:
            np.testing.assert_allclose(res.u0, prog.u0(z, theta), atol=1e-6)
            assert res.cost == pytest.approx(J, rel=1e-6, abs=1e-9)
            assert J == pytest.approx(cost(problem, theta, z), rel=1e-9, abs=1e-9)
            # the returned input sequence is the applied one (u, not Δu)
            _, u_traj, _ = predict(problem, theta, z)
            np.testing.assert_allclose(res.inputs, u_traj, atol=1e-5)


def test_random_family_exercises_both_branches():
    """The random problems are feasible often, but not always, over their θ boxes."""
    feasible = total = 0
    for seed in SEEDS:
        problem = random_problem(seed)
        prog = compile_problem(problem)
        rng = np.random.default_rng(1000 + seed)
        for _ in range(8):
            theta = rng.uniform(problem.theta_lb, problem.theta_ub)
            feasible += solve_mpqp(prog, theta)[0] is Status.OPTIMAL
            total += 1
    assert 0.3 * total <= feasible < total


def test_theta_maps_match_split_theta():
    problem = random_problem(3)
    maps = theta_maps(problem)
    theta = np.random.default_rng(0).uniform(problem.theta_lb, problem.theta_ub)
    parts = problem.split_theta(theta)
    for key, (M, m) in maps.items():
        np.testing.assert_allclose(M @ theta + m, parts[key])


def test_hand_derived_scalar():
    """x⁺ = x + u, N = 1, J = u² + x₁²  ⇒  J = 2u² + 2xu + x²: H = 4, F = 2, Y = 2."""
    model = LTIModel.create([[1.0]], [[1.0]])
    obj = Objective(states=Penalty(np.zeros((1, 1)), StepRange(0, 0), np.zeros(1)),
                    inputs=Penalty(np.eye(1), StepRange(0, 0), np.zeros(1)),
                    terminal=np.eye(1))
    problem = Problem("scalar", model, Constraints(), obj, 1, (Parameter("x", -2, 2, "state", 0),))
    prog = compile_problem(problem)
    np.testing.assert_allclose(prog.H, [[4.0]])
    np.testing.assert_allclose(prog.F, [[2.0]])
    np.testing.assert_allclose(prog.Y, [[2.0]])
    np.testing.assert_allclose(prog.c, [0.0])
    np.testing.assert_allclose(prog.d, [0.0])
    assert prog.r == 0.0
    assert prog.A.shape == (0, 1)
    status, z, J = solve_mpqp(prog, np.array([1.2]))
    assert status is Status.OPTIMAL
    assert z[0] == pytest.approx(-0.6) and J == pytest.approx(1.2**2 / 2)


def test_drone_dimensions_and_u0_map():
    """(d) the drone: n_z = 5 (Δu_0..Δu_4), p = 5, u0 = u_prev + Δu_0."""
    problem = drone_problem()
    prog = compile_problem(problem)
    assert prog.n_z == 5 and prog.n_theta == 5 and prog.n_u == 1
    assert prog.theta_names == ("psi_dot", "psi", "u_prev", "psi_dot_ref", "psi_ref")
    assert prog.z_names == tuple(f"delta_u[{k}]" for k in range(5))
    assert prog.input_names == ("u",)
    np.testing.assert_allclose(prog.theta_lb, [-2, -np.pi, -1, -2, -np.pi])
    np.testing.assert_allclose(prog.theta_ub, [2, np.pi, 1, 2, np.pi])
    np.testing.assert_allclose(prog.u0.Uz, [[1, 0, 0, 0, 0]])
    np.testing.assert_allclose(prog.u0.Ut, [[0, 0, 1, 0, 0]])
    np.testing.assert_allclose(prog.u0.uc, [0])
    # rows: |Δu_k| ≤ .005 and |u_k| ≤ 1 (k = 0..4), |ψ̇_k| ≤ 2, |ψ_k| ≤ π (k = 1..4)
    assert prog.A.shape == (5 * 2 + 5 * 2 + 4 * 4, 5)
    assert np.all(np.linalg.eigvalsh(prog.H) > 0)
    rng = np.random.default_rng(7)
    agree = 0
    for _ in range(20):
        theta = rng.uniform(prog.theta_lb, prog.theta_ub) * 0.3
        status, z, J = solve_mpqp(prog, theta)
        res = solver.solve(problem, theta)
        assert res.status is status
        if status is Status.OPTIMAL:
            agree += 1
            assert res.u0[0] == pytest.approx(theta[2] + z[0], abs=1e-6)
            assert res.cost == pytest.approx(J, rel=1e-6)
    assert agree > 0


def test_zero_rows_kept_for_x0_constraints():
    """A bound on x_0 gives rows with zero z-part that still restrict θ."""
    model = LTIModel.create([[1.0]], [[1.0]])
    obj = Objective(inputs=Penalty(np.eye(1), StepRange(0, 1), np.zeros(1)), terminal=np.eye(1))
    cons = Constraints(states=Bounds(np.array([-1.0]), np.array([INF]), StepRange(0, 2)))
    problem = Problem("x0rows", model, cons, obj, 2, (Parameter("x", -2, 2, "state", 0),))
    prog = compile_problem(problem)
    assert prog.A.shape == (3, 2)  # lower sides only, k = 0, 1, 2
    np.testing.assert_allclose(prog.A[0], [0.0, 0.0])
    np.testing.assert_allclose(prog.S[0], [1.0])  # −x_0 ≤ 1 ⇔ 0·z ≤ 1 + θ
    assert solve_mpqp(prog, np.array([-1.5]))[0] is Status.INFEASIBLE
    assert solve_mpqp(prog, np.array([-0.5]))[0] is Status.OPTIMAL
    assert solver.solve(problem, np.array([-1.5])).status is Status.INFEASIBLE


def test_predict_shapes_and_du_form():
    problem = drone_problem()
    theta = np.array([0.1, 0.2, 0.3, 0.0, 0.0])
    x, u, y = predict(problem, theta, np.full(5, 0.001))
    assert x.shape == (6, 2) and u.shape == (5, 1) and y.shape == (5, 2)
    np.testing.assert_allclose(u[:, 0], 0.3 + 0.001 * np.arange(1, 6))
    np.testing.assert_allclose(x[0], [0.1, 0.2])
    np.testing.assert_allclose(y, x[:5])


def test_step_range_beyond_horizon_rejected():
    model = LTIModel.create([[1.0]], [[1.0]])
    obj = Objective(inputs=Penalty(np.eye(1), StepRange(0, 2), np.zeros(1)))
    problem = Problem("bad", model, Constraints(), obj, 2, (Parameter("x", -1, 1, "state", 0),))
    with pytest.raises(DimensionError, match="steps"):
        compile_problem(problem)
