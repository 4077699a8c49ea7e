"""``empc info``: summarise a solved partition."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import typer
from rich.table import Table

from .common import DebugOpt, JsonOpt, OutOpt, emit_json, guarded, stdout


def describe(partition) -> dict:
    m = partition.metadata
    rows = [len(r.h) for r in partition.regions]
    return {
        "name": partition.name,
        "regions": partition.n_regions,
        "parameters": [
            {"name": n, "min": float(lo), "max": float(hi), "unit": m.get("units", {}).get(n, "")}
            for n, lo, hi in zip(partition.parameter_names, partition.theta_lb, partition.theta_ub)
        ],
        "inputs": list(partition.input_names),
        "continuous": partition.continuous,
        "distinct_laws": int(len({(np.round(r.F, 9).tobytes(), np.round(r.g, 9).tobytes()) for r in partition.regions})),
        "rows_per_region": {"min": min(rows, default=0), "max": max(rows, default=0),
                            "mean": round(float(np.mean(rows)) if rows else 0.0, 2)},
        "backend": m.get("backend"), "backend_version": m.get("backend_version"),
        "empc_version": m.get("empc_version"), "format_version": m.get("format_version"),
        "problem_sha256": m.get("problem_sha256"), "source": m.get("source"),
        "timing": m.get("timing", {}), "stats": m.get("stats", {}), "tolerances": m.get("tolerances", {}),
    }


def info(
    source: Path = typer.Argument(..., help="A partition file, or a problem file whose partition is in out/.",
                                  show_default=False),
    out: Path = OutOpt,
    debug: bool = DebugOpt,
    json_out: bool = JsonOpt,
) -> None:
    """Summarise a solved partition: regions, parameters, inputs, backend, timing."""
    from ._resolve import partition_for

    with guarded(debug):
        part = partition_for(source, out, solve_if_needed=False)
        d = describe(part)
        if json_out:
            emit_json(d)
            return
        t = Table(title=f"empc info — {d['name']}", show_header=False)
        t.add_column("field", style="bold")
        t.add_column("value")
        t.add_row("regions", f"{d['regions']} ({d['distinct_laws']} distinct laws)")
        t.add_row("parameters θ", ", ".join(
            f"{p['name']} ∈ [{p['min']:.6g}, {p['max']:.6g}]{' ' + p['unit'] if p['unit'] else ''}" for p in d["parameters"]))
        t.add_row("inputs", ", ".join(d["inputs"]))
        tiled = d["continuous"] or d.get("stats", {}).get("non_overlapping") or d.get("overlaps_removed")
        t.add_row("law", "continuous" if d["continuous"] else
                  ("discontinuous, regions do not overlap (either tiebreak)" if tiled
                   else "possibly discontinuous (use tiebreak obj)"))
        t.add_row("rows per region", f"min {d['rows_per_region']['min']}, mean {d['rows_per_region']['mean']}, "
                                     f"max {d['rows_per_region']['max']}")
        t.add_row("backend", f"{d['backend']} {d['backend_version']}")
        timing = d["timing"]
        t.add_row("timing", f"compile {timing.get('compile_s', 0):.3f} s, solve {timing.get('solve_s', 0):.3f} s")
        if d["stats"]:
            t.add_row("stats", ", ".join(f"{k} {v}" for k, v in sorted(d["stats"].items())))
        t.add_row("source", f"{d['source']} (sha256 {str(d['problem_sha256'])[:16]}…)")
        t.add_row("made by", f"empc {d['empc_version']}, partition format {d['format_version']}")
        stdout.print(t)
