"""The Flappy Bird scenario: game physics by hand, scripted players, the real law, `empc simulate`."""

import importlib.util
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from empc_scenario_flappy import play_game, scenario
from empc_scenario_flappy.game import BASEY, BIRD_MASKS, BIRD_X, Game, Pipe, bird_hits_pipe

ROOT = Path(__file__).resolve().parents[1]
HAVE_PYGAME = importlib.util.find_spec("pygame") is not None
BOX = (np.array([-93.0, -9.0, 130.0]), np.array([381.0, 10.0, 271.0]))


def fresh(y=200, v=0, pipes=()):
    """A game with the bird at (y, v) and the given pipes (none: pipes far off screen)."""
    g = Game.new(0)
    g.y, g.v = y, v
    g.pipes = list(pipes) or [Pipe(1000, 150), Pipe(1144, 150)]
    return g


# ------------------------------------------------------------------ physics
def test_start_and_first_pipes():
    g = Game.new(0)
    assert BASEY == pytest.approx(404.48)
    assert 236 <= g.y <= 252 and g.v == -9 and g.wing == 0
    assert [p.x for p in g.pipes] == [488, 632]
    assert all(80 <= p.gap_y <= 221 for p in g.pipes)


def test_gravity_uses_new_velocity_and_clips_at_10():
    g = fresh(100, -9)
    g.step(False)
    assert (g.v, g.y) == (-8, 92)          # y += new v
    g = fresh(100, 9)
    g.step(False)
    assert (g.v, g.y) == (10, 110)
    g.step(False)
    assert (g.v, g.y) == (10, 120)         # no gravity at v = 10


def test_flap_sets_minus_9_without_gravity():
    g = fresh(200, 5)
    res = g.step(True)
    assert res.flapped and (g.v, g.y) == (-9, 191)
    g.step(True)
    assert (g.v, g.y) == (-9, 182)


def test_flap_ignored_unless_above_minus_48():
    g = fresh(-48, 0)
    assert not g.step(True).flapped
    assert (g.v, g.y) == (1, -47)
    assert g.step(True).flapped and (g.v, g.y) == (-9, -56)


def test_ground_clamp_then_crash():
    g = fresh(375, 10)
    g.step(False)
    assert g.y == pytest.approx(380.48)    # min(10, BASEY - 375 - 24) = 5.48
    res = g.step(True)                     # even a flap: the crash test comes first
    assert res.crashed and res.ground and g.crashed
    g = fresh(379, -1)                     # 379 + 24 = 403 < 403.48: alive
    assert not g.step(False).crashed and g.y == 379
    g.y = 380
    assert g.step(False).ground


def _hold(g, frames):
    """Play frames while holding the bird at y = 200 (inside a gap at 180..280); returns scores per frame."""
    scored = []
    for _ in range(frames):
        g.y, g.v = 200, -1
        res = g.step(False)
        assert not res.crashed
        scored.append(res.scored)
    return scored


def test_scoring_once_per_pipe_before_the_move():
    g = fresh(pipes=[Pipe(60, 180), Pipe(204, 180)])
    scored = _hold(g, 8)   # pipe 0 at x = 60, 56, 52, 48 (scores: 48 + 26 <= 74 < 48 + 30), 44, ...
    assert scored == [False, False, False, True, False, False, False, False]
    assert g.score == 1
    g = fresh(pipes=[Pipe(62, 180), Pipe(206, 180)])   # x = 62, 58, 54, 50, 46 (46 + 26 <= 74 < 76)
    assert _hold(g, 8).index(True) == 4 and g.score == 1


def test_spawn_at_298_and_removal_below_minus_52():
    g = Game.new(3)
    seen = []
    while len(g.pipes) == 2:
        seen.append(g.pipes[0].x)
        _hold_pipes_only(g)
    assert g.pipes[0].x == 4 and g.pipes[-1].x == 298 and g.pipes[1].x == 148
    assert 80 <= g.pipes[-1].gap_y <= 221
    g = fresh(pipes=[Pipe(-48, 180), Pipe(96, 180), Pipe(240, 180)])
    _hold(g, 1)
    assert [p.x for p in g.pipes] == [-52, 92, 236]    # -52 is not < -52
    _hold(g, 1)
    assert [p.x for p in g.pipes] == [88, 232]         # -56 < -52: removed (and no spawn: 88 is not < 5)


def _hold_pipes_only(g):
    # keep the bird out of harm's way: in the gap of the pipe overlapping it, else mid screen
    g.y, g.v = 200, -1
    for p in g.pipes:
        if p.x < 100:
            g.y = p.gap_y + 30
    assert not g.step(False).crashed


