"""The degenerate ∞-norm double integrator by horizon (run by hand, prints a table).

    .venv/bin/python benchmarks/mplp_degenerate.py [N ...]       (default: 2 3 4 5)
    .venv/bin/python benchmarks/mplp_degenerate.py --explorer mpqp 2 3   (the regularised mpQP route)
    .venv/bin/python benchmarks/mplp_degenerate.py --explorer mpqp --perturb 0 3   (… on the exact problem)

For each horizon: regions, solve time, candidate active sets (geometric
explorer: sets built at points; mpQP route: sets tested), and a coverage
check on 4000 uniform samples against scipy's HiGHS LP (holes: LP-feasible θ
in no region; wrong: a containing region whose law is not LP-optimal, or a
region containing an LP-infeasible θ).
"""

from __future__ import annotations

import argparse
import re
import time
from pathlib import Path

import numpy as np
from scipy.optimize import linprog

from empc_cli.compile import compile_problem
from empc_cli.loader import load_problem_text
from empc_cli.plugin_api import SolveOptions
from empc_cli.registry import default_registry

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("horizons", nargs="*", type=int, default=[2, 3, 4, 5])
    ap.add_argument("--explorer", choices=["auto", "geometric", "mpqp"], default=None,
                    help="mplp explorer option (default: the backend's, geometric here)")
    ap.add_argument("--perturb", type=float, default=None, help="mplp perturb option of the mpQP route")
    ap.add_argument("--samples", type=int, default=4000)
    args = ap.parse_args()
    text = (ROOT / "problems" / "double_integrator_inf.yaml").read_text()
    backend = default_registry().get("backend", "mplp")
    extra = {} if args.perturb is None else {"perturb": args.perturb}
    if args.explorer is not None:
        extra["explorer"] = args.explorer
    print(f"{'N':>3}{'regions':>9}{'seconds':>10}{'candidates':>12}{'feasible':>10}{'holes':>7}{'wrong':>7}")
    for N in args.horizons:
        prog = compile_problem(load_problem_text(re.sub(r"^horizon:\s*\d+", f"horizon: {N}", text, flags=re.M),
                                                 f"double_integrator_inf_N{N}.yaml"))
        t0 = time.perf_counter()
        res = backend.solve(prog, SolveOptions(extra=extra))
        dt = time.perf_counter() - t0
        rng = np.random.default_rng(1)
        feasible = holes = wrong = 0
        for _ in range(args.samples):
            th = prog.theta_lb + rng.random(prog.n_theta) * (prog.theta_ub - prog.theta_lb)
            lp = linprog(prog.c, A_ub=prog.A, b_ub=prog.b + prog.S @ th, bounds=[(None, None)] * prog.n_z, method="highs")
            inside = [r for r in res.regions if np.all(r.H @ th <= r.h + 1e-8)]
            if lp.status != 0:
                wrong += bool(inside)
                continue
            feasible += 1
            if not inside:
                holes += 1
            elif any(abs(prog.c @ (r.K @ th + r.k) - lp.fun) > 1e-7 * max(1.0, abs(lp.fun)) for r in inside):
                wrong += 1
        print(f"{N:>3}{len(res.regions):>9}{dt:>10.2f}{res.stats.get('candidates', 0):>12}{feasible:>10}{holes:>7}{wrong:>7}")


if __name__ == "__main__":
    main()
