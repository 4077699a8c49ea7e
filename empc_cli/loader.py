"""Read a YAML problem file into a resolved :class:`~empc_cli.problem.Problem`.

Entry points: :func:`load_problem` (a path), :func:`load_problem_text` (YAML
text) and :func:`problem_from_dict` (plain Python data, no YAML). Whatever the
input, the only exception that escapes is :class:`ProblemFileError`, rendered
on one line as ``<file>:<line>: <field path>: <message>``.

The format is documented by ``problems/drone.yaml`` and
``problems/double_integrator.yaml``. Summary::

    name: drone              # optional, [A-Za-z_][A-Za-z0-9_]*; default: the file stem
    description: "..."       # optional
    constants: {K1: 92.88}   # optional; usable in every numeric entry
    model:     {sampling_time, A*, B*, C, D, f, states, inputs, outputs}
    constraints: {states, inputs, outputs, delta_u: {min, max, steps}, polytopes: [{states, inputs, rhs, steps}]}
    objective*: {norm: 2, states|outputs|inputs: {weight*, reference, steps}, delta_u: {weight*, steps},
                 terminal: lqr | none | {weight*}}
    horizon*: 5              # integer 1..200
    parameters*: {<θ name>: [lo, hi] | {min: lo, max: hi}, ...}
                                                       (* = required)

Rules (see the issue for the full text): numbers are int/float or a string
expression (``"1 - K2*Ts"``) evaluated safely by :mod:`empc_cli.expressions`
with the names ``pi``, ``e``, ``inf``, ``N`` and the constants. NaN is never
accepted, ``inf`` only in ``min``/``max``. Unknown keys, duplicate keys,
anchors/aliases, files over 1 MB and matrices over 10⁶ entries are rejected.
θ = [states, ``<input>_prev`` (Δu form), ``<state>_ref``, ``<output>_ref``,
``<input>_ref`` (free references only)], in that order.

Conveniences beyond the issue's format (each deliberate):

1. A scalar where a vector is expected in ``min``/``max``/``reference`` is
   broadcast to every component (``min: -1``).
2. When ``model.C`` is omitted (C = I) and ``model.outputs`` too, the outputs
   are named after the states (y = x); otherwise the default is ``y1, y2, ...``.
3. The default ``name`` is the file stem with characters outside
   ``[A-Za-z0-9_]`` replaced by ``_`` (``my-plant.yaml`` → ``my_plant``;
   a leading digit gets a ``_`` prefix; ``problem`` when there is no file).
4. ``constants`` are evaluated in order: each may use the earlier ones and
   ``pi``, ``e``, ``N``; a constant must be finite (write ``inf`` directly in
   ``min``/``max``). Reserved, so not usable as constant names:
   ``pi e inf N free lqr none`` and Python keywords.
5. ``objective.terminal`` omitted, ``null`` or ``none`` all mean no terminal
   cost. ``lqr`` is rejected in Δu formulations (give a weight).
6. ``min``/``max`` may be given alone (the other side is unbounded).
7. A polytope may omit ``states`` or ``inputs`` (zero block); its default
   steps are 0..N−1 and its last step may be N only when its ``inputs``
   block is zero. Output bounds/penalties may reach step N only when D = 0.
8. Strict convexity is checked soundly rather than only "the weight on the
   optimisation variable is PD": every u_k, k = 0..N−1, must be reached by a
   positive definite ``inputs`` weight at step k or by a chain of positive
   definite ``delta_u`` weights from u_{-1} (a parameter) or from such a u_j.
   A Δu problem with only a Δu *constraint* and a PD input weight passes.
9. ``problem_from_dict`` also accepts tuples, numpy arrays and numpy scalars.
   A UTF-8 byte-order mark at the start of a file is ignored.
10. Units: ``{name: psi, unit: rad}`` items; a unit is at most 40 printable
    characters without quotes or backslashes. Units end up in
    ``Parameter.unit`` and in ``Problem.extra["units"]``
    (``{"states": (...), "inputs": (...), "outputs": (...)}``).
11. ``Parameter.signal`` is filled for every kind (``"states"`` for x_0
    entries, ``"inputs"`` for ``*_prev``), not only for references.
12. Names (problem, states, inputs, outputs, constants) are at most 64
    characters. YAML mapping keys are taken as their raw text; YAML scalars
    tagged as timestamps are read as text; every other non-core tag
    (``!!python/...``, ``!!binary``, ``!!set`` ...) is rejected.
"""

from __future__ import annotations

import difflib
import keyword
import math
import os
import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import yaml

from .arrays import freeze
from .errors import DimensionError, EmpcError, ProblemFileError
from .expressions import BUILTIN_NAMES, ExpressionError, evaluate
from .problem import (
    Bounds,
    Constraints,
    LTIModel,
    Objective,
    Parameter,
    Penalty,
    Polytope,
    Problem,
    StepRange,
    sha256_bytes,
)

__all__ = ["load_problem", "load_problem_text", "problem_from_dict", "MAX_FILE_BYTES", "MAX_MATRIX_ENTRIES", "MAX_HORIZON"]

MAX_FILE_BYTES = 1_000_000
MAX_MATRIX_ENTRIES = 1_000_000
MAX_HORIZON = 200
MAX_NAME_LENGTH = 64
MAX_DEPTH = 64
NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
UNIT_RE = re.compile(r"[^\"'\\\x00-\x1f\x7f]{0,40}\Z")
RESERVED_CONSTANTS = frozenset({"pi", "e", "inf", "N", "free", "lqr", "none"})
SYM_TOL = 1e-9
PSD_TOL = 1e-10

