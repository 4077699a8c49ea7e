"""The state lattice of an integer-valued hybrid problem and the DP on it.

:class:`Lattice` reads a :class:`~empc_cli.problem.Problem` into the pieces the
DP needs: the discrete *choices* (mode, input value), the split of the states
into non-exogenous (*endo*: the lattice proper), vectorised exogenous
(*vec*: constant, handled as a packed bit axis) and looped exogenous (*loop*:
one DP per initial value), the lattice ranges, and per step and choice the
constraint rows and cost terms in the states, with the input value
substituted. Semantics follow :mod:`empc_cli.compile` exactly: the mode
domain and the output and input bounds hold at k = 0..N−1, state bounds and
polytopes at the steps of their ``steps`` ranges (polytopes with an input
part up to N−1), costs at their ``steps``, the terminal weight on x_N.

:func:`solve_lattice` runs the DP for every looped value (sharing DPs whose
step-by-step data coincide) and returns, per distinct DP, the label of every
initial lattice point: an index into a table of (u₀, J*) pairs, −1 where the
problem is infeasible.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from empc_cli.errors import BackendError
from empc_cli.problem import model_modes

TOL = 1e-9


@dataclass(frozen=True)
class Choice:
    """One discrete choice at a step: a mode and the input value."""

    mode: int
    u: tuple
    name: str


def _integral(a) -> bool:
    a = np.asarray(a, float)
    return bool(np.all(np.abs(a - np.round(a)) <= 1e-9))


class Lattice:
    """See the module docstring. Build with :meth:`from_problem`."""

    @classmethod
    def from_problem(cls, problem, *, max_points: int, max_loops: int) -> "Lattice":
        self = cls()
        self.problem = problem
        m = problem.model
        N = self.N = int(problem.horizon)
        nx, nu = self.nx, self.nu = m.n_x, m.n_u
        self.state_names = tuple(m.state_names)
        kinds = tuple(problem.state_kinds) or ("continuous",) * nx
        cont = [n for n, k in zip(m.state_names, kinds) if k != "integer"]
        if cont:
            raise BackendError(f"reach: every state must be integer (type: integer); {', '.join(map(repr, cont))} is not")
        ikinds = tuple(problem.input_kinds) or ("continuous",) * nu
        cu = [n for n, k in zip(m.input_names, ikinds) if k == "continuous"]
        if cu:
            raise BackendError(f"reach: every input must be binary or integer; {', '.join(map(repr, cu))} is continuous")
        if problem.delta_u_form:
            raise BackendError("reach: Δu formulations (u_prev in θ) are not supported")
        if any(p.kind == "reference" for p in problem.parameters):
            raise BackendError("reach: free references are not supported; give them as parameters and "
                               "write the states relative to them (initial_state)")
        if problem.objective.norm == 2:
            raise BackendError("reach: needs a 1- or ∞-norm cost (objective.norm: 1 or inf)")
        self.norm = problem.objective.norm
        self.modes = model_modes(m)
        maps = problem.theta_maps()
        self.M, self.m0 = (np.asarray(a, float) for a in maps["x0"])
        if not (_integral(self.M) and _integral(self.m0)):
            raise BackendError("reach: x_0 must be an integer combination of the parameters")
        for i in np.flatnonzero(np.any(self.M != 0, axis=0)):
            if not problem.parameters[i].integer:
                raise BackendError(f"reach: parameter {problem.parameters[i].name!r} feeds an integer state "
                                   f"but is not integer (give it type: integer)")
        self.refs = {k: np.asarray(maps[k][1], float) for k in ("r_states", "r_outputs", "r_inputs")}

        # x_0 box: the image of the θ box, rounded inward to integers
        tlo, thi = problem.theta_lb, problem.theta_ub
        M = self.M
        lo = self.m0 + np.where(M > 0, M * tlo, M * thi).sum(axis=1)
        hi = self.m0 + np.where(M > 0, M * thi, M * tlo).sum(axis=1)
        self.x0_lo = np.ceil(lo - TOL).astype(np.int64)
        self.x0_hi = np.floor(hi + TOL).astype(np.int64)

        self._split_states()
        self._choices(ikinds)
        self._ranges(max_points, max_loops)
        return self

    # -- structure ----------------------------------------------------------
    def _split_states(self):
        nx = self.nx
        As = [np.asarray(md.A, float) for md in self.modes]
        Bs = [np.asarray(md.B, float) for md in self.modes]
        fs = [np.asarray(md.f, float) for md in self.modes]
        exo = np.array([all(not np.any(B[j]) for B in Bs) and all(np.array_equal(As[0][j], A[j]) for A in As)
                        and all(fs[0][j] == f[j] for f in fs) for j in range(nx)], bool)
        changed = True
        while changed:
            changed = False
            for j in np.flatnonzero(exo):
                if np.any(As[0][j, ~exo] != 0):
                    exo[j] = False
                    changed = True
        A0, f0 = As[0], fs[0]
        const = np.array([exo[j] and f0[j] == 0 and np.array_equal(A0[j], np.eye(nx)[j]) for j in range(nx)], bool)
        endo = ~exo
        # a looped state whose update reads a constant one makes that one looped too
        changed = True
        while changed:
            changed = False
            for j in np.flatnonzero(exo & ~const):
                reads = np.flatnonzero(const & (A0[j] != 0))
                if reads.size:
                    const[reads] = False
                    changed = True
        # a constant state that the other states' updates read becomes a looped one (its value shifts them)
        for j in np.flatnonzero(const):
            if any(np.any(A[endo, j] != 0) for A in As):
                const[j] = False
        self.exo, self.endo, self.vec, self.loop = exo, endo, const, exo & ~const
        self.A_exo, self.f_exo = A0, f0

    def _choices(self, ikinds):
        p = self.problem
        ib = p.constraints.inputs
        values = []
        for i, k in enumerate(ikinds):
            if k == "binary":
                vals = [0, 1]
            else:
                lo, hi = float(ib.lb[i]), float(ib.ub[i])
                vals = list(range(int(math.ceil(lo)), int(math.floor(hi)) + 1))
            values.append(vals)
        n_u = math.prod(len(v) for v in values)
        if n_u * len(self.modes) > 4096:
            raise BackendError(f"reach: {n_u} input values × {len(self.modes)} modes is too many choices (at most 4096)")
        self.choices = []
        for u in itertools.product(*values):
            for i, md in enumerate(self.modes):
                self.choices.append(Choice(i, tuple(float(x) for x in u), f"{md.name}, u={u}"))

    def _ranges(self, max_points, max_loops):
        p, N = self.problem, self.N
        sb = p.constraints.states
        lo, hi = self.x0_lo.astype(float), self.x0_hi.astype(float)
        if N >= 1:
            covers = sb is not None and sb.steps.first <= 1 and sb.steps.last >= N
            blo = np.asarray(sb.lb, float) if covers else np.full(self.nx, -np.inf)
            bhi = np.asarray(sb.ub, float) if covers else np.full(self.nx, np.inf)
            lo, hi = np.minimum(lo, np.ceil(blo - TOL)), np.maximum(hi, np.floor(bhi + TOL))
        for j in np.flatnonzero(self.endo):
            if not (math.isfinite(lo[j]) and math.isfinite(hi[j])):
                raise BackendError(f"reach: state {self.state_names[j]!r} needs finite bounds at every step 1..N "
                                   f"(constraints.states with steps covering 1..{N})")
        if np.any(self.x0_lo > self.x0_hi):
            raise BackendError("reach: the parameter box contains no integer initial state")
        self.lo = lo.astype(np.int64)
        self.hi = hi.astype(np.int64)
        e = np.flatnonzero(self.endo)
        self.endo_idx, self.vec_idx, self.loop_idx = e, np.flatnonzero(self.vec), np.flatnonzero(self.loop)
        self.endo_size = self.hi[e] - self.lo[e] + 1
        self.E = int(np.prod(self.endo_size)) if e.size else 1
        v = self.vec_idx
        self.vec_size = self.x0_hi[v] - self.x0_lo[v] + 1
        self.Q = int(np.prod(self.vec_size)) if v.size else 1
        if self.E * self.Q > max_points:
            raise BackendError(f"reach: the state lattice has {self.E * self.Q:.3g} points (the limit is {max_points:.3g}); "
                               f"tighten the state bounds or the parameter box")
        n_loop = int(np.prod(self.x0_hi[self.loop_idx] - self.x0_lo[self.loop_idx] + 1)) if self.loop_idx.size else 1
        if n_loop > max_loops:
            raise BackendError(f"reach: {n_loop} values of the looped states "
                               f"{', '.join(self.state_names[j] for j in self.loop_idx)} (the limit is {max_loops})")
        # grid coordinates
        grids = [np.arange(self.lo[j], self.hi[j] + 1) for j in e]
        self.X_endo = (np.stack([g.ravel() for g in np.meshgrid(*grids, indexing="ij")], axis=1).astype(float)
                       if e.size else np.zeros((1, 0)))
        self.strides = np.array([int(np.prod(self.endo_size[i + 1:])) for i in range(e.size)], np.int64)
        vgrids = [np.arange(self.x0_lo[j], self.x0_hi[j] + 1) for j in v]
        self.X_vec = (np.stack([g.ravel() for g in np.meshgrid(*vgrids, indexing="ij")], axis=1).astype(float)
                      if v.size else np.zeros((1, 0)))
        # the x_0 sub-box of the endo lattice (flat indices, in C order of the x_0 ranges)
        sub = [np.arange(self.x0_lo[j], self.x0_hi[j] + 1) - self.lo[j] for j in e]
        self.x0_shape = tuple(len(s) for s in sub)
        if e.size:
            mesh = np.meshgrid(*sub, indexing="ij")
            self.x0_flat = sum(mm.ravel() * s for mm, s in zip(mesh, self.strides)).astype(np.int64)
        else:
            self.x0_flat = np.zeros(1, np.int64)
        self.loop_values = list(itertools.product(*[range(int(self.x0_lo[j]), int(self.x0_hi[j]) + 1)
                                                    for j in self.loop_idx]))

    # -- per step data ------------------------------------------------------
    def rows(self, k: int, c: Choice):
        """``(A, b, ok)``: rows ``A x_k ≤ b`` at step k for choice c; ``ok`` False when c's input is out of bounds."""
        p, N = self.problem, self.N
        cons = p.constraints
        u = np.array(c.u)
        rows, rhs = [], []
        ok = True
        if k < N:
            md = self.modes[c.mode]
            if md.e.size:
                rows.append(np.asarray(md.Ex, float))
                rhs.append(np.asarray(md.e, float) - np.asarray(md.Eu, float) @ u)
            ib = cons.inputs
            if ib is not None and k in ib.steps.steps():
                if np.any(u < np.asarray(ib.lb) - TOL) or np.any(u > np.asarray(ib.ub) + TOL):
                    ok = False
            ob = cons.outputs
            if ob is not None and k in ob.steps.steps():
                C, D = np.asarray(md.C, float), np.asarray(md.D, float)
                for i in range(C.shape[0]):
                    if math.isfinite(ob.ub[i]):
                        rows.append(C[i:i + 1])
                        rhs.append(np.array([ob.ub[i] - D[i] @ u]))
                    if math.isfinite(ob.lb[i]):
                        rows.append(-C[i:i + 1])
                        rhs.append(np.array([D[i] @ u - ob.lb[i]]))
            if cons.delta_u is not None:
                raise BackendError("reach: Δu bounds are not supported")
        sb = cons.states
        if sb is not None and k in sb.steps.steps():
            for i in range(self.nx):
                if math.isfinite(sb.ub[i]):
                    r = np.zeros((1, self.nx))
                    r[0, i] = 1.0
                    rows.append(r)
                    rhs.append(np.array([sb.ub[i]]))
                if math.isfinite(sb.lb[i]):
                    r = np.zeros((1, self.nx))
                    r[0, i] = -1.0
                    rows.append(r)
                    rhs.append(np.array([-sb.lb[i]]))
        for poly in cons.polytopes:
            Eu = np.asarray(poly.Eu, float)
            uses_u = bool(np.any(Eu))
            if k in poly.steps.steps() and not (uses_u and k >= N):
                rows.append(np.asarray(poly.Ex, float))
                rhs.append(np.asarray(poly.e, float) - (Eu @ u if k < N else 0.0))
        if rows:
            return np.vstack(rows), np.concatenate(rhs), ok
        return np.zeros((0, self.nx)), np.zeros(0), ok

    def cost_terms(self, k: int, c: Choice | None):
        """``[(W, L, r)]``: terms ‖W (L x_k + r)‖ at step k for choice c (c None: the terminal terms at N)."""
        obj, N = self.problem.objective, self.N
        terms = []
        pen = obj.states
        if pen is not None and k in pen.steps.steps():
            terms.append((np.asarray(pen.weight, float), np.eye(self.nx), -self.refs["r_states"]))
        if c is not None and k < N:
            u = np.array(c.u)
            md = self.modes[c.mode]
            pen = obj.outputs
            if pen is not None and k in pen.steps.steps():
                terms.append((np.asarray(pen.weight, float), np.asarray(md.C, float),
                              np.asarray(md.D, float) @ u - self.refs["r_outputs"]))
            pen = obj.inputs
            if pen is not None and k in pen.steps.steps():
                terms.append((np.asarray(pen.weight, float), np.zeros((self.nu, self.nx)), u - self.refs["r_inputs"]))
        if k == N and obj.terminal is not None:
            terms.append((np.asarray(obj.terminal, float), np.eye(self.nx), -self.refs["r_states"]))
        return [t for t in terms if np.any(t[0])]

    def successor(self, c: Choice):
        """``(A_endo, shift_loop_matrix, const)``: x⁺_endo = A_ee x_endo + A_el x_loop + const."""
        md = self.modes[c.mode]
        A, B, f = np.asarray(md.A, float), np.asarray(md.B, float), np.asarray(md.f, float)
        e = self.endo_idx
        if np.any(A[np.ix_(e, self.vec_idx)] != 0):  # pragma: no cover - such states are looped (_split_states)
            raise BackendError("reach: internal: an endogenous update reads a vectorised state")
        return A[np.ix_(e, e)], A[np.ix_(e, self.loop_idx)], B[e] @ np.array(c.u) + f[e]

    def loop_trajectory(self, start) -> np.ndarray:
        """Values of the looped states at steps 0..N from ``start``."""
        L = self.loop_idx
        out = np.zeros((self.N + 1, L.size))
        x = np.zeros(self.nx)
        x[L] = start
        for k in range(self.N + 1):
            out[k] = x[L]
            x = self.A_exo @ x + self.f_exo
            x[~self.loop] = 0.0  # only looped states are tracked here (exo rows read exo states only)
        return out


