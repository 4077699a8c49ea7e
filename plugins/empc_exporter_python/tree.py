"""Python rendering of the search tree (:mod:`empc_cli.searchtree` builds it).

:func:`render_inline` writes the tree as nested ``if``/``else`` over scalar
locals; :func:`table_data` flattens it into node tables for large trees.

Leaves, in the straight-line code:

* ``nan`` — all NaN (``_NAN.copy()``);
* ``law`` — covered (its candidates cover the cell): the law, after the
  leaf's outer facets (``guard``, compared exactly: ``a'x <= b``, their values
  kept in locals where a rival test reads them) when it has any; not covered:
  the law when one candidate's remaining rows hold within ``_TOL_IN``; in both
  cases first the leaf's rivals: x that passes a rival's cheap tests and
  ``_NEAR`` goes to the vectorized search;
* ``list`` — its candidates by their sole certificates (θ lies in the
  region and in no region of another law): the first candidate's cut to the
  cell inline when that tests at most ``INLINE_SOLE_ROWS`` rows, then every
  candidate's in ``_solo`` (``_SOLE``; where a row's value reaches the bound
  of other laws' regions next to it, ``_clear`` tests those regions): the
  first that holds gives its law;
* ``vec`` — no test of its own;

and where a leaf's own test fails, ``_pick`` over the leaf's fallback regions
(its candidates and its fringe, in partition order: the only regions that can
contain x there) applies the tiebreak among those containing x, tested with the
sequential search's own float operations after the cheap ``_NEAR`` filter
(the first one for ``first-region``), all NaN when none does; or, when the
fringe is too long to list, the vectorized search. ``_TOL_IN`` and
``_TOL_NEAR`` are TOL less and more a bound on the rounding of a row's value:
a decision made with them agrees with the sequential search's however its
sums are rounded. A law (its class's first, as every search writes it) goes
into ``_empty(nu)`` entry by entry for a few inputs (``_array`` beyond);
either sums each entry left to right as ``_law`` does.
"""

from __future__ import annotations

import math

import numpy as np

from empc_cli.searchtree import LAW_RTOL, Leaf, Tree, TreeUnavailable, build, law_representatives, rounding_bound

__all__ = ["LAW_RTOL", "Leaf", "Tree", "TreeUnavailable", "build", "render_inline", "table_data"]

#: An uncovered law leaf writes its candidates' rows inline up to this many (the first candidate's beyond).
INLINE_ROWS = 48


# ------------------------------------------------------------------ codegen
def _f(x) -> str:
    x = float(x)
    if not math.isfinite(x):
        raise TreeUnavailable("a non-finite number in the tree")
    return repr(x)


def _down(c) -> float:
    """c rounded down to four significant digits: a bound that can only make its test stricter."""
    d = float(f"{float(c):.3e}")
    while d > c:
        d = float(f"{d - abs(d) * 1e-3 - 1e-300:.3e}")
    return d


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


#: A list leaf tests this many candidates inline by their sole certificates cut to its cell (then all in _solo),
INLINE_SOLE = 1
#: each one only while its cut certificate tests at most this many rows (the module's size).
INLINE_SOLE_ROWS = 6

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


def _contain(H, h, rows, bound="_TOL_IN") -> str:
    return " and ".join(f"{_lin(H[r], -h[r], skip_zero=True)} <= {bound}" for r in rows) or "True"


def _plane(a, b, name=None) -> str:
    """``a'x <= b``; with ``name``, the value a'x is kept in that local (``(name := a'x) <= b``)."""
    if name is None:
        return f"{_lin(a, skip_zero=True)} <= {_f(b)}"
    return f"({name} := {_lin(a, skip_zero=True)}) <= {_f(b)}"


_PICK = """
def _pick(fb, t):
    \"\"\"The exact search where a leaf's own test fails: of the regions fb (partition order) - the only ones
    that can contain x (the tuple t) there - those that contain x as the sequential search decides it (the
    same float operations), and the tiebreak among them as the sequential search applies it. All NaN when
    none does.
    \"\"\"
    theta = None
    hits = []
    for i in fb:@EARLY@
        if _NEAR[i](*t):
            if theta is None:
                theta = _array(t, dtype=np.float64)
            lo, hi = _OFFSETS[i], _OFFSETS[i + 1]
            if (_H[lo:hi] @ theta - _h[lo:hi] <= TOL).all():
                hits.append(i)
    if not hits:
        return _NAN.copy()
    i = hits[0]@COSTS@
    return _law(i, theta)
"""

