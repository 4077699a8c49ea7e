"""Hostile input never hurts.

The rule: a bad problem file makes ``empc solve FILE`` exit 2 with ONE line on
stderr, ``error: <file>[:<line>]: <field.path>: <what is wrong>`` (no field
path only for file-level faults: syntax, encoding, size, ...), no traceback,
in bounded time and memory, and nothing under the working directory (``out/``
included) is created or changed. Names from a problem file never inject code
into generated files.

What runs here, through the real CLI entry (:func:`empc_cli.cli.main`, in-process,
stderr captured) and, for the time and memory bounds, real subprocesses under
``RLIMIT_AS``:

* the corpus ``tests/data/hostile/`` (first line ``# expect: <fragment>``, or
  ``ok`` = must load, ``error`` = any clean error, ``any`` = either; an optional
  ``# <-- here`` marks the line the error must name), with libyaml and with
  PyYAML's pure-Python parser;
* hypothesis: random YAML-ish text, random bytes, random nested structures
  dumped with yaml, mutations of the shipped problems;
* big inputs generated at run time (5000×5000 matrices, alias bombs, deep
  nesting, FIFOs, /dev/zero, problems whose condensed program would need
  gigabytes);
* every name field with quoting/injection payloads: refused in one line, or
  solved and exported to a Python module that imports without side effects and
  C that compiles.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import os
import re
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import PROBLEMS, ROOT, snapshot
from empc_cli import yamlsource
from empc_cli.cli import main
from empc_cli.errors import ProblemFileError
from empc_cli.loader import MAX_PROGRAM_ENTRIES, load_problem
from empc_cli.schema import MAX_ABS_NUMBER, MAX_MATRIX_ENTRIES
from empc_cli.yamlsource import MAX_DEPTH, MAX_FILE_BYTES, MAX_YAML_NODES

HOSTILE = Path(__file__).resolve().parent / "data" / "hostile"
HOSTILE_FILES = sorted(HOSTILE.iterdir())
SHIPPED = {p.name: yaml.safe_load(p.read_text(encoding="utf-8")) for p in sorted(PROBLEMS.glob("*.yaml"))}

#: Messages about the file as a whole or its top-level node (no field path to name).
FILE_LEVEL = (
    "YAML syntax error", "YAML error", "not valid UTF-8", "not valid Unicode", "file too large", "cannot read the file",
    "the file is empty", "expected a mapping at the top level", "anchors and aliases are not allowed",
    "unacceptable character", "YAML structure nested too deeply", "structure nested too deeply",
    "unsupported YAML tag", "cannot read the number", "cannot read the boolean", "mapping keys must be plain names",
)
HYPOTHESIS = dict(deadline=None, derandomize=True, database=None,
                  suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------
def _cli(capsys, *args):
    """Run ``empc *args`` in-process; return (exit code, stdout, stderr)."""
    capsys.readouterr()
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def _expected_error(file):
    """The loader's verdict on ``file``: None (it loads) or its ProblemFileError."""
    try:
        load_problem(file)
    except ProblemFileError as exc:
        return exc
    return None


def _check_error_line(line: str, file, exc=None):
    """``line`` is ``error: <file>[:<line>]: <field.path>: <message>`` (path optional for file-level faults)."""
    assert line.startswith(f"error: {file}"), line
    m = re.match(rf"error: {re.escape(str(file))}(?::(\d+))?: (.*)\Z", line)
    assert m, line
    rest = m.group(2)
    assert "internal error" not in rest and "Traceback" not in rest, line
    if exc is not None:
        assert line == f"error: {exc.one_line()}", (line, exc.one_line())
        if exc.key_path:
            assert rest.startswith(exc.key_path + ": "), line
        else:
            assert rest.startswith(FILE_LEVEL), f"no field path: {line}"
    return rest


def assert_refused(capsys, root: Path, file, fragment=None):
    """``empc solve FILE``: exit 2, one well-formed stderr line, nothing under ``root`` created or changed."""
    exc = _expected_error(file)
    assert exc is not None, f"{file} loads"
    before = snapshot(root)
    code, out, err = _cli(capsys, "solve", file)
    assert code == 2, (code, out, err)
    assert "Traceback" not in out + err
    lines = err.splitlines()
    assert len(lines) == 1, lines
    _check_error_line(lines[0], file, exc)
    if fragment:
        assert fragment in lines[0], (fragment, lines[0])
    assert snapshot(root) == before
    return lines[0]


def assert_loads_or_refused(capsys, root: Path, file):
    """Either the problem loads (then fine) or ``empc solve`` refuses it cleanly."""
    try:
        load_problem(file)
    except ProblemFileError:
        assert_refused(capsys, root, file)


@pytest.fixture
def work(workdir):
    """``workdir`` with an ``out/`` that already holds a file (so "out/ untouched" means something)."""
    (workdir / "out").mkdir()
    (workdir / "out" / "keep.txt").write_text("do not touch\n")
    return workdir


