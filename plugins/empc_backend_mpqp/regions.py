"""From an active set to a :class:`~empc_cli.program.CriticalRegion`.

Only stored sets get an H-representation and a law (ALGORITHMS.md (a)7).
Redundant rows are removed with as few solves as possible (ALGORITHMS.md (e)):

1. zero rows (settled by their constant, already done by the caller);
2. parallel rows by a quantised hash, keeping the tightest;
3. the box test: aᵀt ≤ b is implied by [−1, 1]^p when ‖a‖₁ ≤ b;
4. the exploration's certificates (:meth:`~.explore.Explorer.redundant_rows`):
   the row λ_i ≥ 0 (μ_j ≥ 0) is strictly redundant when the neighbour A∖{i}
   (A∪{j}) was proven EMPTY or can never be active; and when the explorer
   enumerated the region's vertices (:mod:`.vertices`), a row with fewer
   than p vertices on it holds no facet, and one whose vertices span a
   facet is kept without a solve;
5. a ray-shooting certificate: from the Chebyshev centre, the first row hit
   along a direction is a facet, so it needs no solve;
6. one test for each row that is still undecided: is {other rows, row i
   violated by ε} non-empty?  By default a DAQP least-distance problem with the
   row's bounds flipped, on one DAQP workspace per region (~5 µs);
   ``redundancy="highs"`` uses a warm-started HiGHS LP per row instead (~30×
   slower, same answer).

The Chebyshev ball is a DAQP LP with a KKT certificate (:mod:`empc_cli.ball`;
HiGHS when DAQP's answer cannot be certified), and the rows come from the
factorization made when the set was expanded.  When the vertices settled
every row, the explorer's facts already hold the facets in θ units and the
ball, and the region is built from them without any of the steps above
(:func:`region_from_facts`).

Rows are tested in scaled t and mapped back to θ at the end.
"""

from __future__ import annotations

import daqp
import numpy as np

from empc_cli.program import CriticalRegion

#: A row is redundant if the others allow it to exceed its bound by ≤ this.
REDUNDANT = 1e-9
#: Quantum for the parallel-row hash (rows have unit norm).
HASH_QUANTUM = 1e-9
_BIG = 1e30
_RED_SETTINGS = dict(primal_tol=1e-11, iter_limit=2000)


def _merge_parallel(G, g):
    """Indices keeping the tightest of each group of (quantised) equal rows.

    Rows are visited in order, so on ties the earlier row (box rows come
    first) is kept.
    """
    keys = np.round(G / HASH_QUANTUM).astype(np.int64)
    best = {}
    for i in range(G.shape[0]):
        key = keys[i].tobytes()
        j = best.get(key)
        if j is None or g[i] < g[j] - 1e-15:
            best[key] = i
    return np.array(sorted(best.values()), dtype=int)


def _ray_certified(G, g, centre, dirs):
    """Rows hit first (and alone) by a ray from the interior ``centre``."""
    slack = g - G @ centre
    speed = G @ dirs.T  # (rows, directions)
    with np.errstate(divide="ignore", invalid="ignore"):
        steps = np.where(speed > 1e-12, slack[:, None] / speed, np.inf)
    if steps.shape[0] < 2:
        return set(range(steps.shape[0]))
    part = np.partition(steps, 1, axis=0)
    first = np.argmin(steps, axis=0)
    # A near-tie means the ray hits an intersection of facets: certify nothing.
    clear = np.isfinite(part[0]) & (part[1] - part[0] > 1e-7 * np.maximum(1.0, part[0]))
    return set(int(i) for i in first[clear])


def _nonredundant_daqp(G, g, centre, check, lps):
    """Rows among ``check`` that are not redundant (DAQP feasibility tests)."""
    m, p = G.shape
    kept, removed = [], []
    if not len(check):
        return np.asarray(kept, int)
    bup = g.astype(float).copy()
    blo = np.full(m, -_BIG)
    G = np.ascontiguousarray(G, float)
    # One DAQP workspace per region; only the bounds change between tests, and
    # every solve starts cold (sense reset) so answers do not depend on order.
    model = daqp.Model()
    model.setup(np.eye(p), -np.asarray(centre, float), G, bup, blo)
    model.settings = _RED_SETTINGS
    cold = np.zeros(m, np.int32)
    for i in check:
        # {others, G_i t ≥ g_i + ε}: non-empty ⇔ row i cuts something off.
        bup[i], blo[i] = _BIG, g[i] + REDUNDANT
        model.update(bupper=bup, blower=blo, sense=cold)
        _, _, flag, _ = model.solve()
        if flag == -1:
            blo[i] = -_BIG  # redundant: drop it for good (bup stays +∞)
            removed.append(int(i))
            continue
        if flag not in (1, 2):
            # DAQP undecided: one HiGHS LP over the rows still present.
            live = np.flatnonzero(bup < _BIG)
            others = live[live != i]
            if lps.max_linear(G[i], G[others], g[others], float(g[i]) + 1.0) <= g[i] + REDUNDANT:
                blo[i] = -_BIG
                removed.append(int(i))
                continue
        bup[i], blo[i] = g[i], -_BIG
        kept.append(int(i))
    return np.asarray(kept, int)


