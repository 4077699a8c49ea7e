"""Python rendering of the search tree (:mod:`empc_cli.searchtree` builds it).

:func:`render_inline` writes the tree as nested ``if``/``else`` over scalar
locals; :func:`table_data` flattens it into node tables for large trees.

Leaves, in the straight-line code:

* ``nan`` — all NaN (``_NAN.copy()``);
* ``law`` — covered (its candidates cover the cell): the law, after the
  leaf's outer facets (``guard``, compared exactly: ``a'x <= b``) when it has
  any; not covered: the law when one candidate's remaining rows hold (within
  TOL);
* ``list`` — overlapping regions: the sequential search over its candidates
  (their remaining rows); regions that do not overlap: no test of its own;
* ``vec`` — no test of its own;

and where a leaf's own test fails, ``_pick`` over the leaf's ``fallback``
(its candidates, then its fringe: the only regions that can contain x there)
applies the tiebreak among those containing x — the first one when regions do
not overlap — all NaN when none does; or, when the fringe is too long to
list, the vectorized search. A law is written into ``_empty(nu)`` entry by
entry for a few inputs (``_array`` beyond); either sums each entry left to
right as ``_law`` does.
"""

from __future__ import annotations

import math

import numpy as np

from empc_cli.searchtree import LAW_RTOL, Leaf, Tree, TreeUnavailable, build

__all__ = ["LAW_RTOL", "Leaf", "Tree", "TreeUnavailable", "build", "render_inline", "table_data"]

#: An uncovered law leaf writes its candidates' rows inline up to this many (the first candidate's beyond).
INLINE_ROWS = 48


# ------------------------------------------------------------------ codegen
def _f(x) -> str:
    x = float(x)
    if not math.isfinite(x):
        raise TreeUnavailable("a non-finite number in the tree")
    return repr(x)


def _lin(coefs, const=None, skip_zero=False) -> str:
    """``c0*t0 + c1*t1 + ... + const`` evaluated left to right (``x - c*t`` is ``x + (-c)*t`` exactly)."""
    out = []
    for j, c in enumerate(coefs):
        c = float(c)
        if skip_zero and c == 0.0:
            continue
        if c == 1.0:
            term, neg = f"t{j}", False
        elif c == -1.0:
            term, neg = f"t{j}", True
        else:
            term, neg = f"{_f(abs(c))}*t{j}", math.copysign(1.0, c) < 0
        if not out:
            out.append(("-" if neg else "") + term)
        else:
            out.append((" - " if neg else " + ") + term)
    if const is not None:
        c = float(const)
        if not out:
            out.append(_f(c))
        else:
            out.append((" - " if math.copysign(1.0, c) < 0 else " + ") + _f(abs(c)))
    return "".join(out) if out else "0.0"


#: Laws with at most this many inputs are written into ``_empty(nu)`` element by element (faster than ``_array``).
EMPTY_INPUTS = 4


def _law_expr(F, g) -> str:
    rows = [_lin(F[k], g[k]) for k in range(len(g))]
    return "_array((" + ", ".join(rows) + ("," if len(rows) == 1 else "") + "))"


def _law_return(F, g, ind) -> list:
    """Lines that return u = F x + g (each entry summed left to right, as ``_law`` does)."""
    nu = len(g)
    if nu == 0 or nu > EMPTY_INPUTS:
        return [f"{ind}return {_law_expr(F, g)}"]
    return ([f"{ind}u = _empty({nu})"] + [f"{ind}u[{k}] = {_lin(F[k], g[k])}" for k in range(nu)]
            + [f"{ind}return u"])


def _cost_expr(gamma, alpha, beta) -> str:
    text = _lin(alpha, beta)
    p = len(alpha)
    for j in range(p):
        for k in range(p):
            c = float(gamma[j, k])
            if c != 0.0:
                text += (" - " if c < 0 else " + ") + f"{_f(abs(c))}*t{j}*t{k}"
    return text


def _contain(H, h, rows) -> str:
    return " and ".join(f"{_lin(H[r], -h[r], skip_zero=True)} <= TOL" for r in rows) or "True"


def _plane(a, b) -> str:
    return f"{_lin(a, skip_zero=True)} <= {_f(b)}"