def _expectation(path: Path):
    raw = path.read_bytes()
    head = raw.split(b"\n", 1)[0].decode("utf-8", "replace").lstrip("\ufeff").strip()
    expect = head.split("expect:", 1)[1].strip() if head.startswith("# expect:") else "error"
    lines = re.split(r"\r\n|\r|\n", raw.decode("utf-8", "replace"))
    line = next((i for i, text in enumerate(lines, 1) if "# <-- here" in text), None)
    return expect, line


# ---------------------------------------------------------------------------
# the corpus
# ---------------------------------------------------------------------------
def test_corpus_is_substantial():
    assert len(HOSTILE_FILES) >= 200
    kinds = {_expectation(p)[0] for p in HOSTILE_FILES}
    assert "ok" in kinds and len(kinds) > 100


@pytest.mark.parametrize("path", HOSTILE_FILES, ids=[p.name for p in HOSTILE_FILES])
def test_corpus_file(work, capsys, path):
    expect, line = _expectation(path)
    local = work / path.name
    shutil.copyfile(path, local)
    exc = _expected_error(local.name)
    if expect == "ok":
        assert exc is None, str(exc)
        return
    if expect == "any" and exc is None:
        return
    assert exc is not None, f"{path.name} loads but should not ({expect})"
    msg = assert_refused(capsys, work, local.name, None if expect in ("error", "any") else expect)
    if line is not None:
        assert exc.line == line, msg


def test_corpus_with_the_pure_python_parser(monkeypatch):
    """Same verdicts without libyaml (PyYAML's pure-Python parser, the fallback)."""
    monkeypatch.setattr(yamlsource, "_Loader", yamlsource._PyLoader)
    for path in HOSTILE_FILES:
        expect, line = _expectation(path)
        exc = _expected_error(path)
        if expect == "ok":
            assert exc is None, (path.name, str(exc))
        elif expect != "any":
            assert exc is not None, path.name
            s = str(exc)
            assert "\n" not in s and "internal error" not in s, s
            if expect != "error":
                assert expect in s, (path.name, expect, s)
            if line is not None:
                assert exc.line == line, (path.name, s)


def test_crlf_bom_and_tabs_in_flow_solve(work, capsys):
    """CRLF line endings and a byte-order mark are accepted; the problem solves like the LF original."""
    for name in ("crlf_ok.yaml", "bom_crlf_ok.yaml", "cr_only.yaml"):
        shutil.copyfile(HOSTILE / name, work / name)
        code, out, err = _cli(capsys, "solve", "-q", name)
        assert code == 0, err
    assert (work / "out" / "hostile.partition.npz").exists()


# ---------------------------------------------------------------------------
# hypothesis: random text, bytes, structures, mutations of the shipped problems
# ---------------------------------------------------------------------------
_TOKENS = st.sampled_from([
    "model:", "horizon:", "parameters:", "objective:", "A:", "B:", "name:", "\n", "\n  ", "\r\n", "\t", " ", "- ", ": ",
    "[", "]", "{", "}", ",", "&a ", "*a", "!!python/object/apply:os.system ", "!!binary ", "!local ", "---\n", "...\n",
    "%YAML 1.1\n", "%TAG ! tag:yaml.org,2002:python/\n", "? ", "<<: ", "|\n", ">-\n", "'", '"', "\\", "#", "\ufeff",
    "\x00", "\x1b", "\x85", "\u2028", "é", "1e308", "-1e308", ".nan", ".inf", "9" * 40, "0x1f", "1:30", "~", "yes",
    "2001-12-14", "'1/0'", "\"__import__('os')\"", "[[1]]", "{min: -1, max: 1}",
])
_TEXT = st.lists(_TOKENS | st.text(st.characters(blacklist_categories=("Cs",)), max_size=3), max_size=40).map("".join)


@settings(max_examples=120, **HYPOTHESIS)
@given(text=_TEXT)
def test_random_yaml_text(work, capsys, text):
    f = work / "random.yaml"
    f.write_text(text, encoding="utf-8", newline="")
    assert_loads_or_refused(capsys, work, f.name)


@settings(max_examples=40, **HYPOTHESIS)
@given(data=st.binary(max_size=300))
def test_random_bytes(work, capsys, data):
    f = work / "random.yaml"
    f.write_bytes(data)
    assert_loads_or_refused(capsys, work, f.name)


_KEYS = st.sampled_from(["name", "model", "A", "B", "C", "D", "f", "modes", "domain", "states", "inputs", "outputs",
                         "constraints", "objective", "horizon", "parameters", "weight", "reference", "steps", "min",
                         "max", "terminal", "norm", "delta_u", "polytopes", "rhs", "constants", "type", "unit",
                         "x1", "x2", "u", "p", "v", "zz", "<<", ""]) | st.text(max_size=6)
_HOSTILE_STRINGS = ["", " ", "free", "lqr", "none", "inf", "-inf", "nan", "N", "N+1", "1/0", "10**400", "binary",
                    "integer", "x\"; import os #", "'''", '"""', "}{", "\\", "\n", "é", "\u202e", "x" * 70]
_SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(-(10**20), 10**20), st.sampled_from([10**400, -(10**400), 2**63, -(2**64)]),
    st.floats(allow_nan=True, allow_infinity=True), st.sampled_from([1e308, -1e308, 1e-320, -0.0, MAX_ABS_NUMBER * 10]),
    st.sampled_from(_HOSTILE_STRINGS), st.text(st.characters(blacklist_categories=("Cs",)), max_size=8),
)
_TREES = st.recursive(_SCALARS, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(_KEYS, inner, max_size=5),
                      max_leaves=25)


def _dump(data, flow: bool, unicode: bool) -> str:
    return yaml.safe_dump(data, default_flow_style=flow, allow_unicode=unicode, sort_keys=False)


@settings(max_examples=120, **HYPOTHESIS)
@given(data=st.dictionaries(_KEYS, _TREES, max_size=8) | _TREES, flow=st.booleans(), unicode=st.booleans())
def test_random_structures(work, capsys, data, flow, unicode):
    f = work / "structure.yaml"
    f.write_text(_dump(data, flow, unicode), encoding="utf-8")
    assert_loads_or_refused(capsys, work, f.name)


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, prefix + (i,))


def _get(obj, path):
    for k in path:
        obj = obj[k]
    return obj


_SPECIAL_NUMBERS = st.sampled_from([float("nan"), float("inf"), -float("inf"), 1e308, -1e308, 10**400, -(10**400),
                                    10**20, 1e-320, 0, -0.0, 2**63, "", "1e999", "nan", "é"])


@st.composite
def _mutants(draw):
    """A shipped problem with 1-3 mutations: delete a key, replace a value (random type), insert an unknown key,
    transpose/resize a matrix, or swap a number for NaN/±inf/±1e308/10**400/... ."""
    name = draw(st.sampled_from(sorted(SHIPPED)))
    d = copy.deepcopy(SHIPPED[name])
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _paths(d) if p]
        if not paths:
            break
        path = draw(st.sampled_from(paths))
        parent, key = _get(d, path[:-1]), path[-1]
        op = draw(st.sampled_from(["delete", "replace", "insert", "matrix", "number", "string"]))
        if op == "delete":
            del parent[key]
        elif op == "replace":
            parent[key] = draw(_TREES)
        elif op == "insert":
            target = parent if isinstance(parent, dict) else d
            target[draw(_KEYS)] = draw(_TREES)
        elif op == "matrix":
            matrices = [p for p in paths if isinstance(_get(d, p), list) and _get(d, p)
                        and all(isinstance(r, list) and r for r in _get(d, p))]
            if matrices:
                mp = draw(st.sampled_from(matrices))
                M = _get(d, mp)
                how = draw(st.sampled_from(["transpose", "add_row", "drop_row", "add_col", "ragged"]))
                if how == "transpose" and len({len(r) for r in M}) == 1:
                    M = [list(c) for c in zip(*M)]
                elif how == "add_row":
                    M = M + [list(M[0])]
                elif how == "drop_row":
                    M = M[:-1]
                elif how == "add_col":
                    M = [r + [0] for r in M]
                else:
                    M = [M[0] + [1]] + M[1:]
                _get(d, mp[:-1])[mp[-1]] = M
        elif op == "number":
            nums = [p for p in paths if isinstance(_get(d, p), (int, float)) and not isinstance(_get(d, p), bool)]
            if nums:
                q = draw(st.sampled_from(nums))
                _get(d, q[:-1])[q[-1]] = draw(_SPECIAL_NUMBERS)
        else:
            parent[key] = draw(st.sampled_from(_HOSTILE_STRINGS) | st.text(max_size=5))
    return d, draw(st.booleans()), draw(st.booleans())


@settings(max_examples=200, **HYPOTHESIS)
@given(case=_mutants())
def test_mutated_shipped_problems(work, capsys, case):
    d, flow, unicode = case
    f = work / "mutant.yaml"
    f.write_text(_dump(d, flow, unicode), encoding="utf-8")
    assert_loads_or_refused(capsys, work, f.name)


# ---------------------------------------------------------------------------
# explicit cases: numbers in every numeric field kind
# ---------------------------------------------------------------------------
def _tiny():
    """A one-state problem that solves in milliseconds."""
    return {
        "name": "hostile",
        "description": "a one-state plant",
        "model": {"sampling_time": 0.1, "A": [[1]], "B": [[1]], "C": [[1]],
                  "states": [{"name": "x", "unit": "m"}], "inputs": ["u"], "outputs": ["y"]},
        "constraints": {"states": {"min": -5, "max": 5}, "inputs": {"min": -1, "max": 1}},
        "objective": {"states": {"weight": 1}, "inputs": {"weight": 1}, "terminal": {"weight": 1}},
        "horizon": 2,
        "parameters": {"x": [-5, 5]},
    }


