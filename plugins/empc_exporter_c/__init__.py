"""The ``c`` exporter: a partition → a C99 header and source, ``<name>.h`` and ``<name>.c``.

``export(partition, options)`` returns ``{"<name>.h": bytes, "<name>.c": bytes}``;
the core writes them. The source defines
``int <name>(const double theta[NAME_NP], double u[NAME_NU])`` — the contract of
the Python evaluator: it fills u with the law of the region the tiebreak
selects (``first-region``: Algorithm 1, ``obj``: Algorithm 2) and returns that
region's index, or fills u with NAN and returns -1 outside every region.
``options.extra["precision"] = "float"`` makes the tables, θ, u and the
arithmetic single precision; ``options.extra["search"]`` is accepted
(``sequential`` or ``vectorized``) and gives the same code. See :mod:`.codegen`.
"""

from __future__ import annotations

from empc_cli import __version__
from empc_cli.plugin_api import Capabilities, ExportOptions

from .codegen import PRECISIONS, RESERVED, SEARCHES, TIEBREAKS, c_identifier, c_string, render, sanitize

__all__ = ["CExporter", "exporter", "render", "sanitize", "c_identifier", "c_string", "RESERVED", "PRECISIONS",
           "SEARCHES"]


class CExporter:
    """Generates ``<name>.h`` and ``<name>.c``: static const tables and one evaluator function (C99)."""

    name = "c"
    version = __version__
    capabilities = Capabilities(
        targets=frozenset({"c"}),
        tiebreaks=frozenset(TIEBREAKS),
        requires=(),
        notes="C99 header + source; no allocation, no division, no writable globals; "
              "options: precision = double | float (empc export --float)",
    )

    def export(self, partition, options: ExportOptions) -> dict:
        """``{"<name>.h": bytes, "<name>.c": bytes}`` (ASCII); deterministic for equal input."""
        return {rel: text.encode("ascii") for rel, text in render(partition, options).items()}


exporter = CExporter()
