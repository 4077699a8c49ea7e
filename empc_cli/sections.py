"""Validate the sections of a problem description and build their objects.

Used by :func:`empc_cli.loader._build` once the top level has been checked:
``model`` (:func:`_model`, with signal names and units), ``constraints``
(:func:`_constraints`: bounds, Δu bounds and polytopes), ``objective``
(:func:`_objective`: penalties, the norm, the strict-convexity check and the
terminal cost, including the LQR one) and ``parameters`` (:func:`_parameters`:
the θ vector and its bounds). The field-level checks come from
:mod:`empc_cli.schema`; every failure is a
:class:`~empc_cli.errors.ProblemFileError`.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Mapping

import numpy as np

from .arrays import freeze
from .errors import ProblemFileError
from .problem import (
    Bounds,
    Constraints,
    LTIModel,
    Objective,
    PWAModel,
    Parameter,
    Penalty,
    Polytope,
    StepRange,
)
from .schema import (
    MAX_MATRIX_ENTRIES,
    PSD_TOL,
    _as_list,
    _check_gain,
    _check_keys,
    _describe,
    _is_seq,
    _linear_weight,
    _mapping,
    _matrix,
    _name,
    _number,
    _steps,
    _vector,
    _weight,
)

#: A unit: at most 40 printable characters, no quotes or backslashes. Excluded besides the C0
#: controls: DEL and the C1 controls (NEL), zero-width and bidirectional formatting
#: characters, the line/paragraph separators U+2028/U+2029 and the BOM.
UNIT_RE = re.compile(r"[^\"'\\\x00-\x1f\x7f-\x9f\u200b-\u200f\u2028-\u202e\u2060-\u206f\ufeff]{0,40}\Z")

_MODEL_KEYS = ("sampling_time", "A", "B", "C", "D", "f", "modes", "domains", "states", "inputs", "outputs")
DOMAIN_COVERAGE = ("cover", "partial")
_MODEL_LTI_REQUIRED = ("A", "B")  # without modes
_CONSTRAINT_KEYS = ("states", "inputs", "outputs", "delta_u", "polytopes")
_BOUND_KEYS = ("min", "max", "steps")
_POLY_KEYS = ("states", "inputs", "rhs", "steps")
_POLY_REQUIRED = ("rhs",)
_OBJECTIVE_KEYS = ("norm", "states", "outputs", "inputs", "delta_u", "terminal")
_PENALTY_KEYS = ("weight", "reference", "steps")
_DU_PENALTY_KEYS = ("weight", "steps")
_PENALTY_REQUIRED = ("weight",)
_TERMINAL_KEYS = ("weight",)
_TERMINAL_REQUIRED = ("weight",)
_SIGNAL_ITEM_KEYS = ("name", "unit")
_INPUT_ITEM_KEYS = ("name", "type", "unit")
_ITEM_REQUIRED = ("name",)
INPUT_KINDS = ("continuous", "binary", "integer")
STATE_KINDS = ("continuous", "integer")
_PARAM_BOUND_KEYS = ("min", "max", "type")
_PARAM_BOUND_REQUIRED = ("min", "max")


def _signal_names(ctx, raw, path, n, default, with_kinds=False, allowed=INPUT_KINDS):
    """Names (and units) of a signal: ``[a, b]`` or ``[{name: a, unit: m}, ...]``.

    With ``with_kinds`` items may also carry ``type:`` (one of ``allowed``:
    inputs continuous | binary | integer, states continuous | integer) and a
    third tuple, the kinds, is returned.
    """
    if raw is None:
        return (tuple(default), ("",) * n) + ((("continuous",) * n,) if with_kinds else ())
    raw = _as_list(raw)
    if not _is_seq(raw):
        raise ctx.err(path, f"expected a list of {n} names, got {_describe(raw)}")
    if len(raw) != n:
        raise ctx.err(path, f"expected {n} name{'s' if n != 1 else ''}, got {len(raw)}")
    names, units, kinds = [], [], []
    for i, item in enumerate(raw):
        p = path + (i,)
        unit = ""
        kind = "continuous"
        if isinstance(item, Mapping):
            _mapping(ctx, item, p)
            _check_keys(ctx, item, p, _INPUT_ITEM_KEYS if with_kinds else _SIGNAL_ITEM_KEYS, _ITEM_REQUIRED)
            nm = _name(ctx, item["name"], p + ("name",))
            if item.get("unit") is not None:
                unit = item["unit"]
                if not isinstance(unit, str) or not UNIT_RE.match(unit):
                    raise ctx.err(p + ("unit",), f"expected a short unit text (≤ 40 printable characters, no quotes or backslashes), got {_describe(unit)}")
            if item.get("type") is not None:
                kind = item["type"]
                if not isinstance(kind, str) or kind not in allowed:
                    close = difflib.get_close_matches(kind, allowed, n=1) if isinstance(kind, str) else []
                    hint = f"; did you mean {close[0]!r}?" if close else ""
                    raise ctx.err(p + ("type",), f"expected one of {', '.join(allowed)}, got {_describe(kind)}{hint}")
        else:
            nm = _name(ctx, item, p)
        if nm in names:
            raise ctx.err(p, f"duplicate name {nm!r}")
        names.append(nm)
        units.append(unit)
        kinds.append(kind)
    return (tuple(names), tuple(units)) + ((tuple(kinds),) if with_kinds else ())


def _model(ctx, raw):
    """The model section: ``(model, units, input_kinds, state_kinds)``; an LTI or (with ``modes``) a PWA model."""
    path = ("model",)
    m = _mapping(ctx, raw, path)
    pwa = m.get("modes") is not None
    _check_keys(ctx, m, path, _MODEL_KEYS, () if pwa else _MODEL_LTI_REQUIRED)
    Ts = None
    if m.get("sampling_time") is not None:
        Ts = _number(ctx, m["sampling_time"], path + ("sampling_time",))
        if Ts <= 0:
            raise ctx.err(path + ("sampling_time",), f"must be positive, got {Ts:g}")
    if pwa:
        from .pwa import _modes

        for k in ("A", "B", "C", "D", "f"):
            if m.get(k) is not None:
                raise ctx.err(path + (k,), f"not allowed together with model.modes (give {k} in each mode)")
        modes, c_given = _modes(ctx, m["modes"], path + ("modes",))
        nx, nu, ny = modes[0].A.shape[0], modes[0].B.shape[1], modes[0].C.shape[0]
        sn, su, skinds, un, uu, kinds, yn, yu = _model_names(ctx, m, path, nx, nu, ny, c_given)
        partial = False
        if m.get("domains") is not None:
            cov = m["domains"]
            if not isinstance(cov, str) or cov not in DOMAIN_COVERAGE:
                raise ctx.err(path + ("domains",), f"expected one of {', '.join(DOMAIN_COVERAGE)}, got {_describe(cov)}")
            partial = cov == "partial"
        for i, md in enumerate(modes):
            _check_integer_update(ctx, path + ("modes", i), md.A, md.B, md.f, skinds, kinds, sn)
        return PWAModel(modes, Ts, sn, un, yn, partial), {"states": su, "inputs": uu, "outputs": yu}, kinds, skinds
    if m.get("domains") is not None:
        raise ctx.err(path + ("domains",), "only with model.modes (a PWA model)")
    A = _matrix(ctx, m["A"], path + ("A",))
    nx = A.shape[0]
    if A.shape[1] != nx:
        raise ctx.err(path + ("A",), f"expected a square matrix, got {A.shape[0]}×{A.shape[1]}")
    _check_gain(ctx, A, path + ("A",))
    B = _matrix(ctx, m["B"], path + ("B",), nx, None)
    nu = B.shape[1]
    C = None if m.get("C") is None else _matrix(ctx, m["C"], path + ("C",), None, nx)
    ny = nx if C is None else C.shape[0]
    if m.get("D") is None:
        _check_implicit_size(ctx, path + ("D",), ny, nu, "D (zero when omitted)")
    D = None if m.get("D") is None else _matrix(ctx, m["D"], path + ("D",), ny, nu)
    f = None if m.get("f") is None else _vector(ctx, m["f"], path + ("f",), nx)
    sn, su, skinds, un, uu, kinds, yn, yu = _model_names(ctx, m, path, nx, nu, ny, C is not None)
    model = LTIModel.create(A, B, C, D, f, Ts, sn, un, yn)
    _check_integer_update(ctx, path, model.A, model.B, model.f, skinds, kinds, sn)
    return model, {"states": su, "inputs": uu, "outputs": yu}, kinds, skinds


def _check_integer_update(ctx, path, A, B, f, state_kinds, input_kinds, state_names):
    """An integer state's update must map integer states and inputs to an integer.

    Its row of A may weigh only integer states, with integer coefficients; its
    row of B only binary/integer inputs, with integer coefficients; its f is an
    integer.
    """
    int_x = np.array([k == "integer" for k in state_kinds], bool)
    if not int_x.any():
        return
    disc_u = np.array([k != "continuous" for k in input_kinds], bool)
    integral = lambda a: bool(np.all(np.abs(a - np.round(a)) <= 1e-12 * np.maximum(1.0, np.abs(a))))  # noqa: E731
    for j in np.flatnonzero(int_x):
        name = state_names[j]
        A, B, f = np.asarray(A, float), np.asarray(B, float), np.asarray(f, float)
        if np.any(A[j, ~int_x] != 0) or not integral(A[j, int_x]):
            raise ctx.err(path + ("A", int(j)), f"integer state {name!r}: its row must have integer coefficients on integer states only")
        if np.any(B[j, ~disc_u] != 0) or not integral(B[j, disc_u]):
            raise ctx.err(path + ("B", int(j)), f"integer state {name!r}: its row must have integer coefficients on binary/integer inputs only")
        if not integral(f[j:j + 1]):
            raise ctx.err(path + ("f", int(j)), f"integer state {name!r}: f must be an integer, got {f[j]:g}")


def _check_implicit_size(ctx, path, rows, cols, what):
    """An omitted matrix the loader fills in must respect :data:`~empc_cli.schema.MAX_MATRIX_ENTRIES` too."""
    if rows * cols > MAX_MATRIX_ENTRIES:
        raise ctx.err(path, f"too large: {what} would be {rows}×{cols} = {rows * cols} entries (the limit is {MAX_MATRIX_ENTRIES})")


def _model_names(ctx, m, path, nx, nu, ny, c_given):
    sn, su, skinds = _signal_names(ctx, m.get("states"), path + ("states",), nx, [f"x{i + 1}" for i in range(nx)],
                                   True, STATE_KINDS)
    un, uu, kinds = _signal_names(ctx, m.get("inputs"), path + ("inputs",), nu, [f"u{i + 1}" for i in range(nu)], True)
    default_y = [f"y{i + 1}" for i in range(ny)] if c_given else sn
    yn, yu = _signal_names(ctx, m.get("outputs"), path + ("outputs",), ny, default_y)
    if not c_given and m.get("outputs") is None:
        yu = su
    return sn, su, skinds, un, uu, kinds, yn, yu


def _d_zero(model) -> bool:
    """Whether D = 0 (in every mode of a PWA model)."""
    if isinstance(model, PWAModel):
        return not any(np.any(md.D) for md in model.modes)
    return not np.any(model.D)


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


def _constraints(ctx, m, model) -> Constraints:
    path = ("constraints",)
    _check_keys(ctx, m, path, _CONSTRAINT_KEYS)
    N = ctx.N
    nx, nu, ny = model.n_x, model.n_u, model.n_y
    d_zero = _d_zero(model)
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


def _polytope_rows(ctx, m, path, nx, nu, what="Ex x_k + Eu u_k ≤ rhs"):
    """(Ex, Eu, e) of a ``{states: Ex, inputs: Eu, rhs: e}`` mapping; a missing block is zero."""
    if m.get("states") is None and m.get("inputs") is None:
        raise ctx.err(path, f"give states, inputs or both (the rows {what})")
    Ex = Eu = None
    if m.get("states") is not None:
        Ex = _matrix(ctx, m["states"], path + ("states",), None, nx)
    if m.get("inputs") is not None:
        Eu = _matrix(ctx, m["inputs"], path + ("inputs",), None if Ex is None else Ex.shape[0], nu)
    rows = Ex.shape[0] if Ex is not None else Eu.shape[0]
    if Ex is None or Eu is None:
        _check_implicit_size(ctx, path + ("states" if Ex is None else "inputs",), rows, nx if Ex is None else nu,
                             "the zero block (omitted)")
    Ex = np.zeros((rows, nx)) if Ex is None else Ex
    Eu = np.zeros((rows, nu)) if Eu is None else Eu
    e = _vector(ctx, m["rhs"], path + ("rhs",), rows, broadcast=rows == 1)
    return Ex, Eu, e


def _polytope(ctx, raw, path, nx, nu) -> Polytope:
    m = _mapping(ctx, raw, path)
    _check_keys(ctx, m, path, _POLY_KEYS, _POLY_REQUIRED)
    Ex, Eu, e = _polytope_rows(ctx, m, path, nx, nu)
    N = ctx.N
    hi, label = (N, "N") if not np.any(Eu) else (N - 1, "N-1")
    steps = _steps(ctx, m, path, StepRange(0, N - 1), hi, label)
    return Polytope(freeze(np.ascontiguousarray(Ex)), freeze(np.ascontiguousarray(Eu)), freeze(e), steps)


def _penalty(ctx, raw, path, n, hi, hi_label, allow_reference=True, norm=2, keep=None):
    """A penalty and whether its weight makes it strictly convex.

    Norm 2: W symmetric PSD; "strictly convex" means W[keep][:, keep] is PD
    (``keep``: the continuous components; all when ``None``). Norm 1/∞: W any
    m×n matrix, no definiteness (the flag is False).
    """
    m = _mapping(ctx, raw, path)
    _check_keys(ctx, m, path, _PENALTY_KEYS if allow_reference else _DU_PENALTY_KEYS, _PENALTY_REQUIRED)
    if norm == 2:
        W, pd = _weight(ctx, m["weight"], path + ("weight",), n)
        if keep is not None:
            pd = _is_pd(W[np.ix_(keep, keep)])
    else:
        W, pd = _linear_weight(ctx, m["weight"], path + ("weight",), n), False
    free = False
    ref = np.zeros(n)
    r = m.get("reference")
    if isinstance(r, str) and r.strip() == "free":
        free = True
    elif r is not None:
        ref = _vector(ctx, r, path + ("reference",), n, broadcast=True)
    steps = _steps(ctx, m, path, StepRange(0, ctx.N - 1), hi, hi_label)
    return Penalty(freeze(np.ascontiguousarray(W)), steps, freeze(ref), free), pd


def _is_pd(W) -> bool:
    if W.size == 0:
        return True
    eig = np.linalg.eigvalsh(0.5 * (W + W.T))
    scale = float(np.max(np.abs(eig)))
    return bool(float(np.min(eig)) > PSD_TOL * scale)


def _objective(ctx, m, model, delta_u_form: bool, kinds=None) -> Objective:
    path = ("objective",)
    _check_keys(ctx, m, path, _OBJECTIVE_KEYS)
    N = ctx.N
    nx, nu, ny = model.n_x, model.n_u, model.n_y
    norm = _norm(ctx, m.get("norm"), path + ("norm",))
    d_zero = _d_zero(model)
    # only the continuous inputs need a strictly convex cost (binary/integer ones are fixed per sequence)
    keep = None
    if kinds is not None and any(k != "continuous" for k in kinds):
        keep = [i for i, k in enumerate(kinds) if k == "continuous"]
    pens, pd = {}, {}
    if m.get("states") is not None:
        pens["states"], pd["states"] = _penalty(ctx, m["states"], path + ("states",), nx, N, "N", norm=norm)
    if m.get("outputs") is not None:
        hi, label = (N, "N") if d_zero else (N - 1, "N-1")
        pens["outputs"], pd["outputs"] = _penalty(ctx, m["outputs"], path + ("outputs",), ny, hi, label, norm=norm)
    if m.get("inputs") is not None:
        pens["inputs"], pd["inputs"] = _penalty(ctx, m["inputs"], path + ("inputs",), nu, N - 1, "N-1", norm=norm, keep=keep)
    if m.get("delta_u") is not None:
        pens["delta_u"], pd["delta_u"] = _penalty(
            ctx, m["delta_u"], path + ("delta_u",), nu, N - 1, "N-1", allow_reference=False, norm=norm, keep=keep
        )

    if norm == 2 and (keep is None or keep):
        _check_convex(ctx, pens, pd, delta_u_form)
    terminal, source = _terminal(ctx, m, path + ("terminal",), model, pens, delta_u_form, norm)
    return Objective(norm=norm, terminal=terminal, terminal_source=source, **pens)


_NORM_EXPECTED = "expected 2 (quadratic cost), 1 or inf (linear cost)"


def _norm(ctx, v, path):
    """``objective.norm``: 2 (default), 1 or ``math.inf`` (``inf``, ``infinity``, ``.inf``)."""
    if v is None:
        return 2
    if isinstance(v, (bool, np.bool_)):
        raise ctx.err(path, f"{_NORM_EXPECTED}, got {_describe(v)}")
    if isinstance(v, str) and v.strip().lower() in ("inf", "infinity", "+inf", "+infinity"):
        x = math.inf
    elif isinstance(v, (int, float, str, np.integer, np.floating)):
        try:
            x = _number(ctx, v, path, allow_inf=True)
        except ProblemFileError:
            raise ctx.err(path, f"{_NORM_EXPECTED}, got {_describe(v)}") from None
    else:
        raise ctx.err(path, f"{_NORM_EXPECTED}, got {_describe(v)}")
    if x == 2 or x == 1:
        return int(x)
    if x == math.inf:
        return math.inf
    raise ctx.err(path, f"{_NORM_EXPECTED}, got {_describe(v)}")


def _check_convex(ctx, pens, pd, delta_u_form):
    """Every u_k (k = 0..N−1) must be reached by a PD weight (see note 8 in :mod:`empc_cli.loader`)."""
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


def _terminal(ctx, m, path, model, pens, delta_u_form, norm=2):
    v = m.get("terminal")
    if v is None or (isinstance(v, str) and v.strip().lower() == "none"):
        return None, None
    nx = model.n_x
    if isinstance(v, str) and v.strip().lower() == "lqr":
        if norm != 2:
            raise ctx.err(path, "lqr needs norm 2 (give {weight: ...}, an m×n_x matrix, for norm 1/inf)")
        if isinstance(model, PWAModel):
            raise ctx.err(path, "lqr needs an LTI model (give {weight: ...} for a PWA model)")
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
        _check_keys(ctx, mm, path, _TERMINAL_KEYS, _TERMINAL_REQUIRED)
        if norm != 2:
            P = _linear_weight(ctx, mm["weight"], path + ("weight",), nx)
        else:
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


def _parameters(ctx, raw, model, units, objective, delta_u_form, state_kinds=(), initial=None):
    """θ: ``(parameters, initial_state)``.

    Without ``initial`` (the file's ``initial_state``) θ is the states, then
    u_prev (Δu forms), then the free references, in that order, and the
    parameters section gives each its bounds (a parameter of an integer state
    is integer). With ``initial`` θ is the parameters in the order the file
    lists them: the u_prev and free-reference names keep their meaning, every
    other name is a measured *signal*, and ``initial`` gives x_0 as affine
    expressions of them (see :func:`_initial_state`).
    """
    path = ("parameters",)
    # θ: (name, kind, index, signal, unit, origin path)
    theta = []
    if initial is None:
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
    if initial is not None:
        known = {t[0]: t for t in theta}
        ordered = []
        for k in m:
            _name(ctx, k, path + (k,))
            if k in ctx.names:
                raise ctx.err(path + (k,), f"{k!r} is also a constant; rename one (expressions could not tell them apart)")
            ordered.append(known.get(k, (k, "signal", len(ordered), "", "", path + (k,))))
        theta = ordered
    else:
        for k in m:
            if k not in seen:
                close = difflib.get_close_matches(k, valid, n=1)
                hint = f"did you mean {close[0]!r}?" if close else f"θ is {', '.join(valid)}"
                raise ctx.err(path + (k,), f"unknown parameter; {hint}")
    missing = [n for n in valid if n not in m]
    if missing:
        raise ctx.err(path, "missing bounds for " + ", ".join(repr(n) for n in missing))

    params = []
    for pos, (name, kind, idx, sig, unit, _origin) in enumerate(theta):
        p = path + (name,)
        v = _as_list(m[name])
        integer = kind == "state" and len(state_kinds) > idx and state_kinds[idx] == "integer"
        if isinstance(v, Mapping):
            _mapping(ctx, v, p)
            _check_keys(ctx, v, p, _PARAM_BOUND_KEYS, _PARAM_BOUND_REQUIRED)
            lo = _number(ctx, v["min"], p + ("min",), allow_inf=True)
            hi = _number(ctx, v["max"], p + ("max",), allow_inf=True)
            if v.get("type") is not None:
                t = v["type"]
                if not isinstance(t, str) or t not in STATE_KINDS:
                    raise ctx.err(p + ("type",), f"expected one of {', '.join(STATE_KINDS)}, got {_describe(t)}")
                if integer and t != "integer":
                    raise ctx.err(p + ("type",), f"state {name!r} is integer (model.states), so its parameter is too")
                integer = t == "integer"
        elif _is_seq(v) and len(v) == 2:
            lo = _number(ctx, v[0], p + (0,), allow_inf=True)
            hi = _number(ctx, v[1], p + (1,), allow_inf=True)
        else:
            raise ctx.err(p, f"expected [lo, hi] or {{min: lo, max: hi}}, got {_describe(v)}")
        if math.isinf(lo) or math.isinf(hi):
            raise ctx.err(p, "bounds must be finite (every parameter needs a finite [lo, hi])")
        if lo > hi:
            raise ctx.err(p, f"lower bound {lo:g} > upper bound {hi:g}")
        if integer and math.ceil(lo) > math.floor(hi):
            raise ctx.err(p, f"integer parameter {name!r} has no integer value in [{lo:g}, {hi:g}]")
        params.append(Parameter(name, lo, hi, kind, pos if kind == "signal" else idx, sig, unit, integer))
    params = tuple(params)
    if initial is None:
        return params, None
    return params, _initial_state(ctx, initial, model, state_kinds, params)


#: Affinity of ``initial_state`` expressions is checked at this many seeded points.
_AFFINE_CHECKS = 3


def _initial_state(ctx, raw, model, state_kinds, params):
    """``(M, m)`` with x_0 = M θ + m from ``initial_state: {state: expression}``.

    Each expression may use the parameters and constants; it must be affine in
    the parameters (checked at seeded points). An integer state needs integer
    coefficients and may use integer parameters only.
    """
    from .expressions import ExpressionError, evaluate

    path = ("initial_state",)
    m = _mapping(ctx, raw, path)
    names = list(model.state_names)
    for k in m:
        if k not in names:
            close = difflib.get_close_matches(str(k), names, n=1)
            hint = f"did you mean {close[0]!r}?" if close else f"the states are {', '.join(names)}"
            raise ctx.err(path + (k,), f"not a state; {hint}")
    missing = [n for n in names if n not in m]
    if missing:
        raise ctx.err(path, "missing an expression for " + ", ".join(repr(n) for n in missing))
    pnames = [p.name for p in params]
    n_theta = len(pnames)
    rng = np.random.default_rng(0)
    M, m0 = np.zeros((len(names), n_theta)), np.zeros(len(names))
    for j, sname in enumerate(names):
        p = path + (sname,)
        text = m[sname]
        if isinstance(text, bool) or not isinstance(text, (str, int, float)):
            raise ctx.err(p, f"expected an expression of the parameters such as \"p - p_ref\", got {_describe(text)}")
        text = str(text)

        def at(theta, text=text, p=p):
            env = dict(ctx.names)
            env.update(zip(pnames, (float(t) for t in theta)))
            try:
                return evaluate(text, env)
            except ExpressionError as exc:
                raise ctx.err(p, str(exc)) from None

        m0[j] = at(np.zeros(n_theta))
        for i in range(n_theta):
            e = np.zeros(n_theta)
            e[i] = 1.0
            M[j, i] = at(e) - m0[j]
        for _ in range(_AFFINE_CHECKS):
            t = rng.uniform(-10.0, 10.0, n_theta)
            want = M[j] @ t + m0[j]
            got = at(t)
            if not abs(got - want) <= 1e-9 * max(1.0, abs(want), float(np.abs(M[j]).sum()) * 10):
                raise ctx.err(p, "must be affine in the parameters (a sum of constant multiples of them plus a constant)")
        if not (np.all(np.isfinite(M[j])) and math.isfinite(m0[j])):
            raise ctx.err(p, "not finite")
        if len(state_kinds) > j and state_kinds[j] == "integer":
            if not (np.allclose(M[j], np.round(M[j]), rtol=0, atol=1e-12) and abs(m0[j] - round(m0[j])) <= 1e-12):
                raise ctx.err(p, f"integer state {sname!r} needs integer coefficients")
            for i in np.flatnonzero(M[j]):
                if not params[i].integer:
                    raise ctx.err(p, f"integer state {sname!r} depends on {pnames[i]!r}, which is not an integer parameter (give it type: integer)")
            M[j], m0[j] = np.round(M[j]), round(m0[j])
    return freeze(M), freeze(m0)
