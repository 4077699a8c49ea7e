"""Combinatorial active-set exploration (ALGORITHMS.md (a), [AA24]).

Every candidate active set A is tested once (a hash table of bitmasks):

* LICQ broken (|A| > n_z or a tiny Cholesky/QR pivot): no LP, queue A∖{i};
* optimiser not unique on A (singular reduced Hessian): queue A∪{j} only;
* otherwise classify P_A = {t ∈ Θ : λ_A ≥ 0, μ_I ≥ 0}: empty → prune;
  non-empty → queue A∖{i} and, if |A| ≤ n_z, A∪{j}; full-dimensional → store.

Lower-dimensional optimal sets are kept as bridges (strict complementarity
can fail on them) but not stored.  [AA24] shows the optimal LICQ sets are
connected under single add/remove moves, so starting from one optimal set
reaches all of them — no facet-to-facet assumption.

Speed (the LDP evaluator; the null-space one takes the plain loop, with
the same exclusions):

* pairs of rows that can never be active together (:mod:`.pairs`) and rows
  active nowhere are never added — in MPC problems most pairs are such, and
  a set holding one is primal infeasible everywhere;
* an optimal set is factorized once (:meth:`~.kkt.LDPEvaluator.node`); the
  region rows of all its unseen neighbours come from that solve in one numpy
  batch: A∖{i} by downdating, A∪{j} by bordering, and — when A∪{j} fails
  LICQ with j in span(A) (always when |A| = n_z) — the swaps A∪{j}∖{i} by a
  rank-one change of basis.  Only neighbours that turn out optimal are
  factorized themselves, to be expanded in turn, so update errors never
  accumulate; pivots too small for an update are decided by the per-set
  Cholesky rule as before;
* a neighbour is EMPTY without a solve when a row is negative on all of the
  (slack-relaxed) box — ‖G_r‖₁ (1 + slack) < −g_r − slack — which includes
  the zero rows with a negative constant; the rest take one LDP test
  (:class:`~.lp.FeasibilityTest`), two if non-empty;
* which sets the box certificate proved EMPTY is kept: it proves rows of the
  stored regions redundant without a solve (:meth:`Explorer.redundant_rows`).
  A solver's "infeasible" is not used that way: DAQP can give it for a
  degenerate (nearly parallel, thin) system that is not empty;
* a full-dimensional set with at most four free parameters moves only along
  the rows that touch its region (:mod:`.vertices`: one vertex enumeration,
  a Graham scan in the plane and Qhull above; a neighbour optimal at a
  point of the region differs from the set in a row that vanishes there,
  and the sets optimal at one point are connected among themselves).  The
  moves it skips would only reach sets that are also reached from
  elsewhere, or not optimal anywhere; the same vertices settle most rows of
  the region for the builder.  Lower-dimensional sets, regions thinner than
  1e-9 and failed vertex enumerations keep every move.

Every set is still classified at most once and by the plain loop's rules;
only which parent first reaches a set (and so the rounding of its rows)
depends on the visiting order, which is fixed: the output is deterministic.
"""

from __future__ import annotations

import time
from collections import deque
from functools import lru_cache
from typing import NamedTuple

import daqp
import numpy as np

from .kkt import LICQ_FAIL, NONUNIQUE, _chol
from .lp import EMPTY, FULL, LOWDIM
from .pairs import IMPOSSIBLE, CoActivity
from .preprocess import ZERO_ROW, _unit_rows
from .regions import _to_theta
from .vertices import MAX_DIM, TOUCH, touching

#: How often (in candidates) the progress callback is called.
PROGRESS_EVERY = 25
#: Bordered pivots below this are re-decided by a fresh Cholesky (the old
#: per-candidate rule); update formulas divide by the pivot, so they are only
#: used well above it.
SMALL_PIVOT = 1e-8
#: Pivots at most this are exact dependences (rounding level): their dependent
#: rows come from the bordered solve instead of an SVD.
EXACT_DEPENDENCE = 1e-14
#: :meth:`Explorer._test_phi` status: EMPTY by the explicit box/zero-row
#: certificate, not by a solver's verdict — only these prove rows redundant
#: (DAQP can report a degenerate, nearly-parallel system infeasible when it
#: is not).
PROVEN_EMPTY = -1


#: Frontier sets per worker in one batch of the parallel exploration (``jobs > 1``).
BATCH_PER_JOB = 256
#: A queue shorter than this is explored serially even with workers.
MIN_BATCH = 64


class _Pending:
    """The neighbours of one expanded set, waiting for their LDP tests (batch mode)."""

    __slots__ = ("kids", "out")

    def __init__(self, kids, out):
        self.kids, self.out = kids, out


