"""Render a :class:`~empc_cli.partition.Partition` as a standalone Python module.

The generated module needs only numpy (and math). It holds the partition's data
as module-level numpy arrays (built once, at import) and one public function,
named after the problem, that picks a region by the tiebreak rule:

* ``first-region`` — Algorithm 1: the first region (in partition order) that
  contains θ;
* ``obj`` — Algorithm 2: among all regions that contain θ, the one of least
  cost J_i(θ), ties to the lower index.

``options.extra["search"]`` (module constant ``SEARCH``) chooses how the
containing regions are found: ``sequential`` loops over the regions as in the
paper; ``vectorized`` evaluates every region's inequalities in one matrix
product (the same result); ``tree`` (the default) walks a binary search tree
over hyperplanes built at export (:mod:`.tree`): straight-line scalar code for
≤ 6 parameters and ≤ 4000 nodes, node tables otherwise. All three return the
same bits at every θ, facets included: laws equal within 1e-9 of the size of u
are one law, written as the first region's in every search; a tree leaf hands θ
to the vectorized search where a region of another law may contain it within
the tolerance and win the tiebreak; where a leaf's own test fails, ``_pick``
tests the regions that can contain θ there as the sequential search does.
θ given as a list or tuple of floats is used as it is;
other numbers are converted with ``float`` (as before), anything else goes
through ``_as_theta`` (the documented ValueError). When the tree cannot be built the module uses
``vectorized`` and its docstring says why. Every strategy evaluates the chosen
law left to right (``_law``), so equal choices give equal bits.

Containment is "every row of ``H_i θ − h_i`` is ≤ tol", computed on the same
stacked arrays as :meth:`Partition.containing` (``np.logical_and.reduceat``
over the row comparisons is exactly ``max(...) ≤ tol``, NaN included, and about
twice as fast as ``np.maximum.reduceat``); costs are evaluated with the same
expression as :meth:`Region.cost`. So the generated function picks the region
:meth:`Partition.select` picks. The evaluation path is division-free.

Safety
------
Parameter, input and problem names, units and the source path come from user
YAML. They reach the generated code only as ``repr()`` of a ``str`` (inside
string literals), and the docstring only after :func:`sanitize` (which keeps
``[A-Za-z0-9_.\\-/ ]`` and drops everything else). The problem name becomes the
function name, so it must be a plain ASCII identifier that does not clash with
anything the module defines or uses (:data:`RESERVED`).

Determinism
-----------
Floats are written with ``repr(float(x))`` (shortest round-trip, so the data is
exact), the layout is fixed and nothing depends on time, paths or dict order:
the same partition and options give byte-identical output.
"""

from __future__ import annotations

import keyword
import math
import re
import textwrap

import numpy as np

from empc_cli import __version__ as EMPC_GENERATOR_VERSION
from empc_cli.errors import PluginError
from empc_cli.partition import region_arrays
from empc_cli.searchtree import law_representatives

TIEBREAKS = ("first-region", "obj")

#: Point-location strategies of the generated function (``options.extra["search"]``):
#: ``sequential`` — the paper's loop over regions (Alg. 1/2), for reference;
#: ``vectorized`` — every region's inequalities in one matrix product.
#: ``tree`` — a binary search tree over hyperplanes, built at export (see :mod:`.tree`).
SEARCHES = ("sequential", "vectorized", "tree")
DEFAULT_SEARCH = "tree"

#: Straight-line tree code for at most this many parameters and nodes (node tables beyond).
TREE_INLINE_PARAMETERS = 6
TREE_INLINE_NODES = 4000

