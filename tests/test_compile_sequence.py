"""Hybrid problems: choices, fixed-sequence programs and prefixes (empc_cli.compile).

Problems are built by hand with the dataclasses (the YAML loader for PWA modes
and binary inputs is not used). Ground truth is :func:`predict` / :func:`cost`
(mode chosen by domain membership) and brute force over all sequences.

Label format of ``choices[k]``: ``(mode_index, values)`` — ``mode_index`` into
``model.modes`` (0 for an LTI model), ``values`` the binary/integer inputs'
values in input order.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.optimize import linprog

from empc_cli.compile import (
    compile_problem,
    compile_sequence,
    constraint_labels,
    constraint_residuals,
    cost,
    predict,
    sequence_choices,
    sequence_inputs,
)
from empc_cli.errors import EmpcError
from empc_cli.plugin_api import Status
from empc_cli.problem import (
    Bounds,
    Constraints,
    LTIModel,
    Mode,
    Objective,
    Parameter,
    Penalty,
    Problem,
    PWAModel,
    StepRange,
)
from empc_cli.program import MPLP, MPQP, SequenceFamily
from empc_solver_cvxpy import solve_mpqp


# ------------------------------------------------------------------ problems
def flappy(N=4, norm=1, theta_box=None, constraints=Constraints()) -> Problem:
    """x = [p, v]; noflap (u ≤ ½): p⁺ = p + v, v⁺ = v + 1; flap (u ≥ ½): p⁺ = p − 9, v⁺ = −9.

    u binary, y = p, J = Σ_{k<N} |p_k − p_ref| (norm 1, p_ref free), θ = (p, v, p_ref).
    """
    noflap = Mode(A=np.array([[1.0, 1.0], [0.0, 1.0]]), B=np.zeros((2, 1)), f=np.array([0.0, 1.0]),
                  C=np.array([[1.0, 0.0]]), D=np.zeros((1, 1)),
                  Ex=np.zeros((1, 2)), Eu=np.array([[1.0]]), e=np.array([0.5]), name="noflap")
    flap = Mode(A=np.array([[1.0, 0.0], [0.0, 0.0]]), B=np.zeros((2, 1)), f=np.array([-9.0, -9.0]),
                C=np.array([[1.0, 0.0]]), D=np.zeros((1, 1)),
                Ex=np.zeros((1, 2)), Eu=np.array([[-1.0]]), e=np.array([-0.5]), name="flap")
    model = PWAModel((noflap, flap), 1.0, ("p", "v"), ("u",), ("p",))
    obj = Objective(norm=norm, outputs=Penalty(np.eye(1), StepRange(0, N - 1), np.zeros(1), free=True))
    (pl, pu), (vl, vu), (rl, ru) = theta_box or ((0.0, 400.0), (-9.0, 10.0), (50.0, 350.0))
    params = (Parameter("p", pl, pu, "state", 0), Parameter("v", vl, vu, "state", 1),
              Parameter("p_ref", rl, ru, "reference", 0, signal="outputs"))
    return Problem("flappy", model, constraints, obj, N, params, input_kinds=("binary",))


def rot(a):
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


def pwa_rotation(N=2, x_lb_later=None, b=(0.0, 1.0)) -> Problem:
    """x⁺ = 0.8·Rot(±π/3) x + [0; 1] u, mode 0 for x₁ ≥ 0 (+π/3), mode 1 for x₁ ≤ 0 (−π/3).

    |u| ≤ 1, |x_k| ≤ 5 for k = 1..N, J = Σ_{k<N} (x_k'x_k + u_k²) + x_N'x_N, θ = x_0 ∈ [−4, 4]².
    (With B = [0; 1] and N = 2 the modes are fixed by θ; ``b=(1, 1)`` lets u_0
    choose the mode of step 1, so sequences compete.)
    """
    B = np.array(b, dtype=float).reshape(2, 1)
    C, D = np.eye(2), np.zeros((2, 1))
    m0 = Mode(0.8 * rot(math.pi / 3), B, np.zeros(2), C, D, np.array([[-1.0, 0.0]]), np.zeros((1, 1)),
              np.zeros(1), "right")
    m1 = Mode(0.8 * rot(-math.pi / 3), B, np.zeros(2), C, D, np.array([[1.0, 0.0]]), np.zeros((1, 1)),
              np.zeros(1), "left")
    model = PWAModel((m0, m1), 1.0, ("x1", "x2"), ("u",), ("y1", "y2"))
    lb = np.array([-5.0, -5.0]) if x_lb_later is None else np.array([x_lb_later, -5.0])
    cons = Constraints(states=Bounds(lb, np.array([5.0, 5.0]), StepRange(1, N)),
                       inputs=Bounds(np.array([-1.0]), np.array([1.0]), StepRange(0, N - 1)))
    obj = Objective(states=Penalty(np.eye(2), StepRange(0, N - 1), np.zeros(2)),
                    inputs=Penalty(np.eye(1), StepRange(0, N - 1), np.zeros(1)), terminal=np.eye(2))
    params = (Parameter("x1", -4.0, 4.0, "state", 0), Parameter("x2", -4.0, 4.0, "state", 1))
    return Problem("pwa", model, cons, obj, N, params)


# ------------------------------------------------------------------ helpers
def solve_at(prog, theta):
    """(status, z, J) of a sequence program at θ (LP: scipy HiGHS, QP: daqp via solve_mpqp)."""
    if prog.kind == "mplp" and prog.n_z:
        kw = dict(A_ub=prog.A, b_ub=prog.b + prog.S @ theta) if prog.A.shape[0] else {}
        res = linprog(prog.F @ theta + prog.c, bounds=[(None, None)] * prog.n_z, method="highs", **kw)
        if res.status == 2:
            return Status.INFEASIBLE, None, None
        assert res.status == 0, res.message
        return Status.OPTIMAL, res.x, prog.objective(res.x, theta)
    return solve_mpqp(prog, theta)


def feasible_somewhere(prog) -> bool:
    """Whether A z ≤ b + S θ holds for some z and some θ ∈ Θ (one LP in (z, θ))."""
    nz, p = prog.n_z, prog.n_theta
    A = np.vstack([np.hstack([prog.A, -prog.S]), np.hstack([np.zeros((prog.CRa.shape[0], nz)), prog.CRa])])
    b = np.concatenate([prog.b, prog.CRb])
    res = linprog(np.zeros(nz + p), A_ub=A, b_ub=b, bounds=[(None, None)] * (nz + p), method="highs")
    assert res.status in (0, 2), res.message
    return res.status == 0


def v_of(problem, theta, u):
    """The decision sequence predict/cost take (u, or Δu in Δu form) from the input trajectory."""
    if not problem.delta_u_form:
        return u
    return np.diff(np.vstack([problem.split_theta(theta)["u_prev"][None, :], u]), axis=0)


# ------------------------------------------------------------------ flappy
@pytest.mark.parametrize("N", [3, 4, 5])
def test_flappy_family(N):
    problem = flappy(N)
    assert problem.kind == "hybrid-linear"
    fam = compile_problem(problem)
    assert isinstance(fam, SequenceFamily) and fam.kind == "sequences"
    assert fam.inner_kind == "mplp" and fam.horizon == N and fam.n_theta == 3
    # (noflap, u = 1) and (flap, u = 0) are excluded by the domains u ≤ ½ / u ≥ ½
    assert fam.choices == (((0, (0,)), (1, (1,))),) * N
    assert fam.theta_names == ("p", "v", "p_ref") and fam.input_names == ("u",)
    np.testing.assert_array_equal(fam.theta_lb, [0, -9, 50])


@pytest.mark.parametrize("N", [3, 4, 5])
def test_flappy_brute_force(N):
    """Every sequence program's LP optimum = direct cost of its (binary) input sequence; min = brute force."""
    problem = flappy(N)
    fam = compile_problem(problem)
    rng = np.random.default_rng(N)
    seqs = list(itertools.product(range(2), repeat=N))
    progs = {s: fam.program(s) for s in seqs}
    prog = progs[seqs[0]]
    assert isinstance(prog, MPLP) and prog.n_z == N  # one slack per |p_k − p_ref|
    assert prog.z_names == tuple(f"s_outputs[{k}][0]" for k in range(N))
    for _ in range(4):
        theta = rng.uniform(problem.theta_lb, problem.theta_ub)
        # brute force over all binary input sequences, modes by domain membership
        brute = min(cost(problem, theta, np.array(u, float)) for u in itertools.product((0.0, 1.0), repeat=N))
        best = math.inf
        for s in seqs:
            st, z, J = solve_at(progs[s], theta)
            assert st is Status.OPTIMAL
            u = np.array([[float(fam.choices[k][s[k]][1][0])] for k in range(N)])
            np.testing.assert_array_equal(sequence_inputs(problem, s, z, theta), u)
            np.testing.assert_array_equal(progs[s].u0(z, theta), u[0])
            _, _, _, modes = predict(problem, theta, u, return_modes=True)
            assert tuple(modes) == tuple(fam.choices[k][s[k]][0] for k in range(N))
            assert J == pytest.approx(cost(problem, theta, u), rel=1e-9, abs=1e-7)
            best = min(best, J)
        assert best == pytest.approx(brute, rel=1e-9, abs=1e-7)


def test_flappy_labels_equal_indices_and_two_norm():
    """Sequences may be given as labels; a 2-norm flappy gives MPQPs with n_z = 0."""
    problem = flappy(3)
    labels = ((0, (0,)), (1, (1,)), (0, (0,)))
    a, b = compile_sequence(problem, (0, 1, 0)), compile_sequence(problem, labels)
    np.testing.assert_array_equal(a.A, b.A)
    np.testing.assert_array_equal(a.S, b.S)
    q = flappy(3, norm=2)
    fam = compile_problem(q)
    assert fam.inner_kind == "mpqp"
    prog = fam.program((1, 0, 1))
    assert type(prog) is MPQP and prog.n_z == 0 and prog.H.shape == (0, 0)
    assert prog.A.shape == (3, 0)  # the three domain rows (θ-free, all satisfied)
    theta = np.array([100.0, 2.0, 120.0])
    st, z, J = solve_mpqp(prog, theta)
    assert st is Status.OPTIMAL and z.shape == (0,)
    assert J == pytest.approx(cost(q, theta, [1.0, 0.0, 1.0]))
    np.testing.assert_array_equal(prog.u0(z, theta), [1.0])


def test_prefix_infeasible_iff_no_completion():
    """Constructed case: θ = (p ∈ [0, 5], v ∈ [6, 9]), p_k ≤ 10 for k = 1..3.

    (noflap, noflap) gives p₂ ≥ 13: infeasible for every θ, so are its
    completions; every other prefix has a feasible completion.
    """
    N = 3
    cons = Constraints(states=Bounds(np.array([-np.inf, -np.inf]), np.array([10.0, np.inf]), StepRange(1, N)))
    problem = flappy(N, theta_box=((0.0, 5.0), (6.0, 9.0), (50.0, 350.0)), constraints=cons)
    fam = compile_problem(problem)
    assert fam.choices == (((0, (0,)), (1, (1,))),) * N
    full = {s: feasible_somewhere(fam.program(s)) for s in itertools.product(range(2), repeat=N)}
    assert not all(full.values()) and any(full.values())
    for n in range(0, N + 1):
        for pre in itertools.product(range(2), repeat=n):
            prog = fam.prefix_program(pre)
            assert prog.kind == "mplp" and not np.any(prog.c) and not np.any(prog.F)
            completions = [full[s] for s in full if s[:n] == pre]
            assert feasible_somewhere(prog) == any(completions), pre
    assert not feasible_somewhere(fam.prefix_program((0, 0)))
    labels = constraint_labels(problem, (0, 0), prefix=True)
    assert "p[2] <= 10" in labels and not any("[2] row" in lab for lab in labels)  # x_2 kept, mode at 2 not


# --------------------------------------------------------- PWA + continuous input
def test_pwa_rotation_family_and_identity():
    """Fixed modes: the MPQP objective equals J (with those modes) for random z; domain rows follow the bounds."""
    problem = pwa_rotation()
    assert problem.kind == "hybrid-quadratic"
    fam = compile_problem(problem)
    assert fam.inner_kind == "mpqp"
    assert fam.choices == (((0, ()), (1, ())),) * 2
    rng = np.random.default_rng(3)
    for s in itertools.product(range(2), repeat=2):
        prog = fam.program(s)
        assert type(prog) is MPQP and prog.n_z == 2 and prog.z_names == ("u[0]", "u[1]")
        labels = constraint_labels(problem, s)
        n_cons = sum(not lab.startswith("mode ") for lab in labels)
        assert len(labels) == prog.A.shape[0] and n_cons == 2 * 2 * 2 + 2 * 2
        for _ in range(10):
            theta = rng.uniform(problem.theta_lb, problem.theta_ub)
            z = rng.uniform(-1.5, 1.5, size=2)
            assert prog.objective(z, theta) == pytest.approx(cost(problem, theta, z, modes=s), rel=1e-10)
            rows = prog.A @ z - prog.b - prog.S @ theta
            np.testing.assert_allclose(rows[:n_cons], constraint_residuals(problem, theta, z, modes=s), atol=1e-10)
            x, _, _ = predict(problem, theta, z, modes=s)
            dom = [(-x[k, 0] if s[k] == 0 else x[k, 0]) for k in range(2)]
            np.testing.assert_allclose(rows[n_cons:], dom, atol=1e-10)


def _grid_costs(problem, theta, h):
    """Vectorised brute force over a grid of (u_0, u_1) ∈ [−1, 1]² (modes by x₁'s sign, mode 0 on x₁ = 0)."""
    g = np.linspace(-1.0, 1.0, int(round(2 / h)) + 1)
    U0, U1 = np.meshgrid(g, g, indexing="ij")
    U = np.stack([U0.ravel(), U1.ravel()], axis=1)
    modes = problem.model.modes
    x = np.tile(np.asarray(theta, float), (U.shape[0], 1))
    J = np.zeros(U.shape[0])
    ok = np.ones(U.shape[0], bool)
    for k in range(2):
        J += (x * x).sum(axis=1) + U[:, k] ** 2
        right = x[:, 0] >= 0
        xr = x @ modes[0].A.T
        xl = x @ modes[1].A.T
        x = np.where(right[:, None], xr, xl) + U[:, k:k + 1] * modes[0].B[:, 0]
        ok &= np.all(np.abs(x) <= 5.0, axis=1)
    J += (x * x).sum(axis=1)
    return U, J, ok


@pytest.mark.parametrize("b", [(0.0, 1.0), (1.0, 1.0)])
def test_pwa_rotation_brute_force(b):
    problem = pwa_rotation(b=b)
    fam = compile_problem(problem)
    seqs = list(itertools.product(range(2), repeat=2))
    progs = {s: fam.program(s) for s in seqs}
    rng = np.random.default_rng(11)
    h = 0.005
    competing = 0
    for i in range(8):
        theta = rng.uniform(problem.theta_lb, problem.theta_ub) * (0.3 if i % 2 else 1.0)
        best, best_s = math.inf, None
        n_feasible = 0
        for s in seqs:
            st, z, J = solve_at(progs[s], theta)
            if st is not Status.OPTIMAL:
                continue
            n_feasible += 1
            assert J == pytest.approx(cost(problem, theta, z, modes=s), rel=1e-9, abs=1e-9)
            x, _, _ = predict(problem, theta, z, modes=s)
            assert all((x[k, 0] >= -1e-9) if s[k] == 0 else (x[k, 0] <= 1e-9) for k in range(2))
            _, _, _, modes = predict(problem, theta, z, return_modes=True)
            if all(abs(x[k, 0]) > 1e-7 for k in range(2)):  # off the boundaries membership picks s
                assert tuple(modes) == s
                assert cost(problem, theta, z) == pytest.approx(J, rel=1e-9, abs=1e-9)
            if J < best:
                best, best_s = J, (s, z)
        competing += n_feasible > 1
        U, Jg, ok = _grid_costs(problem, theta, h)
        # spot-check the vectorised evaluator against predict/cost
        for i in rng.choice(len(U), 5, replace=False):
            assert Jg[i] == pytest.approx(cost(problem, theta, U[i]), rel=1e-10)
        assert ok.any() == (best_s is not None)
        if best_s is None:
            continue
        grid_min = Jg[ok].min()
        assert best <= grid_min + 1e-9  # no input sequence beats the best sequence program
        s, z = best_s
        prog = progs[s]
        grad = prog.H @ z + prog.F @ theta + prog.c
        slack = 2 * h * (np.linalg.norm(grad) + np.linalg.eigvalsh(prog.H).max()) + 1e-9
        assert grid_min <= best + slack  # and the grid gets as close as its resolution allows
    assert competing > 0 or b == (0.0, 1.0)


def test_structural_exclusion_by_state_bounds():
    """x₁ ≥ ½ at steps 1..N excludes mode 1 (x₁ ≤ 0) there; at k = 0 x₀ ranges over the θ box."""
    fam = compile_problem(pwa_rotation(N=3, x_lb_later=0.5))
    assert fam.choices == (((0, ()), (1, ())), ((0, ()),), ((0, ()),))
    assert compile_sequence(fam.problem, (1, 0, 0)).n_z == 3


# ------------------------------------------------------ binary inputs, Δu form
def mixed_lti(delta_u=True) -> Problem:
    """LTI x⁺ = 0.9x + u_c + 2u_b (u_b binary, u_c ∈ [−1, 1]); Δu form with u_prev in θ."""
    model = LTIModel.create([[0.9]], [[1.0, 2.0]], input_names=("uc", "ub"))
    N = 3
    obj = Objective(states=Penalty(np.eye(1), StepRange(0, N - 1), np.array([1.0])),
                    inputs=Penalty(np.diag([1.0, 0.5]), StepRange(0, N - 1), np.zeros(2)),
                    delta_u=Penalty(np.diag([0.3, 0.7]), StepRange(0, N - 1), np.zeros(2)) if delta_u else None,
                    terminal=np.eye(1))
    cons = Constraints(inputs=Bounds(np.array([-1.0, 0.0]), np.array([1.0, 1.0]), StepRange(0, N - 1)),
                       delta_u=Bounds(np.array([-0.5, -1.0]), np.array([0.5, 1.0]), StepRange(0, N - 1)))
    params = [Parameter("x", -3, 3, "state", 0)]
    if delta_u:
        params += [Parameter("uc_prev", -1, 1, "input_prev", 0), Parameter("ub_prev", 0, 1, "input_prev", 1)]
    return Problem("mixed", model, cons, obj, N, tuple(params), input_kinds=("continuous", "binary"))


def test_delta_u_form_with_binary_input():
    """Δu of the binary input is a constant minus u_prev: handled; objective == J for random z."""
    problem = mixed_lti()
    assert problem.delta_u_form and problem.kind == "hybrid-quadratic"
    fam = compile_problem(problem)
    assert fam.choices == (((0, (0,)), (0, (1,))),) * 3
    rng = np.random.default_rng(5)
    for s in itertools.product(range(2), repeat=3):
        prog = fam.program(s)
        assert prog.z_names == ("delta_uc[0]", "delta_uc[1]", "delta_uc[2]")
        for _ in range(5):
            theta = rng.uniform(problem.theta_lb, problem.theta_ub)
            z = rng.normal(size=3) * 0.4
            u = sequence_inputs(problem, s, z, theta)
            np.testing.assert_array_equal(u[:, 1], [fam.choices[k][s[k]][1][0] for k in range(3)])
            np.testing.assert_allclose(prog.u0(z, theta), u[0])
            v = v_of(problem, theta, u)
            assert prog.objective(z, theta) == pytest.approx(cost(problem, theta, v), rel=1e-10)
            n_cons = len(constraint_residuals(problem, theta, v))
            rows = prog.A @ z - prog.b - prog.S @ theta
            np.testing.assert_allclose(rows[:n_cons], constraint_residuals(problem, theta, v), atol=1e-10)
    # all 8 sequences are feasible here (|Δu_b| ≤ 1 always holds), each optimum matches its J
    theta = np.array([2.0, 0.0, 1.0])
    for s in itertools.product(range(2), repeat=3):
        st, z, J = solve_mpqp(fam.program(s), theta)
        assert st is Status.OPTIMAL
        assert J == pytest.approx(cost(problem, theta, v_of(problem, theta, sequence_inputs(problem, s, z, theta))))


def test_delta_u_bound_on_binary_is_a_theta_row():
    """|Δu_b| ≤ ½ makes the binary input constant at u_prev: rows with zero z-part that restrict θ."""
    base = mixed_lti()
    cons = Constraints(inputs=base.constraints.inputs,
                       delta_u=Bounds(np.array([-0.5, -0.5]), np.array([0.5, 0.5]), StepRange(0, 2)))
    problem = Problem("mixed", base.model, cons, base.objective, 3, base.parameters, input_kinds=base.input_kinds)
    fam = compile_problem(problem)
    for ub_prev, expected in ((1.0, {(1, 1, 1)}), (0.0, {(0, 0, 0)}), (0.5, {(0, 0, 0), (1, 1, 1)})):
        theta = np.array([1.0, 0.2, ub_prev])
        feas = {s for s in itertools.product(range(2), repeat=3)
                if solve_mpqp(fam.program(s), theta)[0] is Status.OPTIMAL}
        assert feas == expected, ub_prev


def test_integer_input_needs_bounds_and_errors():
    model = LTIModel.create([[1.0]], [[1.0]])
    obj = Objective(inputs=Penalty(np.eye(1), StepRange(0, 1), np.zeros(1)), terminal=np.eye(1))
    p = Problem("int", model, Constraints(), obj, 2, (Parameter("x", -1, 1, "state", 0),), input_kinds=("integer",))
    with pytest.raises(EmpcError, match="finite bounds"):
        compile_problem(p)
    bounded = Problem("int", model, Constraints(inputs=Bounds(np.array([-2.4]), np.array([1.0]), StepRange(0, 1))),
                      obj, 2, (Parameter("x", -1, 1, "state", 0),), input_kinds=("integer",))
    assert sequence_choices(bounded) == (tuple((0, (v,)) for v in (-2, -1, 0, 1)),) * 2
    with pytest.raises(EmpcError):
        compile_sequence(bounded, (0,))  # wrong length
    with pytest.raises(EmpcError):
        compile_sequence(bounded, (0, 7))  # index outside choices[1]
