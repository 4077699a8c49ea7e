"""Is a committed export current? Regenerate it in memory and compare bytes (black's ``--check``).

:func:`check_export` is what ``empc check-export`` (and the ``empc-export-check``
pre-commit hook) runs for one problem file. Nothing is written: a missing or
stale partition is solved in memory, the export is rendered with
:func:`empc_cli.api.render_export` — the code path of ``empc export`` — using the
options the committed module records (its ``TIEBREAK``, ``TOL`` and ``SEARCH``
constants, read by parsing the file, never by importing it), and the bytes are
compared with the committed ``out/<name>.py``.

When the committed module's ``SOURCE_SHA256`` is not the problem file's hash the
regenerated file cannot be equal (it embeds the hash), so the result is
``stale`` without solving: a hook on an edited problem fails in milliseconds
instead of after a solve.
"""

from __future__ import annotations

import ast
import re
from dataclasses import dataclass, field
from pathlib import Path

#: The python exporter's defaults, used when a committed module does not record an option.
DEFAULT_TIEBREAK = "obj"
DEFAULT_TOL = 1e-8

_CONSTANT_RE = re.compile(r"^(TIEBREAK|TOL|SEARCH|SOURCE_SHA256) = (.+)$", re.M)
# The python exporter falls back from a requested tree to the vectorized search and says so in the docstring.
_TREE_FALLBACK = b"tree requested"


@dataclass(frozen=True)
class ExportCheck:
    """The verdict on one problem's committed export.

    ``status``: ``"ok"`` (byte-identical), ``"stale"`` (would regenerate) or
    ``"missing"``; ``files`` the paths concerned; ``solved`` whether the partition
    had to be solved in memory (missing or stale in ``out/``); ``reason`` one line.
    """

    problem: str
    source: str
    status: str
    files: tuple = ()
    solved: bool = False
    reason: str = ""
    options: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.status == "ok"

    def as_dict(self) -> dict:
        return {"problem": self.problem, "source": self.source, "status": self.status,
                "files": [str(f) for f in self.files], "solved": self.solved, "reason": self.reason,
                "options": dict(self.options)}


def recorded_options(source: bytes) -> dict:
    """``{"TIEBREAK", "TOL", "SEARCH", "SOURCE_SHA256"}`` found as top-level constants of a generated module.

    Each value is read with :func:`ast.literal_eval` from its ``NAME = literal``
    line; constants that are absent or not literals are left out.
    """
    found = {}
    text = source.decode("utf-8", "replace")
    for name, literal in _CONSTANT_RE.findall(text):
        if name in found:
            continue
        try:
            found[name] = ast.literal_eval(literal.strip())
        except (ValueError, SyntaxError, MemoryError, RecursionError):
            continue
    return found


def check_export(problem, out_dir="out", *, registry=None, target: str = "python") -> ExportCheck:
    """Compare the committed export of ``problem`` (a loaded :class:`~empc_cli.problem.Problem`) in ``out_dir``
    with what ``empc export`` would write now. See the module docstring."""
    from .api import partition_path, render_export, solve_problem
    from .partition import Partition

    out_dir = Path(out_dir)
    module_path = out_dir / f"{problem.name}.py"
    base = {"problem": problem.name, "source": str(problem.source)}
    if not module_path.exists():
        return ExportCheck(status="missing", files=(module_path,), reason=f"missing {module_path}", **base)
    committed = module_path.read_bytes()
    rec = recorded_options(committed)
    options = {"tiebreak": rec.get("TIEBREAK", DEFAULT_TIEBREAK), "tol": rec.get("TOL", DEFAULT_TOL),
               "search": rec.get("SEARCH")}
    if not isinstance(options["tiebreak"], str):
        options["tiebreak"] = DEFAULT_TIEBREAK
    if not isinstance(options["tol"], (int, float)) or isinstance(options["tol"], bool):
        options["tol"] = DEFAULT_TOL
    if not isinstance(options["search"], str):
        options["search"] = None
    if options["search"] == "vectorized" and _TREE_FALLBACK in committed:
        options["search"] = "tree"
    if rec.get("SOURCE_SHA256") != problem.source_sha256:
        return ExportCheck(status="stale", files=(module_path,), options=options,
                           reason=f"would regenerate {module_path} (its SOURCE_SHA256 is not {problem.source}'s hash)",
                           **base)
    stored = partition_path(out_dir, problem.name)
    partition = Partition.load(stored) if stored.exists() else None
    solved = partition is None or partition.metadata.get("problem_sha256") != problem.source_sha256
    if solved:  # in memory only: a check never writes
        partition = solve_problem(problem, registry=registry)
    extra = {"search": options["search"]} if options["search"] else None
    rendered = render_export(partition, target, tiebreak=options["tiebreak"], tolerance=float(options["tol"]),
                             registry=registry, extra=extra)
    missing, differ = [], []
    for rel, data in sorted(rendered.items()):
        path = out_dir / rel
        if not path.exists():
            missing.append(path)
        elif path.read_bytes() != data:
            differ.append(path)
    if not missing and not differ:
        return ExportCheck(status="ok", files=tuple(out_dir / rel for rel in sorted(rendered)), solved=solved,
                           options=options, **base)
    hint = (" (the partition was re-solved with the default options; keep the partition in out/ if the "
            "export came from `empc solve --merge` or `--remove-overlaps`)") if solved and differ else ""
    lines = [f"missing {p}" for p in missing] + [f"would regenerate {p}" for p in differ]
    return ExportCheck(status="missing" if missing and not differ else "stale", files=tuple(missing + differ),
                       solved=solved, options=options, reason="; ".join(lines) + hint, **base)
