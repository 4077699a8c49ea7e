"""The JSON Schema (draft 2020-12) of the YAML problem format, built from the loader's own tables.

:func:`problem_schema` returns the schema as plain data; ``empc schema`` prints
it. Every key list, required-key list, enumeration and limit is taken from
:mod:`empc_cli.loader`, :mod:`empc_cli.sections`, :mod:`empc_cli.pwa` and
:mod:`empc_cli.schema` (the loader's field checks), so the schema cannot drift
from what the loader accepts; ``tests/test_schema.py`` checks that against the
loader itself.

What the schema can say is the *shape*: keys, nesting, which values are
numbers, lists or matrices, names, enumerations and bounds. Everything that
depends on dimensions or on the mathematics (matrix sizes, symmetric and
semidefinite weights, the θ names the ``parameters`` mapping must list, mode
domains) is checked by the loader only; ``empc solve``/``empc info`` report
those errors with file and line. Wherever a number is expected an expression
string (``"1/30"``, ``"pi"``, ``"1 - K2*Ts"``) is accepted too. Optional keys
may be ``null`` (the loader treats that as absent).
"""

from __future__ import annotations

import keyword

from . import __version__
from .expressions import BUILTIN_NAMES, MAX_EXPRESSION_LENGTH
from .loader import _TOP_KEYS, _TOP_REQUIRED, MAX_HORIZON, RESERVED_CONSTANTS
from .pwa import (
    _DOMAIN_BOUND_KEYS,
    _DOMAIN_KEYS,
    _DOMAIN_POLY_KEYS,
    _DOMAIN_POLY_REQUIRED,
    _MODE_KEYS,
    _MODE_REQUIRED,
    MAX_MODES,
)
from .schema import MAX_NAME_LENGTH, NAME_RE
from .sections import (
    _BOUND_KEYS,
    _CONSTRAINT_KEYS,
    _DU_PENALTY_KEYS,
    _INPUT_ITEM_KEYS,
    _ITEM_REQUIRED,
    _MODEL_KEYS,
    _MODEL_LTI_REQUIRED,
    _OBJECTIVE_KEYS,
    _PARAM_BOUND_KEYS,
    _PARAM_BOUND_REQUIRED,
    _PENALTY_KEYS,
    _PENALTY_REQUIRED,
    _POLY_KEYS,
    _POLY_REQUIRED,
    _SIGNAL_ITEM_KEYS,
    _TERMINAL_KEYS,
    _TERMINAL_REQUIRED,
    DOMAIN_COVERAGE,
    INPUT_KINDS,
    STATE_KINDS,
    UNIT_RE,
)

__all__ = ["problem_schema", "DIALECT", "key_tables"]

DIALECT = "https://json-schema.org/draft/2020-12/schema"

# The characters of an expression (:mod:`empc_cli.expressions`: literals, names, + - * / ** and parentheses).
_EXPRESSION_PATTERN = r"^[0-9A-Za-z_.+\-*/()\s]+$"


def _ecma(pattern: str) -> str:
    """A Python ``re`` pattern anchored with ``\\Z`` as an anchored ECMA-262 pattern."""
    body = pattern[:-2] if pattern.endswith(r"\Z") else pattern
    return "^" + body.lstrip("^") + "$"


def _ci(word: str) -> str:
    """Case-insensitive regex for ``word`` (ECMA-262 has no inline flags)."""
    return "".join(f"[{c.lower()}{c.upper()}]" if c.isalpha() else c for c in word)


def _ref(name: str) -> dict:
    return {"$ref": f"#/$defs/{name}"}


def _nullable(schema: dict) -> dict:
    return {"anyOf": [schema, {"type": "null"}]}


def _obj(keys, required=(), props=None, description=None, nullable_optional=True, **more) -> dict:
    """A closed mapping with exactly ``keys``; optional keys also accept null."""
    props = props or {}
    missing = [k for k in keys if k not in props]
    if missing:  # a key the loader accepts but the schema does not describe: a bug here, fail loudly
        raise KeyError(f"no schema for key(s) {missing}")
    extra = [k for k in props if k not in keys]
    if extra:
        raise KeyError(f"schema for key(s) {extra} the loader does not accept")
    out = {"type": "object"}
    if description:
        out["description"] = description
    out["properties"] = {k: (props[k] if k in required or not nullable_optional else _nullable(props[k]))
                         for k in keys}
    out["additionalProperties"] = False
    if required:
        out["required"] = list(required)
    out.update(more)
    return out


def _any_required(*keys) -> dict:
    return {"anyOf": [{"required": [k]} for k in keys]}


