"""``empc schema``: the JSON Schema accepts exactly the keys the loader accepts, and every shipped problem."""

import copy
import json
import re
from pathlib import Path

import pytest
import yaml

from empc_cli import loader, pwa, sections
from empc_cli.errors import ProblemFileError
from empc_cli.loader import problem_from_dict
from empc_cli.problem_schema import DIALECT, problem_schema

jsonschema = pytest.importorskip("jsonschema")

ROOT = Path(__file__).resolve().parents[1]
PROBLEM_FILES = sorted((ROOT / "problems").glob("*.yaml"))
UNKNOWN = "zzqx_unknown"

# Two problems that between them use every mapping of the format (expressions where numbers go).
LTI = {
    "name": "rich", "description": "every LTI key",
    "constants": {"Ts": "1/10"},
    "model": {
        "sampling_time": "Ts", "A": [[1, "Ts"], [0, 1]], "B": [[0], [1]], "C": [[1, 0]], "D": [[0]], "f": [0, 0],
        "states": [{"name": "p", "unit": "m"}, "v"], "inputs": [{"name": "u", "type": "continuous", "unit": "N"}],
        "outputs": [{"name": "y", "unit": "m"}],
    },
    "constraints": {
        "states": {"min": -5, "max": 5, "steps": [1, 3]}, "inputs": {"min": -1, "max": 1},
        "outputs": {"min": "-4", "max": 4}, "delta_u": {"min": -0.5, "max": 0.5},
        "polytopes": [{"states": [[1, 1]], "inputs": [[0]], "rhs": [8], "steps": [0, 2]}],
    },
    "objective": {
        "norm": 2, "states": {"weight": 1, "reference": 0, "steps": [0, 3]},
        "outputs": {"weight": "pi", "reference": "free"}, "inputs": {"weight": 1},
        "delta_u": {"weight": 1, "steps": [0, 2]}, "terminal": {"weight": [1, 2]},
    },
    "horizon": 3,
    "parameters": {"p": {"min": -1, "max": 1}, "v": [-1, 1], "u_prev": [-1, 1], "y_ref": [-1, 1]},
}
PWA = {
    "model": {
        "modes": [
            {"name": "left", "A": [[1]], "B": [[1]], "f": [0], "C": [[1]], "D": [[0]],
             "domain": {"states": {"max": 0}, "inputs": {"min": -2, "max": 2}}},
            {"name": "right", "A": [[0.5]], "B": [[1]], "C": [[1]],
             "domain": {"polytopes": [{"states": [[-1]], "inputs": [[0]], "rhs": [0]}]}},
        ],
    },
    "constraints": {"inputs": {"min": -1, "max": 1}},
    "objective": {"states": {"weight": 1}, "inputs": {"weight": 1}},
    "horizon": 2,
    "parameters": {"x1": [-1, 1]},
}
# Instance paths of every mapping whose keys the loader checks.
PROBES = [
    (LTI, ()), (LTI, ("model",)), (LTI, ("model", "states", 0)), (LTI, ("model", "inputs", 0)),
    (LTI, ("model", "outputs", 0)), (LTI, ("constraints",)), (LTI, ("constraints", "states")),
    (LTI, ("constraints", "polytopes", 0)), (LTI, ("objective",)), (LTI, ("objective", "states")),
    (LTI, ("objective", "delta_u")), (LTI, ("objective", "terminal")), (LTI, ("parameters", "p")),
    (PWA, ("model", "modes", 0)), (PWA, ("model", "modes", 0, "domain")),
    (PWA, ("model", "modes", 0, "domain", "states")), (PWA, ("model", "modes", 1, "domain", "polytopes", 0)),
]


@pytest.fixture(scope="module")
def schema():
    return problem_schema()


def _loader_keys(base, path):
    """The keys the loader accepts at ``path``: read from its message for an unknown key there."""
    data = copy.deepcopy(base)
    node = data
    for part in path:
        node = node[part]
    node[UNKNOWN] = 1
    with pytest.raises(ProblemFileError) as info:
        problem_from_dict(data)
    msg = info.value.one_line()
    assert "unknown key" in msg, msg
    return tuple(k.strip() for k in msg.split("expected one of:", 1)[1].split(","))


def _expand(node, schema):
    """``node`` and everything it stands for through $ref / anyOf / if-then-else."""
    out, todo = [], [node]
    while todo:
        n = todo.pop()
        if not isinstance(n, dict):
            continue
        if "$ref" in n:
            todo.append(schema["$defs"][n["$ref"].rsplit("/", 1)[1]])
        for key in ("anyOf", "oneOf", "allOf"):
            todo.extend(n.get(key, ()))
        out.append(n)
    return out


def _schema_objects(schema, path):
    """The closed object schemas that describe the instance at ``path``."""
    nodes = _expand(schema, schema)
    for part in path:
        children = []
        for n in nodes:
            if isinstance(part, int) and "items" in n:
                children.append(n["items"])
            elif isinstance(part, str) and part in n.get("properties", {}):
                children.append(n["properties"][part])
            elif isinstance(part, str) and isinstance(n.get("additionalProperties"), dict):
                children.append(n["additionalProperties"])
        nodes = [c for child in children for c in _expand(child, schema)]
    return [n for n in nodes if n.get("additionalProperties") is False and "properties" in n]