def test_mask_collision_pixel_exact():
    y = 200
    # lower pipe whose lip's top row is the bird's last row (opaque columns 10..19 of wing 0)
    assert BIRD_MASKS[0][23] == (10, 20)
    assert bird_hits_pipe(BIRD_X, y, 0, BIRD_X + 19, y + 23, upper=False)       # touches column 76
    assert not bird_hits_pipe(BIRD_X, y, 0, BIRD_X + 20, y + 23, upper=False)   # one pixel right
    assert not bird_hits_pipe(BIRD_X, y, 0, BIRD_X, y + 24, upper=False)        # one pixel lower
    # the upper pipe's lip (bottom row gap_y - 1) against the bird's top row (columns 12..23)
    assert bird_hits_pipe(BIRD_X, y, 0, BIRD_X + 23, y + 1 - 320, upper=True)
    assert not bird_hits_pipe(BIRD_X, y, 0, BIRD_X + 24, y + 1 - 320, upper=True)
    # through the game's crash test, with the pipe as the game stores it
    assert fresh(y, 0, [Pipe(BIRD_X + 19, y + 23 - 100)]).step(False).crashed
    assert not fresh(y, 0, [Pipe(BIRD_X + 20, y + 23 - 100)]).step(False).crashed
    assert fresh(y, 0, [Pipe(BIRD_X + 23, y + 1)]).step(False).crashed
    assert not fresh(y, 0, [Pipe(BIRD_X + 24, y + 1)]).step(False).crashed


def test_pipe_body_is_narrower_than_its_lip():
    # the bird's widest rows (14, 15 of wing 0) reach column 33, i.e. screen column 90
    y = 200
    assert max(b for _, b in BIRD_MASKS[0]) == 34
    # body rows only (pipe rows 30..53): opaque from pipe column 2
    assert bird_hits_pipe(BIRD_X, y, 0, 88, y - 30, upper=False)
    assert not bird_hits_pipe(BIRD_X, y, 0, 89, y - 30, upper=False)
    # lip rows only (pipe rows 0..23): opaque from pipe column 0
    assert bird_hits_pipe(BIRD_X, y, 0, 90, y, upper=False)
    assert not bird_hits_pipe(BIRD_X, y, 0, 91, y, upper=False)


def test_wing_animation_cycle():
    g = fresh()
    wings = []
    for _ in range(15):
        g.y, g.v = 200, -1
        g.step(False)
        wings.append(g.wing)
    assert wings == [0, 0, 1, 1, 1, 2, 2, 2, 1, 1, 1, 0, 0, 0, 1]


# --------------------------------------------------------- scripted players
def test_never_flap_hits_the_ground_at_the_computed_frame():
    g = Game.new(7)
    y, v, n = g.y, -9, 0
    while y + 24 < BASEY - 1:          # frame n: crash test on y_n
        v = min(v + 1, 10)
        y += min(v, BASEY - y - 24)
        n += 1
    res = play_game(lambda th: np.array([0.0]), 7, lb=BOX[0], ub=BOX[1])
    assert res["ended"] == "ground" and res["frames"] == n and res["score"] == 0
    assert 25 < n < 40


def test_determinism_and_nan_frames():
    flip = lambda th: np.array([1.0 if th[0] > th[2] else 0.0])   # noqa: E731 - flap when below the target
    a = play_game(flip, 5, lb=BOX[0], ub=BOX[1], max_frames=3000)
    b = play_game(flip, 5, lb=BOX[0], ub=BOX[1], max_frames=3000)
    assert a == b
    assert [p.gap_y for p in Game.new(5).pipes] == [p.gap_y for p in Game.new(5).pipes]
    assert [p.gap_y for p in Game.new(5).pipes] != [p.gap_y for p in Game.new(6).pipes]
    res = play_game(lambda th: np.array([np.nan]), 1, lb=BOX[0], ub=BOX[1])
    assert res["nan_frames"] == res["frames"] + 1 and res["ended"] == "ground"   # the crash frame read input too


def test_run_summary_and_clipping():
    seen = []

    def law(th):
        seen.append(th.copy())
        return np.array([1.0 if th[0] > th[2] else 0.0])

    out = scenario.run(None, law, {"games": 3, "seed": 2, "max_pipes": 2, "box": BOX})
    assert len(out["scores"]) == 3 and out["best"] == max(out["scores"])
    assert out["average"] == pytest.approx(np.mean(out["scores"]))
    assert out["frames"] == sum(g["frames"] for g in out["games"]) and out["nan_frames"] == 0
    assert out["eval_us_median"] > 0
    th = np.array(seen)
    assert (th >= BOX[0]).all() and (th <= BOX[1]).all()
    assert scenario.capabilities.problems == frozenset({"hybrid-linear"})
    # the frame cap grows with max_pipes, so a 5000-pipe game is not cut short
    from empc_scenario_flappy import FRAMES_PER_PIPE, MAX_FRAMES

    assert out["max_frames"] == MAX_FRAMES
    big = scenario.run(None, law, {"games": 1, "seed": 2, "max_pipes": 5000, "max_frames": None, "box": BOX})
    assert big["max_frames"] == 5000 * FRAMES_PER_PIPE > MAX_FRAMES