#: Names the generated module defines at module level or looks up globally
#: (builtins included). The problem name becomes a module-level function, so it
#: must not be one of these (``tests/test_exporter_python.py`` checks the list
#: covers every global name the generated code uses).
RESERVED = frozenset({
    # imports
    "np", "math",
    # public constants
    "PROBLEM", "PARAMETERS", "INPUTS", "N_PARAMETERS", "N_INPUTS", "N_REGIONS",
    "TIEBREAK", "TOL", "SEARCH", "SOURCE_SHA256", "EMPC_VERSION",
    # private data and helpers
    "_H", "_h", "_OFFSETS", "_STARTS", "_F", "_G", "_GAMMA", "_ALPHA", "_BETA",
    "_SHAPE_ERROR", "_as_theta", "_law", "_FL", "_GL", "_array", "_vectorized",
    "_IN", "_NEAR", "_TOL_IN", "_TOL_NEAR", "_FB", "_pick", "_empty", "_NAN",
    "_TREE_A", "_TREE_B", "_TREE_L", "_TREE_R", "_TREE_LEAF", "_TREE_LISTS", "_TREE_ROOT", "_TREE_LO", "_TREE_HI",
    "_TREE_OUTER_LO", "_TREE_OUTER_HI",
    # builtins used by the generated code
    "ValueError", "TypeError", "int", "str", "range", "float", "map", "type", "list", "tuple", "zip", "len",
    "all", "sorted",
})

_WIDTH = 96
_UNSAFE = re.compile(r"[^A-Za-z0-9_.\-/ ]")


def sanitize(text) -> str:
    """``text`` with every character outside ``[A-Za-z0-9_.\\-/ ]`` removed (for docstrings/comments)."""
    return _UNSAFE.sub("", str(text))


#: Module names the generated ``<name>.py`` must not take: importing it from out/
#: would shadow the module the generated code itself imports.
SHADOWED_MODULES = frozenset({"numpy", "math"})


class ExportNameError(PluginError, ValueError):
    """The problem name cannot be the generated module's function name (exit 2, one line)."""


def check_name(name) -> str:
    """Validate the problem name used as the module's function name; return it."""
    if not isinstance(name, str) or not name.isidentifier() or not name.isascii():
        raise ExportNameError(f"python exporter: problem name {name!r} is not a valid (ASCII) Python identifier")
    if keyword.iskeyword(name):
        raise ExportNameError(f"python exporter: problem name {name!r} is a Python keyword")
    if name in RESERVED or (name.startswith("__") and name.endswith("__")):
        raise ExportNameError(f"python exporter: problem name {name!r} clashes with a name the generated module "
                              f"defines or uses; rename the problem (the `name:` field)")
    if name in SHADOWED_MODULES:
        raise ExportNameError(f"python exporter: problem name {name!r} would make out/{name}.py shadow the "
                              f"{name} module the generated code imports; rename the problem (the `name:` field)")
    return name


def _num(x) -> str:
    x = float(x)
    if math.isnan(x):
        return "math.nan"
    if math.isinf(x):
        return "math.inf" if x > 0 else "-math.inf"
    return repr(x)


def _wrapped(tokens, indent: str) -> list:
    """``tokens`` joined by ", " (each followed by a comma), wrapped at a fixed width."""
    if not tokens:
        return []
    text = ", ".join(tokens) + ","
    return textwrap.wrap(text, width=_WIDTH, initial_indent=indent, subsequent_indent=indent,
                         break_long_words=False, break_on_hyphens=False)


def _row(values, indent: str) -> list:
    """One 1-D row as ``[a, b, c],`` (wrapped if long)."""
    inner = ", ".join(_num(v) for v in values)
    line = f"{indent}[{inner}],"
    if len(line) <= _WIDTH:
        return [line]
    return [f"{indent}["] + _wrapped([_num(v) for v in values], indent + "    ") + [f"{indent}],"]


def _array(name: str, blocks, shape, dtype: str = "np.float64") -> str:
    """``name = np.array([...], dtype=...).reshape(shape)`` from pre-rendered ``blocks`` of lines."""
    lines = [f"{name} = np.array(["]
    for block in blocks:
        lines.extend(block)
    shape_txt = ", ".join(str(int(s)) for s in shape)
    if len(shape) == 1:
        shape_txt += ","
    lines.append(f"], dtype={dtype}).reshape(({shape_txt}))")
    lines.append(f"{name}.flags.writeable = False")
    return "\n".join(lines)


