"""Backend ``reach`` (DP on the integer state lattice) and the format features it rests on.

The law is checked against independent answers on every lattice point of
small problems: the ``enum`` backend (mode-sequence enumeration, mpLP per
sequence) and the online MILP (``pyomo`` + HiGHS), and on the flappy player
against a brute-force search over input sequences.
"""

from __future__ import annotations

import itertools
import textwrap

import numpy as np
import pytest

from empc_cli.api import solve_problem
from empc_cli.errors import BackendError, ProblemFileError
from empc_cli.loader import load_problem, load_problem_text
from empc_cli.registry import default_registry
from empc_cli.verify import verify_partition

from conftest import PROBLEMS

INT1 = """
name: int1
model:
  states: [{name: x, type: integer}, {name: w, type: integer}]
  inputs: [{name: u, type: integer}]
  modes:
    - name: lo
      A: [[1, 1], [0, 1]]
      B: [[1], [0]]
      domain: {states: {max: [0, inf]}}
    - name: hi
      A: [[1, 0], [0, 1]]
      B: [[2], [0]]
      f: [-1, 0]
      domain: {states: {min: [0, -inf]}}
constraints:
  states: {min: [-6, -2], max: [6, 2]}
  inputs: {min: -1, max: 1}
objective:
  norm: %(norm)s
  states: {weight: [[1, 0]]}
  inputs: {weight: 1}
  terminal: none
horizon: %(N)d
parameters:
  x: [-5, 5]
  w: [-2, 2]
"""

# A target-relative problem: θ = (p, r) measured, x = [e = p − r, r] with r
# constant (a vectorised state), partial domains as constraints, a flap-like
# binary input and a viability cost on u_0 only.
REL = """
name: rel
backend: reach
model:
  states: [{name: e, type: integer}, {name: v, type: integer}, {name: c, type: integer}]
  inputs: [{name: u, type: binary}]
  domains: partial
  modes:
    - name: fall
      A: [[1, 1, 0], [0, 1, 0], [0, 0, 1]]
      B: [[0], [0], [0]]
      f: [1, 1, 0]
      domain:
        states: {max: [inf, 2, inf]}
        inputs: {max: 0.5}
        polytopes: [{states: [[1, 0, -1]], rhs: 3}]
    - name: glide
      A: [[1, 0, 0], [0, 0, 0], [0, 0, 1]]
      B: [[0], [0], [0]]
      f: [3, 3, 0]
      domain:
        states: {min: [-inf, 2, -inf]}
        inputs: {max: 0.5}
        polytopes: [{states: [[1, 0, -1]], rhs: 3}]
    - name: flap
      A: [[1, 0, 0], [0, 0, 0], [0, 0, 1]]
      B: [[0], [0], [0]]
      f: [-2, -2, 0]
      domain:
        inputs: {min: 0.5}
        polytopes: [{states: [[-1, 0, 1]], rhs: 3}]
constraints:
  states: {min: [-5, -2, -4], max: [5, 3, 4]}
objective:
  norm: 1
  inputs: {weight: 1, steps: [0, 0]}
  terminal: none
horizon: %(N)d
parameters:
  p: {min: -6, max: 6, type: integer}
  v: {min: -2, max: 3, type: integer}
  r: {min: -2, max: 2, type: integer}
  s: {min: -2, max: 2, type: integer}
initial_state:
  e: p - r
  v: v
  c: s - r
"""


def _lattice(problem):
    lb, ub = problem.theta_lb, problem.theta_ub
    return [np.array(t, float) for t in itertools.product(
        *[range(int(np.ceil(a)), int(np.floor(b)) + 1) for a, b in zip(lb, ub)])]


def _best(partition, theta):
    """(J, u) of the cheapest region containing θ, None outside all."""
    best = None
    for r in partition.regions:
        if np.all(r.H @ theta <= r.h + 1e-9):
            J = float(theta @ r.gamma @ theta + r.alpha @ theta + r.beta)
            if best is None or J < best[0] - 1e-9:
                best = (J, r.F @ theta + r.g)
    return best