# ------------------------------------------------------------- the real law
@pytest.fixture(scope="module")
def flappy_export(tmp_path_factory):
    """problems/ and out/flappy.{partition.npz,py} solved and exported once for this module."""
    from empc_cli.api import export_partition, partition_path, solve_problem
    from empc_cli.loader import load_problem

    root = tmp_path_factory.mktemp("flappy")
    shutil.copytree(ROOT / "problems", root / "problems")
    problem = load_problem(root / "problems" / "flappy.yaml")
    partition = solve_problem(problem)
    partition.save(partition_path(root / "out", problem.name))
    export_partition(partition, "python", tiebreak="obj", out_dir=root / "out")
    return root, problem


def test_exported_law_plays(flappy_export):
    from empc_cli.api import load_module

    root, problem = flappy_export
    module = load_module(root / "out" / "flappy.py")
    out = scenario.run(problem, module.flappy, {"games": 2, "seed": 0, "max_pipes": 20})
    assert all(s > 0 for s in out["scores"]) and out["nan_frames"] == 0


@pytest.fixture
def simdir(flappy_export, tmp_path, monkeypatch):
    root, _ = flappy_export
    shutil.copytree(root / "problems", tmp_path / "problems")
    shutil.copytree(root / "out", tmp_path / "out")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_cli_simulate_json(simdir, cli):
    res = cli("simulate", "problems/flappy.yaml", "--games", "2", "--max-pipes", "5", "--json")
    assert res.exit_code == 0, res.output
    d = json.loads(res.stdout)
    assert len(d["scores"]) == 2 and all(0 < s <= 5 for s in d["scores"])
    assert d["best"] == max(d["scores"]) and d["frames"] > 0 and "eval_us_median" in d
    res = cli("simulate", "problems/flappy.yaml", "--games", "1", "--max-pipes", "1")
    assert res.exit_code == 0 and "average" in res.stdout


def test_cli_simulate_errors(simdir, cli):
    res = cli("simulate", "problems/flappy.yaml", "--scenario", "nope")
    assert res.exit_code == 2 and "no scenario plugin named 'nope'" in res.stderr
    prob = simdir / "problems" / "flappy.yaml"
    prob.write_text(prob.read_text() + "\n# an edit changes the hash\n")
    res = cli("simulate", "problems/flappy.yaml", "--games", "1")
    assert res.exit_code == 2 and "stale export" in res.stderr
    (simdir / "out" / "flappy.py").unlink()
    res = cli("simulate", "problems/flappy.yaml")
    assert res.exit_code == 2 and "no exported evaluator" in res.stderr
    res = cli("simulate", "problems/flappy.yaml", "--render", "x.bmp")
    assert res.exit_code == 2 and ".gif or .png" in res.stderr


@pytest.mark.skipif(not HAVE_PYGAME, reason="pygame not installed (pip install 'empc[game]')")
@pytest.mark.parametrize("suffix", ["gif", "png"])
def test_cli_simulate_render(simdir, cli, monkeypatch, suffix):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    res = cli("simulate", "problems/flappy.yaml", "--games", "1", "--max-pipes", "1", "--render", f"x.{suffix}",
              "--quiet")
    assert res.exit_code == 0, res.output
    data = (simdir / f"x.{suffix}").read_bytes()
    assert data.startswith(b"GIF89a" if suffix == "gif" else b"\x89PNG") and data.endswith(
        b"\x3b" if suffix == "gif" else b"IEND\xaeB`\x82")
    import pygame

    img = pygame.image.load(str(simdir / f"x.{suffix}"))
    assert img.get_height() == 512 and img.get_width() % 288 == 0


def test_gif_encoder_roundtrip():
    pygame = pytest.importorskip("pygame")
    import io

    from empc_scenario_flappy.gif import encode_gif

    rng = np.random.default_rng(0)
    palette = [(i * 17 % 256, i * 29 % 256, i * 53 % 256) for i in range(13)]
    idx = rng.integers(0, 13, 64 * 300)                     # random: exercises table resets
    rgb = np.array(palette, np.uint8)[idx].tobytes()
    img = pygame.image.load(io.BytesIO(encode_gif([rgb, rgb], 64, 300, palette)), "x.gif")
    assert pygame.image.tobytes(img, "RGB") == rgb


