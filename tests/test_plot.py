"""``empc plot`` and :mod:`empc_cli.plot`: slices of solved partitions as PNG/SVG images."""

import json
import shutil
import sys

import numpy as np
import pytest

from conftest import PROBLEMS, snapshot

pytest.importorskip("matplotlib")

SOLVED = ("double_integrator", "flappy", "drone")


@pytest.fixture(scope="module")
def partitions(tmp_path_factory):
    """The three problems solved once for the module: {name: partition file}."""
    from typer.testing import CliRunner

    from empc_cli.cli import app

    root = tmp_path_factory.mktemp("solved")
    shutil.copytree(PROBLEMS, root / "problems")
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(root)
        res = CliRunner().invoke(app, ["solve", *(f"problems/{n}.yaml" for n in SOLVED), "-q"],
                                 catch_exceptions=False)
    assert res.exit_code == 0, res.output
    return {n: root / "out" / f"{n}.partition.npz" for n in SOLVED}


@pytest.fixture
def solved(workdir, partitions):
    """``workdir`` with the solved partitions in out/ (fresh: the problem files are byte-identical copies)."""
    (workdir / "out").mkdir()
    for path in partitions.values():
        shutil.copy(path, workdir / "out" / path.name)
    return workdir


def plot_json(cli, *args):
    res = cli("plot", *args, "--json")
    assert res.exit_code == 0, res.output
    return json.loads(res.stdout)


# ------------------------------------------------------------ independent checks
def lp_slice_regions(partition, axes, fixed):
    """Regions whose slice has an inscribed disc of radius > 1e-7 (box scaled to the unit square), by LP.

    ``axes``: two parameter indices; ``fixed``: {index: value} for every other parameter.
    """
    from scipy.optimize import linprog

    lb, ub = np.asarray(partition.theta_lb), np.asarray(partition.theta_ub)
    i, j = axes
    others = sorted(fixed)
    theta_f = np.array([fixed[k] for k in others])
    w = ub[[i, j]] - lb[[i, j]]
    box = np.array([[-1, 0, 1], [0, -1, 1], [1, 0, 1], [0, 1, 1]], float)
    found = []
    for r, region in enumerate(partition.regions):
        H, h = np.asarray(region.H), np.asarray(region.h)
        A = H[:, [i, j]] * w
        b = h - H[:, others] @ theta_f - H[:, [i, j]] @ lb[[i, j]]
        A_ub = np.vstack([np.hstack([A, np.linalg.norm(A, axis=1)[:, None]]), box])
        b_ub = np.concatenate([b, [0, 0, 1, 1]])
        res = linprog([0, 0, -1], A_ub=A_ub, b_ub=b_ub, bounds=[(None, None), (None, None), (None, 1)],
                      method="highs")
        if res.status == 0 and -res.fun > 1e-7:
            found.append(r)
    return found


def axes_pixels(path, partition, axes=None, fixed=(), **kw):
    """RGB pixels inside each axes of the figure :func:`empc_cli.plot.draw` makes for these options."""
    from matplotlib.image import imread

    from empc_cli import plot

    fig, _ = plot.draw(partition, plot.parse_slice(partition, axes, fixed), **kw)
    fig.canvas.draw()
    img = imread(str(path))[..., :3]
    height = img.shape[0]
    assert img.shape[1] == int(fig.bbox.width) and height == int(fig.bbox.height)
    crops = []
    for ax in fig.axes:
        if ax.get_label() == "<colorbar>":
            continue
        bb = ax.get_window_extent()
        crop = img[int(height - bb.y1) + 2:int(height - bb.y0) - 2, int(bb.x0) + 2:int(bb.x1) - 2]
        crops.append(crop.reshape(-1, 3))
    return crops


def assert_nontrivial(pixels, min_colours=5, big=2):
    """At least ``min_colours`` distinct RGB values, ``big`` of them on ≥ 2% of the pixels each."""
    values, counts = np.unique(np.round(pixels * 255).astype(int), axis=0, return_counts=True)
    assert len(values) >= min_colours, len(values)
    assert np.count_nonzero(counts >= 0.02 * len(pixels)) >= big, sorted(counts)[-5:]


