"""LPs answered without a HiGHS model: the certified DAQP Chebyshev ball and the mpLP facet witnesses.

* :func:`empc_cli.ball.certified_ball` must agree with the HiGHS LP
  (:meth:`empc_cli.highs.DenseLP.chebyshev`) on the radius wherever it
  answers, give a centre that is that far inside every row, report empty
  sets by a negative radius and respect the cap;
* the mpLP explorer's facet test (:meth:`Geometry.facet_on_boundary`)
  answers "not on the boundary" from an earlier LP's maximiser: on seeded
  directions and offsets it must give the answer of a fresh LP over the
  feasible parameter set every time, and the witnesses must actually save
  LPs.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import linprog

from empc_cli.ball import certified_ball
from empc_cli.compile import compile_problem
from empc_cli.highs import DenseLP
from empc_cli.loader import load_problem_text
from empc_cli.plugin_api import SolveOptions

ROOT = Path(__file__).resolve().parents[1]


def _polytope(rng, m, p):
    G = rng.normal(size=(m, p)) * rng.uniform(0.1, 10.0, size=(m, 1))  # rows of any norm
    g = rng.uniform(0.1, 2.0, size=m) * np.linalg.norm(G, axis=1)
    return np.vstack([G, np.eye(p), -np.eye(p)]), np.concatenate([g, np.full(2 * p, 3.0)])


@pytest.mark.parametrize("seed", range(6))
def test_certified_ball_matches_highs(seed):
    rng = np.random.default_rng(seed)
    lp = DenseLP()
    answered = 0
    for _ in range(40):
        p = int(rng.integers(1, 6))
        G, g = _polytope(rng, int(rng.integers(1, 30)), p)
        c_ref, r_ref = lp.chebyshev(G, g)
        found = certified_ball(G, g, cap=1e3)
        if found is None:
            continue
        answered += 1
        r, c = found
        assert r == pytest.approx(r_ref, abs=1e-8)
        nrm = np.linalg.norm(G, axis=1)
        assert np.all(g - G @ c >= r * nrm - 1e-8)
        centre, radius = lp.ball(G, g)
        assert radius == pytest.approx(r_ref, abs=1e-8) and np.all(g - G @ centre >= radius * nrm - 1e-8)
    assert answered >= 30  # DAQP certifies almost every one of these


def test_certified_ball_empty_capped_and_duplicates():
    # x ≤ −1 and −x ≤ −1 (x ≥ 1): empty by a margin of 1
    G, g = np.array([[1.0], [-1.0]]), np.array([-1.0, -1.0])
    r, _ = certified_ball(G, g)
    assert r == pytest.approx(-1.0, abs=1e-9)
    # the unit square with a duplicated and a redundant row, capped at 0.25
    G = np.array([[1.0, 0], [-1, 0], [0, 1], [0, -1], [1, 0], [1, 1]])
    g = np.array([1.0, 1, 1, 1, 1, 5])
    r, c = certified_ball(G, g)
    assert r == pytest.approx(1.0, abs=1e-9) and np.allclose(c, 0.0, atol=1e-8)
    r, c = certified_ball(G, g, cap=0.25)
    assert r == pytest.approx(0.25, abs=1e-12) and np.all(g - G @ c >= 0.25 * np.linalg.norm(G, axis=1) - 1e-9)


def _mplp_geometry(file, N):
    """The mpLP explorer's geometry of a shipped problem with horizon N."""
    from empc_backend_mplp.geometric import Geometry

    text = (ROOT / "problems" / file).read_text(encoding="utf-8")
    text = re.sub(r"^horizon:\s*\d+", f"horizon: {N}", text, flags=re.M)
    return Geometry(compile_problem(load_problem_text(text, file)))


def _facet_lp_value(geo, a):
    """max a't over {(z, t) : A z − S t ≤ b (= on equalities), TG t ≤ Tg, t ∈ [−1, 1]^p} by scipy's HiGHS."""
    n, p = geo.n, geo.p
    M = np.hstack([geo.A, -geo.S])
    ine, eq = ~geo.eq, geo.eq
    A_ub = np.vstack([M[ine], np.hstack([np.zeros((geo.TG.shape[0], n)), geo.TG])])
    b_ub = np.concatenate([geo.b[ine], geo.Tg])
    res = linprog(np.r_[np.zeros(n), -a], A_ub=A_ub, b_ub=b_ub, A_eq=M[eq] if eq.any() else None,
                  b_eq=geo.b[eq] if eq.any() else None, bounds=[(None, None)] * n + [(-1, 1)] * p, method="highs")
    assert res.status == 0
    return -res.fun


@pytest.mark.parametrize("N", [3, 5])
def test_facet_witnesses_give_the_lp_answer(N):
    geo = _mplp_geometry("double_integrator_inf.yaml", N)
    assert not geo.whole_box()  # the facet LPs are real here
    rng = np.random.default_rng(N)
    checked = 0
    for _ in range(150):
        a = rng.normal(size=geo.p)
        a /= np.linalg.norm(a)
        best = _facet_lp_value(geo, a)
        h = best + rng.choice([-1.0, 1.0]) * 10.0 ** rng.uniform(-5, -0.5)
        assert geo.facet_on_boundary(a, h) == (best <= h + 1e-9)
        checked += 1
    assert checked == 150
    assert geo.stats["facet_witness"] > 0 and geo.stats["facet_lps"] < 150


def test_witness_shortcut_leaves_the_partition_unchanged():
    from empc_backend_mplp import backend, geometric

    prog = _mplp_geometry("double_integrator_inf.yaml", 3).P
    with_w = backend.solve(prog, SolveOptions())
    saved = geometric.WITNESS_MARGIN
    try:
        geometric.WITNESS_MARGIN = np.inf  # no witness ever answers: every facet takes its LP
        without = backend.solve(prog, SolveOptions())
    finally:
        geometric.WITNESS_MARGIN = saved
    assert with_w.stats["facet_witness"] > 0 and without.stats["facet_witness"] == 0
    assert with_w.stats["facet_lps"] < without.stats["facet_lps"]
    assert [r.active for r in with_w.regions] == [r.active for r in without.regions]
    for x, y in zip(with_w.regions, without.regions):
        assert np.array_equal(x.H, y.H) and np.array_equal(x.h, y.h) and np.array_equal(x.K, y.K)


def test_uncertified_balls_get_one_closer_retry(monkeypatch):
    """On the drone a few ball LPs have degenerate optima whose first DAQP answer (eps_prox 1e-2)
    is not certified; the retry with eps_prox 1e-6 certifies them, so none falls back to HiGHS."""
    import empc_cli.ball as ball
    from empc_backend_mpqp import backend

    first = {"tried": 0, "uncertified": 0}
    inner = ball._certified

    def counted(A, bup, blo, f, g, top, settings):
        out = inner(A, bup, blo, f, g, top, settings)
        if settings["eps_prox"] != ball.RETRY_PROX:
            first["tried"] += 1
            first["uncertified"] += out is None
        return out

    monkeypatch.setattr(ball, "_certified", counted)
    res = backend.solve(compile_problem(load_problem_text((ROOT / "problems" / "drone.yaml").read_text(), "drone.yaml")),
                        SolveOptions())
    assert first["tried"] >= res.stats["regions"] and first["uncertified"] > 0
    assert res.stats["ball_fallbacks"] == 0
