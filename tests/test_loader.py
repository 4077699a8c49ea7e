"""Tests of the YAML problem loader (empc_cli.loader)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from empc_cli.errors import ProblemFileError
from empc_cli.expressions import ExpressionError, evaluate
from empc_cli.loader import MAX_FILE_BYTES, load_problem, load_problem_text, problem_from_dict
from empc_cli.problem import Problem, StepRange, sha256_bytes

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
BAD = Path(__file__).resolve().parent / "data" / "bad"
BAD_FILES = sorted(BAD.glob("*.yaml"))


def _expectation(path: Path):
    """(expected fragment, expected line or None) from a bad file's comments."""
    text = path.read_text(encoding="utf-8")
    first = text.splitlines()[0]
    m = re.match(r"# expect: (.*)\Z", first)
    assert m, f"{path.name}: first line must be '# expect: <field path>: <fragment>'"
    line = None
    for i, ln in enumerate(text.splitlines(), start=1):
        if "# <-- here" in ln:
            line = i
    return m.group(1).strip(), line


def _base():
    """A valid double-integrator problem as plain data."""
    return {
        "model": {"A": [[1, 1], [0, 1]], "B": [[0.5], [1]]},
        "constraints": {"inputs": {"min": [-1], "max": [1]}},
        "objective": {"states": {"weight": 1}, "inputs": {"weight": 1}},
        "horizon": 4,
        "parameters": {"x1": [-5, 5], "x2": [-5, 5]},
    }