class _Optimal:
    """A popped set found optimal by its own test (batch mode): stored when the log is replayed."""

    __slots__ = ("tup", "mask", "status")

    def __init__(self, tup, mask, status):
        self.tup, self.mask, self.status = tup, mask, status


class Facts(NamedTuple):
    """What the vertices of a full-dimensional set's region tell (:func:`vertex_facts`).

    Per constraint row: ``touch`` (its region row touches the region; a zero
    row when its constant is nearly zero: the move is optimal on all of the
    region), ``redundant`` and ``facet``; the same two for the Θ rows
    (``theta_redundant``, ``theta_facet``); the region's Chebyshev ball
    ``(radius, centre)`` in θ units; and, when every row is settled, the
    region's rows ``(G, H, h, origin)``: the facets as unit rows in scaled t
    (``G``) and in the free θ block (``H θ ≤ h``), with the constraint row
    each comes from (−1 − k: Θ row k), ready for the builder (else None).
    """

    touch: np.ndarray
    redundant: np.ndarray
    facet: np.ndarray
    theta_redundant: np.ndarray
    theta_facet: np.ndarray
    ball: tuple
    rows: tuple | None


def vertex_facts(sp, Phi, lps):
    """The :class:`Facts` of a full-dimensional set's region from its vertices (:mod:`.vertices`), or None.

    ``Phi`` are the set's affine functions (≥ 0 in the region); the rows
    are those of :meth:`Explorer.classify` with the Θ rows.  None when the
    vertices do not decide (a thin region, a Qhull failure, …).  A function
    of the set alone (the LPs start cold), so workers may compute it.
    """
    idx = np.flatnonzero(~sp.eq)
    G = -Phi[idx, 1:]
    g = Phi[idx, 0]
    nrm = np.sqrt(np.einsum("rk,rk->r", G, G))
    zero = nrm <= ZERO_ROW * np.maximum(1.0, np.abs(g))
    live = ~zero
    Gl = np.vstack([G[live] / nrm[live, None], sp.TG])
    gl = np.concatenate([g[live] / nrm[live], sp.Tg])
    Hth, hth = _to_theta(sp, Gl, gl)
    r, cf = lps.ball(Hth, hth, cap=np.inf)
    D = sp.half[sp.free]
    found = None
    if r is not None and r > 0:
        found = touching(Gl, gl, (cf - sp.mid[sp.free]) / D, r / float(D.max()))
    if found is None:
        return None
    t, f, red = found
    rows_l = idx[live]
    nl = rows_l.size
    touch = np.zeros(sp.m, bool)
    touch[rows_l] = t[:nl]
    touch[idx[zero]] = g[zero] <= TOUCH
    facet = np.zeros(sp.m, bool)
    facet[rows_l] = f[:nl]
    redundant = np.zeros(sp.m, bool)
    redundant[rows_l] = red[:nl]
    rows = None
    if np.all(red | f):  # every row settled: the facets are the region's rows
        k = np.flatnonzero(f)
        origin = nl - 1 - k  # Θ row k − nl: −1 − (k − nl)
        lo = k < nl
        origin[lo] = rows_l[k[lo]]
        rows = (Gl[k], Hth[k], hth[k], origin)
    return Facts(touch, redundant, facet, red[nl:], f[nl:], (r, cf), rows)


@lru_cache(maxsize=1)
def _worker_lps():
    """The worker's LinearPrograms (every LP it solves starts cold)."""
    from .lp import LinearPrograms

    return LinearPrograms()


def _factorize(ev, items):
    """Worker: :meth:`LDPEvaluator.node` of each set and, for sets known to be full-dimensional (flag
    True), :func:`vertex_facts` too — ``(node, facts or None)``, functions of the set alone."""
    lps = _worker_lps()
    out = []
    for t, want in items:
        nd = ev.node(np.fromiter(t, dtype=np.intp, count=len(t)))
        out.append((nd, vertex_facts(ev.sp, nd["Phi"], lps) if want and nd is not None else None))
    return out


_TESTERS = {}


def _ldp_test(shared, systems):
    """Worker: the LDP classification of each (G, g) system (cold-started DAQP: a function of the system)."""
    from .lp import FeasibilityTest, LinearPrograms

    tester = _TESTERS.get(shared)
    if tester is None:
        tester = _TESTERS[shared] = FeasibilityTest(shrink=shared[0], slack=shared[1], lps=LinearPrograms())
    return [tester.test(G, g) for G, g in systems]


