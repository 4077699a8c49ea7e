"""Tests of the loader's 1/∞ norms, input kinds and PWA models (``model.modes``)."""

from __future__ import annotations

import copy
import math
import random
from pathlib import Path

import numpy as np
import pytest

from empc_cli.errors import ProblemFileError
from empc_cli.loader import load_problem, load_problem_text, problem_from_dict
from empc_cli.problem import LTIModel, Mode, PWAModel, StepRange

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
BAD = Path(__file__).resolve().parent / "data" / "bad"
NEW_BAD = sorted(list(BAD.glob("hybrid_*.yaml")) + list(BAD.glob("norm_*.yaml")))


def _lti():
    return {
        "model": {"A": [[1, 1], [0, 1]], "B": [[0.5], [1]]},
        "constraints": {"inputs": {"min": -1, "max": 1}},
        "objective": {"states": {"weight": 1}, "inputs": {"weight": 1}},
        "horizon": 3,
        "parameters": {"x1": [-5, 5], "x2": [-5, 5]},
    }


def _flappy():
    """The flappy problem as plain data (two modes, binary input)."""
    return {
        "model": {
            "states": ["p", "v"],
            "inputs": [{"name": "u", "type": "binary"}],
            "outputs": ["p"],
            "modes": [
                {"name": "noflap", "A": [[1, 1], [0, 1]], "B": [[0], [0]], "f": [0, 1], "C": [[1, 0]],
                 "domain": {"inputs": {"max": 0.5}}},
                {"name": "flap", "A": [[1, 0], [0, 0]], "B": [[0], [0]], "f": [-9, -9], "C": [[1, 0]],
                 "domain": {"inputs": {"min": 0.5}}},
            ],
        },
        "objective": {"norm": 1, "outputs": {"weight": 1, "reference": "free"}},
        "horizon": 5,
        "parameters": {"p": [0, 400], "v": [-9, 10], "p_ref": [100, 300]},
    }


def _err(d, fragment):
    with pytest.raises(ProblemFileError) as info:
        problem_from_dict(d, file="case.yaml")
    s = str(info.value)
    assert "\n" not in s and fragment in s, s
    return s


# ---------------------------------------------------------------------------
# shipped problems
# ---------------------------------------------------------------------------
def test_flappy_loads():
    p = load_problem(PROBLEMS / "flappy.yaml")
    m = p.model
    assert isinstance(m, PWAModel) and len(m.modes) == 2
    assert all(isinstance(md, Mode) for md in m.modes)
    noflap, flap = m.modes
    assert (noflap.name, flap.name) == ("noflap", "flap")
    np.testing.assert_array_equal(noflap.A, [[1, 1], [0, 1]])
    np.testing.assert_array_equal(noflap.B, [[0], [0]])
    np.testing.assert_array_equal(noflap.f, [0, 1])
    np.testing.assert_array_equal(flap.A, [[1, 0], [0, 0]])
    np.testing.assert_array_equal(flap.B, [[0], [0]])
    np.testing.assert_array_equal(flap.f, [-9, -9])
    for md in m.modes:
        np.testing.assert_array_equal(md.C, [[1, 0]])
        np.testing.assert_array_equal(md.D, [[0]])
    # domains as rows Ex x + Eu u ≤ e: u ≤ 0.5 and −u ≤ −0.5
    np.testing.assert_array_equal(noflap.Ex, [[0, 0]])
    np.testing.assert_array_equal(noflap.Eu, [[1]])
    np.testing.assert_array_equal(noflap.e, [0.5])
    np.testing.assert_array_equal(flap.Ex, [[0, 0]])
    np.testing.assert_array_equal(flap.Eu, [[-1]])
    np.testing.assert_array_equal(flap.e, [-0.5])
    assert noflap.contains(np.zeros(2), np.array([0.0])) and not noflap.contains(np.zeros(2), np.array([1.0]))
    assert flap.contains(np.zeros(2), np.array([1.0])) and not flap.contains(np.zeros(2), np.array([0.0]))
    assert (m.n_x, m.n_u, m.n_y) == (2, 1, 1)
    assert m.state_names == ("p", "v") and m.input_names == ("u",) and m.output_names == ("p",)
    assert p.input_kinds == ("binary",)
    assert p.hybrid and p.kind == "hybrid-linear"
    assert list(p.theta_names) == ["p", "v", "p_ref"]
    assert [q.kind for q in p.parameters] == ["state", "state", "reference"]
    assert p.parameters[2].signal == "outputs" and p.parameters[2].index == 0
    o = p.objective
    assert o.norm == 1 and o.states is None and o.inputs is None and o.delta_u is None
    np.testing.assert_array_equal(o.outputs.weight, [[1.0]])
    assert o.outputs.free and o.outputs.steps == StepRange(0, 4)
    assert o.terminal is None
    assert p.horizon == 5 and not p.delta_u_form
    assert p.theta_lb[1] == -9 and p.theta_ub[1] == 10
    assert p.theta_lb[2] >= p.theta_lb[0] and p.theta_ub[2] <= p.theta_ub[0]
    assert p.model.Ts == pytest.approx(1 / 30)


