"""``empc solve``: problem files → partitions in out/."""

from __future__ import annotations

import time
from pathlib import Path
from typing import List, Optional

import typer
from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

from .common import DebugOpt, JsonOpt, OutOpt, QuietOpt, console, emit_json, fail, guarded


def load_problems(paths):
    """Load and validate every problem first, so one bad file stops before anything is written."""
    from ..loader import load_problem

    return [load_problem(p) for p in paths]


def solve_with_progress(problem, backend: str, quiet: bool, options=None):
    """Solve one problem, showing a live rich display of regions, frontier and elapsed time."""
    from ..api import solve_problem

    if quiet:
        return solve_problem(problem, backend=backend, options=options)
    with Progress(
        SpinnerColumn(),
        TextColumn("[bold]{task.description}"),
        TextColumn("regions {task.fields[regions]:>6}  frontier {task.fields[frontier]:>6}"),
        TimeElapsedColumn(),
        console=console,
        transient=True,
    ) as bar:
        task = bar.add_task(f"solving {problem.name}", regions=0, frontier=0)

        def progress(regions: int, frontier: int) -> None:
            bar.update(task, regions=regions, frontier=frontier)

        return solve_problem(problem, backend=backend, options=options, progress=progress)


def summary(partition, path) -> dict:
    m = partition.metadata
    return {
        "name": partition.name,
        "regions": partition.n_regions,
        "parameters": list(partition.parameter_names),
        "inputs": list(partition.input_names),
        "backend": m.get("backend"),
        "solve_s": m.get("timing", {}).get("solve_s"),
        "compile_s": m.get("timing", {}).get("compile_s"),
        "partition": str(path),
    }


def solve(
    problems: List[Path] = typer.Argument(..., help="Problem YAML files.", show_default=False),
    backend: str = typer.Option(None, "--backend", "-b",
                                help="Backend plugin (see `empc plugins`); default: the one for the problem's program kind.",
                                show_default=False),
    remove_overlaps: bool = typer.Option(False, "--remove-overlaps",
                                         help="Linear costs: cut overlapping regions exactly into a true partition (first-region valid)."),
    merge: bool = typer.Option(False, "--merge",
                               help="Join regions of the same law and cost whose union is convex (exact; after --remove-overlaps)."),
    jobs: int = typer.Option(1, "--jobs", "-j", min=1, max=256, help="Local worker processes (hybrid: sequences in parallel)."),
    executor: str = typer.Option("local", "--executor",
                                 help="Where parallel work runs: local (--jobs processes) or dask (a dask.distributed "
                                      "cluster, --scheduler; pip install 'empc[dask]')."),
    scheduler: Optional[str] = typer.Option(None, "--scheduler", metavar="tcp://HOST:PORT",
                                            help="The Dask scheduler address (with --executor dask).",
                                            show_default=False),
    out: Path = OutOpt,
    debug: bool = DebugOpt,
    quiet: bool = QuietOpt,
    json_out: bool = JsonOpt,
) -> None:
    """Compute the explicit law of each problem and save it as out/<name>.partition.npz."""
    from ..api import partition_path
    from ..plugin_api import SolveOptions

    with guarded(debug):
        from ..executors import EXECUTORS

        if executor not in EXECUTORS:
            fail(f"--executor: must be one of {', '.join(EXECUTORS)}, got {executor!r}")
        if executor == "dask" and not scheduler:
            fail("--executor dask: needs --scheduler tcp://HOST:PORT (a dask.distributed scheduler)")
        if scheduler and executor != "dask":
            fail("--scheduler: only with --executor dask")
        loaded = load_problems(problems)
        options = SolveOptions(jobs=jobs, executor=executor, scheduler=scheduler)
        results = []
        for problem in loaded:
            t0 = time.perf_counter()
            partition = solve_with_progress(problem, backend, quiet or json_out, options)
            if remove_overlaps:
                from ..overlaps import remove_overlaps as _remove

                before = partition.n_regions
                partition = _remove(partition)
                if not (quiet or json_out):
                    console.print(f"  {problem.name}: overlaps removed, {before} → {partition.n_regions} regions")
            merged = None
            if merge:
                from ..merge import merge_regions

                partition, stats = merge_regions(partition)
                merged = {"before": stats.before, "after": stats.after, "merge_s": round(stats.seconds, 4)}
                if not (quiet or json_out):
                    console.print(f"  {problem.name}: merged: {stats.before} → {stats.after} regions ({stats.seconds:.2f} s)")
            path = partition.save(partition_path(out, problem.name))
            row = summary(partition, path)
            row["wall_s"] = round(time.perf_counter() - t0, 4)
            if merged is not None:
                row["merged"] = merged
            results.append(row)
            if not (quiet or json_out):
                console.print(
                    f"[green]✓[/] {problem.name}: {partition.n_regions} regions, "
                    f"{partition.n_theta} parameters, {partition.n_u} input(s), backend {partition.metadata['backend']}, "
                    f"{row['solve_s']:.3f} s → {path}"
                    + ("" if partition.continuous or partition.metadata.get("overlaps_removed")
                       or partition.metadata.get("stats", {}).get("non_overlapping")
                       else " (overlapping regions: export with --tiebreak obj)")
                )
        if json_out:
            emit_json(results)
