"""Render a :class:`~empc_cli.partition.Partition` as a C99 header and source file.

The pair ``<fn>.h`` / ``<fn>.c`` defines one function with the contract of the
Python evaluator::

    int fn(const double theta[FN_NP], double u[FN_NU]);   /* float with precision=float */

It writes u = F_i θ + g_i of the selected region i and returns i, or fills u
with NAN and returns -1 when no region contains θ. The region is chosen as by
the ``python`` exporter (and :meth:`Partition.select`):

* ``first-region`` — Algorithm 1: the first region, in partition order, that
  contains θ;
* ``obj`` — Algorithm 2: of all containing regions, the one of least cost
  J_i(θ) = θ'γ_iθ + α_i'θ + β_i, ties to the lower index.

Region i contains θ when every row k of it satisfies ``H_k θ − h_k ≤ TOL``,
written with the same operations as the Python module (``H @ θ − h <= tol``):
the dot product, then the subtraction, then the comparison, so a NaN fails it.
The rows of all regions are one flat table ``rows[k] = (H_k, h_k)``, region i
owning ``rows[offsets[i] .. offsets[i+1]-1]``; the scan leaves a region at its
first violated row. ``sequential`` and ``vectorized`` search (the Python
module's choice) are the same loop in C, so both give the same bytes.

The evaluation uses additions, multiplications and comparisons only: no
division, no allocation, no writable globals (every table is ``static const``),
no library call (``<math.h>`` is included for ``NAN`` and ``INFINITY`` only).

Safety
------
User text (parameter, input and problem names, units, the source, the hash)
reaches comments only through :func:`sanitize` (``[A-Za-z0-9_.\\-/ ]``, so no
``*/``, no backslash-newline, no trigraph) and string literals only through
:func:`c_string` (printable ASCII except ``"``, ``\\`` and ``?``; every other
byte of the UTF-8 text as a three-digit octal escape). The problem name becomes
the function name, the file names and the macro prefix through
:func:`c_identifier`, which maps any text to a plain C identifier that is not a
C or C++ keyword and not a name the C99 standard headers reserve.

Determinism
-----------
Floats are written with ``repr(float(x))`` (the shortest text that reads back
as the same double; with precision=float, the exact decimal value of the
float32 followed by ``f``). The layout is fixed and nothing depends on time,
paths or dict order: the same partition and options give the same bytes.
"""

from __future__ import annotations

import math
import re
import warnings

import numpy as np

from empc_cli import __version__ as EMPC_GENERATOR_VERSION
from empc_cli.errors import PluginError
from empc_cli.partition import region_arrays

TIEBREAKS = ("first-region", "obj")
#: ``sequential`` and ``vectorized`` are the same scan in C; ``tree`` walks a
#: binary search tree (:mod:`empc_cli.searchtree`) and falls back to the scan.
SEARCHES = ("sequential", "vectorized", "tree")
#: Leaf kinds of the C tree tables.
LEAF_NAN, LEAF_LAW, LEAF_CHECK, LEAF_LIST, LEAF_SCAN = range(5)
PRECISIONS = ("double", "float")
DEFAULT_PRECISION = "double"

#: Words the function name must not be (it becomes an external C symbol that C
#: and C++ code include): C99/C11/C23 and C++ keywords, and identifiers the C99
#: standard headers define as functions or macros (a law called ``exp`` or
#: ``NAN`` would not compile next to ``<math.h>``). A clash gets a ``_`` appended.
RESERVED = frozenset("""
auto break case char const continue default do double else enum extern float for goto if inline int long
register restrict return short signed sizeof static struct switch typedef union unsigned void volatile while
_Bool _Complex _Imaginary _Alignas _Alignof _Atomic _Generic _Noreturn _Static_assert _Thread_local
bool true false alignas alignof constexpr nullptr static_assert thread_local typeof typeof_unqual
and and_eq asm bitand bitor catch char8_t char16_t char32_t class compl concept consteval constinit
const_cast co_await co_return co_yield decltype delete dynamic_cast explicit export friend mutable namespace
new noexcept not not_eq operator or or_eq private protected public reinterpret_cast requires static_cast
template this throw try typeid typename using virtual wchar_t xor xor_eq
main NULL EOF NAN INFINITY HUGE_VAL HUGE_VALF HUGE_VALL FP_NAN FP_INFINITE FP_ZERO FP_SUBNORMAL FP_NORMAL
FP_FAST_FMA FP_FAST_FMAF FP_FAST_FMAL FP_ILOGB0 FP_ILOGBNAN MATH_ERRNO MATH_ERREXCEPT math_errhandling
float_t double_t fpclassify isfinite isinf isnan isnormal signbit isgreater isgreaterequal isless
islessequal islessgreater isunordered errno assert offsetof size_t ptrdiff_t wchar_t
abort abs atexit atof atoi atol atoll bsearch calloc div exit free getenv labs ldiv llabs lldiv malloc
qsort rand realloc srand strtod strtof strtol strtold strtoll strtoul strtoull system
memchr memcmp memcpy memmove memset strcat strchr strcmp strcpy strlen strncat strncmp strncpy strrchr
strstr strtok printf fprintf sprintf snprintf puts putchar getchar fopen fclose fread fwrite
""".split()) | frozenset(
    base + suffix
    for base in """acos asin atan atan2 cos sin tan acosh asinh atanh cosh sinh tanh exp exp2 expm1 frexp ilogb
    ldexp log log10 log1p log2 logb modf scalbn scalbln cbrt fabs hypot pow sqrt erf erfc lgamma tgamma ceil
    floor nearbyint rint lrint llrint round lround llround trunc fmod remainder remquo copysign nan nextafter
    nexttoward fdim fmax fmin fma""".split()
    for suffix in ("", "f", "l")
)

