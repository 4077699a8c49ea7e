"""Offline solve time and correctness, empc beside PPOPT (run by hand, prints a table; not a test).

    pip install -e '.[bench]'
    .venv/bin/python benchmarks/solve.py                 # every problem (several minutes)
    .venv/bin/python benchmarks/solve.py --quick         # a small subset
    .venv/bin/python benchmarks/solve.py --only drone_xN --only 'di_N1*'
    .venv/bin/python benchmarks/solve.py --algorithms '' --jobs 2   # empc only, 2 worker processes

Problems: the double integrator (problems/double_integrator.yaml) with the
horizon substituted (N = 2, 5, 10, 15, 20), problems/drone.yaml,
problems/drone_xN.yaml (the drone with the terminal state bounded too), five
seeded random mpQPs spanning n_z 10–30, n_θ 2–6 and 20–60 rows
(``rand_<n_z>x<n_θ>x<rows>``: H = M'M + I; F, c, A, S standard normal;
b = 1 + U(0, 1) so θ = 0 is feasible; Θ = [−1, 1]^p) and the
∞-norm double integrator (problems/double_integrator_inf.yaml, N = 3, 5), an
mpLP solved by empc's ``mplp`` backend and by PPOPT's algorithms on an
``MPLP_Program``.

Each program is built with empc's API (``load_problem_text`` →
``compile_problem``) and handed, unchanged, to both tools:

* empc: ``default_registry().get("backend", "mpqp" | "mplp").solve(program, SolveOptions())``;
* PPOPT (PyPI ``ppopt``, the ``bench`` extra): empc's
  ``min ½z'Hz + (Fθ+c)'z + ½θ'Yθ + d'θ + r  s.t.  A z ≤ b + Sθ (eq rows: =),  CRa θ ≤ CRb``
  is PPOPT's ``min ½x'Qx + θ'H'x + c'x + c_c + c_t'θ + ½θ'Q_tθ  s.t.  Ax ≤ b + Fθ,  A_t θ ≤ b_t``
  term by term: ``MPQP_Program(A=A, b=b, c=c, H=F, Q=H, A_t=CRa, b_t=CRb, F=S,
  c_c=r, c_t=d, Q_t=Y, equality_indices=flatnonzero(eq))`` (``MPLP_Program``
  without Q for the mpLP). CRa/CRb hold the θ box rows (and any extra Θ rows).
  Then ``solve_mpqp(program, mpqp_algorithm.<name>)`` for each algorithm of
  ``--algorithms`` (default: the serial ones, combinatorial, graph,
  combinatorial_graph and geometric; the parallel variants can be named too).
  The time covers building the ``MPQP_Program`` (PPOPT's constraint
  preprocessing) and ``solve_mpqp``.

PPOPT's sub-solvers: by default (``--ppopt-solvers free``) its ``Solver`` uses
GLPK through cvxopt for LPs and DAQP for QPs (both open source; cvxopt is in the
``bench`` extra). A few PPOPT routines call Gurobi regardless of the
``Solver`` (e.g. some Chebyshev-ball LPs); those run on the size-limited,
non-production licence bundled with the ``gurobipy`` wheel that ppopt depends
on, which suffices for these small LPs. ``--ppopt-solvers gurobi`` routes
every LP and QP to Gurobi (slower here: per-model overhead).

Every PPOPT algorithm runs in a child process (own process group) with a
timeout (``--timeout``, default 120 s per run, 30 s with ``--quick``) and is
reported as "timeout"; exceptions are reported, not fatal. Wall time: the median of 3 runs, or 1 run
when the first run exceeds 30 s. ``ratio`` is empc's time over the fastest
PPOPT algorithm that finished.

Correctness, on ``--samples`` (2000) θ uniform in the box, against an online
solve of the same program (DAQP for the QP, scipy's HiGHS for the LP). A θ lies
in a region when every row-normalised inequality holds within 1e-7.

* ``holes``: the program is feasible at θ but no region contains it;
* ``wrong``: a containing region's law z = Kθ + k differs from the online
  optimiser by more than 1e-5·max(1, ‖z*‖∞) in any entry (QP; the whole z,
  which fixes u0), or (LP, whose optimiser need not be unique) its z violates a
  constraint by more than 1e-6·max(1, |rhs|) or its cost exceeds the LP optimum
  by more than 1e-6·max(1, |J*|);
* ``infeas``: a region contains a θ at which the program is infeasible.
"""