# ---------------------------------------------------------------------------
# the DP
# ---------------------------------------------------------------------------
class _Cache:
    """Grid masks, successor maps and cost grids, keyed by their data (shared by all DPs)."""

    def __init__(self, lat: Lattice):
        self.lat = lat
        self.masks, self.succs, self.costs, self.packed = {}, {}, {}, {}
        self.cost_levels = {}
        self.mask_ids, self.succ_ids, self.cost_ids = {}, {}, {}

    def _lin(self, a):
        """a·x on the (E, Q) grid for the endo and vec parts of a (loop part folded in by the caller)."""
        lat = self.lat
        ve = lat.X_endo @ a[lat.endo_idx] if lat.endo_idx.size else np.zeros(lat.E)
        vv = lat.X_vec @ a[lat.vec_idx] if lat.vec_idx.size else np.zeros(lat.Q)
        return ve, vv

    def mask(self, A, b):
        """Id of the grid mask {A x ≤ b} (loop part already folded into b); None when empty by a scalar row."""
        lat = self.lat
        key = (A.tobytes(), np.round(b, 9).tobytes())
        if key in self.mask_ids:
            return self.mask_ids[key]
        mE = np.ones(lat.E, bool)
        mQ = np.ones(lat.Q, bool)
        mEQ = None
        for a, rhs in zip(A, b):
            ae, av = a[lat.endo_idx], a[lat.vec_idx]
            ne, nv = bool(np.any(ae)), bool(np.any(av))
            if not ne and not nv:
                if rhs < -TOL:
                    self.mask_ids[key] = None
                    return None
                continue
            ve, vv = self._lin(a)
            if ne and not nv:
                mE &= ve <= rhs + TOL
            elif nv and not ne:
                mQ &= vv <= rhs + TOL
            else:
                cur = (ve[:, None] + vv[None, :]) <= rhs + TOL
                mEQ = cur if mEQ is None else (mEQ & cur)
        full = mE[:, None] & mQ[None, :]
        if mEQ is not None:
            full &= mEQ
        i = len(self.masks)
        self.masks[i] = full
        self.mask_ids[key] = i
        return i

    def succ(self, Aee, const):
        """Id of the successor map: flat endo index of x⁺ (E = outside the lattice)."""
        lat = self.lat
        key = (Aee.tobytes(), np.round(const, 9).tobytes())
        if key in self.succ_ids:
            return self.succ_ids[key]
        if lat.endo_idx.size:
            Xn = lat.X_endo @ Aee.T + const
            Xn = np.round(Xn).astype(np.int64)
            lo, hi = lat.lo[lat.endo_idx], lat.hi[lat.endo_idx]
            inside = np.all((Xn >= lo) & (Xn <= hi), axis=1)
            flat = ((Xn - lo) * lat.strides).sum(axis=1)
            idx = np.where(inside, flat, lat.E).astype(np.int64)
        else:
            idx = np.zeros(1, np.int64)
        i = len(self.succs)
        self.succs[i] = idx
        self.succ_ids[key] = i
        return i

    def cost(self, terms, loop_vals, norm):
        """Id of the cost grid Σ ‖W (L x + r)‖ (None when there is no term)."""
        lat = self.lat
        if not terms:
            return None
        parts = []
        for W, L, r in terms:
            WL = W @ L
            wr = W @ r + WL[:, lat.loop_idx] @ loop_vals if lat.loop_idx.size else W @ r
            parts.append((WL, wr))
        key = tuple((WL.tobytes(), np.round(wr, 9).tobytes()) for WL, wr in parts) + (norm,)
        if key in self.cost_ids:
            return self.cost_ids[key]
        total = np.zeros((lat.E, lat.Q))
        for WL, wr in parts:
            vals = []
            for row, c0 in zip(WL, wr):
                ve, vv = self._lin(row)
                vals.append(np.abs(ve[:, None] + vv[None, :] + c0))
            if not vals:
                continue
            total += (np.sum(vals, axis=0) if norm == 1 else np.max(vals, axis=0))
        i = len(self.costs)
        self.costs[i] = total
        self.cost_ids[key] = i
        return i