_WIDTH = 100
_UNSAFE = re.compile(r"[^A-Za-z0-9_.\-/ ]")
_NOT_IDENT = re.compile(r"[^A-Za-z0-9_]")


def sanitize(text) -> str:
    """``text`` with every character outside ``[A-Za-z0-9_.\\-/ ]`` removed (for comments)."""
    return _UNSAFE.sub("", str(text))


def c_identifier(name) -> str:
    """A C identifier for ``name``: itself when it already is a safe one, else a deterministic repair.

    Every character outside ``[A-Za-z0-9_]`` becomes ``_``; leading underscores
    are dropped (file-scope names starting with ``_`` are reserved); a leading
    digit gets the prefix ``empc_``; empty text becomes ``empc_law``; a word of
    :data:`RESERVED` gets ``_`` appended.
    """
    ident = _NOT_IDENT.sub("_", str(name)).lstrip("_")
    if not ident:
        ident = "empc_law"
    elif ident[0].isdigit():
        ident = "empc_" + ident
    if ident in RESERVED:
        ident += "_"
    return ident


def c_string(text) -> str:
    """``text`` as a C string literal that contains exactly its UTF-8 bytes and nothing executable.

    A NUL character cannot be part of a C string: :class:`ValueError`.
    """
    if "\x00" in str(text):
        raise ValueError(f"c exporter: {str(text)!r} contains a NUL character, which a C string cannot hold")
    out = []
    for byte in str(text).encode("utf-8", "surrogatepass"):
        ch = chr(byte)
        if 0x20 <= byte < 0x7F and ch not in '"\\?':
            out.append(ch)
        else:
            out.append(f"\\{byte:03o}")
    return '"' + "".join(out) + '"'


class _Numbers:
    """Float literals of one precision."""

    def __init__(self, precision: str):
        self.single = precision == "float"
        self.ctype = "float" if self.single else "double"

    def __call__(self, x) -> str:
        x = float(x)
        if self.single:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)   # overflow to inf is reported as inf below
                x = float(np.float32(x))
        if math.isnan(x):
            return "NAN"
        if math.isinf(x):
            return "INFINITY" if x > 0 else "-INFINITY"
        text = repr(x)
        return text + "f" if self.single else text


def _row_order(H, h, lb, ub) -> list:
    """Row indices of one region, most selective first: ascending margin at the box centre.

    The margin of row k is (h_k − H_k c) / Σ_j |H_kj| w_j for the box centre c and
    half-widths w: −1 or less means the row cuts off the whole box, 1 or more none
    of it. Sums are ``math.fsum`` (exactly rounded), so the order, and the bytes,
    do not depend on the BLAS; ties keep the partition's order.
    """
    n = H.shape[0]
    if lb.shape != (H.shape[1],) or ub.shape != lb.shape or not (np.all(np.isfinite(lb)) and np.all(np.isfinite(ub))):
        return list(range(n))
    c = [0.5 * (a + b) for a, b in zip(lb.tolist(), ub.tolist())]
    w = [0.5 * (b - a) for a, b in zip(lb.tolist(), ub.tolist())]
    keys = []
    for k in range(n):
        row = H[k].tolist()
        slack = math.fsum([float(h[k])] + [-a * b for a, b in zip(row, c)])
        spread = math.fsum(abs(a) * b for a, b in zip(row, w))
        if math.isnan(slack) or math.isnan(spread):
            key = math.inf
        elif spread > 0 and math.isfinite(spread) and math.isfinite(slack):
            key = slack / spread
        else:
            key = math.copysign(math.inf, slack) if slack else 0.0
        keys.append((key, k))
    return [k for _key, k in sorted(keys)]


