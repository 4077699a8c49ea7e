"""Scaling study of the offline solve (run by hand; prints tables, asserts nothing).

    .venv/bin/python benchmarks/scaling.py                  # flappy N = 5..8, jobs 1 and 2; mpQPs by size
    .venv/bin/python benchmarks/scaling.py --max-n 10       # up to N = 10 (1024 sequences; minutes)
    .venv/bin/python benchmarks/scaling.py --only hybrid    # or: --only mpqp

**Hybrid** (``enum`` backend): problems/flappy.yaml with the horizon
substituted, N = 5 .. ``--max-n``, solved serially and with ``--jobs`` local
worker processes (default 2): feasible sequences (of 2^N), regions, seconds,
and the speed-up of the parallel run over the serial one, measured back to
back. The parallel partition is checked to be the serial one (same regions
in the same order, identical arrays).

**mpQP** (``mpqp`` backend): seeded random mpQPs (``H = M'M + I``; F, c, A, S
standard normal; b = 1 + U(0, 1); Θ = [−1, 1]^p, the generator of
benchmarks/solve.py) of growing size: regions, seconds and microseconds per
region, so the cost per region shows how the explorer scales with the
partition's size; then (up to ``--mpqp-parallel-max`` regions) the same solve
with ``--jobs`` workers — the frontier in batches and the region build in the
workers — its speed-up and whether its regions are the serial ones.

Numbers on a shared 2-core machine are noisy; compare ratios within one run.
"""

from __future__ import annotations

import argparse
import re
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from empc_cli.api import solve_problem  # noqa: E402
from empc_cli.loader import load_problem_text  # noqa: E402
from empc_cli.plugin_api import SolveOptions  # noqa: E402
from empc_cli.registry import default_registry  # noqa: E402

RANDOM = [(8, 2, 16, 11), (10, 2, 20, 1), (10, 3, 30, 2), (12, 3, 36, 12), (15, 4, 40, 13), (20, 4, 40, 3)]


def flappy(N: int):
    text = (ROOT / "problems" / "flappy.yaml").read_text(encoding="utf-8")
    text = re.sub(r"^horizon:\s*\d+", f"horizon: {N}", text, flags=re.M)
    return load_problem_text(text, f"flappy_N{N}.yaml")


def same(a, b) -> bool:
    if a.n_regions != b.n_regions:
        return False
    return all(ra.sequence == rb.sequence and all(np.array_equal(getattr(ra, f), getattr(rb, f))
                                                   for f in ("H", "h", "F", "g", "alpha"))
               for ra, rb in zip(a.regions, b.regions))


def hybrid(max_n: int, jobs: int) -> None:
    print(f"hybrid: flappy, enum backend, serial vs --jobs {jobs}")
    print(f"{'N':>3}{'sequences':>12}{'regions':>9}{'serial s':>10}{'jobs s':>9}{'speed-up':>10}  identical")
    for N in range(5, max_n + 1):
        problem = flappy(N)
        t0 = time.perf_counter()
        a = solve_problem(problem, options=SolveOptions())
        ts = time.perf_counter() - t0
        t0 = time.perf_counter()
        b = solve_problem(problem, options=SolveOptions(jobs=jobs))
        tp = time.perf_counter() - t0
        st = a.metadata["stats"]
        print(f"{N:>3}{st['sequences_feasible']:>7}/{2 ** N:<4}{a.n_regions:>9}{ts:>10.2f}{tp:>9.2f}{ts / tp:>10.2f}"
              f"  {'yes' if same(a, b) else 'NO'}", flush=True)


def same_regions(a, b) -> bool:
    return len(a) == len(b) and all(ra.active == rb.active and all(np.array_equal(getattr(ra, f), getattr(rb, f))
                                                                   for f in ("H", "h", "K", "k", "point"))
                                    for ra, rb in zip(a, b))


def mpqp(jobs: int, max_regions_parallel: int) -> None:
    from solve import _random_mpqp

    backend = default_registry().get("backend", "mpqp")
    print(f"mpqp: seeded random mpQPs (n_z x n_theta x rows), serial vs --jobs {jobs}")
    print(f"{'problem':<16}{'regions':>9}{'serial s':>10}{'us/region':>11}{'jobs s':>9}{'speed-up':>10}  identical")
    for n_z, p, m, seed in RANDOM:
        prog = _random_mpqp(n_z, p, m, seed)
        t0 = time.perf_counter()
        res = backend.solve(prog, SolveOptions())
        dt = time.perf_counter() - t0
        M = len(res.regions)
        line = f"{f'rand_{n_z}x{p}x{m}':<16}{M:>9}{dt:>10.2f}{1e6 * dt / max(M, 1):>11.0f}"
        if jobs > 1 and M <= max_regions_parallel:
            t0 = time.perf_counter()
            par = backend.solve(prog, SolveOptions(jobs=jobs))
            tp = time.perf_counter() - t0
            line += f"{tp:>9.2f}{dt / tp:>10.2f}  {'yes' if same_regions(res.regions, par.regions) else 'NO'}"
        print(line, flush=True)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--max-n", type=int, default=8, help="largest flappy horizon (default: %(default)s)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes of the parallel run (default: %(default)s)")
    ap.add_argument("--only", choices=("hybrid", "mpqp"))
    ap.add_argument("--mpqp-parallel-max", type=int, default=5000,
                    help="run the mpQP --jobs comparison only up to this many regions (default: %(default)s)")
    args = ap.parse_args(argv)
    if args.only in (None, "hybrid"):
        hybrid(args.max_n, args.jobs)
    if args.only in (None, "mpqp"):
        mpqp(args.jobs, args.mpqp_parallel_max)
    return 0


if __name__ == "__main__":
    sys.exit(main())
