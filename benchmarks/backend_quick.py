"""Quick timing of the mpqp backend: prints region counts and seconds.

Run: ``.venv/bin/python benchmarks/backend_quick.py``.  Timings are printed,
never asserted (STYLE.md: timing belongs in a benchmark script).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import conformance_problems as cp  # noqa: E402
from empc_backend_mpqp import backend  # noqa: E402
from empc_cli.plugin_api import SolveOptions  # noqa: E402
from empc_cli.program import MPQP  # noqa: E402


def random_10x3(seed: int = 3) -> MPQP:
    """Random 10-variable, 3-parameter, 30-row mpQP."""
    rng = np.random.default_rng(seed)
    n, p, m = 10, 3, 30
    M = rng.standard_normal((n, n))
    H = M @ M.T + np.eye(n)
    return MPQP.create(H, rng.standard_normal((n, p)), rng.standard_normal(n), rng.standard_normal((m, n)),
                       1 + rng.random(m), rng.standard_normal((m, p)), -np.ones(p), np.ones(p))


def main() -> None:
    problems = [
        ("a7 (n_z=5, 12 rows, p=6)", cp.a7_random().program),
        ("a7 (n_z=5, 16 rows, p=4)", cp.a7_random(rows=8, p=4).program),
        ("random 10 var / 3 par / 30 rows", random_10x3()),
        ("double integrator N=3", cp.double_integrator().program),
    ]
    for label, prog in problems:
        backend.solve(prog, SolveOptions())  # warm up imports and caches
        t = time.perf_counter()
        res = backend.solve(prog, SolveOptions())
        dt = time.perf_counter() - t
        s = res.stats
        print(f"{label:34s} regions={len(res.regions):5d} candidates={s['candidates']:6d} "
              f"explore={s['explore_seconds']:.3f}s build={s['build_seconds']:.3f}s total={dt:.3f}s")


if __name__ == "__main__":
    main()
