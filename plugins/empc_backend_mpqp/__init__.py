"""Exact mpQP backend: combinatorial active-set exploration.

``backend.solve(program, options)`` returns every full-dimensional critical
region of an :class:`empc_cli.program.MPQP` in original θ units.  The pipeline:

1. :mod:`.preprocess` — scale θ to [−1, 1]^p, substitute fixed parameters,
   turn zero rows into parameter constraints, merge duplicate rows;
2. :mod:`.kkt` — affine λ_A(t), μ_I(t), z(t) per candidate (mpLDP with a
   Cholesky of H when H ≻ 0, null-space QR otherwise); with the LDP form, all
   neighbours of a set at once by rank-one updates;
3. :mod:`.explore` — visit active sets by single add/remove moves, at most
   one LDP feasibility test each (:mod:`.lp`), never adding rows that cannot
   be active together (:mod:`.pairs`);
4. :mod:`.regions` — H-representation without redundant rows, the law,
   Chebyshev ball, mapped back to θ.

Backend-specific options (``SolveOptions.extra``): ``method`` = ``"auto"``
(default), ``"ldp"`` or ``"nullspace"``; ``shrink`` = radius (scaled units) a
region needs to count as full-dimensional (default ``tolerances.region / 2``); ``redundancy`` = ``"daqp"`` (default) or
``"highs"`` — how undecided rows are tested for redundancy; ``seeds`` =
``"axes"`` (default: QPs at the centre and ±½ on each axis) or ``"centre"``;
``neighbours`` = ``"touching"`` (default: a full-dimensional region with at
most four free parameters moves only along the rows that touch it, found
from its vertices, :mod:`.vertices`) or ``"all"`` (every neighbour is tested).
"""

from __future__ import annotations

import time

import numpy as np

from empc_cli.errors import BackendError
from empc_cli.executors import WorkerPool
from empc_cli.plugin_api import BackendResult, Capabilities, SolveOptions

from .explore import Explorer
from .kkt import LDPEvaluator, NullSpaceEvaluator
from .lp import FeasibilityTest, LinearPrograms
from .preprocess import scale_program
from .regions import build_batch, build_inputs, build_region

__version__ = "0.1.0"

#: With ``jobs > 1`` (or Dask), partitions of at least this many regions are built in the workers.
PARALLEL_MIN_REGIONS = 256
#: Condition number of H above which the LDP transform is not trusted.
MAX_COND = 1e10


def _positive_definite_factor(H: np.ndarray):
    """Lower Cholesky factor of H if H is safely positive definite, else None."""
    if H.size == 0:
        return None
    try:
        L = np.linalg.cholesky(H)
    except np.linalg.LinAlgError:
        return None
    d = np.diag(L)
    # cond(H) ≈ (max d / min d)²: a cheap lower estimate from the factor.
    if float(np.min(d)) <= 0 or (float(np.max(d)) / float(np.min(d))) ** 2 > MAX_COND:
        return None
    return L


def _check_bounded(sp, lps):
    """Raise if some θ could make the QP unbounded (singular H only).

    The recession directions of the feasible set do not depend on θ; if one of
    them lies in the null space of H the cost is linear along it and may drop
    without bound, so we refuse instead of returning holes.
    """
    n = sp.n
    ine = ~sp.eq
    # {d : A_in d ≤ 0, A_eq d = 0, H d = 0, −1 ≤ d ≤ 1}: max ±d_i.
    Hs = sp.H / max(1.0, float(np.abs(sp.H).max(initial=0.0)))
    Aeq = np.vstack([sp.A[sp.eq], Hs])
    for i in range(n):
        for s in (1.0, -1.0):
            Ain = np.vstack([sp.A[ine], -s * np.eye(n)[i : i + 1]])
            # max s·d_i  ⇔  feasibility margin with Ain d + slack ≤ 0 rows: use
            # the generic LP helper with an explicit objective through a row.
            obj = _max_direction(lps, sp.A[ine], Aeq, s * np.eye(n)[i])
            if obj is not None and obj > 1e-9:
                raise BackendError(
                    "H is singular and the feasible set is unbounded along a direction where the cost is "
                    "linear: the QP may be unbounded; add bounds on z or make H positive definite"
                )


def _max_direction(lps, Ain, Aeq, cost):
    """max cost'd s.t. Ain d ≤ 0, Aeq d = 0, −1 ≤ d ≤ 1 (HiGHS)."""
    import highspy

    INF = highspy.kHighsInf
    A = np.vstack([Ain, Aeq]) if Aeq.size else Ain
    nin, neq = Ain.shape[0], Aeq.shape[0]
    rlo = np.concatenate([np.full(nin, -INF), np.zeros(neq)])
    rup = np.zeros(nin + neq)
    n = cost.size
    lps._pass(cost, -np.ones(n), np.ones(n), A.reshape(-1, n), rlo, rup, maximize=True)
    obj, _ = lps._run()
    return obj


