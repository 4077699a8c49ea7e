"""Where the ``mpqp`` backend's time goes, function by function (run by hand; prints tables, asserts nothing).

    .venv/bin/python benchmarks/breakdown.py                    # di_N2, di_N5, rand_10x2x20, drone
    .venv/bin/python benchmarks/breakdown.py --only drone_xN --runs 3

The programs are those of ``benchmarks/solve.py`` (``--only`` takes its case
names and wildcards, as there). Each program is solved once to warm up, once
under :mod:`cProfile` (without the timers) to count the Python-level function
calls (the backend's own, numpy's, DAQP's and HiGHS's wrappers) per solve
and per region, then ``--runs`` times with the backend's main functions
wrapped in a wall-clock timer (well under a microsecond per call). For each
function the table gives, per solve, its inclusive time, its calls and the
time per call, and its share of the whole solve. Times nest:
``vertex_facts`` includes its Chebyshev ball (``LinearPrograms.ball``) and
its vertex enumeration (``vertices``),
``build_region`` includes ``minimal_rows``, and so on; rows do not add up.

On programs that solve in milliseconds the time is spread over those
calls, not held by any one of them.

Numbers on a shared 2-core machine are noisy; compare shares within one run.
"""

from __future__ import annotations

import argparse
import cProfile
import collections
import importlib
import pstats
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from empc_cli.plugin_api import SolveOptions  # noqa: E402
from empc_cli.registry import default_registry  # noqa: E402
from solve import CASES, select_cases  # noqa: E402

DEFAULT = ("di_N2", "di_N5", "rand_10x2x20", "drone")

#: (module where the name is looked up, attribute path, label): a function imported into another module
#: is wrapped where that module calls it.
TIMED = (
    ("empc_backend_mpqp", "scale_program", "scale_program"),
    ("empc_backend_mpqp.kkt", "LDPEvaluator.__init__", "LDPEvaluator()"),
    ("empc_backend_mpqp.explore", "Explorer.__init__", "Explorer()"),
    ("empc_backend_mpqp.explore", "Explorer.seed_sets", "seed QPs"),
    ("empc_backend_mpqp.explore", "Explorer.run", "exploration"),
    ("empc_backend_mpqp.kkt", "LDPEvaluator.node", "factorize a set"),
    ("empc_backend_mpqp.kkt", "LDPEvaluator.add_children", "A∪{j} updates"),
    ("empc_backend_mpqp.kkt", "LDPEvaluator.remove_children", "A∖{i} updates"),
    ("empc_backend_mpqp.kkt", "LDPEvaluator.swap_children", "swap updates"),
    ("empc_backend_mpqp.explore", "Explorer._test_phi", "classify neighbours"),
    ("empc_backend_mpqp.lp", "FeasibilityTest.test", "LDP test (DAQP)"),
    ("empc_backend_mpqp.pairs", "CoActivity._feasible", "pair test"),
    ("empc_backend_mpqp.explore", "Explorer._dependent_rows", "LICQ: dependent rows (SVD)"),
    ("empc_backend_mpqp.explore", "vertex_facts", "vertex_facts"),
    ("empc_backend_mpqp.lp", "LinearPrograms.ball", "Chebyshev ball (DAQP LP)"),
    ("empc_backend_mpqp.vertices", "vertices", "vertices"),
    ("empc_backend_mpqp", "build_region", "build_region"),
    ("empc_backend_mpqp.regions", "minimal_rows", "minimal_rows"),
    ("empc_backend_mpqp.regions", "_merge_parallel", "parallel-row hash"),
    ("empc_backend_mpqp.regions", "_ray_certified", "ray certificates"),
    ("empc_backend_mpqp.regions", "_nonredundant_daqp", "redundancy tests (DAQP)"),
    ("empc_backend_mpqp.regions", "_critical_region", "law and region object"),
)


def _instrument(acc: collections.Counter, calls: collections.Counter):
    """Wrap every function of :data:`TIMED` in place; returns the function that puts the originals back."""
    undo = []
    for modname, path, label in TIMED:
        owner = importlib.import_module(modname)
        *parents, name = path.split(".")
        for part in parents:
            owner = getattr(owner, part)
        fn = getattr(owner, name)

        def timed(*args, _fn=fn, _label=label, **kwargs):
            t0 = time.perf_counter()
            try:
                return _fn(*args, **kwargs)
            finally:
                acc[_label] += time.perf_counter() - t0
                calls[_label] += 1

        setattr(owner, name, timed)
        undo.append((owner, name, fn))

    def restore():
        for owner, name, fn in reversed(undo):
            setattr(owner, name, fn)

    return restore


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", action="append", help="a case of benchmarks/solve.py (repeatable; shell-style wildcards)")
    ap.add_argument("--runs", type=int, default=20, help="timed solves per program (default: %(default)s)")
    args = ap.parse_args()
    if args.runs < 1:
        ap.error("--runs must be at least 1")
    cases = select_cases(args.only or DEFAULT)
    if not cases:
        ap.error(f"no case matches {args.only}; choose from {', '.join(c.name for c in CASES)}")
    backend = default_registry().get("backend", "mpqp")
    acc, calls = collections.Counter(), collections.Counter()
    for case in cases:
        name = case.name
        prog = case.build()
        if prog.kind != "mpqp":
            print(f"{name}: not an mpQP, skipped")
            continue
        res = backend.solve(prog, SolveOptions())  # warm-up
        n_reg = len(res.regions)
        prof = cProfile.Profile()  # the calls of an uninstrumented solve
        prof.enable()
        backend.solve(prog, SolveOptions())
        prof.disable()
        n_calls = pstats.Stats(prof).total_calls
        acc.clear()
        calls.clear()
        restore = _instrument(acc, calls)
        try:
            t0 = time.perf_counter()
            for _ in range(args.runs):
                backend.solve(prog, SolveOptions())
            total = (time.perf_counter() - t0) / args.runs
        finally:
            restore()
        print(f"\n{name}: {n_reg} regions, {total * 1e3:.2f} ms per solve (mean of {args.runs}), "
              f"{total / max(n_reg, 1) * 1e6:.0f} µs per region; {n_calls} Python function calls per solve, "
              f"{n_calls / max(n_reg, 1):.0f} per region")
        print(f"  {'function':30s} {'ms/solve':>9s} {'share':>6s} {'calls':>8s} {'µs/call':>8s}")
        for label, t in acc.most_common():
            c = calls[label] / args.runs
            print(f"  {label:30s} {t / args.runs * 1e3:9.3f} {t / args.runs / total:6.1%} {c:8.1f} "
                  f"{t / calls[label] * 1e6:8.1f}")


if __name__ == "__main__":
    main()
