"""The yaw loop of the Ar.Drone: exact plant, Euler Kalman filter, jittered period, closed loop.

Continuous-time model (paper eq. 13), state x = [ψ̇, ψ]::

    ẋ = Ac x + Bc u,   Ac = [[−K2, 0], [1, 0]],   Bc = [[K1], [0]]

* :func:`exact` — the plant over one period h with u held (zero-order hold),
  ``expm([[Ac, Bc], [0, 0]] h) = [[Φ(h), Γ(h)], [0, 1]]`` (:func:`exact_expm`), i.e.
  Φ = [[e^{−K2 h}, 0], [(1 − e^{−K2 h})/K2, 1]],
  Γ = [[K1 (1 − e^{−K2 h})/K2], [K1 (h − (1 − e^{−K2 h})/K2)/K2]].
* :func:`euler` — the controller's model (paper eq. 14) at period h:
  A(h) = [[1 − K2 h, 0], [h, 1]], B(h) = [[K1 h], [0]].
* :class:`KalmanFilter` — time-varying-gain Kalman filter on the Euler model
  at the actual period h_k, measuring y = x + v.
* :func:`periods` — the control periods h_k (seeded).
* :func:`simulate` — the closed loop; returns a :class:`Trace` of arrays.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from scipy.linalg import expm

__all__ = ["exact", "exact_expm", "euler", "KalmanFilter", "periods", "reference", "Config", "Trace", "simulate", "VOCABULARY"]

#: Parameter names the scenario can supply, in the drone problem's order.
VOCABULARY = ("psi_dot", "psi", "u_prev", "psi_dot_ref", "psi_ref")


def exact(K1: float, K2: float, h: float) -> tuple:
    """(Φ(h), Γ(h)) of ẋ = Ac x + Bc u with u held over h, in closed form (see the module docstring).

    Equal to :func:`exact_expm` to rounding, and about a hundred times faster
    per step (``expm`` runs a Padé approximant through LAPACK).
    """
    a = math.exp(-K2 * h)
    s = -math.expm1(-K2 * h) / K2            # (1 − e^{−K2 h}) / K2 = ∫₀ʰ e^{−K2 τ} dτ, accurate for small h
    return np.array([[a, 0.0], [s, 1.0]]), np.array([K1 * s, K1 * (h - s) / K2])


def exact_expm(K1: float, K2: float, h: float) -> tuple:
    """(Φ(h), Γ(h)) from ``scipy.linalg.expm([[Ac, Bc], [0, 0]] h)``: the reference for :func:`exact`."""
    M = np.zeros((3, 3))
    M[0, 0], M[1, 0], M[0, 2] = -K2, 1.0, K1
    E = expm(M * h)
    return E[:2, :2], E[:2, 2]


def euler(K1: float, K2: float, h: float) -> tuple:
    """(A(h), B(h)) of the forward-Euler model at period h (drone.yaml at h = Ts)."""
    return np.array([[1.0 - K2 * h, 0.0], [h, 1.0]]), np.array([K1 * h, 0.0])


class KalmanFilter:
    """Kalman filter for x = [ψ̇, ψ] on the Euler model at each step's period, y = x + v.

    ``q`` — std of the process noise per nominal period ``Ts`` on (ψ̇, ψ);
    over h it is scaled by √(h/Ts) (a random walk). ``r`` — std of the
    measurement noise on (ψ̇, ψ). The gain is recomputed every step (it varies
    with h_k), as in the paper's experiment.
    """

    def __init__(self, K1: float, K2: float, Ts: float, q: Sequence[float], r: Sequence[float],
                 x0: Sequence[float] = (0.0, 0.0), p0: float = 1.0):
        self.K1, self.K2, self.Ts = float(K1), float(K2), float(Ts)
        self.q2 = np.square(np.asarray(q, float))
        self.R = np.diag(np.square(np.asarray(r, float)))
        self.x = np.asarray(x0, float).copy()
        self.P = np.eye(2) * p0

    def predict(self, u: float, h: float) -> None:
        """x̂ ← A(h) x̂ + B(h) u,  P ← A P A' + Q(h)."""
        A, B = euler(self.K1, self.K2, h)
        self.x = A @ self.x + B * u
        self.P = A @ self.P @ A.T + np.diag(self.q2 * (h / self.Ts))

    def update(self, y: Sequence[float]) -> np.ndarray:
        """Correct with the measurement y of (ψ̇, ψ); returns the estimate."""
        S = self.P + self.R
        K = np.linalg.solve(S.T, self.P.T).T       # P S⁻¹ (C = I)
        self.x = self.x + K @ (np.asarray(y, float) - self.x)
        I_K = np.eye(2) - K
        self.P = I_K @ self.P @ I_K.T + K @ self.R @ K.T   # Joseph form: stays symmetric PSD
        return self.x


def periods(rng: np.random.Generator, n: int, *, Ts: float, lo: float, hi: float, jitter: str = "normal",
            std: float = 0.0025) -> np.ndarray:
    """n control periods h_k [s] in [lo, hi].

    ``jitter``: ``"normal"`` — a normal distribution around Ts with ``std``,
    truncated to [lo, hi] by redrawing (most periods near Ts, a few at the
    ends, like the paper's 15–27 ms); ``"uniform"`` — uniform on [lo, hi];
    ``"none"`` — every period is Ts.
    """
    if jitter == "none":
        return np.full(n, float(Ts))
    if jitter == "uniform":
        return rng.uniform(lo, hi, n)
    if jitter != "normal":
        raise ValueError(f"jitter: must be 'normal', 'uniform' or 'none', got {jitter!r}")
    out = rng.normal(Ts, std, n)
    bad = (out < lo) | (out > hi)
    while bad.any():
        out[bad] = rng.normal(Ts, std, int(bad.sum()))
        bad = (out < lo) | (out > hi)
    return out


