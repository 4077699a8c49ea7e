"""``empc verify``: sampled comparison of the explicit law with an online solver."""

from __future__ import annotations

import sys

from pathlib import Path
from typing import List, Optional

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn
from rich.table import Table

from .common import DebugOpt, JsonOpt, OutOpt, QuietOpt, console, emit_json, fail, guarded, stdout
from .check_export import SkipOpt, split_problems


def _check_export(problem, out_dir, report_stale: list):
    """Import out/<name>.py if present and current; record why not in ``report_stale``."""
    from ..api import load_module

    path = Path(out_dir) / f"{problem.name}.py"
    if not path.exists():
        report_stale.append(f"{path}: no exported evaluator; run `empc export {problem.source}`")
        return None
    module = load_module(path)
    if getattr(module, "SOURCE_SHA256", None) != problem.source_sha256:
        report_stale.append(f"{path}: stale export (SOURCE_SHA256 differs from {problem.source}); run `empc export`")
        return None
    return module


def verify(
    problems: List[Path] = typer.Argument(..., help="Problem YAML files.", show_default=False),
    samples: int = typer.Option(2000, "--samples", "-n", min=1, max=10_000_000, help="Parameter samples per problem."),
    seed: int = typer.Option(0, "--seed", help="Random seed of the sampler."),
    solver: Optional[str] = typer.Option(None, "--solver",
                                         help="Online solver plugin (see `empc plugins`); default: the first that handles the problem's kind.",
                                         show_default=False),
    tiebreak: Optional[str] = typer.Option(None, "--tiebreak", help="Tiebreak of the in-memory law; default: the export's."),
    atol: float = typer.Option(1e-6, "--atol", help="Absolute tolerance on u0."),
    skip_non_problems: bool = SkipOpt,
    out: Path = OutOpt,
    debug: bool = DebugOpt,
    quiet: bool = QuietOpt,
    json_out: bool = JsonOpt,
) -> None:
    """Solve each problem online at sampled parameters and compare with the explicit law and its export.

    Exit 1 on any mismatch, or when out/<name>.py is missing or stale.
    """
    from ..loader import load_problem
    from ..registry import default_registry
    from ..verify import VerifyReport, verify_partition
    from ._resolve import stored_partition

    with guarded(debug):
        if tiebreak is not None and tiebreak not in ("first-region", "obj"):
            fail(f"--tiebreak: must be first-region or obj, got {tiebreak!r}")
        problems = split_problems(problems, skip_non_problems, quiet or json_out)
        if not problems:  # only non-problem YAML was passed (a pre-commit hook on other files)
            if json_out:
                emit_json([])
            return
        registry = default_registry()
        loaded = [load_problem(p) for p in problems]
        reports = []
        for problem in loaded:
            name = solver or _default_solver(registry, problem)
            plugin = registry.get("solver", name)
            registry.check_requirements("solver", name)
            if problem.kind not in plugin.capabilities.problems:
                fail(f"solver {name!r} cannot solve {problem.kind} problems")
            partition, fresh = stored_partition(problem, out)
            if partition is None:
                fail(f"{out}/{problem.name}.partition.npz: missing; run `empc solve {problem.source}`")
            if not fresh:  # the law belongs to another version of the problem: nothing to sample
                reports.append(VerifyReport(name=problem.name, samples=0, solver=name, stale=[
                    f"{out}/{problem.name}.partition.npz is stale (the problem changed); "
                    f"run `empc solve {problem.source}` and `empc export`"]))
                continue
            stale = []
            module = _check_export(problem, out, stale)
            tb = tiebreak or (getattr(module, "TIEBREAK", None) if module is not None else None) or "obj"
            if quiet or json_out:
                rep = verify_partition(problem, partition, plugin, samples=samples, seed=seed, tiebreak=tb,
                                       module=module, atol=atol)
            else:
                with Progress(f"verifying {problem.name}", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                              console=console, transient=True) as bar:
                    task = bar.add_task("verify", total=samples)
                    rep = verify_partition(problem, partition, plugin, samples=samples, seed=seed, tiebreak=tb,
                                           module=module, atol=atol,
                                           progress=lambda done, total: bar.update(task, completed=done, total=total))
            rep.stale.extend(stale)
            reports.append(rep)
        if json_out:
            emit_json([r.as_dict() for r in reports])
        elif not quiet:
            _render(reports)
        for r in reports:
            for msg in r.stale:
                print(f"error: {msg}", file=sys.stderr)
            for m in r.mismatches[:5]:
                print(f"error: {r.name}: {m.kind} mismatch at θ={_fmt_theta(m.theta)}: {m.detail}",
                      file=sys.stderr)
        if not all(r.ok for r in reports):
            raise typer.Exit(1)


def _default_solver(registry, problem) -> str:
    """The online solver for a problem: ``lattice`` when every state is integer (exact and fast
    there; ``--solver pyomo`` cross-checks with the MILP), else cvxpy where it applies, else
    pyomo, else the first capable one."""
    kind = problem.kind
    able = registry.find("solver", problem=kind)
    if not able:
        fail(f"no installed online solver handles {kind} problems (see `empc plugins`)")
    kinds = tuple(getattr(problem, "state_kinds", ()) or ())
    if "lattice" in able and problem.hybrid and kinds and all(k == "integer" for k in kinds):
        return "lattice"
    for name in ("cvxpy", "pyomo"):
        if name in able:
            return name
    return able[0]


def _fmt_theta(theta) -> str:
    return "[" + ", ".join(f"{t:.6g}" for t in theta) + "]" if theta is not None else "-"


def _render(reports) -> None:
    # one column per problem, one row per figure: fits a terminal for any number of parameters
    table = Table(title="empc verify")
    table.add_column("", style="bold", no_wrap=True)
    for r in reports:
        table.add_column(r.name, justify="right", no_wrap=True)
    rows = [
        ("samples", lambda r: str(r.samples)),
        ("online feasible", lambda r: str(r.feasible)),
        ("online infeasible", lambda r: str(r.infeasible)),
        ("agree", lambda r: str(r.agree)),
        ("mismatches", lambda r: f"[red]{len(r.mismatches)}[/]" if r.mismatches else "[green]0[/]"),
        ("worst |Δu0|", lambda r: f"{r.worst_input_error:.2e}"),
        ("worst ΔJ (rel)", lambda r: f"{r.worst_cost_error:.2e}"),
        ("exported module", lambda r: "[green]checked[/]" if r.module_checked else "[red]stale/missing[/]"),
        ("seconds", lambda r: f"{r.seconds:.1f}"),
    ]
    for label, cell in rows:
        table.add_row(label, *[cell(r) for r in reports])
    stdout.print(table)
    for r in reports:
        line = f"{r.name}: worst |Δu0| at θ = {_fmt_theta(r.worst_theta)} (solver {r.solver}, tiebreak {r.tiebreak})"
        if r.boundary:
            line += f"; {r.boundary} sample(s) within the solver's tolerance of the feasible set's boundary"
        stdout.print(line)