def key_tables() -> dict:
    """``{$defs name: (allowed keys, required keys)}`` of every closed mapping in the schema."""
    return {
        "problem": (_TOP_KEYS, _TOP_REQUIRED),
        "model": (_MODEL_KEYS, ()),
        "signal_item": (_SIGNAL_ITEM_KEYS, _ITEM_REQUIRED),
        "input_item": (_INPUT_ITEM_KEYS, _ITEM_REQUIRED),
        "state_item": (_INPUT_ITEM_KEYS, _ITEM_REQUIRED),
        "mode": (_MODE_KEYS, _MODE_REQUIRED),
        "domain": (_DOMAIN_KEYS, ()),
        "domain_bounds": (_DOMAIN_BOUND_KEYS, ()),
        "domain_polytope": (_DOMAIN_POLY_KEYS, _DOMAIN_POLY_REQUIRED),
        "constraints": (_CONSTRAINT_KEYS, ()),
        "bounds": (_BOUND_KEYS, ()),
        "polytope": (_POLY_KEYS, _POLY_REQUIRED),
        "objective": (_OBJECTIVE_KEYS, ()),
        "penalty": (_PENALTY_KEYS, _PENALTY_REQUIRED),
        "delta_u_penalty": (_DU_PENALTY_KEYS, _PENALTY_REQUIRED),
        "terminal_weight": (_TERMINAL_KEYS, _TERMINAL_REQUIRED),
        "parameter_bounds": (_PARAM_BOUND_KEYS, _PARAM_BOUND_REQUIRED),
    }


