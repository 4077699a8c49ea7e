"""mpLP backend: the least-norm optimiser, explored geometrically or through a regularised mpQP.

``backend.solve(program, options)`` returns every full-dimensional critical
region of an :class:`empc_cli.program.MPLP` (ALGORITHMS.md (b)1), with the
least-norm LP optimiser as the law in each.

**Geometric explorer** (default when the cost does not depend on θ, F = 0 —
every 1/∞-norm MPC slack formulation — with n_z > 0 and no fixed parameter;
:mod:`.geometric`). Regions are the exact least-norm sets of active sets
(LP dual feasibility of the set, which for F = 0 does not depend on θ;
primal feasibility; signs of the norm multipliers where an LP multiplier is
zero; Θ), found at points by one regularised QP solve (DAQP, right-hand sides
perturbed by ~1e-9 so that the set is nondegenerate; ε only selects the set).
Every facet of every region is either on the boundary of the feasible
parameter set (one LP in (z, θ)) or covered piece by piece by regions found
just beyond it (polyhedral difference inside the facet's hyperplane); a final
audit steps out of every facet centre and re-seeds from any LP-feasible point
in no region. So the partition has no gaps by construction, and that is
checked, not assumed. Identical (region, law) pairs are merged; regions do
not overlap. On the ∞-norm double integrator (θ ∈ [−5, 5]²) N = 5 takes
about 1 s (76 regions); the mpQP route below needed > 15 minutes.  If the
geometric explorer fails (an audit point no set can be found for, or a
region failing the LP check) the backend falls back to the mpQP route.

**mpQP route** (F ≠ 0, fixed parameters, or ``explorer="mpqp"``):

1. **Boundedness.** The recession cone {d : A_in d ≤ 0, A_eq d = 0} does not
   depend on θ.  If it is {0} every feasible LP is bounded.  Otherwise a
   direction with F'd = 0 and c'd < 0 makes the LP unbounded wherever it is
   feasible → :class:`BackendError`.  The LP is also solved at the seed points
   and at every region's interior point; "unbounded" there is an error too.
2. **Regularise.** The :class:`~empc_cli.program.MPQP` with H = εI and the
   same F, c, A, b, S, eq, Θ, Y, d, r, names and u0 map; ε from
   :func:`.regularise.starting_epsilon` (ε₀ = 1e-6 · max_Θ‖Fθ+c‖∞ / s_z,
   s_z = largest |z_i| of the LP optima at the seed points).
3. **Solve** it with the ``mpqp`` backend, looked up through the registry
   (plugins never import each other).  Its regions cover Θ_feas exactly (the
   constraints are the MPLP's) and do not overlap (H ≻ 0).
4. **Verify LP optimality** in every region at its interior point: the
   regularised law z(θ) = Kθ + k must be feasible and q(θ)'z(θ) must equal the
   LP optimum from HiGHS to ``verify_tol`` (1e-9) relative.  With F = 0 the
   law's LP cost is affine and J* convex, so their non-negative concave
   difference vanishes on the whole region once it vanishes at an interior
   point: one LP per region is a proof (up to tolerances).  With F ≠ 0 the
   point and 2p points at half the Chebyshev radius along the axes are
   checked.  On failure ε is halved and the mpQP solved again
   (``max_retries``, default 8), then :class:`BackendError`.

The regions are the mpQP backend's, unchanged except for ``extra``: their
``active`` index the MPLP's rows, K and k are the least-norm LP optimiser;
``extra["regularised_multipliers"]`` holds the multipliers of the regularised
QP (they satisfy LP stationarity only up to εz), ``extra["epsilon"]`` the ε
used.  The partition's cost is the MPLP's own ``law_cost`` (true LP cost).

**Primal degeneracy.** The slack rows of 1/∞-norm MPC meet many at a time
(more active rows than n_z on a full-dimensional set of θ once the state
reaches 0); exploring the exact problem then enumerates every optimal LICQ
subset of the degenerate rows. So the explorer runs on right-hand sides
perturbed by ``perturb`` (1e-6, relative, seeded): that only decides *which*
active sets are found; every region is then rebuilt from its active set on
the exact data (polished least-norm law, exact primal and multiplier rows,
Θ, redundancy removed) and slivers the perturbation created (exact Chebyshev
radius ≤ region/2) are dropped (:func:`.polish.rebuild_exact`). On the
∞-norm double integrator: N = 3 in 2 s instead of 11 s, N = 4 in 23 s instead
of 541 s, with the same regions (42, 60). ``perturb=0`` explores the exact
problem. Regions may still overlap with *identical* laws on primal
degenerate sets (harmless for evaluation). With F ≠ 0 and an unbounded
feasible set, unboundedness is detected only at the seed and check points.

Backend-specific options (``SolveOptions.extra``): ``explorer`` (``"auto"``,
``"geometric"`` — an error when it does not apply —, ``"mpqp"``);
``verify_tol`` (1e-9, both routes); ``epsilon`` (absolute starting ε, overrides
the rule: the mpQP's ε, or the geometric point solves' ε), and for the mpQP
route ``eps_rel`` (1e-6), ``max_retries`` (8), ``perturb`` (1e-6); all other
keys (``method``, ``redundancy``, ``seeds``, ``shrink``) are passed to the
mpQP backend.
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from empc_cli.errors import BackendError
from empc_cli.plugin_api import BackendResult, Capabilities, SolveOptions

from .lp import INFEASIBLE, OPTIMAL, UNBOUNDED, LPOracle, feasible_parameter, recession_test
from .polish import exact_rows, polished_law, rebuild_exact, snap_rows
from .regularise import DEFAULT_EPS_REL, regularised_program, starting_epsilon

__version__ = "0.1.0"

_OWN_OPTIONS = ("epsilon", "eps_rel", "max_retries", "verify_tol", "perturb", "explorer")
#: Explorers: "geometric" (F = 0 only), "mpqp" (the regularised mpQP), "auto" (geometric when it applies).
EXPLORERS = ("auto", "geometric", "mpqp")
#: ε rule of the geometric explorer's point solves (ε only picks a set there; regions do not depend on it).
GEO_EPS_REL = 1e-4
#: Relative random perturbation of the right-hand sides during exploration (0: none). It breaks
#: primal degeneracy — the slack rows of 1/∞-norm costs meet many at a time — so the explorer
#: does not enumerate the subsets of degenerate vertices; the regions are then rebuilt from
#: their active sets on the exact data (``polish.rebuild_exact``), so it changes no law or row.
DEFAULT_PERTURB = 1e-6
#: Feasibility slack (relative to max(1, |w_i|)) the law must meet at a check point.
FEAS_TOL = 1e-7


def _inner_backend():
    from empc_cli.registry import default_registry

    return default_registry().get("backend", "mpqp")


def _check_points(program, reg):
    """The interior point, plus 2p axis points at half the radius when F ≠ 0."""
    pts = [np.asarray(reg.point, float)]
    if np.any(np.asarray(program.F) != 0):
        for j in range(program.n_theta):
            if program.theta_ub[j] > program.theta_lb[j]:
                for s in (0.5, -0.5):
                    t = pts[0].copy()
                    t[j] += s * reg.radius
                    pts.append(t)
    return pts


def _unbounded_error(theta):
    return BackendError(
        f"mplp backend: the LP is unbounded at θ = {np.array2string(np.asarray(theta), precision=6)}; "
        "bound the decision variables (or the cost) so that every θ in Θ has a finite optimum"
    )


def verify_regions(program, regions, oracle, tol):
    """Check LP optimality of every region's law; returns (failures, max relative gap).

    ``failures`` lists (region index, θ, reason).  Raises :class:`BackendError`
    when the LP is unbounded at a check point.
    """
    P = program
    failures, worst = [], 0.0
    for i, reg in enumerate(regions):
        for th in _check_points(P, reg):
            status, J, _ = oracle.solve(th)
            if status == UNBOUNDED:
                raise _unbounded_error(th)
            if status != OPTIMAL:
                failures.append((i, th, "LP infeasible" if status == INFEASIBLE else "LP solve failed"))
                continue
            z = reg.K @ th + reg.k
            w = P.b + P.S @ th
            viol = P.A @ z - w
            bad = np.where(P.eq, np.abs(viol), viol) > FEAS_TOL * np.maximum(1.0, np.abs(w))
            Jlaw = P.objective(z, th)
            q = P.F @ th + P.c
            scale = max(1.0, abs(J), abs(Jlaw), float(np.abs(q * z).sum()))
            gap = abs(Jlaw - J) / scale
            worst = max(worst, gap)
            if bad.any():
                failures.append((i, th, f"law infeasible (rows {np.flatnonzero(bad)[:5].tolist()})"))
            elif gap > tol:
                failures.append((i, th, f"LP cost gap {gap:.3g} relative"))
    return failures, worst


def _polish(program, regions, cost_scale, eps):
    """Regions with laws (and matching rows) recomputed without 1/ε rounding where it applies."""
    out, count = [], 0
    for reg in regions:
        law = polished_law(program, reg.active, cost_scale)
        if law is None:
            out.append(replace(reg, extra={**reg.extra, "polished": False}))
            continue
        count += 1
        K, k = law
        Gc, gc = exact_rows(program, reg.active, K, k, eps, cost_scale)
        H, h, _ = snap_rows(np.asarray(reg.H), np.asarray(reg.h), Gc, gc)
        # The snapped rows move by rounding only (≪ the radius): the centre stays inside.
        out.append(replace(reg, H=H, h=h, K=K, k=k, extra={**reg.extra, "polished": True}))
    return out, count


def geometric_applies(program) -> bool:
    """Whether the geometric explorer handles ``program``: F = 0, n_z > 0, every parameter free."""
    P = program
    return (P.n_z > 0 and P.n_theta > 0 and not np.any(np.asarray(P.F) != 0)
            and bool(np.all(np.asarray(P.theta_ub) > np.asarray(P.theta_lb))))


def _to_original(program, geo, sreg, cost_scale, lp):
    """A :class:`CriticalRegion` in θ units from a scaled region of the geometric explorer."""
    from empc_cli.program import CriticalRegion

    Dinv = 1.0 / geo.half
    G = sreg.H * Dinv
    g = sreg.h + G @ geo.mid
    nrm = np.linalg.norm(G, axis=1)
    G, g = G / nrm[:, None], g / nrm
    active = tuple(int(i) for i in geo.rows[np.asarray(sreg.act, int)])
    law = polished_law(program, active, cost_scale)
    if law is None:  # cannot happen for a dual-feasible set; keep the scaled law mapped back
        K = sreg.K * Dinv
        k = sreg.k - K @ geo.mid
    else:
        K, k = law
    centre, radius = lp.ball(G, g)
    if centre is None or radius <= 0 or np.any(G @ centre > g):
        centre, radius = geo.theta(sreg.centre), 0.0
    nz = np.linalg.norm(np.asarray(program.A)[list(active)], axis=1) if active else np.zeros(0)
    lam = np.asarray(sreg.lam) / np.where(nz > 0, nz, 1.0)
    extra = dict(lp_multipliers=lam, explorer="geometric", polished=law is not None)
    return CriticalRegion(G, g, K, k, active, centre, float(radius), extra)


class MPLPBackend:
    """The ``mplp`` backend object registered under ``empc.backends``."""

    name = "mplp"
    version = __version__
    capabilities = Capabilities(
        programs=frozenset({"mplp"}),
        requires=("highspy", "daqp"),
        notes=(
            "Least-norm optimiser of the mpLP (continuous PWA law, Spjøtvold-Tøndel-Johansen 2005) through the "
            "exactly regularised mpQP H = εI solved by the 'mpqp' backend; LP optimality verified in every "
            "region with HiGHS, ε halved on failure. Optimiser not unique in general: verify alternatives."
        ),
    )

    def solve(self, program, options: SolveOptions | None = None, progress=None) -> BackendResult:
        """Return every full-dimensional critical region of the MPLP ``program``.

        Raises
        ------
        BackendError
            Wrong program kind, LP unbounded somewhere in Θ, bad options, or
            LP optimality not reached after ``max_retries`` halvings of ε.
        """
        options = options or SolveOptions()
        if getattr(program, "kind", None) != "mplp":
            raise BackendError(f"mplp backend: cannot solve a program of kind {getattr(program, 'kind', '?')!r}")
        t0 = time.perf_counter()
        extra = dict(options.extra or {})
        try:
            eps_rel = float(extra.get("eps_rel", DEFAULT_EPS_REL))
            max_retries = int(extra.get("max_retries", 8))
            tol = float(extra.get("verify_tol", 1e-9))
            eps_user = extra.get("epsilon")
            eps_user = None if eps_user is None else float(eps_user)
            perturb = float(extra.get("perturb", DEFAULT_PERTURB))
            explorer = str(extra.get("explorer", "auto"))
        except (TypeError, ValueError) as exc:
            raise BackendError(f"mplp backend: bad option value: {exc}") from exc
        if eps_rel <= 0 or tol <= 0 or max_retries < 0 or (eps_user is not None and eps_user <= 0):
            raise BackendError("mplp backend: epsilon, eps_rel and verify_tol must be > 0, max_retries ≥ 0")
        if explorer not in EXPLORERS:
            raise BackendError(f"mplp backend: unknown explorer {explorer!r} ({', '.join(EXPLORERS)})")
        geometric_ok = geometric_applies(program)
        if explorer == "geometric" and not geometric_ok:
            raise BackendError("mplp backend: the geometric explorer needs a θ-independent cost (F = 0), "
                               "decision variables and no fixed parameters; use explorer='mpqp'")
        inner_opts = SolveOptions(tolerances=options.tolerances, jobs=options.jobs, max_regions=options.max_regions,
                                  extra={k: v for k, v in extra.items() if k not in _OWN_OPTIONS})

        cone_zero, descent = recession_test(program)
        if not cone_zero and descent < -1e-9 * max(1.0, float(np.abs(program.c).max(initial=0.0))):
            # Unbounded wherever feasible: an error unless no θ is feasible at all.
            theta = feasible_parameter(program)
            if theta is None:
                stats = dict(backend=self.name, version=self.version, candidates=0, lps=0, regions=0,
                             optimizer="least-norm",
            unique_optimizer=False, continuous=True, seconds=time.perf_counter() - t0)
                if progress is not None:
                    progress(0, 0)
                return BackendResult(regions=[], stats=stats)
            raise _unbounded_error(theta)
        oracle = LPOracle(program)
        eps0, info = starting_epsilon(program, oracle, eps_rel)
        if info["unbounded_seeds"]:
            raise _unbounded_error(info["unbounded_seeds"][0])
        fallback = None
        if geometric_ok and explorer != "mpqp":
            try:
                return self._solve_geometric(program, options, progress, oracle, info, eps_user, tol, cone_zero, t0)
            except BackendError as exc:
                if explorer == "geometric":
                    raise
                fallback = str(exc)
        eps = eps_user if eps_user is not None else eps0
        inner = _inner_backend()

        history = []
        for attempt in range(max_retries + 1):
            qp = regularised_program(program, eps)
            if perturb > 0:
                # break primal degeneracy (slack rows of 1/∞-norm costs meet at vertices): the
                # perturbation only selects the active sets; regions are rebuilt on exact data
                rng = np.random.default_rng(0)
                qp = replace(qp, b=qp.b + perturb * rng.random(qp.b.shape[0]) * np.maximum(1.0, np.abs(qp.b)))
            res = inner.solve(qp, inner_opts, progress)
            if perturb > 0:
                res.regions, n_dropped = rebuild_exact(program, res.regions, eps, info["cost_scale"],
                                                       options.tolerances.region / 2)
                n_polished = len(res.regions)
            else:
                res.regions, n_polished = _polish(program, res.regions, info["cost_scale"], eps)
            failures, worst = verify_regions(program, res.regions, oracle, tol)
            history.append(dict(epsilon=eps, regions=len(res.regions), polished=n_polished, failures=len(failures),
                                max_gap=worst))
            if not failures:
                break
            if attempt == max_retries:
                i, th, why = failures[0]
                raise BackendError(
                    f"mplp backend: the regularised solution is not LP-optimal in {len(failures)} check point(s) "
                    f"after {max_retries} halvings of ε (last ε = {eps:.3g}); e.g. region {i} at "
                    f"θ = {np.array2string(th, precision=6)}: {why}"
                )
            eps *= 0.5

        regions = []
        for reg in res.regions:
            ex = dict(reg.extra)
            ex["regularised_multipliers"] = ex.pop("multipliers", None)
            ex["epsilon"] = eps
            regions.append(replace(reg, extra=ex))
        stats = dict(res.stats)
        if fallback is not None:
            stats["geometric_failure"] = fallback
        stats.update(
            backend=self.name,
            version=self.version,
            inner_backend=str(getattr(inner, "name", "mpqp")),
            inner_version=str(getattr(inner, "version", "?")),
            inner_seconds=res.stats.get("seconds"),
            epsilon=eps,
            epsilon_start=history[0]["epsilon"],
            epsilon_rule="user" if eps_user is not None else f"eps_rel*cost_scale/z_scale (eps_rel={eps_rel:g})",
            cost_scale=info["cost_scale"],
            z_scale=info["z_scale"],
            retries=len(history) - 1,
            attempts=history,
            verify_lps=oracle.count,
            verify_tol=tol,
            max_lp_gap=history[-1]["max_gap"],
            recession_cone_zero=bool(cone_zero),
            explorer="mpqp",
            optimizer="least-norm",
            unique_optimizer=False,
            continuous=True,
            regions=len(regions),
            seconds=time.perf_counter() - t0,
        )
        return BackendResult(regions=regions, stats=stats)


    def _solve_geometric(self, program, options, progress, oracle, info, eps_user, tol, cone_zero, t0):
        """Least-norm regions by geometric exploration (F = 0); see :mod:`.geometric`."""
        from empc_cli.highs import DenseLP

        from .geometric import Geometry, GeometryError
        from .regularise import cost_scale as _cost_scale

        s_q, s_z = info["cost_scale"], info["z_scale"]
        eps = eps_user if eps_user is not None else (1.0 if s_q <= 0 else GEO_EPS_REL * s_q / s_z)
        try:
            geo = Geometry(program, region_tol=options.tolerances.region, max_regions=options.max_regions,
                           progress=progress)
            sregs = geo.explore(eps, feasible_parameter(program))
        except GeometryError as exc:
            raise BackendError(f"mplp backend (geometric explorer): {exc}") from exc
        lp = DenseLP()
        regions = [_to_original(program, geo, r, max(_cost_scale(program), s_q), lp) for r in sregs]
        failures, worst = verify_regions(program, regions, oracle, tol)
        if failures:
            i, th, why = failures[0]
            raise BackendError(
                f"mplp backend (geometric explorer): {len(failures)} region(s) failed the LP-optimality check; "
                f"e.g. region {i} at θ = {np.array2string(th, precision=6)}: {why}"
            )
        stats = dict(geo.stats)
        stats.update(
            backend=self.name,
            version=self.version,
            explorer="geometric",
            candidates=len(geo.sets),
            lps=geo.lp.count + stats["facet_lps"],
            epsilon_point_solves=geo.eps,
            cost_scale=s_q,
            z_scale=s_z,
            verify_lps=oracle.count,
            verify_tol=tol,
            max_lp_gap=worst,
            recession_cone_zero=bool(cone_zero),
            optimizer="least-norm",
            unique_optimizer=False,
            continuous=True,
            regions=len(regions),
            seconds=time.perf_counter() - t0,
        )
        if progress is not None:
            progress(len(regions), 0)
        return BackendResult(regions=regions, stats=stats)


backend = MPLPBackend()

__all__ = ["backend", "MPLPBackend", "verify_regions", "geometric_applies"]