def _wrap(tokens, indent: str) -> list:
    """``tokens`` each followed by a comma, packed into lines of a fixed width; a token is never split."""
    lines, line = [], ""
    for token in tokens:
        if line and len(line) + len(token) + 2 > _WIDTH:
            lines.append(line)
            line = ""
        line = f"{line} {token}," if line else f"{indent}{token},"
    if line:
        lines.append(line)
    return lines


def _brace_rows(rows, num, indent: str) -> list:
    """Rows of numbers as ``{a, b, c},`` lines (wrapped when long)."""
    lines = []
    for r in rows:
        inner = ", ".join(num(v) for v in r)
        line = f"{indent}{{{inner}}},"
        if len(line) <= _WIDTH:
            lines.append(line)
        else:
            lines.append(f"{indent}{{")
            lines.extend(_wrap([num(v) for v in r], indent + "    "))
            lines.append(f"{indent}}},")
    return lines


def _dot(coef: str, vec: str, n: int, indent: str) -> str:
    """``coef[0] * vec[0] + coef[1] * vec[1] + ...`` (left to right), broken between terms after ``indent``."""
    lines, line = [], ""
    for j in range(n):
        term = f"{coef}[{j}] * {vec}[{j}]"
        if line and len(indent) + len(line) + len(term) + 3 > _WIDTH:
            lines.append(line + " +")
            line = term
        else:
            line = f"{line} + {term}" if line else term
    lines.append(line)
    return ("\n" + indent).join(lines)


_MIT = """\
This file was generated by empc from your problem file; the generated code is
yours. You may use it under the MIT licence:

Permission is hereby granted, free of charge, to any person obtaining a copy
of this software and associated documentation files (the "Software"), to deal
in the Software without restriction, including without limitation the rights
to use, copy, modify, merge, publish, distribute, sublicense, and/or sell
copies of the Software, and to permit persons to whom the Software is
furnished to do so, subject to the following conditions: The above copyright
notice and this permission notice shall be included in all copies or
substantial portions of the Software.

THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND, EXPRESS OR
IMPLIED, INCLUDING BUT NOT LIMITED TO THE WARRANTIES OF MERCHANTABILITY,
FITNESS FOR A PARTICULAR PURPOSE AND NONINFRINGEMENT. IN NO EVENT SHALL THE
AUTHORS OR COPYRIGHT HOLDERS BE LIABLE FOR ANY CLAIM, DAMAGES OR OTHER
LIABILITY, WHETHER IN AN ACTION OF CONTRACT, TORT OR OTHERWISE, ARISING FROM,
OUT OF OR IN CONNECTION WITH THE SOFTWARE OR THE USE OR OTHER DEALINGS IN THE
SOFTWARE."""


def _comment(lines) -> list:
    """A ``/* ... */`` block; every line must already be safe (sanitised or fixed text)."""
    out = ["/*"]
    for line in lines:
        assert "*/" not in line and "\\" not in line and "??" not in line
        out.append(f" * {line}".rstrip())
    out.append(" */")
    return out


def _listing(label, seq, units, lb=None, ub=None) -> list:
    rows = []
    width = min(max((len(sanitize(n)) for n in seq), default=0), 24)
    for j, n in enumerate(seq):
        shown = sanitize(n)
        text = f"  {label}[{j}]  {shown.ljust(width)}"
        if lb is not None and j < lb.size and j < ub.size:
            text += f"  in [{repr(float(lb[j]))}, {repr(float(ub[j]))}]"
        unit = units.get(n)
        if unit is not None and sanitize(unit).strip():
            text += f"  [{sanitize(unit).strip()}]"
        if shown != n:
            text += "  (name shown sanitised; exact name in the names array)"
        rows.append(text.rstrip())
    return rows