def minimal_rows(G, g, nbox, centre, lps, method="daqp", known=None, facets=None):
    """Irredundant subsystem of unit rows G t ≤ g (the first ``nbox`` are the box).

    ``centre`` must be an interior point (the Chebyshev centre); ``known``
    (optional, bool per row) marks rows already proven to hold no facet —
    strictly redundant ones (they never touch the polytope) or, from the
    region's vertices, ones touching only a lower-dimensional face — so
    dropping all of them at once leaves the polytope and every other test
    unchanged;
    ``facets`` (optional, bool per row) rows known to hold a facet (from the
    region's vertices).  Returns the index array into G.
    """
    idx = _merge_parallel(G, g)
    boxred = (idx >= nbox) & (np.abs(G[idx]).sum(axis=1) <= g[idx] + REDUNDANT)
    if known is not None:
        boxred |= known[idx]
    idx = idx[~boxred]
    Gs, gs = G[idx], g[idx]
    p = G.shape[1]
    sure = set(np.flatnonzero(facets[idx]).tolist()) if facets is not None else set()
    if len(sure) < len(idx):
        dirs = np.vstack([Gs, np.eye(p), -np.eye(p)])
        sure |= _ray_certified(Gs, gs, centre, dirs)
    check = np.array([i for i in range(len(idx)) if i not in sure], dtype=int)
    if method == "highs":
        kept = lps.nonredundant(Gs, gs, check, REDUNDANT)
    else:
        kept = _nonredundant_daqp(Gs, gs, centre, check, lps)
    final = np.array(sorted(sure | set(int(i) for i in kept)), dtype=int)
    return idx[final]


def _to_theta(sp, G, g):
    """Rows G t ≤ g as unit rows in the free θ block: t = (θ_f − mid_f)/half_f."""
    D = sp.half[sp.free]
    Hf = G / D
    h = g + Hf @ sp.mid[sp.free]
    nrm = np.linalg.norm(Hf, axis=1)
    return Hf / nrm[:, None], h / nrm


def build_region(sp, ev, explorer, act: tuple, lps, method="daqp") -> CriticalRegion:
    """The critical region of stored active set ``act`` in original θ units."""
    facts = explorer.facts.get(tuple(act))
    if facts is not None and facts.rows is not None:
        # every row settled by the region's vertices: no LP, the rows are the facts'
        arr, X = explorer.factors(act)
        return region_from_facts(sp, ev, arr, X, facts)
    return region_from_rows(sp, ev, build_inputs(explorer, act), lps, method)


def build_inputs(explorer, act: tuple):
    """What :func:`region_from_rows` needs from the exploration.

    Its rows, the redundancy certificate and the :class:`~.explore.Facts`
    when the explorer computed the region's vertices (else None).
    """
    return explorer.region_rows(act), explorer.redundant_rows(act), explorer.facts.get(tuple(act))


def build_batch(shared, batch):
    """Regions of a batch of :func:`build_inputs` (in a worker process): ``(regions, LP counts)``.

    ``shared`` = (sp, ev, method). Every region is a function of its inputs
    only — the LPs start cold — so the result is the serial one.
    """
    from .lp import LinearPrograms

    sp, ev, method = shared
    lps = LinearPrograms()
    regions = [region_from_rows(sp, ev, inputs, lps, method) for inputs in batch]
    return regions, dict(count=lps.count, daqp_lps=lps.daqp_lps, ball_fallbacks=lps.ball_fallbacks)


