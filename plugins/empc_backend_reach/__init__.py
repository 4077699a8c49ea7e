"""Backend ``reach``: exact explicit laws of integer-valued hybrid problems by dynamic programming.

For problems whose states take integer values only (``type: integer`` on every
state; PWA or LTI dynamics with integer coefficients, binary or bounded
integer inputs, 1- or ∞-norm costs) the reachable states form a finite
lattice, and the MPC problem

    J*(x) = min Σ_{k<N} ℓ_k(x_k, u_k) + ℓ_N(x_N)   s.t. dynamics, domains, constraints

is solved *exactly* by backward dynamic programming on that lattice,
V_N = ℓ_N on the admissible terminal states, V_k(x) = min over admissible
(mode, u) of ℓ_k(x, u) + V_{k+1}(x⁺), with no enumeration of mode sequences:
N steps of work on the lattice instead of (choices)^N sequences. The optimal
first input u_0*(x) (ties: the first in the order of :func:`choices`, i.e.
inputs in increasing lexicographic order, then modes in file order) and
J*(x) are then compressed into polyhedral regions of θ (see
:mod:`empc_backend_reach.compress`) on which both are constant; between
lattice points the regions tile the space, so the law is exact on every
integer θ and defined on the whole box (NaN outside the feasible set).

Structure the DP exploits (all detected from the problem, none assumed):

* **Exogenous states**: a state whose update depends on no input and on no
  state that does is *exogenous* (a clock such as a pipe's position, a
  constant such as a preview). Exogenous states that never change and appear
  in rows together with other states are *vectorised*: the DP runs on all
  their values at once, packed as bits. The other exogenous states are
  *looped*: one DP per value of them, and DPs whose step-by-step constraints
  are identical are shared.
* **Viability**: when every cost term after step 0 is zero, V_k for k ≥ 1 is
  only "feasible or not", and the DP runs on bitsets (8 lattice points per
  byte, one gather and two bitwise operations per choice and step).

Limits (each a one-line :class:`BackendError`): every state integer, with
finite bounds (``constraints.states`` at every step 1..N, or a fixed value)
for each state that is not exogenous; no Δu formulation; no free reference;
fixed references and weights are arbitrary; at most :data:`MAX_LATTICE`
lattice points per DP and :data:`MAX_LOOPS` looped values.
"""

from __future__ import annotations

import time

import numpy as np

from empc_cli import __version__
from empc_cli.errors import BackendError
from empc_cli.plugin_api import BackendResult, Capabilities, SolveOptions

from .compress import compress
from .lattice import Lattice, solve_lattice

MAX_LATTICE = 20_000_000   # lattice points of one DP (non-exogenous states × vectorised values)
MAX_LOOPS = 100_000        # values of the looped exogenous states


class ReachBackend:
    """Dynamic programming on the integer state lattice (see the module docstring)."""

    name = "reach"
    version = __version__
    capabilities = Capabilities(
        programs=frozenset({"sequences"}),
        requires=("highspy",),
        notes="integer-valued hybrid problems: exact DP on the state lattice, no sequence enumeration",
    )

    def solve(self, family, options: SolveOptions, progress=None) -> BackendResult:
        if getattr(family, "kind", None) != "sequences" or not hasattr(family, "problem"):
            raise BackendError("reach: expects a hybrid problem (a family of fixed-sequence programs)")
        t0 = time.perf_counter()
        lattice = Lattice.from_problem(family.problem, max_points=MAX_LATTICE, max_loops=MAX_LOOPS)
        labels, table, stats = solve_lattice(lattice, progress=progress)
        t1 = time.perf_counter()
        regions, cstats = compress(lattice, labels, table, options.tolerances)
        stats.update(cstats)
        stats.update(
            regions=len(regions),
            dp_seconds=round(t1 - t0, 6),
            compress_seconds=round(time.perf_counter() - t1, 6),
            seconds=round(time.perf_counter() - t0, 6),
            unique_optimizer=False,
            continuous=False,
            non_overlapping=True,  # the regions tile θ: first-region and obj tiebreaks agree
        )
        return BackendResult(regions=regions, stats=stats)


backend = ReachBackend()
