"""``empc plugins``: what is installed, by kind."""

from __future__ import annotations

import typer
from rich.table import Table

from .common import DebugOpt, JsonOpt, emit_json, guarded, stdout


def plugins(debug: bool = DebugOpt, json_out: bool = JsonOpt) -> None:
    """List installed plugins: kind, name, version, capabilities."""
    from ..registry import default_registry

    with guarded(debug):
        rows = default_registry().describe()
        if json_out:
            emit_json([r.__dict__ for r in rows])
            return
        table = Table(title="empc plugins")
        for col in ("kind", "name", "version", "capabilities", "package", "status"):
            table.add_column(col)
        for r in rows:
            table.add_row(r.kind, r.name, r.version, r.capabilities, r.source,
                          "[green]ok[/]" if r.status == "ok" else f"[red]{r.status}[/]")
        stdout.print(table)
