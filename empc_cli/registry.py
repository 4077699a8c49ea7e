"""Plugin registry: entry points in, plugin objects out — loaded lazily.

The core never imports a plugin by name; first-party plugins in ``plugins/``
are found through the same entry-point groups a third-party package uses
(:data:`empc_cli.plugin_api.GROUPS`). A :class:`Registry` can also be built
from plain objects, which is how tests register fakes.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from importlib.metadata import entry_points

from .errors import PluginError
from .plugin_api import GROUPS, Backend, Exporter, OnlineSolver, Scenario

PROTOCOLS = {"backend": Backend, "exporter": Exporter, "solver": OnlineSolver, "scenario": Scenario}
_REQUIRED_ATTRS = {"backend": ("solve",), "exporter": ("export",), "solver": ("solve", "available"), "scenario": ("run",)}


@dataclass(frozen=True)
class PluginInfo:
    """One row of ``empc plugins``."""

    kind: str
    name: str
    version: str
    capabilities: str
    source: str
    status: str = "ok"


class Registry:
    """Plugins by kind and name. Values are loaded objects or zero-argument loaders."""

    def __init__(self, plugins: dict | None = None, sources: dict | None = None):
        self._entries = {kind: dict((plugins or {}).get(kind, {})) for kind in GROUPS}
        self._sources = dict(sources or {})
        self._loaded: dict = {}

    @classmethod
    def from_entry_points(cls) -> "Registry":
        """Every plugin installed in the environment, by entry-point group."""
        plugins, sources = {}, {}
        for kind, group in GROUPS.items():
            for ep in sorted(entry_points(group=group), key=lambda e: e.name):
                plugins.setdefault(kind, {})[ep.name] = ep.load
                dist = getattr(ep, "dist", None)
                sources[(kind, ep.name)] = f"{dist.name} {dist.version}" if dist is not None else ep.value
        return cls(plugins, sources)

    def names(self, kind: str) -> list:
        return sorted(self._entries.get(kind, {}))

    def get(self, kind: str, name: str):
        """The plugin object; :class:`PluginError` naming the alternatives if unknown or broken."""
        if kind not in GROUPS:
            raise PluginError(f"unknown plugin kind {kind!r}")
        key = (kind, name)
        if key in self._loaded:
            return self._loaded[key]
        entries = self._entries[kind]
        if name not in entries:
            known = ", ".join(self.names(kind)) or "none installed"
            raise PluginError(f"no {kind} plugin named {name!r} (installed: {known})")
        obj = entries[name]
        if callable(obj) and not any(hasattr(obj, a) for a in _REQUIRED_ATTRS[kind]):
            try:
                obj = obj()
            except Exception as exc:
                raise PluginError(f"{kind} plugin {name!r} failed to load: {type(exc).__name__}: {exc}") from exc
        missing = [a for a in ("name", "version", "capabilities") + _REQUIRED_ATTRS[kind] if not hasattr(obj, a)]
        if missing:
            raise PluginError(f"{kind} plugin {name!r} does not implement {', '.join(missing)}")
        self._loaded[key] = obj
        return obj

    def check_requirements(self, kind: str, name: str) -> None:
        """Raise :class:`PluginError` saying what to install if a required module is missing."""
        plugin = self.get(kind, name)
        missing = [m for m in plugin.capabilities.requires if importlib.util.find_spec(m) is None]
        if missing:
            raise PluginError(f"{kind} plugin {name!r} needs {', '.join(missing)}: pip install {' '.join(missing)}")

    def find(self, kind: str, *, program: str | None = None, problem: str | None = None, target: str | None = None) -> list:
        """Names of plugins of ``kind`` whose capabilities accept the given program/problem kind or target."""
        out = []
        for name in self.names(kind):
            caps = self.get(kind, name).capabilities
            if program and program not in caps.programs:
                continue
            if problem and problem not in caps.problems:
                continue
            if target and target not in caps.targets:
                continue
            out.append(name)
        return out

    def describe(self) -> list:
        """One :class:`PluginInfo` per installed plugin (broken ones included, marked)."""
        rows = []
        for kind in GROUPS:
            for name in self.names(kind):
                source = self._sources.get((kind, name), "")
                try:
                    p = self.get(kind, name)
                    rows.append(PluginInfo(kind, name, str(p.version), p.capabilities.summary(), source))
                except PluginError as exc:
                    rows.append(PluginInfo(kind, name, "?", "", source, status=f"broken: {exc}"))
        return rows


_default: Registry | None = None


def default_registry() -> Registry:
    """The process-wide registry built from installed entry points."""
    global _default
    if _default is None:
        _default = Registry.from_entry_points()
    return _default