# ----------------------------------------------------------------------- images
def test_plot_help(cli):
    res = cli("plot", "--help")
    assert res.exit_code == 0 and "--slice" in res.output and "--axes" in res.output


def test_double_integrator_2d_default_output(solved, cli):
    from empc_cli.partition import Partition

    d = plot_json(cli, "problems/double_integrator.yaml")
    path = solved / "out" / "double_integrator.png"
    assert d["file"] == "out/double_integrator.png" and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert d["format"] == "png" and d["bytes"] == path.stat().st_size
    part = Partition.load(solved / "out" / "double_integrator.partition.npz")
    assert d["axes"] == ["x1", "x2"] and d["slice"] == {} and d["slice_defaulted"] == []
    assert d["regions"] == d["regions_drawn"] == part.n_regions == 15
    assert d["drawn_regions"] == lp_slice_regions(part, (0, 1), {})
    assert 1 < d["laws"] <= 15
    (pixels,) = axes_pixels(path, part)
    assert_nontrivial(pixels)


@pytest.mark.parametrize("color", ["law", "input"])
def test_flappy_slice_at_p_ref(solved, cli, color):
    from empc_cli.partition import Partition

    part = Partition.load(solved / "out" / "flappy.partition.npz")
    assert part.parameter_names == ("p", "v", "p_ref")
    d = plot_json(cli, "problems/flappy.yaml", "--slice", "p_ref=150", "--color", color,
                  "--output", f"out/flappy_{color}.png")
    assert d["axes"] == ["p", "v"] and d["slice"] == {"p_ref": 150.0} and d["slice_defaulted"] == []
    assert d["color"] == color and d["input"] == "u"
    expected = lp_slice_regions(part, (0, 1), {2: 150.0})
    assert d["drawn_regions"] == expected and d["regions_drawn"] == len(expected) > 0
    (pixels,) = axes_pixels(solved / "out" / f"flappy_{color}.png", part, None, ["p_ref=150"], color=color)
    assert_nontrivial(pixels)


def test_flappy_unspecified_parameter_defaults_to_midpoint(solved, cli):
    from empc_cli.partition import Partition

    part = Partition.load(solved / "out" / "flappy.partition.npz")
    d = plot_json(cli, "problems/flappy.yaml", "--axes", "v,p")
    assert d["axes"] == ["v", "p"] and d["slice"] == {"p_ref": 200.5} and d["slice_defaulted"] == ["p_ref"]
    assert d["drawn_regions"] == lp_slice_regions(part, (1, 0), {2: 200.5})
    assert (solved / "out" / "flappy.png").exists()


def test_flappy_title_says_midpoint(solved):
    from empc_cli import plot
    from empc_cli.partition import Partition

    part = Partition.load(solved / "out" / "flappy.partition.npz")
    fig, _ = plot.draw(part, plot.parse_slice(part))
    title = fig._suptitle.get_text()
    assert "flappy" in title and "270" in title and "p_ref = 200.5 px (box midpoint)" in title
    ax = fig.axes[0]
    assert ax.get_xlabel() == "p [px]" and ax.get_ylabel() == "v [px/frame]"


def test_drone_slice_input_colour_and_cost(solved, cli):
    from empc_cli.partition import Partition

    part = Partition.load(solved / "out" / "drone.partition.npz")
    assert part.n_theta == 5
    args = ["--axes", "psi,u_prev", "--slice", "psi_ref=0.5", "--slice", "psi_dot_ref=pi/20"]
    d = plot_json(cli, "problems/drone.yaml", *args, "--color", "input", "--cost", "--grid", "80",
                  "--output", "out/drone_slice.png")
    assert d["axes"] == ["psi", "u_prev"] and d["cost"] is True
    assert d["slice"] == {"psi_dot": 0.0, "psi_dot_ref": pytest.approx(np.pi / 20), "psi_ref": 0.5}
    assert d["slice_defaulted"] == ["psi_dot"]
    expected = lp_slice_regions(part, (1, 2), {0: 0.0, 3: np.pi / 20, 4: 0.5})
    assert d["drawn_regions"] == expected and 1 < len(expected) < part.n_regions
    regions_panel, cost_panel = axes_pixels(solved / "out" / "drone_slice.png", part, "psi,u_prev",
                                            ["psi_ref=0.5", "psi_dot_ref=pi/20"], color="input", cost=True, grid=80)
    assert_nontrivial(regions_panel)
    assert_nontrivial(cost_panel, min_colours=50, big=1)  # a smooth J* over a band; grey (infeasible) elsewhere


