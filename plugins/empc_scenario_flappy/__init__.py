"""Scenario plugin ``flappy``: the explicit MPC law plays Flappy Bird (paper §V.A).

Registered under the ``empc.scenarios`` entry-point group; ``empc simulate
problems/flappy.yaml`` picks it because its name equals the problem's name.

The controller, once per frame (before the frame is played), gets θ built
**by parameter name** from this vocabulary (:data:`VOCABULARY`), in the order
of the problem's ``parameters``, so any problem that names its parameters
from it can be played:

* ``p`` — the bird's vertical position [px, y down]; with ``aim="centre"``
  (default) the centre of its 34 × 24 box ``y + 12``, with ``aim="top"`` the
  top edge ``y`` as the paper's player used. The shipped models are invariant
  under a common shift of p and the references, so this is aiming with an
  offset, and it keeps θ inside the partition's box.
* ``v`` — the vertical velocity [px/frame, positive = falling].
* ``p_ref`` — the gap centre ``gap_y + 50`` of the **target pipe**: the first
  pipe pair whose right edge ``x + 52`` is still right of the bird's left edge
  ``x = 57`` (:meth:`game.Game.target_pipe`).
* ``p_ref_next`` — the gap centre of the pipe after it (``p_ref`` while that
  pipe does not exist yet).
* ``dx`` — ``x + 52 − 57`` of the target pipe: px from the bird's left edge to
  that pipe's right edge (> 0).
* ``gap_top`` — ``gap_y`` of the target pipe.

θ is clipped into the parameter box (``problem.parameters``) first;
``u = law(θ)``; flap iff ``u[0] > 0.5``; a NaN answer (no region) is no flap
and is counted in ``nan_frames``. A parameter name outside the vocabulary is
an error (:class:`~empc_cli.errors.PluginError` naming it: exit 2 in the CLI).

Options of :meth:`FlappyScenario.run` (a mapping; all optional):
``games`` (10), ``seed`` (0; game i uses ``random.Random(seed + i)``),
``max_pipes`` (None: stop a game when its score reaches it), ``max_frames``
(safety cap per game, default :data:`MAX_FRAMES`, or ``max_pipes`` ×
:data:`FRAMES_PER_PIPE` when that is more), ``aim`` ("centre"/"top"),
``render`` (path ``.gif``/``.png`` or None: frames of the first game),
``render_every`` (2), ``render_frames`` (300: most frames recorded),
``window`` (False: play in a real pygame window at 30 fps), ``progress``
(``progress(games_done, games_total, current_score)``, called every
:data:`PROGRESS_EVERY` frames and after each game).
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable, Mapping

import numpy as np

from empc_cli.errors import PluginError
from empc_cli.plugin_api import Capabilities

from .game import BIRD_H, BIRD_X, GAP, PIPE_W, Game

__all__ = ["scenario", "FlappyScenario", "play_game", "Game"]

#: Parameter names the scenario can supply (see the module docstring).
VOCABULARY = ("p", "v", "p_ref", "p_ref_next", "dx", "gap_top")
MAX_FRAMES = 100_000      # per game without max_pipes: about 2,700 pipes, 55 minutes of play at 30 fps
FRAMES_PER_PIPE = 40      # a pipe passes every 36 or 38 frames; with max_pipes the cap is max_pipes × this
PROGRESS_EVERY = 2_000
TRACE_FRAMES = 3_000      # frames of the first game kept by options["trace"]


def _box(problem, options, n=3):
    """(lb, ub) of θ: ``options['box']``, else the problem's parameter box, else unbounded."""
    if options.get("box") is not None:
        lb, ub = options["box"]
        return np.asarray(lb, float), np.asarray(ub, float)
    if problem is not None and getattr(problem, "parameters", None):
        return np.asarray(problem.theta_lb, float), np.asarray(problem.theta_ub, float)
    return np.full(n, -np.inf), np.full(n, np.inf)


