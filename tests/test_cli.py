"""The CLI end to end, in-process: solve → export → verify, info, plugins, errors."""

import json
from pathlib import Path

import numpy as np
import pytest

from conftest import snapshot


def test_help_everywhere(cli):
    for cmd in ([], ["solve"], ["export"], ["verify"], ["plugins"], ["info"], ["simulate"],
                ["check-export"], ["schema"], ["plot"]):
        res = cli(*cmd, "--help")
        assert res.exit_code == 0, res.output
        assert "Usage" in res.output


def test_plugins_lists_kinds(cli):
    res = cli("plugins", "--json")
    assert res.exit_code == 0
    rows = json.loads(res.stdout)
    got = {(r["kind"], r["name"]) for r in rows}
    assert {("backend", "mpqp"), ("exporter", "python"), ("solver", "cvxpy")} <= got
    assert all(r["status"] == "ok" for r in rows)


def test_double_integrator_pipeline(workdir, cli):
    res = cli("solve", "problems/double_integrator.yaml", "--quiet")
    assert res.exit_code == 0, res.output
    part = workdir / "out" / "double_integrator.partition.npz"
    assert part.exists()
    info = cli("info", "problems/double_integrator.yaml", "--json")
    assert info.exit_code == 0, info.output
    d = json.loads(info.stdout)
    assert d["regions"] == 15 and d["backend"] == "mpqp"
    assert [p["name"] for p in d["parameters"]] == ["x1", "x2"]

    res = cli("export", "--tiebreak", "obj", "--quiet")
    assert res.exit_code == 0, res.output
    module = workdir / "out" / "double_integrator.py"
    first = module.read_bytes()
    assert cli("export", "problems/double_integrator.yaml", "--quiet").exit_code == 0
    assert module.read_bytes() == first  # deterministic

    res = cli("verify", "problems/double_integrator.yaml", "--samples", "400", "--json")
    assert res.exit_code == 0, res.output
    (rep,) = json.loads(res.stdout)
    assert rep["ok"] and rep["mismatches"] == 0 and rep["module_checked"]
    assert rep["feasible"] > 0 and rep["infeasible"] > 0


def test_stale_export_fails_verify(workdir, cli):
    assert cli("solve", "problems/double_integrator.yaml", "-q").exit_code == 0
    assert cli("export", "-q").exit_code == 0
    prob = workdir / "problems" / "double_integrator.yaml"
    prob.write_text(prob.read_text() + "\n# a harmless edit changes the hash\n")
    res = cli("verify", str(prob), "--samples", "50")
    assert res.exit_code == 1
    assert "stale" in res.stderr
    # export re-solves the stale partition and refreshes the module; verify passes again
    assert cli("export", str(prob), "-q").exit_code == 0
    assert cli("verify", str(prob), "--samples", "50", "-q").exit_code == 0


def test_missing_export_fails_verify(workdir, cli):
    assert cli("solve", "problems/double_integrator.yaml", "-q").exit_code == 0
    res = cli("verify", "problems/double_integrator.yaml", "--samples", "20")
    assert res.exit_code == 1
    assert "no exported evaluator" in res.stderr


def test_verify_without_partition_is_usage_error(workdir, cli):
    res = cli("verify", "problems/double_integrator.yaml")
    assert res.exit_code == 2
    assert "empc solve" in res.stderr


def test_export_with_nothing_solved(workdir, cli):
    res = cli("export")
    assert res.exit_code == 2
    assert res.stderr.startswith("error: ")


def test_bad_tiebreak(workdir, cli):
    res = cli("export", "--tiebreak", "median")
    assert res.exit_code == 2


def test_bad_problem_leaves_out_untouched(workdir, cli):
    assert cli("solve", "problems/double_integrator.yaml", "-q").exit_code == 0
    before = snapshot(workdir / "out")
    bad = workdir / "bad.yaml"
    bad.write_text((workdir / "problems" / "double_integrator.yaml").read_text().replace("horizon:", "horizn:"))
    for cmd in (["solve", bad], ["solve", "problems/double_integrator.yaml", bad], ["export", bad], ["verify", bad], ["info", bad]):
        res = cli(*cmd)
        assert res.exit_code == 2, (cmd, res.output)
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and "bad.yaml" in lines[0], lines
        assert "Traceback" not in res.output
    assert snapshot(workdir / "out") == before