def _per_region(name: str, arrays, shape) -> str:
    """An array whose first axis is the region index; each region under a ``# region i`` comment."""
    blocks = []
    for i, a in enumerate(arrays):
        a = np.asarray(a, dtype=float)
        block = [f"    # region {i}"]
        if a.ndim == 0:
            block.append(f"    {_num(a)},")
        elif a.ndim == 1:
            block.extend(_row(a, "    "))
        else:
            block.append("    [")
            for r in a:
                block.extend(_row(r, "        "))
            block.append("    ],")
        blocks.append(block)
    return _array(name, blocks, shape)


def _docstring(partition, options, names, inputs, n_regions, search, note=()) -> str:
    meta = partition.metadata or {}
    units = meta.get("units") or {}
    if not isinstance(units, dict):
        units = {}
    fn = options.name

    def listing(label, seq, const):
        rows = []
        width = min(max((len(sanitize(n)) for n in seq), default=0), 24)
        for j, n in enumerate(seq):
            shown = sanitize(n)
            unit = units.get(n)
            text = f"    {label}[{j}]  {shown.ljust(width)}"
            if unit is not None and sanitize(unit).strip():
                text += f"  [{sanitize(unit).strip()}]"
            if shown != n:
                text += f"  (name shown sanitised, exact name in {const}[{j}])"
            rows.append(text.rstrip())
        return rows or ["    (none)"]

    if options.tiebreak == "obj":
        rule = [
            "Algorithm 2 (sequential search with tiebreaks): of all regions containing x,",
            "the one of least cost J_i(x) = x' gamma_i x + alpha_i' x + beta_i (ties go to",
            "the lower region index).",
        ]
    else:
        rule = [
            "Algorithm 1 (sequential search): the first region containing x, in partition",
            "order. Meant for continuous laws, where every containing region gives the same u.",
        ]
    source = sanitize(meta.get("source") or "").strip() or "(unknown)"
    sha = sanitize(options.source_sha256 or "").strip() or "(unknown)"
    version = meta.get("empc_version")
    version = sanitize(version).strip() if version is not None else ""
    lb = np.asarray(partition.theta_lb, dtype=float).reshape(-1)
    ub = np.asarray(partition.theta_ub, dtype=float).reshape(-1)
    example = []
    for j in range(len(names)):
        mid = 0.0
        if j < lb.size and j < ub.size and math.isfinite(lb[j]) and math.isfinite(ub[j]):
            mid = float(lb[j] + ub[j]) * 0.5
        example.append(_num(mid))
    lines = [
        f"Explicit MPC law {fn}: a standalone evaluator generated by empc.",
        "",
        f"u = {fn}(x) applies the piecewise-affine law u = F_i x + g_i of the region",
        "R_i = {x : H_i x <= h_i} selected by",
        *rule,
        "x lies in R_i when max(H_i x - h_i) <= tol (default TOL). Outside every region",
        "the result is all NaN (the MPC problem is infeasible there).",
        "",
        "Parameters x, in this order:",
        *listing("x", names, "PARAMETERS"),
        "",
        "Inputs u, in this order:",
        *listing("u", inputs, "INPUTS"),
        "",
        f"Tiebreak:   {options.tiebreak}",
        f"Search:     {search} ({_SEARCH_TEXT[search]})",
        *[f"            {sanitize(line)}" for line in note],
        f"Tolerance:  {_num(options.tolerance)}",
        f"Regions:    {n_regions}",
        f"Source:     {source}",
        f"SHA-256:    {sha}",
        f"Solved by:  empc {version or '(unknown)'}",
        "",
        "Usage::",
        "",
        f"    from {fn} import {fn}",
        f"    u = {fn}([{', '.join(example)}])",
        "",
        "Needs only numpy. Division-free evaluation: additions, multiplications and",
        "comparisons only.",
    ]
    return '"""' + "\n".join(lines) + '\n"""'