def render(partition, options) -> dict:
    """``{"<fn>.h": text, "<fn>.c": text}`` for ``partition`` under ``options``."""
    fn = c_identifier(options.name)
    up = fn.upper()
    if options.tiebreak not in TIEBREAKS:
        raise ValueError(f"c exporter: unknown tiebreak {options.tiebreak!r} (supports: {', '.join(TIEBREAKS)})")
    tol = float(options.tolerance)
    if not math.isfinite(tol):
        raise ValueError(f"c exporter: tolerance must be a finite number, got {options.tolerance!r}")
    extra = getattr(options, "extra", None) or {}
    search = extra.get("search") or "tree"
    if search not in SEARCHES:
        raise PluginError(f"exporter 'c' does not offer --search {search} (it offers: {', '.join(SEARCHES)})")
    precision = extra.get("precision") or DEFAULT_PRECISION
    if precision not in PRECISIONS:
        raise ValueError(f"c exporter: unknown precision {precision!r} (supports: {', '.join(PRECISIONS)})")
    names = tuple(str(n) for n in partition.parameter_names)
    inputs = tuple(str(n) for n in partition.input_names)
    p, nu = len(names), len(inputs)
    if p == 0 or nu == 0:
        raise ValueError(f"c exporter: a C law needs at least one parameter and one input "
                         f"(got {p} parameters, {nu} inputs)")
    data = region_arrays(partition, "c exporter")
    M = len(data)
    obj = options.tiebreak == "obj"
    num = _Numbers(precision)
    real = num.ctype

    # A region without rows is all of R^p; like the Python module it gets the row
    # 0'θ ≤ +inf, so a θ holding a NaN or an infinity is in no region.
    data = [(np.zeros((1, p)), np.array([math.inf]), *rest) if H.shape[0] == 0 else (H, h, *rest)
            for H, h, *rest in data]
    lb = np.asarray(partition.theta_lb, dtype=float).reshape(-1)
    ub = np.asarray(partition.theta_ub, dtype=float).reshape(-1)
    # Row table: rows 0 .. M-1 hold each region's most selective row (a compact
    # block the scan reads for every region), then each region's other rows.
    orders = [_row_order(H, h, lb, ub) for H, h, *_rest in data]
    first = [np.append(d[0][o[0]], d[1][o[0]]) for d, o in zip(data, orders)]
    others = [[np.append(d[0][k], d[1][k]) for k in o[1:]] for d, o in zip(data, orders)]
    offsets = [M]
    for rest in others:
        offsets.append(offsets[-1] + len(rest))
    R = offsets[-1]
    # A linear cost (every γ_i = 0, e.g. 1/∞-norm problems) needs no quadratic term.
    quadratic = obj and any(np.any(d[4] != 0) for d in data)
    tree, search_note = None, []
    if search == "tree" and M:
        from empc_cli.searchtree import TreeUnavailable, build

        try:
            tree = build(partition, options.tiebreak, tol)
        except TreeUnavailable as exc:
            search_note = [f"tree requested but not built ({sanitize(str(exc)).strip()}); the region scan is used"]
        else:
            st = tree.stats
            search_note = [f"binary search tree: {st['nodes']} nodes, {st['leaves']} leaves, depth {st['depth']},",
                           "then a containment check at the leaf (the region scan where the leaf is unresolved)"]
    elif search == "tree":
        search_note = ["no regions: theta is never inside"]

    meta = partition.metadata or {}
    units = meta.get("units") or {}
    if not isinstance(units, dict):
        units = {}
    source = sanitize(meta.get("source") or "").strip() or "(unknown)"
    sha = str(options.source_sha256 or "")
    version = meta.get("empc_version")
    version = "" if version is None else str(version)

    if obj:
        rule = ["Tiebreak obj (Algorithm 2): of all regions containing theta, the one of",
                "least cost J_i = theta' gamma_i theta + alpha_i' theta + beta_i; ties go",
                "to the lower region index."]
    else:
        rule = ["Tiebreak first-region (Algorithm 1): the first region, in partition",
                "order, that contains theta."]
    about = [
        f"{fn}.h - explicit MPC law {fn}, generated by empc {sanitize(EMPC_GENERATOR_VERSION)}. Do not edit.",
        "",
        *_MIT.splitlines(),
        "",
        f"int {fn}(const {real} theta[{up}_NP], {real} u[{up}_NU]);",
        "",
        "writes the inputs u = F_i theta + g_i of the region R_i = {theta : H_i theta <= h_i}",
        "selected below and returns i; when no region contains theta it fills u with NAN",
        "and returns -1 (the MPC problem is infeasible there). Region i contains theta",
        f"when every row satisfies H_k theta - h_k <= {up}_TOL.",
        *rule,
        *(["The search walks a binary search tree over hyperplanes to a leaf; the leaf",
            "checks that its region contains theta, or resolves its few candidates by the",
            "rule above, or hands theta to the region scan (near the feasible set's boundary)."]
          if tree is not None else
          ["The search scans the regions in order, leaving a region at its first violated",
           "row."]),
        "Evaluation is division-free; no allocation, no writable state: the function",
        "is reentrant and safe to call from several threads.",
        "",
        "Parameters theta, in this order:",
        *_listing("theta", names, units, lb, ub),
        "",
        "Inputs u, in this order:",
        *_listing("u", inputs, units),
        "",
        f"Precision:  {real}",
        f"Tiebreak:   {options.tiebreak}",
        f"Tolerance:  {repr(tol)}",
        f"Search:     {'tree' if tree is not None else 'sequential'}",
        *(f"            {line}" for line in search_note),
        f"Regions:    {M} ({R} inequality rows)",
        f"Source:     {source}",
        f"SHA-256:    {sanitize(sha).strip() or '(unknown)'}",
        f"Solved by:  empc {sanitize(version).strip() or '(unknown)'}",
        "",
        f"Build:      cc -std=c99 -O2 -c {fn}.c   (C99; needs no library)",
    ]

    guard = f"EMPC_{up}_H"
    header = [
        *_comment(about),
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        "#ifdef __cplusplus",
        'extern "C" {',
        "#endif",
        "",
        f"#define {up}_NP {p}                 /* number of parameters theta */",
        f"#define {up}_NU {nu}                 /* number of inputs u */",
        f"#define {up}_N_REGIONS {M}",
        f"#define {up}_TOL {num(tol)}          /* containment tolerance */",
        f"#define {up}_REAL {real}",
        f"#define {up}_TIEBREAK {c_string(options.tiebreak)}",
        f"#define {up}_SOURCE_SHA256 {c_string(sha)}",
        f"#define {up}_EMPC_VERSION {c_string(version)}",
        "",
        "/* Parameter and input names, exactly as in the problem file. */",
        f"static const char *const {fn}_parameter_names[{up}_NP] = {{",
        *_wrap([c_string(n) for n in names], "    "),
        "};",
        f"static const char *const {fn}_input_names[{up}_NU] = {{",
        *_wrap([c_string(n) for n in inputs], "    "),
        "};",
        "",
        f"/* u = law(theta): returns the region index, or -1 (u all NAN) outside every region. */",
        f"int {fn}(const {real} theta[{up}_NP], {real} u[{up}_NU]);",
        "",
        "#ifdef __cplusplus",
        "}",
        "#endif",
        "",
        f"#endif /* {guard} */",
    ]
    # Align the trailing comments of the #defines (cosmetic, deterministic).
    header = [_align_define(line) for line in header]

    src = [
        *_comment([f"{fn}.c - explicit MPC law {fn}, generated by empc {sanitize(EMPC_GENERATOR_VERSION)}. "
                   "Do not edit.", f"See {fn}.h for the contract and the licence (MIT)."]),
        "#include <math.h>   /* NAN, INFINITY only */",
        "",
        f'#include "{fn}.h"',
        "",
    ]
    if M:
        src += [
            "/* Inequality rows rows[k] = (H_k, h_k) of all regions. Region i owns row i (its",
            " * most selective row: the one with the least margin at the centre of the box)",
            " * and rows offsets[i] .. offsets[i + 1] - 1; it contains theta when each of them",
            f" * has H_k theta - h_k <= {up}_TOL. The order of a region's rows does not change",
            " * the result, only how soon the scan leaves the region. */",
            f"static const int {fn}_offsets[{up}_N_REGIONS + 1] = {{",
            *_wrap([str(o) for o in offsets], "    "),
            "};",
            "",
            f"static const {real} {fn}_rows[{R}][{up}_NP + 1] = {{",
            "    /* rows 0 .. N_REGIONS - 1: the first row of each region */",
        ]
        src += _brace_rows(first, num, "    ")
        for i, rest in enumerate(others):
            if rest:
                src.append(f"    /* region {i} */")
                src += _brace_rows(rest, num, "    ")
        src += ["};", ""]
    if M:
        src += [
            "/* Region i's law: u[j] = F[i][j] . theta + g[i][j]. */",
            f"static const {real} {fn}_F[{up}_N_REGIONS][{up}_NU][{up}_NP] = {{",
        ]
        for i, (_H, _h, F, *_rest) in enumerate(data):
            src.append(f"    {{   /* region {i} */")
            src += _brace_rows(F, num, "        ")
            src.append("    },")
        src += ["};", "", f"static const {real} {fn}_g[{up}_N_REGIONS][{up}_NU] = {{"]
        src += _brace_rows([d[3] for d in data], num, "    ")
        src += ["};", ""]
    if M and obj:
        src.append("/* Region i's cost: J_i = (theta' gamma[i]) theta + alpha[i] . theta + beta[i]"
                   + ("." if quadratic else "; every gamma_i is 0 here."))
        src.append(" */")
        if quadratic:
            src.append(f"static const {real} {fn}_gamma[{up}_N_REGIONS][{up}_NP][{up}_NP] = {{")
            for i, d in enumerate(data):
                src.append(f"    {{   /* region {i} */")
                src += _brace_rows(d[4], num, "        ")
                src.append("    },")
            src += ["};", ""]
        src.append(f"static const {real} {fn}_alpha[{up}_N_REGIONS][{up}_NP] = {{")
        src += _brace_rows([d[5] for d in data], num, "    ")
        src += ["};", "", f"static const {real} {fn}_beta[{up}_N_REGIONS] = {{"]
        src += _wrap([num(d[6]) for d in data], "    ")
        src += ["};", ""]

    if tree is not None:
        src += _tree_tables(tree, fn, up, real, num, p)
    src += _functions(fn, up, real, p, M, obj, quadratic, tree)
    files = {f"{fn}.h": "\n".join(header).rstrip("\n") + "\n", f"{fn}.c": "\n".join(src).rstrip("\n") + "\n"}
    for text in files.values():
        text.encode("ascii")   # the generated C is plain ASCII (names are escaped)
    return files


