"""The ``python`` exporter (plugins/empc_exporter_python).

Partitions are built by hand (``Region``/``Partition``, and one through
``MPQP.create`` + ``CriticalRegion`` + ``assemble_partition``), so these tests
do not depend on any backend.

Golden files
------------
``tests/data/golden/<case>.py`` hold the exact generated source for two small
partitions × two tiebreaks. After an intended change to the generated code
(or an empc version bump, which changes the header line), regenerate them
with::

    EMPC_UPDATE_GOLDEN=1 .venv/bin/pytest tests/test_exporter_python.py -k golden

and review the diff before committing.
"""

from __future__ import annotations

import ast
import importlib.util
import itertools
import os
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from empc_cli.partition import Partition, Region, assemble_partition
from empc_cli.plugin_api import Exporter, ExportOptions
from empc_cli.program import MPQP, CriticalRegion
from empc_exporter_python import DEFAULT_SEARCH, RESERVED, SEARCHES, exporter, sanitize

GOLDEN = Path(__file__).parent / "data" / "golden"
TIEBREAKS = ("first-region", "obj")
SHA = "0123456789abcdef" * 4


# ------------------------------------------------------------------ helpers
def region(H, h, F, g, gamma, alpha, beta, normalise=True):
    H, h = np.array(H, float).reshape(len(h), -1), np.array(h, float)
    if normalise and H.size:
        n = np.linalg.norm(H, axis=1)
        H, h = H / n[:, None], h / n
    F = np.array(F, float)
    return Region(H=H, h=h, F=F, g=np.array(g, float), gamma=np.array(gamma, float),
                  alpha=np.array(alpha, float), beta=float(beta), K=F.copy(), k=np.array(g, float))


def line_partition() -> Partition:
    """1-D, 3 regions: u = clip(-x, -1, 1) on [-2, 2] (continuous), J = ½u² + x·u."""
    regions = (
        region([[1], [-1]], [-1, 2], [[0]], [1], [[0]], [1], 0.5),        # x ≤ -1: u = 1
        region([[1], [-1]], [1, 1], [[-1]], [0], [[-0.5]], [0], 0.0),     # |x| ≤ 1: u = -x
        region([[1], [-1]], [2, -1], [[0]], [-1], [[0]], [-1], 0.5),      # x ≥ 1: u = -1
    )
    return Partition(name="line", regions=regions, parameter_names=("x",), input_names=("u",),
                     theta_lb=np.array([-2.0]), theta_ub=np.array([2.0]), continuous=True,
                     metadata={"empc_version": "0.1.0", "source": "problems/line.yaml",
                               "units": {"x": "m", "u": "N"}})


def overlap_partition() -> Partition:
    """2-D, 2 OVERLAPPING regions with different laws and costs, and a gap (b > 0.8).

    R0 = {a ≤ 0.5, b ≤ 0.8}, R1 = {a ≥ -0.5, b ≤ 0.8} (inside the box [-1, 1]²).
    On the overlap |a| ≤ 0.5, J1 - J0 = -a·(1 + 0.25 b): obj picks R1 for a > 0,
    R0 for a < 0 and R0 (the lower index) at a = 0; first-region always R0.
    """
    box = [[1, 0], [-1, 0], [0, 1], [0, -1]]
    regions = (
        region(box, [0.5, 1, 0.8, 1], [[1, 0], [0, 1]], [0, 0], [[1, 0], [0, 1]], [0, 0], 0.0),
        region(box, [1, 0.5, 0.8, 1], [[-1, 0.5], [0, 2]], [0.25, 1], [[1, -0.125], [-0.125, 1]], [-1, 0], 0.0),
    )
    return Partition(name="overlap", regions=regions, parameter_names=("a", "b"), input_names=("u1", "u2"),
                     theta_lb=np.array([-1.0, -1.0]), theta_ub=np.array([1.0, 1.0]), continuous=False,
                     metadata={"empc_version": "0.1.0", "source": "overlap.yaml",
                               "units": {"a": "m", "b": "m/s", "u1": "N"}})