def test_double_integrator_inf_loads():
    p = load_problem(PROBLEMS / "double_integrator_inf.yaml")
    assert isinstance(p.model, LTIModel)
    assert p.kind == "lti-linear" and not p.hybrid
    o = p.objective
    assert o.norm == math.inf
    assert o.states.steps == StepRange(1, 5)
    assert o.inputs.steps == StepRange(0, 4)
    np.testing.assert_array_equal(o.states.weight, np.eye(2))
    np.testing.assert_array_equal(o.inputs.weight, [[1.0]])
    assert o.terminal is None
    assert p.input_kinds == ("continuous",)
    assert p.horizon == 5 and p.theta_names == ("x1", "x2")
    np.testing.assert_array_equal(p.theta_lb, [-5, -5])
    np.testing.assert_array_equal(p.theta_ub, [5, 5])
    np.testing.assert_array_equal(p.constraints.states.ub, [5, 5])
    assert p.constraints.states.steps == StepRange(1, 5)
    np.testing.assert_array_equal(p.constraints.inputs.lb, [-1])


def test_existing_problems_get_input_kinds():
    for name in ("drone.yaml", "double_integrator.yaml"):
        p = load_problem(PROBLEMS / name)
        assert p.input_kinds == ("continuous",) * p.model.n_u
        assert p.kind == "lti-quadratic" and p.objective.norm == 2


# ---------------------------------------------------------------------------
# norms
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("value, expected", [
    (1, 1), (2, 2), (1.0, 1), ("inf", math.inf), ("infinity", math.inf), ("Inf", math.inf),
    (math.inf, math.inf), (None, 2),
])
def test_norm_values(value, expected):
    d = _lti()
    if value is not None:
        d["objective"]["norm"] = value
    p = problem_from_dict(d)
    assert p.objective.norm == expected
    assert type(p.objective.norm) is type(expected)
    assert p.kind == ("lti-quadratic" if expected == 2 else "lti-linear")


def test_norm_yaml_spellings():
    base = ("model: {A: [[1]], B: [[1]]}\nobjective: {norm: %s, states: {weight: 1}}\n"
            "horizon: 2\nparameters: {x1: [-1, 1]}\n")
    for text in ("inf", '"inf"', "infinity", ".inf", "1"):
        p = load_problem_text(base % text)
        assert p.objective.norm == (1 if text == "1" else math.inf)


def test_linear_weights_any_shape():
    d = _lti()
    d["objective"] = {
        "norm": 1,
        "states": {"weight": [[1, 2], [3, 4], [0, -1]], "reference": [1, 2]},  # 3×2, not symmetric, negative
        "inputs": {"weight": [2]},
        "terminal": {"weight": [[1, -1]]},  # 1×2
    }
    p = problem_from_dict(d)
    o = p.objective
    np.testing.assert_array_equal(o.states.weight, [[1, 2], [3, 4], [0, -1]])
    np.testing.assert_array_equal(o.inputs.weight, [[2]])
    np.testing.assert_array_equal(o.terminal, [[1, -1]])
    assert o.terminal_source == "given"
    d["objective"]["states"]["weight"] = [1, -3]
    np.testing.assert_array_equal(problem_from_dict(d).objective.states.weight, np.diag([1.0, -3.0]))
    d["objective"]["terminal"] = {"weight": 2}
    np.testing.assert_array_equal(problem_from_dict(d).objective.terminal, 2 * np.eye(2))


