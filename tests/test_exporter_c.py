"""The ``c`` exporter (plugins/empc_exporter_c): generated C compiled with the system compiler.

Every test that compiles skips (with the reason) when no C compiler is on PATH.
The generated source is built warning-free (``-std=c99 -O2 -Wall -Wextra
-pedantic -Werror``) into a shared library, loaded through ctypes and compared
with the Python evaluator (:meth:`Partition.select` / :meth:`Partition.evaluate`,
which the ``python`` exporter's module reproduces) on 10⁴ points: uniform in the
box, outside the box and on region facets.

Where C and numpy may round differently — a row residual within rounding of
TOL, or two containing regions whose costs tie within rounding — a different
region is accepted only when that tie is demonstrated; everywhere else the
region index must agree exactly and u to 1e-12 (double). Single precision is
compared to 1e-4 relative, away (1e-3) from every region boundary and every
cost tie.
"""

from __future__ import annotations

import ctypes
import itertools
import re
import shutil
import subprocess
from importlib.metadata import entry_points
from pathlib import Path

import numpy as np
import pytest

from empc_cli.errors import PluginError

from empc_cli.partition import Partition, Region
from empc_cli.plugin_api import Exporter, ExportOptions
from empc_exporter_c import RESERVED, c_identifier, c_string, exporter, sanitize
from empc_exporter_c.codegen import _MIT
from test_exporter_python import line_partition, overlap_partition, random_partition, region, square_partition

ROOT = Path(__file__).resolve().parents[1]
TIEBREAKS = ("first-region", "obj")
SHA = "0123456789abcdef" * 4
CC = shutil.which("cc") or shutil.which("gcc")
CXX = shutil.which("c++") or shutil.which("g++")
CFLAGS = ["-std=c99", "-O2", "-Wall", "-Wextra", "-pedantic", "-Werror"]

needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler (cc or gcc) on PATH")


# ------------------------------------------------------------------ helpers
def export(partition, name=None, tiebreak="obj", tol=1e-8, sha=SHA, precision=None, search="sequential") -> dict:
    """The exported files; ``search`` defaults to the region scan here, whose region index Python reproduces."""
    name = partition.name if name is None else name
    extra = {}
    if precision:
        extra["precision"] = precision
    if search:
        extra["search"] = search
    return exporter.export(partition, ExportOptions(name=name, tiebreak=tiebreak, tolerance=tol, source_sha256=sha,
                                                    extra=extra))


_GLUE = """
#include "{fn}.h"
/* A second translation unit: the header must stand alone (and twice). */
#include "{fn}.h"
void {fn}_batch(int n, const {real} *theta, {real} *u, int *index)
{{
    int i;
    for (i = 0; i < n; ++i) {{
        index[i] = {fn}(theta + i * {up}_NP, u + i * {up}_NU);
    }}
}}
const char *{fn}_parameter(int j) {{ return {fn}_parameter_names[j]; }}
const char *{fn}_input(int j) {{ return {fn}_input_names[j]; }}
int {fn}_np(void) {{ return {up}_NP; }}
int {fn}_nu(void) {{ return {up}_NU; }}
int {fn}_n_regions(void) {{ return {up}_N_REGIONS; }}
const char *{fn}_sha(void) {{ return {up}_SOURCE_SHA256; }}
const char *{fn}_version(void) {{ return {up}_EMPC_VERSION; }}
"""

_counter = itertools.count()