def square_partition() -> Partition:
    """2-D, 9 regions through the real assembly path: min ½|z|² + θ'z, -1 ≤ z ≤ 1."""
    prog = MPQP.create(H=np.eye(2), F=np.eye(2), c=np.zeros(2), A=np.vstack([np.eye(2), -np.eye(2)]),
                       b=np.ones(4), S=np.zeros((4, 2)), theta_lb=[-2, -2], theta_ub=[2, 2],
                       theta_names=("p", "q"), input_names=("up", "uq"))
    # per axis: θ ≤ -1 → z = 1;  |θ| ≤ 1 → z = -θ;  θ ≥ 1 → z = -1
    pieces = [(np.array([[1.0], [-1.0]]), np.array([-1.0, 2.0]), 0.0, 1.0),
              (np.array([[1.0], [-1.0]]), np.array([1.0, 1.0]), -1.0, 0.0),
              (np.array([[1.0], [-1.0]]), np.array([2.0, -1.0]), 0.0, -1.0)]
    crs = []
    for (Hp, hp, kp, cp), (Hq, hq, kq, cq) in itertools.product(pieces, pieces):
        H = np.block([[Hp, np.zeros((2, 1))], [np.zeros((2, 1)), Hq]])
        crs.append(CriticalRegion(H=H, h=np.concatenate([hp, hq]), K=np.diag([kp, kq]), k=np.array([cp, cq]),
                                  active=(), point=np.zeros(2), radius=0.5))
    return assemble_partition("square", prog, crs, metadata={"empc_version": "0.1.0", "source": "square.yaml"})


def random_partition(M=300, p=5, nu=2, seed=7) -> Partition:
    """M random, overlapping polytopes in [-1, 1]^p with random laws and convex costs (plus gaps)."""
    rng = np.random.default_rng(seed)
    regions = []
    for _ in range(M):
        m = int(rng.integers(p + 1, 2 * p + 1))
        N = rng.normal(size=(m, p))
        N /= np.linalg.norm(N, axis=1)[:, None]
        c = rng.uniform(-1, 1, p)
        h = N @ c + rng.uniform(0.2, 0.8, m)
        Q = rng.normal(size=(p, p))
        regions.append(Region(H=N, h=h, F=rng.normal(size=(nu, p)), g=rng.normal(size=nu), gamma=Q @ Q.T,
                              alpha=rng.normal(size=p), beta=float(rng.normal()), K=np.zeros((1, p)), k=np.zeros(1)))
    return Partition(name="rnd", regions=tuple(regions), parameter_names=tuple(f"t{i}" for i in range(p)),
                     input_names=tuple(f"u{i}" for i in range(nu)), theta_lb=-np.ones(p), theta_ub=np.ones(p),
                     continuous=False, metadata={})


def export(partition, name=None, tiebreak="obj", tol=1e-8, sha=SHA, search=None) -> bytes:
    name = partition.name if name is None else name
    extra = {} if search is None else {"search": search}
    files = exporter.export(partition, ExportOptions(name=name, tiebreak=tiebreak, tolerance=tol, source_sha256=sha,
                                                     extra=extra))
    assert set(files) == {f"{name}.py"}
    return files[f"{name}.py"]


_counter = itertools.count()


