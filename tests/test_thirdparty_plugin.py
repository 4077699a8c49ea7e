"""A third-party plugin, installed the way a user would: tests/data/thirdparty/empc-json-exporter.

The test makes a throw-away virtual environment, pip-installs the example package into it
(offline: ``--no-index --no-deps --no-build-isolation``) and runs that environment's empc:
``empc plugins`` lists the ``json`` exporter, ``empc export --target json`` writes a JSON
file that holds exactly the partition's regions.

How the throw-away environment sees empc: ``python -m venv --system-site-packages`` run by
a virtualenv's python bases the new environment on the *base* interpreter, so it sees the
base's site-packages, not the virtualenv's, and an editable empc install there is not
visible. When that is so, a ``.pth`` file in the new environment adds the running
interpreter's site-packages (``site.addsitedir``, so the editable install's own ``.pth``
hook runs too); that brings empc, its dependencies, pip and setuptools, with no network.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "tests" / "data" / "thirdparty" / "empc-json-exporter"


def _env() -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PIP_", "PYTHON", "VIRTUAL_ENV"))}
    env.update(PIP_NO_INPUT="1", PIP_DISABLE_PIP_VERSION_CHECK="1", PIP_CONFIG_FILE=os.devnull,
               PYTHONNOUSERSITE="1", COLUMNS="200")
    return env


def _python(venv: Path) -> Path:
    return venv / ("Scripts/python.exe" if os.name == "nt" else "bin/python")


def _probe(python: Path):
    """Where the environment imports empc_cli from; None if it cannot import it, setuptools and pip."""
    # setuptools before pip: pip first makes setuptools 65's distutils hack fail (also outside any test)
    code = "import empc_cli, setuptools, pip; print(empc_cli.__file__)"
    res = subprocess.run([str(python), "-c", code], capture_output=True, text=True, env=_env(), timeout=120,
                         cwd=python.parent)  # not the checkout: its empc_cli/ would be found through the cwd
    return Path(res.stdout.strip()).resolve() if res.returncode == 0 else None


def _site_dirs() -> list:
    """site-packages directories of the interpreter running the tests."""
    dirs = []
    for key in ("purelib", "platlib"):
        d = sysconfig.get_paths()[key]
        if d not in dirs and Path(d).is_dir():
            dirs.append(d)
    return dirs


@pytest.fixture(scope="module")
def venv(tmp_path_factory):
    """A fresh virtual environment that sees this checkout's empc and has the example package installed."""
    root = tmp_path_factory.mktemp("thirdparty")
    env_dir = root / "venv"
    try:
        subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", "--without-pip", str(env_dir)],
                       check=True, capture_output=True, text=True, timeout=300)
    except (OSError, subprocess.SubprocessError) as exc:
        detail = getattr(exc, "stderr", "") or exc
        pytest.skip(f"cannot create a virtual environment with `{sys.executable} -m venv`: {detail}")
    python = _python(env_dir)
    expected = (ROOT / "empc_cli" / "__init__.py").resolve()
    found = _probe(python)
    if found != expected:
        site_packages = Path(subprocess.run(
            [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
            capture_output=True, text=True, check=True, env=_env()).stdout.strip())
        lines = [f"import site; site.addsitedir({d!r})" for d in _site_dirs()]
        (site_packages / "_empc_test_parent_site.pth").write_text("\n".join(lines) + "\n")
        found = _probe(python)
    assert found == expected, f"the new environment does not import this checkout's empc_cli (got {found})"

    src = root / "src" / PACKAGE.name  # a copy: the build writes build/ and *.egg-info next to the sources
    shutil.copytree(PACKAGE, src, ignore=shutil.ignore_patterns("build", "*.egg-info", "__pycache__"))
    if _can_build_wheels(python):
        target = src  # what a user does: pip builds the package with its setuptools backend
    else:
        target = _build_wheel(src, root / "dist")  # no offline wheel builder here: make the wheel by hand
    res = subprocess.run([str(python), "-m", "pip", "install", "--no-deps", "--no-build-isolation", "--no-index",
                          "-q", str(target)], capture_output=True, text=True, env=_env(), timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    return python


def _can_build_wheels(python: Path) -> bool:
    """Whether the environment's setuptools can build a wheel offline: it has bdist_wheel
    itself (setuptools >= 70.1) or the ``wheel`` package is there. Python 3.11's ensurepip
    gives setuptools 65 without ``wheel`` (CI's virtualenv), 3.12's no setuptools at all."""
    code = ("import importlib.util, setuptools\n"
            "ok = importlib.util.find_spec('setuptools.command.bdist_wheel') or importlib.util.find_spec('wheel')\n"
            "raise SystemExit(0 if ok else 1)")
    return subprocess.run([str(python), "-c", code], capture_output=True, env=_env(), timeout=120,
                          cwd=python.parent).returncode == 0


def _build_wheel(src: Path, dist: Path) -> Path:
    """A pure-Python wheel (PEP 427) of the example package, from its pyproject.toml: the
    module, METADATA, WHEEL, entry_points.txt and RECORD, the files setuptools would write."""
    import base64
    import hashlib
    import zipfile

    try:
        import tomllib
    except ImportError:  # Python 3.10
        from pip._vendor import tomli as tomllib

    meta = tomllib.loads((src / "pyproject.toml").read_text(encoding="utf-8"))
    project, modules = meta["project"], meta["tool"]["setuptools"]["py-modules"]
    name, version = project["name"], project["version"]
    stem = f"{name.replace('-', '_')}-{version}"
    info = f"{stem}.dist-info"
    files = {f"{m}.py": (src / f"{m}.py").read_bytes() for m in modules}
    lines = [f"Metadata-Version: 2.1", f"Name: {name}", f"Version: {version}",
             f"Summary: {project.get('description', '')}", f"Requires-Python: {project.get('requires-python', '')}"]
    lines += [f"Requires-Dist: {d}" for d in project.get("dependencies", [])]
    files[f"{info}/METADATA"] = ("\n".join(lines) + "\n").encode()
    files[f"{info}/WHEEL"] = b"Wheel-Version: 1.0\nGenerator: empc-tests\nRoot-Is-Purelib: true\nTag: py3-none-any\n"
    groups = project.get("entry-points", {})
    files[f"{info}/entry_points.txt"] = "".join(
        f"[{group}]\n" + "".join(f"{k} = {v}\n" for k, v in eps.items()) + "\n" for group, eps in groups.items()).encode()
    record = []
    for path, blob in files.items():
        digest = base64.urlsafe_b64encode(hashlib.sha256(blob).digest()).rstrip(b"=").decode()
        record.append(f"{path},sha256={digest},{len(blob)}")
    files[f"{info}/RECORD"] = ("\n".join(record + [f"{info}/RECORD,,"]) + "\n").encode()
    dist.mkdir(parents=True, exist_ok=True)
    wheel = dist / f"{stem}-py3-none-any.whl"
    with zipfile.ZipFile(wheel, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for path, blob in files.items():
            zf.writestr(path, blob)
    return wheel


def empc(python: Path, *args, cwd) -> subprocess.CompletedProcess:
    return subprocess.run([str(python), "-m", "empc_cli", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, env=_env(), timeout=300)


def test_example_package_is_listed_by_empc_plugins(venv, tmp_path):
    res = empc(venv, "plugins", "--json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    rows = {(r["kind"], r["name"]): r for r in json.loads(res.stdout)}
    row = rows[("exporter", "json")]
    assert row["status"] == "ok" and row["version"] == "1.0.0"
    assert row["source"] == "empc-json-exporter 1.0.0"
    assert row["capabilities"] == "targets: json; tiebreaks: first-region, obj"
    assert ("exporter", "python") in rows  # the first-party plugins are still there
    table = empc(venv, "plugins", cwd=tmp_path)
    assert table.returncode == 0 and "empc-json-exporter" in table.stdout, table.stdout


@pytest.fixture(scope="module")
def solved(venv, tmp_path_factory):
    """A working directory where the new environment's empc solved the double integrator."""
    work = tmp_path_factory.mktemp("json-export")
    shutil.copytree(ROOT / "problems", work / "problems")
    res = empc(venv, "solve", "problems/double_integrator.yaml", "-q", cwd=work)
    assert res.returncode == 0, res.stderr
    return work


def test_export_target_json_holds_the_partition(venv, solved):
    from empc_cli.partition import Partition

    tmp_path = solved
    res = empc(venv, "export", "problems/double_integrator.yaml", "--target", "json", "--json", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    path = tmp_path / "out" / "double_integrator.json"
    assert [Path(r["file"]).name for r in json.loads(res.stdout)] == ["double_integrator.json"]
    first = path.read_bytes()

    part = Partition.load(tmp_path / "out" / "double_integrator.partition.npz")
    doc = json.loads(first)
    assert (doc["format"], doc["format_version"], doc["name"]) == ("empc-json-partition", 1, "double_integrator")
    assert doc["parameters"] == list(part.parameter_names) and doc["inputs"] == list(part.input_names)
    assert doc["theta_lb"] == part.theta_lb.tolist() and doc["theta_ub"] == part.theta_ub.tolist()
    assert (doc["tiebreak"], doc["tolerance"]) == ("obj", 1e-8)
    assert doc["source_sha256"] == part.metadata["problem_sha256"]
    assert len(doc["regions"]) == part.n_regions > 1
    for r, region in zip(doc["regions"], part.regions):  # exact: JSON floats read back bit for bit
        for key in ("H", "h", "F", "g"):
            assert np.array_equal(np.array(r[key]).reshape(np.shape(getattr(region, key))), getattr(region, key)), key
        assert np.array_equal(r["cost"]["gamma"], region.gamma) and np.array_equal(r["cost"]["alpha"], region.alpha)
        assert r["cost"]["beta"] == region.beta

    # the documented rule (obj tiebreak) gives the partition's law
    rng = np.random.default_rng(0)
    for theta in rng.uniform(part.theta_lb, part.theta_ub, size=(200, part.n_theta)):
        inside = [r for r in doc["regions"]
                  if np.all(np.array(r["H"]).reshape(-1, part.n_theta) @ theta <= np.array(r["h"]) + doc["tolerance"])]
        expected = part.evaluate(theta)
        if not inside:
            assert np.isnan(expected).all()
            continue
        best = min(inside, key=lambda r: theta @ np.array(r["cost"]["gamma"]) @ theta
                   + np.array(r["cost"]["alpha"]) @ theta + r["cost"]["beta"])
        assert np.allclose(np.array(best["F"]) @ theta + np.array(best["g"]), expected, atol=1e-9)

    # deterministic: the same export again gives the same bytes
    res = empc(venv, "export", "problems/double_integrator.yaml", "--target", "json", "-q", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert path.read_bytes() == first


def test_plugin_errors_are_one_line(venv, solved):
    """The example raises empc_cli.errors.PluginError for an option it does not take: exit 2, one line."""
    before = sorted((p.name, p.read_bytes()) for p in (solved / "out").iterdir())
    res = empc(venv, "export", "problems/double_integrator.yaml", "--target", "json", "--search", "tree",
               cwd=solved)
    assert res.returncode == 2
    assert res.stderr.splitlines() == [
        "error: exporter 'json' takes no code-generation options (got search='tree'); drop --search / --float"]
    assert sorted((p.name, p.read_bytes()) for p in (solved / "out").iterdir()) == before
