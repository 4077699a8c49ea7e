"""Exact region merging: fewer convex regions, the same law and the same cost.

Two regions A = {θ : H_A θ ≤ h_A} and B = {θ : H_B θ ≤ h_B} that carry the same
law (F, g) and the same cost (γ, α, β) — equal to ``law_rtol`` relative — are
replaced by one region C = A ∪ B when that union is convex. Convexity is
recognised exactly (Bemporad, Fukuda & Torrisi, "Convexity recognition of the
union of polyhedra", CGTA 2001) through the *envelope*

    env(A, B) = {θ : rows of A valid on B, rows of B valid on A},

where a row a'θ ≤ b is valid on B when max_{θ∈B} a'θ ≤ b + tol (one LP). Always
A ∪ B ⊆ env(A, B), and A ∪ B is convex iff it equals its envelope. A point of
env ∖ (A ∪ B) violates some dropped row i of A and some dropped row j of B, so

    A ∪ B convex  ⇔  for every dropped pair (i, j):
                      max {t : θ ∈ env, a_i'θ ≥ b_i + t, b_j'θ ≥ d_j + t} ≤ tol

(rows have unit norm, so t is a distance). If it holds, every point of C is
within ``tol`` of A or of B — inside the evaluators' containment tolerance
when ``tol`` does not exceed it. C is env(A, B) with redundant rows removed
(LP) and a new Chebyshev centre as its interior point.

What stays exact where regions overlap (hybrid laws, ``tiebreak obj``)
---------------------------------------------------------------------
Algorithm 2 takes the least J_i(θ) over the regions containing θ, ties to the
lower index. C contains θ iff A or B does and has the same law and cost, so
the least cost is unchanged; only the *index order* can matter, through a
region D of another law whose cost ties with C's on a full-dimensional set —
that is, D has the same cost function (two different quadratics tie only on
a lower-dimensional set). C takes the position of A (the earlier one); that
is exact unless such a D, strictly between A and B in the order, overlaps B
full-dimensionally: there D used to win the tie against B and would now lose
it to C. Then C may take B's position instead (exact unless such a D between
them overlaps A); if both are blocked the pair is not merged. Checked by LP
(Chebyshev radius of B ∩ D > tol) against the current partition, so by
induction the merged partition evaluates like the original one at every θ,
up to points within ``tol`` of a facet. ``preserve="both"`` keeps
Algorithm 1 (the first containing region) exact as well, by letting every D
of another law or cost block. Where no regions overlap (mpQP partitions)
nothing ever blocks and both tiebreaks are preserved; where they do, an
optimal law needs Algorithm 2 anyway (in an mpLP overlapping regions share
one cost, so the two conditions coincide).

Grouping is on (F, g, γ, α, β) only, not on the mode sequence: in a hybrid
problem sequences that differ only in inputs that do not change u₀ or J (e.g.
the last input when it never enters the cost) give duplicate regions, and
those merge. The merged region keeps every other field (K, k, ``active``,
``sequence``) of its member that came first in the original order; those
describe that member's fixed-sequence optimiser and are exact on its original
extent, while u₀ = Fθ + g and J are exact on all of C.

Greedy and deterministic: regions are visited in partition order; each grows
by merging with the first same-group region (in order) whose bounding box
touches it and whose union with it is convex, until nothing merges. Pairs
found non-mergeable are not tested again. The result depends only on the
partition, not on timing.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from .arrays import freeze
from .errors import EmpcError
from .highs import DenseLP
from .overlaps import _bbox, _chebyshev, _irredundant

_LP = None


def _lp() -> DenseLP:
    """A HiGHS instance with feasibility tolerances tighter than ``tol``, so its answers can be compared with it."""
    global _LP
    if _LP is None:
        _LP = DenseLP()
        for opt in ("primal_feasibility_tolerance", "dual_feasibility_tolerance"):
            _LP.h.setOptionValue(opt, 1e-10)
    return _LP


@dataclasses.dataclass(frozen=True)
class MergeStats:
    """What :func:`merge_regions` did: region counts, merges, pairs tested, LPs solved, seconds."""

    before: int
    after: int
    merges: int
    pairs_tested: int
    lps: int
    seconds: float

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclasses.dataclass
class _Item:
    uid: int
    region: object
    slot: int        # position in the partition order (the original index of the member it sits at)
    rep: int         # original index whose law and cost the region carries
    lo: np.ndarray   # bounding box
    hi: np.ndarray
    alive: bool = True


def _signature(r, match_cost: bool):
    law = np.r_[np.ravel(r.F), np.ravel(r.g)]
    cost = np.r_[np.ravel(r.gamma), np.ravel(r.alpha), float(r.beta)]
    return (law, cost) if match_cost else (law, np.zeros(0))


def _same_matrix(vectors, rtol: float) -> np.ndarray:
    """[i, j] true when vector i equals vector j to ``rtol`` relative (scale max(1, max |entry|))."""
    M = len(vectors)
    V = np.array(vectors, float).reshape(M, -1) if M else np.zeros((0, 0))
    if V.shape[1] == 0:
        return np.ones((M, M), bool)
    scale = np.maximum(1.0, np.max(np.abs(V), axis=1))
    out = np.empty((M, M), bool)
    for s in range(0, M, 256):  # in blocks: memory O(256·M·len), not O(M²·len)
        blk = V[s:s + 256]
        diff = np.max(np.abs(blk[:, None, :] - V[None, :, :]), axis=2)
        out[s:s + 256] = diff <= rtol * np.maximum(scale[s:s + 256, None], scale[None, :])
    return out


class _Merger:
    def __init__(self, same, blocks, tol: float):
        self.same = same      # [i, j]: same law and cost, may merge
        self.blocks = blocks  # [i, j]: region j, between the two members in the order, can change the winner
        self.tol = tol
        self.lps = 0
        self.pairs = 0

    # ------------------------------------------------------------- LP tests
    def _max(self, c, G, g):
        """max c'θ over {Gθ ≤ g}; +inf if unbounded or failed, −inf if empty."""
        self.lps += 1
        x, obj = _lp().solve(-np.asarray(c, float), G, g)
        if x is None:
            return -np.inf if "Infeasible" in obj and "Unbounded" not in obj else np.inf
        return -obj

    def _valid_rows(self, HA, hA, B):
        """Mask of rows of A valid on region B (max over B of a'θ ≤ b + tol)."""
        tol = self.tol
        HB, hB = np.asarray(B.H), np.asarray(B.h)
        out = np.zeros(len(hA), bool)
        for i, (a, b) in enumerate(zip(HA, hA)):
            # the same (unit) row in B, at most as loose: valid without an LP
            same = np.all(np.abs(HB - a) <= 1e-12, axis=1) & (hB <= b + tol)
            if np.any(same):
                out[i] = True
                continue
            if B.point is not None and np.all(np.isfinite(B.point)) and a @ B.point > b + tol:
                continue  # B's interior point violates it
            out[i] = self._max(a, HB, hB) <= b + tol
        return out

    def _may_be_convex(self, A, B) -> bool:
        """A cheap necessary condition: A and B overlap, or share a facet hyperplane.

        Two regions with disjoint interiors have a convex union only if they are
        separated by a hyperplane that carries a facet of each, i.e. a row of A
        is the opposite of a row of B (rows are unit and irredundant).
        """
        HA, hA, HB, hB = np.asarray(A.H), np.asarray(A.h), np.asarray(B.H), np.asarray(B.h)
        scale = max(1.0, float(np.max(np.abs(np.r_[hA, hB]), initial=0.0)))
        opposite = (np.max(np.abs(HA[:, None, :] + HB[None, :, :]), axis=2) <= 1e-7) & \
                   (np.abs(hA[:, None] + hB[None, :]) <= 1e-7 * scale)
        return bool(np.any(opposite)) or self._overlaps(A, B)

    def _union_is_convex(self, A, B):
        """(is A ∪ B convex, envelope rows (G, g))."""
        if not self._may_be_convex(A, B):
            return False, None
        HA, hA, HB, hB = np.asarray(A.H), np.asarray(A.h), np.asarray(B.H), np.asarray(B.h)
        vA, vB = self._valid_rows(HA, hA, B), self._valid_rows(HB, hB, A)
        G, g = np.vstack([HA[vA], HB[vB]]), np.r_[hA[vA], hB[vB]]
        dA, dB = np.flatnonzero(~vA), np.flatnonzero(~vB)
        if dA.size == 0 or dB.size == 0:
            return True, (G, g)  # one region contains the other: env is the larger one
        p = HA.shape[1]
        env = np.column_stack([G, np.zeros(len(g))])
        c = np.r_[np.zeros(p), -1.0]
        lo, hi = np.r_[np.full(p, -np.inf), -np.inf], np.r_[np.full(p, np.inf), 1.0]
        for i in dA:
            for j in dB:
                rows = np.vstack([env, np.r_[-HA[i], 1.0], np.r_[-HB[j], 1.0]])
                rhs = np.r_[g, -hA[i], -hB[j]]
                self.lps += 1
                x, obj = _lp().solve(c, rows, rhs, lo, hi)
                if x is None:
                    if "Infeasible" in obj:
                        continue  # env ∩ beyond both rows is empty
                    return False, None  # numerical trouble: do not merge
                if x[p] > self.tol:
                    return False, None
        return True, (G, g)

    def _overlaps(self, R, D) -> bool:
        """R ∩ D full-dimensional (Chebyshev radius > tol)."""
        self.lps += 1
        _, r = _chebyshev(np.vstack([R.H, D.H]), np.r_[R.h, D.h])
        return r > self.tol

    # ------------------------------------------------------------ ordering
    def _blocked(self, items, first: _Item, second: _Item, moving: _Item) -> bool:
        """Would putting the union at ``first``'s place change the winner on ``moving``?

        True if a region of another group, between the two in partition order,
        overlaps ``moving`` (the member whose place is given up).
        """
        lo_s, hi_s = sorted((first.slot, second.slot))
        for d in items:
            if not d.alive or not (lo_s < d.slot < hi_s) or not self.blocks[first.rep, d.rep]:
                continue
            if np.any(np.minimum(d.hi, moving.hi) - np.maximum(d.lo, moving.lo) <= self.tol):
                continue  # bounding boxes do not overlap with positive width
            if self._overlaps(moving.region, d.region):
                return True
        return False

    def try_merge(self, items, a: _Item, b: _Item):
        """The merged item, or None when A ∪ B is not convex or no position keeps both tiebreaks exact."""
        self.pairs += 1
        if b.slot < a.slot:
            a, b = b, a
        ok, env = self._union_is_convex(a.region, b.region)
        if not ok:
            return None
        if not self._blocked(items, a, b, moving=b):
            slot = a.slot
        elif not self._blocked(items, b, a, moving=a):
            slot = b.slot
        else:
            return None
        G, g = _irredundant(*env)
        centre, radius = _chebyshev(G, g)
        if centre is None or radius <= 0.0:
            return None
        keep = a if a.rep < b.rep else b  # fields of the member first in the original order
        region = dataclasses.replace(keep.region, H=freeze(G), h=freeze(g), point=freeze(centre))
        return _Item(uid=-1, region=region, slot=slot, rep=keep.rep,
                     lo=np.minimum(a.lo, b.lo), hi=np.maximum(a.hi, b.hi))


