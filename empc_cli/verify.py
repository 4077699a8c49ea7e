"""Check an explicit law against online solves of the same MPC problem.

``verify_partition`` samples θ (uniform in the parameter box, plus points a
small step either side of region facets), evaluates the in-memory partition and
optionally an exported evaluator module, solves the MPC problem online with a
solver plugin, and compares:

* feasibility: the law returns NaN exactly where the online problem is infeasible;
* the applied input u0 within ``atol + rtol·max(1, |u0|)``; where the optimiser
  is not unique (mpLP, hybrid: ``metadata["unique_optimizer"]`` false) a
  different u0 is accepted when the online problem with u_0 fixed to the
  explicit u0 reaches the same optimal cost;
* the explicit cost J_i(θ) with the online optimum (relative ``cost_rtol``);
* the exported module with the in-memory partition (to 1e-9).

It re-checks rather than trusts: the online solver plugin re-derives residuals
and cost from the trajectory it returns.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from .plugin_api import Status


@dataclass
class Mismatch:
    """One disagreeing sample."""

    theta: list
    kind: str  # "feasibility", "input", "cost", "module", "solver-error"
    error: float
    detail: str = ""


@dataclass
class VerifyReport:
    """What ``empc verify`` found; ``ok`` is True only with zero mismatches."""

    name: str
    samples: int
    feasible: int = 0
    infeasible: int = 0
    agree: int = 0
    mismatches: list = field(default_factory=list)
    worst_input_error: float = 0.0
    worst_cost_error: float = 0.0
    worst_theta: list | None = None
    module_checked: bool = False
    stale: list = field(default_factory=list)
    boundary: int = 0
    alternative_optima: int = 0
    seconds: float = 0.0
    solver: str = ""
    tiebreak: str = "obj"

    @property
    def ok(self) -> bool:
        return not self.mismatches and not self.stale

    def as_dict(self) -> dict:
        return {
            "name": self.name, "ok": self.ok, "samples": self.samples, "feasible": self.feasible,
            "infeasible": self.infeasible, "agree": self.agree, "mismatches": len(self.mismatches),
            "worst_input_error": self.worst_input_error, "worst_cost_error": self.worst_cost_error,
            "worst_theta": self.worst_theta, "module_checked": self.module_checked, "stale": self.stale,
            "boundary": self.boundary,
            "alternative_optima": self.alternative_optima,
            "seconds": round(self.seconds, 3), "solver": self.solver, "tiebreak": self.tiebreak,
            "first_mismatches": [m.__dict__ for m in self.mismatches[:20]],
        }


def sample_parameters(partition, n: int, seed: int = 0, facet_fraction: float = 0.25, facet_step: float = 1e-5,
                      integer=None) -> np.ndarray:
    """``n`` parameter samples: uniform in the box, and a fraction near region facets.

    Facet points: from a region's interior point walk along a random direction
    to the first facet hit, then step ``facet_step`` (relative to the box size)
    to either side of it. Boundary points of the feasible set are included this
    way too, from both sides. Entries flagged in ``integer`` (integer
    parameters) are rounded to the nearest integer in the box: there facet
    points become the lattice points on either side of a region boundary.
    """
    rng = np.random.default_rng(seed)
    lb, ub = np.asarray(partition.theta_lb, float), np.asarray(partition.theta_ub, float)
    width = np.maximum(ub - lb, 1e-12)
    n_facet = int(round(n * facet_fraction)) if partition.n_regions else 0
    uniform = lb + rng.random((n - n_facet, len(lb))) * width
    pts = [uniform]
    facet = []
    regions = [r for r in partition.regions if r.point is not None and np.all(np.isfinite(r.point))]
    while regions and len(facet) < n_facet:
        r = regions[rng.integers(len(regions))]
        d = rng.standard_normal(len(lb)) * width
        Hd = r.H @ d
        slack = r.h - r.H @ r.point
        pos = Hd > 1e-14
        if not np.any(pos):
            continue
        t = np.min(slack[pos] / Hd[pos])
        step = facet_step * np.linalg.norm(width) / np.linalg.norm(d)
        for s in (t - step, t + step):
            x = r.point + s * d
            if np.all(x >= lb) and np.all(x <= ub):
                facet.append(x)
    if facet:
        pts.append(np.array(facet[:n_facet]))
    out = np.vstack(pts)
    if integer is not None and np.any(integer):
        integer = np.asarray(integer, bool)
        lo, hi = np.ceil(lb[integer] - 1e-9), np.floor(ub[integer] + 1e-9)
        out[:, integer] = np.clip(np.round(out[:, integer]), lo, hi)
    return out


def verify_partition(problem, partition, solver, *, samples: int = 2000, seed: int = 0, tiebreak: str = "obj",
                     module=None, atol: float = 1e-6, rtol: float = 1e-6, cost_rtol: float = 1e-6,
                     tol: float = 1e-8, boundary_margin: float = 1e-6, progress=None) -> VerifyReport:
    """Compare ``partition`` (and ``module``, if given) with ``solver`` on sampled θ.

    A feasibility disagreement at a θ whose online constraint margin is within
    ``boundary_margin`` (scaled) is counted in ``report.boundary``, not as a
    mismatch: there the answer depends on tolerances, not on the law. Solvers
    without a ``feasibility_margin`` method get no such allowance.
    """
    t0 = time.perf_counter()
    integer = getattr(problem, "theta_integer", None)
    thetas = sample_parameters(partition, samples, seed, integer=integer)
    report = VerifyReport(name=partition.name, samples=len(thetas), solver=getattr(solver, "name", ""),
                          tiebreak=tiebreak, module_checked=module is not None)
    func = getattr(module, partition.name) if module is not None else None
    unique = bool(partition.metadata.get("unique_optimizer", True))
    worst = -1.0
    for count, theta in enumerate(thetas):
        u_exp = partition.evaluate(theta, tiebreak, tol)
        j_exp = partition.cost(theta, tiebreak, tol)
        bad = None
        if func is not None:
            u_mod = np.asarray(func(theta), dtype=float)
            same_nan = np.array_equal(np.isnan(u_mod), np.isnan(u_exp))
            diff = float(np.nanmax(np.abs(u_mod - u_exp), initial=0.0)) if same_nan else np.inf
            if not same_nan or diff > 1e-9:
                bad = Mismatch(theta.tolist(), "module", diff, "exported module differs from the partition")
        res = solver.solve(problem, theta)
        if bad is None:
            if res.status == Status.OPTIMAL:
                report.feasible += 1
                if np.any(np.isnan(u_exp)):
                    bad = Mismatch(theta.tolist(), "feasibility", np.inf, "online feasible, explicit law returns NaN")
                else:
                    u_on = np.asarray(res.u0, float)
                    err = float(np.max(np.abs(u_exp - u_on)))
                    lim = atol + rtol * max(1.0, float(np.max(np.abs(u_on))))
                    cerr = abs(j_exp - res.cost) / max(1.0, abs(res.cost))
                    if err > lim and not unique:
                        # several optimal inputs: the explicit u0 must start an optimal sequence
                        fixed = solver.solve(problem, theta, u0=u_exp)
                        if fixed.status == Status.OPTIMAL and abs(fixed.cost - res.cost) <= cost_rtol * max(1.0, abs(res.cost)):
                            err = 0.0  # the explicit u0 is optimal too
                            report.alternative_optima += 1
                    report.worst_input_error = max(report.worst_input_error, err)
                    report.worst_cost_error = max(report.worst_cost_error, cerr)
                    if err > worst:
                        worst, report.worst_theta = err, theta.tolist()
                    if err > lim:
                        bad = Mismatch(theta.tolist(), "input", err, f"explicit {u_exp.tolist()} vs online {u_on.tolist()}")
                    elif cerr > cost_rtol:
                        bad = Mismatch(theta.tolist(), "cost", cerr, f"explicit J {j_exp:.10g} vs online {res.cost:.10g}")
            elif res.status == Status.INFEASIBLE:
                report.infeasible += 1
                if not np.all(np.isnan(u_exp)):
                    bad = Mismatch(theta.tolist(), "feasibility", np.inf, "online infeasible, explicit law returns a value")
            else:
                bad = Mismatch(theta.tolist(), "solver-error", np.inf, f"online solver: {res.status.value} {res.message}")
        if bad is not None and bad.kind == "feasibility" and _on_boundary(solver, problem, theta, boundary_margin):
            bad = None  # within the online solver's own feasibility tolerance of the boundary
            report.boundary += 1
        if bad is None:
            report.agree += 1
        else:
            report.mismatches.append(bad)
        if progress is not None and (count % 100 == 0 or count == len(thetas) - 1):
            progress(count + 1, len(thetas))
    report.seconds = time.perf_counter() - t0
    return report


def _on_boundary(solver, problem, theta, margin: float) -> bool:
    fm = getattr(solver, "feasibility_margin", None)
    if fm is None:
        return False
    value = fm(problem, theta)
    return bool(np.isfinite(value) and abs(value) <= margin)