_TOP_KEYS = ("name", "description", "constants", "model", "constraints", "objective", "horizon", "parameters")
_MODEL_KEYS = ("sampling_time", "A", "B", "C", "D", "f", "states", "inputs", "outputs")
_CONSTRAINT_KEYS = ("states", "inputs", "outputs", "delta_u", "polytopes")
_BOUND_KEYS = ("min", "max", "steps")
_POLY_KEYS = ("states", "inputs", "rhs", "steps")
_OBJECTIVE_KEYS = ("norm", "states", "outputs", "inputs", "delta_u", "terminal")
_PENALTY_KEYS = ("weight", "reference", "steps")
_DU_PENALTY_KEYS = ("weight", "steps")
_TERMINAL_KEYS = ("weight",)
_SIGNAL_ITEM_KEYS = ("name", "unit")
_PARAM_BOUND_KEYS = ("min", "max")


# ---------------------------------------------------------------------------
# public API
# ---------------------------------------------------------------------------
def load_problem(path) -> Problem:
    """Load the YAML problem file at ``path``.

    ``Problem.source`` is ``path`` as given and ``Problem.source_sha256`` the
    SHA-256 of the file's bytes. Raises only :class:`ProblemFileError`.
    """
    file = os.fspath(path) if isinstance(path, (str, os.PathLike)) else str(path)
    try:
        size = os.stat(file).st_size
        if size > MAX_FILE_BYTES:
            raise ProblemFileError(file, "", f"file too large ({size} bytes; the limit is {MAX_FILE_BYTES})")
        with open(file, "rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except ProblemFileError:
        raise
    except (OSError, ValueError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise ProblemFileError(file, "", f"cannot read the file ({reason})") from None
    if len(data) > MAX_FILE_BYTES:
        raise ProblemFileError(file, "", f"file too large (over {MAX_FILE_BYTES} bytes)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ProblemFileError(
            file, "", f"not valid UTF-8 (byte 0x{data[exc.start]:02x} at offset {exc.start})", line
        ) from None
    return _guarded(file, lambda: _from_text(text, file, source=file, sha=sha256_bytes(data)))


def load_problem_text(text: str, file: str = "<string>") -> Problem:
    """Load a problem from YAML ``text``; ``file`` names it in error messages.

    ``Problem.source`` is ``file`` and ``source_sha256`` the SHA-256 of the
    UTF-8 encoding of ``text``.
    """
    if isinstance(text, bytes):
        raise ProblemFileError(file, "", "expected text (str), got bytes; use load_problem for files")
    if not isinstance(text, str):
        raise ProblemFileError(file, "", f"expected text (str), got {type(text).__name__}")
    raw = text.encode("utf-8", "surrogatepass")
    if len(raw) > MAX_FILE_BYTES:
        raise ProblemFileError(file, "", f"file too large ({len(raw)} bytes; the limit is {MAX_FILE_BYTES})")
    return _guarded(file, lambda: _from_text(text, file, source=file, sha=sha256_bytes(raw)))


def problem_from_dict(data, file: str = "<dict>") -> Problem:
    """Build a problem from plain data shaped like the YAML format.

    Values may be Python numbers, expression strings, lists, tuples or numpy
    arrays. ``file`` only labels error messages (no line numbers here);
    ``Problem.source``/``source_sha256`` are left empty.
    """
    return _guarded(file, lambda: _build(data, _Ctx(file, {}), source="", sha=""))


# ---------------------------------------------------------------------------
# error plumbing
# ---------------------------------------------------------------------------
def _guarded(file, fn):
    """Run ``fn`` and convert every failure into a :class:`ProblemFileError`."""
    try:
        return fn()
    except ProblemFileError:
        raise
    except DimensionError as exc:
        msg = exc.one_line()
        m = re.match(r"([A-Za-z_][\w.\[\]]*): (.*)\Z", msg)
        if m:
            raise ProblemFileError(file, m.group(1), m.group(2)) from None
        raise ProblemFileError(file, "", msg) from None
    except EmpcError as exc:
        raise ProblemFileError(file, "", exc.one_line()) from None
    except RecursionError:
        raise ProblemFileError(file, "", "structure nested too deeply") from None
    except MemoryError:
        raise ProblemFileError(file, "", "problem too large to load") from None
    except Exception as exc:  # noqa: BLE001 - the contract is: nothing but ProblemFileError escapes
        detail = " ".join(f"{type(exc).__name__}: {exc}".split())[:200]
        raise ProblemFileError(file, "", f"internal error while reading the problem ({detail}); please report this") from None


def _render_path(path) -> str:
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        elif NAME_RE.match(part):
            out += f".{part}" if out else part
        else:
            out += f"[{_short(part)}]"
    return out


def _short(s: str, limit: int = 60) -> str:
    r = repr(s)
    return r if len(r) <= limit else r[: limit - 4] + "...'"


def _describe(v) -> str:
    if v is None:
        return "null"
    if isinstance(v, (bool, np.bool_)):
        return f"a boolean ({'true' if v else 'false'})"
    if isinstance(v, str):
        return _short(v)
    if isinstance(v, Mapping):
        return "a mapping"
    if isinstance(v, (list, tuple, np.ndarray)):
        return "a list"
    if isinstance(v, (int, float, np.integer, np.floating)):
        if isinstance(v, (int, np.integer)) and abs(int(v)) >= 10**30:
            return "a huge integer"
        return repr(v) if isinstance(v, (int, float)) else repr(v.item())
    return f"a {type(v).__name__}"


class _Ctx:
    """Error context: the file name, path→line table and expression names."""

    def __init__(self, file, lines):
        self.file = file
        self.lines = lines
        self.names = dict(BUILTIN_NAMES)
        self.N = None

    def line(self, path):
        path = tuple(path)
        while True:
            if path in self.lines:
                return self.lines[path]
            if not path:
                return None
            path = path[:-1]

    def err(self, path, message) -> ProblemFileError:
        return ProblemFileError(self.file, _render_path(path), message, self.line(path))


# ---------------------------------------------------------------------------
# YAML → plain data with a path → line table
# ---------------------------------------------------------------------------
class _AliasFound(Exception):
    def __init__(self, mark):
        self.mark = mark


class _Loader(yaml.SafeLoader):
    """Composes nodes only; any anchor or alias aborts (no alias bombs)."""

    def compose_node(self, parent, index):
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent) or getattr(event, "anchor", None) is not None:
            raise _AliasFound(event.start_mark)
        return super().compose_node(parent, index)


_STR = "tag:yaml.org,2002:str"
_MAP = "tag:yaml.org,2002:map"
_SEQ = "tag:yaml.org,2002:seq"
_SCALAR_TAGS = {
    "tag:yaml.org,2002:int",
    "tag:yaml.org,2002:float",
    "tag:yaml.org,2002:bool",
    "tag:yaml.org,2002:null",
}


def _from_text(text: str, file: str, source: str, sha: str) -> Problem:
    if text.startswith("\ufeff"):
        text = text[1:]
    loader = None
    try:
        try:
            loader = _Loader(text)
            node = loader.get_single_node()
        except _AliasFound as exc:
            raise ProblemFileError(file, "", "anchors and aliases are not allowed", exc.mark.line + 1) from None
        except yaml.MarkedYAMLError as exc:
            mark = exc.problem_mark or exc.context_mark
            parts = [p for p in (exc.context, exc.problem) if p]
            msg = " ".join(("YAML syntax error: " + ", ".join(parts)).split()) if parts else "YAML syntax error"
            raise ProblemFileError(file, "", msg, mark.line + 1 if mark is not None else None) from None
        except yaml.reader.ReaderError as exc:
            line = text.count("\n", 0, exc.position) + 1 if isinstance(exc.position, int) else None
            msg = f"unacceptable character #x{exc.character:04x} ({exc.reason})" if isinstance(exc.character, int) else exc.reason
            raise ProblemFileError(file, "", " ".join(str(msg).split()), line) from None
        except yaml.YAMLError as exc:
            raise ProblemFileError(file, "", " ".join(f"YAML error: {exc}".split())) from None
        except RecursionError:
            raise ProblemFileError(file, "", "YAML structure nested too deeply") from None
        if node is None:
            raise ProblemFileError(file, "", "the file is empty (expected a mapping with model:, objective:, horizon:, parameters:)", 1)
        ctx = _Ctx(file, {})
        data = _node_to_data(node, (), ctx, loader, 0)
    finally:
        if loader is not None:
            loader.dispose()
    return _build(data, ctx, source=source, sha=sha)


def _node_to_data(node, path, ctx, loader, depth):
    line = node.start_mark.line + 1
    ctx.lines.setdefault(path, line)
    if depth > MAX_DEPTH:
        raise ctx.err(path, "structure nested too deeply")
    if isinstance(node, yaml.ScalarNode):
        if node.tag == _STR or node.tag == "tag:yaml.org,2002:timestamp":
            return node.value
        if node.tag in _SCALAR_TAGS:
            try:
                return loader.construct_object(node, deep=True)
            except (ValueError, OverflowError, yaml.YAMLError):
                raise ctx.err(path, f"cannot read the number {_short(node.value)}") from None
        raise ctx.err(path, f"unsupported YAML tag {_short(node.tag)}")
    if isinstance(node, yaml.SequenceNode):
        if node.tag != _SEQ:
            raise ctx.err(path, f"unsupported YAML tag {_short(node.tag)}")
        out = []
        for i, item in enumerate(node.value):
            ctx.lines[path + (i,)] = item.start_mark.line + 1
            out.append(_node_to_data(item, path + (i,), ctx, loader, depth + 1))
        return out
    if isinstance(node, yaml.MappingNode):
        if node.tag != _MAP:
            raise ctx.err(path, f"unsupported YAML tag {_short(node.tag)}")
        out = {}
        for key_node, value_node in node.value:
            key_line = key_node.start_mark.line + 1
            if not isinstance(key_node, yaml.ScalarNode):
                raise ProblemFileError(ctx.file, _render_path(path), "mapping keys must be plain names", key_line)
            key = key_node.value
            if key in out:
                raise ProblemFileError(
                    ctx.file, _render_path(path + (key,)),
                    f"duplicate key (first given on line {ctx.lines[path + (key,)]})", key_line,
                )
            ctx.lines[path + (key,)] = key_line
            out[key] = _node_to_data(value_node, path + (key,), ctx, loader, depth + 1)
        return out
    raise ctx.err(path, "unsupported YAML node")  # pragma: no cover


# ---------------------------------------------------------------------------
# generic value checks
# ---------------------------------------------------------------------------
def _is_seq(v) -> bool:
    return isinstance(v, (list, tuple, np.ndarray))


def _as_list(v):
    return v.tolist() if isinstance(v, np.ndarray) else v


def _is_scalarish(v) -> bool:
    return isinstance(v, (int, float, str, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def _mapping(ctx, v, path):
    if not isinstance(v, Mapping):
        raise ctx.err(path, f"expected a mapping, got {_describe(v)}")
    for k in v:
        if not isinstance(k, str):
            raise ctx.err(path, f"keys must be strings, got {_describe(k)}")
    return v


def _check_keys(ctx, m, path, allowed, required=()):
    for k in m:
        if k not in allowed:
            close = difflib.get_close_matches(k, allowed, n=1)
            hint = f"did you mean {close[0]!r}?" if close else f"expected one of: {', '.join(allowed)}"
            raise ctx.err(path + (k,), f"unknown key; {hint}")
    for k in required:
        if k not in m:
            raise ctx.err(path + (k,), "required")


def _number(ctx, v, path, allow_inf=False) -> float:
    if isinstance(v, (bool, np.bool_)):
        raise ctx.err(path, f"expected a number, got {_describe(v)}")
    if isinstance(v, (int, np.integer)):
        try:
            x = float(v)
        except OverflowError:
            raise ctx.err(path, "number too large") from None
    elif isinstance(v, (float, np.floating)):
        x = float(v)
    elif isinstance(v, str):
        try:
            x = evaluate(v, ctx.names)
        except ExpressionError as exc:
            raise ctx.err(path, f"expected a number, got {_short(v)} ({exc})") from None
    else:
        raise ctx.err(path, f"expected a number, got {_describe(v)}")
    if math.isnan(x):
        raise ctx.err(path, "NaN is not allowed")
    if math.isinf(x) and not allow_inf:
        raise ctx.err(path, "must be finite (inf is only allowed in min/max bounds)")
    return x


def _integer(ctx, v, path, what="an integer") -> int:
    x = _number(ctx, v, path)
    if not float(x).is_integer():
        raise ctx.err(path, f"expected {what}, got {_describe(v)} = {x:g}")
    return int(x)


def _check_size(ctx, path, count):
    if count > MAX_MATRIX_ENTRIES:
        raise ctx.err(path, f"too large ({count} entries; the limit is {MAX_MATRIX_ENTRIES})")


def _matrix(ctx, v, path, rows=None, cols=None) -> np.ndarray:
    """A list of rows; shape is checked before the entries are evaluated."""
    v = _as_list(v)
    if not _is_seq(v):
        raise ctx.err(path, f"expected a matrix (a list of rows), got {_describe(v)}")
    if len(v) == 0:
        raise ctx.err(path, "expected a matrix (a list of rows), got an empty list")
    _check_size(ctx, path, len(v))
    for i, row in enumerate(v):
        if not _is_seq(_as_list(row)):
            raise ctx.err(path + (i,), f"expected a row (a list of numbers), got {_describe(row)}")
    v = [_as_list(row) for row in v]
    n_cols = len(v[0])
    _check_size(ctx, path, len(v) * n_cols)
    if n_cols == 0:
        raise ctx.err(path + (0,), "empty row")
    for i, row in enumerate(v):
        if len(row) != n_cols:
            raise ctx.err(path + (i,), f"row {i} has {len(row)} entries, row 0 has {n_cols}")
    got = (len(v), n_cols)
    exp = (got[0] if rows is None else rows, got[1] if cols is None else cols)
    if got != exp:
        raise ctx.err(path, f"expected {exp[0]}×{exp[1]}, got {got[0]}×{got[1]}")
    out = np.empty(got)
    for i, row in enumerate(v):
        for j, x in enumerate(row):
            out[i, j] = _number(ctx, x, path + (i, j))
    return out


def _vector(ctx, v, path, n, allow_inf=False, broadcast=False) -> np.ndarray:
    v = _as_list(v)
    if _is_seq(v):
        _check_size(ctx, path, len(v))
        if len(v) != n:
            raise ctx.err(path, f"expected {n} entr{'y' if n == 1 else 'ies'}, got {len(v)}")
        return np.array([_number(ctx, x, path + (i,), allow_inf) for i, x in enumerate(v)], dtype=float)
    if broadcast and _is_scalarish(v):
        return np.full(n, _number(ctx, v, path, allow_inf))
    raise ctx.err(path, f"expected a list of {n} number{'s' if n != 1 else ''}, got {_describe(v)}")


def _weight(ctx, v, path, n):
    """Weight matrix from a matrix, a flat list (diagonal) or a scalar (× I).

    Returns ``(W, positive_definite)``; W is symmetric PSD or an error is raised.
    """
    v = _as_list(v)
    if _is_seq(v) and len(v) > 0 and _is_seq(_as_list(v[0])):
        W = _matrix(ctx, v, path, n, n)
    elif _is_seq(v):
        _check_size(ctx, path, len(v))
        if len(v) != n:
            raise ctx.err(path, f"expected {n}×{n} (or {n} diagonal entries, or a scalar), got a list of {len(v)}")
        W = np.diag([_number(ctx, x, path + (i,)) for i, x in enumerate(v)])
    elif _is_scalarish(v):
        _check_size(ctx, path, n * n)
        W = _number(ctx, v, path) * np.eye(n)
    else:
        raise ctx.err(path, f"expected a matrix, a list (diagonal) or a number, got {_describe(v)}")
    W = np.asarray(W, dtype=float).reshape(n, n)
    amax = float(np.max(np.abs(W))) if W.size else 0.0
    if not math.isfinite(amax) or amax > 1e150:
        raise ctx.err(path, "entries too large")
    if np.max(np.abs(W - W.T)) > SYM_TOL * amax:
        raise ctx.err(path, "not symmetric")
    W = 0.5 * (W + W.T)
    eig = np.linalg.eigvalsh(W)
    scale = float(np.max(np.abs(eig))) if eig.size else 0.0
    lo = float(np.min(eig))
    if lo < -PSD_TOL * scale:
        raise ctx.err(path, f"not positive semidefinite (eigenvalue {lo:.6g})")
    return W, lo > PSD_TOL * scale


def _name(ctx, v, path) -> str:
    if not isinstance(v, str):
        raise ctx.err(path, f"expected a name, got {_describe(v)}")
    if len(v) > MAX_NAME_LENGTH or not NAME_RE.match(v):
        raise ctx.err(path, f"invalid name {_short(v)} (names must match [A-Za-z_][A-Za-z0-9_]*, at most {MAX_NAME_LENGTH} characters)")
    return v


def _steps(ctx, m, path, default, hi, hi_label) -> StepRange:
    """``steps: [first, last]`` with 0 ≤ first ≤ last ≤ hi, or ``default``."""
    if m.get("steps") is None:
        return default
    p = path + ("steps",)
    v = _as_list(m["steps"])
    if not _is_seq(v) or len(v) != 2:
        raise ctx.err(p, f"expected [first, last], got {_describe(v)}")
    first = _integer(ctx, v[0], p + (0,), "an integer step")
    last = _integer(ctx, v[1], p + (1,), "an integer step")
    if not (0 <= first <= last <= hi):
        raise ctx.err(p, f"must satisfy 0 ≤ first ≤ last ≤ {hi_label} = {hi}, got [{first}, {last}]")
    return StepRange(first, last)


def _default_name(file: str) -> str:
    if not file or file.startswith("<"):
        return "problem"
    stem = Path(file).stem
    stem = re.sub(r"[^A-Za-z0-9_]", "_", stem)[:MAX_NAME_LENGTH] or "problem"
    return "_" + stem[: MAX_NAME_LENGTH - 1] if stem[0].isdigit() else stem


# ---------------------------------------------------------------------------
# the problem
# ---------------------------------------------------------------------------
def _build(data, ctx: _Ctx, source: str, sha: str) -> Problem:
    if not isinstance(data, Mapping):
        raise ctx.err((), f"expected a mapping at the top level (model:, objective:, horizon:, parameters:), got {_describe(data)}")
    _mapping(ctx, data, ())
    _check_keys(ctx, data, (), _TOP_KEYS, ("model", "horizon", "objective", "parameters"))

    name = _default_name(ctx.file) if data.get("name") is None else _name(ctx, data["name"], ("name",))
    description = data.get("description")
    if description is None:
        description = ""
    elif not isinstance(description, str):
        raise ctx.err(("description",), f"expected a string, got {_describe(description)}")

    # horizon (N is usable in expressions from here on)
    h = data["horizon"]
    if isinstance(h, (bool, np.bool_)) or not isinstance(h, (int, np.integer)) or h < 1:
        raise ctx.err(("horizon",), f"expected a positive integer, got {_describe(h)}")
    if h > MAX_HORIZON:
        raise ctx.err(("horizon",), f"at most {MAX_HORIZON}, got {h}")
    N = int(h)
    ctx.N = N
    ctx.names["N"] = float(N)

    _constants(ctx, data.get("constants"))
    model, units = _model(ctx, data["model"])
    nx, nu, ny = model.n_x, model.n_u, model.n_y

    cons_raw = data.get("constraints")
    obj = _mapping(ctx, data["objective"], ("objective",))
    cons = {} if cons_raw is None else _mapping(ctx, cons_raw, ("constraints",))
    delta_u_form = cons.get("delta_u") is not None or obj.get("delta_u") is not None

    constraints = _constraints(ctx, cons, model)
    objective = _objective(ctx, obj, model, delta_u_form)
    params = _parameters(ctx, data["parameters"], model, units, objective, delta_u_form)

    return Problem(
        name=name,
        model=model,
        constraints=constraints,
        objective=objective,
        horizon=N,
        parameters=params,
        source=source,
        source_sha256=sha,
        description=description,
        extra={"units": units},
    )


def _constants(ctx, raw):
    if raw is None:
        return
    path = ("constants",)
    m = _mapping(ctx, raw, path)
    for k, v in m.items():
        p = path + (k,)
        _name(ctx, k, p)
        if k in RESERVED_CONSTANTS:
            raise ctx.err(p, f"{k!r} is reserved (reserved names: {', '.join(sorted(RESERVED_CONSTANTS))})")
        if keyword.iskeyword(k):
            raise ctx.err(p, f"{k!r} is a Python keyword and cannot be used in expressions")
        ctx.names[k] = _number(ctx, v, p)


def _signal_names(ctx, raw, path, n, default):
    """Names (and units) of a signal: ``[a, b]`` or ``[{name: a, unit: m}, ...]``."""
    if raw is None:
        return tuple(default), ("",) * n
    raw = _as_list(raw)
    if not _is_seq(raw):
        raise ctx.err(path, f"expected a list of {n} names, got {_describe(raw)}")
    if len(raw) != n:
        raise ctx.err(path, f"expected {n} name{'s' if n != 1 else ''}, got {len(raw)}")
    names, units = [], []
    for i, item in enumerate(raw):
        p = path + (i,)
        unit = ""
        if isinstance(item, Mapping):
            _mapping(ctx, item, p)
            _check_keys(ctx, item, p, _SIGNAL_ITEM_KEYS, ("name",))
            nm = _name(ctx, item["name"], p + ("name",))
            if item.get("unit") is not None:
                unit = item["unit"]
                if not isinstance(unit, str) or not UNIT_RE.match(unit):
                    raise ctx.err(p + ("unit",), f"expected a short unit text (≤ 40 printable characters, no quotes or backslashes), got {_describe(unit)}")
        else:
            nm = _name(ctx, item, p)
        if nm in names:
            raise ctx.err(p, f"duplicate name {nm!r}")
        names.append(nm)
        units.append(unit)
    return tuple(names), tuple(units)


def _model(ctx, raw):
    path = ("model",)
    m = _mapping(ctx, raw, path)
    _check_keys(ctx, m, path, _MODEL_KEYS, ("A", "B"))
    Ts = None
    if m.get("sampling_time") is not None:
        Ts = _number(ctx, m["sampling_time"], path + ("sampling_time",))
        if Ts <= 0:
            raise ctx.err(path + ("sampling_time",), f"must be positive, got {Ts:g}")
    A = _matrix(ctx, m["A"], path + ("A",))
    nx = A.shape[0]
    if A.shape[1] != nx:
        raise ctx.err(path + ("A",), f"expected a square matrix, got {A.shape[0]}×{A.shape[1]}")
    B = _matrix(ctx, m["B"], path + ("B",), nx, None)
    nu = B.shape[1]
    C = None if m.get("C") is None else _matrix(ctx, m["C"], path + ("C",), None, nx)
    ny = nx if C is None else C.shape[0]
    D = None if m.get("D") is None else _matrix(ctx, m["D"], path + ("D",), ny, nu)
    f = None if m.get("f") is None else _vector(ctx, m["f"], path + ("f",), nx)
    sn, su = _signal_names(ctx, m.get("states"), path + ("states",), nx, [f"x{i + 1}" for i in range(nx)])
    un, uu = _signal_names(ctx, m.get("inputs"), path + ("inputs",), nu, [f"u{i + 1}" for i in range(nu)])
    default_y = sn if C is None else [f"y{i + 1}" for i in range(ny)]
    yn, yu = _signal_names(ctx, m.get("outputs"), path + ("outputs",), ny, default_y)
    if C is None and m.get("outputs") is None:
        yu = su
    model = LTIModel.create(A, B, C, D, f, Ts, sn, un, yn)
    return model, {"states": su, "inputs": uu, "outputs": yu}


def _bounds(ctx, raw, path, n, default, hi, hi_label):
    m = _mapping(ctx, raw, path)
    _check_keys(ctx, m, path, _BOUND_KEYS)
    if m.get("min") is None and m.get("max") is None:
        raise ctx.err(path, "give min, max or both")
    lb = np.full(n, -np.inf) if m.get("min") is None else _vector(ctx, m["min"], path + ("min",), n, True, True)
    ub = np.full(n, np.inf) if m.get("max") is None else _vector(ctx, m["max"], path + ("max",), n, True, True)
    for i in range(n):
        if lb[i] == np.inf:
            raise ctx.err(path + ("min", i), "min is +inf (the problem would be infeasible)")
        if ub[i] == -np.inf:
            raise ctx.err(path + ("max", i), "max is -inf (the problem would be infeasible)")
        if lb[i] > ub[i]:
            raise ctx.err(path + ("min", i), f"min {lb[i]:g} > max {ub[i]:g}")
    steps = _steps(ctx, m, path, default, hi, hi_label)
    return Bounds(freeze(lb), freeze(ub), steps)


def _constraints(ctx, m, model: LTIModel) -> Constraints:
    path = ("constraints",)
    _check_keys(ctx, m, path, _CONSTRAINT_KEYS)
    N = ctx.N
    nx, nu, ny = model.n_x, model.n_u, model.n_y
    d_zero = not np.any(model.D)
    y_hi, y_label = (N, "N") if d_zero else (N - 1, "N-1")
    out = {}
    if m.get("states") is not None:
        out["states"] = _bounds(ctx, m["states"], path + ("states",), nx, StepRange(1, N), N, "N")
    if m.get("inputs") is not None:
        out["inputs"] = _bounds(ctx, m["inputs"], path + ("inputs",), nu, StepRange(0, N - 1), N - 1, "N-1")
    if m.get("outputs") is not None:
        p = path + ("outputs",)
        if not d_zero and N == 1 and isinstance(m["outputs"], Mapping) and m["outputs"].get("steps") is None:
            raise ctx.err(p, "the default steps [1, N-1] are empty for N = 1 with D ≠ 0; give steps")
        out["outputs"] = _bounds(ctx, m["outputs"], p, ny, StepRange(1, y_hi), y_hi, y_label)
    if m.get("delta_u") is not None:
        out["delta_u"] = _bounds(ctx, m["delta_u"], path + ("delta_u",), nu, StepRange(0, N - 1), N - 1, "N-1")
    polys = []
    if m.get("polytopes") is not None:
        pp = path + ("polytopes",)
        items = _as_list(m["polytopes"])
        if not _is_seq(items):
            raise ctx.err(pp, f"expected a list of {{states, inputs, rhs}} items, got {_describe(items)}")
        for i, item in enumerate(items):
            polys.append(_polytope(ctx, item, pp + (i,), nx, nu))
    return Constraints(polytopes=tuple(polys), **out)


def _polytope(ctx, raw, path, nx, nu) -> Polytope:
    m = _mapping(ctx, raw, path)
    _check_keys(ctx, m, path, _POLY_KEYS, ("rhs",))
    if m.get("states") is None and m.get("inputs") is None:
        raise ctx.err(path, "give states, inputs or both (the rows Ex x_k + Eu u_k ≤ rhs)")
    Ex = Eu = None
    if m.get("states") is not None:
        Ex = _matrix(ctx, m["states"], path + ("states",), None, nx)
    if m.get("inputs") is not None:
        Eu = _matrix(ctx, m["inputs"], path + ("inputs",), None if Ex is None else Ex.shape[0], nu)
    rows = Ex.shape[0] if Ex is not None else Eu.shape[0]
    Ex = np.zeros((rows, nx)) if Ex is None else Ex
    Eu = np.zeros((rows, nu)) if Eu is None else Eu
    e = _vector(ctx, m["rhs"], path + ("rhs",), rows, broadcast=rows == 1)
    N = ctx.N
    hi, label = (N, "N") if not np.any(Eu) else (N - 1, "N-1")
    steps = _steps(ctx, m, path, StepRange(0, N - 1), hi, label)
    return Polytope(freeze(np.ascontiguousarray(Ex)), freeze(np.ascontiguousarray(Eu)), freeze(e), steps)


def _penalty(ctx, raw, path, n, hi, hi_label, allow_reference=True):
    m = _mapping(ctx, raw, path)
    _check_keys(ctx, m, path, _PENALTY_KEYS if allow_reference else _DU_PENALTY_KEYS, ("weight",))
    W, pd = _weight(ctx, m["weight"], path + ("weight",), n)
    free = False
    ref = np.zeros(n)
    r = m.get("reference")
    if isinstance(r, str) and r.strip() == "free":
        free = True
    elif r is not None:
        ref = _vector(ctx, r, path + ("reference",), n, broadcast=True)
    steps = _steps(ctx, m, path, StepRange(0, ctx.N - 1), hi, hi_label)
    return Penalty(freeze(np.ascontiguousarray(W)), steps, freeze(ref), free), pd


def _objective(ctx, m, model: LTIModel, delta_u_form: bool) -> Objective:
    path = ("objective",)
    _check_keys(ctx, m, path, _OBJECTIVE_KEYS)
    N = ctx.N
    nx, nu, ny = model.n_x, model.n_u, model.n_y
    _norm(ctx, m.get("norm"), path + ("norm",))
    d_zero = not np.any(model.D)
    pens, pd = {}, {}
    if m.get("states") is not None:
        pens["states"], pd["states"] = _penalty(ctx, m["states"], path + ("states",), nx, N, "N")
    if m.get("outputs") is not None:
        hi, label = (N, "N") if d_zero else (N - 1, "N-1")
        pens["outputs"], pd["outputs"] = _penalty(ctx, m["outputs"], path + ("outputs",), ny, hi, label)
    if m.get("inputs") is not None:
        pens["inputs"], pd["inputs"] = _penalty(ctx, m["inputs"], path + ("inputs",), nu, N - 1, "N-1")
    if m.get("delta_u") is not None:
        pens["delta_u"], pd["delta_u"] = _penalty(ctx, m["delta_u"], path + ("delta_u",), nu, N - 1, "N-1", allow_reference=False)

    _check_convex(ctx, pens, pd, delta_u_form)
    terminal, source = _terminal(ctx, m, path + ("terminal",), model, pens, delta_u_form)
    return Objective(norm=2, terminal=terminal, terminal_source=source, **pens)


def _norm(ctx, v, path):
    if v is None:
        return
    if isinstance(v, (bool, np.bool_)):
        raise ctx.err(path, f"expected 2, got {_describe(v)}")
    if isinstance(v, str) and v.strip().lower() in ("inf", "infinity", "+inf"):
        x = math.inf
    elif isinstance(v, (int, float, str, np.integer, np.floating)):
        try:
            x = _number(ctx, v, path, allow_inf=True)
        except ProblemFileError:
            raise ctx.err(path, f"expected 2, got {_describe(v)}") from None
    else:
        raise ctx.err(path, f"expected 2, got {_describe(v)}")
    if x == 2:
        return
    if x == 1 or x == math.inf:
        raise ctx.err(path, f"norm {'inf' if x == math.inf else 1} is not supported yet (only 2)")
    raise ctx.err(path, f"expected 2 (1 and inf are reserved, not supported yet), got {_describe(v)}")


def _check_convex(ctx, pens, pd, delta_u_form):
    """Every u_k (k = 0..N−1) must be reached by a PD weight (see note 8 above)."""
    N = ctx.N
    R_ok = pd.get("inputs", False)
    D_ok = pd.get("delta_u", False)
    r_steps = set(pens["inputs"].steps.steps()) if R_ok else set()
    d_steps = set(pens["delta_u"].steps.steps()) if D_ok else set()
    # union-find over u_{-1}..u_{N-1}; anchored nodes: u_{-1} (fixed) and R-penalised steps
    parent = list(range(N + 1))  # node k+1 is u_k; node 0 is u_{-1}

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for k in d_steps:
        parent[find(k + 1)] = find(k)
    anchored = {find(0)} if delta_u_form else set()
    anchored |= {find(k + 1) for k in r_steps}
    if all(find(k + 1) in anchored for k in range(N)):
        return
    var = "delta_u" if delta_u_form else "inputs"
    strict = "must be positive definite (the QP needs a strictly convex cost)"
    base = ("objective", var)
    if var in pens and not pd[var]:
        raise ctx.err(base + ("weight",), strict)
    if "inputs" in pens and not pd["inputs"] and not D_ok:
        raise ctx.err(("objective", "inputs", "weight"), strict)
    if var not in pens and "inputs" not in pens:
        raise ctx.err(base, f"required: a positive definite weight on {'Δu' if delta_u_form else 'u'} (the QP needs a strictly convex cost)")
    where = base + ("steps",) if var in pens else ("objective", "inputs", "steps")
    raise ctx.err(
        where,
        "every u_k, k = 0..N-1, needs a positive definite input or Δu weight covering it (the QP needs a strictly convex cost)",
    )


def _terminal(ctx, m, path, model, pens, delta_u_form):
    v = m.get("terminal")
    if v is None or (isinstance(v, str) and v.strip().lower() == "none"):
        return None, None
    nx = model.n_x
    if isinstance(v, str) and v.strip().lower() == "lqr":
        if delta_u_form:
            raise ctx.err(path, "terminal: lqr is not supported with delta_u (give a weight)")
        if "states" not in pens:
            raise ctx.err(path, "lqr needs objective.states (its weight is the Q of the Riccati equation)")
        if "inputs" not in pens:
            raise ctx.err(path, "lqr needs objective.inputs (its weight is the R of the Riccati equation)")
        P = _lqr(ctx, path, model, np.array(pens["states"].weight), np.array(pens["inputs"].weight))
        return freeze(np.ascontiguousarray(P)), "lqr"
    if isinstance(v, Mapping):
        mm = _mapping(ctx, v, path)
        _check_keys(ctx, mm, path, _TERMINAL_KEYS, ("weight",))
        P, _ = _weight(ctx, mm["weight"], path + ("weight",), nx)
        return freeze(np.ascontiguousarray(P)), "given"
    raise ctx.err(path, f"expected lqr, none or {{weight: ...}}, got {_describe(v)}")


def _lqr(ctx, path, model, Q, R):
    import scipy.linalg

    A, B = np.array(model.A), np.array(model.B)
    fail = "the discrete Riccati equation has no stabilising solution (is (A, B) stabilisable and (Q, A) detectable?)"
    try:
        with np.errstate(all="ignore"):
            P = scipy.linalg.solve_discrete_are(A, B, Q, R)
    except (np.linalg.LinAlgError, ValueError, ArithmeticError):
        raise ctx.err(path, fail) from None
    if not np.all(np.isfinite(P)):
        raise ctx.err(path, fail)
    P = 0.5 * (P + P.T)
    with np.errstate(all="ignore"):
        BtP = B.T @ P
        res = A.T @ P @ A - P - A.T @ P @ B @ np.linalg.solve(R + BtP @ B, BtP @ A) + Q
    scale = max(1.0, float(np.max(np.abs(P))))
    if not np.all(np.isfinite(res)) or np.max(np.abs(res)) > 1e-6 * scale:
        raise ctx.err(path, fail)
    if np.min(np.linalg.eigvalsh(P)) < -1e-8 * scale:
        raise ctx.err(path, fail)
    return P


def _parameters(ctx, raw, model, units, objective, delta_u_form):
    path = ("parameters",)
    # θ: (name, kind, index, signal, unit, origin path)
    theta = []
    for i, (n, u) in enumerate(zip(model.state_names, units["states"])):
        theta.append((n, "state", i, "states", u, ("model", "states", i)))
    if delta_u_form:
        for i, (n, u) in enumerate(zip(model.input_names, units["inputs"])):
            theta.append((f"{n}_prev", "input_prev", i, "inputs", u, ("model", "inputs", i)))
    for sig, names in (("states", model.state_names), ("outputs", model.output_names), ("inputs", model.input_names)):
        pen = getattr(objective, sig)
        if pen is not None and pen.free:
            for i, (n, u) in enumerate(zip(names, units[sig])):
                theta.append((f"{n}_ref", "reference", i, sig, u, ("objective", sig, "reference")))
    seen = {}
    for name, _kind, _idx, _sig, _u, origin in theta:
        if name in seen:
            raise ctx.err(origin, f"parameter name {name!r} is used twice in θ; rename a state, input or output")
        seen[name] = True

    m = _mapping(ctx, raw, path)
    valid = [t[0] for t in theta]
    for k in m:
        if k not in seen:
            close = difflib.get_close_matches(k, valid, n=1)
            hint = f"did you mean {close[0]!r}?" if close else f"θ is {', '.join(valid)}"
            raise ctx.err(path + (k,), f"unknown parameter; {hint}")
    missing = [n for n in valid if n not in m]
    if missing:
        raise ctx.err(path, "missing bounds for " + ", ".join(repr(n) for n in missing))

    params = []
    for name, kind, idx, sig, unit, _origin in theta:
        p = path + (name,)
        v = _as_list(m[name])
        if isinstance(v, Mapping):
            _mapping(ctx, v, p)
            _check_keys(ctx, v, p, _PARAM_BOUND_KEYS, _PARAM_BOUND_KEYS)
            lo = _number(ctx, v["min"], p + ("min",), allow_inf=True)
            hi = _number(ctx, v["max"], p + ("max",), allow_inf=True)
        elif _is_seq(v) and len(v) == 2:
            lo = _number(ctx, v[0], p + (0,), allow_inf=True)
            hi = _number(ctx, v[1], p + (1,), allow_inf=True)
        else:
            raise ctx.err(p, f"expected [lo, hi] or {{min: lo, max: hi}}, got {_describe(v)}")
        if math.isinf(lo) or math.isinf(hi):
            raise ctx.err(p, "bounds must be finite (every parameter needs a finite [lo, hi])")
        if lo > hi:
            raise ctx.err(p, f"lower bound {lo:g} > upper bound {hi:g}")
        params.append(Parameter(name, lo, hi, kind, idx, sig, unit))
    return tuple(params)