def load(tmp_path, source: bytes, name: str):
    """Import generated source from a file in tmp_path (not left in sys.modules)."""
    d = tmp_path / f"m{next(_counter)}"
    d.mkdir()
    path = d / f"{name}.py"
    path.write_bytes(source)
    spec = importlib.util.spec_from_file_location(f"_empc_test_{name}_{next(_counter)}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def samples(partition, n, seed, margin=0.25):
    """Seeded random θ in the (enlarged) box, plus boundary-ish rounded points."""
    rng = np.random.default_rng(seed)
    lb, ub = np.asarray(partition.theta_lb), np.asarray(partition.theta_ub)
    span = ub - lb
    pts = rng.uniform(lb - margin * span, ub + margin * span, size=(n, lb.size))
    grid = np.round(rng.uniform(lb, ub, size=(n // 4, lb.size)) * 4) / 4   # lands on faces like ±0.5, ±1
    return np.vstack([pts, grid])


def assert_matches(partition, fn, tiebreak, thetas, tol=1e-8):
    """fn agrees with Partition.evaluate at every θ: same NaN positions, values to 1e-12."""
    want = np.array([partition.evaluate(theta, tiebreak, tol) for theta in thetas]).reshape(len(thetas), -1)
    got = []
    for theta in thetas:
        u = fn(theta, tol=tol) if tol != 1e-8 else fn(theta)
        assert u.dtype == np.float64 and u.shape == (partition.n_u,)
        got.append(u)
    got = np.array(got).reshape(want.shape)
    bad = np.flatnonzero((np.isnan(got) != np.isnan(want)).any(axis=1))
    assert bad.size == 0, f"NaN mismatch at θ = {thetas[bad[0]]}: got {got[bad[0]]}, want {want[bad[0]]}"
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)


# --------------------------------------------------------------------- tests
def test_plugin_object():
    assert isinstance(exporter, Exporter)
    assert exporter.name == "python" and isinstance(exporter.version, str)
    assert exporter.capabilities.targets == frozenset({"python"})
    assert exporter.capabilities.tiebreaks == frozenset({"first-region", "obj"})


GOLDEN_CASES = [(f"{label}_{tb.replace('-', '_')}", build, tb)
                for label, build in (("line", line_partition), ("overlap", overlap_partition)) for tb in TIEBREAKS]


@pytest.mark.parametrize("case,build,tiebreak", GOLDEN_CASES, ids=[c[0] for c in GOLDEN_CASES])
def test_golden(case, build, tiebreak):
    src = export(build(), tiebreak=tiebreak)
    path = GOLDEN / f"{case}.py"
    if os.environ.get("EMPC_UPDATE_GOLDEN") == "1":
        GOLDEN.mkdir(parents=True, exist_ok=True)
        path.write_bytes(src)
    assert path.exists(), f"missing golden file {path}; run with EMPC_UPDATE_GOLDEN=1 to create it"
    assert src == path.read_bytes(), (f"generated source differs from {path}; if intended, regenerate with "
                                      f"EMPC_UPDATE_GOLDEN=1 and review the diff")


@pytest.mark.parametrize("tiebreak", TIEBREAKS)
def test_deterministic(tiebreak):
    for build in (line_partition, overlap_partition, square_partition):
        assert export(build(), tiebreak=tiebreak) == export(build(), tiebreak=tiebreak)
    P = random_partition(M=40)
    assert export(P, tiebreak=tiebreak) == export(P, tiebreak=tiebreak)


def test_data_is_exact(tmp_path):
    """Float literals round-trip: the module's arrays equal the partition's bit for bit."""
    P = random_partition(M=25, seed=3)
    mod = load(tmp_path, export(P), "rnd")
    assert np.array_equal(mod._H, np.vstack([r.H for r in P.regions]))
    assert np.array_equal(mod._h, np.concatenate([r.h for r in P.regions]))
    assert np.array_equal(mod._F, np.array([r.F for r in P.regions]))
    assert np.array_equal(mod._GAMMA, np.array([r.gamma for r in P.regions]))
    assert np.array_equal(mod._BETA, np.array([r.beta for r in P.regions]))
    assert not mod._H.flags.writeable


@pytest.mark.parametrize("search", SEARCHES)
@pytest.mark.parametrize("tiebreak", TIEBREAKS)
@pytest.mark.parametrize("build,n", [(line_partition, 800), (overlap_partition, 1500), (square_partition, 1500),
                                     (random_partition, 1200)])
def test_matches_reference(tmp_path, build, n, tiebreak, search):
    P = build()
    mod = load(tmp_path, export(P, tiebreak=tiebreak, search=search), P.name)
    assert mod.TIEBREAK == tiebreak and mod.N_REGIONS == P.n_regions and mod.TOL == 1e-8
    assert mod.SEARCH == search
    assert_matches(P, getattr(mod, P.name), tiebreak, samples(P, n, seed=11))


@pytest.mark.parametrize("tiebreak", TIEBREAKS)
def test_searches_agree(tmp_path, tiebreak):
    """Every search strategy returns the same array, bit for bit, at every sampled θ (NaN outside)."""
    P = random_partition(M=120, seed=4)
    fns = [getattr(load(tmp_path, export(P, tiebreak=tiebreak, search=s), P.name), P.name) for s in SEARCHES]
    for theta in samples(P, 600, seed=9):
        outs = [fn(theta) for fn in fns]
        for u in outs[1:]:
            np.testing.assert_array_equal(u, outs[0])


def test_default_search():
    src = export(overlap_partition()).decode()
    assert f"SEARCH = {DEFAULT_SEARCH!r}" in src and f"Search:     {DEFAULT_SEARCH}" in src
    assert export(overlap_partition()) == export(overlap_partition(), search=DEFAULT_SEARCH)


@pytest.mark.parametrize("search", SEARCHES)
@pytest.mark.parametrize("tiebreak", TIEBREAKS)
def test_tol_keyword(tmp_path, tiebreak, search):
    P = overlap_partition()
    fn = getattr(load(tmp_path, export(P, tiebreak=tiebreak, search=search), "overlap"), "overlap")
    for tol in (0.1, -1e-3):
        assert_matches(P, fn, tiebreak, samples(P, 300, seed=5), tol=tol)
    assert np.isnan(fn([0.0, 0.85])).all() and not np.isnan(fn([0.0, 0.85], tol=0.1)).any()


def test_obj_differs_from_first_region(tmp_path):
    P = overlap_partition()
    obj = load(tmp_path, export(P, tiebreak="obj"), "overlap").overlap
    first = load(tmp_path, export(P, tiebreak="first-region"), "overlap").overlap
    x = [0.25, 0.5]                                   # in both regions; J1 < J0
    np.testing.assert_array_equal(first(x), P.regions[0].law(np.array(x)))
    np.testing.assert_array_equal(obj(x), P.regions[1].law(np.array(x)))
    x = [-0.25, 0.5]                                  # in both regions; J0 < J1
    np.testing.assert_array_equal(obj(x), P.regions[0].law(np.array(x)))
    x = [0.0, 0.5]                                    # equal costs: the lower index wins
    np.testing.assert_array_equal(obj(x), P.regions[0].law(np.array(x)))
    assert np.isnan(obj([0.0, 0.9])).all() and np.isnan(first([0.0, 0.9])).all()   # the gap
    assert np.isnan(obj([5.0, 0.0])).all()


@pytest.mark.parametrize("search", SEARCHES)
@pytest.mark.parametrize("tiebreak", TIEBREAKS)
def test_input_forms(tmp_path, tiebreak, search):
    P = overlap_partition()
    fn = load(tmp_path, export(P, tiebreak=tiebreak, search=search), "overlap").overlap
    want = P.evaluate([0.25, -0.5], tiebreak)
    for x in ([0.25, -0.5], (0.25, -0.5), np.array([0.25, -0.5]), np.array([[0.25], [-0.5]]),
              np.array([[0.25, -0.5]]), [np.float32(0.25), -0.5], np.array([1, -2]) * np.array([0.25, 0.25])):
        u = fn(x)
        assert isinstance(u, np.ndarray) and u.dtype == np.float64 and u.shape == (2,)
        np.testing.assert_array_equal(u, want)
    u = fn([0.25, -0.5])
    u[:] = 99.0                                       # a new array: mutating it changes nothing
    np.testing.assert_array_equal(fn([0.25, -0.5]), want)
    for bad in ([0.25], [0.1, 0.2, 0.3], np.zeros((2, 2)), np.zeros((3, 1)), 0.5, [], np.zeros((1, 1, 2))):
        with pytest.raises(ValueError, match=r"overlap\(x\): expected 2 parameter"):
            fn(bad)
    line = load(tmp_path, export(line_partition(), tiebreak=tiebreak), "line").line
    np.testing.assert_array_equal(line(0.5), [-0.5])   # p = 1: a scalar is accepted too
    np.testing.assert_array_equal(line([0.5]), [-0.5])


def _module_ast(src: bytes):
    return ast.parse(src.decode("utf-8"))


@pytest.mark.parametrize("tiebreak", TIEBREAKS)
def test_generated_code_shape(tiebreak):
    P = square_partition()
    src = export(P, tiebreak=tiebreak)
    tree = _module_ast(src)
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            imported.add(node.module)
    assert imported <= {"numpy", "math"} and "numpy" in imported
    assert not [n for n in ast.walk(tree) if isinstance(n, (ast.Div, ast.FloorDiv, ast.Mod))]
    funcs = [n for n in tree.body if isinstance(n, ast.FunctionDef)]
    assert [f.name for f in funcs if not f.name.startswith("_")] == ["square"]
    doc = ast.get_docstring(tree)
    positions = [doc.index(f"x[{j}]  {name}") for j, name in enumerate(P.parameter_names)]
    assert positions == sorted(positions)
    for needle in ("up", "uq", "Tiebreak:   " + tiebreak, "Regions:    9", "square.yaml", SHA, "u = square("):
        assert needle in doc
    assert src.decode().startswith("# generated by empc ")
    assert "do not edit" in src.decode().splitlines()[0]


def test_reserved_names_cover_generated_globals():
    """Every global the generated code defines or reads is in RESERVED (so a problem name cannot shadow it)."""
    for tiebreak, search in itertools.product(TIEBREAKS, SEARCHES):
        tree = _module_ast(export(overlap_partition(), name="prob", tiebreak=tiebreak, search=search))
        local, loaded, stored = set(), set(), set()
        for f in [n for n in tree.body if isinstance(n, ast.FunctionDef)]:
            local |= {a.arg for a in f.args.args + f.args.kwonlyargs}
            local |= {n.id for n in ast.walk(f) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)}
        for node in tree.body:
            if isinstance(node, ast.Assign):
                stored |= {t.id for t in node.targets if isinstance(t, ast.Name)}
            elif isinstance(node, ast.FunctionDef):
                stored.add(node.name)
        loaded = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load)}
        assert (loaded - local) | stored <= RESERVED | {"prob", "__all__"}
    for name in RESERVED:
        with pytest.raises(ValueError, match="clashes"):
            export(overlap_partition(), name=name)