# ---------------------------------------------------------------------------
# shipped problems
# ---------------------------------------------------------------------------
def test_drone_loads_to_expected_arrays():
    path = PROBLEMS / "drone.yaml"
    p = load_problem(str(path))
    assert isinstance(p, Problem)
    K1, K2, Ts = 92.880, 3.717, 0.02
    np.testing.assert_allclose(p.model.A, [[1 - K2 * Ts, 0], [Ts, 1]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(p.model.B, [[K1 * Ts], [0]], rtol=0, atol=1e-15)
    np.testing.assert_array_equal(p.model.C, np.eye(2))
    np.testing.assert_array_equal(p.model.D, np.zeros((2, 1)))
    assert p.model.Ts == pytest.approx(0.02)
    assert p.name == "drone"
    assert p.horizon == 5
    assert p.model.state_names == ("psi_dot", "psi")
    assert p.model.input_names == ("u",)
    assert p.theta_names == ("psi_dot", "psi", "u_prev", "psi_dot_ref", "psi_ref")
    assert [q.kind for q in p.parameters] == ["state", "state", "input_prev", "reference", "reference"]
    assert p.parameters[3].signal == "outputs" and p.parameters[3].index == 0
    assert p.parameters[0].unit == "rad/s" and p.parameters[4].unit == "rad"
    np.testing.assert_allclose(p.theta_lb, [-2, -math.pi, -1, -2, -math.pi])
    np.testing.assert_allclose(p.theta_ub, [2, math.pi, 1, 2, math.pi])
    assert p.delta_u_form
    c = p.constraints
    assert c.states.steps == StepRange(1, 4)
    np.testing.assert_allclose(c.states.ub, [2, math.pi])
    assert c.inputs.steps == StepRange(0, 4)
    np.testing.assert_allclose(c.inputs.lb, [-1])
    assert c.delta_u.steps == StepRange(0, 4)
    np.testing.assert_allclose(c.delta_u.ub, [0.005])
    assert c.outputs is None and c.polytopes == ()
    o = p.objective
    assert o.norm == 2 and o.states is None and o.inputs is None
    np.testing.assert_array_equal(o.outputs.weight, np.diag([500.0, 2000.0]))
    assert o.outputs.free and o.outputs.steps == StepRange(0, 4)
    np.testing.assert_array_equal(o.delta_u.weight, [[1.0]])
    assert o.terminal is None and o.terminal_source is None
    assert p.source == str(path)
    assert p.source_sha256 == sha256_bytes(path.read_bytes())
    # immutability of the arrays
    with pytest.raises(ValueError):
        o.outputs.weight[0, 0] = 1.0


def test_drone_split_theta():
    p = load_problem(PROBLEMS / "drone.yaml")
    parts = p.split_theta([0.1, 0.2, 0.3, 0.4, 0.5])
    np.testing.assert_allclose(parts["x0"], [0.1, 0.2])
    np.testing.assert_allclose(parts["u_prev"], [0.3])
    np.testing.assert_allclose(parts["r_outputs"], [0.4, 0.5])


def test_double_integrator_lqr_satisfies_dare():
    p = load_problem(PROBLEMS / "double_integrator.yaml")
    A, B = p.model.A, p.model.B
    Q, R = p.objective.states.weight, p.objective.inputs.weight
    P = p.objective.terminal
    assert p.objective.terminal_source == "lqr"
    np.testing.assert_array_equal(Q, np.eye(2))
    np.testing.assert_array_equal(R, [[1.0]])
    res = A.T @ P @ A - P - A.T @ P @ B @ np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A) + Q
    assert np.max(np.abs(res)) < 1e-9
    np.testing.assert_allclose(P, P.T)
    assert np.min(np.linalg.eigvalsh(P)) > 0
    np.testing.assert_allclose(P, scipy.linalg.solve_discrete_are(A, B, Q, R))
    assert p.horizon == 10 and p.theta_names == ("x1", "x2")
    assert not p.delta_u_form
    assert p.constraints.states.steps == StepRange(1, 10)
    np.testing.assert_array_equal(p.constraints.states.lb, [-5, -5])
    assert p.constraints.inputs.steps == StepRange(0, 9)
    np.testing.assert_array_equal(p.theta_lb, [-5, -5])


# ---------------------------------------------------------------------------
# problem_from_dict and format details
# ---------------------------------------------------------------------------
def test_problem_from_dict_basic():
    p = problem_from_dict(_base())
    assert p.name == "problem" and p.source == "" and p.source_sha256 == ""
    assert p.theta_names == ("x1", "x2")
    assert p.objective.terminal is None


def test_problem_from_dict_accepts_numpy_and_tuples():
    d = _base()
    d["model"]["A"] = np.array([[1.0, 1.0], [0.0, 1.0]])
    d["model"]["B"] = ((0.5,), (1,))
    d["horizon"] = np.int64(3)
    d["parameters"]["x1"] = (np.float64(-1), 1)
    p = problem_from_dict(d)
    np.testing.assert_array_equal(p.model.B, [[0.5], [1]])
    assert p.horizon == 3


def test_steps_expressions_and_defaults():
    d = _base()
    d["model"]["D"] = [[0], [1]]
    d["constraints"]["outputs"] = {"min": -10, "max": 10}
    d["constraints"]["states"] = {"min": [-5, "-inf"], "max": [5, "inf"], "steps": ["N-2", "N"]}
    d["constraints"]["polytopes"] = [
        {"states": [[1, 1]], "inputs": [[0]], "rhs": [3], "steps": [1, "N"]},
        {"inputs": [[1], [-1]], "rhs": [2, 2]},
    ]
    p = problem_from_dict(d)
    assert p.constraints.outputs.steps == StepRange(1, 3)  # D ≠ 0 → [1, N-1]
    assert p.constraints.states.steps == StepRange(2, 4)
    assert p.constraints.states.ub[1] == math.inf
    poly = p.constraints.polytopes
    assert poly[0].steps == StepRange(1, 4) and poly[1].steps == StepRange(0, 3)
    np.testing.assert_array_equal(poly[1].Ex, np.zeros((2, 2)))
    d["model"].pop("D")
    assert problem_from_dict(d).constraints.outputs.steps == StepRange(1, 4)  # D == 0 → [1, N]


def test_weight_forms_and_given_terminal():
    d = _base()
    d["objective"]["states"] = {"weight": [2, 3], "reference": [1, "pi"]}
    d["objective"]["inputs"] = {"weight": [[4]], "reference": "free"}
    d["objective"]["terminal"] = {"weight": "10"}
    d["parameters"]["u1_ref"] = {"min": -1, "max": 1}
    p = problem_from_dict(d)
    np.testing.assert_array_equal(p.objective.states.weight, np.diag([2.0, 3.0]))
    np.testing.assert_allclose(p.objective.states.reference, [1, math.pi])
    np.testing.assert_array_equal(p.objective.terminal, 10 * np.eye(2))
    assert p.objective.terminal_source == "given"
    assert p.theta_names == ("x1", "x2", "u1_ref")
    assert p.parameters[2].kind == "reference" and p.parameters[2].signal == "inputs"


def test_theta_order_all_kinds():
    d = _base()
    d["model"]["C"] = [[1, 0]]
    d["model"]["outputs"] = ["y"]
    d["model"]["inputs"] = ["u"]
    d["objective"] = {
        "states": {"weight": 1, "reference": "free"},
        "outputs": {"weight": 1, "reference": "free"},
        "inputs": {"weight": 1, "reference": "free"},
        "delta_u": {"weight": 1},
    }
    names = ["x1", "x2", "u_prev", "x1_ref", "x2_ref", "y_ref", "u_ref"]
    d["parameters"] = {n: [-1, 1] for n in reversed(names)}
    p = problem_from_dict(d)
    assert p.theta_names == tuple(names)
    assert [q.kind for q in p.parameters] == ["state", "state", "input_prev"] + ["reference"] * 4
    assert [q.signal for q in p.parameters[3:]] == ["states", "states", "outputs", "inputs"]


def test_delta_u_form_from_constraint_only_with_pd_input_weight():
    d = _base()
    d["constraints"]["delta_u"] = {"min": -0.1, "max": 0.1}
    d["parameters"]["u1_prev"] = [-1, 1]
    p = problem_from_dict(d)
    assert p.delta_u_form and p.theta_names == ("x1", "x2", "u1_prev")


def test_constants_and_default_name(tmp_path):
    f = tmp_path / "my-plant.yaml"
    f.write_text(
        "constants: {a: 0.5, b: 'a*2', h: 'N'}\n"
        "model: {A: [[a]], B: [[b]]}\n"
        "objective: {states: {weight: h}, inputs: {weight: 1}}\n"
        "horizon: 3\n"
        "parameters: {x1: ['-b', b]}\n",
        encoding="utf-8",
    )
    p = load_problem(f)
    assert p.name == "my_plant"
    assert p.model.B[0, 0] == 1.0
    np.testing.assert_array_equal(p.objective.states.weight, [[3.0]])


def test_load_problem_text_and_sha():
    text = (PROBLEMS / "drone.yaml").read_text(encoding="utf-8")
    p = load_problem_text(text, file="drone.yaml")
    assert p.source == "drone.yaml"
    assert p.source_sha256 == sha256_bytes(text.encode("utf-8"))


# ---------------------------------------------------------------------------
# bad files
# ---------------------------------------------------------------------------
def test_enough_bad_files():
    assert len(BAD_FILES) >= 15


def _check_error(err: ProblemFileError, name: str, fragment: str, line):
    s = str(err)
    assert "\n" not in s and "\r" not in s, s
    assert name in s, s
    assert fragment in s, f"expected {fragment!r} in {s!r}"
    if line is not None:
        assert err.line == line, s
        assert f"{name}:{line}: " in s, s


@pytest.mark.parametrize("path", BAD_FILES, ids=[p.name for p in BAD_FILES])
def test_bad_file(path):
    fragment, line = _expectation(path)
    with pytest.raises(ProblemFileError) as info:
        load_problem(path)
    _check_error(info.value, path.name, fragment, line)


def test_non_utf8(tmp_path):
    f = tmp_path / "latin1.yaml"
    f.write_bytes(b"# comment\nname: caf\xe9\nhorizon: 3\n")
    with pytest.raises(ProblemFileError) as info:
        load_problem(f)
    _check_error(info.value, "latin1.yaml", "not valid UTF-8", 2)


def test_control_character_has_line():
    with pytest.raises(ProblemFileError) as info:
        load_problem_text("horizon: 5\nname: a\x1fb\n", file="ctl.yaml")
    _check_error(info.value, "ctl.yaml", "unacceptable character #x001f", 2)


def test_file_too_large(tmp_path):
    f = tmp_path / "big.yaml"
    f.write_bytes(b"#" * (MAX_FILE_BYTES + 1))
    with pytest.raises(ProblemFileError) as info:
        load_problem(f)
    _check_error(info.value, "big.yaml", "file too large", None)
    with pytest.raises(ProblemFileError, match="file too large"):
        load_problem_text("#" * (MAX_FILE_BYTES + 1))


def test_missing_file(tmp_path):
    with pytest.raises(ProblemFileError, match="cannot read the file"):
        load_problem(tmp_path / "nope.yaml")


def test_matrix_too_large():
    d = _base()
    row = [0] * 1001
    d["model"]["A"] = [row] * 1000
    with pytest.raises(ProblemFileError, match=r"model\.A: too large"):
        problem_from_dict(d)


def test_deep_nesting_is_an_error():
    text = "model: " + "[" * 5000 + "]" * 5000 + "\n"
    with pytest.raises(ProblemFileError):
        load_problem_text(text)


@pytest.mark.parametrize(
    "mutate, fragment",
    [
        (lambda d: d["objective"].update(norm="-inf"), "objective.norm: expected 2"),
        (lambda d: d["objective"].update(norm=3), "objective.norm: expected 2"),
        (lambda d: d.update(horizon=0), "horizon: expected a positive integer, got 0"),
        (lambda d: d.update(horizon=2.5), "horizon: expected a positive integer"),
        (lambda d: d["model"].update(A=[[True, 0], [0, 1]]), "model.A[0][0]: expected a number, got a boolean"),
        (lambda d: d["model"].update(A=[["1/0", 0], [0, 1]]), "division by zero"),
        (lambda d: d["model"].update(A=[["10.0**1000", 0], [0, 1]]), "numeric overflow"),
        (lambda d: d["model"].update(A=[["(-8)**0.5", 0], [0, 1]]), "not a real number"),
        (lambda d: d["model"].update(A=[["inf-inf", 0], [0, 1]]), "NaN is not allowed"),
        (lambda d: d["model"].update(A=[[10**400, 0], [0, 1]]), "number too large"),
        (lambda d: d["model"].update(f=[0]), "model.f: expected 2 entries, got 1"),
        (lambda d: d["model"].update(D=[[0]]), "model.D: expected 2×1, got 1×1"),
        (lambda d: d["model"].update(sampling_time=-1), "model.sampling_time: must be positive"),
        (lambda d: d.update(constants={"pi": 3}), "constants.pi: 'pi' is reserved"),
        (lambda d: d.update(constants={"lambda": 3}), "Python keyword"),
        (lambda d: d["objective"]["inputs"].update(steps=[0, 2]), "objective.inputs.steps: every u_k"),
        (lambda d: d["objective"]["states"].update(reference=[0, float("nan")]), "objective.states.reference[1]: NaN"),
        (lambda d: d["objective"].update(terminal="lqrr"), "objective.terminal: expected lqr, none or"),
        (lambda d: d["objective"].update(delta_u={"weight": 1, "reference": 0}), "objective.delta_u.reference: unknown key"),
        (lambda d: d["parameters"].update(x1="[-1, 1]"), "parameters.x1: expected [lo, hi]"),
        (lambda d: d["constraints"].update(inputs={}), "constraints.inputs: give min, max or both"),
        (lambda d: d["constraints"].update(inputs={"min": "inf"}), "min is +inf"),
        (lambda d: d["constraints"].update(states={"max": 1, "steps": [0, "N+1"]}), "constraints.states.steps: must satisfy"),
        (lambda d: d["constraints"].update(states={"max": 1, "steps": [0.5, 1]}), "constraints.states.steps[0]: expected an integer step"),
        (lambda d: d["model"].update(states=[{"name": "a", "unit": "m\"/s"}, "b"]), "model.states[0].unit"),
        (lambda d: d.update({1: 2}), "keys must be strings"),
        (lambda d: d["model"].update({"A\nB": 1}), "unknown key"),
    ],
)
def test_dict_errors(mutate, fragment):
    d = _base()
    mutate(d)
    with pytest.raises(ProblemFileError) as info:
        problem_from_dict(d, file="case.yaml")
    _check_error(info.value, "case.yaml", fragment, None)


def test_error_rendering_format():
    text = (
        "model:\n  A: [[1, 1], [0, 1]]\n  B: [[0.5], [1]]\n"
        "objective:\n  outputs:\n    weight: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n  inputs: {weight: 1}\n"
        "horizon: 5\nparameters: {x1: [-1, 1], x2: [-1, 1]}\n"
    )
    with pytest.raises(ProblemFileError) as info:
        load_problem_text(text, file="problems/drone.yaml")
    assert str(info.value) == "problems/drone.yaml:6: objective.outputs.weight: expected 2×2, got 3×3"
    assert info.value.key_path == "objective.outputs.weight" and info.value.line == 6


# ---------------------------------------------------------------------------
# expressions
# ---------------------------------------------------------------------------
def test_expressions():
    names = {"pi": math.pi, "N": 5.0, "K": 2.0}
    assert evaluate("1 - K*0.5", names) == 0.0
    assert evaluate("-(N-1)**2", names) == -16.0
    assert evaluate("+pi/2", names) == pytest.approx(math.pi / 2)
    for bad in ["__import__('os')", "K.real", "[1][0]", "1 if K else 2", "K < 1", "'a'", "True",
                "lambda: 1", "1j", "K // 2", "x\"; import os", "", "9" * 2000]:
        with pytest.raises(ExpressionError):
            evaluate(bad, names)


# ---------------------------------------------------------------------------
# robustness: nothing but ProblemFileError escapes
# ---------------------------------------------------------------------------
_KEYS = st.sampled_from(
    ["name", "model", "A", "B", "C", "D", "f", "states", "inputs", "outputs", "constraints", "objective",
     "horizon", "parameters", "weight", "reference", "steps", "min", "max", "terminal", "norm", "delta_u",
     "polytopes", "rhs", "constants", "x1", "x2", "u1_prev", "sampling_time", "description", "zz"]
)
_SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(-(10**400), 10**400), st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from(["free", "lqr", "none", "N-1", "pi", "1/0", "inf", "abc", "2**2000", "x\"; import os", ""]),
    st.text(max_size=8),
)
_VALUES = st.recursive(
    _SCALARS,
    lambda inner: st.one_of(st.lists(inner, max_size=4), st.dictionaries(_KEYS, inner, max_size=5)),
    max_leaves=25,
)


