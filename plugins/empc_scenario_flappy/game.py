"""A headless, deterministic Flappy Bird engine (pure Python, no pygame).

It reproduces the physics of the 2014–2017 single-file version of the Pygame
clone the paper played (see ``shared/reference/flappy-game-facts.md``); the
code is written from those facts, not copied. Coordinates are screen pixels,
y grows downward, the bird's ``y`` is the top edge of its 34 × 24 sprite.

One call of :meth:`Game.step` is one frame, in the game's order:

1. read the input: a flap sets ``v = −9`` (ignored unless ``y > −48``);
2. crash test on the current positions (ground, then pixel masks);
3. score test (before the pipes move);
4. advance the wing animation (0, 1, 2, 1, … changing every 3rd frame);
5. gravity ``v += 1`` only if ``v < 10`` and no flap this frame;
6. ``y += min(v, BASEY − y − 24)`` with the *new* v;
7. move pipes by −4, spawn one at x = 298 when the leftmost has 0 < x < 5,
   drop the leftmost when x < −52.

Randomness: one ``random.Random(seed)`` per game draws the welcome-screen
bob offset (``randint(−8, 8)``) first, then each pipe's gap top
(``randrange(0, 142) + 80``) when that pipe is created — so the gap sequence
does not depend on how the bird is flown.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field

SCREEN_W = 288
SCREEN_H = 512
BASEY = SCREEN_H * 0.79          # 404.48, a float as in the game
BIRD_X = int(SCREEN_W * 0.2)     # 57
BIRD_W, BIRD_H = 34, 24
BIRD_START_Y = int((SCREEN_H - BIRD_H) / 2)  # 244
BOB = 8                          # welcome-screen bob offset in [−8, 8]
FLAP_V = -9
MAX_V = 10
GRAVITY = 1
FLAP_MIN_Y = -2 * BIRD_H         # a flap is ignored unless y > −48
PIPE_W, PIPE_H = 52, 320
PIPE_LIP = 24
PIPE_BODY = (2, 50)              # opaque columns of a pipe's body
GAP = 100
GAP_RANGE = int(BASEY * 0.6 - GAP)   # 142: randrange(0, 142)
GAP_MIN = int(BASEY * 0.2)           # 80
PIPE_V = -4
PIPE_SPAWN_X = SCREEN_W + 10         # 298
FIRST_PIPES_X = (SCREEN_W + 200, SCREEN_W + 200 + SCREEN_W // 2)  # 488, 632
WING_CYCLE = (0, 1, 2, 1)

# Bird hit masks: per row pair (2×2-pixel sprite), the opaque columns [a, b).
_WING_ROWS = {
    0: ((12, 24), (8, 26), (6, 28), (2, 30), (0, 30), (0, 30), (0, 32), (2, 34), (4, 32), (4, 32), (6, 30), (10, 20)),
    1: ((12, 24), (8, 26), (6, 28), (4, 30), (2, 30), (2, 30), (0, 32), (0, 34), (2, 32), (4, 32), (6, 30), (10, 20)),
    2: ((12, 24), (8, 26), (6, 28), (4, 30), (2, 30), (2, 30), (2, 32), (0, 34), (0, 32), (0, 32), (2, 30), (10, 20)),
}
#: BIRD_MASKS[wing][row] = (a, b): opaque columns a ≤ c < b of pixel row 0..23.
BIRD_MASKS = {w: tuple(rows[r // 2] for r in range(BIRD_H)) for w, rows in _WING_ROWS.items()}


@dataclass
class Pipe:
    """A pipe pair: left edge ``x`` and gap top ``gap_y`` (gap is [gap_y, gap_y + 100))."""

    x: float
    gap_y: int

    @property
    def upper_y(self) -> int:     # top of the upper sprite (its lip is the bottom 24 rows)
        return self.gap_y - PIPE_H

    @property
    def lower_y(self) -> int:     # top of the lower sprite (its lip is the top 24 rows)
        return self.gap_y + GAP

    @property
    def gap_centre(self) -> float:
        return self.gap_y + GAP / 2


def _pipe_columns(row: int) -> tuple:
    """Opaque columns [a, b) of a lower pipe sprite's pixel ``row`` (0 = top)."""
    return (0, PIPE_W) if row < PIPE_LIP else PIPE_BODY


