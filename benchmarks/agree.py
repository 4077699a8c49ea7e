"""Do the three Python point-location strategies agree? (run by hand; prints counts, asserts nothing)

For each problem: solve it (or use ``out/<name>.partition.npz`` when fresh),
export it with ``--search sequential``, ``vectorized`` and ``tree`` (obj
tiebreak) into a temporary directory, and evaluate all three on N points:
70 % uniform in the parameter box grown by 5 % on every side, 30 % on region
facets (from a region's interior point along a random direction to the first
facet it meets, then exactly there and 1e-9 to either side). Prints, per
pair, the points where the answers are not bitwise equal (NaN pattern or
value) and the largest |Δu| among them.

    python benchmarks/agree.py drone flappy            # 100 000 points each
    python benchmarks/agree.py drone --points 20000
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _module(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(f"{name}_{path.parent.name}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return getattr(mod, name)


def points(P, n: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lb, ub = np.asarray(P.theta_lb, float), np.asarray(P.theta_ub, float)
    w = ub - lb
    n_facet = int(0.3 * n)
    X = [lb - 0.05 * w + rng.random((n - n_facet, lb.size)) * 1.1 * w]
    pts = []
    while len(pts) < n_facet:
        r = P.regions[rng.integers(P.n_regions)]
        d = rng.standard_normal(lb.size) * w
        Hd, slack = r.H @ d, r.h - r.H @ r.point
        pos = Hd > 1e-14
        if not pos.any():
            continue
        t = float(np.min(slack[pos] / Hd[pos]))
        pts.extend(r.point + (t + e) * d for e in (-1e-9, 0.0, 1e-9))
    X.append(np.array(pts[:n_facet]))
    return np.vstack(X)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("problems", nargs="+", help="names of problems/<name>.yaml")
    ap.add_argument("--points", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    from empc_cli.api import render_export, solve_problem
    from empc_cli.loader import load_problem

    for name in args.problems:
        problem = load_problem(ROOT / "problems" / f"{name}.yaml")
        P = solve_problem(problem)
        funcs = {}
        with tempfile.TemporaryDirectory() as tmp:
            for search in ("sequential", "vectorized", "tree"):
                d = Path(tmp) / search
                d.mkdir()
                files = render_export(P, "python", tiebreak="obj", extra={"search": search})
                for fname, data in files.items():
                    (d / fname).write_bytes(data)
                funcs[search] = _module(d / f"{name}.py", name)
            X = points(P, args.points, args.seed)
            for other in ("vectorized", "tree"):
                differ, worst = 0, 0.0
                for x in X:
                    a, b = funcs["sequential"](x), funcs[other](x)
                    if np.array_equal(np.isnan(a), np.isnan(b)) and (np.isnan(a).all() or np.array_equal(a, b)):
                        continue
                    differ += 1
                    if not (np.isnan(a).any() or np.isnan(b).any()):
                        worst = max(worst, float(np.max(np.abs(a - b))))
                print(f"{name}: {len(X)} points, {P.n_regions} regions; sequential vs {other}: "
                      f"{differ} differ, largest |Δu| {worst:.3g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