class CLaw:
    """A compiled export: ``law(theta)`` → (index, u) through ctypes, ``batch(thetas)`` for many."""

    def __init__(self, tmp_path, files: dict, partition):
        (header,) = [k for k in files if k.endswith(".h")]
        self.fn = header[:-2]
        self.files = files
        self.single = b"#define " + self.fn.upper().encode() + b"_REAL float" in files[header]
        self.real = ctypes.c_float if self.single else ctypes.c_double
        self.dtype = np.float32 if self.single else np.float64
        self.p, self.nu = partition.n_theta, partition.n_u
        d = tmp_path / f"c{next(_counter)}"
        d.mkdir()
        for rel, data in files.items():
            (d / rel).write_bytes(data)
        (d / "glue.c").write_text(_GLUE.format(fn=self.fn, up=self.fn.upper(),
                                               real="float" if self.single else "double"))
        lib = d / f"lib{self.fn}.so"
        res = subprocess.run([CC, *CFLAGS, "-shared", "-fPIC", "-o", str(lib), str(d / f"{self.fn}.c"),
                              str(d / "glue.c")], capture_output=True, text=True)
        assert res.returncode == 0 and not res.stderr.strip(), res.stderr
        self.dir = d
        self.lib = ctypes.CDLL(str(lib))
        f = getattr(self.lib, self.fn)
        f.restype = ctypes.c_int
        f.argtypes = [ctypes.POINTER(self.real), ctypes.POINTER(self.real)]
        self._f = f
        b = getattr(self.lib, f"{self.fn}_batch")
        b.restype = None
        b.argtypes = [ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p]
        self._batch = b
        for name in ("parameter", "input", "sha", "version"):
            getattr(self.lib, f"{self.fn}_{name}").restype = ctypes.c_char_p
        for name in ("parameter", "input"):
            getattr(self.lib, f"{self.fn}_{name}").argtypes = [ctypes.c_int]

    def __call__(self, theta):
        th = (self.real * self.p)(*[float(t) for t in theta])
        u = (self.real * self.nu)(*([12345.0] * self.nu))
        i = self._f(th, u)
        return i, np.array(u[:], dtype=float)

    def batch(self, thetas):
        th = np.ascontiguousarray(thetas, dtype=self.dtype)
        u = np.full((len(th), self.nu), 12345.0, dtype=self.dtype)
        idx = np.full(len(th), -7, dtype=np.intc)
        self._batch(len(th), th.ctypes.data, u.ctypes.data, idx.ctypes.data)
        return idx, u.astype(float)

    def names(self):
        par, inp = getattr(self.lib, f"{self.fn}_parameter"), getattr(self.lib, f"{self.fn}_input")
        return (tuple(par(j).decode("utf-8") for j in range(self.p)),
                tuple(inp(j).decode("utf-8") for j in range(self.nu)))

    def text(self, what):
        return getattr(self.lib, f"{self.fn}_{what}")().decode("utf-8")


def build(tmp_path, partition, **kw) -> CLaw:
    return CLaw(tmp_path, export(partition, **kw), partition)


def points(partition, n=10_000, seed=0):
    """θ: 60 % uniform in the box, 20 % outside it (box enlarged by 25 %), 20 % on region facets."""
    rng = np.random.default_rng(seed)
    lb, ub = np.asarray(partition.theta_lb, float), np.asarray(partition.theta_ub, float)
    span = ub - lb
    n_in, n_out = int(0.6 * n), int(0.2 * n)
    inside = rng.uniform(lb, ub, size=(n_in, lb.size))
    outside = rng.uniform(lb - 0.25 * span, ub + 0.25 * span, size=(4 * n_out, lb.size))
    outside = outside[((outside < lb) | (outside > ub)).any(axis=1)][:n_out]
    facets = []
    regions = [r for r in partition.regions if len(r.h)]
    while regions and len(facets) < n - n_in - len(outside):
        r = regions[int(rng.integers(len(regions)))]
        k = int(rng.integers(len(r.h)))
        c = r.point if r.point is not None and np.all(np.isfinite(r.point)) else np.linalg.lstsq(
            r.H, r.h - 0.1, rcond=None)[0]
        a = r.H[k] / np.linalg.norm(r.H[k])
        facets.append(c + (r.h[k] / np.linalg.norm(r.H[k]) - a @ c) * a)   # the facet's hyperplane, near c
    return np.vstack([inside, outside, np.array(facets).reshape(-1, lb.size)])


def reference(partition, thetas, tiebreak, tol=1e-8):
    idx = np.array([-1 if (i := partition.select(t, tiebreak, tol)) is None else i for t in thetas])
    u = np.array([partition.evaluate(t, tiebreak, tol) for t in thetas]).reshape(len(thetas), -1)
    return idx, u


def explained(partition, theta, i_c, i_py, tiebreak, tol=1e-8) -> bool:
    """Whether picking region i_c instead of i_py at θ is a rounding tie (not a bug)."""
    theta = np.asarray(theta, float)

    def borderline(i):   # a row residual H_k θ − h_k − tol within rounding of 0 decides containment
        r = partition.regions[i]
        if not len(r.h):
            return False
        v = r.H @ theta - r.h - tol
        eps = 1e-12 * (np.abs(r.H) @ np.abs(theta) + np.abs(r.h) + 1.0)
        return bool(np.any(np.abs(v) <= eps) and np.all(v <= eps))

    involved = [i for i in (i_c, i_py) if i >= 0]
    if any(borderline(i) for i in involved):
        return True
    if tiebreak == "first-region":
        # C skipped/took an earlier region only if that region is borderline
        lo = min(involved) if involved else 0
        return any(borderline(j) for j in range(lo, max(involved) + 1))
    if i_c < 0 or i_py < 0:
        return any(borderline(j) for j in range(partition.n_regions))
    # Costs tie when they differ by less than the rounding of their evaluation, which is
    # relative to the sum of the absolute terms (large γ, β cancel near the box corners).
    def cost_scale(i):
        r, a = partition.regions[i], np.abs(theta)
        return float(a @ np.abs(r.gamma) @ a + np.abs(r.alpha) @ a + abs(r.beta))

    jc, jp = partition.regions[i_c].cost(theta), partition.regions[i_py].cost(theta)
    tie = 64 * np.finfo(float).eps * max(cost_scale(i_c), cost_scale(i_py), 1.0)
    return abs(jc - jp) <= tie or any(borderline(j) for j in range(partition.n_regions))