def test_linear_norm_skips_convexity_but_norm2_keeps_it():
    d = _lti()
    d["objective"] = {"norm": "inf", "states": {"weight": 1}}  # no input weight at all
    assert problem_from_dict(d).objective.inputs is None
    d["objective"]["norm"] = 2
    _err(d, "objective.inputs: required: a positive definite weight on u")


def test_linear_norm_errors():
    d = _lti()
    d["objective"] = {"norm": 1, "states": {"weight": [[1, 0, 0]]}}
    _err(d, "objective.states.weight: expected an m×2 matrix (any number of rows m), got 1×3")
    d["objective"] = {"norm": 1, "states": {"weight": [[1, "inf"]]}}
    _err(d, "objective.states.weight[0][1]: must be finite")
    d["objective"] = {"norm": 1, "states": {"weight": [[1, float("nan")]]}}
    _err(d, "NaN is not allowed")
    d["objective"] = {"norm": 1, "states": {"weight": 1}, "terminal": "lqr"}
    _err(d, "objective.terminal: lqr needs norm 2")
    d["objective"] = {"norm": 0.5, "states": {"weight": 1}}
    _err(d, "objective.norm: expected 2 (quadratic cost), 1 or inf (linear cost), got 0.5")
    d["objective"] = {"norm": True, "states": {"weight": 1}}
    _err(d, "objective.norm: expected 2")
    d["objective"] = {"norm": "-inf", "states": {"weight": 1}}
    _err(d, "objective.norm: expected 2")


# ---------------------------------------------------------------------------
# input kinds
# ---------------------------------------------------------------------------
def test_input_kinds_lti():
    d = _lti()
    d["model"]["B"] = [[0.5, 0, 1], [1, 1, 0]]
    d["model"]["inputs"] = [{"name": "a", "type": "continuous"}, {"name": "b", "type": "binary", "unit": "-"}, {"name": "n", "type": "integer"}]
    d["constraints"]["inputs"] = {"min": [-1, -5, -2], "max": [1, 5, 2]}
    d["objective"]["inputs"] = {"weight": [1, 0, 0]}  # PD on the continuous input only: fine
    p = problem_from_dict(d)
    assert p.input_kinds == ("continuous", "binary", "integer")
    assert p.hybrid and p.kind == "hybrid-quadratic"
    assert isinstance(p.model, LTIModel)
    assert p.extra["units"]["inputs"] == ("", "-", "")
    # Constraints are left as written (binary bounds are implicit)
    np.testing.assert_array_equal(p.constraints.inputs.lb, [-1, -5, -2])
    d["objective"]["inputs"] = {"weight": [0, 1, 1]}
    _err(d, "objective.inputs.weight: must be positive definite")


def test_all_discrete_inputs_need_no_input_weight():
    d = _lti()
    d["model"]["inputs"] = [{"name": "u", "type": "binary"}]
    d["objective"] = {"states": {"weight": 1}}
    assert problem_from_dict(d).kind == "hybrid-quadratic"


def test_input_kind_errors():
    d = _lti()
    d["model"]["inputs"] = [{"name": "n", "type": "integer"}]
    d["constraints"]["inputs"] = {"min": 0.2, "max": 0.8}
    _err(d, "constraints.inputs: integer input 'n' has no integer value in [0.2, 0.8]")
    d["constraints"]["inputs"] = {"min": -2, "max": 2, "steps": [0, 1]}
    _err(d, "constraints.inputs.steps: integer input 'n' needs bounds at every step 0..N-1, got [0, 1]")
    d["constraints"].pop("inputs")
    _err(d, "constraints.inputs: integer input 'n' needs finite min and max")
    d["model"]["inputs"] = [{"name": "u", "type": "binary"}]
    d["constraints"]["inputs"] = {"min": 2}
    _err(d, "constraints.inputs: binary input 'u' can be neither 0 nor 1 within its bounds [2, inf]")
    d["constraints"]["inputs"] = {"min": 0.5}  # admits 1: fine
    assert problem_from_dict(d).input_kinds == ("binary",)
    d["model"]["inputs"] = [{"name": "u", "type": 3}]
    _err(d, "model.inputs[0].type: expected one of continuous, binary, integer, got 3")
    d["model"]["inputs"] = [{"name": "u", "kind": "binary"}]
    _err(d, "model.inputs[0].kind: unknown key")
    d["model"]["inputs"] = ["u"]
    d["model"]["outputs"] = [{"name": "y1", "type": "binary"}, "y2"]
    _err(d, "model.outputs[0].type: unknown key")


