"""Silent HiGHS instances and a small dense-LP helper shared by the core and plugins.

HiGHS prints a banner from C++ when its first solver object is constructed,
before ``output_flag`` can be switched off; it would corrupt ``--json``
output, so construction happens with file descriptor 1 sent to /dev/null.
"""

from __future__ import annotations

import os
import sys
from contextlib import contextmanager

import numpy as np


@contextmanager
def silenced_stdout():
    """Point file descriptor 1 at /dev/null for the duration (no-op without a real stdout)."""
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError):
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def new_highs():
    """A ``highspy.Highs`` with output switched off, constructed silently."""
    import highspy

    with silenced_stdout():
        h = highspy.Highs()
    h.setOptionValue("output_flag", False)
    return h


def load_dense(h, cost, lo, up, A, rlo, rup, maximize: bool = False) -> None:
    """Pass ``opt cost'x s.t. rlo ≤ A x ≤ rup, lo ≤ x ≤ up`` (A dense, stored row-wise) to HiGHS ``h``."""
    import highspy

    A = np.ascontiguousarray(A, float)
    lp = highspy.HighsLp()
    nrow, ncol = A.shape
    lp.num_col_, lp.num_row_ = ncol, nrow
    lp.col_cost_ = np.asarray(cost, float)
    lp.col_lower_ = np.asarray(lo, float)
    lp.col_upper_ = np.asarray(up, float)
    lp.row_lower_ = np.asarray(rlo, float)
    lp.row_upper_ = np.asarray(rup, float)
    lp.sense_ = highspy.ObjSense.kMaximize if maximize else highspy.ObjSense.kMinimize
    mat = lp.a_matrix_
    mat.format_ = highspy.MatrixFormat.kRowwise
    mat.num_col_, mat.num_row_ = ncol, nrow
    mat.start_ = np.arange(0, nrow * ncol + 1, ncol, dtype=np.int32)
    mat.index_ = np.tile(np.arange(ncol, dtype=np.int32), nrow)
    mat.value_ = A.ravel()
    h.clearSolver()
    h.passModel(lp)


class DenseLP:
    """``min c'x s.t. A x ≤ b, lo ≤ x ≤ hi`` on one reusable HiGHS instance (dense A)."""

    def __init__(self):
        import highspy

        self._hs = highspy
        self.h = new_highs()
        self.count = 0
        self.daqp_count = 0  # LPs answered by :meth:`ball` without HiGHS

    def solve(self, c, A, b, lo=None, hi=None):
        """(x, objective) at the optimum, or (None, status string) if not optimal."""
        hs = self._hs
        A = np.ascontiguousarray(A, float)
        nrow, ncol = A.shape
        inf = hs.kHighsInf
        load_dense(self.h, c, np.full(ncol, -inf) if lo is None else lo, np.full(ncol, inf) if hi is None else hi,
                   A, np.full(nrow, -inf), b)
        self.count += 1
        self.h.run()
        status = self.h.getModelStatus()
        if status != hs.HighsModelStatus.kOptimal:
            return None, str(status)
        sol = self.h.getSolution()
        return np.array(sol.col_value), float(self.h.getInfo().objective_function_value)

    def ball(self, G, g, cap: float = 1e3):
        """:meth:`chebyshev` by a certified DAQP LP (:mod:`empc_cli.ball`), this HiGHS LP when not certified.

        Where the largest ball is not unique, the centre may differ from the HiGHS one.
        """
        from .ball import certified_ball

        G = np.asarray(G, float)
        found = certified_ball(G, np.asarray(g, float), cap)
        if found is None:
            return self.chebyshev(G, g, cap)
        self.daqp_count += 1
        return found[1], found[0]

    def chebyshev(self, G, g, cap: float = 1e3):
        """(centre, radius) of the largest ball in {Gx ≤ g} (radius capped); radius −1 if empty."""
        G = np.asarray(G, float)
        p = G.shape[1]
        nrm = np.linalg.norm(G, axis=1)
        x, obj = self.solve(np.r_[np.zeros(p), -1.0], np.column_stack([G, nrm]), g,
                            lo=np.r_[np.full(p, -np.inf), -np.inf], hi=np.r_[np.full(p, np.inf), cap])
        if x is None:
            return None, -1.0
        return x[:p], float(x[p])
