"""``empc plot``: draw a solved partition (a 2-D slice of θ) as a PNG or SVG image."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from .common import DebugOpt, JsonOpt, OutOpt, QuietOpt, console, emit_json, fail, guarded


def plot(
    source: Optional[Path] = typer.Argument(None, metavar="PROBLEM",
                                            help="A problem file whose partition is in out/, or a partition file "
                                                 "(not with --trace).", show_default=False),
    trace: Optional[Path] = typer.Option(None, "--trace",
                                         help="Draw a closed-loop run written by `empc simulate PROBLEM --trace "
                                              "FILE.json` instead of a partition (default output: FILE.png).",
                                         show_default=False),
    output: Optional[Path] = typer.Option(None, "--output",
                                          help="Image file; its suffix picks the format, .png or .svg "
                                               "(default: OUT/<name>.png).", show_default=False),
    axes: Optional[str] = typer.Option(None, "--axes",
                                       help="The parameters on the x and y axes, NAME,NAME "
                                            "(default: the first two).", show_default=False),
    fixed: Optional[List[str]] = typer.Option(None, "--slice",
                                              help="NAME=VALUE: fix a parameter that is not an axis (repeatable; "
                                                   "VALUE may use pi and e); unspecified ones are fixed at the "
                                                   "midpoint of their box.", show_default=False),
    color: str = typer.Option("law", "--color",
                              help="law: one colour per first-input law; input: the value of u0 at each "
                                   "region's centroid, with a colour bar."),
    input_name: Optional[str] = typer.Option(None, "--input",
                                             help="The input shown by --color input (default: the first).",
                                             show_default=False),
    cost: bool = typer.Option(False, "--cost", help="Add a panel with the optimal cost J*(θ) over the slice."),
    grid: int = typer.Option(200, "--grid", help="Cells per axis of the --cost surface (10-2000)."),
    out: Path = OutOpt,
    debug: bool = DebugOpt,
    quiet: bool = QuietOpt,
    json_out: bool = JsonOpt,
) -> None:
    """Draw the regions of a solved law in a 2-D slice of θ (OUT/<name>.png by default),
    or with --trace a closed-loop run recorded by `empc simulate --trace`.

    Overlapping regions (hybrid problems): a region cheaper at its centroid is
    drawn over a dearer one, and every outline over all faces. Nothing is solved:
    a missing or stale partition is an error (run `empc solve PROBLEM`).
    """
    from .. import plot as plotting
    from ..fileio import atomic_write_bytes
    from ._resolve import partition_for

    with guarded(debug):
        fmt = plotting.image_format(output) if output is not None else "png"
        if trace is not None:
            if source is not None:
                fail("--trace draws a trace file; give no PROBLEM with it")
            plotting.require_matplotlib()
            data = plotting.read_trace(trace)
            path = Path(output) if output is not None else Path(trace).with_suffix(".png")
            image, summary = plotting.render_trace(data, fmt)
            atomic_write_bytes(path, image)
            if json_out:
                emit_json({"file": str(path), "format": fmt, "bytes": len(image), **summary})
            elif not quiet:
                console.print(f"[green]✓[/] trace: {summary['points']} points, {len(summary['series'])} series")
                console.print(f"  wrote {path}")
            return
        if source is None:
            fail("PROBLEM: give a problem or partition file (or --trace FILE.json)")
        if color not in plotting.COLORINGS:
            fail(f"--color: must be one of {', '.join(plotting.COLORINGS)}, got {color!r}")
        if not 10 <= grid <= 2000:
            fail(f"--grid: must be between 10 and 2000, got {grid}")
        plotting.require_matplotlib()
        partition = partition_for(source, out, solve_if_needed=False)
        sl = plotting.parse_slice(partition, axes, fixed or ())
        k = plotting.input_index(partition, input_name)
        path = Path(output) if output is not None else Path(out) / f"{partition.name}.png"
        data, summary = plotting.render(partition, sl, fmt=fmt, color=color, input=k, cost=cost, grid=grid)
        atomic_write_bytes(path, data)
        if json_out:
            emit_json({"file": str(path), "format": fmt, "bytes": len(data), **summary})
        elif not quiet:
            console.print(f"[green]✓[/] {partition.name}: {summary['regions_drawn']} of {summary['regions']} "
                          f"regions drawn ({', '.join(summary['axes'])})")
            console.print(f"  wrote {path}")