def assert_agrees(partition, law: CLaw, thetas, tiebreak, tol=1e-8):
    idx_c, u_c = law.batch(thetas)
    idx_py, u_py = reference(partition, thetas, tiebreak, tol)
    nan_c, nan_py = np.isnan(u_c).all(axis=1), np.isnan(u_py).all(axis=1)
    assert np.array_equal(nan_c, idx_c < 0) and not np.isnan(u_c[~nan_c]).any()
    assert np.array_equal(nan_py, idx_py < 0)
    bad = np.flatnonzero(idx_c != idx_py)
    for j in bad:
        assert explained(partition, thetas[j], idx_c[j], idx_py[j], tiebreak, tol), (
            f"θ = {thetas[j].tolist()}: C picked region {idx_c[j]}, Python {idx_py[j]}")
    assert len(bad) <= 0.1 * len(thetas), f"{len(bad)} rounding ties out of {len(thetas)} points"
    same = idx_c == idx_py
    scale = np.abs(u_py[same & ~nan_py]).max(initial=1.0)
    np.testing.assert_allclose(u_c[same], u_py[same], rtol=1e-12, atol=1e-12 * scale)
    return idx_c, bad


# ------------------------------------------------------------ shipped problems
def _solve(name):
    from empc_cli.api import solve_problem
    from empc_cli.loader import load_problem

    return solve_problem(load_problem(ROOT / "problems" / f"{name}.yaml"))


@pytest.fixture(scope="module")
def drone():
    return _solve("drone")


@pytest.fixture(scope="module")
def flappy():
    return _solve("flappy")


@pytest.fixture(scope="module")
def shipped(drone, flappy):
    return {"drone": drone, "flappy": flappy}


def away_from_boundaries(partition, thetas, tiebreak, margin=1e-3):
    """Mask of θ at least ``margin`` from every region boundary (and, for obj, from every cost tie)."""
    keep = np.ones(len(thetas), dtype=bool)
    costs = []
    for r in partition.regions:
        v = (thetas @ r.H.T - r.h).max(axis=1) if len(r.h) else np.full(len(thetas), -np.inf)
        keep &= np.abs(v) >= margin
        if tiebreak == "obj":
            J = np.einsum("ni,ij,nj->n", thetas, r.gamma, thetas) + thetas @ r.alpha + r.beta
            costs.append(np.where(v <= 0, J, np.inf))
    if tiebreak == "obj" and costs:
        C = np.sort(np.array(costs), axis=0)
        if C.shape[0] > 1:
            with np.errstate(invalid="ignore"):
                keep &= ~np.isfinite(C[1]) | (C[1] - C[0] >= margin * (1.0 + np.abs(C[0])))
    return keep


@needs_cc
@pytest.mark.parametrize("tiebreak", TIEBREAKS)
@pytest.mark.parametrize("name", ["drone", "flappy"])
def test_matches_python_double(tmp_path, shipped, name, tiebreak):
    P = shipped[name]
    law = build(tmp_path, P, tiebreak=tiebreak)
    thetas = points(P, 10_000, seed=1)
    idx, ties = assert_agrees(P, law, thetas, tiebreak)
    assert (idx >= 0).sum() > 2000 and (idx < 0).sum() > 1000   # both outcomes exercised
    assert (ties < 8000).sum() <= 5, ties            # ties are (nearly) all on the facet points
    # the single-call path through ctypes gives the same as the batch
    for theta in thetas[::997]:
        i, u = law(theta)
        j, v = law.batch(theta[None, :])
        assert i == j[0] and np.array_equal(u, v[0], equal_nan=True)


def test_hybrid_partition_overlaps(flappy):
    """The flappy law has overlapping regions with different laws: obj and first-region differ there."""
    rng = np.random.default_rng(3)
    thetas = rng.uniform(flappy.theta_lb, flappy.theta_ub, size=(400, flappy.n_theta))
    diff = sum(flappy.select(t, "obj") != flappy.select(t, "first-region") for t in thetas)
    assert diff > 0 and max(len(flappy.containing(t)) for t in thetas) > 1


