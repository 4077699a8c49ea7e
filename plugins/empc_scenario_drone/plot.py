"""The drone run as a figure like the paper's Fig. 2: ψ and ψ_ref, ψ̇, u and the period h_k over time.

matplotlib (Agg backend, no display) is optional: ``pip install 'empc[plot]'``.
"""

from __future__ import annotations

import importlib.util
import os
import tempfile
from pathlib import Path
from typing import Mapping

from empc_cli.errors import PluginError

INSTALL = "pip install 'empc[plot]'"


def check_render(path) -> None:
    """Refuse a path that is not ``.png`` or a missing matplotlib, before the run starts."""
    if Path(path).suffix.lower() != ".png":
        raise PluginError(f"--render: the drone scenario writes a .png figure, got {Path(path).name!r}")
    if importlib.util.find_spec("matplotlib") is None:
        raise PluginError(f"--render: the drone figure needs matplotlib: {INSTALL}")


def render_figure(trace, path, *, cfg, stats: Mapping, limits: Mapping, title: str = "drone") -> Path:
    """Draw ``trace`` into the PNG ``path`` (written atomically); returns the path."""
    check_render(path)
    import matplotlib

    matplotlib.use("Agg", force=True)
    from matplotlib.figure import Figure

    t = trace.t
    fig = Figure(figsize=(10, 9), dpi=110, layout="constrained")
    ax = fig.subplots(4, 1, sharex=True, height_ratios=(3, 2.2, 2, 1.4))
    fig.suptitle(f"{title}: explicit MPC yaw tracking — RMS $\\psi$ error {stats['rms_psi']:.4f} rad, "
                 f"law {stats['eval_us_median']:.0f} µs median", fontsize=11)

    ax[0].plot(t, trace.psi_ref, color="0.35", ls="--", lw=1.4, label=r"$\psi_{ref}$")
    ax[0].plot(t, trace.x[:, 1], color="C0", lw=1.4, label=r"$\psi$ (true)")
    ax[0].plot(t, trace.y[:, 1], color="C0", lw=0, marker=".", ms=1.5, alpha=0.35, label=r"$\psi$ measured")
    ax[0].set_ylabel(r"yaw angle $\psi$ [rad]")
    ax[0].set_title("(a) yaw angle", loc="left", fontsize=10)

    ax[1].plot(t, trace.psi_dot_ref, color="0.35", ls="--", lw=1.4, label=r"$\dot\psi_{ref}$")
    ax[1].plot(t, trace.y[:, 0], color="C1", lw=0.6, alpha=0.35, label=r"$\dot\psi$ measured")
    ax[1].plot(t, trace.x[:, 0], color="C1", lw=1.4, label=r"$\dot\psi$ (true)")
    ax[1].plot(t, trace.x_hat[:, 0], color="C3", lw=0.9, label=r"$\hat{\dot\psi}$ (Kalman estimate)")
    ax[1].set_ylabel(r"yaw rate $\dot\psi$ [rad/s]")
    ax[1].set_title("(b) yaw rate", loc="left", fontsize=10)

    ax[2].step(t, trace.u, where="post", color="C2", lw=1.2, label="u (applied)")
    if trace.nan.any():
        ax[2].plot(t[trace.nan], trace.u[trace.nan], "rx", ms=5, label=r"NaN: $u$ held")
    ax[2].set_ylabel(r"input $u$ [–]")
    ax[2].set_title(f"(c) input ($|u| \\leq$ {limits['u'][1]:g}, $|\\Delta u| \\leq$ {limits['du'][1]:g} per step; "
                    f"max $|u|$ = {stats['max_abs_u']:.3f})", loc="left", fontsize=10)

    ax[3].plot(t, trace.h * 1e3, color="C4", lw=0, marker=".", ms=2)
    ax[3].axhline(cfg.Ts * 1e3, color="0.35", ls="--", lw=1)
    ax[3].set_ylim(cfg.period_min * 1e3 - 1, cfg.period_max * 1e3 + 1)
    ax[3].set_ylabel(r"period $h_k$ [ms]")
    ax[3].set_xlabel(r"time $t$ [s]")
    ax[3].set_title(f"(d) control period ({cfg.jitter} jitter, {stats['period_ms_min']:.1f}–"
                    f"{stats['period_ms_max']:.1f} ms; $T_s$ = {cfg.Ts * 1e3:g} ms dashed)", loc="left", fontsize=10)

    for a in ax[:3]:
        a.legend(loc="lower right", bbox_to_anchor=(1.0, 1.0), fontsize=8, ncol=4, frameon=False,
                 borderaxespad=0.1)
    for a in ax:
        a.grid(True, alpha=0.3)
    ax[3].set_xlim(0, float(t[-1] + trace.h[-1]) if t.size else 1.0)

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".png", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fig.savefig(fh, format="png")
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


__all__ = ["check_render", "render_figure", "INSTALL"]