_SOLO = """
def _solo(sc, fb, t):
    \"\"\"A list leaf's candidates sc by their sole certificates (see _SOLE): the law of the first whose certificate
    holds - where only its rivals' bounds fail, when those rivals whose bound x reaches fail their own tests
    (see _clear); else the exact search over the regions fb (None: the vectorized search).\"\"\"
    for i in sc:
        r = _SOLE[i](*t)
        if r is True or (r and _clear(_SOLE_RIVALS[i], r, t)):
            return _LAWS[i](*t)
    return _vectorized(t) if fb is None else _pick(fb, t)


def _clear(rows, values, t):
    \"\"\"x (the tuple t) lies in none of the rivals ``rows`` of a region whose rows with rivals take ``values``.\"\"\"
    for (_k, rivals), v in zip(rows, values):
        for c, j in rivals:
            if v < c:
                break
            if _NEAR[j](*t):
                return False
    return True
"""


_EARLY = """
        if hits:
            break"""

_COSTS = """
    if len(hits) > 1:
        costs = [theta @ _GAMMA[j] @ theta + _ALPHA[j] @ theta + _BETA[j] for j in hits]
        i = hits[int(np.argmin(costs))]"""


def tolerances(partition, tree: Tree):
    """(tight, near): tol minus and plus a bound on the rounding of one row's value ``H_i θ − h_i`` at any θ of
    the tree's box, however it is summed (:func:`empc_cli.searchtree.rounding_bound`). A row that holds within
    ``tight`` holds within tol for the sequential search too; one that fails ``near`` fails it there."""
    margin = rounding_bound([r.H for r in partition.regions], [r.h for r in partition.regions], tree.lo, tree.hi)
    return tree.tol - margin, tree.tol + margin