_SEARCH_TEXT = {
    "sequential": "a loop over the regions in partition order, as in the paper",
    "vectorized": "all regions' inequalities in one matrix product",
    "tree": "a binary search tree over hyperplanes built at export",
}

_TREE_INLINE = '''
def {fn}(x, *, tol=TOL):
    """Return the inputs to apply at parameter x: a new 1-D float64 array (INPUTS order).

    x holds the N_PARAMETERS parameter values in PARAMETERS order: a list, tuple,
    1-D or column (p x 1) array. Returns all NaN when no region contains x.
    Raises ValueError when x does not hold exactly N_PARAMETERS values.
    A tol other than TOL uses the vectorized search.
    """
    if tol != TOL:
        return _vectorized(x, tol=tol)
    if type(x) is list or type(x) is tuple:
        try:
            {targets} = x
        except ValueError:
            {targets} = _as_theta(x).tolist()
        if not ({floats}):
            try:
                {targets} = map(float, x)
            except (TypeError, ValueError):
                {targets} = _as_theta(x).tolist()
    else:
        {targets} = _as_theta(x).tolist()
    if not ({box}):
        {outside}
@BODY@
'''

_TREE_TABLE = '''
def {fn}(x, *, tol=TOL):
    """Return the inputs to apply at parameter x: a new 1-D float64 array (INPUTS order).

    x holds the N_PARAMETERS parameter values in PARAMETERS order: a list, tuple,
    1-D or column (p x 1) array. Returns all NaN when no region contains x.
    Raises ValueError when x does not hold exactly N_PARAMETERS values.
    A tol other than TOL uses the vectorized search.
    """
    if tol != TOL:
        return _vectorized(x, tol=tol)
    theta = _as_theta(x)
    t = theta.tolist()
    for j in range(N_PARAMETERS):
        if not (_TREE_LO[j] <= t[j] <= _TREE_HI[j]):
            return {outside}
    k = _TREE_ROOT
    while k >= 0:
        a = _TREE_A[k]
        s = a[0] * t[0]
        for j in range(1, N_PARAMETERS):
            s = s + a[j] * t[j]
        k = _TREE_L[k] if s <= _TREE_B[k] else _TREE_R[k]
    r = _TREE_LEAF[-k - 1]
    if r >= 0:
        return _law(r, theta)
    if r == -1:
        return np.full(N_INPUTS, np.nan)
    if r <= -3:
        r, cands, rivals, fb = _TREE_LISTS[-3 - r]
        if r >= 0:
            inside = not cands
            for i in cands:
                if (_H[_OFFSETS[i]:_OFFSETS[i + 1]] @ theta - _h[_OFFSETS[i]:_OFFSETS[i + 1]] <= TOL).all():
                    inside = True
                    break
            if inside:
                for j, axis, lo, hi in rivals:
                    if lo <= t[axis] <= hi and (
                            _H[_OFFSETS[j]:_OFFSETS[j + 1]] @ theta - _h[_OFFSETS[j]:_OFFSETS[j + 1]] <= TOL).all():
                        return _vectorized(theta)
                return _law(r, theta)
        if fb is not None:
            hits = []
            for i in fb:
                if (_H[_OFFSETS[i]:_OFFSETS[i + 1]] @ theta - _h[_OFFSETS[i]:_OFFSETS[i + 1]] <= TOL).all():
                    hits.append(i)@EARLY@
            if not hits:
                return np.full(N_INPUTS, np.nan)
            i = hits[0]@COSTS@
            return _law(i, theta)
    return _vectorized(theta)
'''


def _rivals(rivals) -> str:
    return "(" + "".join(f"({j},{a},{_num(lo)},{_num(hi)})," for j, a, lo, hi in rivals) + ")"


def _ints(values) -> str:
    return "(" + ",".join(map(str, values)) + ("," if len(values) == 1 else "") + ")"


