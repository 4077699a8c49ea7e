"""PWA models (``model.modes``) and the checks of hybrid problems, for the YAML loader.

:func:`_modes` reads the list of modes of a piecewise-affine model, each with
its own ``A, B, f, C, D`` and a ``domain`` (bounds on states/inputs and
polytopes ``Ex x + Eu u ≤ rhs``), into :class:`~empc_cli.problem.Mode`
objects whose domain is collected as rows ``Ex x + Eu u ≤ e``: for each
``min``/``max`` block, component by component, the row of a finite ``min``
(``−x_i ≤ −min_i``) then the row of a finite ``max`` (``x_i ≤ max_i``); states
before inputs; then the ``polytopes`` rows in order. Infinite sides are dropped.

:func:`_check_hybrid` runs once constraints and parameters are known:

* input kinds: an integer input needs finite ``constraints.inputs`` bounds at
  every step 0..N−1; a binary input's bounds must admit 0 or 1;
* each mode's domain must be non-empty, every two domains may meet only on a
  boundary (the Chebyshev radius of their intersection is ≤ 1e-9), and the
  domains must cover the state/input box — all within the *box* the problem
  can visit at steps 0..N−1: the hull of the θ box of x_0 and the state
  bounds, the input bounds, and [0, 1] for binary inputs; when bounds do not
  cover every step that side is unbounded. With binary/integer inputs the
  three checks run on every combination of their values (the slice of each
  domain at those values; a domain is empty when it is empty in every
  slice), so ``u ≤ 0.5``/``u ≥ 0.5`` are fine and ``u ≤ 0``/``u ≥ 0`` overlap
  at u = 0. Beyond :data:`MAX_COMBINATIONS` combinations the checks run once
  on the relaxation (discrete inputs treated as continuous in their box);
  likewise when the overlap checks would exceed :data:`MAX_LPS` LPs. The
  coverage search (a recursive set difference) gives up silently after
  :data:`MAX_LPS` LPs (coverage then unproven, not refuted).

The domains of all modes together have at most :data:`MAX_DOMAIN_ROWS` rows
(bounds the size of those LPs; their number is bounded by :data:`MAX_LPS`).

LPs are solved with ``scipy.optimize.linprog(method="highs")``.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from .arrays import freeze
from .errors import ProblemFileError
from .problem import Mode, PWAModel
from .schema import _as_list, _check_gain, _check_keys, _describe, _is_seq, _mapping, _matrix, _name, _vector
from .sections import _check_implicit_size, _polytope_rows

MAX_MODES = 64
MAX_COMBINATIONS = 256
MAX_LPS = 5_000  # budget per check (overlaps: slices × pairs; coverage: set-difference nodes)
MAX_DOMAIN_ROWS = 1_000  # rows Ex x + Eu u ≤ e of all mode domains together (bounds the LP sizes)
CHEBYSHEV_TOL = 1e-9

_MODE_KEYS = ("name", "A", "B", "f", "C", "D", "domain")
_MODE_REQUIRED = ("A", "B", "domain")
_DOMAIN_KEYS = ("states", "inputs", "polytopes")
_DOMAIN_BOUND_KEYS = ("min", "max")
_DOMAIN_POLY_KEYS = ("states", "inputs", "rhs")
_DOMAIN_POLY_REQUIRED = ("rhs",)


# ---------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------
def _modes(ctx, raw, path):
    """The modes of ``model.modes``; returns ``(modes, c_given)``."""
    items = _as_list(raw)
    if not _is_seq(items):
        raise ctx.err(path, f"expected a list of modes ({{name, A, B, f, C, D, domain}} items), got {_describe(items)}")
    if len(items) < 2:
        raise ctx.err(path, f"expected at least 2 modes, got {len(items)} (a single mode is an LTI model: give A, B, ... directly under model)")
    if len(items) > MAX_MODES:
        raise ctx.err(path, f"at most {MAX_MODES} modes, got {len(items)}")
    modes, names = [], []
    rows = 0
    nx = nu = ny = None
    c_given = None
    for i, item in enumerate(items):
        p = path + (i,)
        m = _mapping(ctx, item, p)
        _check_keys(ctx, m, p, _MODE_KEYS, _MODE_REQUIRED)
        name = f"mode{i + 1}" if m.get("name") is None else _name(ctx, m["name"], p + ("name",))
        if name in names:
            raise ctx.err(p + ("name",), f"duplicate mode name {name!r}")
        names.append(name)
        A = _matrix(ctx, m["A"], p + ("A",), nx, nx)
        if nx is None:
            if A.shape[0] != A.shape[1]:
                raise ctx.err(p + ("A",), f"expected a square matrix, got {A.shape[0]}×{A.shape[1]}")
            nx = A.shape[0]
        _check_gain(ctx, A, p + ("A",))
        B = _matrix(ctx, m["B"], p + ("B",), nx, nu)
        nu = B.shape[1]
        has_c = m.get("C") is not None
        if c_given is None:
            c_given = has_c
        elif has_c != c_given:
            if has_c:
                raise ctx.err(p + ("C",), "model.modes[0] omits C (C = I); give C in every mode or in none")
            raise ctx.err(p + ("C",), "required: model.modes[0] gives C; give C in every mode or in none")
        C = _matrix(ctx, m["C"], p + ("C",), ny, nx) if has_c else np.eye(nx)
        ny = C.shape[0]
        if m.get("D") is None:
            _check_implicit_size(ctx, p + ("D",), ny, nu, "D (zero when omitted)")
        D = np.zeros((ny, nu)) if m.get("D") is None else _matrix(ctx, m["D"], p + ("D",), ny, nu)
        f = np.zeros(nx) if m.get("f") is None else _vector(ctx, m["f"], p + ("f",), nx)
        Ex, Eu, e = _domain(ctx, m["domain"], p + ("domain",), nx, nu)
        rows += e.size
        if rows > MAX_DOMAIN_ROWS:
            raise ctx.err(p + ("domain",), f"too many domain rows ({rows} in modes 1..{i + 1}; the limit is {MAX_DOMAIN_ROWS} for all modes together)")
        modes.append(Mode(*(freeze(np.ascontiguousarray(a)) for a in (A, B, f, C, D, Ex, Eu, e)), name=name))
    return tuple(modes), bool(c_given)


def _domain(ctx, raw, path, nx, nu):
    """A mode's domain as rows ``(Ex, Eu, e)`` (see the module docstring for the order)."""
    m = _mapping(ctx, raw, path)
    _check_keys(ctx, m, path, _DOMAIN_KEYS)
    if all(m.get(k) is None for k in _DOMAIN_KEYS):
        raise ctx.err(path, "give states, inputs or polytopes (the set of (x, u) where this mode applies)")
    rows, rhs = [], []
    for sig, n, off in (("states", nx, 0), ("inputs", nu, nx)):
        if m.get(sig) is None:
            continue
        bp = path + (sig,)
        b = _mapping(ctx, m[sig], bp)
        _check_keys(ctx, b, bp, _DOMAIN_BOUND_KEYS)
        if b.get("min") is None and b.get("max") is None:
            raise ctx.err(bp, "give min, max or both")
        lb = np.full(n, -np.inf) if b.get("min") is None else _vector(ctx, b["min"], bp + ("min",), n, True, True)
        ub = np.full(n, np.inf) if b.get("max") is None else _vector(ctx, b["max"], bp + ("max",), n, True, True)
        for i in range(n):
            if lb[i] == np.inf:
                raise ctx.err(bp + ("min", i), "min is +inf (the domain would be empty)")
            if ub[i] == -np.inf:
                raise ctx.err(bp + ("max", i), "max is -inf (the domain would be empty)")
            if lb[i] > ub[i]:
                raise ctx.err(bp + ("min", i), f"min {lb[i]:g} > max {ub[i]:g}")
            for sign, val in ((-1.0, lb[i]), (1.0, ub[i])):
                if math.isfinite(val):
                    row = np.zeros(nx + nu)
                    row[off + i] = sign
                    rows.append(row)
                    rhs.append(sign * val)
    if m.get("polytopes") is not None:
        pp = path + ("polytopes",)
        items = _as_list(m["polytopes"])
        if not _is_seq(items):
            raise ctx.err(pp, f"expected a list of {{states, inputs, rhs}} items, got {_describe(items)}")
        for j, item in enumerate(items):
            H, h = _domain_polytope(ctx, item, pp + (j,), nx, nu)
            rows.extend(H)
            rhs.extend(h)
    H = np.array(rows, dtype=float).reshape(-1, nx + nu)
    return H[:, :nx], H[:, nx:], np.array(rhs, dtype=float)