# ---------------------------------------------------------------------------
# PWA models
# ---------------------------------------------------------------------------
def test_flappy_dict_and_theta_names():
    p = problem_from_dict(_flappy())
    assert p.theta_names == ("p", "v", "p_ref")
    assert p.kind == "hybrid-linear"


def test_pwa_defaults_and_rows():
    d = _lti()
    d["model"] = {
        "modes": [
            {"A": [[1, 1], [0, 1]], "B": [[0.5], [1]],
             "domain": {"states": {"min": ["-inf", -1], "max": [0, 1]}, "inputs": {"min": -1},
                        "polytopes": [{"states": [[1, 1]], "inputs": [[1]], "rhs": 3}]}},
            {"A": [[1, 0], [0, 1]], "B": [[0.5], [1]], "D": [[0], [0]],
             "domain": {"states": {"min": [0, "-inf"]}}},
        ],
    }
    d["constraints"]["states"] = {"min": [-5, -1], "max": [5, 1]}
    d["parameters"]["x2"] = [-1, 1]  # the box x2 ∈ [-1, 1], u ∈ [-1, 1] lies in mode 1's bounds
    d["objective"]["terminal"] = {"weight": 1}
    p = problem_from_dict(d)
    m0, m1 = p.model.modes
    assert (m0.name, m1.name) == ("mode1", "mode2")
    np.testing.assert_array_equal(m0.C, np.eye(2))
    np.testing.assert_array_equal(m0.f, [0, 0])
    assert p.model.output_names == ("x1", "x2")
    # rows: x1 ≤ 0; −x2 ≤ 1; x2 ≤ 1; −u ≤ 1; then the polytope x1 + x2 + u ≤ 3
    np.testing.assert_array_equal(m0.Ex, [[1, 0], [0, -1], [0, 1], [0, 0], [1, 1]])
    np.testing.assert_array_equal(m0.Eu, [[0], [0], [0], [-1], [1]])
    np.testing.assert_array_equal(m0.e, [0, 1, 1, 1, 3])
    np.testing.assert_array_equal(m1.Ex, [[-1, 0]])
    np.testing.assert_array_equal(m1.Eu, [[0]])
    np.testing.assert_array_equal(m1.e, [0])
    assert p.kind == "hybrid-quadratic" and p.input_kinds == ("continuous",)
    with pytest.raises(ValueError):
        m0.A[0, 0] = 2.0


def test_pwa_integer_input_combinations():
    # modes split on an integer input n ∈ {-1, 0, 1}: n ≤ 0 and n ≥ 1 cover every value
    d = _lti()
    d["model"] = {
        "inputs": [{"name": "n", "type": "integer"}],
        "modes": [
            {"name": "low", "A": [[0.5]], "B": [[1]], "domain": {"inputs": {"max": 0}}},
            {"name": "high", "A": [[0.9]], "B": [[1]], "domain": {"inputs": {"min": 1}}},
        ],
    }
    d["parameters"] = {"x1": [-1, 1]}
    d["objective"] = {"norm": 1, "states": {"weight": 1}}
    assert problem_from_dict(d).input_kinds == ("integer",)
    d["model"]["modes"][1]["domain"] = {"inputs": {"min": 0.5}}  # gap (0, 0.5) holds no integer: fine
    problem_from_dict(d)
    d["constraints"]["inputs"] = {"min": -1, "max": 2}
    d["model"]["modes"][1]["domain"] = {"inputs": {"min": 1, "max": 1}}  # n = 2 in no domain
    _err(d, "model.modes: the mode domains do not cover the state and input bounds: no mode applies at x1 = ")
    d["model"]["modes"][1]["domain"] = {"inputs": {"min": 0}}  # both at n = 0
    _err(d, "model.modes[1].domain: overlaps mode 'low' at n = 0")


def test_pwa_state_split_touching_is_fine_overlap_is_not():
    d = _lti()
    d["model"] = {"modes": [
        {"name": "l", "A": [[0.5]], "B": [[1]], "domain": {"states": {"max": 0}}},
        {"name": "r", "A": [[0.9]], "B": [[1]], "domain": {"polytopes": [{"states": [[-1]], "rhs": [0]}]}},
    ]}
    d["parameters"] = {"x1": [-1, 1]}
    problem_from_dict(d)
    d["model"]["modes"][1]["domain"] = {"polytopes": [{"states": [[-1]], "inputs": [[1]], "rhs": [0.1]}]}
    _err(d, "model.modes[1].domain: overlaps mode 'l'")