def _split_rows(lat: Lattice, A, b):
    """(scalar loop rows, rest): rows reading only looped states are gates on the looped values."""
    if not lat.loop_idx.size or not A.shape[0]:
        return (np.zeros((0, lat.loop_idx.size)), np.zeros(0)), (A, b)
    other = np.ones(lat.nx, bool)
    other[lat.loop_idx] = False
    scalar = ~np.any(A[:, other] != 0, axis=1)
    return (A[scalar][:, lat.loop_idx], b[scalar]), (A[~scalar], b[~scalar])


class _Steps:
    """Per step and choice the static data (rows split into gates and grid rows, successor, costs)."""

    def __init__(self, lat: Lattice, cache: "_Cache"):
        self.lat, self.cache = lat, cache
        self.per_step = []
        for k in range(lat.N):
            data = []
            for ci, c in enumerate(lat.choices):
                A, b, ok = lat.rows(k, c)
                if not ok:
                    continue
                gates, (Ag, bg) = _split_rows(lat, A, b)
                Aee, Ael, const = lat.successor(c)
                loop_rows = Ag[:, lat.loop_idx] if lat.loop_idx.size else np.zeros((Ag.shape[0], 0))
                data.append((ci, gates, Ag, bg, loop_rows, Aee, Ael, const, lat.cost_terms(k, c)))
            self.per_step.append(data)
        A, b, _ok = lat.rows(lat.N, lat.choices[0])
        gates, (Ag, bg) = _split_rows(lat, A, b)
        loop_rows = Ag[:, lat.loop_idx] if lat.loop_idx.size else np.zeros((Ag.shape[0], 0))
        self.terminal = (gates, Ag, bg, loop_rows, lat.cost_terms(lat.N, None))

    def _grid_mask(self, Ag, bg, loop_rows, loop_vals):
        if self.lat.loop_idx.size and Ag.shape[0]:
            bg = bg - loop_rows @ loop_vals
            Ag = Ag.copy()
            Ag[:, self.lat.loop_idx] = 0.0
        return self.cache.mask(Ag, bg)

    def at(self, k: int, loop_vals):
        """Per allowed choice at step k: (choice index, mask id, successor id, cost id)."""
        lat, cache = self.lat, self.cache
        out = []
        for ci, (gA, gb), Ag, bg, loop_rows, Aee, Ael, const, terms in self.per_step[k]:
            if gb.size and np.any(gA @ loop_vals > gb + TOL):
                continue
            mid = self._grid_mask(Ag, bg, loop_rows, loop_vals)
            if mid is None:
                continue
            sid = cache.succ(Aee, const + (Ael @ loop_vals if lat.loop_idx.size else 0.0))
            cid = cache.cost(terms, loop_vals, lat.norm)
            out.append((ci, mid, sid, cid))
        return tuple(out)

    def end(self, loop_vals):
        """(mask id, cost id) of step N (mask None: no terminal state allowed)."""
        (gA, gb), Ag, bg, loop_rows, terms = self.terminal
        if gb.size and np.any(gA @ loop_vals > gb + TOL):
            return None, None
        return self._grid_mask(Ag, bg, loop_rows, loop_vals), self.cache.cost(terms, loop_vals, self.lat.norm)