def problem_schema() -> dict:
    """The JSON Schema (draft 2020-12) of an empc problem file, as plain data (see the module docstring)."""
    tables = key_tables()

    def closed(name, props, description=None, **more):
        keys, required = tables[name]
        return _obj(keys, required, props, description, **more)

    name = {"type": "string", "pattern": _ecma(NAME_RE.pattern), "maxLength": MAX_NAME_LENGTH}
    reserved = sorted(RESERVED_CONSTANTS | set(BUILTIN_NAMES)) + sorted(keyword.kwlist)
    steps = {"type": "array", "items": _ref("number"), "minItems": 2, "maxItems": 2,
             "description": "[first, last] step, inclusive"}
    number_or_vector = {"anyOf": [_ref("number"), _ref("vector")],
                        "description": "a list with one entry per component, or a number for all of them"}
    domain_bounds_props = {"min": number_or_vector, "max": number_or_vector}
    bounds_props = dict(domain_bounds_props, steps=steps)
    penalty_props = {
        "weight": _ref("weight"),
        "reference": {"anyOf": [{"type": "string", "pattern": r"^\s*free\s*$"}, number_or_vector],
                      "description": "free (a parameter of the law), or a fixed value; default 0"},
        "steps": steps,
    }
    signal_list = {"type": "array", "items": {"anyOf": [_ref("name"), _ref("signal_item")]}}
    model_props = {
        "sampling_time": _ref("number"),
        "A": _ref("matrix"), "B": _ref("matrix"), "C": _ref("matrix"), "D": _ref("matrix"), "f": _ref("vector"),
        "modes": {"type": "array", "items": _ref("mode"), "minItems": 2, "maxItems": MAX_MODES,
                  "description": "a piecewise-affine model: one entry per mode (then no A, B, C, D, f here)"},
        "domains": {"enum": list(DOMAIN_COVERAGE),
                    "description": "cover (default: the mode domains must cover the bounds) or partial "
                                   "(outside every domain the problem is infeasible)"},
        "states": {"type": "array", "items": {"anyOf": [_ref("name"), _ref("state_item")]}},
        "inputs": {"type": "array", "items": {"anyOf": [_ref("name"), _ref("input_item")]}},
        "outputs": signal_list,
    }
    lti_only = [k for k in ("A", "B", "C", "D", "f") if k in model_props]
    defs = {
        "number": {
            "description": "a number, or an expression string over pi, e, inf, N and the constants (\"1/30\", \"-pi/2\")",
            "anyOf": [{"type": "number"},
                      {"type": "string", "minLength": 1, "maxLength": MAX_EXPRESSION_LENGTH,
                       "pattern": _EXPRESSION_PATTERN}],
        },
        "vector": {"type": "array", "items": _ref("number")},
        "matrix": {"type": "array", "minItems": 1, "description": "a list of rows",
                   "items": {"type": "array", "minItems": 1, "items": _ref("number")}},
        "weight": {"anyOf": [_ref("matrix"), _ref("vector"), _ref("number")],
                   "description": "a matrix, a list (its diagonal) or a number (a multiple of the identity)"},
        "name": name,
        "unit": {"type": "string", "pattern": _ecma(UNIT_RE.pattern)},
        "signal_item": closed("signal_item", {"name": _ref("name"), "unit": _ref("unit")}),
        "input_item": closed("input_item", {"name": _ref("name"), "type": {"enum": list(INPUT_KINDS)},
                                            "unit": _ref("unit")}),
        "state_item": closed("state_item", {"name": _ref("name"), "type": {"enum": list(STATE_KINDS)},
                                            "unit": _ref("unit")}),
        "model": closed(
            "model", model_props,
            "x⁺ = A x + B u + f, y = C x + D u; or a piecewise-affine model given by modes",
            **{"if": {"required": ["modes"], "properties": {"modes": {"type": "array"}}},
               "then": {"properties": {k: {"type": "null"} for k in lti_only}},
               "else": {"required": list(_MODEL_LTI_REQUIRED)}},
        ),
        "mode": closed("mode", {
            "name": _ref("name"),
            "A": _ref("matrix"), "B": _ref("matrix"), "f": _ref("vector"), "C": _ref("matrix"), "D": _ref("matrix"),
            "domain": _ref("domain"),
        }),
        "domain": closed("domain", {
            "states": _ref("domain_bounds"), "inputs": _ref("domain_bounds"),
            "polytopes": {"type": "array", "items": _ref("domain_polytope")},
        }, "the set of (x, u) where the mode applies", **_any_required(*tables["domain"][0])),
        "domain_bounds": closed("domain_bounds", domain_bounds_props, **_any_required("min", "max")),
        "domain_polytope": closed("domain_polytope", {
            "states": _ref("matrix"), "inputs": _ref("matrix"), "rhs": number_or_vector,
        }, "rows states·x + inputs·u ≤ rhs", **_any_required("states", "inputs")),
        "constraints": closed("constraints", {
            "states": _ref("bounds"), "inputs": _ref("bounds"), "outputs": _ref("bounds"), "delta_u": _ref("bounds"),
            "polytopes": {"type": "array", "items": _ref("polytope")},
        }),
        "bounds": closed("bounds", bounds_props, **_any_required("min", "max")),
        "polytope": closed("polytope", {
            "states": _ref("matrix"), "inputs": _ref("matrix"), "rhs": number_or_vector, "steps": steps,
        }, "rows states·x_k + inputs·u_k ≤ rhs", **_any_required("states", "inputs")),
        "objective": closed("objective", {
            "norm": {"anyOf": [{"enum": [1, 2]}, {"type": "number", "minimum": 1e308},
                               {"type": "string", "pattern": "^\\s*\\+?(" + _ci("inf") + "|" + _ci("infinity") + ")\\s*$"},
                               _ref("number")],
                     "description": "2 (quadratic cost, default), 1 or inf (linear cost)"},
            "states": _ref("penalty"), "outputs": _ref("penalty"), "inputs": _ref("penalty"),
            "delta_u": _ref("delta_u_penalty"),
            "terminal": {"anyOf": [{"type": "string", "pattern": f"^\\s*({_ci('lqr')}|{_ci('none')})\\s*$"},
                                   _ref("terminal_weight")],
                         "description": "lqr, none or {weight: P}"},
        }),
        "penalty": closed("penalty", penalty_props),
        "delta_u_penalty": closed("delta_u_penalty", {k: penalty_props[k] for k in tables["delta_u_penalty"][0]}),
        "terminal_weight": closed("terminal_weight", {"weight": _ref("weight")}),
        "parameter_bounds": closed("parameter_bounds", {"min": _ref("number"), "max": _ref("number"),
                                                        "type": {"enum": list(STATE_KINDS)}}),
    }
    top = closed("problem", {
        "name": dict(name, description="default: the file stem"),
        "description": {"type": "string"},
        "constants": {"type": "object", "description": "named numbers usable in every numeric entry",
                      "propertyNames": dict(name, **{"not": {"enum": reserved}}),
                      "additionalProperties": _ref("number")},
        "model": _ref("model"),
        "constraints": _ref("constraints"),
        "objective": _ref("objective"),
        "horizon": {"type": "integer", "minimum": 1, "maximum": MAX_HORIZON},
        "initial_state": {"type": "object", "description": "x_0 as affine expressions of the parameters, one per state",
                          "propertyNames": name,
                          "additionalProperties": {"anyOf": [{"type": "number"},
                                                             {"type": "string", "minLength": 1,
                                                              "maxLength": MAX_EXPRESSION_LENGTH,
                                                              "pattern": _EXPRESSION_PATTERN}]}},
        "backend": dict(name, description="the backend `empc solve` uses unless --backend is given"),
        "parameters": {
            "type": "object", "description": "θ: a finite [min, max] for every state, <input>_prev and <signal>_ref "
                                             "(with initial_state: for each measured signal, in θ order)",
            "propertyNames": name,
            "additionalProperties": {"anyOf": [
                {"type": "array", "items": _ref("number"), "minItems": 2, "maxItems": 2}, _ref("parameter_bounds")]},
        },
    })
    schema = {
        "$schema": DIALECT,
        "title": "empc problem",
        "description": "An MPC problem for empc (explicit model predictive control). "
                       "Generated by `empc schema` from the loader's key tables.",
        "$comment": f"empc {__version__}",
    }
    schema.update(top)
    schema["$defs"] = defs
    return schema
