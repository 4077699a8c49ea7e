"""Conformance suite: every registered ``empc.backends`` backend must pass it.

For each backend and named problem (``conformance_problems``) the explicit
solution is compared with online QP solves on seeded samples (uniform in Θ
plus points next to region facets), with a brute-force enumeration of active
sets where that is cheap, and with the facts known about each problem.
Containment is judged in scaled parameters t ∈ [−1, 1]^p (θ = mid + half·t)
with unit rows, as ALGORITHMS.md (e) prescribes.
"""

from __future__ import annotations

import itertools
from importlib.metadata import entry_points

import daqp
import numpy as np
import pytest
from scipy.optimize import linprog

import conformance_problems as cp
from empc_cli.errors import BackendError
from empc_cli.plugin_api import BackendResult, SolveOptions
from empc_cli.program import MPQP

# every installed backend that declares it solves mpQPs must pass this suite
BACKENDS = sorted((ep for ep in entry_points(group="empc.backends") if "mpqp" in ep.load().capabilities.programs),
                  key=lambda ep: ep.name)
CASES = {c.name: c for c in cp.all_cases()}
HOLE_TOL = 1e-6  # scaled units
Z_TOL = 1e-5


def _backend(name):
    return next(ep for ep in BACKENDS if ep.name == name).load()


_SOLVED = {}


def solved(bname, cname):
    """(case, result), solved once per session."""
    key = (bname, cname)
    if key not in _SOLVED:
        case = CASES[cname]
        _SOLVED[key] = (case, _backend(bname).solve(case.program, SolveOptions()))
    return _SOLVED[key]


backend_names = [ep.name for ep in BACKENDS]
params = pytest.mark.parametrize("bname,cname", [(b, c) for b in backend_names for c in CASES])


def params_where(keep):
    """Parametrise over the backends × the cases for which ``keep(case_name, case)`` holds."""
    return pytest.mark.parametrize("bname,cname", [(b, c) for b in backend_names for c, case in CASES.items() if keep(c, case)])


# ----------------------------------------------------------------- helpers
def scaling(P: MPQP):
    """free indices, mid, half of the parameter box."""
    mid = 0.5 * (P.theta_lb + P.theta_ub)
    half = 0.5 * (P.theta_ub - P.theta_lb)
    free = np.flatnonzero(half > 0)
    return free, mid, half


def to_theta(P, T):
    free, mid, half = scaling(P)
    Th = np.tile(mid, (T.shape[0], 1))
    Th[:, free] += T * half[free]
    return Th


def scaled_rows(P, H, h):
    """Region rows H θ ≤ h as unit rows in t (fixed parameters substituted)."""
    free, mid, half = scaling(P)
    G = H[:, free] * half[free]
    g = h - H @ mid
    nrm = np.linalg.norm(G, axis=1)
    return G / nrm[:, None], g / nrm


def online(P: MPQP, theta, singular=False):
    """(z*, J*, λ) of the online QP at θ, or None if infeasible."""
    q = P.F @ theta + P.c
    w = P.b + P.S @ theta
    if not singular:
        blo = np.where(P.eq, w, -1e30)
        sense = np.where(P.eq, 5, 0).astype(np.int32)
        z, _, flag, info = daqp.solve(np.array(P.H), q, np.array(P.A), w, blo, sense, primal_tol=1e-10)
        if flag in (1, 2):
            return np.asarray(z), P.objective(np.asarray(z), theta)
        if flag == -1:
            return None
    import cvxpy as cvx  # degenerate or singular: an independent interior-point solve

    z = cvx.Variable(P.n_z)
    cons = []
    ine = ~P.eq
    if ine.any():
        cons.append(P.A[ine] @ z <= w[ine])
    if P.eq.any():
        cons.append(P.A[P.eq] @ z == w[P.eq])
    prob = cvx.Problem(cvx.Minimize(0.5 * cvx.quad_form(z, cvx.psd_wrap(P.H)) + q @ z), cons)
    prob.solve(solver="CLARABEL")
    if prob.status not in ("optimal", "optimal_inaccurate"):
        return None
    zv = np.asarray(z.value)
    return zv, P.objective(zv, theta)