def test_drone_default_slice_law_colours(solved, cli):
    from empc_cli.partition import Partition

    part = Partition.load(solved / "out" / "drone.partition.npz")
    d = plot_json(cli, "problems/drone.yaml")
    assert d["axes"] == ["psi_dot", "psi"] and d["slice_defaulted"] == ["u_prev", "psi_dot_ref", "psi_ref"]
    assert d["drawn_regions"] == lp_slice_regions(part, (0, 1), {2: 0.0, 3: 0.0, 4: 0.0})
    (pixels,) = axes_pixels(solved / "out" / "drone.png", part)
    assert_nontrivial(pixels)


def test_partition_file_argument(solved, cli):
    d = plot_json(cli, "out/double_integrator.partition.npz", "--output", "out/di.png", "-q")
    assert d["regions_drawn"] == 15 and (solved / "out" / "di.png").exists()


def test_png_is_deterministic(solved, cli):
    args = ["problems/flappy.yaml", "--cost", "--grid", "60", "-q"]
    assert cli("plot", *args, "--output", "out/a.png").exit_code == 0
    assert cli("plot", *args, "--output", "out/b.png").exit_code == 0
    a = (solved / "out" / "a.png").read_bytes()
    assert a == (solved / "out" / "b.png").read_bytes()
    assert b"matplotlib" not in a.lower() and b"Software" not in a


def test_svg_output(solved, cli):
    args = ["problems/drone.yaml", "--cost", "--grid", "50", "--color", "input", "-q"]
    assert cli("plot", *args, "--output", "out/a.svg").exit_code == 0
    assert cli("plot", *args, "--output", "out/b.SVG").exit_code == 0
    a = (solved / "out" / "a.svg").read_bytes()
    assert a == (solved / "out" / "b.SVG").read_bytes()
    assert a.startswith(b"<?xml") and b"<svg" in a and b"<dc:date>" not in a and b"Matplotlib v" not in a
    assert a.count(b"<path") > 30


def test_quiet_and_human_output(solved, cli):
    res = cli("plot", "problems/double_integrator.yaml", "-q")
    assert res.exit_code == 0 and res.stdout == "" and res.stderr == ""
    res = cli("plot", "problems/double_integrator.yaml")
    assert res.exit_code == 0 and "15 of 15 regions" in res.stderr and "out/double_integrator.png" in res.stderr


# ----------------------------------------------------------------------- errors
FLAPPY_NAMES = "p, v, p_ref"


@pytest.mark.parametrize("args, needle", [
    (["--slice", "q=1"], "--slice"),
    (["--slice", "p_ref=abc"], "not a number"),
    (["--slice", "p_ref"], "NAME=VALUE"),
    (["--slice", "p=10"], "on an axis"),
    (["--slice", "p_ref=1000"], "outside the parameter box"),
    (["--slice", "p_ref=inf"], "finite"),
    (["--slice", "p_ref=150", "--slice", "p_ref=160"], "twice"),
    (["--axes", "p"], "--axes"),
    (["--axes", "p,w"], "unknown parameter 'w'"),
    (["--axes", "p,p"], "different"),
    (["--axes", "p,v,p_ref"], "--axes"),
])
def test_bad_slice_or_axes(solved, cli, args, needle):
    before = snapshot(solved / "out")
    res = cli("plot", "problems/flappy.yaml", *args)
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], lines
    assert ("--slice" in lines[0] or "--axes" in lines[0])
    assert FLAPPY_NAMES in lines[0]
    assert snapshot(solved / "out") == before


