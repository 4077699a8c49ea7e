"""The enum backend on a hand-made family of fixed-sequence programs (independent of compile)."""

from dataclasses import dataclass

import numpy as np
import pytest

from empc_cli.partition import assemble_partition
from empc_cli.plugin_api import SolveOptions
from empc_cli.program import MPQP, AffineMap, SequenceFamily
from empc_cli.registry import default_registry
from empc_solver_cvxpy import solve_mpqp

SHIFT = (-1.0, 0.5)  # the offset each choice adds


def toy_program(sequence, prefix=False):
    """min ½z² − (θ − Σ shift)z + ½θ², z ≤ 1; choice 1 at step 1 is never feasible when step 0 chose 1."""
    s = sum(SHIFT[c] for c in sequence)
    A, b, S = [[1.0]], [1.0], [[0.0]]
    if tuple(sequence[:2]) == (1, 1):
        A, b, S = [[1.0], [0.0]], [1.0, -1.0], [[0.0], [0.0]]  # 0·z ≤ −1: infeasible for all θ
    if prefix:
        return MPQP.create([[1.0]], [[0.0]], [0.0], A, b, S, [-3.0], [3.0])
    u0 = AffineMap.create([[0.0]], [[0.0]], [float(sequence[0])])
    return MPQP.create([[1.0]], [[-1.0]], [s], A, b, S, [-3.0], [3.0], Y=[[1.0]], u0=u0, input_names=["u"])


@dataclass(frozen=True)
class ToyFamily(SequenceFamily):
    def program(self, sequence):
        return toy_program(sequence)

    def prefix_program(self, prefix):
        return toy_program(prefix, prefix=True)


def family(N=3):
    return ToyFamily(problem=None, choices=((0, 1),) * N, theta_names=("th",), theta_lb=np.array([-3.0]),
                     theta_ub=np.array([3.0]), input_names=("u",), inner_kind="mpqp")


def brute(theta, N=3):
    best = (np.inf, None)
    for code in range(2 ** N):
        seq = tuple((code >> (N - 1 - i)) & 1 for i in range(N))
        status, z, cost = solve_mpqp(toy_program(seq), np.array([theta]))
        if str(status).endswith("OPTIMAL") and cost < best[0] - 1e-12:
            best = (cost, seq)
    return best


def test_enum_prunes_and_matches_brute_force():
    backend = default_registry().get("backend", "enum")
    res = backend.solve(family(), SolveOptions())
    assert res.stats["sequences_total"] == 8
    assert res.stats["sequences_feasible"] == 6  # (1, 1, *) pruned at the prefix (1, 1)
    assert res.stats["pruned_prefixes"] == 1
    part = assemble_partition("toy", family(), res.regions, continuous=False)
    assert {r.sequence for r in part.regions} == {s for s in
            [(a, b, c) for a in (0, 1) for b in (0, 1) for c in (0, 1)] if s[:2] != (1, 1)}
    for theta in np.linspace(-3, 3, 61):
        cost, seq = brute(theta)
        assert part.cost([theta], "obj") == pytest.approx(cost, abs=1e-9)
        assert part.evaluate([theta], "obj")[0] == seq[0]


def test_enum_parallel_identical():
    backend = default_registry().get("backend", "enum")
    serial = backend.solve(family(), SolveOptions(jobs=1))
    parallel = backend.solve(family(), SolveOptions(jobs=2))
    assert [r.extra["sequence"] for r in serial.regions] == [r.extra["sequence"] for r in parallel.regions]
    for a, b in zip(serial.regions, parallel.regions):
        np.testing.assert_array_equal(a.H, b.H)
        np.testing.assert_array_equal(a.K, b.K)


def test_enum_refuses_too_many_sequences(monkeypatch):
    import empc_backend_enum

    from empc_cli.errors import BackendError

    monkeypatch.setattr(empc_backend_enum, "MAX_SEQUENCES", 4)
    backend = default_registry().get("backend", "enum")
    with pytest.raises(BackendError, match=r"enum: more than 4 feasible mode sequences \(of 8\)"):
        backend.solve(family(), SolveOptions())
