"""Plugin registry: entry points, fakes, capability checks, clear errors."""

from importlib.metadata import entry_points

import pytest

from empc_cli.errors import PluginError
from empc_cli.plugin_api import GROUPS, Capabilities
from empc_cli.registry import Registry, default_registry


def test_first_party_plugins_are_entry_points():
    found = {kind: {ep.name for ep in entry_points(group=group)} for kind, group in GROUPS.items()}
    assert "mpqp" in found["backend"]
    assert "python" in found["exporter"]
    assert "cvxpy" in found["solver"]


def test_default_registry_loads_them():
    reg = default_registry()
    rows = {(r.kind, r.name): r for r in reg.describe()}
    for key in [("backend", "mpqp"), ("exporter", "python"), ("solver", "cvxpy")]:
        assert rows[key].status == "ok", rows[key]
    assert "mpqp" in rows[("backend", "mpqp")].capabilities


class FakeBackend:
    name = "fake"
    version = "9.9"
    capabilities = Capabilities(programs=frozenset({"mplp"}), requires=("surely_not_a_module_xyz",))

    def solve(self, program, options, progress=None):  # pragma: no cover - never dispatched
        raise AssertionError


def test_fake_registry_and_errors():
    reg = Registry({"backend": {"fake": FakeBackend(), "lazy": lambda: FakeBackend()}})
    assert reg.names("backend") == ["fake", "lazy"]
    assert reg.get("backend", "lazy").version == "9.9"
    assert reg.find("backend", program="mplp") == ["fake", "lazy"]
    assert reg.find("backend", program="mpqp") == []
    with pytest.raises(PluginError, match="installed: fake, lazy"):
        reg.get("backend", "nope")
    with pytest.raises(PluginError, match="pip install surely_not_a_module_xyz"):
        reg.check_requirements("backend", "fake")


def test_broken_plugin_is_reported_not_raised():
    def boom():
        raise RuntimeError("kaput")

    reg = Registry({"exporter": {"bad": boom}})
    (row,) = reg.describe()
    assert row.status.startswith("broken") and "kaput" in row.status
    with pytest.raises(PluginError, match="failed to load"):
        reg.get("exporter", "bad")


def test_incomplete_plugin_rejected():
    class Half:
        name = "half"
        version = "0"
        capabilities = Capabilities()

    reg = Registry({"exporter": {"half": Half()}})
    with pytest.raises(PluginError, match="does not implement export"):
        reg.get("exporter", "half")
