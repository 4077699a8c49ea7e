"""Scenario plugin ``drone``: the explicit law flies the Ar.Drone yaw loop of the paper (§V.B, Fig. 2).

Registered under the ``empc.scenarios`` entry-point group; ``empc simulate
problems/drone.yaml`` picks it because its name equals the problem's name.

The loop (:func:`yaw.simulate`), once per control step k at time t_k:

1. **measure** y_k = x_k + v_k, x = [ψ̇, ψ] the true state, v_k normal with
   std ``noise_psi_dot`` (rad/s) and ``noise_psi`` (rad);
2. **estimate** with a Kalman filter on the controller's forward-Euler model
   discretised at the *actual* period of the previous step h_{k−1}
   (:class:`yaw.KalmanFilter`, time-varying gain as in the paper);
3. **θ by parameter name** from ``psi_dot`` = ψ̇̂, ``psi`` = ψ̂, ``u_prev``,
   ``psi_dot_ref`` = ψ̇_ref(t_k) and ``psi_ref`` = ψ_ref(t_k), the harmonic
   reference ψ_ref(t) = A sin(2π t / T) and its derivative, in the problem's
   parameter order, clipped into the parameter box;
4. **u = law(θ)[0]**; NaN (θ in no region) holds the previous input and is
   counted in ``nan_steps``;
5. **plant**: ψ̈ = −K2 ψ̇ + K1 u integrated exactly over h_k with u held
   (matrix exponential, :func:`yaw.exact`), then process noise on ψ̇ with std
   ``process_noise`` · √(h_k/Ts) (rad/s).

K1, K2 and Ts are read back from the problem's Euler model
(A = [[1 − K2 Ts, 0], [Ts, 1]], B = [[K1 Ts], [0]]); the control period h_k
is drawn (seeded) from a normal distribution around Ts (std 2.5 ms)
truncated to the paper's 15–27 ms. The constraint limits checked are the
problem's (|u| ≤ 1, |Δu| ≤ 0.005, |ψ̇| ≤ 2 for drone.yaml), with a 1e-9
tolerance; ψ̇ is checked on the true state.

Options of :meth:`DroneScenario.run` (a mapping; all optional):
``duration`` (20 s), ``seed`` (0), ``render`` (a ``.png`` path or None: a
figure like the paper's Fig. 2; needs matplotlib, ``pip install
'empc[plot]'``), ``process_noise`` (0.02), ``noise_psi_dot`` (0.05),
``noise_psi`` (0.01), ``jitter`` ("normal", "uniform" or "none": h_k = Ts),
``period_min`` (0.015), ``period_max`` (0.027), ``period_std`` (0.0025),
``ref_amplitude`` (1.0 rad), ``ref_period`` (10 s), ``x0`` and ``x0_hat``
(true and estimated initial state, (0, 0)), ``kf_q`` / ``kf_r`` (filter
noise stds, default: the simulated ones with floors 0.005 / 1e-3),
``box`` ((lb, ub) of θ instead of the problem's), ``progress``
(``progress(done, total)``). Other keys (``games``, ``max_pipes`` ...) are
ignored; ``window`` is refused.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from empc_cli.errors import PluginError
from empc_cli.plugin_api import Capabilities

from .yaw import VOCABULARY, Config, KalmanFilter, Trace, exact, euler, simulate

__all__ = ["scenario", "DroneScenario", "model_constants", "summarise", "Config", "KalmanFilter", "Trace",
           "exact", "euler", "simulate", "VOCABULARY"]

#: K1, K2, Ts of the paper; used when no problem is given.
PAPER = {"K1": 92.880, "K2": 3.717, "Ts": 0.02}
TOL = 1e-9
_FLOAT_OPTIONS = ("process_noise", "noise_psi_dot", "noise_psi", "period_min", "period_max", "period_std",
                  "ref_amplitude", "ref_period")


def model_constants(problem) -> dict:
    """K1, K2, Ts read back from the problem's Euler yaw model (the paper's values without a problem)."""
    if problem is None:
        return dict(PAPER)
    m = problem.model
    A, B, Ts = np.asarray(getattr(m, "A", np.zeros(0))), np.asarray(getattr(m, "B", np.zeros(0))), m.Ts
    ok = A.shape == (2, 2) and B.shape == (2, 1) and Ts
    if ok:
        ok = np.allclose([A[0, 1], A[1, 0], A[1, 1], B[1, 0]], [0.0, Ts, 1.0, 0.0], atol=1e-12)
    if not ok:
        raise PluginError(f"model: the drone scenario needs the Euler yaw model A = [[1 - K2*Ts, 0], [Ts, 1]], "
                          f"B = [[K1*Ts], [0]] with sampling_time Ts (problem {problem.name!r} has another)")
    return {"K1": float(B[0, 0] / Ts), "K2": float((1.0 - A[0, 0]) / Ts), "Ts": float(Ts)}


def _limits(problem) -> dict:
    """The bounds the run is checked against: the problem's, else the paper's."""
    lim = {"u": (-1.0, 1.0), "du": (-0.005, 0.005), "psi_dot": (-2.0, 2.0)}
    c = getattr(problem, "constraints", None)
    if c is not None:
        if c.inputs is not None:
            lim["u"] = (float(c.inputs.lb[0]), float(c.inputs.ub[0]))
        if c.delta_u is not None:
            lim["du"] = (float(c.delta_u.lb[0]), float(c.delta_u.ub[0]))
        if c.states is not None:
            lim["psi_dot"] = (float(c.states.lb[0]), float(c.states.ub[0]))
    return lim


def _names_and_box(problem, options) -> tuple:
    if problem is not None and getattr(problem, "parameters", None):
        names = tuple(problem.theta_names)
        lb, ub = np.asarray(problem.theta_lb, float), np.asarray(problem.theta_ub, float)
    else:
        names, lb, ub = VOCABULARY, np.full(5, -np.inf), np.full(5, np.inf)
    unknown = [n for n in names if n not in VOCABULARY]
    if unknown:
        raise PluginError(f"parameters: the drone scenario cannot supply {', '.join(map(repr, unknown))} "
                          f"(it knows {', '.join(VOCABULARY)})")
    if options.get("box") is not None:
        lb, ub = (np.asarray(b, float) for b in options["box"])
    return names, lb, ub


def _outside(v: np.ndarray, lo: float, hi: float) -> int:
    return int(np.count_nonzero((v < lo - TOL) | (v > hi + TOL)))


def summarise(trace: Trace, limits: Mapping[str, tuple]) -> dict:
    """Tracking RMS, estimation RMS, constraint violations, NaN steps, evaluation time and period statistics."""
    e_psi = trace.x[:, 1] - trace.psi_ref
    e_dot = trace.x[:, 0] - trace.psi_dot_ref
    est = trace.x_hat - trace.x
    du = trace.u - trace.u_prev
    viol = {"u": _outside(trace.u, *limits["u"]), "du": _outside(du, *limits["du"]),
            "psi_dot": _outside(trace.x[:, 0], *limits["psi_dot"])}
    us = trace.eval_ns / 1e3
    rms = lambda v: float(np.sqrt(np.mean(np.square(v))))  # noqa: E731
    return {
        "steps": int(trace.t.size),
        "time": float(trace.t[-1] + trace.h[-1]),
        "rms_psi": rms(e_psi),
        "rms_psi_dot": rms(e_dot),
        "max_abs_error_psi": float(np.max(np.abs(e_psi))),
        "est_rms_psi": rms(est[:, 1]),
        "est_rms_psi_dot": rms(est[:, 0]),
        "violations": viol,
        "violation_steps": int(sum(viol.values())),
        "nan_steps": int(np.count_nonzero(trace.nan)),
        "clipped_steps": int(np.count_nonzero(trace.clipped)),
        "max_abs_u": float(np.max(np.abs(trace.u))),
        "max_abs_du": float(np.max(np.abs(du))),
        "max_abs_psi_dot": float(np.max(np.abs(trace.x[:, 0]))),
        "eval_us_min": float(np.min(us)),
        "eval_us_median": float(np.median(us)),
        "eval_us_max": float(np.max(us)),
        "period_ms_min": float(np.min(trace.h) * 1e3),
        "period_ms_mean": float(np.mean(trace.h) * 1e3),
        "period_ms_max": float(np.max(trace.h) * 1e3),
    }


def _rows(s: dict, limits: Mapping[str, tuple], cfg: Config) -> dict:
    """Human-readable rows (label → value) for ``empc simulate``'s table."""
    v = s["violations"]
    return {
        "steps": f"{s['steps']} in {s['time']:.2f} s",
        "control period h_k": f"{s['period_ms_min']:.1f} / {s['period_ms_mean']:.1f} / {s['period_ms_max']:.1f} ms "
                              f"(min / mean / max, {cfg.jitter})",
        "reference": f"ψ_ref = {cfg.ref_amplitude:g} sin(2π t / {cfg.ref_period:g} s)",
        "RMS error ψ": f"{s['rms_psi']:.4f} rad (max {s['max_abs_error_psi']:.4f})",
        "RMS error ψ̇": f"{s['rms_psi_dot']:.4f} rad/s",
        "RMS estimation error ψ, ψ̇": f"{s['est_rms_psi']:.4f} rad, {s['est_rms_psi_dot']:.4f} rad/s",
        "constraint violations": f"{s['violation_steps']} (|u| > {limits['u'][1]:g}: {v['u']}, "
                                 f"|Δu| > {limits['du'][1]:g}: {v['du']}, |ψ̇| > {limits['psi_dot'][1]:g}: "
                                 f"{v['psi_dot']})",
        "NaN steps (input held)": str(s["nan_steps"]),
        "law evaluation": f"{s['eval_us_min']:.1f} / {s['eval_us_median']:.1f} / {s['eval_us_max']:.1f} µs "
                          f"(min / median / max)",
    }


