"""mpLP conformance suite: every backend whose capabilities include "mplp" must pass it.

Problems in ``conformance_mplp``.  The reference is scipy's ``linprog``
(HiGHS, tolerances 1e-10) at each sampled θ.  Checks (ALGORITHMS.md (b)):

1. no holes — every LP-feasible sample (≥ 5000 uniform + points 1e-7 either
   side of region facets) lies in a region (tol 1e-7, unit rows in θ);
2. every sample strictly inside a region is LP-feasible;
3. the law is feasible and LP-optimal (1e-7 relative), and the region's
   ``program.law_cost`` equals the LP optimum;
4. overlaps — every pairwise intersection has Chebyshev radius ≤ 1e-7
   (bounding-box pre-filter), and ≤ 1 % of uniform samples are in > 1 region;
5. facet audit — 1e-6 outward from each facet's Chebyshev centre the point is
   LP-infeasible, outside Θ, or in another region (and, for backends that
   declare ``continuous``, the two laws agree there);
6. known facts (b3 value and split, the 1-D law, b1 at θ = 0);
7. determinism.

The ∞-norm double integrator runs with horizon ``EMPC_MPLP_DI_HORIZON``
(default 5, the shipped problem: about 1 s to solve with the geometric
explorer, 76 regions).  Further degenerate cases: duplicate/scaled/parameter
rows (``dup_rows``), a dual degenerate cost with a whole 2-D face optimal
(``face_3d``), 1-norm MPC with two inputs (``mpc1_2in``) and with a free
reference, p = 3 (``mpc1_track``).
"""

from __future__ import annotations

import os
from importlib.metadata import entry_points

import numpy as np
import pytest
from scipy.optimize import linprog

import conformance_mplp as cm
from empc_cli.errors import BackendError, DimensionError
from empc_cli.plugin_api import SolveOptions
from empc_cli.program import MPLP