@pytest.mark.parametrize("args, needle", [
    (["--output", "out/flappy.jpg"], "--output: the file must end in .png or .svg"),
    (["--output", "out/flappy"], "--output"),
    (["--color", "rainbow"], "--color"),
    (["--input", "w"], "--input: unknown input 'w'"),
    (["--grid", "3", "--cost"], "--grid"),
])
def test_bad_options(solved, cli, args, needle):
    before = snapshot(solved / "out")
    res = cli("plot", "problems/flappy.yaml", *args)
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], lines
    assert snapshot(solved / "out") == before


def test_nothing_solved_is_usage_error(workdir, cli):
    res = cli("plot", "problems/double_integrator.yaml")
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "empc solve" in lines[0], lines
    assert not (workdir / "out").exists()


def test_stale_partition_is_usage_error(solved, cli):
    prob = solved / "problems" / "double_integrator.yaml"
    prob.write_text(prob.read_text() + "\n# an edit changes the hash\n")
    before = snapshot(solved / "out")
    res = cli("plot", str(prob))
    assert res.exit_code == 2 and "stale" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert snapshot(solved / "out") == before


def test_missing_matplotlib(solved, cli, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    before = snapshot(solved / "out")
    res = cli("plot", "problems/double_integrator.yaml")
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert lines == ["error: plotting needs matplotlib: pip install 'empc[plot]'"]
    assert snapshot(solved / "out") == before


def test_failed_render_writes_nothing(solved, cli, monkeypatch):
    from empc_cli import plot

    def broken(*args, **kw):
        raise RuntimeError("boom")

    monkeypatch.setattr(plot, "figure_bytes", broken)
    before = snapshot(solved / "out")
    res = cli("plot", "problems/double_integrator.yaml")
    assert res.exit_code == 2 and "boom" in res.stderr
    assert snapshot(solved / "out") == before


# ---------------------------------------------------------------------- library
def test_clip_unit_square():
    from empc_cli.plot import _shoelace, clip_unit_square

    assert clip_unit_square(np.zeros((0, 2)), np.zeros(0)).shape == (4, 2)
    tri = clip_unit_square(np.array([[1.0, 1.0]]) / np.sqrt(2), np.array([1.0]) / np.sqrt(2))  # x + y <= 1
    area, centroid = _shoelace(tri)
    assert area == pytest.approx(0.5) and centroid == pytest.approx([1 / 3, 1 / 3])
    assert clip_unit_square(np.array([[1.0, 0.0]]), np.array([-0.1])) is None  # x <= -0.1
    line = clip_unit_square(np.array([[1.0, 0.0], [-1.0, 0.0]]), np.array([0.5, -0.5]))  # x = 0.5
    assert line is None or abs(_shoelace(line)[0]) < 1e-12


def test_law_ids_tolerance():
    from empc_cli.partition import Partition, Region
    from empc_cli.plot import law_ids

    def region(F, g):
        z = np.zeros((2, 2))
        return Region(H=np.zeros((0, 2)), h=np.zeros(0), F=np.array([F], float), g=np.array([g], float),
                      gamma=z, alpha=np.zeros(2), beta=0.0, K=np.zeros((1, 2)), k=np.zeros(1))

    part = Partition(name="t", regions=(region([1, 2], 0), region([1, 2 + 1e-10], 0), region([1, 2], 1e-6),
                                        region([1, 2], 0)),
                     parameter_names=("a", "b"), input_names=("u",), theta_lb=np.zeros(2), theta_ub=np.ones(2))
    assert law_ids(part, range(4)) == [0, 0, 1, 0]
    assert law_ids(part, [2, 0]) == [0, 1]


# ------------------------------------------------------------ closed-loop traces
def _distinct_colours(png) -> int:
    from matplotlib.image import imread

    img = imread(png)[..., :3]
    return len(np.unique((img.reshape(-1, 3) * 255).astype(np.uint8), axis=0))


def test_drone_trace_roundtrip(solved, cli):
    """simulate --trace writes the run's series; plot --trace draws them, deterministically."""
    assert cli("export", "problems/drone.yaml", "--search", "vectorized", "-q").exit_code == 0
    res = cli("simulate", "problems/drone.yaml", "--duration", "3", "--trace", "out/drone_trace.json", "--json")
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)["trace"] == "out/drone_trace.json"
    data = json.loads((solved / "out" / "drone_trace.json").read_text())
    labels = [s["label"] for s in data["series"]]
    assert labels == ["psi [rad]", "psi_ref [rad]", "psi_dot [rad/s]", "psi_dot_ref [rad/s]", "u"]
    n = len(data["x"]["values"])
    assert n > 100 and all(len(s["values"]) == n for s in data["series"])
    t = np.asarray(data["x"]["values"])
    assert np.all(np.diff(t) > 0.014) and np.all(np.diff(t) < 0.028)   # the 15-27 ms control period
    summary = plot_json(cli, "--trace", "out/drone_trace.json")
    assert summary["file"] == "out/drone_trace.png" and summary["panels"] == 3 and summary["points"] == n
    png = solved / "out" / "drone_trace.png"
    assert _distinct_colours(png) > 20
    first = png.read_bytes()
    plot_json(cli, "--trace", "out/drone_trace.json")
    assert png.read_bytes() == first
    svg = plot_json(cli, "--trace", "out/drone_trace.json", "--output", "out/t.svg")
    assert svg["format"] == "svg" and (solved / "out" / "t.svg").read_bytes().lstrip().startswith(b"<?xml")


