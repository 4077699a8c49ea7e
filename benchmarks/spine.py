"""Solve and evaluation figures for the shipped problems (run by hand, prints a table).

    .venv/bin/python benchmarks/spine.py [--repeat 5]

For each problem in problems/: region count, compile and backend time (median
of --repeat runs), and the exported Python evaluator's per-call time (median
and 99th percentile over 10⁴ random θ in the parameter box).
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from empc_cli.api import export_partition, load_module, solve_problem
from empc_cli.loader import load_problem

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("problems", nargs="*", default=["drone", "double_integrator"])
    args = ap.parse_args()
    print(f"{'problem':<20}{'regions':>8}{'solve s (median)':>18}{'min':>8}{'max':>8}{'eval µs med':>13}{'p99':>8}")
    for name in args.problems:
        problem = load_problem(ROOT / "problems" / f"{name}.yaml")
        times, part = [], None
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            part = solve_problem(problem)
            times.append(time.perf_counter() - t0)
        with tempfile.TemporaryDirectory() as d:
            (path,) = export_partition(part, "python", tiebreak="obj", out_dir=d)
            fn = getattr(load_module(path), name)
            rng = np.random.default_rng(0)
            thetas = problem.theta_lb + rng.random((10_000, problem.n_theta)) * (problem.theta_ub - problem.theta_lb)
            calls = []
            for th in thetas:
                t0 = time.perf_counter_ns()
                fn(th)
                calls.append(time.perf_counter_ns() - t0)
        calls = np.array(calls) / 1e3
        print(f"{name:<20}{part.n_regions:>8}{statistics.median(times):>18.3f}{min(times):>8.3f}{max(times):>8.3f}"
              f"{np.median(calls):>13.1f}{np.percentile(calls, 99):>8.1f}")


if __name__ == "__main__":
    main()
