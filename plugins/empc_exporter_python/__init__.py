"""The ``python`` exporter: a partition → one standalone numpy-only module.

``export(partition, options)`` returns ``{"<name>.py": bytes}``; the core
writes it. The module defines ``<name>(x, *, tol=TOL)`` — Algorithm 1 of the
paper for ``first-region``, Algorithm 2 for ``obj``, found by the point-location
strategy ``options.extra["search"]`` (``sequential``, ``vectorized`` or
``tree``, the default: a search tree built at export, see :mod:`.tree`; the
module falls back to ``vectorized`` and says so when the tree cannot be built) — plus descriptive constants (``PARAMETERS``, ``INPUTS``, ``TIEBREAK``,
``TOL``, ``SEARCH``, ``N_REGIONS``, ``SOURCE_SHA256``, ``EMPC_VERSION``). See
:mod:`.codegen`.
"""

from __future__ import annotations

from empc_cli import __version__
from empc_cli.plugin_api import Capabilities, ExportOptions

from .codegen import DEFAULT_SEARCH, RESERVED, SEARCHES, TIEBREAKS, check_name, render, sanitize

__all__ = ["PythonExporter", "exporter", "render", "sanitize", "check_name", "RESERVED", "SEARCHES",
           "DEFAULT_SEARCH"]


class PythonExporter:
    """Generates ``<name>.py``: numpy data at module level and one evaluator function."""

    name = "python"
    version = __version__
    capabilities = Capabilities(
        targets=frozenset({"python"}),
        tiebreaks=frozenset(TIEBREAKS),
        requires=("numpy",),
        notes="standalone module; imports numpy and math only; division-free evaluation; "
              "options: search = sequential | vectorized | tree (default)",
    )

    def export(self, partition, options: ExportOptions) -> dict:
        """``{f"{options.name}.py": source bytes}`` (UTF-8); deterministic for equal input."""
        return {f"{options.name}.py": render(partition, options).encode("utf-8")}


exporter = PythonExporter()
