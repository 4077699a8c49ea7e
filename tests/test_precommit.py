"""pre-commit integration: the hook manifest, ``empc check-export`` and a real ``git commit`` refused on a stale export.

The git test uses ``repo: local`` hooks built from ``.pre-commit-hooks.yaml``
(entry pointed at this venv's ``empc``, ``language: system``): pre-commit would
clone a remote hook repository at a committed ``rev`` and pip-install it, which
would test the last commit rather than this working tree, and need the network.
The manifest itself is checked with pre-commit's own validator.
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from conftest import snapshot

ROOT = Path(__file__).resolve().parents[1]
MANIFEST = ROOT / ".pre-commit-hooks.yaml"
EMPC = Path(sys.executable).parent / "empc"
NOT_A_PROBLEM = "repos: []\nsettings: {model: none}\n"


def _manifest():
    clientlib = pytest.importorskip("pre_commit.clientlib")
    return {hook["id"]: hook for hook in clientlib.load_manifest(str(MANIFEST))}


def test_manifest_is_valid_and_its_entries_are_commands(cli):
    hooks = _manifest()
    assert set(hooks) == {"empc-export-check", "empc-verify"}
    for hook in hooks.values():
        assert hook["language"] == "python" and hook["pass_filenames"]
        assert hook["files"] == r"\.ya?ml$"
        argv = hook["entry"].split()
        assert argv[0] == "empc" and "--skip-non-problems" in argv
        res = cli(*argv[1:], "--help")  # the entry's subcommand and options exist
        assert res.exit_code == 0, res.output
    assert hooks["empc-verify"]["entry"].split()[1:4] == ["verify", "--samples", "200"]
    assert hooks["empc-export-check"]["entry"].split()[1] == "check-export"


def test_check_export_missing_fresh_stale(workdir, cli):
    prob = "problems/double_integrator.yaml"
    res = cli("check-export", prob)
    assert res.exit_code == 1 and "missing out/double_integrator.py" in res.stderr
    assert not (workdir / "out").exists()  # nothing written, not even the partition

    assert cli("export", prob, "-q").exit_code == 0
    before = snapshot(workdir / "out")
    res = cli("check-export", prob)
    assert res.exit_code == 0, res.output
    assert snapshot(workdir / "out") == before

    module = workdir / "out" / "double_integrator.py"
    module.write_bytes(module.read_bytes() + b"# hand edit\n")
    res = cli("check-export", prob, "--quiet")
    assert res.exit_code == 1
    assert "would regenerate out/double_integrator.py" in res.stderr

    assert cli("export", prob, "-q").exit_code == 0
    path = workdir / prob
    path.write_text(path.read_text().replace("inputs: {weight: 1}", "inputs: {weight: 2}"))
    res = cli("check-export", prob, "--json")
    assert res.exit_code == 1
    (row,) = json.loads(res.stdout)
    assert row["status"] == "stale" and not row["solved"]  # the hash differs: no solve needed
    assert "would regenerate out/double_integrator.py" in res.stderr


def test_check_export_uses_the_recorded_options_and_solves_in_memory(workdir, cli):
    prob = "problems/double_integrator.yaml"
    assert cli("export", prob, "--tiebreak", "first-region", "--search", "sequential", "--tol", "1e-6",
               "-q").exit_code == 0
    res = cli("check-export", prob, "--json")
    assert res.exit_code == 0, res.output
    (row,) = json.loads(res.stdout)
    assert row["options"] == {"tiebreak": "first-region", "tol": 1e-6, "search": "sequential"}

    partition = workdir / "out" / "double_integrator.partition.npz"
    partition.unlink()  # a fresh clone: only the generated module is committed
    res = cli("check-export", prob, "--json")
    assert res.exit_code == 0, res.output
    assert json.loads(res.stdout)[0]["solved"]
    assert not partition.exists()


def test_non_problem_yaml_is_skipped_only_when_asked(workdir, cli):
    other = workdir / "config.yaml"
    other.write_text(NOT_A_PROBLEM)
    for cmd in (("check-export",), ("verify", "--samples", "5")):
        res = cli(*cmd, "--skip-non-problems", other)
        assert res.exit_code == 0, res.output
        assert "skipped" in res.stderr and "not an empc problem" in res.stderr
        assert cli(*cmd, other).exit_code == 2  # without the flag: bad input, as before


def test_hooks_start_without_heavy_imports():
    code = ("import sys, empc_cli.cli, empc_cli.commands.check_export, empc_cli.commands.schema; "
            "print(sorted(m for m in ('scipy', 'cvxpy', 'pyomo', 'highspy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def _git(repo, *args, env, check=True):
    res = subprocess.run(["git", *args], cwd=repo, env=env, capture_output=True, text=True)
    if check and res.returncode != 0:
        raise AssertionError(f"git {' '.join(args)} failed:\n{res.stdout}\n{res.stderr}")
    return res


@pytest.mark.skipif(shutil.which("git") is None, reason="git is not installed")
def test_git_commit_refused_until_exported(tmp_path):
    hooks = _manifest()
    if not EMPC.exists():
        pytest.skip(f"no empc script next to {sys.executable} (install the package: pip install -e '.[test]')")
    repo = tmp_path / "controller"
    (repo / "problems").mkdir(parents=True)
    shutil.copy(ROOT / "problems" / "double_integrator.yaml", repo / "problems")
    (repo / "config.yaml").write_text(NOT_A_PROBLEM)  # another YAML file the hook must ignore
    (repo / ".gitignore").write_text("out/*.partition.npz\n")
    hook = dict(hooks["empc-export-check"])
    local = {k: hook[k] for k in ("id", "name", "files")}
    local.update(entry=hook["entry"].replace("empc", str(EMPC), 1), language="system")
    (repo / ".pre-commit-config.yaml").write_text(yaml.safe_dump({"repos": [{"repo": "local", "hooks": [local]}]}))

    env = {k: v for k, v in os.environ.items() if not k.startswith("GIT_")}
    env.update(PRE_COMMIT_HOME=str(tmp_path / "pre-commit-home"), HOME=str(tmp_path),
               GIT_AUTHOR_NAME="t", GIT_AUTHOR_EMAIL="t@example.org",
               GIT_COMMITTER_NAME="t", GIT_COMMITTER_EMAIL="t@example.org", GIT_CONFIG_NOSYSTEM="1")
    _git(repo, "init", "-q", env=env)
    _git(repo, "config", "commit.gpgsign", "false", env=env)
    subprocess.run([str(EMPC), "export", "problems/double_integrator.yaml", "-q"], cwd=repo, env=env, check=True)
    subprocess.run([sys.executable, "-m", "pre_commit", "install"], cwd=repo, env=env, check=True,
                   capture_output=True)
    _git(repo, "add", "-A", env=env)
    _git(repo, "commit", "-q", "-m", "controller", env=env)  # the hook runs and passes

    prob = repo / "problems" / "double_integrator.yaml"
    prob.write_text(prob.read_text().replace("inputs: {weight: 1}", "inputs: {weight: 2}"))
    _git(repo, "add", "problems", "config.yaml", env=env)
    refused = _git(repo, "commit", "-m", "heavier input weight", env=env, check=False)
    assert refused.returncode != 0
    assert "would regenerate out/double_integrator.py" in refused.stdout + refused.stderr
    assert _git(repo, "rev-list", "--count", "HEAD", env=env).stdout.strip() == "1"

    subprocess.run([str(EMPC), "export", "problems/double_integrator.yaml", "-q"], cwd=repo, env=env, check=True)
    _git(repo, "add", "-A", env=env)
    _git(repo, "commit", "-q", "-m", "heavier input weight", env=env)
    assert _git(repo, "rev-list", "--count", "HEAD", env=env).stdout.strip() == "2"

    # a fresh clone has no partition: the hook solves in memory and still finds the export current
    for p in (repo / "out").glob("*.partition.npz"):
        p.unlink()
    res = subprocess.run([sys.executable, "-m", "pre_commit", "run", "--all-files"], cwd=repo, env=env,
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stdout + res.stderr
    assert _git(repo, "status", "--porcelain", env=env).stdout == ""


@pytest.mark.parametrize("text,expected", [
    ("model: {A: 1}\nhorizon: 3\n'parameters':\n  x: [1, 2]\n", True),
    ("model:\n  A: [[1]\nhorizon: 3\nparameters: {}\n", True),  # a syntax error is still a problem (the loader says why)
    ("{model: 1, horizon: 2, parameters: {}}\n", True),  # flow style
    ("x:\n  model: 1\n  horizon: 1\nparameters: 2\n", False),  # nested keys do not count
    ("repos:\n- repo: local\n", False),
    ("", False),
    ("{model: [\n", False),
])
def test_looks_like_problem(tmp_path, text, expected):
    from empc_cli.yamlsource import looks_like_problem

    path = tmp_path / "f.yaml"
    path.write_text(text)
    assert looks_like_problem(path) is expected
    assert looks_like_problem(tmp_path / "absent.yaml")  # unreadable: let the loader report it