from __future__ import annotations

import argparse
import fnmatch
import multiprocessing as mp
import os
import re
import signal
import statistics
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import daqp
import numpy as np
from scipy.optimize import linprog

from empc_cli.compile import compile_problem
from empc_cli.loader import load_problem, load_problem_text
from empc_cli.plugin_api import SolveOptions
from empc_cli.program import MPQP
from empc_cli.registry import default_registry

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
DEFAULT_ALGORITHMS = ("combinatorial", "graph", "combinatorial_graph", "geometric")
LONG_RUN = 30.0  # a run longer than this is not repeated
CONTAIN_TOL = 1e-7
QP_TOL = 1e-5
LP_TOL = 1e-6


# ------------------------------------------------------------------ problems
def _with_horizon(file: str, N: int):
    text = (PROBLEMS / file).read_text(encoding="utf-8")
    text = re.sub(r"^horizon:\s*\d+", f"horizon: {N}", text, flags=re.M)
    return compile_problem(load_problem_text(text, f"{Path(file).stem}_N{N}.yaml"))


def _random_mpqp(n_z: int, p: int, m: int, seed: int) -> MPQP:
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((n_z, n_z))
    return MPQP.create(M.T @ M + np.eye(n_z), rng.standard_normal((n_z, p)), rng.standard_normal(n_z),
                       rng.standard_normal((m, n_z)), 1 + rng.random(m), rng.standard_normal((m, p)),
                       -np.ones(p), np.ones(p))


@dataclass(frozen=True)
class Case:
    name: str
    build: Callable[[], MPQP]
    quick: bool = False


CASES = [
    *(Case(f"di_N{N}", lambda N=N: _with_horizon("double_integrator.yaml", N), quick=N <= 5)
      for N in (2, 5, 10, 15, 20)),
    Case("drone", lambda: compile_problem(load_problem(PROBLEMS / "drone.yaml"))),
    Case("drone_xN", lambda: compile_problem(load_problem(PROBLEMS / "drone_xN.yaml"))),
    Case("rand_10x2x20", lambda: _random_mpqp(10, 2, 20, seed=1), quick=True),
    Case("rand_10x3x30", lambda: _random_mpqp(10, 3, 30, seed=2)),
    Case("rand_20x4x40", lambda: _random_mpqp(20, 4, 40, seed=3)),
    Case("rand_30x2x60", lambda: _random_mpqp(30, 2, 60, seed=1)),
    Case("rand_10x6x20", lambda: _random_mpqp(10, 6, 20, seed=0)),
    *(Case(f"di_inf_N{N}", lambda N=N: _with_horizon("double_integrator_inf.yaml", N), quick=N == 3) for N in (3, 5)),
]


def select_cases(patterns=None, quick: bool = False) -> list[Case]:
    """The cases (in :data:`CASES` order) whose names match any of the shell-style ``patterns`` (all if None)."""
    cases = [c for c in CASES if not quick or c.quick]
    if patterns:
        cases = [c for c in cases if any(fnmatch.fnmatchcase(c.name, pat) for pat in patterns)]
    return cases


# -------------------------------------------------------------------- PPOPT
def to_ppopt(prog, solver):
    """PPOPT's MPQP_Program (MPLP_Program for an mpLP) of an empc program, term by term."""
    from ppopt.mplp_program import MPLP_Program
    from ppopt.mpqp_program import MPQP_Program

    def col(v):
        return np.array(v, dtype=float).reshape(-1, 1)

    kw = dict(c_c=np.array([[float(prog.r)]]), c_t=col(prog.d), Q_t=np.array(prog.Y, dtype=float),
              equality_indices=[int(i) for i in np.flatnonzero(prog.eq)], solver=solver)
    A, b, c, S = np.array(prog.A, dtype=float), col(prog.b), col(prog.c), np.array(prog.S, dtype=float)
    Ft = np.array(prog.F, dtype=float)  # PPOPT's H: the θ'H'x cost term
    At, bt = np.array(prog.CRa, dtype=float), col(prog.CRb)
    if prog.kind == "mplp":
        return MPLP_Program(A, b, c, Ft, At, bt, S, **kw)
    return MPQP_Program(A, b, c, Ft, np.array(prog.H, dtype=float), At, bt, S, **kw)