def test_flappy_trace(solved, cli):
    assert cli("export", "problems/flappy.yaml", "-q").exit_code == 0
    res = cli("simulate", "problems/flappy.yaml", "--games", "2", "--max-pipes", "3", "--trace", "out/f.json", "-q")
    assert res.exit_code == 0, res.output
    data = json.loads((solved / "out" / "f.json").read_text())
    p = dict((s["label"].split(":")[0], np.asarray(s["values"])) for s in data["series"])
    frames = np.asarray(data["x"]["values"])
    assert frames[0] == 0 and np.array_equal(frames, np.arange(frames.size))   # the first game only
    assert set(np.unique(p["flap"])) <= {0.0, 1.0} and p["flap"].sum() > 0
    assert np.all(np.abs(np.diff(p["p"])) <= 10)                              # at most 10 px per frame
    assert plot_json(cli, "--trace", "out/f.json")["panels"] == 3


@pytest.mark.parametrize("content, field", [
    (b"\xff\xfe", "not a trace file"),
    (b"[1, 2]", "(top level)"),
    (b'{"x": {"values": [0, 1]}, "series": []}', "series"),
    (b'{"x": {"values": [0, 1]}, "series": [{"values": [1]}]}', "series[0].values"),
    (b'{"x": {"values": [0, "a"]}, "series": [{"values": [1, 2]}]}', "x.values"),
    (b'{"x": {"values": [0, 1]}, "series": [{"values": [1, 2], "panel": -1}]}', "series[0].panel"),
])
def test_bad_trace_file(workdir, cli, content, field):
    (workdir / "bad.json").write_bytes(content)
    before = snapshot(workdir)
    res = cli("plot", "--trace", "bad.json")
    assert res.exit_code == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: bad.json: ") and field in lines[0], res.stderr
    assert snapshot(workdir) == before


def test_trace_usage_errors(solved, cli):
    before = snapshot(solved)
    for args, what in ((("plot", "problems/flappy.yaml", "--trace", "x.json"), "give no PROBLEM"),
                       (("plot",), "PROBLEM"),
                       (("simulate", "problems/flappy.yaml", "--trace", "x.csv"), "--trace"),
                       (("plot", "--trace", "missing.json"), "no such trace file")):
        res = cli(*args)
        assert res.exit_code == 2 and what in res.stderr and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert snapshot(solved) == before