def _align_define(line: str) -> str:
    if line.startswith("#define ") and "/*" in line:
        code, comment = line.split("/*", 1)
        return f"{code.rstrip():<44}/*{comment}"
    return line


def _tree_tables(tree, fn, up, real, num, p) -> list:
    """``static const`` tables of the search tree: nodes, leaves, candidate lists, root box."""
    nodes = [(tree.planes[k], left, right) for k, left, right in tree.nodes]
    kinds, regions, offsets, cands = [], [], [0], []
    for lf in tree.leaves:
        members = ()
        if lf.kind == "nan":
            kind = LEAF_NAN
        elif lf.kind == "vec":
            kind = LEAF_SCAN
        elif lf.kind == "law" and not lf.checks:
            kind = LEAF_LAW
        elif lf.kind == "law":
            kind, members = LEAF_CHECK, tuple(i for i, _rows in lf.checks[1])
        else:
            kind, members = LEAF_LIST, tuple(i for i, _rows in lf.cands)
        kinds.append(kind)
        regions.append(int(lf.region) if kind == LEAF_LAW else -1)
        cands.extend(int(i) for i in members)
        offsets.append(len(cands))
    n_nodes, n_leaves = max(len(nodes), 1), len(kinds)
    out = [
        f"/* Search tree: node k sends theta to child[k][0] when a[k] . theta <= b[k], else to",
        " * child[k][1]; a child c >= 0 is a node, c < 0 is leaf -c-1. Leaf kinds: 0 no region",
        " * (NAN), 1 the law of leaf_region (its region holds the whole cell), 2 the first",
        " * candidate that contains theta (all share one law), 3 the tiebreak among the",
        " * candidates that contain theta, 4 the region scan. Kinds 2 and 3 fall back to the",
        " * scan when no candidate contains theta. Candidates of leaf l are",
        " * leaf_cands[leaf_offsets[l] .. leaf_offsets[l + 1] - 1], in partition order. */",
        f"#define {up}_TREE_ROOT {int(tree.root)}",
        f"#define {up}_TREE_OUTSIDE_NAN {1 if tree.outside_nan else 0}",
        f"static const {real} {fn}_tree_lo[{up}_NP] = {{",
        *_wrap([num(v) for v in tree.lo], "    "),
        "};",
        f"static const {real} {fn}_tree_hi[{up}_NP] = {{",
        *_wrap([num(v) for v in tree.hi], "    "),
        "};",
        f"static const {real} {fn}_tree_a[{n_nodes}][{up}_NP] = {{",
        *(_brace_rows([a for a, _b in (pl for pl, _l, _r in nodes)], num, "    ") if nodes
          else ["    {" + ", ".join(["0"] * p) + "}"]),
        "};",
        f"static const {real} {fn}_tree_b[{n_nodes}] = {{",
        *_wrap([num(b) for (_a, b), _l, _r in nodes] or ["0"], "    "),
        "};",
        f"static const int {fn}_tree_child[{n_nodes}][2] = {{",
        *_wrap([f"{{{int(left)}, {int(right)}}}" for _pl, left, right in nodes] or ["{0, 0}"], "    "),
        "};",
        f"static const unsigned char {fn}_leaf_kind[{n_leaves}] = {{",
        *_wrap([str(k) for k in kinds], "    "),
        "};",
        f"static const int {fn}_leaf_region[{n_leaves}] = {{",
        *_wrap([str(r) for r in regions], "    "),
        "};",
        f"static const int {fn}_leaf_offsets[{n_leaves + 1}] = {{",
        *_wrap([str(o) for o in offsets], "    "),
        "};",
        f"static const int {fn}_leaf_cands[{max(len(cands), 1)}] = {{",
        *_wrap([str(c) for c in cands] or ["0"], "    "),
        "};",
        "",
    ]
    return out


