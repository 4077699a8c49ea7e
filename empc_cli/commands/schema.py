"""``empc schema``: the JSON Schema of the problem format, for editors and CI."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Optional

import typer

from .common import DebugOpt, JsonOpt, QuietOpt, console, emit_json, guarded


def schema_text() -> str:
    """The schema as deterministic JSON text (loader key order, two-space indent, final newline)."""
    from ..problem_schema import problem_schema

    return json.dumps(problem_schema(), indent=2, ensure_ascii=False) + "\n"


def schema(
    out_file: Optional[Path] = typer.Option(
        None, "--out", "-o", help="Write the schema to FILE (atomically) instead of printing it.", show_default=False),
    debug: bool = DebugOpt,
    quiet: bool = QuietOpt,
    json_out: bool = JsonOpt,
) -> None:
    """Print the JSON Schema (draft 2020-12) of empc problem files.

    Generated from the loader's own key tables; point an editor at it with
    `# yaml-language-server: $schema=empc-problem.schema.json`. The schema checks
    keys and value shapes; sizes and the mathematics are checked by the loader.
    """
    with guarded(debug):
        text = schema_text()
        if out_file is None:
            sys.stdout.write(text)  # the schema is JSON already: --json changes nothing here
            return
        from ..fileio import atomic_write_bytes

        data = text.encode("utf-8")
        atomic_write_bytes(out_file, data)
        if json_out:
            emit_json({"file": str(out_file), "bytes": len(data)})
        elif not quiet:
            console.print(f"wrote {out_file}")
