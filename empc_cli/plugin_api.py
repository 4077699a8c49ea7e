"""The plugin contract: four kinds, each a small Protocol.

A plugin is a module exposing one object (an instance satisfying the kind's
Protocol), registered under the kind's entry-point group; the entry-point name
is the CLI name (``--backend mpqp``, ``--target python``, ``--solver cvxpy``).
First-party plugins in ``plugins/`` register through the same groups.

=============  ==================  ================================================
kind           entry-point group   Protocol
=============  ==================  ================================================
backend        ``empc.backends``   :class:`Backend` — program → critical regions
exporter       ``empc.exporters``  :class:`Exporter` — partition → files
solver         ``empc.solvers``    :class:`OnlineSolver` — (problem, θ) → optimum
scenario       ``empc.scenarios``  :class:`Scenario` — closed loop with a law
=============  ==================  ================================================

Every plugin object has ``name``, ``version`` and ``capabilities``
(:class:`Capabilities`): what it accepts, declared as data, checked by the core
before dispatch.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Protocol, runtime_checkable

import numpy as np

GROUPS = {
    "backend": "empc.backends",
    "exporter": "empc.exporters",
    "solver": "empc.solvers",
    "scenario": "empc.scenarios",
}


@dataclass(frozen=True)
class Capabilities:
    """What a plugin accepts, as data.

    ``programs``: canonical program kinds a backend solves (``"mpqp"``, ...).
    ``problems``: problem kinds an online solver or scenario handles
    (``"lti-quadratic"``, ...). ``targets``: languages an exporter writes.
    ``tiebreaks``: tiebreak rules an exporter implements. ``requires``:
    importable modules it needs (checked before use, named in the error).
    """

    programs: frozenset = frozenset()
    problems: frozenset = frozenset()
    targets: frozenset = frozenset()
    tiebreaks: frozenset = frozenset()
    requires: tuple = ()
    notes: str = ""

    def summary(self) -> str:
        parts = []
        for label, items in (("programs", self.programs), ("problems", self.problems),
                             ("targets", self.targets), ("tiebreaks", self.tiebreaks)):
            if items:
                parts.append(f"{label}: {', '.join(sorted(items))}")
        if self.requires:
            parts.append(f"requires: {', '.join(self.requires)}")
        return "; ".join(parts)


# --------------------------------------------------------------------- backend
@dataclass(frozen=True)
class Tolerances:
    """The tolerance ladder (recorded in every partition's provenance).

    zero < lex < abs < rel; ``region`` is the Chebyshev diameter (in scaled
    parameters θ̃ ∈ [−1, 1]^p) below which a region counts as lower-dimensional;
    ``contain`` is the containment slack evaluators accept. Keep
    ``region ≤ contain``: a discarded sliver is then thinner than the slack
    with which its neighbours are tested, so discarding it leaves no hole.
    """

    zero: float = 1e-12
    lex: float = 1e-10
    abs: float = 1e-8
    rel: float = 1e-6
    region: float = 1e-8
    contain: float = 1e-8

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in ("zero", "lex", "abs", "rel", "region", "contain")}


@dataclass(frozen=True)
class SolveOptions:
    """Options every backend receives. ``extra`` carries backend-specific ones."""

    tolerances: Tolerances = Tolerances()
    jobs: int = 1
    max_regions: int | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)
    executor: str = "local"          # "local" (jobs processes) or "dask" (see empc_cli.executors)
    scheduler: str | None = None     # the dask.distributed scheduler address, tcp://HOST:PORT


ProgressCallback = Callable[[int, int], None]
"""``progress(regions_found, frontier_size)`` — called by backends now and then."""


@dataclass
class BackendResult:
    """Critical regions (:class:`empc_cli.program.CriticalRegion`) and statistics."""

    regions: list
    stats: dict = field(default_factory=dict)


@runtime_checkable
class Backend(Protocol):
    """Computes the explicit solution of a canonical program."""

    name: str
    version: str
    capabilities: Capabilities

    def solve(self, program, options: SolveOptions, progress: ProgressCallback | None = None) -> BackendResult:
        """Return every full-dimensional critical region of ``program``."""
        ...


# -------------------------------------------------------------------- exporter
@dataclass(frozen=True)
class ExportOptions:
    """How to write a partition: tiebreak rule, containment tolerance, module name."""

    name: str
    tiebreak: str = "obj"
    tolerance: float = 1e-8
    source_sha256: str = ""
    extra: Mapping[str, Any] = field(default_factory=dict)


@runtime_checkable
class Exporter(Protocol):
    """Turns a partition into source files (the core writes them atomically)."""

    name: str
    version: str
    capabilities: Capabilities

    def export(self, partition, options: ExportOptions) -> dict:
        """Return ``{relative file name: bytes}``; deterministic for equal input."""
        ...


# -------------------------------------------------------------- online solver
class Status(enum.Enum):
    """Outcome of an online solve, mapped from each solver's native codes."""

    OPTIMAL = "optimal"
    INFEASIBLE = "infeasible"
    UNBOUNDED = "unbounded"
    ERROR = "error"


@dataclass(frozen=True)
class OnlineResult:
    """An online solution at one θ: status, applied input u0, cost, input sequence."""

    status: Status
    u0: np.ndarray | None = None
    cost: float | None = None
    inputs: np.ndarray | None = None
    message: str = ""


@runtime_checkable
class OnlineSolver(Protocol):
    """Solves the MPC problem online at a given parameter value."""

    name: str
    version: str
    capabilities: Capabilities

    def available(self) -> bool:
        """Whether the modules this solver needs can be imported."""
        ...

    def solve(self, problem, theta: np.ndarray, u0: np.ndarray | None = None) -> OnlineResult:
        """Solve ``problem`` (an :class:`empc_cli.problem.Problem`) at θ; with ``u0``, the first input is fixed to it."""
        ...


# -------------------------------------------------------------------- scenario
@runtime_checkable
class Scenario(Protocol):
    """A closed-loop simulation that drives an evaluator ``u = law(θ)``."""

    name: str
    version: str
    capabilities: Capabilities

    def run(self, problem, law: Callable[[np.ndarray], np.ndarray], options: Mapping[str, Any]) -> dict:
        """Simulate and return a summary (scores, errors, timings).

        With ``options["trace"]`` true the result also holds ``"trace"``, the
        time series of the run (of the first game or episode) for ``empc
        simulate --trace FILE.json`` and ``empc plot --trace FILE.json``::

            {"title": str, "x": {"label": str, "values": [float, ...]},
             "series": [{"label": str, "values": [float, ...], "panel": int, "step": bool}, ...]}

        Series with the same ``panel`` share one subplot (panels top to
        bottom in increasing order); ``step`` draws a piecewise-constant
        signal (an input held over a period).
        """
        ...