@needs_cc
@pytest.mark.parametrize("tiebreak", TIEBREAKS)
@pytest.mark.parametrize("name", ["drone", "flappy"])
def test_matches_python_float(tmp_path, shipped, name, tiebreak):
    P = shipped[name]
    law = build(tmp_path, P, tiebreak=tiebreak, precision="float")
    assert law.single
    thetas = points(P, 10_000, seed=2)
    thetas = thetas.astype(np.float32).astype(float)     # what the float function receives
    keep = away_from_boundaries(P, thetas, tiebreak)
    assert keep.sum() > 2000, keep.sum()
    thetas = thetas[keep]
    idx_c, u_c = law.batch(thetas)
    idx_py, u_py = reference(P, thetas, tiebreak)
    np.testing.assert_array_equal(idx_c, idx_py)
    inside = idx_py >= 0
    assert np.isnan(u_c[~inside]).all()
    np.testing.assert_allclose(u_c[inside], u_py[inside], rtol=1e-4, atol=1e-4 * np.abs(u_py[inside]).max(initial=1))


@needs_cc
@pytest.mark.parametrize("tiebreak", TIEBREAKS)
@pytest.mark.parametrize("build_partition", [line_partition, overlap_partition, square_partition, random_partition])
def test_matches_python_small(tmp_path, build_partition, tiebreak):
    P = build_partition()
    law = build(tmp_path, P, tiebreak=tiebreak)
    assert_agrees(P, law, points(P, 2000, seed=5), tiebreak)


def assert_tree_agrees(partition, law: CLaw, thetas, tiebreak, tol=1e-8, rtol=1e-6):
    """The tree gives the tiebreak's law (not necessarily the same region index: regions with one law
    are one leaf), NaN exactly where Python does, and a returned index whose region contains θ."""
    idx_c, u_c = law.batch(thetas)
    idx_py, u_py = reference(partition, thetas, tiebreak, tol)
    nan_c, nan_py = idx_c < 0, idx_py < 0
    assert np.isnan(u_c[nan_c]).all() and not np.isnan(u_c[~nan_c]).any()
    for j in np.flatnonzero(nan_c != nan_py):
        assert explained(partition, thetas[j], idx_c[j], idx_py[j], tiebreak, tol), (
            f"θ = {thetas[j].tolist()}: C region {idx_c[j]}, Python {idx_py[j]}")
    both = ~nan_c & ~nan_py
    scale = np.abs(u_py[both]).max(initial=1.0)
    close = np.all(np.abs(u_c - u_py) <= rtol * scale, axis=1)
    for j in np.flatnonzero(both & ~close):
        assert explained(partition, thetas[j], idx_c[j], idx_py[j], tiebreak, tol), (
            f"θ = {thetas[j].tolist()}: C law of region {idx_c[j]} differs from Python's region {idx_py[j]}")
    for j in np.flatnonzero(~nan_c)[::7]:
        r = partition.regions[idx_c[j]]
        assert not len(r.h) or np.all(r.H @ thetas[j] - r.h <= tol + 1e-12 * (1 + np.abs(r.h))), j
    assert (both & ~close).sum() <= 0.01 * len(thetas)
    return idx_c


@needs_cc
@pytest.mark.parametrize("tiebreak", TIEBREAKS)
@pytest.mark.parametrize("name", ["drone", "flappy"])
def test_tree_matches_python(tmp_path, shipped, name, tiebreak):
    P = shipped[name]
    law = build(tmp_path, P, tiebreak=tiebreak, search="tree")
    assert b"Search:     tree" in law.files[f"{P.name}.h"]
    idx = assert_tree_agrees(P, law, points(P, 10_000, seed=11), tiebreak)
    assert (idx >= 0).sum() > 2000 and (idx < 0).sum() > 1000


@needs_cc
@pytest.mark.parametrize("tiebreak", TIEBREAKS)
@pytest.mark.parametrize("build_partition", [line_partition, overlap_partition, square_partition, random_partition])
def test_tree_matches_python_small(tmp_path, build_partition, tiebreak):
    P = build_partition()
    for precision in ("double", "float"):
        law = build(tmp_path, P, tiebreak=tiebreak, search="tree", precision=precision)
        thetas = points(P, 2000, seed=6)
        if precision == "double":
            assert_tree_agrees(P, law, thetas, tiebreak)
        else:
            thetas = thetas.astype(np.float32).astype(float)
            thetas = thetas[away_from_boundaries(P, thetas, tiebreak)]
            idx_c, u_c = law.batch(thetas)
            idx_py, u_py = reference(P, thetas, tiebreak)
            np.testing.assert_array_equal(idx_c < 0, idx_py < 0)
            inside = idx_py >= 0
            np.testing.assert_allclose(u_c[inside], u_py[inside], rtol=1e-4,
                                       atol=1e-4 * np.abs(u_py[inside]).max(initial=1))


