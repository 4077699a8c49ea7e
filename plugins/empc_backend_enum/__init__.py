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
:func:`empc_cli.executors.parallel_map`: in this process, in ``options.jobs``
local worker processes, or on a Dask cluster (``options.executor = "dask"``);
the result is identical to the serial run (collected in lexicographic order).
"""

from __future__ import annotations

import dataclasses
import time
import numpy as np
from scipy.optimize import linprog

from empc_cli import __version__
from empc_cli.errors import BackendError
from empc_cli.executors import parallel_map
from empc_cli.plugin_api import BackendResult, Capabilities, SolveOptions


def _inner_backend(kind: str):
    """The backend for the family's inner program kind, through the registry."""
    from empc_cli.api import choose_backend
    from empc_cli.registry import default_registry

    registry = default_registry()
    name = choose_backend(kind, registry)
    return name, registry.get("backend", name)


def feasible_somewhere(program) -> bool:
    """Whether some (z, θ) with θ ∈ Θ satisfies the program's constraints (one LP)."""
    nz, p = program.n_z, program.n_theta
    A = np.hstack([program.A, -program.S])
    rows_ub = [A[~program.eq]] if program.A.shape[0] else []
    b_ub = [program.b[~program.eq]] if program.A.shape[0] else []
    rows_ub.append(np.hstack([np.zeros((program.CRa.shape[0], nz)), program.CRa]))
    b_ub.append(program.CRb)
    A_ub, b_ub = np.vstack(rows_ub), np.concatenate(b_ub)
    A_eq = A[program.eq] if np.any(program.eq) else None
    b_eq = program.b[program.eq] if np.any(program.eq) else None
    res = linprog(np.zeros(nz + p), A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq,
                  bounds=[(None, None)] * (nz + p), method="highs")
    if res.status == 2:
        return False
    if res.status != 0:
        raise BackendError(f"enum: prefix feasibility LP failed ({res.message})")
    return True


def _solve_leaf(shared, sequence):
    """Solve one fixed sequence (in a worker process or on a Dask worker when parallel)."""
    family, options = shared
    program = family.program(sequence)
    _, inner = _inner_backend(program.kind)
    result = inner.solve(program, options, None)
    regions = [
        dataclasses.replace(cr, extra={**cr.extra, "program": program, "sequence": tuple(sequence)})
        for cr in result.regions
    ]
    return regions, result.stats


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
        """All full sequences whose every prefix is feasible somewhere, in lexicographic order."""
        N = family.horizon
        stats = {"prefix_lps": 0, "pruned_prefixes": 0}
        leaves, stack = [], [()]
        while stack:
            prefix = stack.pop()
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
                stats["prefix_lps"] += 1
                if feasible_somewhere(family.prefix_program(nxt)):
                    stack.append(nxt)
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
        regions, inner_stats = [], []
        jobs = max(1, int(options.jobs or 1))
        executor = getattr(options, "executor", "local") or "local"
        results = parallel_map(_solve_leaf, (family, options), leaves, jobs=jobs, executor=executor,
                               scheduler=getattr(options, "scheduler", None))
        for i, (regs, st) in enumerate(results):
            regions.extend(regs)
            inner_stats.append(st)
            if progress is not None:
                progress(len(regions), len(leaves) - i - 1)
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