def reference(t: float, amplitude: float, period: float) -> tuple:
    """(ψ_ref, ψ̇_ref) of the harmonic reference ψ_ref(t) = A sin(2π t / T)."""
    w = 2.0 * math.pi / period
    return amplitude * math.sin(w * t), amplitude * w * math.cos(w * t)


@dataclass(frozen=True)
class Config:
    """Everything one closed-loop run needs (see the scenario's options for the meaning)."""

    K1: float
    K2: float
    Ts: float
    duration: float = 20.0
    seed: int = 0
    process_noise: float = 0.02
    noise_psi_dot: float = 0.05
    noise_psi: float = 0.01
    period_min: float = 0.015
    period_max: float = 0.027
    period_std: float = 0.0025
    jitter: str = "normal"
    ref_amplitude: float = 1.0
    ref_period: float = 10.0
    x0: tuple = (0.0, 0.0)
    x0_hat: tuple = (0.0, 0.0)
    kf_q: tuple | None = None
    kf_r: tuple | None = None

    def filter_noise(self) -> tuple:
        """(q, r) of the filter: the given ones, else the simulated noise with floors (model error, a noiseless run)."""
        q = self.kf_q if self.kf_q is not None else (max(self.process_noise, 0.005), 0.001)
        r = self.kf_r if self.kf_r is not None else (max(self.noise_psi_dot, 1e-3), max(self.noise_psi, 1e-3))
        return tuple(map(float, q)), tuple(map(float, r))


@dataclass
class Trace:
    """Arrays of one run, one entry per control step k (taken at time t[k], applied for h[k])."""

    t: np.ndarray
    h: np.ndarray
    x: np.ndarray            # true state (ψ̇, ψ) at t[k], shape (n, 2)
    y: np.ndarray            # measurement
    x_hat: np.ndarray        # estimate used by the controller
    psi_ref: np.ndarray
    psi_dot_ref: np.ndarray
    u: np.ndarray            # input applied over [t[k], t[k] + h[k])
    u_prev: np.ndarray
    nan: np.ndarray          # bool: the law returned NaN (u held)
    clipped: np.ndarray      # bool: θ was clipped into the parameter box
    eval_ns: np.ndarray      # law evaluation time


def simulate(law: Callable[[np.ndarray], np.ndarray], cfg: Config, *, names: Sequence[str] = VOCABULARY,
             lb=None, ub=None) -> Trace:
    """Run the closed loop for ``cfg.duration`` seconds; θ = [features[n] for n in names] clipped to [lb, ub].

    Per step: measure y = x + v, Kalman predict (previous u, previous h) and
    update, build θ from the estimate, the previous input and the reference,
    u = law(θ)[0] (NaN: hold the previous input), integrate the plant exactly
    over h_k and add the process noise to ψ̇.
    """
    rng = np.random.default_rng(cfg.seed)
    n = max(1, int(math.ceil(cfg.duration / cfg.period_min)) + 1)
    h = periods(rng, n, Ts=cfg.Ts, lo=cfg.period_min, hi=cfg.period_max, jitter=cfg.jitter, std=cfg.period_std)
    lb = np.full(len(names), -np.inf) if lb is None else np.asarray(lb, float)
    ub = np.full(len(names), np.inf) if ub is None else np.asarray(ub, float)
    q, r = cfg.filter_noise()
    kf = KalmanFilter(cfg.K1, cfg.K2, cfg.Ts, q, r, x0=cfg.x0_hat)
    meas_std = np.array([cfg.noise_psi_dot, cfg.noise_psi])
    x = np.asarray(cfg.x0, float).copy()
    u_prev = 0.0
    theta = np.empty(len(names))
    clock = time.perf_counter_ns
    rows = []
    t = 0.0
    k = 0
    while t < cfg.duration - 1e-12 and k < n:
        y = x + meas_std * rng.standard_normal(2)
        w = rng.standard_normal()           # drawn every step: the noise does not depend on the law
        if k > 0:
            kf.predict(u_prev, h[k - 1])
        xh = kf.update(y).copy()
        ref, dref = reference(t, cfg.ref_amplitude, cfg.ref_period)
        feats = {"psi_dot": xh[0], "psi": xh[1], "u_prev": u_prev, "psi_dot_ref": dref, "psi_ref": ref}
        raw = np.array([feats[nm] for nm in names])
        np.clip(raw, lb, ub, out=theta)
        clipped = bool(np.any(theta != raw))
        arg = theta.tolist()                # a list of floats: the evaluator's fast path, as a controller passes θ
        t0 = clock()
        out = law(arg)
        t1 = clock()
        u = float(out[0])
        nan = math.isnan(u)
        if nan:
            u = u_prev
        rows.append((t, h[k], x[0], x[1], y[0], y[1], xh[0], xh[1], ref, dref, u, u_prev, nan, clipped, t1 - t0))
        hk = float(h[k])
        Phi, Gam = exact(cfg.K1, cfg.K2, hk)
        x = Phi @ x + Gam * u
        x[0] += cfg.process_noise * math.sqrt(hk / cfg.Ts) * w
        u_prev = u
        t += hk
        k += 1
    a = np.array(rows, dtype=float).reshape(-1, 15)
    return Trace(t=a[:, 0], h=a[:, 1], x=a[:, 2:4], y=a[:, 4:6], x_hat=a[:, 6:8], psi_ref=a[:, 8],
                 psi_dot_ref=a[:, 9], u=a[:, 10], u_prev=a[:, 11], nan=a[:, 12].astype(bool),
                 clipped=a[:, 13].astype(bool), eval_ns=a[:, 14])
