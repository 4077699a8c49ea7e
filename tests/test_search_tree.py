"""``--search tree``: the binary search tree of the python exporter against the other searches.

Contract: at every sampled θ (random, on facets, within and beyond the
tolerance of facets, at the tolerance exactly, outside the box, NaN/inf) the
three searches return identical arrays - the same NaN pattern and the same
bits. The tree names laws, not regions, and every search writes a law class's
first law, so equal choices give equal bits; within the tolerance of a facet
between different laws the tree hands θ to the exact search.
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


def modules(tmp, P, tiebreak, searches=("sequential", "vectorized", "tree")):
    out = {}
    for s in searches:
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
        for step in (TOL, TOL * (1 - 1e-9), TOL * (1 + 1e-9)):     # the tolerance itself (raw row units)
            facet.append(on + step * a / (a @ a))
    pts.append(np.array(facet).reshape(-1, lb.size))
    pts.append(lb + span * np.array([[-0.5] * lb.size, [1.5] * lb.size]))
    special = np.tile((lb + ub) / 2, (4, 1))
    special[0, 0], special[1, -1], special[2, 0], special[3, 0] = np.nan, np.inf, -np.inf, 1e300
    pts.append(special)
    with np.errstate(invalid="ignore", over="ignore"):
        return np.vstack(pts)


def region_points(P, per_region, seed):
    """θ inside every region - from its point towards random directions, part of the way to its boundary and up
    to (and just past) it - the thin regions that uniform samples miss included."""
    rng = np.random.default_rng(seed)
    out = []
    for r in P.regions:
        if r.point is None or not len(r.h):
            continue
        c = np.asarray(r.point, float)
        H, h = np.asarray(r.H, float), np.asarray(r.h, float)
        for _ in range(per_region):
            d = rng.standard_normal(P.n_theta)
            ad = H @ d
            if not np.any(ad > 0):
                continue
            t = float(np.min((h - H @ c)[ad > 0] / ad[ad > 0]))
            for u in (0.3, 0.9, 0.999, 1.0 - 1e-7, 1.0 + 1e-7):
                out.append(c + u * t * d)
    return np.array(out).reshape(-1, P.n_theta)


def drone_loop_thetas(law, seconds=5.0):
    """The θ the drone scenario's closed loop passes to ``law`` (in the loop)."""
    from empc_cli.loader import load_problem
    from empc_cli.registry import default_registry

    seen = []

    def recording(theta):
        seen.append(list(theta))
        return law(theta)

    plugin = default_registry().get("scenario", "drone")
    plugin.run(load_problem(ROOT / "problems" / "drone.yaml"), recording, {"duration": seconds, "seed": 0})
    return np.array(seen)


def check(P, tiebreak, mods, X):
    """The contract at every θ of X (``mods`` without ``sequential``: the vectorized search is the reference).
    Returns the number of θ where a law applies and the number within 10·tol of a boundary among them."""
    vec, tree = (getattr(mods[s][0], P.name) for s in ("vectorized", "tree"))
    seq = getattr(mods["sequential"][0], P.name) if "sequential" in mods else vec
    inside = near = 0
    for x in X:
        xl = x.tolist()
        a, b, c = seq(xl), vec(xl), tree(xl)
        assert c.dtype == np.float64 and c.shape == (P.n_u,)
        if not np.all(np.isfinite(x)):
            assert np.isnan(c).all() and np.isnan(a).all()
            continue
        np.testing.assert_array_equal(a, b)
        assert np.array_equal(a, c, equal_nan=True), f"tree {c} differs from sequential {a} at {xl}"
        if not np.isnan(a).all():
            inside += 1
            idx = P.containing(x, 10 * TOL)
            near += len(idx) > 1 or any(float(np.max(P.regions[i].H @ x - P.regions[i].h, initial=-np.inf)) > -10 * TOL
                                        for i in idx)
    print(f"{P.name}/{tiebreak}: {len(X)} θ identical, {inside} with a law, {near} of them near a boundary")
    return inside, near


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


