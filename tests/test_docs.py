"""The README documents every plugin kind, entry-point group and Protocol method, and its quick start."""

import dataclasses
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
    assert commands[1].strip() == ".venv/bin/python -m pytest -q -n auto --dist worksteal" and commands[1].strip() in ci


# ------------------------------------------------------------ the Plugins section itself
def plugins_section() -> str:
    match = re.search(r"^## Plugins\n(.*?)(?=^## |\Z)", README, re.S | re.M)
    assert match, "README.md has no '## Plugins' section"
    return match.group(1)


def public_callables(cls) -> list:
    """Names in the class's own __dict__ that are callables not starting with '_' (its methods)."""
    return [n for n, v in vars(cls).items() if callable(v) and not n.startswith("_")]


def test_plugins_section_documents_every_kind_protocol_and_method():
    section = plugins_section()
    protocols = (plugin_api.Backend, plugin_api.Exporter, plugin_api.OnlineSolver, plugin_api.Scenario)
    assert set(PROTOCOLS) == set(plugin_api.GROUPS) and set(PROTOCOLS.values()) == set(protocols)
    for kind, group in plugin_api.GROUPS.items():
        assert re.search(rf"^\| {re.escape(kind)} \|", section, re.M), f"kind {kind}: no row in the Plugins table"
        assert f"`{group}`" in section, f"entry-point group {group} is not in the Plugins section"
    for proto in protocols:
        assert f"`{proto.__name__}`" in section, f"Protocol {proto.__name__} is not in the Plugins section"
        methods = public_callables(proto)
        assert methods, f"{proto.__name__} has no public method to document"
        for method in methods:
            params = [p for p in inspect.signature(getattr(proto, method)).parameters if p != "self"]
            calls = re.findall(rf"\b{re.escape(method)}\(([^)]*)\)", section)
            assert calls, f"{proto.__name__}.{method} is not mentioned in the Plugins section"
            spelled = [re.findall(r"\b\w+\b", c) for c in calls]
            assert any(all(p in words for p in params) for words in spelled), (
                f"{proto.__name__}.{method}: no mention of {method}({', '.join(params)}) in the Plugins section")
    for field in dataclasses.fields(plugin_api.Capabilities):
        assert f"`{field.name}`" in section, f"Capabilities.{field.name} is not in the Plugins section"


def test_plugins_section_says_how_to_raise_errors_and_points_to_the_example():
    section = plugins_section()
    assert "`empc_cli.errors`" in section and "`PluginError`" in section
    example = "tests/data/thirdparty/empc-json-exporter"
    assert example in section
    pyproject = (Path(__file__).resolve().parents[1] / example / "pyproject.toml").read_text(encoding="utf-8")
    assert '[project.entry-points."empc.exporters"]' in pyproject and "json = " in pyproject
