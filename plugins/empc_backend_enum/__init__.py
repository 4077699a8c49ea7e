"""Backend ``enum``: explicit laws of hybrid problems by mode-sequence enumeration.

Input: a :class:`~empc_cli.program.SequenceFamily` (PWA models, binary or
integer inputs). The sequences σ = (σ_0, …, σ_{N−1}) of discrete choices form
a prefix tree, explored depth first; a prefix whose program (the constraints
of its first steps, see :meth:`SequenceFamily.prefix_program`) is infeasible
for every θ ∈ Θ is pruned with its whole subtree — one LP in (z, θ) per tree
node. Each surviving full sequence is a convex program (mpLP or mpQP) solved
by the backend registered for its kind, looked up through the plugin registry
(plugins compose through the registry, never by import). The result is the
union of every sequence's critical regions, each tagged with its sequence and
carrying its own program, so the partition knows each region's law and cost.

Regions of different sequences overlap; the optimal law at θ is the one of
least cost among the regions containing θ — the ``obj`` tiebreak of the
exported evaluator (Alg. 2). The sequences are solved independently through
:class:`empc_cli.executors.WorkerPool`: in this process, in ``options.jobs``
local worker processes, or on a Dask cluster (``options.executor = "dask"``);
the result is identical to the serial run (collected in lexicographic order).

Work that is known is not redone:

* a prefix is proven feasible without an LP when its parent's feasible point
  (extended by zeros for the new variables) or, with no decision variable,
  the box centre satisfies its rows (:func:`feasible_point`);
* sequences whose programs are equal (:func:`program_key`, a digest of every
  field) are solved once: a choice that enters no cost and no constraint —
  the last input of a 1-norm tracking cost, a mode whose dynamics the cost
  never sees — gives the same program. On flappy N = 10 the 1024 sequences
  are 151 distinct programs. Each sequence's regions still carry their own
  program and sequence.
"""

from __future__ import annotations

import dataclasses
import hashlib
import time
import numpy as np
from scipy.optimize import linprog

from empc_cli import __version__
from empc_cli.errors import BackendError
from empc_cli.executors import WorkerPool
from empc_cli.plugin_api import BackendResult, Capabilities, SolveOptions


def _inner_backend(kind: str):
    """The backend for the family's inner program kind, through the registry."""
    from empc_cli.api import choose_backend
    from empc_cli.registry import default_registry

    registry = default_registry()
    name = choose_backend(kind, registry)
    return name, registry.get("backend", name)


def _lp_rows(program):
    """(A_ub, b_ub, A_eq, b_eq) of the prefix LP in x = (z, θ)."""
    nz = program.n_z
    A = np.hstack([program.A, -program.S])
    rows_ub = [A[~program.eq]] if program.A.shape[0] else []
    b_ub = [program.b[~program.eq]] if program.A.shape[0] else []
    rows_ub.append(np.hstack([np.zeros((program.CRa.shape[0], nz)), program.CRa]))
    b_ub.append(program.CRb)
    A_ub, b_ub = np.vstack(rows_ub), np.concatenate(b_ub)
    A_eq = A[program.eq] if np.any(program.eq) else None
    b_eq = program.b[program.eq] if np.any(program.eq) else None
    return A_ub, b_ub, A_eq, b_eq


#: A witness point (z, θ) proves a prefix feasible when it violates no row by more than this
#: (relative to max(1, |rhs|)) — far inside HiGHS' own feasibility tolerance (1e-7).
WITNESS_TOL = 1e-9


def _witness_ok(program, x) -> bool:
    """Whether x = (z, θ) satisfies the program's rows and Θ (so the LP would find it feasible)."""
    A_ub, b_ub, A_eq, b_eq = _lp_rows(program)
    if np.any(A_ub @ x - b_ub > WITNESS_TOL * np.maximum(1.0, np.abs(b_ub))):
        return False
    if A_eq is not None and np.any(np.abs(A_eq @ x - b_eq) > WITNESS_TOL * np.maximum(1.0, np.abs(b_eq))):
        return False
    lb, ub = np.asarray(program.theta_lb, float), np.asarray(program.theta_ub, float)
    t = x[program.n_z:]
    tol = WITNESS_TOL * np.maximum(1.0, np.maximum(np.abs(lb), np.abs(ub)))
    return bool(np.all(t >= lb - tol) and np.all(t <= ub + tol))