def _run_dp(lat: Lattice, cache: _Cache, steps, terminal, table: dict):
    """One DP (a looped value's step data); returns labels on the x_0 sub-box (E0, Q)."""
    E, Q = lat.E, lat.Q
    viability = terminal[1] is None and all(cid is None for data in steps[1:] for (_c, _m, _s, cid) in data)
    tmask_id, tcost_id = terminal
    if viability:
        packed = cache.packed

        def pk(mid):
            if mid not in packed:
                packed[mid] = np.packbits(cache.masks[mid], axis=1)
            return packed[mid]

        Qb = (Q + 7) // 8
        V = np.zeros((E + 1, Qb), np.uint8)
        if tmask_id is not None:
            V[:E] = pk(tmask_id)
        for k in range(lat.N - 1, 0, -1):
            new = np.zeros((E + 1, Qb), np.uint8)
            acc = new[:E]
            for _ci, mid, sid, _cid in steps[k]:
                acc |= pk(mid) & V[cache.succs[sid]]
            V = new
        Vf = np.where(np.unpackbits(V, axis=1, count=Q).astype(bool), 0.0, np.inf)
    else:
        Vf = np.full((E + 1, Q), np.inf)
        if tmask_id is not None:
            Vf[:E] = np.where(cache.masks[tmask_id], cache.costs[tcost_id] if tcost_id is not None else 0.0, np.inf)
        for k in range(lat.N - 1, 0, -1):
            new = np.full((E + 1, Q), np.inf)
            for _ci, mid, sid, cid in steps[k]:
                val = Vf[cache.succs[sid]]
                if cid is not None:
                    val = val + cache.costs[cid]
                np.minimum(new[:E], np.where(cache.masks[mid], val, np.inf), out=new[:E])
            Vf = new
    rows = lat.x0_flat
    best = np.full((rows.size, Q), np.inf)
    arg = np.full((rows.size, Q), -1, np.int64)
    for ci, mid, sid, cid in steps[0]:
        val = Vf[cache.succs[sid][rows]]
        if cid is not None:
            val = val + cache.costs[cid][rows]
        val = np.where(cache.masks[mid][rows], val, np.inf)
        fin = np.isfinite(best)
        margin = 1e-9 * np.maximum(1.0, np.abs(np.where(fin, best, 0.0)))
        better = np.isfinite(val) & (~fin | (val < np.where(fin, best, 0.0) - margin))  # ties keep the earlier choice
        best = np.where(better, val, best)
        arg = np.where(better, ci, arg)
    labels = np.full(arg.shape, -1, np.int64)
    feas = arg >= 0
    if viability:  # J = ℓ_0 of the chosen input: label by (choice, value of its cost grid), cached per grid
        for ci, mid, sid, cid in steps[0]:
            sel = arg == ci
            if not sel.any():
                continue
            if cid is None:
                labels[sel] = table.setdefault((lat.choices[ci].u, 0.0), len(table))
                continue
            if cid not in cache.cost_levels:
                vals, inv = np.unique(np.round(cache.costs[cid][rows], 9), return_inverse=True)
                cache.cost_levels[cid] = (vals, inv.reshape(rows.size, Q))
            vals, inv = cache.cost_levels[cid]
            ids = np.array([table.setdefault((lat.choices[ci].u, float(v)), len(table)) for v in vals], np.int64)
            labels[sel] = ids[inv[sel]]
    elif feas.any():
        Jr = np.round(best[feas], 9)
        Jvals, Jidx = np.unique(Jr, return_inverse=True)
        code = arg[feas] * len(Jvals) + Jidx.ravel()
        codes, inv = np.unique(code, return_inverse=True)
        ids = np.empty(len(codes), np.int64)
        for j, cd in enumerate(codes):
            c, ji = divmod(int(cd), len(Jvals))
            ids[j] = table.setdefault((lat.choices[c].u, float(Jvals[ji])), len(table))
        labels[feas] = ids[inv.ravel()]
    return labels