# ------------------------------------------------------- θ by parameter name
class _Named:
    """A stand-in problem that only names its parameters and their box."""

    def __init__(self, names, lb, ub):
        self.parameters = names
        self.theta_names = tuple(names)
        self.theta_lb, self.theta_ub = np.array(lb, float), np.array(ub, float)


def test_vocabulary_features_on_a_hand_built_frame():
    from empc_scenario_flappy import VOCABULARY, _features

    g = fresh(200, -3, [Pipe(10, 120), Pipe(154, 200), Pipe(298, 90)])
    f = _features(g, 12.0)
    assert set(f) == set(VOCABULARY)
    # pipe at x = 10: right edge 62 > 57, so it is still the target; dx = 10 + 52 − 57 = 5
    assert (f["p"], f["v"], f["p_ref"], f["p_ref_next"], f["dx"], f["gap_top"]) == (212, -3, 170, 250, 5, 120)
    g.step(False)                  # pipes move to 6: right edge 58 > 57, still the target
    assert _features(g, 0.0)["dx"] == 1
    g.step(False)                  # 2 + 52 = 54 ≤ 57: the next pipe is the target now
    f = _features(g, 0.0)
    assert (f["p_ref"], f["p_ref_next"], f["dx"], f["gap_top"]) == (250, 140, 146 + 52 - 57, 200)
    g.pipes = g.pipes[:2]          # no pipe after the target yet: p_ref_next falls back to p_ref
    assert _features(g, 0.0)["p_ref_next"] == 250


def test_theta_follows_the_problem_parameter_order():
    seen = []

    def law(th):
        seen.append(th.copy())
        return np.array([0.0])

    prob = _Named(["dx", "p_ref_next", "gap_top", "v", "p"], [-1e3] * 5, [1e3] * 5)
    scenario.run(prob, law, {"games": 1, "seed": 3, "max_frames": 1})
    g = Game.new(3)
    assert seen[0].tolist() == [488 + 52 - 57, g.pipes[1].gap_centre, g.pipes[0].gap_y, -9, g.y + 12]


def test_unknown_parameter_name_is_a_clear_error():
    from empc_cli.errors import PluginError

    with pytest.raises(PluginError, match="cannot supply 'wind'"):
        scenario.run(_Named(["p", "wind"], [0, 0], [1, 1]), lambda th: np.array([0.0]), {"games": 1})


def test_default_scenario_by_name_or_stem():
    from empc_cli.commands.simulate import default_scenario

    assert default_scenario("flappy", ["flappy"]) == "flappy"
    assert default_scenario("flappy_pro", ["flappy"]) == "flappy"
    assert default_scenario("flappy_pro", ["flappy", "flappy_pro"]) == "flappy_pro"
    assert default_scenario("drone", ["flappy"]) == "drone"


def test_flappy_pro_model_is_the_game_frame_by_frame():
    """problems/flappy_pro.yaml's motions predict the engine's next frame exactly, for every flap pattern.

    x = (e, v, d, dr) in the coordinates of the pipe ahead at frame 0: each
    frame the mode of the motion (fall for v ≤ 9, glide for v ≥ 9, flap)
    applies whatever the phase, and the pipe moves 4 px.
    """
    from empc_cli.loader import load_problem

    problem = load_problem(ROOT / "problems" / "flappy_pro.yaml")
    motions = {}
    for md in problem.model.modes:
        kind = md.name.split("_")[0]
        A, f = np.asarray(md.A), np.asarray(md.f)
        if kind in motions:  # every phase has the same motion
            assert np.array_equal(A, motions[kind][0]) and np.array_equal(f, motions[kind][1]), md.name
        motions[kind] = (A, f)
    assert sorted(motions) == ["fall", "flap", "glide"]
    rng = np.random.default_rng(4)
    for _ in range(200):
        y, v = int(rng.integers(0, 300)), int(rng.integers(-9, 11))
        flaps = rng.integers(0, 2, 48)
        g = fresh(y, v)
        tp = g.target_pipe()
        i = g.pipes.index(tp)
        nxt = g.pipes[i + 1]
        theta = np.array([g.y + 12.0, g.v, tp.gap_centre, nxt.gap_centre, tp.x + 52 - 57])
        x = problem.split_theta(theta)["x0"]
        for k in range(48):
            assert (x[0] + tp.gap_centre, x[1], x[2]) == (g.y + 12, g.v, tp.x + 52 - 57)
            assert x[3] == nxt.gap_centre - tp.gap_centre
            kind = "flap" if flaps[k] else ("fall" if x[1] <= 9 else "glide")
            A, f = motions[kind]
            x = A @ x + f
            if g.y + 10 > 370 or (flaps[k] and g.y <= -48):
                break  # the game clamps the move at the ground and ignores flaps above the screen
            g.step(bool(flaps[k]))
            g.crashed = False
