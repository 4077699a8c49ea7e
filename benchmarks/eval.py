"""Per-call time of the generated evaluator, by search strategy (run by hand; prints a table).

Usage (after ``.venv/bin/empc solve problems/drone.yaml problems/flappy.yaml``)::

    .venv/bin/python benchmarks/eval.py [--out out] [--thetas 200] [--tiebreak obj] [NAME ...]

For every partition ``out/<NAME>.partition.npz`` (default: drone and flappy)
and every search strategy the ``python`` exporter offers, the evaluator is
generated into a temporary directory and imported, then called with θ as a
plain list (the cheapest input). θ are drawn uniformly (seed 0) from the
parameter box and kept where the law is defined, so the figures are for calls
that return a law; NaN calls are timed separately. For each θ the script takes
the median of several timed batches; it reports, over the θ:

* ``median``: the median per-call time;
* ``p99``: the 99th percentile of the per-θ medians;
* ``max/min``: the ratio of the slowest to the fastest per-θ median — how much
  the call time depends on where θ is (the paper's real-time concern);
* ``nan``: the median per-call time at θ outside every region.

Timing belongs here, not in the tests; the machine's load moves the figures.
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from empc_cli.partition import Partition  # noqa: E402
from empc_cli.plugin_api import ExportOptions  # noqa: E402
from empc_exporter_python import SEARCHES, exporter  # noqa: E402


def _load(path: Path, name: str):
    spec = importlib.util.spec_from_file_location(f"_bench_{name}_{path.parent.name}", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return getattr(mod, name)


def per_theta(fn, thetas, batch: int, repeats: int) -> np.ndarray:
    """Median seconds per call of ``fn(theta)`` for each θ (``repeats`` batches of ``batch`` calls)."""
    out = np.empty(len(thetas))
    clock = time.perf_counter
    for j, theta in enumerate(thetas):
        fn(theta)  # warm
        runs = []
        for _ in range(repeats):
            t0 = clock()
            for _ in range(batch):
                fn(theta)
            runs.append((clock() - t0) / batch)
        out[j] = float(np.median(runs))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("names", nargs="*", default=["drone", "flappy"])
    ap.add_argument("--out", default=str(ROOT / "out"))
    ap.add_argument("--thetas", type=int, default=200, help="number of θ (inside the law's domain)")
    ap.add_argument("--tiebreak", default="obj", choices=("first-region", "obj"))
    ap.add_argument("--batch", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args(argv)

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.names:
            path = Path(args.out) / f"{name}.partition.npz"
            if not path.exists():
                print(f"{path}: missing; run `.venv/bin/empc solve problems/{name}.yaml` first", file=sys.stderr)
                return 2
            P = Partition.load(path)
            rng = np.random.default_rng(0)
            cand = rng.uniform(P.theta_lb, P.theta_ub, size=(20 * args.thetas, P.n_theta))
            inside = [t for t in cand if P.select(t, args.tiebreak) is not None]
            outside = [t for t in cand if P.select(t, args.tiebreak) is None]
            thetas = [t.tolist() for t in inside[:args.thetas]]
            nans = [t.tolist() for t in outside[:max(1, args.thetas // 10)]]
            for search in SEARCHES:
                d = Path(tmp) / f"{name}_{search}"
                d.mkdir()
                opts = ExportOptions(name=name, tiebreak=args.tiebreak, extra={"search": search})
                (d / f"{name}.py").write_bytes(exporter.export(P, opts)[f"{name}.py"])
                fn = _load(d / f"{name}.py", name)
                t = per_theta(fn, thetas, args.batch, args.repeats)
                tn = per_theta(fn, nans, args.batch, args.repeats) if outside else np.array([np.nan])
                rows.append((name, P.n_regions, search, np.median(t), np.percentile(t, 99), t.max() / t.min(),
                             np.median(tn)))
    print(f"tiebreak {args.tiebreak}; θ as a list; {args.thetas} θ inside the domain, per-θ median of "
          f"{args.repeats} batches of {args.batch} calls")
    print(f"{'problem':<10}{'regions':>8}  {'search':<12}{'median µs':>10}{'p99 µs':>10}{'max/min':>9}{'nan µs':>9}")
    for name, M, search, med, p99, ratio, nan in rows:
        print(f"{name:<10}{M:>8}  {search:<12}{med * 1e6:>10.2f}{p99 * 1e6:>10.2f}{ratio:>9.2f}{nan * 1e6:>9.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