def render_inline(tree: Tree, partition, tiebreak, fn: str, indent="    ") -> list:
    """Lines of the body of ``fn`` after θ is unpacked into t0..t{p-1}: the tree as nested if/else;
    and the module-level helpers it uses."""
    R = partition.regions
    p = partition.n_theta
    targs = "(" + ", ".join(f"t{j}" for j in range(p)) + ("," if p == 1 else "") + ")"
    nan = "return _NAN.copy()"
    targs_call = ", ".join(f"t{j}" for j in range(p))
    near_used, in_used, sole_used = set(), set(), set()
    lists, solos = {}, {}
    sole = tree.sole if len(tree.sole) == len(R) else [None] * len(R)
    obj = tiebreak == "obj"
    rep = tree.law_rep if tree.law_rep is not None else law_representatives(partition)

    def rows_of(i):
        return np.asarray(R[i].H, float), np.asarray(R[i].h, float)

    def law(i, ind):
        k = int(rep[i])
        return _law_return(np.asarray(R[k].F, float), np.asarray(R[k].g, float), ind)

    def fallback_list(lf: Leaf):
        """Where the leaf's own test fails: None (the vectorized search: too many regions may contain x there),
        -1 (no region can) or k (_pick over _FB[k])."""
        if not lf.fallback or lf.fallback[1] is None:
            return None
        core, rest = lf.fallback
        regions = tuple(sorted(set(int(i) for i in core) | set(int(i) for i in rest)))
        if not regions:
            return -1
        near_used.update(regions)
        return lists.setdefault(regions, len(lists))

    def fallback(lf: Leaf):
        """The return where the leaf's own test fails."""
        k = fallback_list(lf)
        if k is None:
            return f"return _vectorized({targs})"
        return nan if k < 0 else f"return _pick(_FB[{k}], {targs})"

    def rivals(lf: Leaf, ind):
        """Lines that send x to the exact search when a rival of the leaf's law may contain it."""
        if not lf.rivals:
            return []
        tests = []
        for j, conds in lf.rivals:
            parts = []
            for t in conds:
                if t[0] == "t":
                    _k, a, lo, hi = t
                    if lo is not None and hi is not None:
                        parts.append(f"{_f(lo)} <= t{a} <= {_f(hi)}")
                    elif lo is not None:
                        parts.append(f"t{a} >= {_f(lo)}")
                    else:
                        parts.append(f"t{a} <= {_f(hi)}")
                elif t[0] == "s":
                    _k, node, sign, c = t
                    if node in stored:
                        value = f"s{node}"
                    else:                    # not kept: the plane's value written out
                        value = f"({_lin(tree.planes[tree.nodes[node][0]][0], skip_zero=True)})"
                    parts.append(f"{value} {'>=' if sign > 0 else '<='} {_f(c)}")
                elif t[0] == "g":
                    parts.append(f"g{t[1]} >= {_f(t[2])}")
                else:
                    H, h = rows_of(j)
                    parts.append(f"{_lin(H[t[1]], -h[t[1]], skip_zero=True)} <= _TOL_NEAR")
            near_used.add(j)
            parts.append(f"_NEAR[{j}]({targs_call})")
            tests.append(" and ".join(parts))
        cond = " or ".join(f"({t})" for t in tests) if len(tests) > 1 else tests[0]
        return [f"{ind}if {cond}:", f"{ind}    return _vectorized({targs})"]

    def sole_expr(i, tests, keep, values=False):
        """Region i's sole certificate, first pass, over the rows ``tests`` ((k, c, rivals): c None - containment
        only) and the entries ``keep`` of its others, as one expression in the region's row order: every row
        within _TOL_IN and each one with rivals below their lowest bound. ``values``: the expression is True
        when that holds, else the tuple of the values of the rows with rivals when only their bounds fail (the
        rows of ``_SOLE_RIVALS[i]``, for _clear), else false."""
        H, h = rows_of(i)
        order = tree.row_order[i] if len(getattr(tree, "row_order", ())) > i else range(len(h))
        rank = {r: n for n, r in enumerate(order)}
        out, bounded = [], []
        for r, _c, rivals in sorted(tests, key=lambda t: rank[t[0]]):
            lin = _lin(H[r], -h[r], skip_zero=True)
            c = min((_down(cj) for _j, cj in rivals if cj <= tight), default=None)  # above tight: implied
            if c is None:
                out.append(f"{lin} <= _TOL_IN")
            elif values:
                out.append(f"(v{r} := {lin}) <= _TOL_IN")
                bounded.append((r, c))
            else:
                out.append(f"{lin} < {_f(c)}")
        for n in keep:
            j, r = sole[i][1][n]
            Hj, hj = rows_of(j)
            out.append(f"{_lin(Hj[r], -hj[r], skip_zero=True)} > _TOL_NEAR")
        if bounded:
            below = " and ".join(f"v{r} < {_f(c)}" for r, c in bounded)
            vals = ", ".join(f"v{r}" for r, _c in sorted(bounded)) + ("," if len(bounded) == 1 else "")
            out.append(f"({below} or ({vals}))")
        return " and ".join(out) or "True"

    def leaf(lf: Leaf, ind):
        if lf.kind == "nan":
            return [ind + nan]
        if lf.kind == "list" and lf.sole:
            # x in one candidate alone among the laws (its sole certificate, cut to the cell) gets that law; else
            # the exact search
            out = []
            for i, tests, keep in lf.sole[:INLINE_SOLE]:
                if len(tests) + len(keep) > INLINE_SOLE_ROWS:
                    break
                cond = sole_expr(i, tests, keep)
                if cond == "True":
                    return out + law(i, ind)
                out += [f"{ind}if {cond}:"] + law(i, ind + "    ")
            cands = tuple(i for i, _t, _k in lf.sole)
            k = fallback_list(lf)
            if k is not None and k < 0:
                return out + [ind + fallback(lf)]
            sole_used.update(cands)
            sc = solos.setdefault(cands, len(solos))
            return out + [f"{ind}return _solo(_SC[{sc}], {'None' if k is None else f'_FB[{k}]'}, {targs})"]
        if lf.kind in ("vec", "list"):
            return [ind + fallback(lf)]
        # law leaf
        if lf.covered and not lf.guard:
            return rivals(lf, ind) + law(lf.region, ind)
        if lf.covered:
            named = {t[1] for _j, conds in lf.rivals for t in conds if t[0] == "g"}
            cond = " and ".join(_plane(a, b, f"g{k}" if k in named else None) for k, (a, b) in enumerate(lf.guard))
        else:
            cands = lf.checks[1] if lf.checks else ((lf.region, tuple(range(len(R[lf.region].h)))),)
            total, tests = 0, []
            for n, (i, rows_i) in enumerate(cands):
                total += len(rows_i)
                if n == 0 or total <= INLINE_ROWS:
                    H, h = rows_of(i)
                    tests.append(_contain(H, h, rows_i))
                else:
                    in_used.add(i)
                    tests.append(f"_IN[{i}]({targs_call})")
            cond = " or ".join(f"({t})" for t in tests) if len(tests) > 1 else tests[0]
        body = rivals(lf, ind + "    ") + law(lf.region, ind + "    ")
        return [f"{ind}if {cond}:"] + body + [ind + fallback(lf)]

    def emit(c, ind):
        if c < 0:
            return leaf(tree.leaves[-c - 1], ind)
        k, left, right = tree.nodes[c]
        a, b = tree.planes[k]
        return ([f"{ind}if {_plane(a, b, f's{c}' if c in stored else None)}:"] + emit(left, ind + "    ")
                + emit(right, ind))

    # node planes whose value rival tests below read, kept in a local (walrus operator) where those tests are in
    # at least half the leaves below: keeping it costs every θ that passes the node
    users = {}
    for n, lf in enumerate(tree.leaves):
        for node in {t[1] for _j, conds in lf.rivals for t in conds if t[0] == "s"}:
            users.setdefault(node, set()).add(n)
    below = {}

    def leaves_below(c):
        if c < 0:
            return 1
        if c not in below:
            below[c] = leaves_below(tree.nodes[c][1]) + leaves_below(tree.nodes[c][2])
        return below[c]

    stored = {node for node, ls in users.items() if 2 * len(ls) >= leaves_below(node)}
    tight, near = tolerances(partition, tree)
    body = emit(tree.root, indent)
    helpers = ["# The tree's results: a new array per call (_NAN.copy() is all NaN).",
               "_empty = np.empty",
               "_NAN = np.full(N_INPUTS, np.nan)",
               "_NAN.flags.writeable = False",
               "# TOL less and more a bound on the rounding of a row's value at any x of the tree's box: a row",
               "# within _TOL_IN holds within TOL for the sequential search, one beyond _TOL_NEAR fails it.",
               f"_TOL_IN = {_f(tight)}",
               f"_TOL_NEAR = {_f(near)}",
               ""]
    sole_lines = []
    if sole_used:
        near_used.update(j for i in sole_used for _k, _c, rivals in sole[i][0] for j, cj in rivals if cj <= tight)
        sole_lines += ["# _SOLE[i](t0, ...) - region i's sole certificate (see _solo): True when every row holds within",
                       "# _TOL_IN, each row with rivals (other laws' regions grown by TOL) below their lowest bound, and",
                       "# the rows of lower-dimensional neighbours listed fail; the values of the rows with rivals when",
                       "# only those bounds fail; else false. None for regions the tree never tests this way.",
                       "_SOLE = ("]
        rival_lines = ["# _SOLE_RIVALS[i] - ((k, ((c, j), ...)), ...): per row k of region i with rivals (ascending k), the",
                       "# regions j of other laws that may contain x only where the row's value is at least c",
                       "# (ascending c; see _clear).",
                       "_SOLE_RIVALS = ("]
        for i in range(len(R)):
            if i in sole_used:
                bounds, others = sole[i]
                group = {k: (c, rivals) for k, c, rivals in bounds}
                tests = [(k, *group.get(k, (None, ()))) for k in range(len(rows_of(i)[1]))]
                sole_lines.append(f"    lambda {targs_call}: {sole_expr(i, tests, range(len(others)), values=True)},"
                                  f"  # region {i}")
                rows = []
                for k, _c, rivals in sorted(bounds):
                    rv = [(_down(cj), int(j)) for j, cj in rivals if cj <= tight]
                    if rv:
                        rows.append(f"({k}, (" + ", ".join(f"({_f(c)}, {j})" for c, j in rv)
                                    + ("," if len(rv) == 1 else "") + "))")
                rival_lines.append("    (" + ", ".join(rows) + ("," if len(rows) == 1 else "") + f"),  # region {i}")
            else:
                sole_lines.append(f"    None,  # region {i}")
                rival_lines.append(f"    None,  # region {i}")
        sole_lines += [")", ""] + rival_lines + [")", ""]
    for name, used, bound, what in (("_IN", in_used, "_TOL_IN", "holds within _TOL_IN (so within TOL for the"
                                     " sequential search)"),
                                    ("_NEAR", near_used, "_TOL_NEAR", "may hold within TOL (it does within"
                                     " _TOL_NEAR)")):
        if not used:
            continue
        helpers += [f"# {name}[i](t0, ...) - every row of region i {what}, None for regions the tree never tests.",
                    f"{name} = ("]
        for i in range(len(R)):
            if i in used:
                H, h = rows_of(i)
                order = tree.row_order[i] if len(getattr(tree, "row_order", ())) > i else range(len(h))
                helpers.append(f"    lambda {targs_call}: {_contain(H, h, order, bound)},  # region {i}")
            else:
                helpers.append(f"    None,  # region {i}")
        helpers += [")", ""]
    helpers += sole_lines
    if solos:
        helpers += ["# _SC[k] - a list leaf's candidates with sole certificates (see _solo).", "_SC = ("]
        for regions in sorted(solos, key=solos.get):
            helpers.append("    (" + ", ".join(map(str, regions)) + ("," if len(regions) == 1 else "") + "),")
        helpers += [")", ""]
        helpers += ["# _LAWS[i](t0, ...) - the law of region i's class (as the tree's code writes it), None for regions",
                    "# _solo never returns.", "_LAWS = ("]
        for i in range(len(R)):
            if i in sole_used:
                k = int(rep[i])
                helpers.append(f"    lambda {targs_call}: "
                               f"{_law_expr(np.asarray(R[k].F, float), np.asarray(R[k].g, float))},  # region {i}")
            else:
                helpers.append(f"    None,  # region {i}")
        helpers += [")", "", _SOLO]
    if lists:
        helpers += ["# _FB[k] - the regions that can contain x where a leaf's own test fails, in partition order",
                    "# (see _pick).", "_FB = ("]
        for regions in sorted(lists, key=lists.get):
            helpers.append("    (" + ", ".join(map(str, regions)) + ("," if len(regions) == 1 else "") + "),")
        helpers += [")", ""]
        helpers.append(_PICK.replace("@COSTS@", _COSTS if obj else "").replace("@EARLY@", "" if obj else _EARLY))
    return body, helpers


