"""Field-level validation helpers for the YAML problem loader.

This module holds the building blocks that :mod:`empc_cli.loader` and
:mod:`empc_cli.sections` use to check single fields of a problem description:
numbers and expressions, integers, vectors, matrices, weight matrices,
``steps`` ranges, names, mappings and their allowed keys. It also defines the
error context :class:`_Ctx` (file name, key-path → line table, expression
names) and the helpers that render a key path and describe an offending value
in an error message.

Every check raises :class:`~empc_cli.errors.ProblemFileError` through
``ctx.err`` so that messages read ``<file>:<line>: <field path>: <message>``.
The names are internal to the loader; the public API is
:mod:`empc_cli.loader`.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Mapping

import numpy as np

from .errors import ProblemFileError
from .expressions import BUILTIN_NAMES, ExpressionError, evaluate
from .problem import StepRange

MAX_MATRIX_ENTRIES = 1_000_000
MAX_NAME_LENGTH = 64
#: Largest magnitude of a finite number in a problem (beyond ~1e15 adding 1 is lost to
#: rounding, and the condensed QP/LP would overflow or be meaningless). Constants are exempt.
MAX_ABS_NUMBER = 1e15
#: Largest entry of A^k, k = 1..N (the prediction x_k = A^k x_0 + ...): beyond it the
#: condensed program's entries (≈ squares of these) would overflow or lose all accuracy.
MAX_PREDICTION_GAIN = 1e50
#: Above this n_x the powers of A are only bounded by ‖A‖∞^N (computing them would be too slow).
MAX_GAIN_CHECK_STATES = 256
NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
SYM_TOL = 1e-9
PSD_TOL = 1e-10


# ---------------------------------------------------------------------------
# error plumbing
# ---------------------------------------------------------------------------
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


def _number(ctx, v, path, allow_inf=False, bounded=True) -> float:
    """A finite number (±inf too with ``allow_inf``) of magnitude at most :data:`MAX_ABS_NUMBER`
    (any finite one when not ``bounded``), from a number or an expression string."""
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
    if bounded and math.isfinite(x) and abs(x) > MAX_ABS_NUMBER:
        raise ctx.err(path, f"expected a number of magnitude at most {MAX_ABS_NUMBER:g}, got {x:g}")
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
        _check_size(ctx, path, len(v) * len(v))  # the diagonal of an n×n matrix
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


def _linear_weight(ctx, v, path, n, what="weight"):
    """Weight of a 1-/∞-norm term ‖W v‖: any m×n matrix, a flat list (diagonal) or a scalar (× I).

    No symmetry or definiteness is required; the entries must be finite.
    """
    v = _as_list(v)
    if _is_seq(v) and len(v) > 0 and _is_seq(_as_list(v[0])):
        W = _matrix(ctx, v, path)
        if W.shape[1] != n:
            raise ctx.err(path, f"expected an m×{n} matrix (any number of rows m), got {W.shape[0]}×{W.shape[1]}")
    elif _is_seq(v):
        _check_size(ctx, path, len(v) * len(v))  # the diagonal of an n×n matrix
        if len(v) != n:
            raise ctx.err(path, f"expected an m×{n} matrix (or {n} diagonal entries, or a scalar), got a list of {len(v)}")
        W = np.diag([_number(ctx, x, path + (i,)) for i, x in enumerate(v)])
    elif _is_scalarish(v):
        _check_size(ctx, path, n * n)
        W = _number(ctx, v, path) * np.eye(n)
    else:
        raise ctx.err(path, f"expected a matrix, a list (diagonal) or a number, got {_describe(v)}")
    W = np.asarray(W, dtype=float).reshape(-1, n)
    amax = float(np.max(np.abs(W))) if W.size else 0.0
    if not math.isfinite(amax) or amax > 1e150:
        raise ctx.err(path, "entries too large")
    return W


def _check_gain(ctx, A, path):
    """Refuse a state matrix whose powers A^k, k = 1..N, get entries above :data:`MAX_PREDICTION_GAIN`.

    Cheap when ‖A‖∞^N is small enough (the entries of A^k are at most ‖A‖∞^k);
    otherwise the powers are computed (for n_x ≤ :data:`MAX_GAIN_CHECK_STATES`).
    """
    N = ctx.N
    norm = float(np.max(np.sum(np.abs(A), axis=1)))
    if norm <= 1.0 or N * math.log10(norm) <= math.log10(MAX_PREDICTION_GAIN) or A.shape[0] > MAX_GAIN_CHECK_STATES:
        return
    P = np.eye(A.shape[0])
    with np.errstate(all="ignore"):
        for k in range(1, N + 1):
            P = P @ A
            g = float(np.max(np.abs(P)))
            if not g <= MAX_PREDICTION_GAIN:  # also NaN
                raise ctx.err(path, f"A^{k} has entries up to {g:.3g} (the limit is {MAX_PREDICTION_GAIN:g} for k ≤ N = {N}): "
                                    "the predictions over the horizon would overflow; shorten the horizon or rescale the model")
            if g == 0.0:
                return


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
        raise ctx.err(p, f"must satisfy 0 ≤ first ≤ last ≤ {hi_label} = {hi}, got [{_describe(first)}, {_describe(last)}]")
    return StepRange(first, last)
