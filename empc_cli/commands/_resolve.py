"""Find the partition that belongs to an argument (problem file or partition file)."""

from __future__ import annotations

from pathlib import Path

from ..errors import PartitionFileError


def stored_partition(problem, out_dir):
    """The saved partition of ``problem`` and whether it is current (same problem hash).

    Returns ``(partition or None, fresh: bool)``.
    """
    from ..api import partition_path
    from ..partition import Partition

    path = partition_path(out_dir, problem.name)
    if not path.exists():
        return None, False
    partition = Partition.load(path)
    return partition, partition.metadata.get("problem_sha256") == problem.source_sha256


def partition_for(arg: Path, out_dir, *, backend: str | None = None, quiet: bool = False, solve_if_needed: bool = True):
    """Partition for a CLI argument: a ``.partition.npz`` file, or a problem whose partition is in ``out_dir``.

    A problem whose partition is missing or stale is solved first (and saved)
    when ``solve_if_needed``; otherwise :class:`PartitionFileError`.
    """
    from ..partition import Partition
    from .common import console, is_problem_file

    arg = Path(arg)
    if not is_problem_file(arg):
        return Partition.load(arg)
    from ..api import partition_path
    from ..loader import load_problem
    from .solve import solve_with_progress

    problem = load_problem(arg)
    partition, fresh = stored_partition(problem, out_dir)
    if fresh:
        return partition
    if not solve_if_needed:
        state = "stale (the problem changed)" if partition is not None else "missing"
        raise PartitionFileError(f"{partition_path(out_dir, problem.name)}: partition {state}; run `empc solve {arg}`")
    if not quiet:
        console.print(f"{problem.name}: partition {'stale' if partition is not None else 'missing'}, solving")
    partition = solve_with_progress(problem, backend, quiet)
    partition.save(partition_path(out_dir, problem.name))
    return partition