def _table_rival(j, tests):
    """(j, axis, lo, hi): rival j and the first of its box tests (lo <= x[axis] <= hi; ±inf: no bound)."""
    for t in tests:
        if t[0] == "t":
            _k, ax, lo, hi = t
            return (int(j), int(ax), -math.inf if lo is None else float(lo), math.inf if hi is None else float(hi))
    return (int(j), 0, -math.inf, math.inf)


def table_data(tree: Tree, partition) -> dict:
    """Flat node tables for large trees: planes, children (leaf ``-c-1``) and, per leaf, a region (its law, no
    test), -1 (NaN), -2 (the vectorized search) or -3 - k: entry k of ``LISTS``, (law region, candidates,
    rivals, fallback) - when the law region is not -1 and a candidate contains x (or there are none: the cell
    lies in the law's regions) and no rival does, the law region's law; when a rival does, the vectorized
    search; else the exact search over the fallback regions (None: the vectorized search)."""
    A, B, Lc, Rc = [], [], [], []
    for k, left, right in tree.nodes:
        a, b = tree.planes[k]
        A.append(tuple(float(v) for v in a))
        B.append(float(b))
        Lc.append(int(left))
        Rc.append(int(right))
    leaf, lists, index = [], [], {}
    rep = tree.law_rep if tree.law_rep is not None else law_representatives(partition)

    def listed(entry):
        if entry not in index:
            index[entry] = len(lists)
            lists.append(entry)
        return -3 - index[entry]

    def fallback(lf):
        if not lf.fallback or lf.fallback[1] is None:
            return None
        core, rest = lf.fallback
        return tuple(sorted(set(int(i) for i in core) | set(int(i) for i in rest)))

    for lf in tree.leaves:
        if lf.kind == "nan":
            leaf.append(-1)
        elif lf.kind == "law":
            r = int(rep[lf.region])
            riv = tuple(_table_rival(j, tests) for j, tests in lf.rivals)
            if lf.covered and not lf.guard and not riv:
                leaf.append(r)
                continue
            cands = () if lf.covered and not lf.guard else (
                tuple(int(i) for i, _rows in lf.checks[1]) if lf.checks else (int(lf.region),))
            leaf.append(listed((r, cands, riv, fallback(lf))))
        else:
            fb = fallback(lf)
            leaf.append(-2 if fb is None else (-1 if not fb else listed((-1, (), (), fb))))
    return {"A": A, "B": B, "L": Lc, "R": Rc, "LEAF": leaf, "LISTS": lists, "ROOT": int(tree.root)}