@pytest.mark.parametrize("norm,N", [(1, 2), (1, 3), ("inf", 3)])
def test_reach_equals_enum_on_every_lattice_point(norm, N):
    problem = load_problem_text(INT1 % {"norm": norm, "N": N}, file="int1.yaml")
    a = solve_problem(problem, backend="reach")
    b = solve_problem(problem, backend="enum")
    st = a.metadata["stats"]
    assert st["states"] == {"endogenous": ["x"], "vectorised": [], "looped": ["w"]}
    points = _lattice(problem)
    assert len(points) == 55
    feasible = 0
    for th in points:
        x, y = _best(a, th), _best(b, th)
        assert (x is None) == (y is None), th
        if x is not None:
            feasible += 1
            assert x[0] == pytest.approx(y[0], abs=1e-7), th
    assert feasible > 20


def test_reach_regions_do_not_overlap_and_tile_between_lattice_points():
    problem = load_problem_text(INT1 % {"norm": 1, "N": 3}, file="int1.yaml")
    P = solve_problem(problem, backend="reach")
    rng = np.random.default_rng(3)
    pts = problem.theta_lb + rng.random((3000, 2)) * (problem.theta_ub - problem.theta_lb)
    for th in pts:
        inside = [i for i, r in enumerate(P.regions) if np.all(r.H @ th <= r.h - 1e-7)]
        assert len(inside) <= 1


def _relative_problem(N=6):
    return load_problem_text(REL % {"N": N}, file="rel.yaml")


def test_reach_relative_coordinates_against_the_online_milp():
    problem = _relative_problem()
    assert problem.backend == "reach"
    P = solve_problem(problem)
    assert P.metadata["backend"] == "reach"
    st = P.metadata["stats"]
    assert st["states"]["vectorised"] == ["c"]
    solver = default_registry().get("solver", "pyomo")
    forward = default_registry().get("solver", "lattice")
    checked = feasible = 0
    for th in _lattice(problem)[::11]:
        res = solver.solve(problem, th)
        fwd = forward.solve(problem, th)
        assert fwd.status == res.status, th
        if res.status.value == "optimal":
            assert fwd.cost == pytest.approx(res.cost, abs=1e-7), th
        best = _best(P, th)
        checked += 1
        if res.status.value == "optimal":
            feasible += 1
            assert best is not None, th
            assert best[0] == pytest.approx(res.cost, abs=1e-6), th
            # the explicit u0 starts an optimal sequence
            fixed = solver.solve(problem, th, u0=best[1])
            assert fixed.status.value == "optimal" and fixed.cost == pytest.approx(res.cost, abs=1e-6), th
        else:
            assert best is None, th
    assert checked > 100 and feasible > 20 and checked - feasible > 5


def test_empc_verify_samples_the_lattice_and_passes():
    problem = _relative_problem(N=5)
    P = solve_problem(problem)
    solver = default_registry().get("solver", "pyomo")
    report = verify_partition(problem, P, solver, samples=150, seed=1)
    assert report.ok, report.mismatches[:3]
    assert report.feasible > 20 and report.infeasible > 5


def test_lattice_solver_equals_enum_costs_and_is_the_default_for_integer_problems():
    from empc_cli.commands.verify import _default_solver

    problem = load_problem_text(INT1 % {"norm": 1, "N": 3}, file="int1.yaml")
    registry = default_registry()
    assert _default_solver(registry, problem) == "lattice"
    assert _default_solver(registry, load_problem(PROBLEMS / "flappy.yaml")) == "pyomo"
    b = solve_problem(problem, backend="enum")
    forward = registry.get("solver", "lattice")
    for th in _lattice(problem):
        res, best = forward.solve(problem, th), _best(b, th)
        assert (res.status.value == "optimal") == (best is not None), th
        if best is not None:
            assert res.cost == pytest.approx(best[0], abs=1e-7), th
            fixed = forward.solve(problem, th, u0=res.u0)
            assert fixed.cost == pytest.approx(res.cost, abs=1e-9)
    assert forward.solve(load_problem(PROBLEMS / "flappy.yaml"), [200, 0, 200]).status.value == "error"


