"""Per-call time of the generated evaluator, by search strategy (run by hand; prints a table).

Usage (after ``.venv/bin/empc solve problems/drone.yaml problems/flappy.yaml``)::

    .venv/bin/python benchmarks/eval.py [--out out] [--thetas 200] [--tiebreak obj] [--float]
        [--search S ...] [--no-c] [NAME ...]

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

The ``c`` exporter's evaluator (``empc export --target c``), with its
``sequential`` and ``tree`` searches, gets two rows per search and problem
when a C compiler (``cc`` or ``gcc``) is on PATH: ``c ... (ctypes)``, the
per-call time from Python through ctypes (θ passed as a prebuilt C array), with
the same statistics; and ``c ... (in C)``, timed inside C by a small driver
``main()`` compiled with ``-O2`` that calls the function over the same array of θ
in a loop (the best of 7 runs; ``median`` is then the mean over the θ, ``p99``
and ``max/min`` are not measured). ``--float`` times the single-precision export.

For the drone problems (``drone``, ``drone_xN``) each Python search also gets
a row ``<search> (loop θ)``: the same statistics over 200 θ of the drone
scenario's closed loop (``empc simulate``: 20 s, seed 0, every fifth step),
which lie mostly in the thin regions of the active rate limit that uniform θ
seldom reach (``--no-loop`` skips them).

A second table gives, per problem, the tree export's wall time (build and
code generation) and the tree's size from the module's docstring. ``--search``
(repeatable) times only the given strategies, ``--no-c`` skips the C rows.

Timing belongs here, not in the tests; the machine's load moves the figures.
"""

from __future__ import annotations

import argparse
import ctypes
import importlib.util
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from empc_cli.partition import Partition  # noqa: E402
from empc_cli.plugin_api import ExportOptions  # noqa: E402
from empc_exporter_c import exporter as c_exporter  # noqa: E402
from empc_exporter_python import SEARCHES, exporter  # noqa: E402

C_SEARCHES = ("sequential", "tree")   # the c exporter's vectorized search is its sequential scan

_DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "{fn}.h"