_NUMERIC_FIELDS = {
    "matrix entry": (("model", "A", 0, 0), "model.A[0][0]"),
    "vector entry": (("model", "f"), "model.f"),
    "sampling time": (("model", "sampling_time"), "model.sampling_time"),
    "bound": (("constraints", "states", "max"), "constraints.states.max"),
    "weight": (("objective", "inputs", "weight"), "objective.inputs.weight"),
    "reference": (("objective", "states", "reference"), "objective.states.reference"),
    "terminal weight": (("objective", "terminal", "weight"), "objective.terminal.weight"),
    "horizon": (("horizon",), "horizon"),
    "steps": (("constraints", "inputs", "steps"), "constraints.inputs.steps"),
    "parameter box": (("parameters", "x", 0), "parameters.x"),
    "constant": (("constants", "K"), "constants.K"),
}
_BAD_NUMBERS = {"nan": float("nan"), "inf": float("inf"), "-inf": -float("inf"), "1e308": 1e308, "-1e308": -1e308,
                "10**400": 10**400, "-10**400": -(10**400), "1e20": 1e20}


def _set(d, path, value):
    node = d
    for k in path[:-1]:
        node = node.setdefault(k, {}) if isinstance(k, str) else node[k]
    node[path[-1]] = value


@pytest.mark.parametrize("field", list(_NUMERIC_FIELDS))
def test_bad_numbers_in_every_numeric_field(work, capsys, field):
    """NaN, ±inf, ±1e308, ±10**400 and 1e20 in each kind of numeric field: refused with that field's path
    (except where a value is legal there: inf in a bound, any finite constant)."""
    path, shown = _NUMERIC_FIELDS[field]
    for label, value in _BAD_NUMBERS.items():
        d = _tiny()
        if field == "steps":
            value = [0, value]
        elif field == "vector entry":
            value = [value]
        elif field == "constant":
            d["model"]["A"] = [["K / K"]]
        _set(d, path, value)
        f = work / "numbers.yaml"
        f.write_text(_dump(d, False, False), encoding="utf-8")
        legal = (field == "bound" and label == "inf") or (field == "constant" and label in ("1e308", "-1e308", "1e20", "10**400", "-10**400"))
        exc = _expected_error(f.name)
        if legal and exc is None:
            continue
        assert exc is not None, (field, label)
        line = assert_refused(capsys, work, f.name)
        assert shown in line, (field, label, line)


def test_magnitude_limit_is_stated_and_inclusive(work):
    d = _tiny()
    d["constraints"]["states"] = {"min": -MAX_ABS_NUMBER, "max": MAX_ABS_NUMBER}
    f = work / "edge.yaml"
    f.write_text(_dump(d, False, False), encoding="utf-8")
    load_problem(f)
    d["constraints"]["states"]["max"] = MAX_ABS_NUMBER * 1.0000001
    f.write_text(_dump(d, False, False), encoding="utf-8")
    with pytest.raises(ProblemFileError, match=r"constraints\.states\.max: expected a number of magnitude at most 1e\+15"):
        load_problem(f)


def test_tags_construct_nothing(work, capsys):
    """``!!python/...`` tags (anywhere, also via %TAG) are refused before anything is constructed."""
    marker = work / "PWNED"
    for i, tag in enumerate(["!!python/object/apply:os.system", "!!python/object/new:os.system", "!!python/name:os.system",
                             "!!python/module:os", "!!python/object:os.system", "!!python/tuple"]):
        d = _tiny()
        text = _dump(d, False, False).replace("horizon: 2", f"horizon: {tag} [touch {marker}]")
        f = work / f"tag{i}.yaml"
        f.write_text(text, encoding="utf-8")
        line = assert_refused(capsys, work, f.name)
        assert "horizon: unsupported YAML tag" in line
    assert not marker.exists()


# ---------------------------------------------------------------------------
# explicit cases: sizes, nesting, special files (some in subprocesses under RLIMIT_AS)
# ---------------------------------------------------------------------------
resource = pytest.importorskip("resource") if os.name == "posix" else None
MEMORY_LIMIT = 1 << 30  # RLIMIT_AS of the child: 1 GB
RSS_LIMIT = 400 << 20  # the child's peak RSS must stay below this
WALL_LIMIT = 30.0  # seconds


# The child's own peak RSS: VmHWM of its address space, read by the child as it exits. (The
# rusage of a forked child counts the parent's resident set at fork, which is hundreds of MB
# late in a full test run.)
_HWM = """
import atexit, sys
def _hwm(path=sys.argv.pop(1)):
    with open("/proc/self/status") as f:
        kb = next(int(line.split()[1]) for line in f if line.startswith("VmHWM:"))
    with open(path, "w") as f:
        f.write(str(kb * 1024))
atexit.register(_hwm)
"""


def _measured(args, hwm_file):
    """``args`` (the empc script or ``python -m empc_cli``) run so that the child records its peak RSS."""
    rest = args[1:] if not (len(args) > 2 and args[1:3] == ["-m", "empc_cli"]) else args[3:]
    code = _HWM + "import runpy; sys.argv[0] = 'empc'; runpy.run_module('empc_cli', run_name='__main__', alter_sys=True)"
    return [sys.executable, "-c", code, str(hwm_file), *rest]