def _ppopt_solver(which: str):
    from ppopt.solver import Solver

    if which == "gurobi":
        return Solver({"lp": "gurobi", "qp": "gurobi", "milp": "gurobi", "miqp": "gurobi"})
    return Solver({"lp": "glpk", "qp": "daqp", "milp": "gurobi", "miqp": "gurobi"})


def _ppopt_child(conn, prog, algorithm: str, solvers: str, repeat: int) -> None:
    """Child process: solve ``repeat`` times, send each run's seconds, then the regions."""
    os.setpgrp()  # so that a timeout also ends the worker pools of the parallel algorithms
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)
    os.dup2(devnull, 2)
    warnings.simplefilter("ignore")
    try:
        from ppopt.mp_solvers.solve_mpqp import mpqp_algorithm, solve_mpqp

        algo = getattr(mpqp_algorithm, algorithm)
        solver = _ppopt_solver(solvers)
        regions = None
        for _ in range(repeat):
            t0 = time.perf_counter()
            sol = solve_mpqp(to_ppopt(prog, solver), algo)
            dt = time.perf_counter() - t0
            if regions is None:
                regions = [(np.asarray(cr.E, float), np.asarray(cr.f, float).ravel(),
                            np.asarray(cr.A, float), np.asarray(cr.b, float).ravel()) for cr in sol.critical_regions]
            conn.send(("run", dt))
            if dt > LONG_RUN:
                break
        conn.send(("done", regions))
    except BaseException as exc:  # reported by the parent
        conn.send(("error", f"{type(exc).__name__}: {str(exc).strip().splitlines()[0] if str(exc).strip() else ''}"))
    finally:
        conn.close()


def run_ppopt(prog, algorithm: str, solvers: str, repeat: int, timeout: float):
    """(status, seconds list, regions as (H, h, K, k) list or None)."""
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_ppopt_child, args=(child, prog, algorithm, solvers, repeat), daemon=True)
    proc.start()
    child.close()
    times, status, regions = [], "ok", None
    try:
        while True:
            if not parent.poll(timeout):
                status = "timeout"
                break
            try:
                kind, payload = parent.recv()
            except EOFError:
                status = f"crashed (exit {proc.exitcode})"
                break
            if kind == "run":
                times.append(payload)
            elif kind == "done":
                regions = payload
                break
            else:
                status = f"error: {payload}"
                break
    finally:
        if proc.is_alive() or status != "ok":
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
        proc.join()
        parent.close()
    return status, times, regions


# --------------------------------------------------------------------- empc
def run_empc(prog, repeat: int, jobs: int = 1):
    backend = default_registry().get("backend", "mplp" if prog.kind == "mplp" else "mpqp")
    times, res = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = backend.solve(prog, SolveOptions(jobs=jobs))
        times.append(time.perf_counter() - t0)
        if times[-1] > LONG_RUN:
            break
    return times, [(r.H, r.h, r.K, r.k) for r in res.regions]


# ---------------------------------------------------------------- reference
def _qp_online(prog, th):
    """('ok', z) / ('infeasible', None) / ('error', None) from DAQP."""
    q = prog.F @ th + prog.c
    rhs = prog.b + prog.S @ th
    eq = np.asarray(prog.eq, bool)
    x, _f, flag, _info = daqp.solve(np.array(prog.H, order="C"), np.ascontiguousarray(q), np.array(prog.A, order="C"),
                                    np.ascontiguousarray(rhs), np.ascontiguousarray(np.where(eq, rhs, -1e30)),
                                    np.where(eq, 5, 0).astype(np.intc), primal_tol=1e-10, iter_limit=10_000)
    if flag in (1, 2):
        return "ok", np.asarray(x, float)
    if flag in (-1, -6):
        return "infeasible", None
    return "error", None