def _extend(program, witness):
    """The parent's witness in this program's variables: z entries matched by name (new ones 0), same θ."""
    if witness is None:
        return None
    names, z, theta = witness
    if len(theta) != program.n_theta:
        return None
    own = tuple(program.z_names)
    if own[: len(names)] != tuple(names):
        return None
    return np.concatenate([z, np.zeros(len(own) - len(names)), theta])


def feasible_point(program, witness=None):
    """(feasible, witness, lp_solved): whether some (z, θ), θ ∈ Θ, satisfies the program's constraints.

    ``witness`` = (z_names, z, θ) of a feasible point of the parent prefix (or
    None). No LP is solved when the parent's point, extended with zeros for
    the new variables, already satisfies every row, or when the box centre
    does and the program has no decision variable; otherwise one LP (HiGHS)
    decides and its solution is the witness returned.
    """
    nz, p = program.n_z, program.n_theta
    lb, ub = np.asarray(program.theta_lb, float), np.asarray(program.theta_ub, float)
    tries = [_extend(program, witness)]
    if nz == 0:
        tries.append(0.5 * (lb + ub))
    for x in tries:
        if x is not None and _witness_ok(program, x):
            return True, (tuple(program.z_names), x[:nz], x[nz:]), False
    A_ub, b_ub, A_eq, b_eq = _lp_rows(program)
    res = linprog(np.zeros(nz + p), A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq,
                  bounds=[(None, None)] * (nz + p), method="highs")
    if res.status == 2:
        return False, None, True
    if res.status != 0:
        raise BackendError(f"enum: prefix feasibility LP failed ({res.message})")
    x = np.asarray(res.x, float)
    return True, (tuple(program.z_names), x[:nz], x[nz:]), True


def feasible_somewhere(program) -> bool:
    """Whether some (z, θ) with θ ∈ Θ satisfies the program's constraints (at most one LP)."""
    return feasible_point(program)[0]


def _feed(h, value) -> None:
    """Hash ``value`` (arrays by dtype, shape and bytes; dataclasses field by field) into ``h``."""
    if isinstance(value, np.ndarray):
        h.update(f"a{value.dtype.str}{value.shape}".encode())
        h.update(np.ascontiguousarray(value).tobytes())
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        h.update(f"d{type(value).__qualname__}".encode())
        for f in dataclasses.fields(value):
            h.update(f.name.encode())
            _feed(h, getattr(value, f.name))
    elif isinstance(value, (tuple, list)):
        h.update(f"t{len(value)}".encode())
        for v in value:
            _feed(h, v)
    else:
        h.update(f"v{type(value).__qualname__}:{value!r}".encode())


def program_key(program) -> str:
    """A digest of every field of ``program``: equal keys mean equal programs (so equal solutions)."""
    h = hashlib.sha256()
    _feed(h, program)
    return h.hexdigest()


def _compile_leaf(family, sequence):
    """The program of one sequence and its key (in a worker process when parallel)."""
    program = family.program(sequence)
    return program, program_key(program)


def _solve_program(options, program):
    """Solve one distinct fixed-sequence program (in a worker process or on a Dask worker when parallel)."""
    _, inner = _inner_backend(program.kind)
    result = inner.solve(program, options, None)
    return result.regions, result.stats


def _tag(regions, program, sequence):
    """The regions of ``sequence``, each carrying its own program and sequence."""
    return [dataclasses.replace(cr, extra={**cr.extra, "program": program, "sequence": tuple(sequence)})
            for cr in regions]