@pytest.mark.parametrize("name", ["", "1abc", "class", "a b", "drone-x", "import os", "__doc__", "\uff4e\uff50",
                                  "x;y", "caf\u00e9"])
def test_bad_problem_name(name):
    with pytest.raises(ValueError, match="python exporter"):
        export(overlap_partition(), name=name)


def test_bad_options():
    with pytest.raises(ValueError, match="tiebreak"):
        export(overlap_partition(), tiebreak="nearest")
    with pytest.raises(ValueError, match="tolerance"):
        export(overlap_partition(), tol=float("nan"))
    with pytest.raises(ValueError, match="search"):
        export(overlap_partition(), search="bisection")


def test_injection(tmp_path):
    sentinel = tmp_path / "PWNED"
    payload = f'os.system("echo pwned"); __import__("pathlib").Path({str(sentinel)!r}).touch()'
    names = (
        f'x"""; import os; {payload}  #',
        f"x'''; import os; {payload}  #",
        "\n",
        "a'b",
        f'\\"; {payload} #',
        f"\n{payload}\n",
        "}{%s%d\\x00\r\u2028",
        "@IMPORTS@",
    )
    inputs = (f'u"""\n{payload}\n"""', "b\\")
    units = {names[0]: f'm"""; {payload}', inputs[0]: "N\n" + payload}
    regions = tuple(region(np.eye(len(names))[[0]], [1.0], np.zeros((2, len(names))), [1.0, 2.0],
                           np.zeros((len(names),) * 2), np.zeros(len(names)), 0.0) for _ in range(2))
    P = Partition(name="evil", regions=regions, parameter_names=names, input_names=inputs,
                  theta_lb=-np.ones(len(names)), theta_ub=np.ones(len(names)), continuous=False,
                  metadata={"empc_version": f'0.1"""; {payload}', "source": f'../../"""{payload}.yaml',
                            "units": units})
    for tiebreak in TIEBREAKS:
        src = export(P, name="evil", tiebreak=tiebreak, sha=f'"""; {payload}')
        mod = load(tmp_path, src, "evil")
        assert not sentinel.exists()
        assert mod.PARAMETERS == names and mod.INPUTS == inputs
        assert mod.EMPC_VERSION == P.metadata["empc_version"] and mod.SOURCE_SHA256 == f'"""; {payload}'
        np.testing.assert_array_equal(mod.evil(np.zeros(len(names))), [1.0, 2.0])
        # Structure: only imports, assignments to known names, the two functions.
        tree = _module_ast(src)
        for node in tree.body[1:]:
            assert isinstance(node, (ast.Import, ast.Assign, ast.FunctionDef)), ast.dump(node)[:200]
            if isinstance(node, ast.Assign):
                assert all(isinstance(t, (ast.Name, ast.Attribute)) for t in node.targets)
        # User text reaches docstrings and comments only sanitised.
        for text in [ast.get_docstring(tree, clean=False)] + [
                ast.get_docstring(f, clean=False) for f in tree.body if isinstance(f, ast.FunctionDef)]:
            assert not set(text) & set('"\\;%$\r\x00\u2028'), text
        assert sanitize(names[0]).strip() in ast.get_docstring(tree, clean=False)
        for line in src.decode().splitlines():
            if line.lstrip().startswith("#"):
                assert re.fullmatch(r"[A-Za-z0-9_.\-/ #:{}@<=>()\[\]+,'\u2014]*", line), line