_PICK_FIRST = '''
def _pick(fb, t):
    """Where a leaf's own test fails: the law of the first region that contains x (the tuple t) among
    fb = (the leaf's candidates, the regions within reach of its cell) - the only ones that can contain
    x there; they do not overlap. All NaN when none does; the vectorized search when the second list
    is None (too long to list).
    """
    for regions in fb:
        if regions is None:
            return _vectorized(t)
        for i in regions:
            if _IN[i](*t):
                return _U[i](*t)
    return np.full(N_INPUTS, np.nan)
'''

_PICK_TIEBREAK = '''
def _pick(fb, t):
    """Where a leaf's own test fails: the tiebreak among the regions that contain x (the tuple t) in
    fb = (the leaf's candidates, the regions within reach of its cell) - the only ones that can contain
    x there - the candidates first, each list in partition order. All NaN when none does; the
    vectorized search when the second list is None (too long to list).
    """
    for regions in fb:
        if regions is None:
            return _vectorized(t)
        hits = [i for i in regions if _IN[i](*t)]
        if hits:
            theta = _array(t, dtype=np.float64)
            i = hits[0]@COSTS@
            return _law(i, theta)
    return np.full(N_INPUTS, np.nan)
'''

_COSTS = '''
            if len(hits) > 1:
                costs = [theta @ _GAMMA[j] @ theta + _ALPHA[j] @ theta + _BETA[j] for j in hits]
                i = hits[int(np.argmin(costs))]'''


def render_inline(tree: Tree, partition, tiebreak, fn: str, indent="    ") -> list:
    """Lines of the body of ``fn`` after θ is unpacked into t0..t{p-1}: the tree as nested if/else;
    and the module-level helpers it uses."""
    R = partition.regions
    p = partition.n_theta
    targs = "(" + ", ".join(f"t{j}" for j in range(p)) + ("," if p == 1 else "") + ")"
    nan = "return _NAN.copy()"
    targs_call = ", ".join(f"t{j}" for j in range(p))
    used = set()
    lists = {}
    obj = tiebreak == "obj"
    continuous = bool(getattr(tree, "continuous", False))

    def rows_of(i):
        return np.asarray(R[i].H, float), np.asarray(R[i].h, float)

    def law(i, ind):
        return _law_return(np.asarray(R[i].F, float), np.asarray(R[i].g, float), ind)

    def fallback(lf: Leaf, tested=False):
        """The return where the leaf's own test fails (``tested``: it tested its candidates already)."""
        if not lf.fallback:
            return f"return _vectorized({targs})"
        core, rest = lf.fallback
        if tested:
            core = ()
            if rest == ():
                return nan
        used.update(core)
        used.update(rest or ())
        k = lists.setdefault((tuple(core), None if rest is None else tuple(rest)), len(lists))
        return f"return _pick(_FB[{k}], {targs})"

    def list_leaf(lf: Leaf, ind):
        """Overlapping regions: the sequential search over the candidates (their remaining rows), then _pick."""
        L = []
        if not obj:
            for i, rows_i in lf.cands:
                H, h = rows_of(i)
                L.append(f"{ind}if {_contain(H, h, rows_i)}:")
                L += law(i, ind + "    ")
            return L + [ind + fallback(lf, tested=True)]
        L.append(f"{ind}k = -1")
        L.append(f"{ind}c = 0.0")
        for n, (i, rows_i) in enumerate(lf.cands):
            r = R[i]
            H, h = rows_of(i)
            L.append(f"{ind}if {_contain(H, h, rows_i)}:")
            L.append(f"{ind}    cn = {_cost_expr(np.asarray(r.gamma, float), np.asarray(r.alpha, float), r.beta)}")
            L.append(f"{ind}    if k < 0 or cn < c:")
            L.append(f"{ind}        k = {n}")
            L.append(f"{ind}        c = cn")
        for n, (i, _rows) in enumerate(lf.cands):
            L.append(f"{ind}if k == {n}:")
            L += law(i, ind + "    ")
        return L + [ind + fallback(lf, tested=True)]

    def leaf(lf: Leaf, ind):
        if lf.kind == "nan":
            return [ind + nan]
        if lf.kind == "vec" or (lf.kind == "list" and continuous):
            return [ind + fallback(lf)]
        if lf.kind == "list":
            return list_leaf(lf, ind)
        # law leaf
        if lf.covered and not lf.guard:
            return law(lf.region, ind)
        tested = not lf.covered
        if lf.covered:
            cond = " and ".join(_plane(a, b) for a, b in lf.guard)
        else:
            cands = lf.checks[1] if lf.checks else ((lf.region, tuple(range(len(R[lf.region].h)))),)
            total, tests = 0, []
            for n, (i, rows_i) in enumerate(cands):
                total += len(rows_i)
                if n == 0 or total <= INLINE_ROWS:
                    H, h = rows_of(i)
                    tests.append(_contain(H, h, rows_i))
                else:
                    used.add(i)
                    tests.append(f"_IN[{i}]({targs_call})")
            cond = " or ".join(f"({t})" for t in tests) if len(tests) > 1 else tests[0]
        return [f"{ind}if {cond}:"] + law(lf.region, ind + "    ") + [ind + fallback(lf, tested)]

    def emit(c, ind):
        if c < 0:
            return leaf(tree.leaves[-c - 1], ind)
        k, left, right = tree.nodes[c]
        a, b = tree.planes[k]
        return [f"{ind}if {_plane(a, b)}:"] + emit(left, ind + "    ") + emit(right, ind)

    body = emit(tree.root, indent)
    helpers = ["# The tree's results: a new array per call (_NAN.copy() is all NaN).",
               "_empty = np.empty",
               "_NAN = np.full(N_INPUTS, np.nan)",
               "_NAN.flags.writeable = False",
               ""]
    if used:
        helpers += ["# _IN[i](t0, ...) - region i contains x (within TOL), None for regions the tree never tests.",
                   "_IN = ("]
        for i in range(len(R)):
            if i in used:
                H, h = rows_of(i)
                order = tree.row_order[i] if len(getattr(tree, "row_order", ())) > i else range(len(h))
                helpers.append(f"    lambda {targs_call}: {_contain(H, h, order)},  # region {i}")
            else:
                helpers.append(f"    None,  # region {i}")
        helpers.append(")")
        if lists and continuous:
            helpers += ["", "# _U[i](t0, ...) - region i's law at x (as _law computes it), for the regions",
                        "# _pick tests.",
                        "_U = ("]
            for i in range(len(R)):
                if i in used:
                    F, g = np.asarray(R[i].F, float), np.asarray(R[i].g, float)
                    helpers.append(f"    lambda {targs_call}: {_law_expr(F, g)},  # region {i}")
                else:
                    helpers.append(f"    None,  # region {i}")
            helpers.append(")")
    if lists:
        helpers += ["", "# _FB[k] - (candidates, fringe): the regions that can contain x where a leaf's own test fails",
                    "# (see _pick).", "_FB = ("]
        def tup(regs):
            if regs is None:
                return "None"
            return "(" + ", ".join(str(int(i)) for i in regs) + ("," if len(regs) == 1 else "") + ")"

        for core, rest in sorted(lists, key=lists.get):
            helpers.append(f"    ({tup(core)}, {tup(rest)}),")
        helpers += [")", ""]
        if continuous:
            helpers.append(_PICK_FIRST)
        else:
            helpers.append(_PICK_TIEBREAK.replace("@COSTS@", _COSTS if tiebreak == "obj" else ""))
    return body, helpers