def test_pwa_errors():
    cases = [
        (lambda d: d["model"].update(B=[[0], [0]]), "model.B: not allowed together with model.modes"),
        (lambda d: d["model"].update(modes=[]), "model.modes: expected at least 2 modes, got 0"),
        (lambda d: d["model"].update(modes="x"), "model.modes: expected a list of modes"),
        (lambda d: d["model"]["modes"].__setitem__(0, 3), "model.modes[0]: expected a mapping"),
        (lambda d: d["model"]["modes"][0].pop("domain"), "model.modes[0].domain: required"),
        (lambda d: d["model"]["modes"][0].pop("B"), "model.modes[0].B: required"),
        (lambda d: d["model"]["modes"][0].update(A=[[1, 1]]), "model.modes[0].A: expected a square matrix, got 1×2"),
        (lambda d: d["model"]["modes"][1].update(B=[[0, 1], [0, 1]]), "model.modes[1].B: expected 2×1, got 2×2"),
        (lambda d: d["model"]["modes"][1].update(C=[[1, 0], [0, 1]]), "model.modes[1].C: expected 1×2, got 2×2"),
        (lambda d: d["model"]["modes"][1].pop("C"), "model.modes[1].C: required: model.modes[0] gives C"),
        (lambda d: d["model"]["modes"][1].update(f=[1]), "model.modes[1].f: expected 2 entries, got 1"),
        (lambda d: d["model"]["modes"][1].update(D=[[1, 1]]), "model.modes[1].D: expected 1×1, got 1×2"),
        (lambda d: d["model"]["modes"][1].update(name="noflap"), "model.modes[1].name: duplicate mode name 'noflap'"),
        (lambda d: d["model"]["modes"][1].update(name="a b"), "model.modes[1].name: invalid name"),
        (lambda d: d["model"]["modes"][1].update(Ex=1), "model.modes[1].Ex: unknown key"),
        (lambda d: d["model"]["modes"][1].update(domain={}), "model.modes[1].domain: give states, inputs or polytopes"),
        (lambda d: d["model"]["modes"][1].update(domain={"inputs": {}}), "model.modes[1].domain.inputs: give min, max or both"),
        (lambda d: d["model"]["modes"][1].update(domain={"inputs": {"min": 0.5, "steps": [0, 1]}}), "model.modes[1].domain.inputs.steps: unknown key"),
        (lambda d: d["model"]["modes"][1].update(domain={"inputs": {"min": 2, "max": 1}}), "model.modes[1].domain.inputs.min[0]: min 2 > max 1"),
        (lambda d: d["model"]["modes"][1].update(domain={"polytopes": [{"inputs": [[1]]}]}), "model.modes[1].domain.polytopes[0].rhs: required"),
        (lambda d: d["model"]["modes"][1].update(domain={"polytopes": [{"rhs": 1}]}), "model.modes[1].domain.polytopes[0]: give states, inputs or both"),
        (lambda d: d["model"]["modes"][1].update(domain={"polytopes": [{"states": [[1, 0, 0]], "rhs": 1}]}), "model.modes[1].domain.polytopes[0].states: expected 1×2, got 1×3"),
        (lambda d: d["model"]["modes"][1].update(domain={"inputs": {"min": 0.5}, "states": {"max": [-1, "inf"]}}), "model.modes: the mode domains do not cover"),
        (lambda d: d["model"]["modes"][1].update(domain={"inputs": {"min": 2}}), "model.modes[1].domain: empty within the state and input bounds"),
        (lambda d: d["model"]["modes"][0].update(domain={"inputs": {"max": 1}}), "model.modes[1].domain: overlaps mode 'noflap' at u = 1"),
        (lambda d: d["objective"].update(terminal="lqr"), "objective.terminal: lqr needs norm 2"),
        (lambda d: d["parameters"].update(p_ref=[0, "inf"]), "parameters.p_ref: bounds must be finite"),
    ]
    for mutate, fragment in cases:
        d = _flappy()
        mutate(d)
        _err(d, fragment)


