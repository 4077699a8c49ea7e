"""``empc export``: partitions → evaluator source files in out/."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from .common import DebugOpt, JsonOpt, OutOpt, QuietOpt, console, emit_json, fail, guarded

TIEBREAKS = ("first-region", "obj")
SEARCHES = ("sequential", "vectorized", "tree")


def export(
    sources: Optional[List[Path]] = typer.Argument(
        None, help="Problem files or partition files; none: every out/*.partition.npz.", show_default=False),
    tiebreak: str = typer.Option("obj", "--tiebreak", "-t",
                                 help="Where regions overlap: first-region (Alg. 1) or obj (least cost, Alg. 2)."),
    target: str = typer.Option("python", "--target", help="Exporter plugin (see `empc plugins`)."),
    tol: float = typer.Option(1e-8, "--tol", help="Containment tolerance of the generated evaluator."),
    search: Optional[str] = typer.Option(
        None, "--search",
        help="Point location in the generated evaluator: sequential (the paper's loop over regions), "
             "vectorized (one matrix product) or tree (a binary search tree over hyperplanes); "
             "default: the exporter's fastest (python: tree; c: a sequential scan).",
        show_default=False),
    single: bool = typer.Option(
        False, "--float",
        help="Single precision (float tables, theta, u and arithmetic) for exporters that offer it (--target c); "
             "default: double."),
    out: Path = OutOpt,
    debug: bool = DebugOpt,
    quiet: bool = QuietOpt,
    json_out: bool = JsonOpt,
) -> None:
    """Write a standalone evaluator for each partition (out/<name>.py for the python target, out/<name>.h and .c for c)."""
    from ..api import PARTITION_SUFFIX, render_export
    from ..fileio import atomic_write_many
    from ._resolve import partition_for

    with guarded(debug):
        if tiebreak not in TIEBREAKS:
            fail(f"--tiebreak: must be one of {', '.join(TIEBREAKS)}, got {tiebreak!r}")
        if search is not None and search not in SEARCHES:
            fail(f"--search: must be one of {', '.join(SEARCHES)}, got {search!r}")
        if not (tol >= 0 and tol < 1):
            fail(f"--tol: must be in [0, 1), got {tol}")
        if not sources:
            sources = sorted(Path(out).glob(f"*{PARTITION_SUFFIX}"))
            if not sources:
                fail(f"{out}: no partitions to export; run `empc solve PROBLEM` first")
        extra = {}
        if search:
            extra["search"] = search
        if single:
            extra["precision"] = "float"
        partitions = [partition_for(s, out, quiet=quiet or json_out) for s in sources]
        staged = {}
        for partition in partitions:
            for rel, data in render_export(partition, target, tiebreak=tiebreak, tolerance=tol,
                                           extra=extra or None).items():
                staged[Path(out) / rel] = data
        written = atomic_write_many(dict(sorted(staged.items())))
        if json_out:
            emit_json([{"file": str(p), "bytes": len(staged[p])} for p in written])
        elif not quiet:
            for partition in partitions:
                console.print(f"[green]✓[/] {partition.name}: {partition.n_regions} regions, "
                              f"tiebreak {tiebreak}, target {target}")
            for p in written:
                console.print(f"  wrote {p}")
