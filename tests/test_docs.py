"""The README documents every plugin kind, entry-point group and Protocol method, and its quick start."""

import inspect
import re
from pathlib import Path

from empc_cli import plugin_api
from empc_cli.registry import PROTOCOLS

README = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")


def protocol_methods(proto):
    return [n for n, v in vars(proto).items() if inspect.isfunction(v) and not n.startswith("_")]


def test_every_plugin_group_is_documented():
    for kind, group in plugin_api.GROUPS.items():
        assert f"`{group}`" in README, f"entry-point group {group} is not in README.md"
        assert re.search(rf"^\| {kind} \|", README, re.M), f"plugin kind {kind} has no row in README.md"


def test_every_protocol_method_is_documented():
    for kind, proto in PROTOCOLS.items():
        assert f"`{proto.__name__}`" in README, f"Protocol {proto.__name__} is not in README.md"
        for method in protocol_methods(proto):
            assert f"`{method}(" in README, f"{proto.__name__}.{method} is not documented in README.md"
            assert inspect.getdoc(getattr(proto, method)), f"{proto.__name__}.{method} has no docstring"


def test_quick_start_is_two_commands_and_matches_ci():
    block = README.split("## Quick start", 1)[1].split("## ", 1)[0]
    commands = re.findall(r"```sh\n(.*?)\n```", block, re.S)
    assert len(commands) == 2, commands
    ci = (Path(__file__).resolve().parents[1] / ".ci" / "run").read_text()
    assert "pip install -e '.[test]'" in commands[0] and "pip install -q -e '.[test]'" in ci
    assert commands[1].strip() == ".venv/bin/python -m pytest -q" and commands[1].strip() in ci