def hole_partition(p=3, n=4, holes=((1, 1, 1), (2, 1, 2), (1, 2, 2)), gap=0.0):
    """A box grid with one continuous law everywhere, interior cells removed (holes in the feasible set),
    and, with ``gap``, the cells of the upper half in x0 moved up by ``gap`` (a slab of NaN between)."""
    edges = np.linspace(-1.0, 1.0, n + 1)
    K = np.array([[0.3, -0.2, 0.1][:p]])
    regions = []
    for cell in itertools.product(range(n), repeat=p):
        if cell in holes:
            continue
        lo, hi = edges[list(cell)], edges[[c + 1 for c in cell]]
        if gap and cell[0] >= n // 2:
            lo, hi = lo + np.eye(p)[0] * gap, hi + np.eye(p)[0] * gap
        H = np.vstack([np.eye(p), -np.eye(p)])
        regions.append(Region(H=H, h=np.r_[hi, -lo], F=K, g=np.zeros(1), gamma=np.eye(p), alpha=np.zeros(p),
                              beta=0.0, K=np.zeros((1, p)), k=np.zeros(1), point=(lo + hi) / 2))
    return Partition(name="holes", regions=tuple(regions), parameter_names=tuple(f"x{j}" for j in range(p)),
                     input_names=("u",), theta_lb=-np.ones(p), theta_ub=np.ones(p) + np.eye(p)[0] * gap,
                     continuous=True)


def lattice_partition(nv=6, nd=6, R=12, S=10, seed=0, name="lat"):
    """A reach-like hybrid law: θ = (r, s, c, v, d); unit cells in the integer parameters v, d
    (v ∈ [k−½, k+½], d ∈ [j−½, j+½]), inside each a few pieces (intervals of s, halves of c),
    each cut along r by general hyperplanes r = b0 + σ s + κ c into runs; piecewise-constant law
    g ∈ {0, 1} (F = 0), constant cost, some runs infeasible (no region: NaN); non-overlapping."""
    rng = np.random.default_rng(seed)
    p = 5
    lb = np.array([-0.5, -0.5, 0.0, -0.5, -0.5])
    ub = np.array([R - 0.5, S - 0.5, 1.0, nv - 0.5, nd - 0.5])
    regions = []
    E = np.eye(p)
    for kv, kd in itertools.product(range(nv), range(nd)):
        if rng.random() < 0.03:
            continue                                   # an infeasible cell
        base = [(E[3], kv + 0.5), (-E[3], -(kv - 0.5)), (E[4], kd + 0.5), (-E[4], -(kd - 0.5))]
        csplit = [(0.0, 1.0)] if rng.random() < 0.5 else [(0.0, 0.5), (0.5, 1.0)]
        for c0, c1 in csplit:
            ncut = int(rng.integers(0, 3))
            cuts = np.sort(rng.choice(np.arange(1, S), size=ncut, replace=False)) if ncut else np.zeros(0, int)
            edges = np.r_[-0.5, cuts - 0.5, S - 0.5]
            for s0, s1 in zip(edges[:-1], edges[1:]):
                slots = np.arange(2, R - 1, 3)          # boundaries 3 apart: they never cross
                nb = int(rng.integers(1, min(4, len(slots)) + 1))  # inner boundaries along r
                b0 = np.sort(rng.choice(slots, size=nb, replace=False)).astype(float)
                sl = rng.choice([-0.25, 0.0, 0.0, 0.25], size=nb) / max(1.0, (s1 - s0) / 4)
                kc = rng.choice([-0.5, 0.0, 0.5], size=nb)
                labs = rng.choice([0, 1, -1], size=nb + 1, p=[0.45, 0.45, 0.1])
                sm, cm = 0.5 * (s0 + s1), 0.5 * (c0 + c1)
                rows0 = base + [(E[1], s1), (-E[1], -s0), (E[2], c1), (-E[2], -c0)]
                for j in range(nb + 1):
                    if labs[j] < 0:
                        continue
                    rows = list(rows0)
                    # lower: r ≥ b0[j-1] + sl (s − sm) + kc (c − cm) − ½
                    if j > 0:
                        a = -E[0] + sl[j - 1] * E[1] + kc[j - 1] * E[2]
                        rows.append((a, -(b0[j - 1] - 0.5) + sl[j - 1] * sm + kc[j - 1] * cm))
                    else:
                        rows.append((-E[0], 0.5))
                    if j < nb:
                        a = E[0] - sl[j] * E[1] - kc[j] * E[2]
                        rows.append((a, b0[j] - 0.5 - sl[j] * sm - kc[j] * cm))
                    else:
                        rows.append((E[0], R - 0.5))
                    H = np.array([r[0] for r in rows])
                    h = np.array([r[1] for r in rows])
                    n = np.linalg.norm(H, axis=1)
                    H, h = H / n[:, None], h / n
                    # interior point: the middle of the run at (sm, cm)
                    lo_r = -0.5 if j == 0 else b0[j - 1] - 0.5
                    hi_r = R - 0.5 if j == nb else b0[j] - 0.5
                    point = np.array([0.5 * (lo_r + hi_r), sm, cm, kv, kd], float)
                    assert np.all(H @ point < h), (H @ point - h)
                    g = float(labs[j])
                    regions.append(Region(H=H, h=h, F=np.zeros((1, p)), g=np.array([g]),
                                          gamma=np.zeros((p, p)), alpha=np.zeros(p),
                                          beta=float(rng.integers(0, 50)), K=np.zeros((2, p)),
                                          k=np.array([g, 0.0]), point=point))
    return Partition(name=name, regions=tuple(regions), parameter_names=("r", "s", "c", "v", "d"),
                     input_names=("u",), theta_lb=lb, theta_ub=ub, continuous=False)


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
def solved_xn():
    from empc_cli.api import solve_problem
    from empc_cli.loader import load_problem

    return solve_problem(load_problem(ROOT / "problems" / "drone_xN.yaml"))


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
    inside, near = check(P, "obj", drone_mods, points(P, 1500, seed=1))
    assert inside > 1000 and near > 500             # the sample exercises the facets