def _functions(fn, up, real, p, M, obj, quadratic, tree=None) -> list:
    """The static helpers and the public function."""
    zero = "0.0f" if real == "float" else "0.0"
    nan_fill = [
        f"    for (j = 0; j < {up}_NU; ++j) {{",
        "        u[j] = NAN;",
        "    }",
        "    return -1;",
    ]
    if not M:
        return [
            "/* The partition has no regions: theta is never inside. */",
            f"int {fn}(const {real} theta[{up}_NP], {real} u[{up}_NU])",
            "{",
            "    int j;",
            "    (void)theta;",
            *nan_fill,
            "}",
        ]
    indent = " " * 16
    out = [
        "/* 1 when H_k theta - h_k <= TOL for the row r = (H_k, h_k); a NaN fails. */",
        f"static int {fn}_row_ok(const {real} theta[{up}_NP], const {real} r[{up}_NP + 1])",
        "{",
        f"    return {_dot('r', 'theta', p, ' ' * 11)}",
        f"           - r[{up}_NP] <= {up}_TOL;",
        "}",
        "",
        "/* 1 when region i contains theta; leaves at the first violated row. */",
        f"static int {fn}_contains(const {real} theta[{up}_NP], int i)",
        "{",
        "    int k;",
        f"    if (!{fn}_row_ok(theta, {fn}_rows[i])) {{",
        "        return 0;",
        "    }",
        f"    for (k = {fn}_offsets[i]; k < {fn}_offsets[i + 1]; ++k) {{",
        f"        if (!{fn}_row_ok(theta, {fn}_rows[k])) {{",
        "            return 0;",
        "        }",
        "    }",
        "    return 1;",
        "}",
        "",
    ]
    if obj:
        linear = _dot("c", "theta", p, indent)
        if quadratic:
            body = [
                f"    const {real} (*G)[{up}_NP] = {fn}_gamma[i];",
                f"    {real} q = {zero};",
                "    int a, b;",
                f"    for (b = 0; b < {up}_NP; ++b) {{",
                f"        {real} v = {zero};",
                f"        for (a = 0; a < {up}_NP; ++a) {{",
                "            v += theta[a] * G[a][b];",
                "        }",
                "        q += v * theta[b];",
                "    }",
                f"    return q + ({linear}) + {fn}_beta[i];",
            ]
        else:
            body = [f"    return ({linear}) + {fn}_beta[i];"]
        out += [
            "/* J_i(theta) in the Python module's order: (theta' gamma_i) theta + alpha_i' theta + beta_i. */",
            f"static {real} {fn}_cost(const {real} theta[{up}_NP], int i)",
            "{",
            f"    const {real} *c = {fn}_alpha[i];",
            *body,
            "}",
            "",
        ]
    out += [
        "/* u = F_i theta + g_i. */",
        f"static void {fn}_law(const {real} theta[{up}_NP], int i, {real} u[{up}_NU])",
        "{",
        "    int j;",
        f"    for (j = 0; j < {up}_NU; ++j) {{",
        f"        const {real} *f = {fn}_F[i][j];",
        f"        u[j] = {_dot('f', 'theta', p, indent)} + {fn}_g[i][j];",
        "    }",
        "}",
        "",
        f"{'static int ' + fn + '_scan' if tree is not None else 'int ' + fn}(const {real} theta[{up}_NP], {real} u[{up}_NU])",
        "{",
    ]
    if tree is not None:
        out.insert(len(out) - 2, "/* The region scan (the whole search without a tree). */")
    if obj:
        out += ["    int i, j;"]
        out += _least_cost(fn, real, zero, f"for (i = 0; i < {up}_N_REGIONS; ++i)", None, "    ")
    else:
        out += [
            "    int i, j;",
            f"    for (i = 0; i < {up}_N_REGIONS; ++i) {{",
            f"        if ({fn}_contains(theta, i)) {{",
            f"            {fn}_law(theta, i, u);",
            "            return i;",
            "        }",
            "    }",
        ]
    out += nan_fill
    out.append("}")
    if tree is not None:
        out += [""] + _tree_function(fn, up, real, p, obj, nan_fill)
    return out