@needs_cc
def test_tree_unavailable_falls_back_to_the_scan(tmp_path, monkeypatch):
    import empc_cli.searchtree as searchtree

    def refuse(*args, **kwargs):
        raise searchtree.TreeUnavailable("too big for this test")

    monkeypatch.setattr(searchtree, "build", refuse)
    P = overlap_partition()
    files = export(P, search="tree")
    h = files["overlap.h"].decode()
    assert "Search:     sequential" in h and "too big for this test" in h
    assert files["overlap.c"] == export(P, search="sequential")["overlap.c"]
    assert_agrees(P, CLaw(tmp_path, files, P), points(P, 500, seed=3), "obj")


@needs_cc
def test_obj_differs_from_first_region(tmp_path):
    P = overlap_partition()
    obj, first = build(tmp_path, P, tiebreak="obj"), build(tmp_path, P, tiebreak="first-region")
    assert first([0.25, 0.5])[0] == 0 and obj([0.25, 0.5])[0] == 1          # J1 < J0
    assert obj([-0.25, 0.5])[0] == 0                                        # J0 < J1
    assert obj([0.0, 0.5])[0] == 0                                          # equal costs: the lower index
    np.testing.assert_array_equal(obj([0.25, 0.5])[1], P.regions[1].law(np.array([0.25, 0.5])))
    for law in (obj, first):
        i, u = law([0.0, 0.9])                                             # the gap
        assert i == -1 and np.isnan(u).all()
        assert law([float("nan"), 0.0])[0] == -1


@needs_cc
def test_tolerance_is_applied_like_python(tmp_path):
    P = overlap_partition()
    for tol in (0.1, -1e-3, 0.0):
        law = build(tmp_path, P, tol=tol)
        assert_agrees(P, law, points(P, 1000, seed=8), "obj", tol=tol)
    assert build(tmp_path, P, tol=0.1)([0.0, 0.85])[0] >= 0 and build(tmp_path, P)([0.0, 0.85])[0] == -1


@needs_cc
def test_empty_and_rowless_regions(tmp_path):
    empty = Partition(name="none", regions=(), parameter_names=("a", "b"), input_names=("u",),
                      theta_lb=-np.ones(2), theta_ub=np.ones(2))
    whole = Region(H=np.zeros((0, 2)), h=np.zeros(0), F=np.ones((2, 2)), g=np.zeros(2), gamma=np.eye(2) * 0.1,
                   alpha=np.zeros(2), beta=-0.1, K=np.zeros((1, 2)), k=np.zeros(1))
    P = overlap_partition()
    mixed = Partition(name="mixed", regions=(P.regions[0], whole, P.regions[1]), parameter_names=("a", "b"),
                      input_names=("u1", "u2"), theta_lb=-np.ones(2), theta_ub=np.ones(2))
    only = Partition(name="only", regions=(whole,), parameter_names=("a", "b"), input_names=("u1", "u2"),
                     theta_lb=-np.ones(2), theta_ub=np.ones(2))
    for tiebreak, precision in itertools.product(TIEBREAKS, ("double", "float")):
        law = build(tmp_path, empty, tiebreak=tiebreak, precision=precision)
        i, u = law([0.0, 0.0])
        assert i == -1 and u.shape == (1,) and np.isnan(u).all()
        for Q in (mixed, only):
            law = build(tmp_path, Q, tiebreak=tiebreak, precision=precision)
            if precision == "double":
                assert_agrees(Q, law, points(Q, 500, seed=2), tiebreak)
            # like the Python module: a row-less region holds every finite θ, not a NaN or inf
            assert law([float("nan"), 0.0])[0] == -1 and law([float("inf"), 0.0])[0] == -1


# ---------------------------------------------------------- the code itself
def test_plugin_object():
    assert isinstance(exporter, Exporter)
    assert exporter.name == "c" and isinstance(exporter.version, str)
    assert exporter.capabilities.targets == frozenset({"c"})
    assert exporter.capabilities.tiebreaks == frozenset(TIEBREAKS)