def test_corrupt_partition_is_clear(workdir, cli):
    (workdir / "out").mkdir()
    (workdir / "out" / "junk.partition.npz").write_bytes(b"garbage")
    res = cli("info", "out/junk.partition.npz")
    assert res.exit_code == 2 and "corrupt or truncated" in res.stderr
    res = cli("export")
    assert res.exit_code == 2 and not (workdir / "out" / "junk.py").exists()


@pytest.mark.parametrize("tiebreak", ["obj", "first-region"])
def test_drone_pipeline(workdir, cli, tiebreak):
    assert cli("solve", "problems/drone.yaml", "-q").exit_code == 0
    assert cli("export", "--tiebreak", tiebreak, "-q").exit_code == 0
    res = cli("verify", "problems/drone.yaml", "--samples", "300", "--json")
    assert res.exit_code == 0, res.output
    (rep,) = json.loads(res.stdout)
    assert rep["ok"] and rep["tiebreak"] == tiebreak


def test_generated_module_standalone(workdir, cli):
    """out/double_integrator.py imported alone: documented constants, NaN outside, list/tuple/array input."""
    import subprocess
    import sys

    assert cli("solve", "problems/double_integrator.yaml", "-q").exit_code == 0
    assert cli("export", "-q").exit_code == 0
    code = (
        "import sys; sys.path.insert(0, 'out'); import double_integrator as m, numpy as np\n"
        "assert m.PARAMETERS == ('x1', 'x2') and m.INPUTS == ('u',)\n"
        "u = m.double_integrator([0.5, -0.2]); assert u.shape == (1,)\n"
        "assert np.array_equal(u, m.double_integrator((0.5, -0.2)))\n"
        "assert np.array_equal(u, m.double_integrator(np.array([[0.5], [-0.2]])))\n"
        "assert np.isnan(m.double_integrator([5.0, 5.0])).all()\n"
        "mods = [k for k in sys.modules if k.split('.')[0] in ('empc_cli', 'cvxpy', 'scipy')]\n"
        "assert not mods, mods\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=workdir)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"


BAD = sorted((Path(__file__).parent / "data" / "bad").glob("*.yaml"))


@pytest.mark.parametrize("bad", BAD, ids=[p.stem for p in BAD])
def test_every_malformed_file_exits_2_in_one_line(workdir, cli, bad):
    """Each malformed problem: exit 2, one line naming file and field, no traceback, out/ untouched."""
    expect = bad.read_text(encoding="utf-8", errors="replace").splitlines()[0]
    field = expect.split("expect:", 1)[1].strip().split(":")[0] if "expect:" in expect else ""
    res = cli("solve", bad)
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, lines
    assert lines[0].startswith("error: ") and bad.name in lines[0]
    if field:
        assert field in lines[0], (field, lines[0])
    assert "Traceback" not in res.output
    assert not (workdir / "out").exists()


def test_flappy_pipeline(workdir, cli):
    """Hybrid: enum backend, obj tiebreak, verified against the pyomo MILP solver."""
    res = cli("solve", "problems/flappy.yaml", "--json")
    assert res.exit_code == 0, res.output
    (row,) = json.loads(res.stdout)
    assert row["backend"] == "enum" and row["regions"] > 0
    assert cli("export", "problems/flappy.yaml", "--tiebreak", "obj", "-q").exit_code == 0
    res = cli("verify", "problems/flappy.yaml", "--samples", "150", "--json")
    assert res.exit_code == 0, res.output
    (rep,) = json.loads(res.stdout)
    assert rep["ok"] and rep["solver"] == "pyomo" and rep["feasible"] == 150
    info = json.loads(cli("info", "problems/flappy.yaml", "--json").stdout)
    assert info["continuous"] is False


def test_version(cli):
    from empc_cli import __version__

    res = cli("--version")
    assert res.exit_code == 0 and res.stdout.strip() == f"empc {__version__}"
