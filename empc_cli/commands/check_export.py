"""``empc check-export``: fail when a committed out/<name>.py is not what ``empc export`` would write."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import List

import typer

from .common import DebugOpt, JsonOpt, OutOpt, QuietOpt, console, emit_json, guarded

SkipOpt = typer.Option(
    False, "--skip-non-problems",
    help="Skip YAML files that are not empc problems (no top-level model, horizon and parameters) "
         "instead of reporting them as bad input; the pre-commit hooks pass it.")


def split_problems(paths, skip: bool, quiet: bool):
    """``paths`` without the non-problem YAML files when ``skip`` (each skipped one noted unless ``quiet``)."""
    if not skip:
        return list(paths)
    from ..yamlsource import looks_like_problem

    kept = []
    for p in paths:
        if looks_like_problem(p):
            kept.append(p)
        elif not quiet:
            print(f"skipped {p}: not an empc problem (no top-level model, horizon and parameters)", file=sys.stderr)
    return kept


def check_export(
    problems: List[Path] = typer.Argument(..., help="Problem YAML files.", show_default=False),
    skip_non_problems: bool = SkipOpt,
    out: Path = OutOpt,
    debug: bool = DebugOpt,
    quiet: bool = QuietOpt,
    json_out: bool = JsonOpt,
) -> None:
    """Regenerate each problem's out/<name>.py in memory and compare it byte for byte with the file on disk.

    Uses the options the file records (TIEBREAK, TOL, SEARCH); solves in memory
    when the partition in out/ is missing or stale; writes nothing. Prints
    `would regenerate out/<name>.py` or `missing out/<name>.py` and exits 1 when
    any export is out of date.
    """
    from ..exportcheck import check_export as _check
    from ..loader import load_problem

    with guarded(debug):
        paths = split_problems(problems, skip_non_problems, quiet or json_out)
        loaded = [load_problem(p) for p in paths]  # every file is validated before anything is solved
        results = []
        for problem in loaded:
            results.append(_check(problem, out))
        if json_out:
            emit_json([r.as_dict() for r in results])
        for r in results:
            if r.ok:
                if not (quiet or json_out):
                    console.print(f"[green]✓[/] {r.files[0]} is up to date"
                                  + (" (partition solved in memory)" if r.solved else ""))
            else:
                print(r.reason, file=sys.stderr)
        bad = [r for r in results if not r.ok]
        if bad:
            sources = " ".join(sorted({r.source for r in bad}))
            print(f"error: {len(bad)} export(s) out of date; run `empc export {sources}`", file=sys.stderr)
            raise typer.Exit(1)
