"""Online solver ``lattice``: exact forward search for integer-valued hybrid problems.

For a problem whose states are all integer (``type: integer``) and whose
inputs are binary or bounded integers, the states reachable from x₀ at step k
form a finite set. This solver walks forward from the given x₀: at every step
it applies every (mode, input value) whose domain and constraints admit the
state, adds the stage cost, and keeps for each distinct successor only the
cheapest way to reach it (ties: the earliest choice, inputs in increasing
order, then modes in file order); at step N the terminal constraints and cost
apply. The least total cost and its input sequence, reconstructed from parent
pointers, are the exact optimum — dynamic programming forward in time, one x₀
at a time, independent of the backward lattice DP of backend ``reach`` and of
the big-M MILP of solver ``pyomo``. The optimal sequence is re-checked with
:func:`empc_cli.compile.constraint_residuals` and :func:`empc_cli.compile.cost`.

Limits: 1- or ∞-norm costs, no Δu terms, at most :data:`MAX_STATES` states
per step (else an ERROR result naming the step).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from empc_cli import __version__
from empc_cli.arrays import as_vector
from empc_cli.plugin_api import Capabilities, OnlineResult, Status
from empc_cli.problem import model_modes

MAX_STATES = 2_000_000
TOL = 1e-9


def _input_values(problem):
    cons = problem.constraints
    values = []
    for i, kind in enumerate(problem.input_kinds or ("continuous",) * problem.model.n_u):
        if kind == "binary":
            values.append([0.0, 1.0])
        elif kind == "integer":
            lo, hi = float(cons.inputs.lb[i]), float(cons.inputs.ub[i])
            values.append([float(v) for v in range(int(math.ceil(lo)), int(math.floor(hi)) + 1)])
        else:
            return None
    return [np.array(u) for u in itertools.product(*values)]


def _ok(b, k, vec, lo_hi=None):
    """Mask of rows of states ``vec`` (n×m) within bounds ``b`` at step k."""
    if b is None or k not in b.steps.steps():
        return np.ones(vec.shape[0], bool)
    lo, hi = np.asarray(b.lb, float), np.asarray(b.ub, float)
    return np.all((vec >= lo - TOL) & (vec <= hi + TOL), axis=1)


def _norm_cost(W, E, norm):
    """Σ over rows of ‖W e‖ (norm 1 or ∞) for the rows e of E."""
    V = E @ np.asarray(W, float).T
    return np.abs(V).sum(axis=1) if norm == 1 else np.abs(V).max(axis=1, initial=0.0)


class LatticeSolver:
    """See the module docstring."""

    name = "lattice"
    version = __version__
    capabilities = Capabilities(
        problems=frozenset({"hybrid-linear", "lti-linear"}),
        notes="exact forward search over the reachable integer states (integer-valued problems only)",
    )

    def available(self) -> bool:
        return True

    def solve(self, problem, theta, u0=None) -> OnlineResult:
        theta = as_vector(theta, problem.n_theta, name="theta")
        m = problem.model
        kinds = problem.state_kinds or ("continuous",) * m.n_x
        if any(k != "integer" for k in kinds):
            return OnlineResult(Status.ERROR, message="lattice: every state must be integer (type: integer)")
        if problem.objective.norm == 2 or problem.delta_u_form or problem.objective.delta_u is not None:
            return OnlineResult(Status.ERROR, message="lattice: needs a 1- or ∞-norm cost without Δu terms")
        inputs = _input_values(problem)
        if inputs is None:
            return OnlineResult(Status.ERROR, message="lattice: every input must be binary or integer")
        if u0 is not None:
            u0 = np.asarray(u0, float).reshape(-1)
        parts = problem.split_theta(theta)
        x0 = parts["x0"]
        if np.any(np.abs(x0 - np.round(x0)) > 1e-9):
            return OnlineResult(Status.ERROR, message=f"lattice: x0 = {x0.tolist()} is not integer")
        modes = model_modes(m)
        cons, obj, N, norm = problem.constraints, problem.objective, int(problem.horizon), problem.objective.norm
        X = np.round(x0)[None, :]
        C = np.zeros(1)
        parents, choices = [], []
        for k in range(N + 1):
            if k == N:  # terminal constraints and cost
                keep = _ok(cons.states, k, X)
                for poly in cons.polytopes:
                    if k in poly.steps.steps() and not np.any(poly.Eu):
                        keep &= np.all(X @ np.asarray(poly.Ex, float).T <= np.asarray(poly.e, float) + TOL, axis=1)
                cost = C.copy()
                if obj.states is not None and k in obj.states.steps.steps():
                    cost += _norm_cost(obj.states.weight, X - parts["r_states"], norm)
                if obj.terminal is not None:
                    cost += _norm_cost(obj.terminal, X - parts["r_states"], norm)
                cost = np.where(keep, cost, np.inf)
                break
            state_ok = _ok(cons.states, k, X)
            nX, nC, nP, nK = [], [], [], []
            for ci, (u, (j, md)) in enumerate(itertools.product(inputs, enumerate(modes))):
                if k == 0 and u0 is not None and not np.allclose(u, u0, atol=1e-9):
                    continue
                if cons.inputs is not None and k in cons.inputs.steps.steps():
                    if np.any(u < np.asarray(cons.inputs.lb) - TOL) or np.any(u > np.asarray(cons.inputs.ub) + TOL):
                        continue
                mask = state_ok.copy()
                if md.e.size:
                    mask &= np.all(X @ np.asarray(md.Ex, float).T <= (np.asarray(md.e, float) - np.asarray(md.Eu, float) @ u) + TOL, axis=1)
                Y = X @ np.asarray(md.C, float).T + np.asarray(md.D, float) @ u
                mask &= _ok(cons.outputs, k, Y)
                for poly in cons.polytopes:
                    if k in poly.steps.steps():
                        mask &= np.all(X @ np.asarray(poly.Ex, float).T + np.asarray(poly.Eu, float) @ u
                                       <= np.asarray(poly.e, float) + TOL, axis=1)
                idx = np.flatnonzero(mask)
                if not idx.size:
                    continue
                Xs = X[idx]
                c = C[idx].copy()
                if obj.states is not None and k in obj.states.steps.steps():
                    c += _norm_cost(obj.states.weight, Xs - parts["r_states"], norm)
                if obj.outputs is not None and k in obj.outputs.steps.steps():
                    c += _norm_cost(obj.outputs.weight, Y[idx] - parts["r_outputs"], norm)
                if obj.inputs is not None and k in obj.inputs.steps.steps():
                    c += _norm_cost(obj.inputs.weight, (u - parts["r_inputs"])[None, :].repeat(idx.size, 0), norm)
                nX.append(np.round(Xs @ np.asarray(md.A, float).T + np.asarray(md.B, float) @ u + np.asarray(md.f, float)))
                nC.append(c)
                nP.append(idx)
                nK.append(np.full(idx.size, ci))
            if not nX:
                return OnlineResult(Status.INFEASIBLE, message=f"no admissible choice at step {k}")
            Xn, Cn, Pn, Kn = np.vstack(nX), np.concatenate(nC), np.concatenate(nP), np.concatenate(nK)
            # the cheapest way to each distinct successor (ties: earliest choice, then earliest parent)
            order = np.lexsort((Pn, Kn, Cn) + tuple(Xn[:, i] for i in range(Xn.shape[1] - 1, -1, -1)))
            Xo = Xn[order]
            first = np.ones(len(order), bool)
            first[1:] = np.any(Xo[1:] != Xo[:-1], axis=1)
            sel = order[first]
            if sel.size > MAX_STATES:
                return OnlineResult(Status.ERROR, message=f"lattice: more than {MAX_STATES} states at step {k + 1}")
            X, C = Xn[sel], Cn[sel]
            parents.append(Pn[sel])
            choices.append(Kn[sel])
        if not np.any(np.isfinite(cost)):
            return OnlineResult(Status.INFEASIBLE, message="no admissible terminal state")
        best = int(np.argmin(cost))  # the first of the cheapest (states sorted: deterministic)
        J = float(cost[best])
        seq, used, node = [], [], best
        combos = list(itertools.product(inputs, range(len(modes))))
        for k in range(N - 1, -1, -1):
            u, j = combos[int(choices[k][node])]
            seq.append(u)
            used.append(j)
            node = int(parents[k][node])
        U, used = np.array(seq[::-1], float), used[::-1]
        # re-check the sequence with the compile module's own simulation
        from empc_cli.compile import constraint_residuals, cost as traj_cost, predict

        x, _, _ = predict(problem, theta, U, modes=used if len(modes) > 1 else None)
        viol = max([0.0] + [float(r) for r in constraint_residuals(problem, theta, U, modes=used if len(modes) > 1 else None)])
        for k, j in enumerate(used):
            if not modes[j].contains(x[k], U[k], tol=1e-7):
                viol = max(viol, 1.0)
        J2 = traj_cost(problem, theta, U, modes=used if len(modes) > 1 else None)
        if viol > 1e-7 or abs(J2 - J) > 1e-7 * max(1.0, abs(J)):
            return OnlineResult(Status.ERROR, message=f"lattice: re-check failed (violation {viol:.2g}, cost {J2} vs {J})")
        return OnlineResult(Status.OPTIMAL, u0=U[0].copy(), cost=J, inputs=U)


solver = LatticeSolver()