def test_drone_regions(solved, drone_mods):
    """Inside every region, up to and just past its facets: the thin regions of the rate limit, which uniform
    samples miss and the tree leaves to list leaves (their candidates' sole certificates, then the exact search)."""
    P = solved["drone"]
    inside, near = check(P, "obj", drone_mods, region_points(P, 6, seed=4))
    assert inside > 5000 and near > 1000


def test_drone_closed_loop(drone_mods):
    """The drone's closed loop: every θ gets the sequential search's bits, and (θ lies in one region, away from
    other laws) almost all without the exact search - the sole certificates decide them."""
    mod = drone_mods["tree"][0]
    calls = {"exact": 0}
    pick, vectorized = mod._pick, mod._vectorized

    def counted(fn):
        def inner(*args):
            calls["exact"] += 1
            return fn(*args)
        return inner

    X = drone_loop_thetas(mod.drone)
    assert len(X) > 200
    mod._pick, mod._vectorized = counted(pick), counted(vectorized)
    try:
        seq = drone_mods["sequential"][0].drone
        for x in X:
            assert np.array_equal(mod.drone(x.tolist()), seq(x.tolist()), equal_nan=True)
    finally:
        mod._pick, mod._vectorized = pick, vectorized
    print(f"drone closed loop: {len(X)} θ, {calls['exact']} to the exact search")
    assert calls["exact"] <= 0.05 * len(X)


def test_drone_xn(solved_xn, tmp_path):
    """drone_xN (685 regions): the tree builds within the work budget, as straight-line code, and keeps the contract
    (the sequential search, 685 regions deep, is not compared)."""
    from empc_exporter_python.codegen import TREE_INLINE_NODES

    P = solved_xn
    mods = modules(tmp_path, P, "obj", searches=("vectorized", "tree"))
    mod, seconds = mods["tree"]
    assert mod.SEARCH == "tree", mod.__doc__
    note = [line.strip() for line in mod.__doc__.splitlines() if "nodes" in line]
    print(f"drone_xN tree export: {seconds:.1f} s; {note}")
    assert "straight-line code" in mod.__doc__
    assert int(note[0].split()[0]) <= TREE_INLINE_NODES
    inside, near = check(P, "obj", mods, np.vstack([points(P, 300, seed=12), region_points(P, 2, seed=5)]))
    assert inside > 4000 and near > 1000


