"""Lattice labels → polyhedral critical regions in θ.

The labels (u₀, J*) live on the integer points of the x_0 box. Two axes of
it are chosen: the *run* axis r and the *sweep* axis s (the two largest
extents among the non-looped states); every other state is a *cell* axis.
In each cell (one integer value of every cell axis) the 2-D label image over
(r, s) is cut, column by column, into runs of equal label along r; columns
that have the same run labels, with run boundaries affine in s, form a
*piece*, and each run of a piece becomes one convex region

    s ∈ [s_a − ½, s_b + ½],   L(s) − ½ ≤ r ≤ U(s) + ½

(L, U the affine boundaries; ½ keeps every lattice point strictly inside,
and neighbouring runs share their boundary line, so the regions tile the
plane). Cells with the same pieces merge into intervals along the cell axes
(c ∈ [c_a − ½, c_b + ½]). Infeasible runs get no region (NaN there).

A region in x_0 is pulled back to θ through x_0 = M θ + m and intersected
with the θ box; rows are normalised and parallel duplicates dropped, and a
Chebyshev LP gives each region its interior point (regions empty within the
box are dropped).
"""

from __future__ import annotations

import numpy as np

from empc_cli.program import CriticalRegion


class ConstantLaw:
    """The program a reach region names: z = [u₀; J] = K θ + k (so u₀ and J are affine in θ)."""

    kind = "lattice"

    def __init__(self, n_u: int, n_theta: int):
        self.n_u, self.n_theta = n_u, n_theta

    def u0_law(self, K, k):
        K, k = np.asarray(K, float), np.asarray(k, float)
        return K[:self.n_u], k[:self.n_u]

    def law_cost(self, K, k):
        K, k = np.asarray(K, float), np.asarray(k, float)
        return np.zeros((self.n_theta, self.n_theta)), K[self.n_u].copy(), float(k[self.n_u])


def _pieces(img):
    """Pieces of a 2-D label image (R × S): tuples ``(s_a, s_b, bounds, labels)``.

    ``bounds`` is a tuple ``(b0, slope)`` per inner boundary (start index of
    run j+1 at column s_a, and its change per column).
    """
    R, S = img.shape
    out = []
    s = 0
    change = np.zeros((R, S), bool)
    change[0] = True
    change[1:] = img[1:] != img[:-1]
    rr, cc = np.nonzero(change.T)  # column-major: per column its run starts in order
    split = np.searchsorted(rr, np.arange(1, S))
    starts_all = np.split(cc, split)
    cols = [(st, img[st, j]) for j, st in enumerate(starts_all)]
    while s < S:
        starts, labs = cols[s]
        b0 = starts[1:]
        slope = None
        e = s
        while e + 1 < S:
            st2, lb2 = cols[e + 1]
            if len(lb2) != len(labs) or np.any(lb2 != labs):
                break
            d = st2[1:] - (b0 + (0 if slope is None else slope * (e - s)))
            if slope is None:
                cand = st2[1:] - b0
                if not _thin_ok(b0, cand, R, e + 1 - s):
                    break
                slope = cand
            elif np.any(d != slope):
                break
            elif not _thin_ok(b0, slope, R, e + 1 - s):
                break
            e += 1
        if slope is None:
            slope = np.zeros_like(b0)
        out.append((s, e, tuple(zip(b0.tolist(), slope.tolist())), tuple(labs.tolist())))
        s = e + 1
    return tuple(out)


def _thin_ok(b0, slope, R, span):
    """Whether the runs' boundary lines stay ordered over the thickened columns [−½, span + ½]."""
    if b0.size == 0:
        return True
    lo = np.concatenate([[0.0], b0])
    sl = np.concatenate([[0.0], slope])
    hi = np.concatenate([b0, [float(R)]])
    sh = np.concatenate([slope, [0.0]])
    for t in (-0.5, span + 0.5):
        if np.any((hi + sh * t) - (lo + sl * t) < 0.25):
            return False
    return True