def merge_regions(partition, tol: float = 1e-8, law_rtol: float = 1e-9, *, preserve: str = "obj",
                  match_cost: bool = True, progress=None):
    """Merge regions of equal law and cost whose union is convex; returns ``(partition, MergeStats)``.

    Parameters
    ----------
    partition : Partition
    tol : float
        Geometric tolerance (θ units; rows have unit norm) of the validity and
        envelope tests and of the overlap test. Keep it at or below the
        evaluators' containment tolerance (1e-8).
    law_rtol : float
        Relative tolerance for "the same law" (F, g) and "the same cost"
        (γ, α, β), each compared as one vector scaled by max(1, max |entry|).
    preserve : {"obj", "both"}
        Which evaluation must stay exact where regions overlap: ``"obj"``
        (Algorithm 2, least cost) or ``"both"`` (also Algorithm 1, first
        region — stricter, fewer merges). Without overlaps both always hold.
    match_cost : bool
        ``False`` groups by the law alone. That keeps u₀ exact only on
        partitions without overlaps, and the stored J is then the first
        member's, wrong on the rest of the merged region (``empc verify``
        compares costs and will report it); refused for overlapping partitions.
    progress : callable, optional
        ``progress(regions, remaining)`` after each visited region.

    The metadata of the result records ``"merged": {"before", "after", "tol",
    "law_rtol", "preserve", "match_cost"}`` and ``timing.merge_s``; the file format is unchanged.
    """
    t0 = time.perf_counter()
    regions = partition.regions
    if not match_cost and not (partition.continuous or partition.metadata.get("overlaps_removed")):
        raise EmpcError("merging by law alone needs a partition without overlaps; overlapping (hybrid) laws "
                        "choose by cost, so regions of different cost must not merge")
    sig = [_signature(r, match_cost) for r in regions]
    same = _same_matrix([s[0] for s in sig], law_rtol) & _same_matrix([s[1] for s in sig], law_rtol)
    if preserve not in ("obj", "both"):
        raise ValueError(f"preserve must be 'obj' or 'both', got {preserve!r}")
    if preserve == "both" or not match_cost:
        blocks = ~same
    else:  # Algorithm 2 only ties regions of the same cost; compare costs loosely, to be safe
        blocks = ~same & _same_matrix([_signature(r, True)[1] for r in regions], max(law_rtol, 1e-6))
    merger = _Merger(same, blocks, tol)
    items = []
    alone = same.sum(axis=1) == 1  # no partner: no bounding box needed (it only skips other groups' regions)
    for i, r in enumerate(regions):
        if alone[i]:
            lo, hi = np.asarray(partition.theta_lb, float), np.asarray(partition.theta_ub, float)
        else:
            lo, hi = _bbox(np.asarray(r.H), np.asarray(r.h))
            merger.lps += 2 * partition.n_theta
        items.append(_Item(uid=i, region=r, slot=i, rep=i, lo=lo, hi=hi))
    next_uid = len(items)
    by_rep = {it.rep: it for it in items}  # alive items by the original index they carry (unique)
    partners = [np.flatnonzero(row) for row in same]
    failed = set()
    merges = 0
    changed = True
    while changed:
        changed = False
        for start in sorted((it for it in items if it.alive), key=lambda it: it.slot):
            if not start.alive:
                continue
            cur = start
            grown = True
            while grown:
                grown = False
                group = sorted((by_rep[j] for j in partners[cur.rep] if j in by_rep), key=lambda it: it.slot)
                for b in group:
                    if b is cur or (min(cur.uid, b.uid), max(cur.uid, b.uid)) in failed:
                        continue
                    if np.any(b.lo > cur.hi + tol) or np.any(cur.lo > b.hi + tol):
                        continue  # bounding boxes do not touch
                    merged = merger.try_merge(items, cur, b)
                    if merged is None:
                        failed.add((min(cur.uid, b.uid), max(cur.uid, b.uid)))
                        continue
                    cur.alive = b.alive = False
                    del by_rep[cur.rep], by_rep[b.rep]
                    merged.uid, next_uid = next_uid, next_uid + 1
                    items.append(merged)
                    by_rep[merged.rep] = merged
                    cur, grown, changed = merged, True, True
                    merges += 1
                    break
            if progress is not None:
                progress(sum(it.alive for it in items), sum(it.alive and it.slot > start.slot for it in items))
    out = tuple(it.region for it in sorted((it for it in items if it.alive), key=lambda it: it.slot))
    seconds = time.perf_counter() - t0
    stats = MergeStats(before=len(regions), after=len(out), merges=merges, pairs_tested=merger.pairs,
                       lps=merger.lps, seconds=round(seconds, 6))
    meta = dict(partition.metadata)
    meta["merged"] = {"before": len(regions), "after": len(out), "tol": tol, "law_rtol": law_rtol,
                      "preserve": preserve, "match_cost": bool(match_cost)}
    meta["timing"] = {**meta.get("timing", {}), "merge_s": round(seconds, 6)}
    return dataclasses.replace(partition, regions=out, metadata=meta), stats