#: Most feasible sequences the backend solves; beyond, the problem is refused (one line) before
#: any is solved: each sequence is an mpLP/mpQP of its own.
MAX_SEQUENCES = 65_536


class EnumBackend:
    """Mode-sequence enumeration with prefix pruning; see the module docstring."""

    name = "enum"
    version = __version__
    capabilities = Capabilities(
        programs=frozenset({"sequences"}),
        notes="prefix-tree enumeration of mode/integer sequences; inner mpLP/mpQP through the registry",
    )

    def feasible_sequences(self, family) -> tuple[list, dict]:
        """All full sequences whose every prefix is feasible somewhere, in lexicographic order.

        A prefix is decided without an LP when its parent's feasible point
        (extended by zeros) or, without decision variables, the box centre
        satisfies it; otherwise one LP, whose solution its children try first.
        """
        N = family.horizon
        stats = {"prefix_lps": 0, "pruned_prefixes": 0, "prefix_witnessed": 0}
        leaves, stack = [], [((), None)]
        while stack:
            prefix, witness = stack.pop()
            k = len(prefix)
            if k == N:
                leaves.append(prefix)
                if len(leaves) > MAX_SEQUENCES:
                    raise BackendError(f"enum: more than {MAX_SEQUENCES} feasible mode sequences (of "
                                       f"{int(np.prod([len(c) for c in family.choices]))}); shorten the horizon or "
                                       f"reduce the discrete choices")
                continue
            for c in reversed(range(len(family.choices[k]))):
                nxt = prefix + (c,)
                ok, point, solved = feasible_point(family.prefix_program(nxt), witness)
                stats["prefix_lps" if solved else "prefix_witnessed"] += 1
                if ok:
                    stack.append((nxt, point))
                else:
                    stats["pruned_prefixes"] += 1
        leaves.sort()
        return leaves, stats

    def solve(self, family, options: SolveOptions, progress=None) -> BackendResult:
        """Every sequence's critical regions, tagged with the sequence (see module docstring)."""
        if getattr(family, "kind", None) != "sequences":
            raise BackendError("enum: expects a family of fixed-sequence programs (a hybrid problem)")
        t0 = time.perf_counter()
        leaves, stats = self.feasible_sequences(family)
        stats["sequences_total"] = int(np.prod([len(c) for c in family.choices]))
        stats["sequences_feasible"] = len(leaves)
        jobs = max(1, int(options.jobs or 1))
        executor = getattr(options, "executor", "local") or "local"
        # Compile every sequence, then solve each *distinct* program once: sequences that differ
        # only where nothing depends on the choice (e.g. the last input when it enters no cost
        # or constraint) compile to equal programs, and an equal program has the same solution.
        # The inner solves run serially inside each worker (the parallelism is over programs).
        inner_options = dataclasses.replace(options, jobs=1, executor="local", scheduler=None)
        with WorkerPool(jobs, executor, getattr(options, "scheduler", None)) as pool:
            compiled = pool.map(_compile_leaf, family, leaves)
            first, order = {}, []
            for program, key in compiled:
                if key not in first:
                    first[key] = len(order)
                    order.append(program)
            solved, found = [], 0
            for res in pool.imap(_solve_program, inner_options, order):
                solved.append(res)
                found += len(res[0])
                if progress is not None:
                    progress(found, len(order) - len(solved))
        regions, inner_stats = [], []
        for seq, (program, key) in zip(leaves, compiled):
            regs, st = solved[first[key]]
            regions.extend(_tag(regs, program, seq))
            inner_stats.append(st)
        stats["programs_distinct"] = len(order)
        stats.update(
            regions=len(regions),
            inner_backend=_inner_backend(family.inner_kind)[0],
            inner_candidates=int(sum(s.get("candidates", 0) for s in inner_stats)),
            jobs=jobs,
            executor=executor,
            seconds=round(time.perf_counter() - t0, 6),
            unique_optimizer=False,
            continuous=False,
        )
        return BackendResult(regions=regions, stats=stats)


backend = EnumBackend()