def _least_cost(fn, real, zero, loop: str, region, ind: str) -> list:
    """The ``obj`` tiebreak over the regions ``loop`` visits (``region``: the index expression, else ``i``):
    the least-cost containing region, ties to the first; its law is written and returned."""
    body = [f"{ind}    const int i = {region};"] if region is not None else []
    return [
        f"{ind}int best = -1;",
        f"{ind}{real} best_cost = {zero};",
        f"{ind}{loop} {{",
        *body,
        f"{ind}    if ({fn}_contains(theta, i)) {{",
        f"{ind}        const {real} cost = {fn}_cost(theta, i);",
        f"{ind}        if (best < 0 || cost < best_cost) {{",
        f"{ind}            best = i;",
        f"{ind}            best_cost = cost;",
        f"{ind}        }}",
        f"{ind}    }}",
        f"{ind}}}",
        f"{ind}if (best >= 0) {{",
        f"{ind}    {fn}_law(theta, best, u);",
        f"{ind}    return best;",
        f"{ind}}}",
    ]


def _tree_function(fn, up, real, p, obj, nan_fill) -> list:
    """The public function: root box, walk to a leaf, resolve the leaf (the scan as fallback)."""
    zero = "0.0f" if real == "float" else "0.0"
    out = [
        "/* The public function: the search tree, then the leaf's check. */",
        f"int {fn}(const {real} theta[{up}_NP], {real} u[{up}_NU])",
        "{",
        "    int c, j, l, k;",
        f"    for (j = 0; j < {up}_NP; ++j) {{",
        f"        if (!(theta[j] >= {fn}_tree_lo[j] && theta[j] <= {fn}_tree_hi[j])) {{",
        f"#if {up}_TREE_OUTSIDE_NAN",
        f"            for (j = 0; j < {up}_NU; ++j) {{",
        "                u[j] = NAN;",
        "            }",
        "            return -1;",
        "#else",
        f"            return {fn}_scan(theta, u);",
        "#endif",
        "        }",
        "    }",
        f"    c = {up}_TREE_ROOT;",
        "    while (c >= 0) {",
        f"        const {real} *a = {fn}_tree_a[c];",
        f"        c = {_dot('a', 'theta', p, ' ' * 12)} <= {fn}_tree_b[c]",
        f"            ? {fn}_tree_child[c][0] : {fn}_tree_child[c][1];",
        "    }",
        "    l = -c - 1;",
        f"    switch ({fn}_leaf_kind[l]) {{",
        f"    case {LEAF_NAN}:",
        *["    " + line for line in nan_fill],
        f"    case {LEAF_LAW}:",
        f"        {fn}_law(theta, {fn}_leaf_region[l], u);",
        f"        return {fn}_leaf_region[l];",
        f"    case {LEAF_CHECK}:",
        f"        for (k = {fn}_leaf_offsets[l]; k < {fn}_leaf_offsets[l + 1]; ++k) {{",
        f"            if ({fn}_contains(theta, {fn}_leaf_cands[k])) {{",
        f"                {fn}_law(theta, {fn}_leaf_cands[k], u);",
        f"                return {fn}_leaf_cands[k];",
        "            }",
        "        }",
        f"        return {fn}_scan(theta, u);",
        f"    case {LEAF_LIST}:",
    ]
    if obj:
        out += ["        {"]
        out += _least_cost(fn, real, zero, f"for (k = {fn}_leaf_offsets[l]; k < {fn}_leaf_offsets[l + 1]; ++k)",
                           f"{fn}_leaf_cands[k]", " " * 12)
        out += ["        }"]
    else:
        out += [
            f"        for (k = {fn}_leaf_offsets[l]; k < {fn}_leaf_offsets[l + 1]; ++k) {{",
            f"            if ({fn}_contains(theta, {fn}_leaf_cands[k])) {{",
            f"                {fn}_law(theta, {fn}_leaf_cands[k], u);",
            f"                return {fn}_leaf_cands[k];",
            "            }",
            "        }",
        ]
    out += [
        f"        return {fn}_scan(theta, u);",
        "    default:",
        f"        return {fn}_scan(theta, u);",
        "    }",
        "}",
    ]
    return out