def _domain_polytope(ctx, raw, path, nx, nu):
    m = _mapping(ctx, raw, path)
    _check_keys(ctx, m, path, _DOMAIN_POLY_KEYS, _DOMAIN_POLY_REQUIRED)
    Ex, Eu, e = _polytope_rows(ctx, m, path, nx, nu, "Ex x + Eu u ≤ rhs")
    return np.hstack([Ex, Eu]), e


# ---------------------------------------------------------------------------
# checks once constraints and parameters are known
# ---------------------------------------------------------------------------
def _check_hybrid(ctx, model, kinds, constraints, params, N, initial=None):
    _check_kinds(ctx, model, kinds, constraints, N)
    if isinstance(model, PWAModel):
        _check_domains(ctx, model, kinds, _box(model, kinds, constraints, params, N, initial))


def _covers_all_steps(bounds, first, last) -> bool:
    return bounds is not None and bounds.steps.first <= first and bounds.steps.last >= last


def _check_kinds(ctx, model, kinds, constraints, N):
    ib = constraints.inputs
    cp = ("constraints", "inputs")
    for i, (name, kind) in enumerate(zip(model.input_names, kinds)):
        if kind == "continuous":
            continue
        line = ctx.line(cp) if ib is not None else ctx.line(("model", "inputs", i))
        lo, hi = (float(ib.lb[i]), float(ib.ub[i])) if ib is not None else (-math.inf, math.inf)
        if kind == "binary":
            if ib is not None and not (lo <= 0 <= hi or lo <= 1 <= hi):
                raise ProblemFileError(ctx.file, "constraints.inputs", f"binary input {name!r} can be neither 0 nor 1 within its bounds [{lo:g}, {hi:g}]", line)
            continue
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ProblemFileError(ctx.file, "constraints.inputs", f"integer input {name!r} needs finite min and max", line)
        if not _covers_all_steps(ib, 0, N - 1):
            raise ProblemFileError(
                ctx.file, "constraints.inputs.steps",
                f"integer input {name!r} needs bounds at every step 0..N-1, got [{ib.steps.first}, {ib.steps.last}]",
                ctx.line(cp + ("steps",)),
            )
        if math.ceil(lo) > math.floor(hi):
            raise ProblemFileError(ctx.file, "constraints.inputs", f"integer input {name!r} has no integer value in [{lo:g}, {hi:g}]", line)