def _features(game: Game, shift: float) -> dict:
    """Every :data:`VOCABULARY` value at the current frame."""
    target = game.target_pipe()
    i = game.pipes.index(target)
    after = game.pipes[i + 1] if i + 1 < len(game.pipes) else target
    return {"p": game.y + shift, "v": game.v, "p_ref": target.gap_centre, "p_ref_next": after.gap_centre,
            "dx": target.x + PIPE_W - BIRD_X, "gap_top": target.gap_y}


def theta_names(problem) -> tuple:
    """The problem's parameter names, checked against :data:`VOCABULARY` (default: p, v, p_ref)."""
    names = tuple(problem.theta_names) if problem is not None and getattr(problem, "parameters", None) \
        else ("p", "v", "p_ref")
    unknown = [n for n in names if n not in VOCABULARY]
    if unknown:
        raise PluginError(f"parameters: the flappy scenario cannot supply {', '.join(map(repr, unknown))} "
                         f"(it knows {', '.join(VOCABULARY)})")
    return names


def play_game(law: Callable, seed, *, lb, ub, names=("p", "v", "p_ref"), max_pipes=None, max_frames=MAX_FRAMES,
              aim="centre", on_frame=None, progress=None, timings=None, trace=None) -> dict:
    """Play one game with ``law``; returns score, frames, NaN frames and why it ended.

    θ is ``[features[n] for n in names]`` clipped to [lb, ub]. ``on_frame(game)``
    is called before every frame (drawing); returning False stops the game (a
    closed window). ``timings`` (a list) collects the nanoseconds of every law call.
    ``trace`` (a list) collects ``(frame, p, v, p_ref, gap_top, flap)`` of the
    first :data:`TRACE_FRAMES` frames (p the bird's centre, whatever ``aim``).
    """
    game = Game.new(seed)
    shift = BIRD_H / 2 if aim == "centre" else 0.0
    bounds = [(float(a), float(b)) for a, b in zip(lb, ub)]
    if len(bounds) != len(names):
        raise ValueError(f"box has {len(bounds)} entries for {len(names)} parameters")
    theta = np.empty(len(names))
    nan_frames = 0
    flaps = 0
    clock = time.perf_counter_ns
    ended = "max_frames"
    while game.frame < max_frames:
        if max_pipes is not None and game.score >= max_pipes:
            ended = "max_pipes"
            break
        if on_frame is not None and on_frame(game) is False:
            ended = "stopped"
            break
        feats = _features(game, shift)
        for i, (n, (lo, hi)) in enumerate(zip(names, bounds)):
            theta[i] = min(max(feats[n], lo), hi)
        t0 = clock()
        u = law(theta)
        t1 = clock()
        if timings is not None:
            timings.append(t1 - t0)
        u0 = float(u[0])
        if math.isnan(u0):
            nan_frames += 1
            flap = False
        else:
            flap = u0 > 0.5
        if trace is not None and len(trace) < TRACE_FRAMES:
            trace.append((game.frame, game.y + BIRD_H / 2, game.v, feats["p_ref"], feats["gap_top"], int(flap)))
        res = game.step(flap)
        flaps += res.flapped
        if res.crashed:
            ended = "ground" if res.ground else "pipe"
            break
        if progress is not None and game.frame % PROGRESS_EVERY == 0:
            progress(game.score)
    if on_frame is not None and ended in ("ground", "pipe"):
        on_frame(game)
    return {"seed": seed, "score": game.score, "frames": game.frame, "nan_frames": nan_frames,
            "flaps": flaps, "ended": ended}