def _pool_map(pool, fn, shared, items, jobs):
    """``fn(shared, chunk)`` over ``jobs`` · 2 chunks of ``items`` in the pool, flattened in item order."""
    if not items:
        return []
    k = max(1, -(-len(items) // (2 * jobs)))
    chunks = [items[i:i + k] for i in range(0, len(items), k)]
    out = []
    for part in pool.map(fn, shared, chunks, chunksize=1):
        out.extend(part)
    return out


class Explorer:
    """Explore the active sets of a :class:`ScaledProgram`.

    Parameters
    ----------
    sp : scaled program; ev : KKT evaluator; tester : :class:`FeasibilityTest`;
    lps : :class:`LinearPrograms`; slack : zero-row tolerance;
    max_regions : stop after this many full-dimensional sets (None: all);
    progress : optional ``progress(regions_found, frontier_size)``;
    filter_moves : move from a full-dimensional set only along rows that touch its region (:mod:`.vertices`).
    """

    def __init__(self, sp, ev, tester, lps, slack, max_regions=None, progress=None, seeds="axes", filter_moves=True):
        self.sp, self.ev, self.tester, self.lps = sp, ev, tester, lps
        self.seeds = seeds
        self.slack = slack
        self.max_regions = max_regions
        self.progress = progress
        self.stats = dict(candidates=0, licq_failures=0, nonunique=0, optimal_lowdim=0, empty=0, seeds=0,
                          certified_empty=0)
        m = sp.m
        self.bits = [1 << i for i in range(m)]
        # Exclusion masks (ALGORITHMS.md (a)1): parallel rows A_j = s·A_i are
        # both active only where w_i(t) = s·w_j(t).  When that affine function
        # cannot vanish on the box (e.g. the two sides of |z| ≤ 2) the pair is
        # never generated.  Parallel rows whose right-hand sides can meet are
        # NOT masked: they are the lower-dimensional bridges of a4.
        C = sp.A @ sp.A.T if m else np.zeros((0, 0))
        self.excl_mat = np.zeros((m, m), bool)
        par = np.abs(C) >= 1.0 - 1e-12
        np.fill_diagonal(par, False)
        i, j = np.nonzero(par)
        phi = sp.W[i] - np.sign(C[i, j])[:, None] * sp.W[j]
        never = np.abs(phi[:, 0]) > np.abs(phi[:, 1:]).sum(axis=1) + 1e-9
        self.excl_mat[i[never], j[never]] = True
        self.eq_idx = tuple(int(i) for i in np.flatnonzero(sp.eq))
        self.ineq_idx = np.flatnonzero(~sp.eq)
        self.co = CoActivity(sp)
        self._ineq_mask = ~sp.eq
        self._addable = ~sp.eq  # equalities are in every set already
        self.batch = hasattr(ev, "add_children")
        self.full_nodes = {}
        # The neighbour filter (:mod:`.vertices`): a full-dimensional set moves only along rows that touch it.
        self.prune = filter_moves and self.batch and 1 <= sp.pf <= MAX_DIM
        # stored set → its vertex_facts (touch, redundant, facet, theta) when the filter decided them
        self.facts = {}

    # ---------------------------------------------------------------- tests
    def classify(self, act: tuple):
        """(status, payload): status is LICQ_FAIL, NONUNIQUE, EMPTY, LOWDIM or FULL."""
        sp = self.sp
        if len(act) > sp.n:
            return LICQ_FAIL, None
        arr = np.fromiter(act, dtype=np.intp, count=len(act))
        status, G, g, X = self.ev.rows(arr)
        if status in (LICQ_FAIL, NONUNIQUE):
            return status, None
        G, g, ok = _unit_rows(np.vstack([G, sp.TG]), np.concatenate([g, sp.Tg]), self.slack)
        if not ok:
            return EMPTY, None
        return self.tester.test(G, g), (arr, G, g, X)

    def _stored_node(self, act: tuple):
        """(arr, X, Phi, order) of an active set known to be optimal.

        X = K_AA⁻¹ d_A and Phi = (λ | μ) ≥ 0 rows by constraint row, from the
        factorization made when the set was expanded (else a fresh one);
        ``order`` is the evaluators' row order: λ rows of the active
        inequalities, then μ rows of the inactive ones.
        """
        sp = self.sp
        arr = np.fromiter(act, dtype=np.intp, count=len(act))
        inact = np.ones(sp.m, bool)
        inact[arr] = False
        order = np.concatenate([arr[~sp.eq[arr]], np.flatnonzero(inact)])
        cached = self.full_nodes.pop(tuple(act), None)
        if cached is None:
            status, G, g, X = self.ev.rows(arr)
            if status != "ok":
                raise RuntimeError(f"active set {act} was stored but fails {status}")
            Phi = np.zeros((sp.m, G.shape[1] + 1))
            Phi[order, 0], Phi[order, 1:] = g, -G
            cached = (X, Phi)
        return arr, cached[0], cached[1], order

    def factors(self, act: tuple):
        """(arr, X) of an active set known to be optimal: its rows as an array and X = K_AA⁻¹ d_A."""
        arr, X, _, _ = self._stored_node(act)
        return arr, X

    def region_rows(self, act: tuple):
        """(arr, G, g, X, origin) of an active set known to be optimal: unit rows, zero rows settled, no test."""
        sp = self.sp
        arr, X, Phi, order = self._stored_node(act)
        G, g = -Phi[order, 1:], Phi[order, 0]
        # which constraint row each region row comes from (−1 − k: Θ row k)
        origin = np.concatenate([order, -1 - np.arange(sp.TG.shape[0])])
        G, g = np.vstack([G, sp.TG]), np.concatenate([g, sp.Tg])
        # _unit_rows, keeping track of the rows: zero rows (settled: the set is optimal) go
        nrm = np.sqrt(np.einsum("rk,rk->r", G, G))
        keep = nrm > ZERO_ROW * np.maximum(1.0, np.abs(g))
        nrm = nrm[keep]
        return arr, G[keep] / nrm[:, None], g[keep] / nrm, X, origin[keep]

    def _phi_tests(self, Phi3):
        """(statuses, tests) for :meth:`_test_phi`: PROVEN_EMPTY where the box certificate settles it, and
        the (index, G, g) systems still to classify with the LDP test."""
        sp = self.sp
        slack = self.slack
        P = Phi3[:, self.ineq_idx, :]
        G = -P[:, :, 1:]
        g = P[:, :, 0].copy()
        nrm = np.sqrt(np.einsum("crk,crk->cr", G, G))
        zero = nrm <= ZERO_ROW * np.maximum(1.0, np.abs(g))
        anyzero = zero.any(axis=1)
        if anyzero.any():
            nrm[zero] = 1.0
        G /= nrm[:, :, None]
        g /= nrm
        certain = np.abs(G).sum(axis=2) * (1.0 + slack) < -g - slack - 1e-9
        if anyzero.any():
            certain = np.where(zero, g < -slack, certain)
        empty = certain.any(axis=1)
        self.stats["certified_empty"] += int(empty.sum())
        live = np.flatnonzero(~empty)
        out = [PROVEN_EMPTY] * P.shape[0]
        if not live.size:
            return out, []
        nI, nT = G.shape[1], sp.TG.shape[0]
        Gb = np.empty((live.size, nI + nT, G.shape[2]))
        gb = np.empty((live.size, nI + nT))
        Gb[:, :nI] = G[live]
        Gb[:, nI:] = sp.TG
        gb[:, :nI] = g[live]
        gb[:, nI:] = sp.Tg
        if anyzero.any():
            # a zero row that is not negative holds everywhere: the void row 0·t ≤ 1, which
            # the LDP test never activates (it pads its workspace with them), instead of a copy without it
            zl = zero[live]
            Gb[:, :nI][zl] = 0.0
            gb[:, :nI][zl] = 1.0
        return out, [(c, Gb[k], gb[k]) for k, c in enumerate(live.tolist())]

    def _test_phi(self, Phi3):
        """Status (EMPTY, LOWDIM or FULL) of each region {t ∈ Θ : Phi3[c](t) ≥ 0 on the inequality rows}.

        The same rows and zero-row rule as :meth:`classify`; a row that is
        negative on the whole slack-relaxed box settles EMPTY without a solve.
        """
        out, tests = self._phi_tests(Phi3)
        test = self.tester.test
        for c, G, g in tests:
            out[c] = test(G, g)
        return out

    # ---------------------------------------------------------------- seeds
    def _qp(self, t):
        """Online QP at scaled parameter t (DAQP); returns (z, λ) or None."""
        sp = self.sp
        q = sp.Q[:, 0] + sp.Q[:, 1:] @ t
        w = sp.W[:, 0] + sp.W[:, 1:] @ t
        blo = np.where(sp.eq, w, -1e30)
        sense = np.where(sp.eq, 5, 0).astype(np.int32)
        H = sp.H
        if not getattr(self.ev, "positive_definite", False):
            # Singular H: a small proximal term only picks one optimiser; the
            # sets it suggests are then checked exactly like any candidate.
            H = H + 1e-8 * max(1.0, float(np.abs(H).max(initial=0.0))) * np.eye(sp.n)
        z, _, flag, info = daqp.solve(H, q, sp.A, w, blo, sense)
        if flag not in (1, 2):
            return None
        return np.asarray(z), np.asarray(info["lam"])

    def seed_sets(self):
        """Start sets from QPs at the centre and (seeds="axes") at ±½ along each axis.

        Returns a list of sorted tuples: for each feasible seed point, the
        dual active set {λ_i > 0} ∪ equalities and the primal one
        {slack ≈ 0} ∪ equalities (its subsets contain every optimal set there).
        """
        sp = self.sp
        pf = sp.pf
        pts = [np.zeros(pf)]
        # Extra seeds cost one QP each and make the search robust to numerical
        # breaks in connectivity; "centre" uses the single seed of [AA24].
        for j in range(pf if self.seeds == "axes" else 0):
            for s in (0.5, -0.5):
                e = np.zeros(pf)
                e[j] = s
                pts.append(e)
        pts = [t for t in pts if np.all(sp.TG @ t <= sp.Tg + 1e-12)]
        sols = [(t, self._qp(t)) for t in pts]
        sols = [(t, s) for t, s in sols if s is not None]
        if not sols:
            t = self._feasible_t()
            if t is None:
                return []
            s = self._qp(t)
            sols = [(t, s)] if s is not None else []
        sets = []
        for t, (z, lam) in sols:
            w = sp.W[:, 0] + sp.W[:, 1:] @ t
            slack = w - sp.A @ z
            lam_tol = 1e-9 * max(1.0, float(np.abs(lam).max(initial=0.0)))
            dual = set(self.eq_idx) | {int(i) for i in np.flatnonzero(lam > lam_tol)}
            primal = set(self.eq_idx) | {int(i) for i in np.flatnonzero(slack <= 1e-9)}
            sets.append(tuple(sorted(dual)))
            sets.append(tuple(sorted(primal | dual)))
        self.stats["seeds"] = len(sols)
        return sets

    def _feasible_t(self):
        """A parameter where the QP is feasible (one LP in (z, t)), or None."""
        sp = self.sp
        n, pf = sp.n, sp.pf
        ine, eq = ~sp.eq, sp.eq
        Ain = np.column_stack([sp.A[ine], -sp.W[ine, 1:]])
        Aeq = np.column_stack([sp.A[eq], -sp.W[eq, 1:]])
        Gt = np.column_stack([np.zeros((sp.TG.shape[0], n)), sp.TG])
        s, x = self.lps.feasible_point(Ain, sp.W[ine, 0], Aeq, sp.W[eq, 0], Gt, sp.Tg, n)
        if s is None or s < -self.slack:
            return None
        return x[n:]

    # ---------------------------------------------------------------- search
    def _dependent_rows(self, tup):
        """Rows of a LICQ-violating set that take part in a linear dependence.

        Removing any other row leaves the set dependent, so only these
        removals can lead to a LICQ set (each removal lowers the nullity by
        one). Without this, degenerate vertices (many rows active at once,
        e.g. slack rows of 1/∞-norm costs) make the subset lattice explode.
        """
        rows = self.sp.A[list(tup)]
        if rows.shape[1] == 0:
            return set(tup)
        u, sv, _ = np.linalg.svd(rows, full_matrices=True)
        tol = max(rows.shape) * np.finfo(float).eps * (sv[0] if sv.size else 0.0) * 1e3
        rank = int(np.sum(sv > max(tol, 1e-10)))
        null = u[:, rank:]
        if null.shape[1] == 0:  # numerically independent (pivot test was stricter): all removals
            return set(tup)
        support = np.linalg.norm(null, axis=1) > 1e-9
        return {i for i, keep in zip(tup, support) if keep}

    def _superset_rows(self, tup, mask):
        """Rows j that may be added to ``tup``: not in it, not excluded with any of its rows, not dead."""
        sp = self.sp
        act = np.fromiter(tup, dtype=np.intp, count=len(tup))
        cand = self._addable.copy()
        cand[act] = False
        if act.size:
            cand &= ~self.excl_mat[:, act].any(axis=1)
            act = act[self._ineq_mask[act]]
        return np.flatnonzero(self.co.allowed(cand, act))

    def run(self, pool=None):
        """Explore; returns the sorted list of full-dimensional active sets (tuples).

        ``pool`` (a :class:`~empc_cli.executors.WorkerPool` with workers) runs
        the frontier in batches: the queue's first ``BATCH_PER_JOB · jobs``
        sets are factorized by the workers, expanded here in queue order (all
        the bookkeeping: which neighbours are new, the updates, the box
        certificates) and the neighbours' LDP tests run in the workers; then
        the queue operations are replayed in the serial order. Factorizations
        and tests are functions of the set alone, so the sets, their order
        and every row are the serial run's.
        """
        sp = self.sp
        n = sp.n
        bits = self.bits
        eqset = set(self.eq_idx)
        stats = self.stats
        queue = deque()
        seen = self.seen = {}  # mask → True once proven EMPTY (a redundancy certificate for the build)
        self.full_nodes = {}  # stored set → (X, Phi) of its fresh factorization, for the build
        found = []
        batch = self.batch
        ev = self.ev
        next_progress = [PROGRESS_EVERY]

        class _Stop(Exception):
            pass

        target = [queue]  # where queue operations go: the queue, or a batch's log

        def emit(entry):
            target[0].append(entry)

        log_mode = [False]
        pending_tests = []  # (pending entry, kid index, G, g) of the current batch

        def tick(k=1):
            stats["candidates"] += k
            if self.progress is not None and stats["candidates"] >= next_progress[0]:
                next_progress[0] = (stats["candidates"] // PROGRESS_EVERY + 1) * PROGRESS_EVERY
                self.progress(len(found), len(queue))

        def store(tup):
            found.append(tup)
            if self.max_regions is not None and len(found) >= self.max_regions:
                stats["truncated"] = True
                raise _Stop

        def push(tup, mask, ready=None):
            if mask not in seen:
                seen[mask] = False
                emit((tup, mask, ready))

        def push_subsets(tup, mask, only=None):
            for pos, i in enumerate(tup):
                if i not in eqset and (only is None or i in only):
                    push(tup[:pos] + tup[pos + 1:], mask ^ bits[i])

        def push_supersets(tup, mask):
            for j in self._superset_rows(tup, mask):
                j = int(j)
                push(tuple(sorted(tup + (j,))), mask | bits[j])

        def optimal(tup, mask, status):
            """Bookkeeping for a set classified LOWDIM or FULL (it is expanded when popped)."""
            if status == FULL:
                store(tup)
            else:
                stats["optimal_lowdim"] += 1

        def expand(tup, mask, nd, touch=None):
            """Classify every unseen neighbour of the optimal LICQ set ``tup`` in one batch.

            ``touch`` (bool per row, full-dimensional sets): only the moves along rows that touch the region.
            """
            self.co.mark_possible([i for i in tup if i not in eqset])
            kids, blocks = [], []
            # A∖{i}
            pos = []
            for k, i in enumerate(tup):
                cm = mask ^ bits[i]
                if i not in eqset and cm not in seen and (touch is None or touch[i]):
                    seen[cm] = False
                    pos.append(k)
                    kids.append((tup[:k] + tup[k + 1:], cm))
            if pos:
                tick(len(pos))
                blocks.append(ev.remove_children(nd, np.asarray(pos, np.intp)))
            # A∪{j}
            if len(tup) > n:
                J = []
            elif touch is None:
                J = [int(j) for j in self._superset_rows(tup, mask) if (mask | bits[j]) not in seen]
            else:
                # a touching row is active together with A at a point of the region: no pair test needed
                J = [int(j) for j in np.flatnonzero(touch) if not mask & bits[j] and (mask | bits[j]) not in seen]
            if J:
                for j in J:
                    seen[mask | bits[j]] = False
                tick(len(J))
                piv, Phi3 = ev.add_children(nd, np.asarray(J, np.intp))
                ok = piv >= SMALL_PIVOT
                sw_pos, sw_j, sw_kids = [], [], []
                exact = []
                for c in np.flatnonzero(~ok):
                    j = J[c]
                    ct = tuple(sorted(tup + (j,)))
                    if Phi3 is not None:
                        # small bordered pivot: decide LICQ by the fresh factorization a
                        # popped set would get, and take its rows from there if it passes
                        cnd = ev.node(np.asarray(ct, np.intp))
                        if cnd is not None:
                            Phi3[c] = cnd["Phi"]
                            ok[c] = True
                            continue
                    stats["licq_failures"] += 1
                    if piv[c] > EXACT_DEPENDENCE:  # nearly, not exactly, dependent: the SVD decides
                        push_subsets(ct, mask | bits[j], self._dependent_rows(ct))
                    else:
                        exact.append(c)
                # exact dependence: the swaps A∖{i}∪{j} keep span(A), so their
                # rows follow from this node too (no factorization each)
                supp = ev.add_supports(nd, np.asarray([J[c] for c in exact], np.intp)) if exact else None
                for q, c in enumerate(exact):
                    j = J[c]
                    ct = tuple(sorted(tup + (j,)))
                    cm = mask | bits[j]
                    for k in np.flatnonzero(supp[:, q]):
                        r = tup[k]
                        if r in eqset:
                            continue
                        sm = cm ^ bits[r]
                        if sm in seen:
                            continue
                        seen[sm] = False
                        st_tup = tuple(x for x in ct if x != r)
                        if _chol_ok(st_tup):
                            sw_pos.append(k)
                            sw_j.append(j)
                            sw_kids.append((st_tup, sm))
                        else:
                            emit((st_tup, sm, None))  # LICQ fails: handled as a popped set
                idx = np.flatnonzero(ok)
                if idx.size:
                    blocks.append(Phi3[idx])
                    kids += [(tuple(sorted(tup + (J[c],))), mask | bits[J[c]]) for c in idx]
                if sw_pos:
                    tick(len(sw_pos))
                    _, Ps = ev.swap_children(nd, np.asarray(sw_pos, np.intp), np.asarray(sw_j, np.intp))
                    blocks.append(Ps)
                    kids += sw_kids
            if not blocks:
                return
            Phi_all = blocks[0] if len(blocks) == 1 else np.concatenate(blocks)
            if not log_mode[0]:
                finish(kids, self._test_phi(Phi_all))
                return
            out, tests = self._phi_tests(Phi_all)
            entry = _Pending(kids, out)
            pending_tests.extend((entry, c, G, g) for c, G, g in tests)
            emit(entry)

        def finish(kids, statuses):
            for (ct, cm), st in zip(kids, statuses):
                if st <= EMPTY:
                    stats["empty"] += 1
                    seen[cm] = st == PROVEN_EMPTY
                else:
                    optimal(ct, cm, st)
                    queue.append((ct, cm, st))

        K = getattr(ev, "K", None)

        def _chol_ok(t):
            """The per-candidate LICQ rule (Cholesky pivot of K_AA) of a popped set."""
            a = np.asarray(t, np.intp)
            return _chol(K.take(a, axis=0).take(a, axis=1)) is not None

        for tup in self.seed_sets():
            mask = 0
            for i in tup:
                mask |= bits[i]
            push(tup, mask)

        def step(item, nd, pre=False, facts=None):
            """One popped set (``nd``: its factorization, None when LICQ fails or |A| > n; ``pre``:
            ``facts`` are its :func:`vertex_facts`, computed by a worker)."""
            tup, mask, ready = item
            if ready is None:
                tick()
            if not batch:
                self._generic_step(tup, mask, push_subsets, push_supersets, store)
                return
            if ready is None:
                if nd is None:
                    stats["licq_failures"] += 1
                    push_subsets(tup, mask, self._dependent_rows(tup))
                    return
                st = self._test_phi(nd["Phi"][None])[0]
                if st <= EMPTY:
                    stats["empty"] += 1
                    seen[mask] = st == PROVEN_EMPTY
                    return
                if log_mode[0]:
                    emit(_Optimal(tup, mask, st))
                else:
                    optimal(tup, mask, st)
            else:
                st = ready
            if nd is None:
                # classified optimal through an update, but a fresh factorization
                # rejects it (borderline pivot): expand it the plain way.
                push_subsets(tup, mask)
                if len(tup) <= n:
                    push_supersets(tup, mask)
                return
            touch = None
            if st == FULL:
                self.full_nodes[tup] = (nd["X"], nd["Phi"])
                if self.prune:
                    if not pre:
                        facts = vertex_facts(sp, nd["Phi"], self.lps)
                    if facts is None:
                        stats["unfiltered"] = stats.get("unfiltered", 0) + 1
                    else:
                        self.facts[tup] = facts
                        touch = facts.touch
            expand(tup, mask, nd, touch)

        def node_of(tup):
            return ev.node(np.fromiter(tup, dtype=np.intp, count=len(tup))) if len(tup) <= n else None

        jobs = getattr(pool, "jobs", 1) if pool is not None and getattr(pool, "parallel", False) and batch else 0
        size = BATCH_PER_JOB * max(jobs, 1)

        t0 = time.perf_counter()
        try:
            while queue:
                if not jobs or len(queue) < MIN_BATCH:
                    item = queue.popleft()
                    step(item, node_of(item[0]) if batch else None)
                    continue
                # a batch: the first ``size`` sets of the queue, in order
                items = [queue.popleft() for _ in range(min(size, len(queue)))]
                self.stats["batches"] = self.stats.get("batches", 0) + 1
                want = [i for i, it in enumerate(items) if len(it[0]) <= n]
                # sets already classified FULL get their vertex facts in the workers too
                pre = [self.prune and items[i][2] == FULL for i in want]
                nodes = [None] * len(items)
                facts = [None] * len(items)
                ready = [False] * len(items)
                work = [(items[i][0], w) for i, w in zip(want, pre)]
                for i, w, (nd, fa) in zip(want, pre, _pool_map(pool, _factorize, ev, work, jobs)):
                    nodes[i], facts[i], ready[i] = nd, fa, w
                log = []
                target[0], log_mode[0] = log, True
                try:
                    for item, nd, pr, fa in zip(items, nodes, ready, facts):
                        step(item, nd, pr, fa)
                finally:
                    target[0], log_mode[0] = queue, False
                shared = (self.tester.shrink, self.tester.slack)
                systems = [(G, g) for _, _, G, g in pending_tests]
                for (entry, c, _, _), st in zip(pending_tests, _pool_map(pool, _ldp_test, shared, systems, jobs)):
                    entry.out[c] = st
                stats["worker_ldp_systems"] = stats.get("worker_ldp_systems", 0) + len(systems)
                pending_tests.clear()
                for entry in log:  # the queue operations, in the serial order
                    if isinstance(entry, _Pending):
                        finish(entry.kids, entry.out)
                    elif isinstance(entry, _Optimal):
                        optimal(entry.tup, entry.mask, entry.status)
                    else:
                        queue.append(entry)
        except _Stop:
            pass
        stats["explore_seconds"] = time.perf_counter() - t0
        stats["visited"] = len(seen)
        stats["coactivity_solves"] = self.co.solves
        stats["coactivity_highs"] = self.co.highs_solves
        stats["dead_rows"] = int(self.co.dead.sum()) if self.co.dead_known else None
        if self.progress is not None:
            self.progress(len(found), len(queue))
        return sorted(found)

    def _generic_step(self, tup, mask, push_subsets, push_supersets, store):
        """One candidate of the plain loop (evaluators without batch updates)."""
        stats = self.stats
        n = self.sp.n
        status, _ = self.classify(tup)
        if status == LICQ_FAIL:
            stats["licq_failures"] += 1
            push_subsets(tup, mask, self._dependent_rows(tup))
        elif status == NONUNIQUE:
            stats["nonunique"] += 1
            if len(tup) < n:
                push_supersets(tup, mask)
        elif status == EMPTY:
            stats["empty"] += 1
        else:
            push_subsets(tup, mask)
            if len(tup) <= n:
                push_supersets(tup, mask)
            if status == FULL:
                store(tup)
            else:
                stats["optimal_lowdim"] += 1
        return status

    # ------------------------------------------------------- build support
    def redundant_rows(self, act: tuple) -> np.ndarray:
        """Constraint rows whose region row (λ_i ≥ 0 or μ_j ≥ 0) is strictly redundant in P_act, known without a solve.

        On P_A ∩ {λ_i = 0} the set A∖{i} satisfies KKT, and on P_A ∩ {μ_j = 0}
        so does A∪{j} (its update formulas give back A's rows there, and
        λ_j = 0): P_A∖{i} ⊇ P_A ∩ {λ_i = 0} and P_A∪{j} ⊇ P_A ∩ {μ_j = 0}.
        So when that neighbour was proven EMPTY (by the box certificate, with
        rows relaxed by the slack), or row j can never be active together
        with A (dead, structurally or by :mod:`.pairs`), the row's hyperplane
        misses P_A and the row is strictly redundant.  When the region's
        vertices are known (:func:`vertex_facts`), rows with fewer than p of
        them on their hyperplane hold no facet and are redundant too (not
        only strictly).  Returns a boolean array
        over rows.
        """
        sp = self.sp
        seen = getattr(self, "seen", {})
        bits = self.bits
        mask = 0
        for i in act:
            mask |= bits[i]
        get = seen.get
        out = np.fromiter((get(mask ^ b, False) for b in bits), bool, sp.m)  # the neighbour across row r
        out &= self._ineq_mask
        facts = self.facts.get(tuple(act))
        if facts is not None:
            # rows that hold no facet by the region's vertices (:mod:`.vertices`)
            return out | (facts.redundant & ~sp.eq)
        arr = np.fromiter(act, dtype=np.intp, count=len(act))
        inact = np.ones(sp.m, bool)
        inact[arr] = False
        inact &= ~sp.eq
        if arr.size:
            ai = arr[~sp.eq[arr]]
            never = self.excl_mat[:, arr].any(axis=1) | self.co.dead
            if ai.size:
                never |= (self.co.state[:, ai] == IMPOSSIBLE).any(axis=1)
        else:
            never = self.co.dead.copy()
        out |= inact & never
        return out