def _box(model, kinds, constraints, params, N, initial=None):
    """Bounds on (x_k, u_k) for k = 0..N−1 (see the module docstring).

    With ``initial`` (x_0 = M θ + m) the box of x_0 is the image of the θ box.
    """
    nx, nu = model.n_x, model.n_u
    xlo, xhi = np.full(nx, np.inf), np.full(nx, -np.inf)
    if initial is not None:
        M, m0 = (np.asarray(a, float) for a in initial)
        tlo = np.array([p.lb for p in params], float)
        thi = np.array([p.ub for p in params], float)
        xlo = m0 + np.where(M > 0, M * tlo, M * thi).sum(axis=1)
        xhi = m0 + np.where(M > 0, M * thi, M * tlo).sum(axis=1)
    for p in params:
        if p.kind == "state":
            xlo[p.index], xhi[p.index] = p.lb, p.ub
    if N > 1:
        sb = constraints.states
        slo, shi = (sb.lb, sb.ub) if _covers_all_steps(sb, 1, N - 1) else (np.full(nx, -np.inf), np.full(nx, np.inf))
        xlo, xhi = np.minimum(xlo, slo), np.maximum(xhi, shi)
    ib = constraints.inputs
    if _covers_all_steps(ib, 0, N - 1):
        ulo, uhi = np.array(ib.lb, dtype=float), np.array(ib.ub, dtype=float)
    else:
        ulo, uhi = np.full(nu, -np.inf), np.full(nu, np.inf)
    for i, k in enumerate(kinds):
        if k == "binary":
            ulo[i], uhi[i] = max(ulo[i], 0.0), min(uhi[i], 1.0)
    return np.concatenate([xlo, ulo]), np.concatenate([xhi, uhi])