def test_modes_with_state_bounds_and_partial_steps():
    # a state split at p = 200; the state bounds only cover steps [1, 2] of 0..N-1 = 0..4,
    # so the box is unbounded in p and the split must cover everything
    d = _flappy()
    d["model"]["modes"] = [
        {"name": "up", "A": [[1, 1], [0, 1]], "B": [[0], [-1]], "C": [[1, 0]], "domain": {"states": {"max": [200, "inf"]}}},
        {"name": "down", "A": [[1, 1], [0, 1]], "B": [[0], [-2]], "C": [[1, 0]], "domain": {"states": {"min": [200, "-inf"]}}},
    ]
    d["constraints"] = {"states": {"min": [0, -9], "max": [400, 10], "steps": [1, 2]}}
    p = problem_from_dict(d)
    assert [md.name for md in p.model.modes] == ["up", "down"]
    d["model"]["modes"][1]["domain"] = {"states": {"min": [200, "-inf"], "max": [500, "inf"]}}
    _err(d, "model.modes: the mode domains do not cover the state and input bounds: no mode applies at p = ")
    d["constraints"]["states"]["steps"] = [1, 5]  # now p ≤ 400 at every step that matters
    problem_from_dict(d)


def test_flappy_yaml_errors_have_lines():
    text = (PROBLEMS / "flappy.yaml").read_text(encoding="utf-8")
    # u ≥ 0.25 still meets u ≤ 0.5 only where u is not binary: fine
    load_problem_text(text.replace("inputs: {min: 0.5}", "inputs: {min: 0.25}"))
    bad = text.replace("inputs: {min: 0.5}", "inputs: {min: 0}")  # both modes at u = 0
    with pytest.raises(ProblemFileError) as info:
        load_problem_text(bad, file="flappy.yaml")
    line = next(i for i, ln in enumerate(bad.splitlines(), 1) if "inputs: {min: 0}" in ln) - 1
    assert info.value.line == line  # the `domain:` key of the second mode
    assert str(info.value) == f"flappy.yaml:{line}: model.modes[1].domain: overlaps mode 'noflap' at u = 0 (domains may share only boundaries)"


# ---------------------------------------------------------------------------
# bad files
# ---------------------------------------------------------------------------
def test_enough_new_bad_files():
    assert len(NEW_BAD) >= 10
    for path in NEW_BAD:
        assert "# <-- here" in path.read_text(encoding="utf-8"), path.name


def test_new_bad_files_one_line_with_path_and_line():
    """Also run by tests/test_loader.py::test_bad_file; here the field path is required."""
    for path in NEW_BAD:
        text = path.read_text(encoding="utf-8")
        fragment = text.splitlines()[0][len("# expect: "):].strip()
        line = next(i for i, ln in enumerate(text.splitlines(), 1) if "# <-- here" in ln)
        with pytest.raises(ProblemFileError) as info:
            load_problem(path)
        s = str(info.value)
        assert "\n" not in s, s
        assert fragment in s, (path.name, s)
        assert info.value.key_path and s.startswith(f"{path}:{line}: {info.value.key_path}: "), s


# ---------------------------------------------------------------------------
# robustness: random mutations of hybrid problems raise only ProblemFileError
# ---------------------------------------------------------------------------
_JUNK = [None, True, 0, -1, 0.5, 2, 1e300, float("inf"), float("nan"), "inf", "binary", "x", "", [], [[]], [1], [[1]],
         [[1, 2], [3, 4]], {}, {"min": 0}, {"max": [1, 2]}, [{"states": [[1, 0]], "rhs": 1}], "N", "1/0"]


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, prefix + (i,))


def test_random_mutations_only_raise_problem_file_error():
    rng = random.Random(1234)
    base = _flappy()
    base["constraints"] = {"states": {"min": [0, -9], "max": [400, 10]}}
    paths = [p for p in _paths(base) if p]
    for _ in range(400):
        d = copy.deepcopy(base)
        for _ in range(rng.randint(1, 2)):
            path = rng.choice(paths)
            node = d
            try:
                for k in path[:-1]:
                    node = node[k]
                node[path[-1]] = copy.deepcopy(rng.choice(_JUNK))
            except (KeyError, IndexError, TypeError):
                continue
        try:
            problem_from_dict(d)
        except ProblemFileError as exc:
            s = str(exc)
            assert "\n" not in s and "internal error" not in s, s