def _tuple(name, values, fmt) -> str:
    toks = [fmt(v) for v in values]
    if not toks:
        return f"{name} = ()"
    return "\n".join([f"{name} = ("] + _wrapped(toks, "    ") + [")"])


def _tree_parts(partition, options, fn):
    """(search, note lines, data parts, function text) for ``search = tree``; falls back to vectorized."""
    from . import tree as _tree

    try:
        t = _tree.build(partition, options.tiebreak, float(options.tolerance))
    except _tree.TreeUnavailable as exc:
        return "vectorized", ["tree requested but not built - vectorized search used instead -", str(exc)], [], None
    st = t.stats
    p = partition.n_theta
    inline = p <= TREE_INLINE_PARAMETERS and st["nodes"] <= TREE_INLINE_NODES
    note = [f"{st['nodes']} nodes, {st['leaves']} leaves, depth {st['depth']}, {st['laws']} distinct laws,",
            "straight-line code" if inline else "node tables walked in a loop"]
    if st.get("trivial"):
        note += [st["trivial"] + " - every x goes to the vectorized search"]
    if inline:
        targets = ", ".join(f"t{j}" for j in range(p)) + ("," if p == 1 else "")
        box = " and ".join(f"{_num(t.lo[j])} <= t{j} <= {_num(t.hi[j])}" for j in range(p))
        body, helpers = _tree.render_inline(t, partition, options.tiebreak, fn)
        outside = "return _NAN.copy()" if t.outside_nan else "return _vectorized(x)"
        if t.outside_nan and t.outer_lo is not None and not (np.array_equal(t.outer_lo, t.lo)
                                                             and np.array_equal(t.outer_hi, t.hi)):
            outer = " and ".join(f"{_num(t.outer_lo[j])} <= t{j} <= {_num(t.outer_hi[j])}" for j in range(p))
            outside = f"if {outer}:\n            return _vectorized(x)\n        return _NAN.copy()"
        floats = " is ".join(f"type(t{j})" for j in range(p)) + " is float"
        text = _TREE_INLINE.format(fn=fn, targets=targets, floats=floats, box=box,
                                   outside=outside).replace("@BODY@", "\n".join(body))
        text = "\n".join(helpers) + "\n\n" + text if helpers else text
        return "tree", note, [], text
    d = _tree.table_data(t, partition)
    data = [
        "# Search tree: node k tests _TREE_A[k] @ x <= _TREE_B[k] (then _TREE_L[k], else _TREE_R[k]),",
        "# a child c < 0 is leaf -c-1 - a region index, -1 (NaN), -2 (vectorized search) or -3 - k (_TREE_LISTS[k]).",
        f"_TREE_ROOT = {d['ROOT']}",
        _tuple("_TREE_LO", t.lo, _num),
        _tuple("_TREE_HI", t.hi, _num),
        "_TREE_A = (",
        *["    (" + ", ".join(_num(v) for v in a) + ("," if len(a) == 1 else "") + ")," for a in d["A"]],
        ")",
        _tuple("_TREE_B", d["B"], _num),
        _tuple("_TREE_L", d["L"], str),
        _tuple("_TREE_R", d["R"], str),
        _tuple("_TREE_LEAF", d["LEAF"], str),
        "# _TREE_LISTS[k] = (r, candidates, rivals, fallback): leaf -3 - k. When r >= 0 and a candidate contains x",
        "# (no candidates: the cell lies in them) and no rival (j, axis, lo, hi) - another law that may win there,",
        "# only where lo <= x[axis] <= hi - does, region r's law - when a rival does, the vectorized search.",
        "# Else the tiebreak among the fallback regions (partition order, the only ones that can contain x",
        "# there) that contain x, or the vectorized search for None.",
        _tuple("_TREE_LISTS", d["LISTS"],
               lambda e: f"({e[0]},{_ints(e[1])},{_rivals(e[2])},{'None' if e[3] is None else _ints(e[3])})"),
    ]
    outside = "np.full(N_INPUTS, np.nan)" if t.outside_nan else "_vectorized(theta)"
    if t.outside_nan and t.outer_lo is not None and not (np.array_equal(t.outer_lo, t.lo)
                                                         and np.array_equal(t.outer_hi, t.hi)):
        data += ["# Between _TREE_LO/_TREE_HI and this box x may lie in a region grown by TOL: the vectorized search.",
                 _tuple("_TREE_OUTER_LO", t.outer_lo, _num), _tuple("_TREE_OUTER_HI", t.outer_hi, _num)]
        outside = ("_vectorized(theta) if all(_TREE_OUTER_LO[j] <= t[j] <= _TREE_OUTER_HI[j] "
                   "for j in range(N_PARAMETERS)) else np.full(N_INPUTS, np.nan)")
    text = _TREE_TABLE.format(fn=fn, outside=outside)
    early = "\n                    break" if options.tiebreak != "obj" else ""
    costs = ("\n            if len(hits) > 1:"
             "\n                costs = [theta @ _GAMMA[j] @ theta + _ALPHA[j] @ theta + _BETA[j] for j in hits]"
             "\n                i = hits[int(np.argmin(costs))]") if options.tiebreak == "obj" else ""
    return "tree", note, data, text.replace("@EARLY@", early).replace("@COSTS@", costs)