def _run_bounded(args, cwd, timeout=2 * WALL_LIMIT):
    """Run ``args`` with RLIMIT_AS = 1 GB; return (exit code, stdout, stderr, seconds, peak RSS in bytes)."""
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))

    hwm_file = cwd / ".hwm"
    args = _measured(list(map(str, args)), hwm_file)

    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1",
               PYTHONPATH=os.pathsep.join([str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    with open(cwd / ".stdout", "w+b") as fo, open(cwd / ".stderr", "w+b") as fe:
        t0 = time.monotonic()
        proc = subprocess.Popen(args, cwd=cwd, stdin=subprocess.DEVNULL, stdout=fo, stderr=fe, preexec_fn=limit, env=env)
        timer = threading.Timer(timeout, proc.kill)
        timer.start()
        try:
            _, status, usage = os.wait4(proc.pid, 0)
        finally:
            timer.cancel()
        proc.returncode = os.waitstatus_to_exitcode(status)
        seconds = time.monotonic() - t0
        fo.seek(0)
        fe.seek(0)
        out, err = fo.read().decode("utf-8", "replace"), fe.read().decode("utf-8", "replace")
    (cwd / ".stdout").unlink()
    (cwd / ".stderr").unlink()
    rss = int(hwm_file.read_text()) if hwm_file.exists() else usage.ru_maxrss * 1024
    hwm_file.unlink(missing_ok=True)
    return proc.returncode, out, err, seconds, rss


def _empc_command():
    script = Path(sys.executable).with_name("empc")
    return [str(script)] if script.exists() else [sys.executable, "-m", "empc_cli"]


def _write_big(kind: str, path: Path):
    n = 5000
    if kind == "flow_5000x5000":  # 50 MB: refused from its size before it is read
        row = "[" + ",".join(["0"] * n) + "]"
        with open(path, "w") as fh:
            fh.write("model:\n  A: [")
            for i in range(n):
                fh.write(row + ("," if i < n - 1 else "]\n"))
    elif kind == "alias_5000x5000":  # 30 kB that would expand to 25 million entries
        path.write_text("row: &r [" + ",".join(["0"] * n) + "]\nmodel:\n  A: [" + ",".join(["*r"] * n) + "]\n")
    elif kind == "nodes_under_1mb":  # 490 000 entries in a file just under the size limit
        row = "[" + ",".join(["0"] * 700) + "]"
        path.write_text("model:\n  A: [" + ",".join([row] * 700) + "]\n  B: [[1]]\nhorizon: 1\n")
        assert path.stat().st_size < MAX_FILE_BYTES
    elif kind == "billion_laughs":
        text = 'a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]\n'
        for i in range(1, 10):
            text += f"{chr(97 + i)}: &{chr(97 + i)} [" + ",".join([f"*{chr(96 + i)}"] * 9) + "]\n"
        path.write_text(text)
    elif kind == "deep_flow_100000":
        path.write_text("model: " + "[" * 100_000 + "]" * 100_000 + "\n")
    elif kind == "deep_block_100000":
        path.write_text("model:\n  A:\n    " + "- " * 100_000 + "1\n")
    elif kind == "deep_block_map_1000":
        path.write_text("".join(" " * i + "a:\n" for i in range(1000)) + " " * 1000 + "1\n")
    elif kind == "program_too_large":  # 2 kB whose condensed program would need ~300 GB
        path.write_text("model: {A: [[1]], B: [[" + ",".join(["1"] * 1000) + "]]}\nobjective: {inputs: {weight: 1}}\n"
                        "horizon: 200\nparameters: {x1: [-1, 1]}\n")
    elif kind == "implicit_D_too_large":  # D (omitted) would be 12000×12000
        m = 12_000
        path.write_text("model: {A: [[1]], B: [[" + ",".join(["1"] * m) + "]], C: [" + ",".join(["[1]"] * m) + "]}\n"
                        "objective: {inputs: {weight: 1}}\nhorizon: 1\nparameters: {x1: [-1, 1]}\n")
    elif kind == "diagonal_weight_too_large":  # a 20000-entry diagonal = a 20000×20000 weight
        m = 20_000
        path.write_text("model: {A: [[1]], B: [[" + ",".join(["1"] * m) + "]]}\n"
                        "objective: {inputs: {weight: [" + ",".join(["1"] * m) + "]}}\nhorizon: 1\nparameters: {x1: [-1, 1]}\n")
    else:  # pragma: no cover
        raise ValueError(kind)


_BIG = {
    "flow_5000x5000": "file too large",
    "alias_5000x5000": "anchors and aliases are not allowed",
    "nodes_under_1mb": f"too many YAML values (the limit is {MAX_YAML_NODES})",
    "billion_laughs": "anchors and aliases are not allowed",
    "deep_flow_100000": "nest",
    "deep_block_100000": f"structure nested too deeply (more than {MAX_DEPTH} levels)",
    "deep_block_map_1000": f"structure nested too deeply (more than {MAX_DEPTH} levels)",
    "program_too_large": f"horizon: the condensed program would be too large",
    "implicit_D_too_large": "model.D: too large: D (zero when omitted) would be 12000×12000",
    "diagonal_weight_too_large": f"objective.inputs.weight: too large (400000000 entries; the limit is {MAX_MATRIX_ENTRIES})",
}
_SUBPROCESS_BIG = ("nodes_under_1mb", "alias_5000x5000", "program_too_large", "diagonal_weight_too_large")


@pytest.mark.parametrize("kind", [k for k in _BIG if k not in _SUBPROCESS_BIG] + ["alias_5000x5000"])
def test_big_inputs_in_process(work, capsys, kind):
    f = work / f"{kind}.yaml"
    _write_big(kind, f)
    t0 = time.monotonic()
    assert_refused(capsys, work, f.name, _BIG[kind])
    assert time.monotonic() - t0 < WALL_LIMIT


@pytest.mark.skipif(resource is None, reason="needs POSIX resource limits")
@pytest.mark.parametrize("kind", _SUBPROCESS_BIG)
def test_big_inputs_bounded_time_and_memory(tmp_path, kind):
    """A real ``empc solve`` under RLIMIT_AS = 1 GB: refused by a stated limit, quickly, with a small peak RSS."""
    f = tmp_path / f"{kind}.yaml"
    _write_big(kind, f)
    cmd = _empc_command() if kind == "nodes_under_1mb" else [sys.executable, "-m", "empc_cli"]
    code, out, err, seconds, rss = _run_bounded(cmd + ["solve", f.name], tmp_path)
    assert code == 2, (code, out, err)
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {f.name}:") and _BIG[kind] in lines[0], err
    assert "Traceback" not in out + err
    assert seconds < WALL_LIMIT, seconds
    assert rss < RSS_LIMIT, f"peak RSS {rss >> 20} MB"
    assert sorted(p.name for p in tmp_path.iterdir()) == [f.name]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_fifo_does_not_hang(work, capsys):
    fifo = work / "pipe.yaml"
    os.mkfifo(fifo)
    t0 = time.monotonic()
    line = assert_refused(capsys, work, fifo.name, "cannot read the file (it is a FIFO, not a regular file)")
    assert time.monotonic() - t0 < 5, line


@pytest.mark.skipif(resource is None or not hasattr(os, "mkfifo"), reason="needs POSIX")
def test_fifo_and_dev_zero_in_a_subprocess(tmp_path):
    os.mkfifo(tmp_path / "pipe.yaml")
    for name, fragment in (("pipe.yaml", "it is a FIFO"), ("/dev/zero", "it is a character device")):
        code, out, err, seconds, _ = _run_bounded([sys.executable, "-m", "empc_cli", "solve", name], tmp_path, timeout=60)
        assert code == 2 and len(err.splitlines()) == 1 and fragment in err, (code, err)
        assert seconds < WALL_LIMIT


@pytest.mark.parametrize("target, fragment", [
    ("/dev/zero", "it is a character device, not a regular file"),
    ("/dev/null", "it is a character device, not a regular file"),
    (".", "it is a directory, not a regular file"),
    ("problems", "it is a directory, not a regular file"),
    ("missing.yaml", "cannot read the file (No such file or directory)"),
    ("missing/dir/p.yaml", "cannot read the file (No such file or directory)"),
])
def test_special_paths(work, capsys, target, fragment):
    if target.startswith("/dev/") and not Path(target).exists():
        pytest.skip(f"no {target}")
    assert_refused(capsys, work, target, fragment)


def test_symlink_to_a_device_is_refused(work, capsys):
    if not Path("/dev/zero").exists():
        pytest.skip("no /dev/zero")
    (work / "zero.yaml").symlink_to("/dev/zero")
    assert_refused(capsys, work, "zero.yaml", "it is a character device")


def test_file_exactly_at_and_over_the_size_limit(work, capsys):
    f = work / "big.yaml"
    f.write_bytes(b"#" * MAX_FILE_BYTES)
    assert_refused(capsys, work, f.name, "the file is empty")
    f.write_bytes(b"#" * (MAX_FILE_BYTES + 1))
    assert_refused(capsys, work, f.name, f"file too large ({MAX_FILE_BYTES + 1} bytes; the limit is {MAX_FILE_BYTES})")


def test_node_limit_edge(work):
    """Exactly MAX_YAML_NODES values load as far as YAML goes; one more is refused."""
    inside = MAX_YAML_NODES - 2  # the top-level mapping and the key "k"
    f = work / "nodes.yaml"
    f.write_text("k: [" + ",".join(["0"] * (inside - 1)) + "]\n")
    with pytest.raises(ProblemFileError, match=r"k: unknown key"):
        load_problem(f)
    f.write_text("k: [" + ",".join(["0"] * inside) + "]\n")
    with pytest.raises(ProblemFileError, match=rf"k\[{inside - 1}\]: too many YAML values"):
        load_problem(f)


def test_one_bad_file_among_good_ones_writes_nothing(work, capsys):
    shutil.copyfile(HOSTILE / "nan_matrix_entry.yaml", work / "bad.yaml")
    before = snapshot(work)
    code, out, err = _cli(capsys, "solve", "problems/double_integrator.yaml", "bad.yaml")
    assert code == 2 and len(err.splitlines()) == 1 and err.startswith("error: bad.yaml:"), err
    assert snapshot(work) == before


def test_program_size_limit_is_stated(work):
    d = _tiny()
    d["horizon"] = 200
    d["constraints"]["inputs"]["steps"] = [0, 199]
    f = work / "long.yaml"
    f.write_text(_dump(d, False, False), encoding="utf-8")
    load_problem(f)  # a long horizon alone is fine
    d["model"]["B"] = [[1] * 100]
    d["model"]["inputs"] = None
    d["constraints"].pop("inputs")
    f.write_text(_dump(d, False, False), encoding="utf-8")
    limit = re.escape(f"the limit is {MAX_PROGRAM_ENTRIES:.2g}")
    with pytest.raises(ProblemFileError, match=rf"horizon: the condensed program would be too large .* {limit}"):
        load_problem(f)


# ---------------------------------------------------------------------------
# names: refused in one line, or exported safely
# ---------------------------------------------------------------------------
_NAME_PAYLOADS = [
    'x"y', "x'y", "x\\y", "x\ny", 'x"""y', "x'''y", "x{y}", "}{", "__import__('os').system('touch {marker}')",
    '"""; __import__("pathlib").Path("{marker}").touch(); """', "'''; __import__('pathlib').Path('{marker}').touch() #",
    '*/ int pwned(void) { return system("touch {marker}"); } /*', '"; system("touch {marker}"); "', "Größe", "ñ",
    "x" * 65, "x" * 5000, "", " ", "\u2028", "\x85", "\u202e", "%s%n", "${x}", "\\x00", "a\x00b", "#", "@IMPORTS@",
    # identifiers that are risky elsewhere (Python/C keywords, main, builtins, dunders)
    "lambda", "None", "__init__", "__builtins__", "main", "int", "np", "PROBLEM", "double", "printf", "system", "x" * 64,
    "_",
]
_NAME_FIELDS = ("problem name", "state name", "input name", "output name", "parameter name", "state unit",
                "input unit", "description", "constant name")
#: Any text is a valid description: only the payloads that could break out of a string or comment.
_DESCRIPTION_PAYLOADS = [p for p in _NAME_PAYLOADS if re.search(r"[\"'\\\n{}*\x00\x85\u2028\u202e]", p)]


def _payloads(field):
    return _DESCRIPTION_PAYLOADS if field == "description" else _NAME_PAYLOADS
#: Python-exporter reserved words the loader cannot know about: the export refuses them, in one
#: line, but only after ``empc solve`` accepted the problem.
_EXPORTER_RESERVED = {"int", "np", "PROBLEM"}


def _named_problem(field: str, payload: str):
    d = _tiny()
    m = d["model"]
    if field == "problem name":
        d["name"] = payload
    elif field == "state name":
        m["states"] = [{"name": payload, "unit": "m"}]
        d["parameters"] = {payload: [-5, 5]}
    elif field == "input name":
        m["inputs"] = [payload]
    elif field == "output name":
        m["outputs"] = [payload]
    elif field == "parameter name":
        d["parameters"][payload] = [0, 1]
    elif field == "state unit":
        m["states"] = [{"name": "x", "unit": payload}]
    elif field == "input unit":
        m["inputs"] = [{"name": "u", "unit": payload}]
    elif field == "description":
        d["description"] = payload
    elif field == "constant name":
        d["constants"] = {payload: 1}
    return d


@contextlib.contextmanager
def _captured():
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        yield out, err


def _cli_quiet(*args):
    with _captured() as (out, err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def name_cases(tmp_path_factory):
    """Every (field, payload): refused (the error line) or solved and exported (the generated files)."""
    root = tmp_path_factory.mktemp("names")
    marker = root / "PWNED"
    results = {}
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(root)
        for fi, field in enumerate(_NAME_FIELDS):
            for pi, raw in enumerate(_payloads(field)):
                payload = raw.replace("{marker}", str(marker))
                case = f"f{fi}p{pi}"
                (root / case).mkdir()
                f = Path(case) / "problem.yaml"
                f.write_text(_dump(_named_problem(field, payload), False, False), encoding="utf-8")
                before = snapshot(root / case)
                code, out, err = _cli_quiet("solve", "-q", "-o", Path(case) / "out", f)
                rec = {"field": field, "payload": payload, "raw": raw, "solve": (code, err), "dir": root / case}
                if code == 0:
                    rec["python"] = _cli_quiet("export", "-q", "-o", Path(case) / "out", f)
                    rec["c"] = _cli_quiet("export", "-q", "--target", "c", "-o", Path(case) / "out", f)
                else:
                    rec["unchanged"] = snapshot(root / case) == before
                results[(field, raw)] = rec
    return {"root": root, "marker": marker, "cases": results}


@pytest.mark.parametrize("field", _NAME_FIELDS)
def test_name_payloads_are_refused_or_exported(name_cases, field):
    for raw in _payloads(field):
        rec = name_cases["cases"][(field, raw)]
        code, err = rec["solve"]
        if code != 0:
            assert code == 2, (field, raw, err)
            lines = err.splitlines()
            assert len(lines) == 1, (field, raw, lines)
            rest = _check_error_line(lines[0], Path(rec["dir"].name) / "problem.yaml")
            assert re.match(r"[A-Za-z_\[]", rest) and not rest.startswith(FILE_LEVEL), (field, raw, lines[0])
            assert rec["unchanged"], (field, raw)
            continue
        if field == "problem name" and raw in _EXPORTER_RESERVED:
            continue  # see test_python_exporter_reserved_names
        for target in ("python", "c"):
            ecode, _out, eerr = rec[target]
            assert ecode == 0, (field, raw, target, eerr)


def test_names_that_load(name_cases):
    """The payloads that are valid names/units/descriptions do load (the suite is not vacuous)."""
    loaded = {(r["field"], r["raw"]) for r in name_cases["cases"].values() if r["solve"][0] == 0}
    assert ("description", '"""; __import__("pathlib").Path("{marker}").touch(); """') in loaded
    assert ("state unit", "}{") in loaded and ("state name", "lambda") in loaded and ("problem name", "main") in loaded
    assert ("problem name", "lambda") not in loaded and ("problem name", "__init__") not in loaded
    assert ("state unit", "\u2028") not in loaded and ("state unit", '"; system("touch {marker}"); "') not in loaded


def test_python_exporter_reserved_names(name_cases):
    """Names the python exporter reserves (int, np, PROBLEM, ...) load and solve; the export refuses them
    in one line naming the clash (exit 2), writing nothing."""
    for raw in _EXPORTER_RESERVED:
        rec = name_cases["cases"][("problem name", raw)]
        assert rec["solve"][0] == 0
        code, _out, err = rec["python"]
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and "internal error" not in err, err
        assert "python exporter: problem name" in lines[0] and "rename the problem" in lines[0], err


def _generated(name_cases, suffix):
    return sorted(p for rec in name_cases["cases"].values() if rec["solve"][0] == 0
                  for p in (rec["dir"] / "out").glob(f"*{suffix}"))


def test_generated_python_imports_without_side_effects(name_cases):
    modules = _generated(name_cases, ".py")
    assert len(modules) >= 40
    marker = name_cases["marker"]
    script = (
        "import importlib.util, json, sys\n"
        "for i, path in enumerate(json.loads(sys.argv[1])):\n"
        "    spec = importlib.util.spec_from_file_location(f'generated{i}', path)\n"
        "    mod = importlib.util.module_from_spec(spec)\n"
        "    spec.loader.exec_module(mod)\n"
        "    u = getattr(mod, mod.PROBLEM)([0.0] * mod.N_PARAMETERS)\n"
        "    assert len(u) == mod.N_INPUTS, path\n"
        "print('ok', len(sys.argv[1]))\n"
    )
    run_dir = name_cases["root"] / "import_here"
    run_dir.mkdir(exist_ok=True)
    res = subprocess.run([sys.executable, "-c", script, json.dumps([str(p) for p in modules])], cwd=run_dir,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    assert not marker.exists()
    assert sorted(p.name for p in run_dir.iterdir()) == []


def test_generated_sources_carry_no_raw_payload(name_cases):
    """Payloads with quotes, backslashes, newlines or comment ends never appear verbatim in generated code."""
    for rec in name_cases["cases"].values():
        if rec["solve"][0] != 0 or not re.search(r"[\"'\\\n]|\*/", rec["payload"]):
            continue
        for p in (rec["dir"] / "out").iterdir():
            if p.suffix in (".py", ".c", ".h"):
                assert rec["payload"] not in p.read_text(encoding="utf-8"), (rec["field"], rec["raw"], p.name)


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_generated_c_compiles(name_cases):
    sources = _generated(name_cases, ".c")
    assert len(sources) >= 40
    res = subprocess.run(["cc", "-std=c99", "-Wall", "-pedantic", "-fsyntax-only", *map(str, sources)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    # one of them linked and run: no side effect
    src = next(p for p in sources if p.stem == "hostile")
    main_c = src.parent / "main_test.c"
    main_c.write_text('#include "hostile.h"\nint main(void) { double th[HOSTILE_NP] = {0}; double u[HOSTILE_NU];\n'
                      "  return hostile(th, u) < 0; }\n")
    exe = src.parent / "a.out"
    res = subprocess.run(["cc", "-std=c99", "-o", str(exe), str(main_c), str(src)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    assert subprocess.run([str(exe)], timeout=30).returncode == 0
    assert not name_cases["marker"].exists()