def solve_lattice(lat: Lattice, progress=None):
    """Run the DP for every looped value; ``(labels, table, stats)``.

    ``labels`` is ``{loop value tuple: array}`` with the same array object for
    values whose DPs coincide; each array has shape ``x0_shape + (Q,)`` over
    the x_0 box of the endo and vec states; ``table`` lists the (u₀, J) pairs.
    """
    cache = _Cache(lat)
    steps_data = _Steps(lat, cache)
    table: dict = {}
    memo: dict = {}
    labels = {}
    for n, lv in enumerate(lat.loop_values):
        traj = lat.loop_trajectory(np.array(lv, float))
        steps = tuple(steps_data.at(k, traj[k]) for k in range(lat.N))
        terminal = steps_data.end(traj[lat.N])
        sig = (steps, terminal)
        if sig not in memo:
            memo[sig] = _run_dp(lat, cache, steps, terminal, table).reshape(lat.x0_shape + (lat.Q,))
        labels[tuple(int(v) for v in lv)] = memo[sig]
        if progress is not None and n % 16 == 0:
            progress(len(memo), len(lat.loop_values) - n - 1)
    inv = sorted(table.items(), key=lambda kv: kv[1])
    stats = {"lattice_points": lat.E * lat.Q, "looped_values": len(lat.loop_values), "dps": len(memo),
             "labels": len(inv), "choices": len(lat.choices),
             "states": {"endogenous": [lat.state_names[j] for j in lat.endo_idx],
                        "vectorised": [lat.state_names[j] for j in lat.vec_idx],
                        "looped": [lat.state_names[j] for j in lat.loop_idx]}}
    return labels, [k for k, _ in inv], stats