def _box_rows(lo, hi):
    n = lo.size
    rows, rhs = [], []
    for i in range(n):
        for sign, val in ((-1.0, lo[i]), (1.0, hi[i])):
            if math.isfinite(val):
                r = np.zeros(n)
                r[i] = sign
                rows.append(r)
                rhs.append(sign * val)
    return np.array(rows).reshape(-1, n), np.array(rhs, dtype=float)


def _lp(c, H, h, bounds):
    from scipy.optimize import linprog

    if H.shape[0] == 0:
        H, h = None, None
    return linprog(c, A_ub=H, b_ub=h, bounds=bounds, method="highs")


def _chebyshev(H, h):
    """(radius capped at 1, centre) of {z : H z ≤ h}; radius −1 when empty, None on solver failure."""
    n = H.shape[1]
    with np.errstate(all="ignore"):
        amax = np.max(np.abs(H), axis=1) if H.size else np.zeros(H.shape[0])
        pre = np.where(amax > 0, amax, 1.0)
        H, h = H / pre[:, None], h / pre
        norms = np.linalg.norm(H, axis=1)
        scale = np.where(norms > 0, norms, 1.0)
        A = np.hstack([H / scale[:, None], (norms > 0)[:, None].astype(float)])
        b = h / scale
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(b))):
        return None, None
    c = np.zeros(n + 1)
    c[-1] = -1.0
    res = _lp(c, A, b, [(None, None)] * n + [(0.0, 1.0)])
    if res.status == 2:
        return -1.0, None
    if res.status != 0:
        return None, None
    return float(res.x[-1]), res.x[:n]


def _rows(mode):
    return np.hstack([np.array(mode.Ex), np.array(mode.Eu)]), np.array(mode.e, dtype=float)


def _slices(model, kinds, lo, hi):
    """The domains restricted to each combination of the binary/integer input values.

    Yields ``(fixed, cols, Hb, hb, pieces)``: ``fixed`` maps the discrete
    coordinates of z = (x, u) to their values, ``cols`` are the remaining
    (continuous) coordinates, ``Hb z ≤ hb`` the box on them and ``pieces`` the
    mode domains ``(H, h)`` on them. With more than :data:`MAX_COMBINATIONS`
    combinations (or no discrete input) a single relaxed slice over all of z.
    """
    nx = model.n_x
    disc = [nx + i for i, k in enumerate(kinds) if k != "continuous"]
    values = [range(int(math.ceil(lo[d])), int(math.floor(hi[d])) + 1) for d in disc]
    n_comb = math.prod(len(v) for v in values)
    m = len(model.modes)
    relaxed = not disc or n_comb > MAX_COMBINATIONS or n_comb * m * (m + 1) // 2 > MAX_LPS
    rows = [_rows(md) for md in model.modes]
    seen = set()
    for combo in [()] if relaxed else itertools.product(*values):
        fixed = dict(zip(disc, combo))
        cols = [d for d in range(lo.size) if d not in fixed]
        Hb, hb = _box_rows(lo[cols], hi[cols])
        pieces = []
        for H, h in rows:
            shift = sum((H[:, d] * v for d, v in fixed.items()), np.zeros(H.shape[0]))
            pieces.append((H[:, cols], h - shift))
        key = tuple(a.tobytes() for piece in pieces for a in piece)
        if key in seen:  # the same slice as an earlier combination (domains independent of these values)
            continue
        seen.add(key)
        yield fixed, cols, Hb, hb, pieces


