"""Shared fixtures: a working directory with the shipped problems, an in-process CLI."""

import os
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"


@pytest.fixture
def workdir(tmp_path, monkeypatch):
    """A fresh directory holding copies of the shipped problems; cwd is set to it."""
    shutil.copytree(PROBLEMS, tmp_path / "problems")
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture
def cli():
    """``cli(*args)`` runs empc in-process and returns the click Result."""
    from empc_cli.cli import app

    runner = CliRunner()

    def run(*args):
        return runner.invoke(app, [str(a) for a in args], catch_exceptions=False)

    return run


def snapshot(directory: Path) -> dict:
    """{relative path: bytes} of every file under ``directory`` (empty if missing)."""
    if not directory.exists():
        return {}
    return {str(p.relative_to(directory)): p.read_bytes() for p in sorted(directory.rglob("*")) if p.is_file()}
