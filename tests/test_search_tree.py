"""``--search tree``: the binary search tree of the python exporter against the other searches.

Contract, at every sampled θ (random, on facets, just outside facets, outside
the box, NaN/inf):

* the NaN pattern of ``tree`` equals that of ``vectorized`` and ``sequential``;
* ``sequential`` and ``vectorized`` return identical arrays;
* ``tree`` returns the vectorized array, up to the law tolerance (laws equal
  within ``LAW_RTOL`` of the size of u are one law at the leaves), except
  within 10·tol of a region boundary or at a cost near-tie, where it returns
  the law of some region containing θ within tol.
"""

from __future__ import annotations

import importlib.util
import itertools
import time
from pathlib import Path

import numpy as np
import pytest

from empc_cli.partition import Partition, Region
from empc_cli.plugin_api import ExportOptions
from empc_exporter_python import exporter
from empc_exporter_python.tree import LAW_RTOL

ROOT = Path(__file__).resolve().parents[1]
TOL = 1e-8
_count = itertools.count()


def export(P, tiebreak, search, tol=TOL) -> bytes:
    opts = ExportOptions(name=P.name, tiebreak=tiebreak, tolerance=tol, extra={"search": search})
    return exporter.export(P, opts)[f"{P.name}.py"]


def load(tmp, src: bytes, name: str):
    d = Path(tmp) / f"t{next(_count)}"
    d.mkdir()
    (d / f"{name}.py").write_bytes(src)
    spec = importlib.util.spec_from_file_location(f"_tree_test_{name}_{next(_count)}", d / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def modules(tmp, P, tiebreak):
    out = {}
    for s in ("sequential", "vectorized", "tree"):
        t0 = time.perf_counter()
        src = export(P, tiebreak, s)
        out[s] = (load(tmp, src, P.name), time.perf_counter() - t0)
    return out


def law_scale(P):
    tmax = np.maximum(np.abs(P.theta_lb), np.abs(P.theta_ub))
    return 1.0 + max(float(np.max(np.abs(r.F) @ tmax + np.abs(r.g))) for r in P.regions)


def points(P, n, seed):
    """Random θ in the enlarged box, points on facets, just outside them, outside the box, NaN/inf."""
    rng = np.random.default_rng(seed)
    lb, ub = np.asarray(P.theta_lb, float), np.asarray(P.theta_ub, float)
    span = ub - lb
    pts = [rng.uniform(lb - 0.1 * span, ub + 0.1 * span, size=(n, lb.size))]
    facet = []
    for _ in range(n // 2):
        r = P.regions[int(rng.integers(P.n_regions))]
        if not len(r.h) or r.point is None:
            continue
        k = int(rng.integers(len(r.h)))
        c = np.asarray(r.point, float)
        a, b = r.H[k], r.h[k]
        on = c + (b - a @ c) * a / (a @ a)
        for step in (0.0, 0.5 * TOL, 2 * TOL, 20 * TOL, 1e-6):
            facet.append(on + step * a / np.linalg.norm(a))
    pts.append(np.array(facet).reshape(-1, lb.size))
    pts.append(lb + span * np.array([[-0.5] * lb.size, [1.5] * lb.size]))
    special = np.tile((lb + ub) / 2, (4, 1))
    special[0, 0], special[1, -1], special[2, 0], special[3, 0] = np.nan, np.inf, -np.inf, 1e300
    pts.append(special)
    with np.errstate(invalid="ignore", over="ignore"):
        return np.vstack(pts)


def check(P, tiebreak, mods, X):
    seq, vec, tree = (getattr(mods[s][0], P.name) for s in ("sequential", "vectorized", "tree"))
    scale = law_scale(P)
    atol = 2 * LAW_RTOL * scale
    exact = close = boundary = 0
    for x in X:
        xl = x.tolist()
        a, b, c = seq(xl), vec(xl), tree(xl)
        assert c.dtype == np.float64 and c.shape == (P.n_u,)
        if not np.all(np.isfinite(x)):
            # the root check: NaN for NaN/inf θ (the matrix searches may give ±inf or a law on inf)
            assert np.isnan(c).all()
            exact += 1
            continue
        np.testing.assert_array_equal(a, b)
        assert np.array_equal(np.isnan(b), np.isnan(c)), f"NaN pattern differs at {xl}: vectorized {b}, tree {c}"
        if np.isnan(b).all() or np.array_equal(b, c):
            exact += 1
            continue
        idx = P.containing(x, 10 * TOL)
        margins = [float(np.max(P.regions[i].H @ x - P.regions[i].h)) for i in idx]
        near = len(idx) > 1 or any(m > -10 * TOL for m in margins)
        if tiebreak == "obj" and len(idx) > 1:
            costs = np.array([P.regions[i].cost(x) for i in idx])
            near = near or np.sum(costs <= costs.min() + 1e-9 * (1 + abs(costs.min()))) > 1
        if np.allclose(b, c, rtol=0, atol=atol):
            close += 1
            continue
        assert near, f"tree {c} differs from vectorized {b} at {xl}, far from any boundary"
        laws = [P.regions[i].law(x) for i in P.containing(x, TOL)]
        assert any(np.allclose(u, c, rtol=0, atol=atol) for u in laws), \
            f"tree {c} at {xl} is the law of no region containing it (vectorized {b})"
        boundary += 1
    print(f"{P.name}/{tiebreak}: {len(X)} θ: {exact} identical, {close} within the law tolerance, "
          f"{boundary} boundary picks")
    return exact, close, boundary


# ------------------------------------------------------------ partitions
def grid_partition(p=3, n=4, seed=0, holes=3):
    """A continuous PWA partition of a box grid (cells of n^p) with saturating laws; some cells removed."""
    rng = np.random.default_rng(seed)
    edges = np.linspace(-1.0, 1.0, n + 1)
    regions = []
    K = rng.normal(size=p)
    removed = set(map(tuple, rng.integers(0, n, size=(holes, p)).tolist()))
    removed = {c for c in removed if all(0 < v < n - 1 for v in c) is False}   # holes only at the border
    for cell in itertools.product(range(n), repeat=p):
        if cell in removed:
            continue
        lo, hi = edges[list(cell)], edges[[c + 1 for c in cell]]
        H = np.vstack([np.eye(p), -np.eye(p)])
        h = np.r_[hi, -lo]
        mid = (lo + hi) / 2
        sat = abs(K @ mid) > 1.0
        F = np.zeros((1, p)) if sat else K[None, :]
        g = np.array([np.sign(K @ mid)]) if sat else np.zeros(1)
        regions.append(Region(H=H, h=h, F=F, g=g, gamma=np.eye(p), alpha=np.zeros(p), beta=0.0,
                              K=np.zeros((1, p)), k=np.zeros(1), point=mid))
    return Partition(name="grid", regions=tuple(regions), parameter_names=tuple(f"x{j}" for j in range(p)),
                     input_names=("u",), theta_lb=-np.ones(p), theta_ub=np.ones(p), continuous=True)


def overlap_partition(M=30, p=3, seed=3, linear=True):
    """Overlapping random polytopes with random laws; linear (or quadratic) costs."""
    rng = np.random.default_rng(seed)
    regions = []
    for _ in range(M):
        m = int(rng.integers(p + 2, 2 * p + 2))
        N = np.vstack([rng.normal(size=(m, p)), np.eye(p), -np.eye(p)])   # box rows: bounded
        N /= np.linalg.norm(N, axis=1)[:, None]
        c = rng.uniform(-0.7, 0.7, p)
        h = N @ c + np.r_[rng.uniform(0.2, 0.6, m), np.full(2 * p, 0.6)]
        Q = rng.normal(size=(p, p))
        regions.append(Region(H=N, h=h, F=rng.normal(size=(1, p)), g=rng.normal(size=1),
                              gamma=np.zeros((p, p)) if linear else 0.1 * Q @ Q.T, alpha=rng.normal(size=p),
                              beta=float(rng.normal()), K=np.zeros((1, p)), k=np.zeros(1), point=c))
    return Partition(name="ovl", regions=tuple(regions), parameter_names=tuple(f"x{j}" for j in range(p)),
                     input_names=("u",), theta_lb=-np.ones(p), theta_ub=np.ones(p), continuous=False)


# --------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def solved():
    from empc_cli.api import solve_problem
    from empc_cli.loader import load_problem

    return {n: solve_problem(load_problem(ROOT / "problems" / f"{n}.yaml")) for n in ("drone", "flappy")}


@pytest.fixture(scope="module")
def drone_mods(solved, tmp_path_factory):
    return modules(tmp_path_factory.mktemp("drone"), solved["drone"], "obj")


@pytest.fixture(scope="module")
def flappy_mods(solved, tmp_path_factory):
    return modules(tmp_path_factory.mktemp("flappy"), solved["flappy"], "obj")


# ------------------------------------------------------------------ tests
def test_drone(solved, drone_mods):
    P = solved["drone"]
    mod, seconds = drone_mods["tree"]
    assert mod.SEARCH == "tree"
    print(f"drone tree export: {seconds:.1f} s; {[l.strip() for l in mod.__doc__.splitlines() if 'nodes' in l]}")
    assert seconds < 60
    exact, close, boundary = check(P, "obj", drone_mods, points(P, 1500, seed=1))
    assert boundary <= 0.05 * (exact + close + boundary)


def test_flappy(solved, flappy_mods):
    P = solved["flappy"]
    mod, seconds = flappy_mods["tree"]
    assert mod.SEARCH == "tree"
    print(f"flappy tree export: {seconds:.1f} s; {[l.strip() for l in mod.__doc__.splitlines() if 'nodes' in l]}")
    check(P, "obj", flappy_mods, points(P, 1500, seed=2))


@pytest.mark.parametrize("tiebreak", ["first-region", "obj"])
@pytest.mark.parametrize("build", [grid_partition, overlap_partition,
                                   lambda: overlap_partition(seed=5, linear=False),
                                   lambda: overlap_partition(M=30, p=2, seed=8)],
                         ids=["grid", "overlap-linear", "overlap-quadratic", "overlap-2d"])
def test_synthetic(tmp_path, build, tiebreak):
    P = build()
    mods = modules(tmp_path, P, tiebreak)
    assert mods["tree"][0].SEARCH == "tree"
    check(P, tiebreak, mods, points(P, 600, seed=4))


def test_tol_keyword_falls_back(tmp_path):
    P = overlap_partition(M=30, seed=11)
    mods = modules(tmp_path, P, "obj")
    vec, tree = getattr(mods["vectorized"][0], P.name), getattr(mods["tree"][0], P.name)
    for x in points(P, 200, seed=6):
        for tol in (0.05, -1e-3):
            np.testing.assert_array_equal(vec(x, tol=tol), tree(x, tol=tol))


def test_deterministic(solved):
    for P in (solved["flappy"], overlap_partition(), grid_partition()):
        assert export(P, "obj", "tree") == export(P, "obj", "tree")


def test_default_is_tree_and_fallback(tmp_path):
    P = grid_partition()
    assert export(P, "obj", "tree") == exporter.export(P, ExportOptions(name=P.name, tiebreak="obj"))[f"{P.name}.py"]
    # row-less and unbounded regions: cut to a box, the vectorized search outside it
    whole = Region(H=np.zeros((0, 2)), h=np.zeros(0), F=np.ones((1, 2)), g=np.zeros(1), gamma=np.zeros((2, 2)),
                   alpha=np.zeros(2), beta=0.0, K=np.zeros((1, 2)), k=np.zeros(1))
    half = Region(H=np.eye(2), h=np.ones(2), F=-np.ones((1, 2)), g=np.zeros(1), gamma=np.zeros((2, 2)),
                  alpha=np.ones(2), beta=0.0, K=np.zeros((1, 2)), k=np.zeros(1), point=np.zeros(2))
    for regions in ((whole,), (half,), (half, whole)):
        Q = Partition(name="q", regions=regions, parameter_names=("a", "b"), input_names=("u",),
                      theta_lb=-np.ones(2), theta_ub=np.ones(2), continuous=len(regions) == 1)
        mods = modules(tmp_path, Q, "obj")
        assert mods["tree"][0].SEARCH == "tree"
        check(Q, "obj", mods, np.vstack([points(Q, 200, seed=3), [[5.0, -7.0], [-30.0, 0.5]]]))
    # no regions: no tree; the module says so and uses the vectorized search
    E = Partition(name="e", regions=(), parameter_names=("a", "b"), input_names=("u",),
                  theta_lb=-np.ones(2), theta_ub=np.ones(2))
    mod = load(tmp_path, export(E, "obj", "tree"), "e")
    assert mod.SEARCH == "vectorized" and "tree requested but not built" in mod.__doc__
    assert np.isnan(mod.e([0.0, 0.0])).all()