def _at(model, fixed, point=None):
    names = list(model.state_names) + list(model.input_names)
    vals = dict(fixed)
    vals.update(point or {})
    return ", ".join(f"{names[d]} = {vals[d] + 0.0:.6g}" for d in sorted(vals))


def _check_domains(ctx, model, kinds, box):
    """Non-empty, pairwise non-overlapping domains that cover the box (see the module docstring)."""
    lo, hi = box
    m = len(model.modes)
    slices = list(_slices(model, kinds, lo, hi))
    radii = []
    for _fixed, _cols, Hb, hb, pieces in slices:
        radius = []
        for i, (H, h) in enumerate(pieces):
            r, _ = _chebyshev(np.vstack([H, Hb]), np.concatenate([h, hb]))
            if r is None:
                raise ctx.err(("model", "modes", i, "domain"), "could not be checked (the LP solver failed)")
            radius.append(r)
        radii.append(radius)
    for i in range(m):
        if all(radius[i] < 0 for radius in radii):
            raise ctx.err(("model", "modes", i, "domain"), "empty within the state and input bounds (this mode could never be active)")
    for (fixed, _cols, Hb, hb, pieces), radius in zip(slices, radii):
        for j in range(m):
            for i in range(j):
                if radius[i] <= CHEBYSHEV_TOL or radius[j] <= CHEBYSHEV_TOL:
                    continue
                (Hi, hi_), (Hj, hj) = pieces[i], pieces[j]
                r, _ = _chebyshev(np.vstack([Hi, Hj, Hb]), np.concatenate([hi_, hj, hb]))
                path = ("model", "modes", j, "domain")
                if r is None:
                    raise ctx.err(path, f"overlap with mode {model.modes[i].name!r} could not be checked (the LP solver failed)")
                if r > CHEBYSHEV_TOL:
                    where = f" at {_at(model, fixed)}" if fixed else ""
                    raise ctx.err(path, f"overlaps mode {model.modes[i].name!r}{where} (domains may share only boundaries)")
    if model.partial:  # the domains are constraints too: gaps are infeasible, not a mistake
        return
    budget = [MAX_LPS]
    for fixed, cols, Hb, hb, pieces in slices:
        witness = _uncovered_point(Hb, hb, pieces, budget)
        if witness is not None:
            raise ctx.err(
                ("model", "modes"),
                f"the mode domains do not cover the state and input bounds: no mode applies at {_at(model, fixed, dict(zip(cols, witness)))}",
            )


def _uncovered_point(H, h, pieces, budget, depth=0):
    """A point of {H z ≤ h} in none of ``pieces`` (full-dimensionally), or None.

    ``budget[0]`` counts the LPs left; when it runs out the search gives up
    (returns None: coverage is then not proven, only not refuted).
    """
    if budget[0] <= 0:
        return None
    budget[0] -= 1
    r, centre = _chebyshev(H, h)
    if r is None or r <= CHEBYSHEV_TOL:
        return None
    if not pieces:
        return centre
    if depth > 200:
        return None
    P, p = pieces[0]
    rest = pieces[1:]
    # {H z ≤ h} \ P = ∪_j {H z ≤ h, P_1..P_{j-1} satisfied, P_j violated}
    acc_H, acc_h = H, h
    for j in range(P.shape[0]):
        if not np.any(P[j]):
            if p[j] < 0:  # this row is never satisfied: P is empty
                return _uncovered_point(acc_H, acc_h, rest, budget, depth + 1)
            continue
        w = _uncovered_point(np.vstack([acc_H, -P[j]]), np.append(acc_h, -p[j]), rest, budget, depth + 1)
        if w is not None:
            return w
        acc_H, acc_h = np.vstack([acc_H, P[j]]), np.append(acc_h, p[j])
    return None