DI_HORIZON = int(os.environ.get("EMPC_MPLP_DI_HORIZON", "5"))
CASES = {c.name: c for c in cm.all_cases(DI_HORIZON)}
HOLE_TOL = 1e-7
LP_OPTS = {"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10}


def _mplp_backends():
    out = []
    for ep in sorted(entry_points(group="empc.backends"), key=lambda e: e.name):
        try:
            obj = ep.load()
        except Exception:  # a broken plugin is the registry tests' business
            continue
        if "mplp" in obj.capabilities.programs:
            out.append((ep.name, obj))
    return out


BACKENDS = dict(_mplp_backends())
params = pytest.mark.parametrize("bname,cname", [(b, c) for b in BACKENDS for c in CASES])

_SOLVED, _SAMPLED = {}, {}


def solved(bname, cname):
    key = (bname, cname)
    if key not in _SOLVED:
        case = CASES[cname]
        _SOLVED[key] = (case, BACKENDS[bname].solve(case.program, SolveOptions()))
    return _SOLVED[key]


def lp_at(P: MPLP, theta):
    """(status, J*, z) of the LP at θ with scipy: status 0 optimal, 2 infeasible, 3 unbounded."""
    q = P.F @ theta + P.c
    w = P.b + P.S @ theta
    ine = ~P.eq
    kw = dict(A_ub=P.A[ine], b_ub=w[ine]) if ine.any() else {}
    if P.eq.any():
        kw.update(A_eq=P.A[P.eq], b_eq=w[P.eq])
    res = linprog(q, bounds=[(None, None)] * P.n_z, method="highs", options=LP_OPTS, **kw)
    if res.status != 0:
        return res.status, None, None
    return 0, P.objective(res.x, theta), res.x


class RefLP:
    """The same LP on one warm-started ``highspy.Highs`` (scipy's overhead × 5000 samples is too slow)."""

    def __init__(self, P: MPLP):
        import highspy

        self.hs, self.P = highspy, P
        h = self.h = highspy.Highs()
        h.setOptionValue("output_flag", False)
        for k, v in LP_OPTS.items():
            h.setOptionValue(k, v)
        inf = highspy.kHighsInf
        n, m = P.n_z, P.n_constraints
        h.addVars(n, np.full(n, -inf), np.full(n, inf))
        A = np.asarray(P.A)
        for i in range(m):
            nz = np.flatnonzero(A[i])
            h.addRow(-inf, 0.0, nz.size, nz.astype(np.int32), A[i, nz])
        self.cols, self.rows, self.inf = np.arange(n, dtype=np.int32), np.arange(m, dtype=np.int32), inf

    def __call__(self, theta):
        P, h, hs = self.P, self.h, self.hs
        w = P.b + P.S @ theta
        h.changeColsCost(P.n_z, self.cols, P.F @ theta + P.c)
        h.changeRowsBounds(P.n_constraints, self.rows, np.where(P.eq, w, -self.inf), w)
        h.run()
        st = h.getModelStatus()
        if st == hs.HighsModelStatus.kOptimal:
            z = np.array(h.getSolution().col_value)
            return 0, P.objective(z, theta), z
        if st == hs.HighsModelStatus.kInfeasible:
            return 2, None, None
        h.clearSolver()
        return lp_at(P, theta)  # anything unclear: ask scipy


def in_theta(P, Th, tol=1e-12):
    return np.all(Th @ P.CRa.T <= P.CRb + tol, axis=1)


def violations(res, Th):
    V = np.empty((Th.shape[0], len(res.regions)))
    for j, reg in enumerate(res.regions):
        V[:, j] = (Th @ reg.H.T - reg.h).max(axis=1) if reg.H.shape[0] else -1.0
    return V


def sampled(bname, cname):
    """Uniform samples + facet points, their LP solutions and the violation matrix."""
    key = (bname, cname)
    if key not in _SAMPLED:
        case, res = solved(bname, cname)
        P = case.program
        rng = np.random.default_rng(11)
        Th = rng.uniform(P.theta_lb, P.theta_ub, (case.samples, P.n_theta))
        Th = Th[in_theta(P, Th)]
        n_uniform = Th.shape[0]
        near = []
        for reg in res.regions[:: max(1, len(res.regions) // 80)]:
            for _ in range(3):
                d = rng.standard_normal(P.n_theta)
                d /= np.linalg.norm(d)
                sp = reg.H @ d
                with np.errstate(divide="ignore", invalid="ignore"):
                    steps = np.where(sp > 1e-12, (reg.h - reg.H @ reg.point) / sp, np.inf)
                s = steps.min()
                if np.isfinite(s):
                    near += [reg.point + (s - 1e-7) * d, reg.point + (s + 1e-7) * d]
        if near:
            near = np.array(near)
            Th = np.vstack([Th, near[in_theta(P, near)]])
        ref = RefLP(P)
        sols = [ref(th) for th in Th]
        # Spot-check the fast reference against scipy's linprog.
        for i in range(0, len(Th), max(1, len(Th) // 50)):
            st, J, _ = lp_at(P, Th[i])
            assert st == sols[i][0] and (st != 0 or abs(J - sols[i][1]) <= 1e-9 * max(1.0, abs(J)))
        _SAMPLED[key] = (case, res, Th, sols, violations(res, Th), n_uniform)
    return _SAMPLED[key]


# ------------------------------------------------------------------- tests
def test_some_backend_solves_mplp():
    assert BACKENDS, "no installed backend declares the 'mplp' program kind"


@params
def test_result_shape_and_stats(bname, cname):
    case, res = solved(bname, cname)
    P = case.program
    assert res.stats["regions"] == len(res.regions) > 0
    assert "seconds" in res.stats
    assert res.stats.get("unique_optimizer") is False, "an LP optimiser is not unique in general"
    assert "continuous" in res.stats
    for reg in res.regions:
        assert reg.H.shape[1] == P.n_theta and reg.K.shape == (P.n_z, P.n_theta) and reg.k.shape == (P.n_z,)
        assert list(reg.active) == sorted(reg.active) and all(0 <= i < P.n_constraints for i in reg.active)
        assert np.allclose(np.linalg.norm(reg.H, axis=1), 1.0, atol=1e-9)
        assert np.all(reg.H @ reg.point <= reg.h + 1e-12)


@params
def test_no_holes_and_regions_feasible(bname, cname):
    case, res, Th, sols, V, _ = sampled(bname, cname)
    feas = np.array([s[0] == 0 for s in sols])
    assert not any(s[0] == 3 for s in sols), "reference LP unbounded: bad test problem"
    inside = V.min(axis=1) <= HOLE_TOL
    holes = np.flatnonzero(feas & ~inside)
    assert holes.size == 0, f"{holes.size} of {feas.sum()} LP-feasible samples in no region, e.g. θ={Th[holes[0]]}"
    strictly = V.min(axis=1) <= -1e-9
    bad = np.flatnonzero(strictly & ~feas)
    assert bad.size == 0, f"{bad.size} samples strictly inside a region where the LP is infeasible, e.g. θ={Th[bad[0]]}"
    assert feas.sum() > 0.05 * len(Th)


@params
def test_law_feasible_and_lp_optimal(bname, cname):
    case, res, Th, sols, V, _ = sampled(bname, cname)
    P = case.program
    checked = 0
    for i, (st, J, _) in enumerate(sols):
        if st != 0:
            continue
        th = Th[i]
        w = P.b + P.S @ th
        for j in np.flatnonzero(V[i] <= 0.0):
            reg = res.regions[j]
            z = reg.K @ th + reg.k
            viol = P.A @ z - w
            viol[P.eq] = np.abs(viol[P.eq])
            assert viol.max(initial=-np.inf) <= 1e-7 * max(1.0, np.abs(w).max()), \
                f"law infeasible by {viol.max():.3g} at θ={th} (region {reg.active})"
            scale = max(1.0, abs(J))
            Jz = P.objective(z, th)
            assert abs(Jz - J) <= 1e-7 * scale, f"law cost {Jz} vs LP optimum {J} at θ={th} ({reg.active})"
            gam, alp, bet = P.law_cost(reg.K, reg.k)
            Jc = th @ gam @ th + alp @ th + bet
            assert abs(Jc - J) <= 1e-7 * scale, f"law_cost {Jc} vs LP optimum {J} at θ={th}"
            checked += 1
    assert checked > 0


@params
def test_least_norm_when_declared(bname, cname):
    """A backend that declares stats['optimizer'] == 'least-norm' must return the least-norm LP optimiser."""
    import daqp

    case, res, Th, sols, V, _ = sampled(bname, cname)
    if res.stats.get("optimizer") != "least-norm":
        pytest.skip("backend does not declare the least-norm optimiser")
    P = case.program
    count = 0
    for i in range(0, len(Th), max(1, len(Th) // 300)):
        st, J, _ = sols[i]
        js = np.flatnonzero(V[i] <= -1e-7)
        if st != 0 or not js.size:
            continue
        th = Th[i]
        q = P.F @ th + P.c
        w = P.b + P.S @ th
        # min ½‖z‖² s.t. A z ≤ w, q'z ≤ J* (+ a hair): the least-norm optimiser.
        lin = J - (P.objective(np.zeros(P.n_z), th))
        A = np.vstack([P.A, q])
        bu = np.concatenate([w, [lin + 1e-10 * max(1.0, abs(lin))]])
        bl = np.concatenate([np.where(P.eq, w, -1e30), [-1e30]])
        sense = np.concatenate([np.where(P.eq, 5, 0), [0]]).astype(np.int32)
        zr, _, flag, _ = daqp.solve(np.eye(P.n_z), np.zeros(P.n_z), A, bu, bl, sense, primal_tol=1e-11)
        assert flag in (1, 2), f"reference least-norm QP failed at θ={th}"
        reg = res.regions[js[0]]
        z = reg.K @ th + reg.k
        assert np.max(np.abs(z - zr)) <= 1e-4 * max(1.0, np.abs(zr).max()), f"z {z} is not least-norm {zr} at θ={th}"
        count += 1
    assert count > 0


def _cheb(Hm, hm, p):
    nrm = np.linalg.norm(Hm, axis=1)
    lp = linprog(np.r_[np.zeros(p), -1.0], A_ub=np.column_stack([Hm, nrm]), b_ub=hm,
                 bounds=[(None, None)] * p + [(None, 1e3)], method="highs")
    return (-lp.fun, lp.x[:p]) if lp.status == 0 else (-np.inf, None)


@params
def test_no_overlaps(bname, cname):
    case, res, Th, sols, V, n_uniform = sampled(bname, cname)
    p = case.program.n_theta
    boxes = []
    for reg in res.regions:
        lo, hi = np.empty(p), np.empty(p)
        for i in range(p):
            e = np.eye(p)[i]
            lo[i] = linprog(e, A_ub=reg.H, b_ub=reg.h, bounds=[(None, None)] * p, method="highs").fun
            hi[i] = -linprog(-e, A_ub=reg.H, b_ub=reg.h, bounds=[(None, None)] * p, method="highs").fun
        boxes.append((lo, hi))
    same_law = []
    for a in range(len(res.regions)):
        for b in range(a + 1, len(res.regions)):
            (la, ha), (lb, hb) = boxes[a], boxes[b]
            if np.any(la > hb + 1e-9) or np.any(lb > ha + 1e-9):
                continue
            ra, rb = res.regions[a], res.regions[b]
            r, c = _cheb(np.vstack([ra.H, rb.H]), np.concatenate([ra.h, rb.h]), p)
            if r <= 1e-7:
                continue
            same = np.allclose(ra.K @ c + ra.k, rb.K @ c + rb.k, atol=1e-8) and np.allclose(ra.K, rb.K, atol=1e-8)
            assert same, f"regions {ra.active} and {rb.active} overlap with DIFFERENT laws (radius {r:.3g})"
            same_law.append((ra.active, rb.active, r))
    # identical (region, law) pairs from primal degenerate active sets are merged by the backend
    assert not same_law, (f"{len(same_law)} overlapping pairs with identical laws, "
                          f"e.g. {same_law[0][0]} / {same_law[0][1]} radius {same_law[0][2]:.3g}")
    multi = (V[:n_uniform] <= 0.0).sum(axis=1) > 1
    assert multi.mean() <= 0.01


@params
def test_facet_audit(bname, cname):
    case, res = solved(bname, cname)
    P = case.program
    p = P.n_theta
    continuous = bool(res.stats.get("continuous", False))
    step = 1e-6
    regs = list(range(len(res.regions)))[:: max(1, len(res.regions) // 40)]
    for j in regs:
        reg = res.regions[j]
        for i in range(reg.H.shape[0]):
            a, hi = reg.H[i], reg.h[i]
            rest = np.delete(np.arange(reg.H.shape[0]), i)
            # Chebyshev centre of the facet: in the hyperplane a'θ = h_i.
            Hr = reg.H[rest]
            proj = Hr - np.outer(Hr @ a, a)
            nrm = np.linalg.norm(proj, axis=1)
            lp = linprog(np.r_[np.zeros(p), -1.0], A_ub=np.column_stack([Hr, nrm]), b_ub=reg.h[rest],
                         A_eq=np.r_[a, 0.0][None, :], b_eq=[hi],
                         bounds=[(None, None)] * p + [(None, 1e3)], method="highs")
            if lp.status != 0 or -lp.fun <= 1e-9:
                continue  # numerically a ridge, not a facet
            fc = lp.x[:p]
            out = fc + step * a
            if not in_theta(P, out[None, :])[0]:
                continue
            st, J, _ = lp_at(P, out)
            if st != 0:
                continue
            viol = np.array([(r.H @ out - r.h).max() for r in res.regions])
            viol[j] = np.inf
            others = np.flatnonzero(viol <= HOLE_TOL)
            assert others.size, f"facet {i} of region {reg.active}: θ={out} is LP-feasible and in no other region"
            if continuous:
                z_here = reg.K @ out + reg.k
                for o in others:
                    z_o = res.regions[o].K @ out + res.regions[o].k
                    assert np.max(np.abs(z_here - z_o)) <= 1e-4 * max(1.0, np.abs(z_o).max()), \
                        f"law jumps across facet {i} of region {reg.active} at θ={out}"


@params
def test_known_facts(bname, cname):
    case, res = solved(bname, cname)
    P = case.program
    if case.n_regions is not None:
        assert len(res.regions) == case.n_regions
    least_norm = res.stats.get("optimizer") == "least-norm"
    for theta, z_exp, J_exp in case.laws:
        js = [j for j, r in enumerate(res.regions) if np.all(r.H @ theta <= r.h + 1e-9)]
        assert js, f"θ={theta} in no region"
        for j in js:
            reg = res.regions[j]
            gam, alp, bet = P.law_cost(reg.K, reg.k)
            assert abs(theta @ gam @ theta + alp @ theta + bet - J_exp) <= 1e-9 * max(1.0, abs(J_exp))
            if z_exp is not None and (least_norm or cname in ("b3_cone",)):
                assert np.allclose(reg.K @ theta + reg.k, z_exp, atol=1e-8), (theta, reg.K @ theta + reg.k, z_exp)


@pytest.mark.parametrize("bname", list(BACKENDS))
def test_b3_split_at_m_equals_2n(bname):
    case, res = solved(bname, "b3_cone")
    laws = set()
    for reg in res.regions:
        n, m = reg.point
        K = np.round(reg.K, 9) + 0.0
        if m > 2 * n:  # z = (n, n, n)
            assert np.allclose(reg.K, [[1, 0]] * 3) and np.allclose(reg.k, 0)
        else:          # z = (m/2, m/2, m/2)
            assert np.allclose(reg.K, [[0, 0.5]] * 3) and np.allclose(reg.k, 0)
        laws.add(K.tobytes())
        # The split line m = 2n is a facet of both regions.
        normal = np.array([2.0, -1.0]) / np.sqrt(5.0)
        assert any(np.allclose(np.abs(reg.H[i]), np.abs(normal), atol=1e-9) and abs(reg.h[i]) <= 1e-9
                   for i in range(reg.H.shape[0]))
    assert len(laws) == 2


@pytest.mark.parametrize("bname", list(BACKENDS))
def test_1d_law(bname):
    case, res = solved(bname, "lp_1d")
    regs = sorted(res.regions, key=lambda r: r.point[0])
    # Θ_feas = [−1, 6]: regions [−1, 0] and [0, 6].
    lo = [(-r.h[r.H[:, 0] < 0] / -r.H[r.H[:, 0] < 0, 0]).max() for r in regs]
    hi = [(r.h[r.H[:, 0] > 0] / r.H[r.H[:, 0] > 0, 0]).min() for r in regs]
    assert np.allclose(lo, [-1.0, 0.0], atol=1e-9) and np.allclose(hi, [0.0, 6.0], atol=1e-9)
    if res.stats.get("optimizer") == "least-norm":
        assert np.allclose(regs[0].K, 0) and np.allclose(regs[0].k, 0)
        assert np.allclose(regs[1].K, [[0.5], [0.5]]) and np.allclose(regs[1].k, 0)


@pytest.mark.parametrize("bname,cname", [(b, c) for b in BACKENDS for c in CASES])
def test_deterministic(bname, cname):
    case, r1 = solved(bname, cname)
    r2 = BACKENDS[bname].solve(case.program, SolveOptions())
    assert [r.active for r in r1.regions] == [r.active for r in r2.regions]
    for x, y in zip(r1.regions, r2.regions):
        for f in ("H", "h", "K", "k", "point"):
            assert np.array_equal(getattr(x, f), getattr(y, f))


@pytest.mark.parametrize("bname", list(BACKENDS))
def test_unbounded_lp_raises(bname):
    # min −z s.t. z ≥ θ: unbounded below for every θ.
    P = MPLP.create(None, [-1.0], [[-1.0]], [0.0], [[-1.0]], [-1.0], [1.0])
    with pytest.raises(BackendError, match="unbounded"):
        BACKENDS[bname].solve(P, SolveOptions())


@pytest.mark.parametrize("bname", list(BACKENDS))
def test_partly_unbounded_lp_raises(bname):
    # min θ z s.t. −1 ≤ ... only z ≥ 0: unbounded for θ < 0 (F ≠ 0).
    P = MPLP.create([[1.0]], [0.0], [[-1.0]], [0.0], None, [-1.0], [1.0])
    with pytest.raises(BackendError, match="unbounded"):
        BACKENDS[bname].solve(P, SolveOptions())


@pytest.mark.parametrize("bname", list(BACKENDS))
def test_infeasible_everywhere_gives_no_regions(bname):
    # 1 + θ ≤ z ≤ θ − 1: empty for every θ, and min −z would be unbounded if it were not.
    P = MPLP.create(None, [-1.0], [[1.0], [-1.0]], [-1.0, -1.0], [[1.0], [-1.0]], [-1.0], [1.0])
    res = BACKENDS[bname].solve(P, SolveOptions())
    assert res.regions == []


def test_unbounded_parameter_set_is_refused():
    """b3 with Θ = {θ ≥ 0} (PPOPT #74): a clear error, never an empty solution."""
    A = np.eye(3)
    with pytest.raises(DimensionError, match="finite"):
        MPLP.create(None, [-1, -1, -1], A, np.zeros(3), np.zeros((3, 2)), [0, 0], [np.inf, np.inf])


@pytest.mark.parametrize("bname", list(BACKENDS))
def test_rejects_other_program_kinds(bname):
    from empc_cli.program import MPQP

    P = MPQP.create([[1.0]], None, None, [[1.0]], [1.0], None, [-1.0], [1.0])
    with pytest.raises(BackendError):
        BACKENDS[bname].solve(P, SolveOptions())


# ------------------------------------------------- the mplp backend's own routes
needs_mplp = pytest.mark.skipif("mplp" not in BACKENDS, reason="the first-party mplp backend is not installed")


@needs_mplp
@pytest.mark.parametrize("cname", ["b1_dual_degenerate", "face_3d", "lp_1d", "dup_rows", "mpc1_track"])
def test_mplp_geometric_and_mpqp_routes_agree(cname):
    """Both explorers return the least-norm optimiser: equal laws wherever both have a region."""
    case, geo = solved("mplp", cname)
    assert geo.stats["explorer"] == "geometric"
    reg = BACKENDS["mplp"].solve(case.program, SolveOptions(extra={"explorer": "mpqp"}))
    assert reg.stats["explorer"] == "mpqp"
    P = case.program
    rng = np.random.default_rng(7)
    Th = P.theta_lb + rng.random((2000, P.n_theta)) * (P.theta_ub - P.theta_lb)
    Vg, Vr = violations(geo, Th), violations(reg, Th)
    compared = 0
    for i in np.flatnonzero((Vg.min(axis=1) <= -1e-7) & (Vr.min(axis=1) <= -1e-7)):
        a, b = geo.regions[int(np.argmin(Vg[i]))], reg.regions[int(np.argmin(Vr[i]))]
        za, zb = a.K @ Th[i] + a.k, b.K @ Th[i] + b.k
        assert np.allclose(za, zb, atol=1e-6 * max(1.0, np.abs(zb).max())), (Th[i], za, zb)
        compared += 1
    assert compared > 0
    # the two routes cover the same set: a point well inside one route's regions is in the other's
    assert not np.any((Vg.min(axis=1) <= -1e-7) & (Vr.min(axis=1) > 1e-7))
    assert not np.any((Vr.min(axis=1) <= -1e-7) & (Vg.min(axis=1) > 1e-7))


@needs_mplp
@pytest.mark.parametrize("cname", list(CASES))
def test_mplp_geometric_coverage_stats(cname):
    """Every facet piece was resolved and the final audit found no uncovered feasible point."""
    case, res = solved("mplp", cname)
    st = res.stats
    assert st["explorer"] == "geometric"
    assert st["unresolved_pieces"] == 0 and st["audit_reseeds"] == 0, st
    assert st["audit_points"] > 0 and st["facets"] >= st["boundary_facets"]


@needs_mplp
def test_mplp_explorer_option_checked():
    mplp = BACKENDS["mplp"]
    with pytest.raises(BackendError, match="explorer"):
        mplp.solve(CASES["lp_1d"].program, SolveOptions(extra={"explorer": "bogus"}))
    # F ≠ 0: the geometric explorer does not apply; "auto" takes the mpQP route
    P = MPLP.create([[1.0], [0.0]], [0.0, 1.0], [[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [1.0, -1.0]],
                    [1.0, 1.0, 0.0, 0.0], None, [-1.0], [1.0])
    with pytest.raises(BackendError, match="geometric explorer needs"):
        mplp.solve(P, SolveOptions(extra={"explorer": "geometric"}))
    assert mplp.solve(P, SolveOptions()).stats["explorer"] == "mpqp"