def test_entry_point_and_core():
    assert "c" in {ep.name for ep in entry_points(group="empc.exporters")}
    from empc_cli.api import render_export

    P = overlap_partition()
    files = render_export(P, "c", tiebreak="obj", tolerance=1e-8)
    assert files == export(P, sha="", search="tree")          # the default search is the tree
    assert set(files) == {"overlap.h", "overlap.c"}


@pytest.mark.parametrize("tiebreak", TIEBREAKS)
def test_deterministic(drone, flappy, tiebreak):
    for P in (drone, flappy, random_partition(M=40)):
        for precision in ("double", "float"):
            a = export(P, tiebreak=tiebreak, precision=precision)
            assert a == export(P, tiebreak=tiebreak, precision=precision)
            # sequential and vectorized search are the same loop in C: same bytes
            assert a == export(P, tiebreak=tiebreak, precision=precision, search="sequential")
            assert a == export(P, tiebreak=tiebreak, precision=precision, search="vectorized")
    assert export(drone, precision="double") == export(drone)
    assert export(drone, precision="float") != export(drone)


@pytest.mark.parametrize("tiebreak", TIEBREAKS)
def test_tree_deterministic(flappy, tiebreak):
    for P in (flappy, random_partition(M=40)):
        a = export(P, tiebreak=tiebreak, search="tree")
        assert a == export(P, tiebreak=tiebreak, search="tree")
        assert a != export(P, tiebreak=tiebreak, search="sequential")
        assert b"Search:     tree" in a[f"{P.name}.h"]


def _floats(text: str, table: str) -> list:
    body = text.split(f" {table}[", 1)[1].split("= {", 1)[1].split("\n};", 1)[0]
    body = re.sub(r"/\*.*?\*/", "", body, flags=re.S)
    return [float(t.rstrip("f").replace("-INFINITY", "-inf").replace("INFINITY", "inf"))
            for t in re.findall(r"-?(?:INFINITY|[0-9][0-9.e+\-]*f?)", body)]


def test_numbers_are_exact(drone):
    """Every table entry reads back as the partition's double (float: its float32) bit for bit."""
    src = export(drone)["drone.c"].decode()
    assert np.array_equal(_floats(src, "drone_F"), np.array([r.F for r in drone.regions]).ravel())
    assert np.array_equal(_floats(src, "drone_g"), np.array([r.g for r in drone.regions]).ravel())
    assert np.array_equal(_floats(src, "drone_gamma"), np.array([r.gamma for r in drone.regions]).ravel())
    assert np.array_equal(_floats(src, "drone_beta"), np.array([r.beta for r in drone.regions]))
    rows = np.array(_floats(src, "drone_rows")).reshape(-1, drone.n_theta + 1)
    want = np.vstack([np.column_stack([r.H, r.h]) for r in drone.regions])
    assert rows.shape == want.shape
    assert sorted(map(tuple, rows)) == sorted(map(tuple, want))      # the same rows, reordered per region
    single = export(drone, precision="float")["drone.c"].decode()
    got = np.array(_floats(single, "drone_F"), dtype=np.float32)
    assert np.array_equal(got, np.array([r.F for r in drone.regions], dtype=np.float32).ravel())
    assert "double" not in re.sub(r"/\*.*?\*/", "", single, flags=re.S)


def _strip_c(text: str) -> str:
    """``text`` without comments and string literals."""
    return re.sub(r'/\*.*?\*/|"(?:[^"\\\n]|\\.)*"', " ", text, flags=re.S)


@pytest.mark.parametrize("precision", ["double", "float"])
@pytest.mark.parametrize("tiebreak", TIEBREAKS)
def test_code_shape(flappy, tiebreak, precision):
    files = export(flappy, tiebreak=tiebreak, precision=precision)
    h, c = files["flappy.h"].decode("ascii"), files["flappy.c"].decode("ascii")
    code = _strip_c(c)
    assert "/" not in code, "division in the evaluator"
    for word in ("malloc", "calloc", "free", "alloca", "printf", "goto"):
        assert not re.search(rf"\b{word}\b", code)
    # every file-scope object is a static const table; the only external symbol is the function
    for line in code.splitlines():
        if line and not line[0].isspace() and line[0] not in "#{}":
            assert line.startswith(("static const ", "static int flappy_", "static void flappy_",
                                    f"static {precision} flappy_", f"int flappy(const {precision} theta[")), line
    assert code.count("#include") == 2 and "#include <math.h>" in code
    # header: guard, extern "C", macros, names, provenance, licence
    assert h.startswith("/*") and "#ifndef EMPC_FLAPPY_H\n#define EMPC_FLAPPY_H" in h
    assert h.rstrip().endswith("#endif /* EMPC_FLAPPY_H */")
    assert '#ifdef __cplusplus\nextern "C" {\n#endif' in h
    for macro, value in (("NP", "3"), ("NU", "1"), ("N_REGIONS", str(flappy.n_regions)), ("REAL", precision)):
        assert re.search(rf"^#define FLAPPY_{macro} {value}\b", h, re.M), macro
    assert f'#define FLAPPY_SOURCE_SHA256 "{SHA}"' in h and "#define FLAPPY_EMPC_VERSION" in h
    assert 'flappy_parameter_names[FLAPPY_NP] = {\n    "p", "v", "p_ref",\n};' in h
    assert "MIT licence" in h and "Permission is hereby granted" in h
    assert f"int flappy(const {precision} theta[FLAPPY_NP], {precision} u[FLAPPY_NU]);" in h
    for j, name in enumerate(("p", "v", "p_ref")):
        assert re.search(rf"theta\[{j}\]  {name}\b", h)
    assert f"Tiebreak:   {tiebreak}" in h and f"Precision:  {precision}" in h
    c.encode("ascii") and h.encode("ascii")