/* {fn}_driver FILE REPS: ns per call of {fn}() over the theta in FILE (raw {real}s), best of 7 runs. */
int main(int argc, char **argv)
{{
    FILE *f;
    long size;
    int n, r, i, k;
    {real} *theta, u[{up}_NU];
    double best = 1e300, sink = 0.0;
    if (argc != 3 || (f = fopen(argv[1], "rb")) == NULL) return 2;
    fseek(f, 0, SEEK_END);
    size = ftell(f);
    fseek(f, 0, SEEK_SET);
    n = (int)(size / (long)(sizeof({real}) * {up}_NP));
    theta = malloc(sizeof({real}) * {up}_NP * (size_t)(n > 0 ? n : 1));
    if (theta == NULL || n < 1 || fread(theta, sizeof({real}) * {up}_NP, (size_t)n, f) != (size_t)n) return 2;
    fclose(f);
    for (k = 0; k < 7; ++k) {{
        struct timespec a, b;
        double ns;
        clock_gettime(CLOCK_MONOTONIC, &a);
        for (r = 0; r < atoi(argv[2]); ++r) {{
            for (i = 0; i < n; ++i) {{
                sink += {fn}(theta + {up}_NP * i, u);
                sink += u[0];
            }}
        }}
        clock_gettime(CLOCK_MONOTONIC, &b);
        ns = ((double)(b.tv_sec - a.tv_sec) * 1e9 + (double)(b.tv_nsec - a.tv_nsec)) / ((double)atoi(argv[2]) * n);
        if (ns < best) best = ns;
    }}
    printf("%.3f %g\n", best, sink);
    free(theta);
    return 0;
}}
"""


def c_rows(P, name, tiebreak, thetas, nans, d: Path, single: bool, batch: int, repeats: int, search: str) -> list:
    """Rows for the C evaluator: through ctypes, and timed inside C (empty without a C compiler)."""
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        print("no C compiler (cc or gcc) on PATH: C evaluator not timed", file=sys.stderr)
        return []
    d.mkdir()
    real = "float" if single else "double"
    extra = {"precision": "float", "search": search} if single else {"search": search}
    files = c_exporter.export(P, ExportOptions(name=name, tiebreak=tiebreak, extra=extra))
    for rel, data in files.items():
        (d / rel).write_bytes(data)
    fn = next(rel[:-2] for rel in files if rel.endswith(".h"))
    (d / "driver.c").write_text(_DRIVER.format(fn=fn, up=fn.upper(), real=real))
    subprocess.run([cc, "-std=c99", "-O2", "-shared", "-fPIC", "-o", str(d / "law.so"), str(d / f"{fn}.c")],
                   check=True)
    subprocess.run([cc, "-std=c99", "-O2", "-o", str(d / "driver"), str(d / "driver.c"), str(d / f"{fn}.c")],
                   check=True)
    ctype = ctypes.c_float if single else ctypes.c_double
    law = getattr(ctypes.CDLL(str(d / "law.so")), fn)
    law.restype = ctypes.c_int
    law.argtypes = [ctypes.POINTER(ctype), ctypes.POINTER(ctype)]
    u = (ctype * P.n_u)()

    def via_ctypes(points):
        arrays = [(ctype * P.n_theta)(*t) for t in points]
        return per_theta(lambda th: law(th, u), arrays, batch, repeats)

    def in_c(points):
        path = d / "theta.bin"
        np.asarray(points, dtype=np.float32 if single else np.float64).tofile(path)
        out = subprocess.run([str(d / "driver"), str(path), "2000"], capture_output=True, text=True, check=True)
        return float(out.stdout.split()[0]) * 1e-9

    t = via_ctypes(thetas)
    tn = via_ctypes(nans) if nans else np.array([np.nan])
    label = f"c {search}{' float' if single else ''}"
    return [(name, P.n_regions, f"{label} (ctypes)", np.median(t), np.percentile(t, 99), t.max() / t.min(),
             np.median(tn)),
            (name, P.n_regions, f"{label} (in C)", in_c(thetas), np.nan, np.nan, in_c(nans) if nans else np.nan)]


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
    ap.add_argument("--float", dest="single", action="store_true", help="time the C evaluator in single precision")
    ap.add_argument("--search", action="append", choices=SEARCHES,
                    help="time only this search strategy (repeatable; default: all)")
    ap.add_argument("--no-c", dest="c", action="store_false", help="do not time the C evaluator")
    ap.add_argument("--no-loop", dest="loop", action="store_false",
                    help="do not time the drone problems at closed-loop θ")
    args = ap.parse_args(argv)
    searches = tuple(args.search) if args.search else SEARCHES

    rows, builds, loops = [], [], {}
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
            for search in searches:
                d = Path(tmp) / f"{name}_{search}"
                d.mkdir()
                opts = ExportOptions(name=name, tiebreak=args.tiebreak, extra={"search": search})
                t0 = time.perf_counter()
                (d / f"{name}.py").write_bytes(exporter.export(P, opts)[f"{name}.py"])
                if search == "tree":
                    builds.append((name, P.n_regions, time.perf_counter() - t0, _tree_note(d / f"{name}.py")))
                fn = _load(d / f"{name}.py", name)
                t = per_theta(fn, thetas, args.batch, args.repeats)
                tn = per_theta(fn, nans, args.batch, args.repeats) if outside else np.array([np.nan])
                rows.append((name, P.n_regions, search, np.median(t), np.percentile(t, 99), t.max() / t.min(),
                             np.median(tn)))
                if args.loop and name.startswith("drone"):
                    if name not in loops:
                        loops[name] = loop_thetas(name, fn)
                    t = per_theta(fn, loops[name], args.batch, args.repeats)
                    rows.append((name, P.n_regions, f"{search} (loop θ)", np.median(t), np.percentile(t, 99),
                                 t.max() / t.min(), np.nan))
            for search in (C_SEARCHES if args.c else ()):
                rows += c_rows(P, name, args.tiebreak, thetas, nans, Path(tmp) / f"{name}_c_{search}", args.single,
                               args.batch, args.repeats, search)
    print(f"tiebreak {args.tiebreak}; θ as a list; {args.thetas} θ inside the domain, per-θ median of "
          f"{args.repeats} batches of {args.batch} calls")
    print(f"{'problem':<10}{'regions':>8}  {'evaluator':<20}{'median µs':>10}{'p99 µs':>10}{'max/min':>9}"
          f"{'nan µs':>9}")
    for name, M, search, med, p99, ratio, nan in rows:
        cells = [f"{x:>10.3f}" if np.isfinite(x) else f"{'-':>10}" for x in (med * 1e6, p99 * 1e6)]
        ratio_txt = f"{ratio:>9.2f}" if np.isfinite(ratio) else f"{'-':>9}"
        nan_txt = f"{nan * 1e6:>9.3f}" if np.isfinite(nan) else f"{'-':>9}"
        print(f"{name:<10}{M:>8}  {search:<20}{cells[0]}{cells[1]}{ratio_txt}{nan_txt}")
    if builds:
        print()
        print(f"{'problem':<10}{'regions':>8}  {'tree export s':>13}  tree")
        for name, M, seconds, note in builds:
            print(f"{name:<10}{M:>8}  {seconds:>13.1f}  {note}")
    return 0


def loop_thetas(name: str, law, n: int = 200) -> list:
    """``n`` θ (as lists) of the drone scenario's closed loop with ``law`` (20 s, seed 0), evenly spaced."""
    from empc_cli.loader import load_problem
    from empc_cli.registry import default_registry

    seen = []

    def recording(theta):
        seen.append(list(theta))
        return law(theta)

    plugin = default_registry().get("scenario", "drone")
    plugin.run(load_problem(ROOT / "problems" / f"{name}.yaml"), recording, {"duration": 20.0, "seed": 0})
    step = max(1, len(seen) // n)
    return seen[::step][:n]


def _tree_note(path: Path) -> str:
    """The tree's line from the generated module's docstring (nodes, leaves, depth), or why there is none."""
    lines = [line.strip() for line in path.read_text().split('"""')[1].splitlines()]
    for k, line in enumerate(lines):
        if " nodes" in line and " depth " in line:
            return " ".join(lines[k:k + 2])
        if "tree requested but not built" in line:
            return " ".join(lines[k:k + 2])
    return "-"


if __name__ == "__main__":
    sys.exit(main())