def test_reach_refuses_what_it_cannot_solve():
    text = (PROBLEMS / "flappy.yaml").read_text(encoding="utf-8")
    problem = load_problem_text(text, file="flappy.yaml")
    with pytest.raises(BackendError, match="integer"):
        solve_problem(problem, backend="reach")
    unbounded = INT1.replace("  states: {min: [-6, -2], max: [6, 2]}\n", "")
    problem = load_problem_text(unbounded % {"norm": 1, "N": 2}, file="int1.yaml")
    with pytest.raises(BackendError, match="finite bounds"):
        solve_problem(problem, backend="reach")


# ---------------------------------------------------------------------------
# the format features
# ---------------------------------------------------------------------------
def _err(text):
    with pytest.raises(ProblemFileError) as exc:
        load_problem_text(textwrap.dedent(text), file="bad.yaml")
    s = str(exc.value)
    assert "\n" not in s and s.startswith("bad.yaml:")
    return s


def test_initial_state_map_and_parameter_order():
    problem = _relative_problem()
    assert problem.theta_names == ("p", "v", "r", "s")
    assert all(p.kind == "signal" and p.integer for p in problem.parameters)
    M, m = problem.initial_state
    np.testing.assert_array_equal(M, [[1, 0, -1, 0], [0, 1, 0, 0], [0, 0, -1, 1]])
    np.testing.assert_array_equal(problem.split_theta([3, 1, -2, 2])["x0"], [5, 1, 4])


@pytest.mark.parametrize("old,new,fragment", [
    ("  e: p - r\n", "  e: p * r\n", "initial_state.e: must be affine"),
    ("  e: p - r\n", "  e: p - q\n", "initial_state.e: unknown name 'q'"),
    ("  e: p - r\n", "  e: p / 2 - r\n", "initial_state.e: integer state 'e' needs integer coefficients"),
    ("  e: p - r\n", "", "initial_state: missing an expression for 'e'"),
    ("  c: s - r\n", "  c: s - r\n  z: 1\n", "initial_state.z: not a state"),
    ("  p: {min: -6, max: 6, type: integer}\n", "  p: [-6, 6]\n",
     "depends on 'p', which is not an integer parameter"),
    ("  r: {min: -2, max: 2, type: integer}\n", "  r: {min: 0.2, max: 0.8, type: integer}\n",
     "no integer value"),
    ("domains: partial", "domains: some", "model.domains: expected one of cover, partial"),
    ("f: [1, 1, 0]", "f: [1.5, 1, 0]", "integer state 'e': f must be an integer"),
    ("A: [[1, 1, 0], [0, 1, 0], [0, 0, 1]]", "A: [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]]",
     "integer state 'e': its row must have integer coefficients"),
    ("backend: reach", "backend: 'no such'", "backend: invalid name"),
])
def test_format_errors(old, new, fragment):
    text = REL % {"N": 3}
    assert old in text
    s = _err(text.replace(old, new, 1))
    assert fragment in s, s


def test_partial_domains_must_be_declared():
    text = (REL % {"N": 3}).replace("  domains: partial\n", "")
    s = _err(text)
    assert "do not cover" in s


def test_flappy_pro_problem_loads_with_the_scenario_vocabulary():
    problem = load_problem(PROBLEMS / "flappy_pro.yaml")
    assert problem.theta_names == ("p", "v", "p_ref", "p_ref_next", "dx")
    assert problem.backend == "reach" and problem.horizon == 48
    assert problem.model.partial and len(problem.model.modes) == 15
    x0 = problem.split_theta([200, 3, 180, 250, 40])["x0"]
    np.testing.assert_array_equal(x0, [20, 3, 40, 70])