def samples(case, result, n=None, seed=0):
    """Uniform samples in Θ plus points 1e-7 either side of region facets (scaled)."""
    P = case.program
    free, mid, half = scaling(P)
    rng = np.random.default_rng(seed)
    n = case.samples if n is None else n
    T = rng.uniform(-1, 1, (n, free.size))
    near = []
    regs = result.regions[:: max(1, len(result.regions) // 60)]
    for reg in regs:
        G, g = scaled_rows(P, reg.H, reg.h)
        c = np.linalg.lstsq(np.eye(free.size), (reg.point - mid)[free] / half[free], rcond=None)[0]
        for _ in range(2):
            d = rng.standard_normal(free.size)
            d /= np.linalg.norm(d)
            sp = G @ d
            with np.errstate(divide="ignore", invalid="ignore"):
                steps = np.where(sp > 1e-12, (g - G @ c) / sp, np.inf)
            s = steps.min()
            if np.isfinite(s):
                near += [c + (s - 1e-7) * d, c + (s + 1e-7) * d]
    if near and not case.singular:
        T = np.vstack([T, np.array(near)])
    T = T[np.all(np.abs(T) <= 1, axis=1)]
    Th = to_theta(P, T)
    ok = np.all(Th @ P.CRa.T <= P.CRb + 1e-12, axis=1)
    return T[ok], Th[ok], n


def violations(case, result, T):
    """(samples × regions) max scaled row violation."""
    P = case.program
    V = np.empty((T.shape[0], len(result.regions)))
    for j, reg in enumerate(result.regions):
        G, g = scaled_rows(P, reg.H, reg.h)
        V[:, j] = (T @ G.T - g).max(axis=1) if G.shape[0] else -1.0
    return V


_SAMPLED = {}


def sampled(bname, cname):
    """Samples, online solutions and the violation matrix, computed once."""
    key = (bname, cname)
    if key not in _SAMPLED:
        case, res = solved(bname, cname)
        T, Th, n_uniform = samples(case, res)
        sols = [online(case.program, th, case.singular) for th in Th]
        _SAMPLED[key] = (case, res, T, Th, sols, violations(case, res, T), n_uniform)
    return _SAMPLED[key]


# ------------------------------------------------------------------- tests
@params
def test_result_shape(bname, cname):
    case, res = solved(bname, cname)
    P = case.program
    assert isinstance(res, BackendResult)
    for key in ("regions", "seconds"):
        assert key in res.stats
    assert any(k in res.stats for k in ("candidates", "candidates_tested"))
    assert any(k in res.stats for k in ("lps", "lps_solved"))
    assert res.stats["regions"] == len(res.regions)
    for reg in res.regions:
        assert reg.H.shape[1] == P.n_theta and reg.K.shape == (P.n_z, P.n_theta) and reg.k.shape == (P.n_z,)
        assert list(reg.active) == sorted(reg.active)
        assert all(0 <= i < P.n_constraints for i in reg.active)
    keys = [r.active for r in res.regions]
    assert keys == sorted(keys), "regions must be sorted canonically by active set"
    assert len(set(keys)) == len(keys), "an active set was returned twice"


@params
def test_no_holes_and_regions_feasible(bname, cname):
    case, res, T, Th, sols, V, _ = sampled(bname, cname)
    feas = np.array([s is not None for s in sols])
    inside = V.min(axis=1, initial=np.inf) <= HOLE_TOL if V.size else np.zeros(len(T), bool)
    holes = np.flatnonzero(feas & ~inside)
    assert holes.size == 0, f"{holes.size} QP-feasible samples in no region, e.g. θ={Th[holes[0]]}"
    strictly = V.min(axis=1, initial=np.inf) <= -1e-9 if V.size else np.zeros(len(T), bool)
    bad = np.flatnonzero(strictly & ~feas)
    assert bad.size == 0, f"{bad.size} samples inside a region where the QP is infeasible, e.g. θ={Th[bad[0]]}"
    assert feas.sum() > 0.05 * len(T) or cname == "none"


@params
def test_law_and_cost_match_online(bname, cname):
    case, res, T, Th, sols, V, _ = sampled(bname, cname)
    P = case.program
    checked = 0
    for i, s in enumerate(sols):
        if s is None:
            continue
        z_on, J_on = s
        for j in np.flatnonzero(V[i] <= 0.0):
            reg = res.regions[j]
            z = reg.K @ Th[i] + reg.k
            gam, alp, bet = P.law_cost(reg.K, reg.k)
            J = Th[i] @ gam @ Th[i] + alp @ Th[i] + bet
            scale = max(1.0, abs(J_on))
            assert abs(J - J_on) <= 1e-5 * scale, f"cost {J} vs online {J_on} at θ={Th[i]} (region {reg.active})"
            assert abs(P.objective(z, Th[i]) - J) <= 1e-7 * scale
            if not case.singular:
                assert np.max(np.abs(z - z_on)) <= Z_TOL, f"z {z} vs online {z_on} at θ={Th[i]} ({reg.active})"
            else:  # the law must at least be feasible where it claims to be optimal
                w = P.b + P.S @ Th[i]
                assert np.all(P.A @ z <= w + 1e-7)
            checked += 1
    assert checked > 0


@params
def test_multipliers_satisfy_kkt(bname, cname):
    """If a backend returns multiplier laws (extra['multipliers']) they must satisfy KKT."""
    case, res, T, Th, sols, V, _ = sampled(bname, cname)
    P = case.program
    if not res.regions or "multipliers" not in res.regions[0].extra:
        pytest.skip("backend returns no multiplier laws")
    for i in range(0, len(T), 7):
        for j in np.flatnonzero(V[i] <= -1e-9):
            reg = res.regions[j]
            L, l = reg.extra["multipliers"]
            lam_a = L @ Th[i] + l
            z = reg.K @ Th[i] + reg.k
            act = np.array(reg.active, int)
            grad = P.H @ z + P.F @ Th[i] + P.c + (P.A[act].T @ lam_a if act.size else 0.0)
            if reg.extra.get("duplicate_active"):
                continue  # a duplicate row shares the multiplier; stationarity still holds via the representative
            assert np.max(np.abs(grad)) <= 1e-6 * max(1.0, np.abs(P.H).max())
            ineq = ~P.eq[act]
            assert np.all(lam_a[ineq] >= -1e-7)


@params
def test_overlap_below_one_percent(bname, cname):
    case, res, T, Th, sols, V, n_uniform = sampled(bname, cname)
    Vu = V[:n_uniform]
    multi = (Vu <= 0.0).sum(axis=1) > 1
    assert multi.mean() <= 0.01, f"{multi.mean():.2%} of uniform samples in more than one region"


@params_where(lambda name, case: case.n_regions is not None or bool(case.laws))
def test_known_facts(bname, cname):
    case, res = solved(bname, cname)
    P = case.program
    if case.n_regions is not None:
        assert len(res.regions) == case.n_regions
    free, mid, half = scaling(P)
    for theta, z_exp, J_exp in case.laws:
        t = ((theta - mid)[free] / half[free])[None, :]
        V = violations(case, res, t)[0]
        js = np.flatnonzero(V <= 1e-9)
        assert js.size, f"θ={theta} in no region"
        for j in js:
            reg = res.regions[j]
            assert np.allclose(reg.K @ theta + reg.k, z_exp, atol=1e-9)
            if J_exp is not None:
                gam, alp, bet = P.law_cost(reg.K, reg.k)
                assert abs(theta @ gam @ theta + alp @ theta + bet - J_exp) <= 1e-9


def brute_force(P: MPQP):
    """Every active set |A| ≤ n_z with a unique KKT solution and its Chebyshev radius (scaled)."""
    free, mid, half = scaling(P)
    n, m, pf = P.n_z, P.n_constraints, free.size
    # Affine data in t: q(t) = q0 + Q1 t, w(t) = w0 + W1 t.
    q = np.column_stack([P.F @ mid + P.c, P.F[:, free] * half[free]])
    w = np.column_stack([P.b + P.S @ mid, P.S[:, free] * half[free]])
    TG = P.CRa[:, free] * half[free]
    Tg = P.CRb - P.CRa @ mid
    eqs = tuple(np.flatnonzero(P.eq))
    others = [i for i in range(m) if not P.eq[i]]
    out = {}
    for k in range(0, n - len(eqs) + 1):
        for comb in itertools.combinations(others, k):
            act = np.array(sorted(eqs + comb), int)
            KKT = np.block([[P.H, P.A[act].T], [P.A[act], np.zeros((act.size, act.size))]])
            if np.linalg.cond(KKT) > 1e10:
                continue
            sol = np.linalg.solve(KKT, np.vstack([-q, w[act]]))
            Z, Lam = sol[:n], sol[n:]
            inact = np.setdiff1d(np.arange(m), act)
            ine = ~P.eq[act]
            Pr = P.A[inact] @ Z - w[inact]
            G = np.vstack([-Lam[ine, 1:], Pr[:, 1:], TG])
            g = np.concatenate([Lam[ine, 0], -Pr[:, 0], Tg])
            nrm = np.linalg.norm(G, axis=1)
            zero = nrm <= 1e-10
            if np.any(g[zero] < -1e-9):
                continue
            G, g = G[~zero] / nrm[~zero, None], g[~zero] / nrm[~zero]
            res = linprog(np.r_[np.zeros(pf), -1.0], A_ub=np.column_stack([G, np.ones(len(g))]), b_ub=g,
                          bounds=[(None, None)] * pf + [(None, 1.0)], method="highs")
            if res.status == 0:
                out[tuple(int(i) for i in act)] = -res.fun
    return out


@params_where(lambda name, case: case.brute and case.program.n_constraints <= 12)
def test_brute_force_active_sets(bname, cname):
    """Every active set with |A| ≤ n_z, enumerated (small problems without duplicate rows)."""
    case, res = solved(bname, cname)
    P = case.program
    radii = brute_force(P)
    must = {a for a, r in radii.items() if r > 1e-6}
    allowed = {a for a, r in radii.items() if r > 1e-9}
    got = {r.active for r in res.regions}
    assert must <= got, f"missing full-dimensional active sets {sorted(must - got)}"
    assert got <= allowed, f"returned sets that are not full-dimensional optimal {sorted(got - allowed)}"


@params
def test_region_rows_normalised_and_irredundant(bname, cname):
    case, res = solved(bname, cname)
    P = case.program
    tol = SolveOptions().tolerances
    free, mid, half = scaling(P)
    for reg in res.regions[:: max(1, len(res.regions) // 12)]:
        assert np.allclose(np.linalg.norm(reg.H, axis=1), 1.0, atol=1e-9)
        assert reg.radius > tol.region / 2
        assert np.all(reg.H @ reg.point <= reg.h - reg.radius + 1e-9), "point is not the centre of the ball"
        assert np.all(np.abs(reg.point[np.setdiff1d(np.arange(P.n_theta), free)] - mid[np.setdiff1d(np.arange(P.n_theta), free)]) <= 1e-12)
        # The ball is the largest one: an independent Chebyshev LP agrees.
        nrm = np.linalg.norm(reg.H[:, free], axis=1)
        lp = linprog(np.r_[np.zeros(free.size), -1.0], A_ub=np.column_stack([reg.H[:, free], nrm]),
                     b_ub=reg.h - reg.H @ np.where(np.isin(np.arange(P.n_theta), free), 0.0, mid),
                     bounds=[(None, None)] * free.size + [(None, None)], method="highs")
        assert abs(-lp.fun - reg.radius) <= 1e-6 * max(1.0, reg.radius)
        G, g = scaled_rows(P, reg.H, reg.h)
        for i in range(G.shape[0]):
            rest = np.delete(np.arange(G.shape[0]), i)
            lp = linprog(-G[i], A_ub=G[rest], b_ub=g[rest], bounds=[(-3, 3)] * free.size, method="highs")
            assert lp.status == 0 and -lp.fun > g[i] + 1e-10, f"row {i} of region {reg.active} is redundant"


@params_where(lambda name, case: not name.startswith("a7"))  # a7: runtime; the others cover it
def test_deterministic(bname, cname):
    case = CASES[cname]
    b = _backend(bname)
    r1 = b.solve(case.program, SolveOptions())
    r2 = b.solve(case.program, SolveOptions())
    assert [r.active for r in r1.regions] == [r.active for r in r2.regions]
    for x, y in zip(r1.regions, r2.regions):
        for f in ("H", "h", "K", "k", "point"):
            assert np.array_equal(getattr(x, f), getattr(y, f))
        assert x.radius == y.radius


# -------------------------------------------------- problem-specific facts
@pytest.mark.parametrize("bname", backend_names)
def test_a5_duplicates_give_a1_laws(bname):
    _, r1 = solved(bname, "a1_bemporad02")
    case5, r5 = solved(bname, "a5_dup_rows")
    P = case5.program
    rng = np.random.default_rng(5)
    Th = rng.uniform(-1.5, 1.5, (1500, 2))
    c1 = cp.Case("a1", CASES["a1_bemporad02"].program)
    T = Th / 1.5
    V1, V5 = violations(c1, r1, T), violations(case5, r5, T)
    assert np.all(V5[Th[:, 0] < -1 - 1e-6].min(axis=1) > 0), "a5 regions must stop at θ₁ = −1"
    for i in np.flatnonzero(Th[:, 0] > -1 + 1e-6):
        j5 = np.flatnonzero(V5[i] <= 0)
        j1 = np.flatnonzero(V1[i] <= 0)
        assert j5.size and j1.size
        z1 = r1.regions[j1[0]].K @ Th[i] + r1.regions[j1[0]].k
        for j in j5:
            assert np.allclose(r5.regions[j].K @ Th[i] + r5.regions[j].k, z1, atol=1e-9)
    assert all(max(r.active, default=-1) < P.n_constraints for r in r5.regions)


@pytest.mark.parametrize("bname", backend_names)
def test_a6_equals_reduced_problem(bname):
    case, full = solved(bname, "a6_fixed_equality")
    _, red = solved(bname, "a6_reduced")
    assert [r.active for r in full.regions] == [r.active for r in red.regions]
    for rf, rr in zip(full.regions, red.regions):
        assert 4 in rf.active, "the equality row must be in every active set"
        th = rf.point
        assert abs(th[1] - cp.A6_FIXED) <= 1e-12
        assert np.allclose(rf.K @ th + rf.k, rr.K @ th[:1] + rr.k, atol=1e-9)
        assert np.all(rr.H @ th[:1] <= rr.h + 1e-9)


@pytest.mark.parametrize("bname", backend_names)
def test_nullspace_and_ldp_paths_agree(bname):
    """Backends with a 'method' option must give the same regions either way."""
    if bname != "mpqp":
        pytest.skip("mpqp-specific option")
    b = _backend(bname)
    for cname in ("a1_bemporad02", "a3_f2f_violated", "double_integrator"):
        P = CASES[cname].program
        r1 = b.solve(P, SolveOptions(extra={"method": "ldp"}))
        r2 = b.solve(P, SolveOptions(extra={"method": "nullspace", "redundancy": "highs"}))
        assert [r.active for r in r1.regions] == [r.active for r in r2.regions]
        for x, y in zip(r1.regions, r2.regions):
            assert np.allclose(x.K, y.K, atol=1e-8) and np.allclose(x.k, y.k, atol=1e-8)
            assert x.H.shape == y.H.shape and np.allclose(x.H, y.H, atol=1e-8)


@pytest.mark.parametrize("bname", backend_names)
def test_single_seed_reaches_everything(bname):
    """From the centre alone, exploration must cross lower-dimensional bridges (a4) and f2f gaps (a3)."""
    if bname != "mpqp":
        pytest.skip("mpqp-specific option")
    b = _backend(bname)
    for cname in ("a3_f2f_violated", "a4_lowdim_scs", "a2_ahmadi18", "a7_random_s7"):
        ref = {r.active for r in solved(bname, cname)[1].regions}
        one = b.solve(CASES[cname].program, SolveOptions(extra={"seeds": "centre"}))
        assert {r.active for r in one.regions} == ref, cname


@pytest.mark.parametrize("bname", backend_names)
def test_infeasible_everywhere_gives_no_regions(bname):
    # z ≤ −1 + θ and −z ≤ −1 − θ  ⇒  1 + θ ≤ z ≤ θ − 1: empty for every θ.
    P = MPQP.create([[1.0]], None, None, [[1.0], [-1.0]], [-1.0, -1.0], [[1.0], [-1.0]], [-1.0], [1.0])
    res = _backend(bname).solve(P, SolveOptions())
    assert res.regions == []


@pytest.mark.parametrize("bname", backend_names)
def test_unbounded_singular_qp_raises(bname):
    # min ½z₁² + θ z₂ with z₂ free: unbounded for θ ≠ 0.
    P = MPQP.create(np.diag([1.0, 0.0]), [[0.0], [1.0]], None, [[1.0, 0.0]], [1.0], None, [-1.0], [1.0])
    with pytest.raises(BackendError):
        _backend(bname).solve(P, SolveOptions())


@pytest.mark.parametrize("bname", backend_names)
def test_progress_is_reported(bname):
    calls = []
    res = _backend(bname).solve(CASES["double_integrator"].program, SolveOptions(),
                                progress=lambda r, f: calls.append((r, f)))
    assert calls and calls[-1][0] == len(res.regions)