def _merge_axis(cells, axis):
    """Merge cells (dict: tuple of (a, b) intervals → piece id) along ``axis`` where adjacent and equal."""
    groups = {}
    for key, pid in cells.items():
        rest = key[:axis] + key[axis + 1:]
        groups.setdefault((rest, pid), []).append(key[axis])
    out = {}
    for (rest, pid), ivs in groups.items():
        ivs.sort()
        a, b = ivs[0]
        for c, d in ivs[1:]:
            if c == b + 1:
                b = d
            else:
                out[rest[:axis] + ((a, b),) + rest[axis:]] = pid
                a, b = c, d
        out[rest[:axis] + ((a, b),) + rest[axis:]] = pid
    return out


def compress(lat, labels: dict, table: list, tolerances):
    """Critical regions (θ) of the lattice law; returns ``(regions, stats)``."""
    from empc_cli.highs import DenseLP

    nx, p, nu = lat.nx, lat.M.shape[1], lat.nu
    grid_states = list(lat.endo_idx) + list(lat.vec_idx)
    grid_shape = tuple(lat.x0_shape) + tuple(int(s) for s in lat.vec_size)
    # run and sweep axes: the two largest extents among the grid states
    order = sorted(range(len(grid_states)), key=lambda i: (-grid_shape[i], i))
    r_ax = order[0] if order else None
    s_ax = order[1] if len(order) > 1 else None
    other = [i for i in range(len(grid_states)) if i not in (r_ax, s_ax)]
    cell_states = [grid_states[i] for i in other] + list(lat.loop_idx)

    piece_ids: dict = {}
    piece_list: list = []
    cells = {}
    done = {}
    for lv, arr in labels.items():
        key_arr = id(arr)
        if key_arr not in done:
            full = arr.reshape(grid_shape) if grid_shape else arr.reshape(())
            per = {}
            if r_ax is None:
                per[()] = piece_ids.setdefault(((0, 0, (), (int(full),)),), len(piece_ids))
            else:
                axes = [r_ax] + ([s_ax] if s_ax is not None else []) + other
                t = np.transpose(full, axes)
                if s_ax is None:
                    t = t[:, None]
                for idx in np.ndindex(*t.shape[2:]):
                    img = t[(slice(None), slice(None)) + idx]
                    pcs = _pieces(img)
                    if pcs not in piece_ids:
                        piece_ids[pcs] = len(piece_list)
                        piece_list.append(pcs)
                    per[idx] = piece_ids[pcs]
            done[key_arr] = per
        for idx, pid in done[key_arr].items():
            vals = [int(lat.x0_lo[grid_states[a]]) + int(i) for a, i in zip(other, idx)]
            coords = tuple((v, v) for v in vals) + tuple((int(v), int(v)) for v in lv)
            cells[coords] = pid
    n_cells = len(cells)
    # merge along the cell axes, the looped ones (clocks) first
    axes_order = list(range(len(other), len(cell_states))) + list(range(len(other)))
    for ax in axes_order:
        cells = _merge_axis(cells, ax)

    lo = lat.x0_lo.astype(float)
    R = grid_shape[r_ax] if r_ax is not None else 1
    rs = grid_states[r_ax] if r_ax is not None else None
    ss = grid_states[s_ax] if s_ax is not None else None
    lp = DenseLP()
    law = ConstantLaw(nu, p)
    tlo, thi = lat.problem.theta_lb, lat.problem.theta_ub
    box_H = np.vstack([np.eye(p), -np.eye(p)])
    box_h = np.concatenate([thi, -tlo])
    regions = []
    dropped = 0
    centre = 0.5 * (tlo + thi)
    Mpinv = np.linalg.pinv(lat.M)
    lp_calls = 0
    for coords in sorted(cells):
        pid = cells[coords]
        base_rows, base_rhs = [], []
        for j, (a, b) in zip(cell_states, coords):
            e = np.zeros(nx)
            e[j] = 1.0
            base_rows += [e, -e]
            base_rhs += [b + 0.5, -(a - 0.5)]
        for (sa, sb, bounds, labs) in piece_list[pid]:
            rows0, rhs0 = list(base_rows), list(base_rhs)
            if ss is not None:
                e = np.zeros(nx)
                e[ss] = 1.0
                rows0 += [e, -e]
                rhs0 += [lo[ss] + sb + 0.5, -(lo[ss] + sa - 0.5)]
            s_mid = (sa + sb) // 2
            for j, lab in enumerate(labs):
                if lab < 0:
                    continue
                rows, rhs = list(rows0), list(rhs0)
                # a lattice point of the run (the guess for the interior point)
                xs = np.zeros(nx)
                for jj, (a, b) in zip(cell_states, coords):
                    xs[jj] = (a + b) // 2
                if ss is not None:
                    xs[ss] = lo[ss] + s_mid
                if rs is not None:
                    L = bounds[j - 1][0] + bounds[j - 1][1] * (s_mid - sa) if j > 0 else 0
                    U = bounds[j][0] + bounds[j][1] * (s_mid - sa) - 1 if j < len(labs) - 1 else R - 1
                    xs[rs] = lo[rs] + (L + U) // 2
                if rs is not None:
                    # lower boundary: r_idx ≥ b0 + slope (s_idx − s_a) − ½
                    if j > 0:
                        b0, sl = bounds[j - 1]
                        row = np.zeros(nx)
                        row[rs] = -1.0
                        off = 0.0
                        if ss is not None:
                            row[ss] = sl
                            off = sl * (lo[ss] + sa)
                        rows.append(row)
                        rhs.append(-(b0 + lo[rs]) + 0.5 + off)
                    else:
                        row = np.zeros(nx)
                        row[rs] = -1.0
                        rows.append(row)
                        rhs.append(-(lo[rs] - 0.5))
                    if j < len(labs) - 1:
                        b0, sl = bounds[j]
                        row = np.zeros(nx)
                        row[rs] = 1.0
                        off = 0.0
                        if ss is not None:
                            row[ss] = -sl
                            off = -sl * (lo[ss] + sa)
                        rows.append(row)
                        rhs.append((b0 - 1 + lo[rs]) + 0.5 + off)
                    else:
                        row = np.zeros(nx)
                        row[rs] = 1.0
                        rows.append(row)
                        rhs.append(lo[rs] + R - 1 + 0.5)
                Hx, hx = np.array(rows), np.array(rhs)
                H = np.vstack([Hx @ lat.M, box_H])
                h = np.concatenate([hx - Hx @ lat.m0, box_h])
                guess = centre + Mpinv @ (xs - lat.m0 - lat.M @ centre)
                reg, used_lp = _finish(H, h, lp, tolerances, guess)
                lp_calls += used_lp
                if reg is None:
                    dropped += 1
                    continue
                Hn, hn, point, radius = reg
                u, J = table[lab]
                K = np.zeros((nu + 1, p))
                k = np.array(list(u) + [J], float)
                regions.append(CriticalRegion(H=Hn, h=hn, K=K, k=k, active=(), point=point, radius=radius,
                                              extra={"program": law}))
    stats = {"chebyshev_lps": lp_calls, "cells": n_cells, "merged_cells": len(cells), "pieces": len(piece_list), "empty_dropped": dropped,
             "run_axis": lat.state_names[rs] if rs is not None else "",
             "sweep_axis": lat.state_names[ss] if ss is not None else ""}
    return regions, stats


def _finish(H, h, lp, tolerances, guess=None):
    """Normalise, drop zero and parallel-duplicate rows, find an interior point.

    ``(region or None if empty, whether an LP was needed)``: the point is
    ``guess`` (the preimage of a lattice point of the region) when it lies
    strictly inside, with its distance to the nearest facet as the radius;
    else the Chebyshev centre.
    """
    nrm = np.linalg.norm(H, axis=1)
    zero = nrm <= 1e-12
    if np.any(h[zero] < -1e-9):
        return None, False
    H, h = H[~zero] / nrm[~zero, None], h[~zero] / nrm[~zero]
    key = np.round(H, 12)
    _, first, inv = np.unique(key, axis=0, return_index=True, return_inverse=True)
    inv = inv.ravel()
    best = np.full(len(first), np.inf)
    np.minimum.at(best, inv, h)
    keep = np.sort(first)
    Hk = H[keep]
    hk = best[inv[keep]]
    if guess is not None:
        slack = float(np.min(hk - Hk @ guess))
        if slack > max(tolerances.region, 1e-6):
            return (Hk, hk, guess, slack), False
    point, radius = lp.chebyshev(Hk, hk)
    if point is None or radius <= tolerances.region:
        return None, True
    return (Hk, hk, point, radius), True
