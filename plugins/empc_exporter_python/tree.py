"""Python rendering of the search tree (:mod:`empc_cli.searchtree` builds it).

:func:`render_inline` writes the tree as nested ``if``/``else`` over scalar
locals; :func:`table_data` flattens it into node tables for large trees.
"""

from __future__ import annotations

import math

import numpy as np

from empc_cli.searchtree import LAW_RTOL, Leaf, Tree, TreeUnavailable, build

__all__ = ["LAW_RTOL", "Leaf", "Tree", "TreeUnavailable", "build", "render_inline", "table_data"]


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


def _law_expr(F, g) -> str:
    rows = [_lin(F[k], g[k]) for k in range(len(g))]
    return "_array((" + ", ".join(rows) + ("," if len(rows) == 1 else "") + "))"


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


def render_inline(tree: Tree, partition, tiebreak, fn: str, indent="    ") -> list:
    """Lines of the body of ``fn`` after θ is unpacked into t0..t{p-1}: the tree as nested if/else."""
    R = partition.regions
    p = partition.n_theta
    targs = "(" + ", ".join(f"t{j}" for j in range(p)) + ("," if p == 1 else "") + ")"
    nan = "return np.full(N_INPUTS, np.nan)"
    vec = f"return _vectorized({targs})"
    targs_call = ", ".join(f"t{j}" for j in range(p))
    used = set()

    def inside(i, rows_i, first):
        """Containment test of region i: inline residual rows for the first candidate, else its helper."""
        if first:
            H, h = np.asarray(R[i].H, float), np.asarray(R[i].h, float)
            return _contain(H, h, rows_i)
        used.add(i)
        return f"_IN[{i}]({targs_call})"
    obj = tiebreak == "obj"

    def law(i):
        return _law_expr(np.asarray(R[i].F, float), np.asarray(R[i].g, float))

    def leaf(lf: Leaf, ind):
        L = []
        if lf.kind == "nan":
            return [ind + nan]
        if lf.kind == "vec":
            return [ind + vec]
        if lf.kind == "law":
            if not lf.checks:
                return [ind + "return " + law(lf.region)]
            _what, rows = lf.checks
            for n, (i, rows_i) in enumerate(rows):
                L.append(f"{ind}if {inside(i, rows_i, n == 0)}:")
                L.append(f"{ind}    return {law(lf.region)}")
            L.append(ind + vec)
            return L
        # list leaf: the sequential search over the candidates
        if not obj:
            for n, (i, rows_i) in enumerate(lf.cands):
                L.append(f"{ind}if {inside(i, rows_i, False)}:")
                L.append(f"{ind}    return {law(i)}")
            L.append(ind + vec)
            return L
        L.append(f"{ind}k = -1")
        L.append(f"{ind}c = 0.0")
        for n, (i, rows_i) in enumerate(lf.cands):
            r = R[i]
            L.append(f"{ind}if {inside(i, rows_i, False)}:")
            L.append(f"{ind}    cn = {_cost_expr(np.asarray(r.gamma, float), np.asarray(r.alpha, float), r.beta)}")
            L.append(f"{ind}    if k < 0 or cn < c:")
            L.append(f"{ind}        k = {n}")
            L.append(f"{ind}        c = cn")
        for n, (i, _rows) in enumerate(lf.cands):
            L.append(f"{ind}if k == {n}:")
            L.append(f"{ind}    return {law(i)}")
        L.append(ind + vec)
        return L

    def emit(c, ind):
        if c < 0:
            return leaf(tree.leaves[-c - 1], ind)
        k, left, right = tree.nodes[c]
        a, b = tree.planes[k]
        return [f"{ind}if {_lin(a, skip_zero=True)} <= {_f(b)}:"] + emit(left, ind + "    ") + emit(right, ind)

    body = emit(tree.root, indent)
    helpers = []
    if used:
        helpers = ["# _IN[i](t0, ...) - region i contains x (within TOL), None for regions the tree never tests.",
                   "_IN = ("]
        for i in range(len(R)):
            if i in used:
                H, h = np.asarray(R[i].H, float), np.asarray(R[i].h, float)
                helpers.append(f"    lambda {targs_call}: {_contain(H, h, range(len(h)))},  # region {i}")
            else:
                helpers.append(f"    None,  # region {i}")
        helpers.append(")")
    return body, helpers


def table_data(tree: Tree, partition) -> dict:
    """Flat node tables for large trees: planes, children (leaf ``-c-1``) and, per leaf, a region or -1 (NaN) / -2 (vectorized)."""
    A, B, Lc, Rc = [], [], [], []
    for k, left, right in tree.nodes:
        a, b = tree.planes[k]
        A.append(tuple(float(v) for v in a))
        B.append(float(b))
        Lc.append(int(left))
        Rc.append(int(right))
    leaf = []
    for lf in tree.leaves:
        if lf.kind == "nan":
            leaf.append(-1)
        elif lf.kind == "law" and not lf.checks:
            leaf.append(int(lf.region))
        else:
            leaf.append(-2)
    return {"A": A, "B": B, "L": Lc, "R": Rc, "LEAF": leaf, "ROOT": int(tree.root)}
