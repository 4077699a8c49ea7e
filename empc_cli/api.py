"""The Python API behind the CLI: solve, export, locate files.

Usable without YAML::

    from empc_cli.api import solve_problem, export_partition
    partition = solve_problem(problem)              # Problem -> Partition
    files = export_partition(partition, "python", tiebreak="obj", out_dir="out")
"""

from __future__ import annotations

import time
from pathlib import Path

from . import __version__
from .errors import PluginError
from .fileio import atomic_write_many
from .partition import Partition, assemble_partition
from .plugin_api import ExportOptions, ProgressCallback, SolveOptions
from .registry import Registry, default_registry

PARTITION_SUFFIX = ".partition.npz"


def partition_path(out_dir, name: str) -> Path:
    """Where ``empc solve`` stores the partition of problem ``name``."""
    return Path(out_dir) / f"{name}{PARTITION_SUFFIX}"


def solve_problem(
    problem,
    *,
    backend: str | None = None,
    options: SolveOptions | None = None,
    registry: Registry | None = None,
    progress: ProgressCallback | None = None,
) -> Partition:
    """Compile ``problem`` to its canonical program and solve it with ``backend``.

    ``backend=None`` picks the backend the problem file names (``backend:``),
    else the installed backend for the program's kind: the one named like the
    kind (``mpqp``, ``mplp``) if present, else the first whose capabilities
    accept it.
    """
    from .compile import compile_problem

    registry = registry or default_registry()
    options = options or SolveOptions()
    t0 = time.perf_counter()
    program = compile_problem(problem)
    t_compile = time.perf_counter() - t0
    if backend is None:
        backend = getattr(problem, "backend", "") or choose_backend(program.kind, registry)
    plugin = registry.get("backend", backend)
    if program.kind not in plugin.capabilities.programs:
        able = registry.find("backend", program=program.kind)
        hint = f"; use --backend {able[0]}" if able else ""
        raise PluginError(f"backend {backend!r} cannot solve a {program.kind} program{hint}")
    registry.check_requirements("backend", backend)
    t1 = time.perf_counter()
    result = plugin.solve(program, options, progress)
    t_solve = time.perf_counter() - t1
    units = {p.name: p.unit for p in problem.parameters if getattr(p, "unit", "")}
    metadata = {
        "backend": backend,
        "backend_version": str(plugin.version),
        "empc_version": __version__,
        "problem_sha256": problem.source_sha256,
        "source": Path(problem.source).name if problem.source else "",
        "problem_kind": problem.kind,
        "program_kind": program.kind,
        "horizon": problem.horizon,
        "units": units,
        "tolerances": options.tolerances.as_dict(),
        "timing": {"compile_s": round(t_compile, 6), "solve_s": round(t_solve, 6)},
        "stats": dict(result.stats),
        "program_size": {"n_z": getattr(program, "n_z", None), "n_constraints": getattr(program, "n_constraints", None),
                         "n_theta": program.n_theta},
    }
    metadata["unique_optimizer"] = bool(result.stats.get("unique_optimizer", program.kind == "mpqp"))
    continuous = bool(result.stats.get("continuous", True))
    return assemble_partition(problem.name, program, result.regions, continuous=continuous, metadata=metadata)


def choose_backend(program_kind: str, registry: Registry | None = None) -> str:
    """Name of the backend that solves ``program_kind`` programs by default."""
    registry = registry or default_registry()
    able = registry.find("backend", program=program_kind)
    if not able:
        raise PluginError(f"no installed backend solves {program_kind} programs")
    return program_kind if program_kind in able else able[0]


def render_export(partition: Partition, target: str = "python", *, tiebreak: str = "obj", tolerance: float = 1e-8,
                  registry: Registry | None = None, name: str | None = None, extra: dict | None = None) -> dict:
    """``{file name: bytes}`` of the exporter ``target`` for ``partition`` (nothing written).

    ``extra`` is handed to the exporter as ``ExportOptions.extra`` (e.g. ``{"search": "sequential"}``).
    """
    registry = registry or default_registry()
    plugin = registry.get("exporter", target)
    if plugin.capabilities.tiebreaks and tiebreak not in plugin.capabilities.tiebreaks:
        raise PluginError(f"exporter {target!r} does not support tiebreak {tiebreak!r} "
                          f"(supports: {', '.join(sorted(plugin.capabilities.tiebreaks))})")
    registry.check_requirements("exporter", target)
    opts = ExportOptions(name=name or partition.name, tiebreak=tiebreak, tolerance=tolerance,
                         source_sha256=str(partition.metadata.get("problem_sha256", "")), extra=dict(extra or {}))
    return plugin.export(partition, opts)


def export_partition(partition: Partition, target: str = "python", *, tiebreak: str = "obj", tolerance: float = 1e-8,
                     out_dir="out", registry: Registry | None = None) -> list:
    """Render and write (atomically) the exporter's files into ``out_dir``; returns the paths."""
    files = render_export(partition, target, tiebreak=tiebreak, tolerance=tolerance, registry=registry)
    return atomic_write_many({Path(out_dir) / rel: data for rel, data in sorted(files.items())})


def load_module(path):
    """Import a generated evaluator module from its file path (a fresh module object)."""
    import importlib.util
    import sys

    path = Path(path)
    mod_name = f"_empc_generated_{path.stem}_{abs(hash(str(path.resolve())))}"
    spec = importlib.util.spec_from_file_location(mod_name, path)
    if spec is None or spec.loader is None:
        raise PluginError(f"{path}: cannot import generated module")
    module = importlib.util.module_from_spec(spec)
    sys.modules.pop(mod_name, None)
    spec.loader.exec_module(module)
    return module