def test_sanitize():
    assert sanitize('a"b\nc\\d$e/f.g-h_i j') == "abcde/f.g-h_i j"
    assert sanitize("\u00e9\u2028\x00") == ""


def test_empty_and_rowless_regions(tmp_path):
    P = overlap_partition()
    empty = Partition(name="none", regions=(), parameter_names=("a", "b"), input_names=("u",),
                      theta_lb=-np.ones(2), theta_ub=np.ones(2))
    for tiebreak in TIEBREAKS:
        fn = load(tmp_path, export(empty, tiebreak=tiebreak), "none").none
        assert np.isnan(fn([0.0, 0.0])).all() and fn([0.0, 0.0]).shape == (1,)
    whole = Region(H=np.zeros((0, 2)), h=np.zeros(0), F=np.ones((2, 2)), g=np.zeros(2), gamma=np.eye(2) * 0.1,
                   alpha=np.zeros(2), beta=-0.1, K=np.zeros((1, 2)), k=np.zeros(1))
    Q = Partition(name="mixed", regions=(P.regions[0], whole, P.regions[1]), parameter_names=("a", "b"),
                  input_names=("u1", "u2"), theta_lb=-np.ones(2), theta_ub=np.ones(2))
    for tiebreak, search in itertools.product(TIEBREAKS, SEARCHES):
        fn = load(tmp_path, export(Q, tiebreak=tiebreak, search=search), "mixed").mixed
        assert_matches(Q, fn, tiebreak, samples(Q, 300, seed=2))