class FlappyScenario:
    """The ``flappy`` scenario: headless play needs numpy only; pygame for render/window."""

    name = "flappy"
    version = "0.1.0"
    capabilities = Capabilities(
        problems=frozenset({"hybrid-linear"}),
        requires=("numpy",),
        notes="Flappy Bird (sourabhv/FlappyBirdClone 2014-17 physics) played by the law at "
              "θ by name from p, v, p_ref, p_ref_next, dx, gap_top; --render/--window need pygame: pip install 'empc[game]'",
    )

    def run(self, problem, law: Callable[[np.ndarray], np.ndarray], options: Mapping[str, Any]) -> dict:
        """Play ``options['games']`` games; return scores, average, best, frames, NaN frames, timing."""
        options = dict(options or {})
        games = int(options.get("games", 10))
        seed = int(options.get("seed", 0))
        max_pipes = options.get("max_pipes")
        default_cap = MAX_FRAMES if not max_pipes else max(MAX_FRAMES, int(max_pipes) * FRAMES_PER_PIPE)
        max_frames = int(options.get("max_frames") or default_cap)
        aim = options.get("aim", "centre")
        if aim not in ("centre", "top"):
            raise ValueError(f"aim: must be 'centre' or 'top', got {aim!r}")
        render_path = options.get("render")
        window = bool(options.get("window", False))
        progress = options.get("progress")
        names = theta_names(problem)
        lb, ub = _box(problem, options, len(names))

        recorder = viewer = None
        if render_path is not None:
            from .render import Recorder

            recorder = Recorder(render_path, every=int(options.get("render_every", 2)),
                                limit=int(options.get("render_frames", 300)))
        if window:
            from .render import Window

            viewer = Window()
        timings: list = []
        frames_trace: list | None = [] if options.get("trace") else None
        results = []
        try:
            for i in range(games):
                hooks = [h for h in (recorder if i == 0 else None, viewer) if h is not None]

                def on_frame(game, hooks=hooks, i=i):
                    ok = True
                    for h in hooks:
                        ok = (h.frame(game, i) is not False) and ok
                    return ok

                def tick(score, done=i):
                    if progress is not None:
                        progress(done, games, score)

                results.append(play_game(law, seed + i, lb=lb, ub=ub, names=names, max_pipes=max_pipes, max_frames=max_frames,
                                         aim=aim, on_frame=on_frame if hooks else None, progress=tick,
                                         timings=timings, trace=frames_trace if i == 0 else None))
                if progress is not None:
                    progress(i + 1, games, results[-1]["score"])
                if results[-1]["ended"] == "stopped":
                    break
        finally:
            if viewer is not None:
                viewer.close()
        rendered = recorder.save() if recorder is not None else None
        scores = [r["score"] for r in results]
        return {
            "scenario": self.name,
            "scores": scores,
            "average": float(np.mean(scores)) if scores else 0.0,
            "best": max(scores) if scores else 0,
            "frames": int(sum(r["frames"] for r in results)),
            "nan_frames": int(sum(r["nan_frames"] for r in results)),
            "eval_us_median": float(np.median(timings)) / 1e3 if timings else float("nan"),
            "eval_us_p99": float(np.percentile(timings, 99)) / 1e3 if timings else float("nan"),
            "games": results,
            "seed": seed,
            "max_pipes": max_pipes,
            "max_frames": max_frames,
            "aim": aim,
            "render": str(rendered) if rendered is not None else None,
            **({"trace": trace_series(frames_trace, getattr(problem, "name", "flappy"), seed)}
               if frames_trace is not None else {}),
        }


def trace_series(rows, name: str, seed: int) -> dict:
    """The first game's frames as the scenario trace format (see :class:`empc_cli.plugin_api.Scenario`)."""
    cols = list(zip(*rows)) if rows else [(), (), (), (), (), ()]
    frame, p, v, p_ref, gap_top, flap = ([float(x) for x in c] for c in cols)
    return {
        "title": f"empc simulate — {name}: game 1 (seed {seed}), first {len(frame)} frames",
        "x": {"label": "frame", "values": frame},
        "series": [
            {"label": "p: bird centre [px, down]", "values": p, "panel": 0, "step": False},
            {"label": "p_ref: gap centre [px]", "values": p_ref, "panel": 0, "step": True},
            {"label": "gap top [px]", "values": gap_top, "panel": 0, "step": True},
            {"label": "gap bottom [px]", "values": [g + GAP for g in gap_top], "panel": 0, "step": True},
            {"label": "v [px/frame]", "values": v, "panel": 1, "step": False},
            {"label": "flap", "values": flap, "panel": 2, "step": True},
        ],
    }


scenario = FlappyScenario()