@pytest.mark.parametrize("gap", [0.0, 1e-6], ids=["holes", "holes-and-gap"])
def test_one_law_with_holes(tmp_path, gap):
    """One law everywhere: the tree must still find the holes (and a gap of 100 tol) and give NaN there."""
    P = hole_partition(gap=gap)
    mods = modules(tmp_path, P, "obj")
    tree = getattr(mods["tree"][0], P.name)
    edges = np.linspace(-1.0, 1.0, 5)
    centres = [(edges[list(c)] + edges[[k + 1 for k in c]]) / 2 for c in ((1, 1, 1), (2, 1, 2), (1, 2, 2))]
    for c in centres:
        for d in (0.0, 0.2, -0.24):
            assert np.isnan(tree((c + d).tolist())).all(), (c + d)
    X = [points(P, 400, seed=9)]
    if gap:
        rng = np.random.default_rng(10)
        inside = rng.uniform(-1, 1, size=(200, 3))
        inside[:, 0] = gap * rng.uniform(0.0, 1.0, 200)           # in the slab between the halves (and its faces)
        X.append(inside)
        assert np.isnan(tree([gap / 2, 0.1, 0.3])).all()
    check(P, "obj", mods, np.vstack(X))


@pytest.mark.parametrize("mode", ["inline", "large"])
def test_lattice(tmp_path, monkeypatch, mode):
    """A reach-like hybrid law (unit cells in two integer parameters cut by general planes, two laws, holes,
    not flagged continuous but non-overlapping): a shallow tree, and the contract. ``large``: the builder's
    large-partition mode and the node tables of the python target."""
    from empc_cli import searchtree
    from empc_exporter_python import codegen

    P = lattice_partition(nv=5, nd=4)
    if mode == "large":
        monkeypatch.setattr(searchtree, "LARGE", 50)
        monkeypatch.setattr(codegen, "TREE_INLINE_NODES", 0)
    t = searchtree.build(P, "obj", TOL)
    assert t.continuous and t.stats["disjoint"]
    assert t.stats["depth"] <= np.log2(P.n_regions) + 6, t.stats
    mods = modules(tmp_path, P, "obj")
    assert mods["tree"][0].SEARCH == "tree"
    assert ("node tables" in mods["tree"][0].__doc__) == (mode == "large")
    rng = np.random.default_rng(13)
    lattice = np.c_[rng.integers(0, 12, 300), rng.integers(0, 10, 300), rng.uniform(0, 1, 300),
                    rng.integers(0, 5, 300), rng.integers(0, 4, 300)].astype(float)
    faces = lattice.copy()
    faces[:, 3] += 0.5                                             # on the cells' faces (and beyond the box)
    check(P, "obj", mods, np.vstack([points(P, 400, seed=14), lattice, faces]))


def test_lattice_scales():
    """The builder on a large lattice law (about 2,800 regions): bounding-box splits first, no O(regions²)
    work; a depth near log2(regions)."""
    from empc_cli import searchtree

    P = lattice_partition(nv=20, nd=20, seed=1)
    t0 = time.perf_counter()
    t = searchtree.build(P, "obj", TOL)
    seconds = time.perf_counter() - t0
    print(f"lattice {P.n_regions} regions: {seconds:.1f} s, {t.stats}")
    assert P.n_regions > searchtree.LARGE and t.stats["disjoint"]
    assert t.stats["depth"] <= np.log2(P.n_regions) + 6, t.stats
    assert t.stats["clips"] <= 2 * P.n_regions, t.stats      # work, not wall time: 2744 clips for 3183 regions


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
    P = overlap_partition(M=12, seed=11)
    mods = modules(tmp_path, P, "obj")
    vec, tree = getattr(mods["vectorized"][0], P.name), getattr(mods["tree"][0], P.name)
    for x in points(P, 200, seed=6):
        for tol in (0.05, -1e-3):
            np.testing.assert_array_equal(vec(x, tol=tol), tree(x, tol=tol))


def test_deterministic(solved):
    for P in (solved["flappy"], overlap_partition(M=12), grid_partition(), hole_partition(gap=1e-6),
              lattice_partition(nv=3, nd=3)):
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