@needs_cc
def test_object_has_no_writable_data(tmp_path, drone):
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm not on PATH")
    for tiebreak in TIEBREAKS:
        d = tmp_path / tiebreak
        d.mkdir()
        for rel, data in export(drone, tiebreak=tiebreak).items():
            (d / rel).write_bytes(data)
        subprocess.run([CC, *CFLAGS, "-c", "-o", str(d / "drone.o"), str(d / "drone.c")], check=True)
        symbols = [line.split() for line in subprocess.run([nm, str(d / "drone.o")], capture_output=True,
                                                           text=True, check=True).stdout.splitlines()]
        kinds = {s[-1]: s[-2] for s in symbols if len(s) >= 2}
        assert [n for n, k in kinds.items() if k.isupper() and k != "U"] == ["drone"]
        assert not [n for n, k in kinds.items() if k in "DdBbCc"], kinds   # no writable data
        assert not [n for n, k in kinds.items() if k == "U"], kinds          # no library call (no libm)


@needs_cc
def test_header_compiles_as_cxx(tmp_path):
    if CXX is None:
        pytest.skip("no C++ compiler on PATH")
    files = export(overlap_partition())
    for rel, data in files.items():
        (tmp_path / rel).write_bytes(data)
    (tmp_path / "use.cpp").write_text('#include "overlap.h"\n#include "overlap.h"\n'
                                      "int call(const double *t, double *u) { return overlap(t, u); }\n")
    res = subprocess.run([CXX, "-std=c++11", "-Wall", "-Wextra", "-pedantic", "-Werror", "-fsyntax-only",
                          str(tmp_path / "use.cpp")], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


# ---------------------------------------------------------------- hostile text
HOSTILE = (
    'x */ int evil(void) { return 1; } /* ',
    'a"b\\"; system("touch PWNED"); "',
    "line\nbreak \\\n#define u 0",
    "??/ trigraph ??= ??' ",
    "caf\u00e9 \u2028 \t %s%d",
    "*/",
    "",
)


@needs_cc
def test_hostile_names(tmp_path):
    names = HOSTILE
    inputs = ("u */ #include <stdio.h>", 'v"\\')
    units = {names[0]: "m */ bad", inputs[0]: "N\n#error"}
    p = len(names)
    regions = tuple(region(np.eye(p)[[j]], [1.0], np.vstack([np.ones(p), -np.ones(p)]), [1.0, 2.0],
                           np.eye(p) * j, np.zeros(p), 0.0) for j in range(2))
    P = Partition(name="evil", regions=regions, parameter_names=names, input_names=inputs, theta_lb=-np.ones(p),
                  theta_ub=np.ones(p), continuous=False,
                  metadata={"empc_version": '0.1 */ "\\', "source": "../x */ y.yaml", "units": units})
    sha = '"; */ #error'
    for problem_name in ("evil", 'ev il"); /*', "*/ int", "exp", "NAN", "1st", "__x", "\u00e9t\u00e9", "int",
                         "main", "class"):
        for tiebreak in TIEBREAKS:
            files = export(P, name=problem_name, tiebreak=tiebreak, sha=sha)
            fn = c_identifier(problem_name)
            assert set(files) == {f"{fn}.h", f"{fn}.c"}
            law = CLaw(tmp_path, files, P)
            assert law.names() == (names, inputs)
            assert law.text("sha") == sha and law.text("version") == P.metadata["empc_version"]
            i, u = law(np.zeros(p))
            assert i == 0                      # both regions contain 0; equal costs: the lower index
            np.testing.assert_array_equal(u, [1.0, 2.0])
            for text in files.values():
                text = text.decode("ascii")
                # user text reaches comments only sanitised: every comment line is plain
                comments = [m.group() for m in re.finditer(r'"(?:[^"\\\n]|\\.)*"|/\*.*?\*/', text, flags=re.S)
                            if m.group().startswith("/*")]
                for comment in comments:
                    for line in _MIT.splitlines():
                        comment = comment.replace(line, "")      # the licence quotes "Software"
                    assert not set(comment[2:-2]) & set('"\\?\r\x00'), comment
                assert "PWNED" not in _strip_c(text) and "evil(void)" not in _strip_c(text)
    assert not (tmp_path / "PWNED").exists()


def test_c_identifier():
    for name in HOSTILE + ("drone", "int", "exp", "sqrtf", "NAN", "1abc", "__init__", "_Bool", "a-b", "new"):
        ident = c_identifier(name)
        assert re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", ident), ident
        assert ident not in RESERVED
    assert c_identifier("drone") == "drone" and c_identifier("flappy_pro") == "flappy_pro"
    assert c_identifier("exp") == "exp_" and c_identifier("a-b") == "a_b" and c_identifier("1x") == "empc_1x"
    assert c_identifier("") == "empc_law" and c_identifier("__x") == "x"


def test_c_string_and_sanitize():
    assert c_string('a"b\\c?d\n\u00e9') == '"a\\042b\\134c\\077d\\012\\303\\251"'
    assert c_string("plain text_1") == '"plain text_1"'
    assert sanitize('a*/b"\\?c') == "a/bc"


def test_bad_options():
    P = overlap_partition()
    Q = Partition(name="nul", regions=P.regions, parameter_names=("a\x00b", "c"), input_names=P.input_names,
                  theta_lb=P.theta_lb, theta_ub=P.theta_ub)
    with pytest.raises(ValueError, match="c exporter: .* NUL"):
        export(Q)
    with pytest.raises(ValueError, match="c exporter: unknown tiebreak"):
        export(P, tiebreak="nearest")
    with pytest.raises(ValueError, match="c exporter: tolerance"):
        export(P, tol=float("nan"))
    with pytest.raises(PluginError, match="exporter 'c' does not offer --search"):
        export(P, search="bisection")
    with pytest.raises(ValueError, match="c exporter: unknown precision"):
        export(P, precision="half")


# ------------------------------------------------------------------------ CLI
@needs_cc
def test_cli_export_target_c(workdir, cli):
    """``empc export --target c`` writes NAME.h and NAME.c into --out (atomically: no temp files left)."""
    P = overlap_partition()
    P.save(workdir / "parts" / "overlap.partition.npz")
    res = cli("export", "parts/overlap.partition.npz", "--target", "c", "--out", "gen", "-q")
    assert res.exit_code == 0, res.stderr
    assert sorted(p.name for p in (workdir / "gen").iterdir()) == ["overlap.c", "overlap.h"]
    double = {p.name: p.read_bytes() for p in (workdir / "gen").iterdir()}
    assert double == export(P, sha="", search="tree")     # the default search
    law = CLaw(workdir, double, P)
    assert law([0.25, 0.5])[0] == 1
    res = cli("export", "parts/overlap.partition.npz", "--target", "c", "--float", "--search", "sequential",
              "--tiebreak", "first-region", "--out", "gen", "-q")
    assert res.exit_code == 0, res.stderr
    single = {p.name: p.read_bytes() for p in (workdir / "gen").iterdir()}
    assert sorted(single) == ["overlap.c", "overlap.h"]
    assert single == export(P, sha="", precision="float", tiebreak="first-region")
    assert b"#define OVERLAP_REAL float" in single["overlap.h"]
    assert CLaw(workdir, single, P)([0.25, 0.5])[0] == 0
    # a usage error writes nothing
    res = cli("export", "parts/overlap.partition.npz", "--target", "c", "--tiebreak", "median", "--out", "gen2")
    assert res.exit_code == 2 and not (workdir / "gen2").exists()


def test_cli_export_problem_target_c(workdir, cli):
    """From a problem file: solved first when needed, then out/<name>.h and out/<name>.c."""
    res = cli("export", "problems/double_integrator.yaml", "--target", "c", "-q")
    assert res.exit_code == 0, res.stderr
    out = workdir / "out"
    assert (out / "double_integrator.h").exists() and (out / "double_integrator.c").exists()
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]
    sha = (out / "double_integrator.h").read_text()
    assert re.search(r'#define DOUBLE_INTEGRATOR_SOURCE_SHA256 "[0-9a-f]{64}"', sha)