def _structured():
    """Mostly-valid problems with one random subtree, to reach deep code paths."""
    return st.builds(
        lambda base_key, sub_key, value: (base_key, sub_key, value),
        st.sampled_from(["model", "constraints", "objective", "parameters", "horizon", "constants"]),
        _KEYS,
        _VALUES,
    )


def _assert_only_problem_file_error(fn):
    try:
        fn()
    except ProblemFileError as exc:
        s = str(exc)
        assert "\n" not in s
        assert "internal error" not in s, s
    # any other exception propagates and fails the test


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.dictionaries(_KEYS, _VALUES, max_size=8) | _VALUES)
def test_random_data_only_raises_problem_file_error(data):
    _assert_only_problem_file_error(lambda: problem_from_dict(data))


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_structured())
def test_random_subtree_only_raises_problem_file_error(case):
    base_key, sub_key, value = case
    d = _base()
    if isinstance(d.get(base_key), dict):
        d[base_key][sub_key] = value
    else:
        d[base_key] = value
    _assert_only_problem_file_error(lambda: problem_from_dict(d))


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.text(alphabet=st.sampled_from(list("ab:-[]{}&*!|>'\"#,. \n\t0123456789?%@`\\")), max_size=60))
def test_random_text_only_raises_problem_file_error(text):
    _assert_only_problem_file_error(lambda: load_problem_text(text))