def _closed_objects(node):
    if isinstance(node, dict):
        if node.get("additionalProperties") is False and "properties" in node:
            yield tuple(node["properties"])
        for v in node.values():
            yield from _closed_objects(v)
    elif isinstance(node, list):
        for v in node:
            yield from _closed_objects(v)


def test_schema_is_a_valid_draft_2020_12_schema(schema):
    assert schema["$schema"] == DIALECT
    jsonschema.Draft202012Validator.check_schema(schema)


def test_rich_probe_problems_load_and_validate(schema):
    validator = jsonschema.Draft202012Validator(schema)
    for data in (LTI, PWA):
        problem_from_dict(copy.deepcopy(data))
        assert not list(validator.iter_errors(data))


@pytest.mark.parametrize("base,path", PROBES, ids=lambda v: ".".join(map(str, v)) if isinstance(v, tuple) else None)
def test_schema_keys_are_the_loaders_keys(schema, base, path):
    accepted = _loader_keys(base, path)
    objects = _schema_objects(schema, path)
    assert objects, f"no closed object in the schema at {path}"
    assert {tuple(o["properties"]) for o in objects} == {accepted}, path
    # and the schema rejects the unknown key too
    data = copy.deepcopy(base)
    node = data
    for part in path:
        node = node[part]
    node[UNKNOWN] = 1
    assert list(jsonschema.Draft202012Validator(schema).iter_errors(data))


def test_probes_cover_every_key_table_of_the_loader_and_the_schema(schema, monkeypatch):
    seen = set()
    real = loader._check_keys

    def recording(ctx, m, path, allowed, required=()):
        seen.add(tuple(allowed))
        return real(ctx, m, path, allowed, required)

    for module in (loader, sections, pwa):
        monkeypatch.setattr(module, "_check_keys", recording)
    for data in (LTI, PWA):
        problem_from_dict(copy.deepcopy(data))
    monkeypatch.undo()
    probed = {_loader_keys(base, path) for base, path in PROBES}
    assert seen == probed, "a loader key table is not probed (add a probe path)"
    assert set(_closed_objects(schema)) == probed, "a closed object of the schema matches no loader key table"


@pytest.mark.parametrize("path", PROBLEM_FILES, ids=lambda p: p.name)
def test_shipped_problems_validate(schema, path):
    data = yaml.safe_load(path.read_text(encoding="utf-8"))
    errors = [f"{'/'.join(map(str, e.absolute_path))}: {e.message}"
              for e in jsonschema.Draft202012Validator(schema).iter_errors(data)]
    assert not errors, errors


def test_expressions_are_numbers_and_bad_shapes_are_not(schema):
    validator = jsonschema.Draft202012Validator(schema)
    data = copy.deepcopy(LTI)
    data["model"]["sampling_time"] = "1/30"
    data["model"]["A"] = [[1, "pi/4"], [0, "1 - 2*Ts"]]
    assert not list(validator.iter_errors(data))
    for bad in ([[1, True], [0, 1]], [[1, "__import__('os')"], [0, 1]], [1, 2], "A"):
        data["model"]["A"] = bad
        assert list(validator.iter_errors(data)), bad
    data = copy.deepcopy(LTI)
    data["horizon"] = "3"  # the loader wants an integer here, not an expression
    assert list(validator.iter_errors(data))


@pytest.mark.parametrize("name", ["typo_top", "typo_model", "typo_objective", "typo_bound", "typo_polytope",
                                  "hybrid_domain_typo", "hybrid_input_type_typo", "missing_horizon", "missing_B",
                                  "hybrid_A_with_modes", "horizon_too_long", "bool_horizon"])
def test_schema_rejects_what_the_loader_rejects_by_shape(schema, name):
    path = ROOT / "tests" / "data" / "bad" / f"{name}.yaml"
    with pytest.raises(ProblemFileError):
        loader.load_problem(path)
    assert list(jsonschema.Draft202012Validator(schema).iter_errors(yaml.safe_load(path.read_text())))


def test_cli_prints_the_schema(cli):
    res = cli("schema")
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout) == problem_schema()
    assert cli("schema").stdout == res.stdout  # deterministic


def test_cli_writes_the_schema_atomically(cli, tmp_path):
    target = tmp_path / "editor" / "empc-problem.schema.json"
    res = cli("schema", "--out", target, "--json")
    assert res.exit_code == 0, res.output
    assert json.loads(target.read_text(encoding="utf-8")) == problem_schema()
    assert json.loads(res.stdout) == {"file": str(target), "bytes": target.stat().st_size}
    assert sorted(p.name for p in target.parent.iterdir()) == [target.name]  # no temp file left behind
    res = cli("schema", "--out", target, "--quiet")
    assert res.exit_code == 0 and res.output == ""


def test_help_options(cli):
    text = cli("schema", "--help").output
    for opt in ("--out", "--debug", "--quiet", "--json"):
        assert opt in text


def test_readme_documents_the_schema():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    assert re.search(r"^\| `empc schema", readme, re.M)
    assert "# yaml-language-server: $schema=" in readme