_FUNCTION_SEQ_FIRST = '''
def {fn}(x, *, tol=TOL):
    """Return the inputs to apply at parameter x: a new 1-D float64 array (INPUTS order).

    x holds the N_PARAMETERS parameter values in PARAMETERS order: a list, tuple,
    1-D or column (p x 1) array. Returns all NaN when no region contains x
    (and for NaN or infinite x). Raises ValueError when x does not hold
    exactly N_PARAMETERS values.
    """
    theta = _as_theta(x)
    if not np.isfinite(theta).all():
        return np.full(N_INPUTS, np.nan)
    for i in range(N_REGIONS):
        lo, hi = _OFFSETS[i], _OFFSETS[i + 1]
        if (_H[lo:hi] @ theta - _h[lo:hi] <= tol).all():
            return _law(i, theta)
    return np.full(N_INPUTS, np.nan)
'''

_FUNCTION_SEQ_OBJ = '''
def {fn}(x, *, tol=TOL):
    """Return the inputs to apply at parameter x: a new 1-D float64 array (INPUTS order).

    x holds the N_PARAMETERS parameter values in PARAMETERS order: a list, tuple,
    1-D or column (p x 1) array. Returns all NaN when no region contains x
    (and for NaN or infinite x). Raises ValueError when x does not hold
    exactly N_PARAMETERS values.
    """
    theta = _as_theta(x)
    if not np.isfinite(theta).all():
        return np.full(N_INPUTS, np.nan)
    best, best_cost = -1, 0.0
    for i in range(N_REGIONS):
        lo, hi = _OFFSETS[i], _OFFSETS[i + 1]
        if (_H[lo:hi] @ theta - _h[lo:hi] <= tol).all():
            cost = theta @ _GAMMA[i] @ theta + _ALPHA[i] @ theta + _BETA[i]
            if best < 0 or cost < best_cost:
                best, best_cost = i, cost
    if best < 0:
        return np.full(N_INPUTS, np.nan)
    return _law(best, theta)
'''

_FUNCTION_FIRST = '''
def {fn}(x, *, tol=TOL):
    """Return the inputs to apply at parameter x: a new 1-D float64 array (INPUTS order).

    x holds the N_PARAMETERS parameter values in PARAMETERS order: a list, tuple,
    1-D or column (p x 1) array. Returns all NaN when no region contains x
    (and for NaN or infinite x). Raises ValueError when x does not hold
    exactly N_PARAMETERS values.
    """
    theta = _as_theta(x)
    if not np.isfinite(theta).all():
        return np.full(N_INPUTS, np.nan)
    hits = np.flatnonzero(np.logical_and.reduceat(_H @ theta - _h <= tol, _STARTS))
    if hits.size == 0:
        return np.full(N_INPUTS, np.nan)
    i = hits[0]
    return _law(i, theta)
'''