def _lp_online(prog, th):
    rhs = prog.b + prog.S @ th
    eq = np.asarray(prog.eq, bool)
    res = linprog(prog.F @ th + prog.c, A_ub=prog.A[~eq], b_ub=rhs[~eq],
                  A_eq=prog.A[eq] if eq.any() else None, b_eq=rhs[eq] if eq.any() else None,
                  bounds=[(None, None)] * prog.n_z, method="highs")
    if res.status == 0:
        return "ok", res.x
    if res.status == 2:
        return "infeasible", None
    return "error", None


def reference(prog, n: int, seed: int = 0):
    """Sampled θ (in Θ) and the online status/optimiser at each."""
    rng = np.random.default_rng(seed)
    thetas = prog.theta_lb + rng.random((n, prog.n_theta)) * (prog.theta_ub - prog.theta_lb)
    thetas = thetas[np.all(thetas @ prog.CRa.T <= prog.CRb + 1e-12, axis=1)]
    solve = _lp_online if prog.kind == "mplp" else _qp_online
    return thetas, [solve(prog, th) for th in thetas]


def check(prog, regions, thetas, ref) -> dict:
    """holes / wrong / infeas counts of a region list against the online reference."""
    out = {"holes": 0, "wrong": 0, "infeas": 0}
    if regions is None:
        return out
    rows, offs, starts = [], [], []
    for H, h, _K, _k in regions:
        H = np.asarray(H, float).reshape(-1, prog.n_theta)
        h = np.asarray(h, float).ravel()
        if not len(h):  # no rows: the whole space
            H, h = np.zeros((1, prog.n_theta)), np.ones(1)
        nrm = np.linalg.norm(H, axis=1)
        nrm[nrm == 0] = 1.0
        starts.append(sum(len(o) for o in offs))
        rows.append(H / nrm[:, None])
        offs.append(h / nrm)
    if rows:
        G, g = np.vstack(rows), np.concatenate(offs)
        viol = ((thetas @ G.T - g) > CONTAIN_TOL).astype(np.int8)  # samples × rows
        inside = np.maximum.reduceat(viol, np.array(starts), axis=1) == 0
    else:
        inside = np.zeros((len(thetas), 0), bool)
    lp = prog.kind == "mplp"
    for j, (th, (status, z)) in enumerate(zip(thetas, ref)):
        which = np.flatnonzero(inside[j])
        if status == "infeasible":
            out["infeas"] += bool(len(which))
            continue
        if status != "ok":
            continue
        if not len(which):
            out["holes"] += 1
            continue
        for i in which:
            K, k = np.asarray(regions[i][2], float), np.asarray(regions[i][3], float).ravel()
            zr = K @ th + k
            if lp:
                rhs = prog.b + prog.S @ th
                res = prog.A @ zr - rhs
                res[prog.eq] = np.abs(res[prog.eq])
                J, Jr = (prog.F @ th + prog.c) @ z, (prog.F @ th + prog.c) @ zr
                if np.any(res > LP_TOL * np.maximum(1.0, np.abs(rhs))) or Jr > J + LP_TOL * max(1.0, abs(J)):
                    out["wrong"] += 1
                    break
            elif np.max(np.abs(zr - z)) > QP_TOL * max(1.0, float(np.max(np.abs(z)))):
                out["wrong"] += 1
                break
    return out