class DroneScenario:
    """The ``drone`` scenario: numpy and scipy; matplotlib for ``render``."""

    name = "drone"
    version = "0.1.0"
    capabilities = Capabilities(
        problems=frozenset({"lti-quadratic", "lti-linear"}),
        requires=("numpy", "scipy"),
        notes="Ar.Drone yaw loop (paper Fig. 2): exact plant, Kalman filter, 15-27 ms period jitter, harmonic "
              "reference; θ by name from psi_dot, psi, u_prev, psi_dot_ref, psi_ref; --render needs matplotlib: "
              "pip install 'empc[plot]'",
    )

    def config(self, problem, options: Mapping[str, Any]) -> Config:
        """The :class:`Config` of a run: the problem's K1, K2, Ts and the options."""
        kw = dict(model_constants(problem))
        if options.get("duration") is not None:
            kw["duration"] = float(options["duration"])
        kw["seed"] = int(options.get("seed") or 0)
        for key in _FLOAT_OPTIONS:
            if options.get(key) is not None:
                kw[key] = float(options[key])
        for key in ("x0", "x0_hat", "kf_q", "kf_r"):
            if options.get(key) is not None:
                kw[key] = tuple(float(v) for v in options[key])
        if options.get("jitter") is not None:
            kw["jitter"] = str(options["jitter"])
        cfg = Config(**kw)
        if not cfg.duration > 0 or not math.isfinite(cfg.duration):
            raise ValueError(f"duration: must be a positive number of seconds, got {cfg.duration}")
        if not 0 < cfg.period_min <= cfg.period_max:
            raise ValueError(f"period_min, period_max: need 0 < min <= max, got {cfg.period_min}, {cfg.period_max}")
        return cfg

    def run(self, problem, law: Callable[[np.ndarray], np.ndarray], options: Mapping[str, Any]) -> dict:
        """Fly ``options['duration']`` seconds; return RMS errors, violations, NaN steps, timing (and a figure)."""
        options = dict(options or {})
        if options.get("window"):
            raise PluginError("--window: the drone scenario has no live window; use --render FILE.png")
        render = options.get("render")
        if render is not None:
            from .plot import check_render

            check_render(render)
        cfg = self.config(problem, options)
        names, lb, ub = _names_and_box(problem, options)
        limits = _limits(problem)
        trace = simulate(law, cfg, names=names, lb=lb, ub=ub)
        if options.get("progress") is not None:
            options["progress"](trace.t.size, trace.t.size)
        stats = summarise(trace, limits)
        rendered = None
        if render is not None:
            from .plot import render_figure

            rendered = render_figure(trace, render, cfg=cfg, stats=stats, limits=limits,
                                     title=f"empc simulate — {getattr(problem, 'name', 'drone')}")
        return {
            "scenario": self.name,
            **stats,
            "summary": _rows(stats, limits, cfg),
            "seed": cfg.seed,
            "duration": cfg.duration,
            "model": {"K1": cfg.K1, "K2": cfg.K2, "Ts": cfg.Ts},
            "noise": {"process_psi_dot": cfg.process_noise, "measurement_psi_dot": cfg.noise_psi_dot,
                      "measurement_psi": cfg.noise_psi},
            "period": {"jitter": cfg.jitter, "min": cfg.period_min, "max": cfg.period_max, "std": cfg.period_std},
            "reference": {"amplitude": cfg.ref_amplitude, "period": cfg.ref_period},
            "limits": {k: list(v) for k, v in limits.items()},
            "render": str(rendered) if rendered is not None else None,
            **({"trace": trace_series(trace, getattr(problem, "name", "drone"))} if options.get("trace") else {}),
        }


def trace_series(trace, name: str) -> dict:
    """The run as the scenario trace format (see :class:`empc_cli.plugin_api.Scenario`): ψ, ψ̇ and u over t."""
    def values(a):
        return [float(v) for v in np.asarray(a, float)]

    return {
        "title": f"empc simulate — {name}: yaw tracking",
        "x": {"label": "t [s]", "values": values(trace.t)},
        "series": [
            {"label": "psi [rad]", "values": values(trace.x[:, 1]), "panel": 0, "step": False},
            {"label": "psi_ref [rad]", "values": values(trace.psi_ref), "panel": 0, "step": False},
            {"label": "psi_dot [rad/s]", "values": values(trace.x[:, 0]), "panel": 1, "step": False},
            {"label": "psi_dot_ref [rad/s]", "values": values(trace.psi_dot_ref), "panel": 1, "step": False},
            {"label": "u", "values": values(trace.u), "panel": 2, "step": True},
        ],
    }


scenario = DroneScenario()