def bird_hits_pipe(bx: int, by: int, wing: int, px: int, py: int, upper: bool) -> bool:
    """Pixel-perfect test of the bird (top-left bx, by) against one pipe sprite at (px, py).

    Same result as clipping the two rectangles and testing both hit masks
    pixel by pixel: rows are scanned only where the rectangles overlap, and in
    each row the bird's opaque interval must meet the pipe's.
    """
    bx, by, px, py = int(bx), int(by), int(px), int(py)   # pygame.Rect keeps integers
    if bx + BIRD_W <= px or px + PIPE_W <= bx:
        return False
    top, bottom = max(by, py), min(by + BIRD_H, py + PIPE_H)
    mask = BIRD_MASKS[wing]
    for y in range(top, bottom):
        a, b = mask[y - by]
        r = y - py
        pa, pb = _pipe_columns(PIPE_H - 1 - r if upper else r)
        if max(bx + a, px + pa) < min(bx + b, px + pb):
            return True
    return False


@dataclass
class FrameResult:
    """What one frame did: crashed (and where), scored, flap accepted."""

    crashed: bool = False
    ground: bool = False
    scored: bool = False
    flapped: bool = False


@dataclass
class Game:
    """State of one game; ``Game.new(seed)`` starts it as the game does after the welcome screen."""

    rng: random.Random
    y: float
    v: int = FLAP_V
    wing: int = 0
    frame: int = 0
    score: int = 0
    crashed: bool = False
    pipes: list = field(default_factory=list)
    _wing_step: int = 0

    @classmethod
    def new(cls, seed) -> "Game":
        rng = random.Random(seed)
        y = BIRD_START_Y + rng.randint(-BOB, BOB)
        game = cls(rng=rng, y=y)
        game.pipes = [Pipe(x, game.random_gap()) for x in FIRST_PIPES_X]
        return game

    def random_gap(self) -> int:
        return self.rng.randrange(0, GAP_RANGE) + GAP_MIN

    # -- the frame --------------------------------------------------------
    def crash_test(self) -> tuple:
        """``(crashed, ground)`` on the current positions (step 2 of a frame)."""
        if self.y + BIRD_H >= BASEY - 1:
            return True, True
        for p in self.pipes:
            if (bird_hits_pipe(BIRD_X, self.y, self.wing, p.x, p.upper_y, True)
                    or bird_hits_pipe(BIRD_X, self.y, self.wing, p.x, p.lower_y, False)):
                return True, False
        return False, False

    def step(self, flap: bool) -> FrameResult:
        """Play one frame with input ``flap``; a crashed game stays put."""
        res = FrameResult()
        if self.crashed:
            res.crashed = True
            return res
        flapped = False
        if flap and self.y > FLAP_MIN_Y:
            self.v = FLAP_V
            flapped = True
        res.flapped = flapped
        crashed, ground = self.crash_test()
        if crashed:
            self.crashed = res.crashed = True
            res.ground = ground
            return res
        mid = BIRD_X + BIRD_W / 2
        for p in self.pipes:
            pmid = p.x + PIPE_W / 2
            if pmid <= mid < pmid + 4:
                self.score += 1
                res.scored = True
        if (self.frame + 1) % 3 == 0:
            self._wing_step += 1
            self.wing = WING_CYCLE[self._wing_step % 4]
        if self.v < MAX_V and not flapped:
            self.v += GRAVITY
        self.y += min(self.v, BASEY - self.y - BIRD_H)
        for p in self.pipes:
            p.x += PIPE_V
        if 0 < self.pipes[0].x < 5:
            self.pipes.append(Pipe(PIPE_SPAWN_X, self.random_gap()))
        if self.pipes[0].x < -PIPE_W:
            self.pipes.pop(0)
        self.frame += 1
        return res

    # -- what the controller sees -------------------------------------------
    def target_pipe(self) -> Pipe:
        """The nearest pipe pair still ahead: the first whose right edge x + 52 > bird x 57."""
        for p in self.pipes:
            if p.x + PIPE_W > BIRD_X:
                return p
        return self.pipes[-1]  # pragma: no cover - a pipe is always ahead