def table_data(tree: Tree, partition) -> dict:
    """Flat node tables for large trees: planes, children (leaf ``-c-1``) and, per leaf, a region, -1 (NaN),
    -2 (vectorized) or -3 - k: entry k of ``LISTS``, (law region or -1, candidates) - the first candidate
    that contains x gives the law region's law (-1: its own), none the vectorized search."""
    A, B, Lc, Rc = [], [], [], []
    for k, left, right in tree.nodes:
        a, b = tree.planes[k]
        A.append(tuple(float(v) for v in a))
        B.append(float(b))
        Lc.append(int(left))
        Rc.append(int(right))
    leaf, lists, index = [], [], {}
    continuous = bool(getattr(tree, "continuous", False))

    def listed(entry):
        if entry not in index:
            index[entry] = len(lists)
            lists.append(entry)
        return -3 - index[entry]

    for lf in tree.leaves:
        if lf.kind == "nan":
            leaf.append(-1)
        elif lf.kind == "law" and lf.covered and not lf.guard:
            leaf.append(int(lf.region))
        elif lf.kind == "law":
            cands = tuple(int(i) for i, _rows in lf.checks[1]) if lf.checks else (int(lf.region),)
            leaf.append(listed((int(lf.region), cands)))
        elif lf.kind == "list" and continuous:
            leaf.append(listed((-1, tuple(int(i) for i, _rows in lf.cands))))
        else:
            leaf.append(-2)
    return {"A": A, "B": B, "L": Lc, "R": Rc, "LEAF": leaf, "LISTS": lists, "ROOT": int(tree.root)}
