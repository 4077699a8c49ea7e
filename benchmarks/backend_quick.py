"""Quick timing of the mpqp backend: region counts, candidates and seconds, with and without the vertex filter.

Run: ``.venv/bin/python benchmarks/backend_quick.py`` (``--repeat N``: best of N
runs, default 5).  Each problem is solved with the default ``neighbours:
"touching"`` (a full-dimensional region with at most four free parameters
moves only along the rows that touch it) and with ``neighbours: "all"``
(every neighbour tested), alternately in one process, and the two partitions
are compared (same active sets).  Timings are printed, never asserted
(STYLE.md: timing belongs in a benchmark script).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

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


def _problem(path: str, horizon: int | None = None):
    """The compiled program of a shipped problem file (horizon substituted)."""
    import re

    from empc_cli.compile import compile_problem
    from empc_cli.loader import load_problem_text

    text = (ROOT / "problems" / path).read_text(encoding="utf-8")
    if horizon is not None:
        text = re.sub(r"^horizon:\s*\d+", f"horizon: {horizon}", text, flags=re.M)
    return compile_problem(load_problem_text(text, path))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="runs per variant; the fastest is printed (default: %(default)s)")
    args = ap.parse_args()
    problems = [
        ("a7 (n_z=5, 12 rows, p=6)", cp.a7_random().program),
        ("a7 (n_z=5, 16 rows, p=4)", cp.a7_random(rows=8, p=4).program),
        ("random 10 var / 3 par / 30 rows", random_10x3()),
        ("double integrator N=3", cp.double_integrator().program),
        ("double_integrator.yaml N=10", _problem("double_integrator.yaml", 10)),
        ("drone.yaml (p=5)", _problem("drone.yaml")),
    ]
    print(f"{'problem':34s} {'neighbours':10s} {'regions':>7s} {'candidates':>10s} {'LDP tests':>9s} "
          f"{'explore s':>9s} {'build s':>8s} {'total s':>8s}")
    for label, prog in problems:
        best = {}
        for _ in range(args.repeat):
            for mode in ("touching", "all"):
                t = time.perf_counter()
                res = backend.solve(prog, SolveOptions(extra={"neighbours": mode}))
                dt = time.perf_counter() - t
                if mode not in best or dt < best[mode][0]:
                    best[mode] = (dt, res)
        for mode in ("touching", "all"):
            dt, res = best[mode]
            s = res.stats
            print(f"{label:34s} {mode:10s} {len(res.regions):7d} {s['candidates']:10d} {s['ldp_tests']:9d} "
                  f"{s['explore_seconds']:9.3f} {s['build_seconds']:8.3f} {dt:8.3f}")
        same = [r.active for r in best["touching"][1].regions] == [r.active for r in best["all"][1].regions]
        print(f"{'':34s} touching/all = {best['touching'][0] / best['all'][0]:.2f}, same active sets: {same}")


if __name__ == "__main__":
    main()