def test_render_export_through_core():
    """The core's render_export finds this plugin through its entry point and gets the same bytes."""
    api = pytest.importorskip("empc_cli.api")
    P = overlap_partition()
    files = api.render_export(P, "python", tiebreak="obj", tolerance=1e-8)
    assert set(files) == {"overlap.py"}
    assert files["overlap.py"] == export(P, sha="")


def test_no_sys_modules_leak():
    assert not [m for m in sys.modules if m.startswith("_empc_test_")]


def test_cli_search_option(workdir, cli):
    """``empc export --search S`` reaches the exporter (SEARCH = S); a bad value is a usage error (exit 2)."""
    P = overlap_partition()
    P.save(workdir / "out" / "overlap.partition.npz")
    for search in SEARCHES:
        res = cli("export", "out/overlap.partition.npz", "--search", search, "-q")
        assert res.exit_code == 0, res.stderr
        mod = load(workdir, (workdir / "out" / "overlap.py").read_bytes(), "overlap")
        assert mod.SEARCH == search
    assert cli("export", "out/overlap.partition.npz", "-q").exit_code == 0
    assert load(workdir, (workdir / "out" / "overlap.py").read_bytes(), "overlap").SEARCH == DEFAULT_SEARCH
    res = cli("export", "out/overlap.partition.npz", "--search", "bisection")
    assert res.exit_code == 2 and res.stderr.startswith("error: --search")