_FUNCTION_OBJ = '''
def {fn}(x, *, tol=TOL):
    """Return the inputs to apply at parameter x: a new 1-D float64 array (INPUTS order).

    x holds the N_PARAMETERS parameter values in PARAMETERS order: a list, tuple,
    1-D or column (p x 1) array. Returns all NaN when no region contains x
    (and for NaN or infinite x). Raises ValueError when x does not hold
    exactly N_PARAMETERS values.
    """
    theta = _as_theta(x)
    if not np.isfinite(theta).all():
        return np.full(N_INPUTS, np.nan)
    hits = np.flatnonzero(np.logical_and.reduceat(_H @ theta - _h <= tol, _STARTS))
    if hits.size == 0:
        return np.full(N_INPUTS, np.nan)
    i = hits[0]
    if hits.size > 1:
        costs = [theta @ _GAMMA[j] @ theta + _ALPHA[j] @ theta + _BETA[j] for j in hits]
        i = hits[int(np.argmin(costs))]
    return _law(i, theta)
'''

_AS_THETA = '''
def _as_theta(x):
    """x as a 1-D float64 array of length N_PARAMETERS (ValueError otherwise)."""
    theta = np.asarray(x, dtype=np.float64)
    if theta.ndim == 2 and (theta.shape[1] == 1 or theta.shape[0] == 1):
        theta = theta.reshape(-1)
    elif theta.ndim == 0 and N_PARAMETERS == 1:
        theta = theta.reshape(1)
    if theta.shape != (N_PARAMETERS,):
        raise ValueError(_SHAPE_ERROR + str(theta.shape))
    return theta
'''


_LAW = '''
_FL = _F.tolist()
_GL = _G.tolist()


def _law(i, theta):
    """u = _F[i] @ theta + _G[i], summed left to right (the same float operations as the tree's code)."""
    t = theta.tolist()
    out = []
    for row, g in zip(_FL[i], _GL[i]):
        acc = row[0] * t[0]
        for j in range(1, N_PARAMETERS):
            acc = acc + row[j] * t[j]
        out.append(acc + g)
    return _array(out, dtype=np.float64)
'''

_FUNCTIONS = {
    ("sequential", False): _FUNCTION_SEQ_FIRST, ("sequential", True): _FUNCTION_SEQ_OBJ,
    ("vectorized", False): _FUNCTION_FIRST, ("vectorized", True): _FUNCTION_OBJ,
}