def region_from_rows(sp, ev, inputs, lps, method="daqp") -> CriticalRegion:
    """The critical region from :func:`build_inputs`: rows ``(arr, G, g, X, origin)``, certificates, vertex facts."""
    (arr, G, g, X, origin), certified, facts = inputs
    # Box rows first: the box test assumes they are part of the system.
    isbox = _matches_box(G)
    order = np.argsort(~isbox, kind="stable")
    G, g, origin = G[order], g[order], origin[order]
    nbox = int(isbox.sum())
    known = (origin >= 0) & certified[np.maximum(origin, 0)]
    facets = ball = None
    if facts is not None:
        ball = facts.ball
        th = np.maximum(-1 - origin, 0)
        facets = np.where(origin >= 0, facts.facet[np.maximum(origin, 0)], facts.theta_facet[th])
        known |= (origin < 0) & facts.theta_redundant[th]

    free, mid, half = sp.free, sp.mid, sp.half
    p, D = mid.size, half[free]
    # Chebyshev ball in θ units; redundant rows do not change it, so it is
    # computed on the full system and its centre serves the ray test too.
    Hall, hall = _to_theta(sp, G, g)
    r, cf = ball if ball is not None else lps.ball(Hall, hall, cap=np.inf)
    if r is None or r <= 0:
        r, ct = lps.ball(G, g, cap=1.0)
        cf = mid[free] + D * ct
        r = float(r * D.min())
    centre_t = (cf - mid[free]) / D
    if facets is not None and not np.any(~known & ~facets):
        keep = np.flatnonzero(facets)  # every row settled by the vertices: what minimal_rows would return
    else:
        keep = minimal_rows(G, g, nbox, centre_t, lps, method, known, facets)
    return _critical_region(sp, ev, arr, X, Hall[keep], hall[keep], r, cf)  # _to_theta works row by row


def region_from_facts(sp, ev, arr, X, facts) -> CriticalRegion:
    """The critical region of a set whose rows the vertices settled (:attr:`~.explore.Facts.rows`).

    The rows come in :func:`region_from_rows`'s order: box rows first, then
    the λ rows of the active set, the μ rows of the others and the Θ rows,
    each by row index.
    """
    G, H, h, origin = facts.rows
    act = np.zeros(sp.m, bool)
    act[arr] = True
    group = np.where(origin < 0, 2, np.where(act[np.maximum(origin, 0)], 0, 1))
    order = np.lexsort((np.where(origin < 0, -1 - origin, origin), group, ~_matches_box(G)))
    r, cf = facts.ball
    return _critical_region(sp, ev, arr, X, H[order], h[order], r, cf)


def _critical_region(sp, ev, arr, X, Hf, hr, r, cf) -> CriticalRegion:
    """The region {θ : Hf θ_f ≤ hr} (free θ block) of active set ``arr`` with its law, multipliers and ball."""
    free, mid, half = sp.free, sp.mid, sp.half
    p, D = mid.size, half[free]
    Hth = np.zeros((Hf.shape[0], p))
    Hth[:, free] = Hf

    Z, Lam = ev.law(arr, X)
    K = np.zeros((sp.n, p))
    K[:, free] = Z[:, 1:] / D
    k = Z[:, 0] - K[:, free] @ mid[free]
    # Multipliers of the original rows: the representative carries the merged
    # row's multiplier, scaled back by its norm ‖A_r‖.
    Lk = np.zeros((len(arr), p))
    Lk[:, free] = Lam[:, 1:] / D
    lk = Lam[:, 0] - Lk[:, free] @ mid[free]
    Lk /= sp.scale[arr, None]
    lk /= sp.scale[arr]
    active = tuple(sp.groups[i][0] for i in arr)  # merged rows are ordered by representative
    point = mid.copy()
    point[free] = cf
    extra = {
        "multipliers": (Lk, lk),
        "duplicate_active": tuple(sorted(j for i in arr for j in sp.groups[i][1:])),
        "fixed_parameters": tuple(sorted(set(range(p)) - set(free.tolist()))),  # the parameters preprocess fixed
    }
    return CriticalRegion(Hth, hr, K, k, active, point, float(r), extra)


def _matches_box(G):
    """Rows of G equal (to 1e-12 in every entry) to a box row ±e_k."""
    if G.shape[0] == 0 or G.shape[1] == 0:
        return np.zeros(G.shape[0], bool)
    A = np.abs(G)
    k = A.argmax(axis=1)
    r = np.arange(G.shape[0])
    top = A[r, k]
    A[r, k] = 0.0
    return (np.abs(top - 1.0) <= 1e-12) & (A.max(axis=1) <= 1e-12)