# ---------------------------------------------------------------------- main
def _fmt_time(times):
    return f"{statistics.median(times):.3f}" if times else "-"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    names = ", ".join(c.name for c in CASES)
    ap.add_argument("--only", action="append", metavar="NAME",
                    help=f"run only this problem (repeatable; shell-style wildcards): {names}")
    ap.add_argument("--quick", action="store_true",
                    help="a small subset: " + ", ".join(c.name for c in CASES if c.quick))
    ap.add_argument("--algorithms", default=",".join(DEFAULT_ALGORITHMS),
                    help="comma-separated ppopt mpqp_algorithm names (default: %(default)s)")
    ap.add_argument("--ppopt-solvers", choices=["free", "gurobi"], default="free",
                    help="PPOPT sub-solvers: free = GLPK (cvxopt) LPs + DAQP QPs; gurobi = all Gurobi")
    ap.add_argument("--timeout", type=float, default=None,
                    help="seconds per PPOPT run (default: 120; 30 with --quick)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per tool; the median is printed (default: %(default)s)")
    ap.add_argument("--samples", type=int, default=2000, help="sampled θ for the check (default: %(default)s)")
    ap.add_argument("--jobs", type=int, default=1,
                    help="empc --jobs: worker processes for the mpQP frontier and region build (default: %(default)s)")
    args = ap.parse_args()
    if args.timeout is None:
        args.timeout = 30.0 if args.quick else 120.0

    cases = select_cases(args.only, args.quick)
    if not cases:
        ap.error(f"no problem matches {args.only}; choose from {names}")
    try:
        import ppopt  # noqa: F401
        from importlib.metadata import version

        ppopt_version = version("ppopt")
    except ImportError:
        ppopt_version = None
        print("ppopt is not installed (pip install -e '.[bench]'): empc only.", file=sys.stderr)
    algorithms = [a.strip() for a in args.algorithms.split(",") if a.strip()] if ppopt_version else []

    print(f"ppopt {ppopt_version or '-'} (sub-solvers: {args.ppopt_solvers}), {args.samples} samples, "
          f"timeout {args.timeout:g} s, median of {args.repeat} runs (1 if > {LONG_RUN:g} s)")
    head = (f"{'problem':<14}{'nz/m/p':>10}  {'tool':<27}{'regions':>8}{'seconds':>10}{'runs':>5}"
            f"{'holes':>7}{'wrong':>7}{'infeas':>7}")
    print(head)
    print("-" * len(head))
    summary = []
    for case in cases:
        prog = case.build()
        dims = f"{prog.n_z}/{prog.n_constraints}/{prog.n_theta}"
        thetas, ref = reference(prog, args.samples)
        rows = []
        times, regs = run_empc(prog, args.repeat, args.jobs)
        rows.append(("empc " + ("mplp" if prog.kind == "mplp" else "mpqp"), "ok", times, regs))
        for algo in algorithms:
            status, t, r = run_ppopt(prog, algo, args.ppopt_solvers, args.repeat, args.timeout)
            rows.append((f"ppopt {algo}", status, t, r))
        for j, (tool, status, t, r) in enumerate(rows):
            label = case.name if j == 0 else ""
            dlabel = dims if j == 0 else ""
            if status != "ok":
                print(f"{label:<14}{dlabel:>10}  {tool:<27}{status}")
                continue
            c = check(prog, r, thetas, ref)
            rows[j] = (tool, status, t, r, c)
            print(f"{label:<14}{dlabel:>10}  {tool:<27}{len(r):>8}{_fmt_time(t):>10}{len(t):>5}"
                  f"{c['holes']:>7}{c['wrong']:>7}{c['infeas']:>7}")
        done = [row for row in rows[1:] if row[1] == "ok"]
        best = min(done, key=lambda row: statistics.median(row[2])) if done else None
        e_t = statistics.median(rows[0][2])
        if best is not None:
            ratio = e_t / statistics.median(best[2])
            print(f"{'':<26}empc / fastest PPOPT ({best[0][6:]}) = {ratio:.2f}")
        summary.append((case.name, rows[0], best))
        sys.stdout.flush()

    print()
    print("Summary (mism. = holes + wrong + infeas)")
    head = (f"{'problem':<14}{'empc reg':>9}{'empc s':>9}{'mism.':>6}  {'fastest PPOPT':<20}{'reg':>6}{'s':>9}"
            f"{'mism.':>6}{'ratio':>7}")
    print(head)
    print("-" * len(head))
    for name, e, best in summary:
        em = sum(e[4].values())
        line = f"{name:<14}{len(e[3]):>9}{statistics.median(e[2]):>9.3f}{em:>6}  "
        if best is None:
            line += f"{'(none finished)' if algorithms else '-':<20}"
        else:
            bt = statistics.median(best[2])
            line += (f"{best[0][6:]:<20}{len(best[3]):>6}{bt:>9.3f}{sum(best[4].values()):>6}"
                     f"{statistics.median(e[2]) / bt:>7.2f}")
        print(line)


if __name__ == "__main__":
    main()