class MPQPBackend:
    """The ``mpqp`` backend object registered under ``empc.backends``."""

    name = "mpqp"
    version = __version__
    capabilities = Capabilities(
        programs=frozenset({"mpqp"}),
        requires=("highspy", "daqp"),
        notes=(
            "Exact combinatorial active-set exploration (Arnström & Axehill 2024): every full-dimensional "
            "critical region, degenerate-robust (LICQ failures, facet-to-facet violations, lower-dimensional "
            "bridges), positive-semidefinite H via null-space QR."
        ),
    )

    def solve(self, program, options: SolveOptions | None = None, progress=None) -> BackendResult:
        """Return every full-dimensional critical region of ``program``.

        Parameters
        ----------
        program : :class:`empc_cli.program.MPQP`
        options : :class:`empc_cli.plugin_api.SolveOptions`
        progress : optional ``progress(regions_found, frontier_size)``

        Returns
        -------
        BackendResult
            Regions sorted by active set; ``stats`` with candidates, LPs,
            regions and seconds.

        Raises
        ------
        BackendError
            For programs this backend cannot solve (possibly unbounded QP with
            singular H, θ-dependent equality without z terms, bad options).
        """
        options = options or SolveOptions()
        if getattr(program, "kind", None) != "mpqp":
            raise BackendError(f"mpqp backend: cannot solve a program of kind {getattr(program, 'kind', '?')!r}")
        t_start = time.perf_counter()
        tol = options.tolerances
        extra = dict(options.extra or {})
        method = extra.get("method", "auto")
        if method not in ("auto", "ldp", "nullspace"):
            raise BackendError(f"mpqp backend: unknown method {method!r} (auto, ldp, nullspace)")
        shrink = float(extra.get("shrink", tol.region / 2))
        slack = tol.abs

        sp = scale_program(program, tol_abs=slack)
        lps = LinearPrograms()
        stats = dict(backend=self.name, version=self.version, method=None)
        if sp.infeasible or sp.pf == 0:
            # A parameter-only row fails everywhere, or no free parameter is
            # left (Θ is a point: nothing is full-dimensional).
            stats.update(candidates=0, lps=0, regions=0, seconds=time.perf_counter() - t_start)
            if progress is not None:
                progress(0, 0)
            return BackendResult(regions=[], stats=stats)

        L = _positive_definite_factor(sp.H) if method != "nullspace" else None
        if method == "ldp" and L is None:
            raise BackendError("mpqp backend: method 'ldp' needs a well-conditioned positive definite H")
        if L is not None:
            ev = LDPEvaluator(sp, L)
            stats["method"] = "ldp"
        else:
            if _positive_definite_factor(sp.H) is None:
                _check_bounded(sp, lps)
            ev = NullSpaceEvaluator(sp)
            stats["method"] = "nullspace"

        tester = FeasibilityTest(shrink=shrink, slack=slack, lps=lps)
        seeds = extra.get("seeds", "axes")
        if seeds not in ("axes", "centre"):
            raise BackendError(f"mpqp backend: unknown seeds option {seeds!r} (axes, centre)")
        neighbours = extra.get("neighbours", "touching")
        if neighbours not in ("touching", "all"):
            raise BackendError(f"mpqp backend: unknown neighbours option {neighbours!r} (touching, all)")
        explorer = Explorer(sp, ev, tester, lps, slack, max_regions=options.max_regions, progress=progress,
                            seeds=seeds, filter_moves=neighbours == "touching")
        redundancy = extra.get("redundancy", "daqp")
        if redundancy not in ("daqp", "highs"):
            raise BackendError(f"mpqp backend: unknown redundancy method {redundancy!r} (daqp, highs)")
        jobs = max(1, int(options.jobs or 1))
        executor = getattr(options, "executor", "local") or "local"
        with WorkerPool(jobs, executor, getattr(options, "scheduler", None)) as pool:
            # --jobs: the frontier in batches (factorizations and LDP tests in the workers), then
            # the regions' LPs; both are functions of each set alone, so the result is the serial one
            sets = explorer.run(pool if pool.parallel else None)
            lp_before = lps.count
            t_build = time.perf_counter()
            # regions the vertex filter settled are cheap to build here; the others' LPs go to the
            # workers when there are enough of them (either way a region is a function of its inputs)
            heavy = [act for act in sets if act not in explorer.facts]
            built = {}
            if pool.parallel and len(heavy) >= PARALLEL_MIN_REGIONS:
                # the rows and certificates come from the explorer (here); the LPs run in the workers
                inputs = [build_inputs(explorer, act) for act in heavy]
                size = max(64, -(-len(inputs) // (4 * jobs)))
                batches = [inputs[i:i + size] for i in range(0, len(inputs), size)]
                regs_heavy = []
                for regs, counts in pool.map(build_batch, (sp, ev, redundancy), batches, chunksize=1):
                    regs_heavy.extend(regs)
                    lps.count += counts["count"]
                    lps.daqp_lps += counts["daqp_lps"]
                    lps.ball_fallbacks += counts["ball_fallbacks"]
                built = dict(zip(heavy, regs_heavy))
            regions = [built[act] if act in built else build_region(sp, ev, explorer, act, lps, redundancy)
                       for act in sets]
        regions.sort(key=lambda r: r.active)
        stats.update(explorer.stats)
        stats.update(
            regions=len(regions),
            ldp_tests=tester.calls,
            ldp_fallbacks=tester.fallbacks,
            lps=lps.count + tester.calls,
            highs_lps=lps.count,
            daqp_lps=lps.daqp_lps,
            ball_fallbacks=lps.ball_fallbacks,
            redundancy_lps=lps.count - lp_before,
            build_seconds=time.perf_counter() - t_build,
            seconds=time.perf_counter() - t_start,
            merged_rows=int(sum(len(g) - 1 for g in sp.groups)),
            fixed_parameters=int(sp.mid.size - sp.pf),
            tolerances=tol.as_dict(),
            shrink=shrink,
        )
        return BackendResult(regions=regions, stats=stats)


backend = MPQPBackend()

__all__ = ["backend", "MPQPBackend"]