def render(partition, options) -> str:
    """The generated module's source text for ``partition`` under ``options``."""
    fn = check_name(options.name)
    if options.tiebreak not in TIEBREAKS:
        raise ValueError(f"python exporter: unknown tiebreak {options.tiebreak!r} (supports: {', '.join(TIEBREAKS)})")
    tol = float(options.tolerance)
    if not math.isfinite(tol):
        raise ValueError(f"python exporter: tolerance must be a finite number, got {options.tolerance!r}")
    names = tuple(str(n) for n in partition.parameter_names)
    inputs = tuple(str(n) for n in partition.input_names)
    p, nu = len(names), len(inputs)
    data = region_arrays(partition, "python exporter")
    M = len(data)
    rep = law_representatives(partition).tolist()
    obj = options.tiebreak == "obj"
    extra = getattr(options, "extra", None) or {}
    search = extra.get("search") or DEFAULT_SEARCH
    if search not in SEARCHES:
        raise ValueError(f"python exporter: unknown search {search!r} (supports: {', '.join(SEARCHES)})")

    # Stacked inequalities. A region without rows is all of R^p; it gets the row
    # 0'θ ≤ +inf so every region owns ≥ 1 row (reduceat needs that).
    H_blocks, h_blocks, offsets = [], [], [0]
    for i, (H, h, *_rest) in enumerate(data):
        if H.shape[0] == 0:
            H, h = np.zeros((1, p)), np.array([math.inf])
            note = f"    # region {i} (no inequalities: all parameters)"
        else:
            note = f"    # region {i}"
        H_blocks.append([note] + [line for r in H for line in _row(r, "    ")])
        h_blocks.append([note] + _wrapped([_num(v) for v in h], "    "))
        offsets.append(offsets[-1] + H.shape[0])
    R = offsets[-1]

    meta = partition.metadata or {}
    version = meta.get("empc_version")
    version_lit = "None" if version is None else repr(str(version))
    shape_error = (f"{fn}(x): expected {p} parameter value(s) {names!r} as a list, tuple, "
                   f"1-D or column array; got an array of shape ")

    note, tree_data, tree_fn = [], [], None
    if search == "tree":
        search, note, tree_data, tree_fn = _tree_parts(partition, options, fn)

    parts = [
        f"# generated by empc {EMPC_GENERATOR_VERSION} \u2014 do not edit",
        _docstring(partition, options, names, inputs, M, search, note),
        "",
        "@IMPORTS@",
        "",
        f"__all__ = ({fn!r}, 'PROBLEM', 'PARAMETERS', 'INPUTS', 'N_PARAMETERS', 'N_INPUTS', 'N_REGIONS',",
        "           'TIEBREAK', 'TOL', 'SEARCH', 'SOURCE_SHA256', 'EMPC_VERSION')",
        "",
        f"PROBLEM = {fn!r}",
        f"PARAMETERS = {names!r}",
        f"INPUTS = {inputs!r}",
        f"N_PARAMETERS = {p}",
        f"N_INPUTS = {nu}",
        f"N_REGIONS = {M}",
        f"TIEBREAK = {options.tiebreak!r}",
        f"TOL = {_num(tol)}",
        f"SEARCH = {search!r}",
        f"SOURCE_SHA256 = {str(options.source_sha256 or '')!r}",
        f"EMPC_VERSION = {version_lit}",
        "",
        f"_SHAPE_ERROR = {shape_error!r}",
        "",
        "# Region i is {x : _H[k] @ x <= _h[k] for _OFFSETS[i] <= k < _OFFSETS[i + 1]}.",
        _array("_H", H_blocks, (R, p)),
        _array("_h", h_blocks, (R,)),
        _array("_OFFSETS", [_wrapped([str(o) for o in offsets], "    ")], (M + 1,), dtype="np.intp"),
        "_STARTS = _OFFSETS[:-1]",
        "",
        "# Region i's law: u = _F[i] @ x + _G[i]. Laws equal within 1e-9 of the size of u over the parameter",
        "# box are written as the first such region's, in every search.",
        _per_region("_F", [data[k][2] for k in rep], (M, nu, p)),
        _per_region("_G", [data[k][3] for k in rep], (M, nu)),
    ]
    if obj:
        parts += [
            "",
            "# Region i's cost: J_i(x) = x @ _GAMMA[i] @ x + _ALPHA[i] @ x + _BETA[i].",
            _per_region("_GAMMA", [d[4] for d in data], (M, p, p)),
            _per_region("_ALPHA", [d[5] for d in data], (M, p)),
            _per_region("_BETA", [d[6] for d in data], (M,)),
        ]
    parts += ["", "_array = np.array", _LAW]
    if tree_fn is None:
        parts += [_AS_THETA, _FUNCTIONS[search, obj].format(fn=fn)]
    else:
        parts += tree_data + [_AS_THETA, _FUNCTIONS["vectorized", obj].format(fn="_vectorized"), tree_fn]
    text = "\n".join(parts)
    head, body = text.split("@IMPORTS@", 1)  # the first one is ours: the docstring is sanitised
    # math is imported only when the data holds an inf or NaN literal.
    imports = "import math\n\nimport numpy as np" if re.search(r"\bmath\.", body) else "import numpy as np"
    text = head + imports + body
    text = re.sub(r"\n{3,}", "\n\n\n", text).rstrip("\n") + "\n"
    return text
