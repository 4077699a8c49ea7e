"""``empc simulate``: play a closed-loop scenario (e.g. Flappy Bird, the drone yaw loop) with the exported law."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from .common import DebugOpt, JsonOpt, OutOpt, QuietOpt, console, emit_json, fail, guarded, stdout


def exported_law(problem, out_dir):
    """The current exported evaluator function of ``problem`` (PartitionFileError if missing or stale)."""
    from ..api import load_module
    from ..errors import PartitionFileError

    path = Path(out_dir) / f"{problem.name}.py"
    if not path.exists():
        raise PartitionFileError(f"{path}: no exported evaluator; run `empc solve {problem.source}` "
                                 f"and `empc export {problem.source}`")
    module = load_module(path)
    if getattr(module, "SOURCE_SHA256", None) != problem.source_sha256:
        raise PartitionFileError(f"{path}: stale export (SOURCE_SHA256 differs from {problem.source}); "
                                 f"run `empc solve {problem.source}` and `empc export {problem.source}`")
    law = getattr(module, problem.name, None)
    if not callable(law):
        raise PartitionFileError(f"{path}: defines no function {problem.name}()")
    return law


def default_scenario(problem_name: str, installed) -> str:
    """The scenario for a problem: its own name if installed, else its part before the first ``_``."""
    installed = set(installed)
    if problem_name in installed:
        return problem_name
    stem = problem_name.split("_", 1)[0]
    return stem if stem in installed else problem_name


def simulate(
    problem_file: Path = typer.Argument(..., metavar="PROBLEM", help="Problem YAML file.", show_default=False),
    games: int = typer.Option(10, "--games", "-n", min=1, max=1_000_000, help="Number of games (episodes)."),
    seed: int = typer.Option(0, "--seed", help="Seed of the first game; game i uses seed + i."),
    max_pipes: Optional[int] = typer.Option(None, "--max-pipes", min=1,
                                            help="Stop a game when its score reaches this.", show_default=False),
    max_frames: Optional[int] = typer.Option(None, "--max-frames", min=1,
                                             help="Safety cap on frames per game (scenario default if unset).",
                                             show_default=False),
    duration: Optional[float] = typer.Option(None, "--duration", min=0.001,
                                             help="Simulated seconds, for scenarios with a time axis (drone; "
                                                  "scenario default if unset).", show_default=False),
    render: Optional[Path] = typer.Option(None, "--render", "--plot",
                                          help="Write a picture of the run: flappy, frames of the first game "
                                               "(an animated .gif or a .png strip); drone, a .png figure like "
                                               "the paper's Fig. 2. --plot is the same option.",
                                          show_default=False),
    window: bool = typer.Option(False, "--window", help="Play in a real window at 30 fps (needs pygame)."),
    trace: Optional[Path] = typer.Option(None, "--trace",
                                         help="Write the run's time series (flappy: the first game) as JSON; "
                                              "draw it with `empc plot --trace FILE.json`.", show_default=False),
    scenario: Optional[str] = typer.Option(None, "--scenario",
                                           help="Scenario plugin (see `empc plugins`); default: the problem's name, "
                                                "or its part before the first '_' (flappy_pro → flappy).",
                                           show_default=False),
    out: Path = OutOpt,
    debug: bool = DebugOpt,
    quiet: bool = QuietOpt,
    json_out: bool = JsonOpt,
) -> None:
    """Play the scenario with the exported evaluator out/<name>.py and print its results.

    flappy: each game's score, the average and the best; drone: tracking RMS,
    constraint violations, NaN steps and law evaluation time.

    Exit 2 when out/<name>.py is missing or stale (its SOURCE_SHA256 differs from the problem's).
    """
    from ..loader import load_problem
    from ..registry import default_registry

    with guarded(debug):
        if render is not None and render.suffix.lower() not in (".gif", ".png"):
            fail(f"--render: the file must end in .gif or .png, got {render.name!r}")
        if trace is not None and trace.suffix.lower() != ".json":
            fail(f"--trace: the file must end in .json, got {trace.name!r}")
        problem = load_problem(problem_file)
        registry = default_registry()
        name = scenario or default_scenario(problem.name, registry.names("scenario"))
        if name not in registry.names("scenario"):
            known = ", ".join(registry.names("scenario")) or "none installed"
            fail(f"no scenario plugin named {name!r} (installed: {known}); choose one with --scenario")
        plugin = registry.get("scenario", name)
        registry.check_requirements("scenario", name)
        if plugin.capabilities.problems and problem.kind not in plugin.capabilities.problems:
            fail(f"scenario {name!r} cannot play {problem.kind} problems "
                 f"(accepts: {', '.join(sorted(plugin.capabilities.problems))})")
        law = exported_law(problem, out)
        options = {"games": games, "seed": seed, "max_pipes": max_pipes, "max_frames": max_frames,
                   "duration": duration, "render": str(render) if render is not None else None, "window": window,
                   "progress": None, "trace": trace is not None}
        if quiet or json_out:
            result = plugin.run(problem, law, options)
        else:
            with Progress(TextColumn(f"[bold]{name}[/]"), BarColumn(), MofNCompleteColumn(),
                          TextColumn("{task.fields[detail]}"), TimeElapsedColumn(),
                          console=console, transient=True) as bar:
                task = bar.add_task("games", total=games, detail="game score      0")

                def progress(done: int, total: int, score: Optional[int] = None) -> None:
                    detail = f"game score {score:>6}" if score is not None else ""
                    bar.update(task, completed=done, total=total, detail=detail)

                options["progress"] = progress
                result = plugin.run(problem, law, options)
        series = result.pop("trace", None)
        if trace is not None:
            if series is None:
                fail(f"--trace: scenario {name!r} records no trace")
            from ..fileio import atomic_write_bytes

            text = json.dumps(series, sort_keys=True, separators=(",", ":"), allow_nan=False)
            atomic_write_bytes(trace, (text + "\n").encode("utf-8"))
            result["trace"] = str(trace)
        if json_out:
            emit_json(result)
        elif not quiet:
            _render(name, result)
            if trace is not None:
                stdout.print(f"wrote {trace}")


def _render(name: str, result: dict) -> None:
    if isinstance(result.get("summary"), dict):
        _render_summary(name, result)
        return
    table = Table(title=f"empc simulate — {name}")
    table.add_column("game", justify="right")
    table.add_column("seed", justify="right")
    table.add_column("score", justify="right", style="bold")
    table.add_column("frames", justify="right")
    table.add_column("ended")
    for i, g in enumerate(result.get("games", [])):
        table.add_row(str(i + 1), str(g.get("seed", "")), str(g.get("score", "")), str(g.get("frames", "")),
                      str(g.get("ended", "")))
    stdout.print(table)
    stdout.print(f"average {result['average']:.1f}   best {result['best']}   frames {result['frames']}   "
                 f"NaN frames {result['nan_frames']}   law median {result['eval_us_median']:.1f} µs/frame")
    if result.get("render"):
        stdout.print(f"wrote {result['render']}")


def _render_summary(name: str, result: dict) -> None:
    """A scenario that returns a ``summary`` mapping (label → value) gets it as a two-column table."""
    table = Table(title=f"empc simulate — {name}")
    table.add_column("quantity")
    table.add_column("value", style="bold")
    for label, value in result["summary"].items():
        table.add_row(str(label), str(value))
    stdout.print(table)
    if result.get("render"):
        stdout.print(f"wrote {result['render']}")
