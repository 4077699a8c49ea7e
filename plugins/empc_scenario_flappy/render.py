"""Drawing with pygame (simple shapes, no assets), GIF/PNG recording, a live window.

pygame is imported lazily: only ``--render`` and ``--window`` need it
(``pip install 'empc[game]'``). The bird is drawn from its hit mask, so what
you see is exactly what collides. Every colour comes from :data:`PALETTE`
(no anti-aliasing), which lets the built-in GIF encoder index frames exactly;
Pillow is used instead when it is installed.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

from .game import (BASEY, BIRD_H, BIRD_MASKS, BIRD_X, GAP, PIPE_BODY, PIPE_H, PIPE_LIP, PIPE_W, SCREEN_H,
                   SCREEN_W)
from .gif import encode_gif

SKY = (78, 192, 202)
PIPE = (115, 191, 46)
PIPE_DARK = (84, 130, 38)
OUTLINE = (84, 56, 71)
GROUND = (222, 216, 149)
GRASS = (156, 230, 89)
BIRD = (250, 200, 40)
WING = (240, 240, 240)
EYE = (255, 255, 255)
BLACK = (0, 0, 0)
BEAK = (240, 110, 30)
WHITE = (255, 254, 253)
TARGET = (220, 40, 40)
PALETTE = (SKY, PIPE, PIPE_DARK, OUTLINE, GROUND, GRASS, BIRD, WING, EYE, BLACK, BEAK, WHITE, TARGET)


def require_pygame():
    """Import pygame or raise a PluginError saying how to install it."""
    try:
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        import pygame
    except ImportError as exc:  # pragma: no cover - depends on the environment
        from empc_cli.errors import PluginError

        raise PluginError("rendering Flappy Bird needs pygame: pip install 'empc[game]'") from exc
    return pygame


def _digit_segments():
    # seven-segment digits (a..g) drawn with rectangles: no font, no anti-aliasing
    seg = {"a": (2, 0, 10, 3), "b": (11, 2, 3, 10), "c": (11, 13, 3, 10), "d": (2, 22, 10, 3),
           "e": (0, 13, 3, 10), "f": (0, 2, 3, 10), "g": (2, 11, 10, 3)}
    on = ["abcdef", "bc", "abged", "abgcd", "fgbc", "afgcd", "afgedc", "abc", "abcdefg", "abcdfg"]
    return [[seg[s] for s in digits] for digits in on]


_DIGITS = _digit_segments()


def draw(surface, game, game_index: int = 0) -> None:
    """Draw the state of ``game`` onto a 288 × 512 pygame surface."""
    pygame = require_pygame()
    rect = pygame.Rect
    surface.fill(SKY)
    for p in game.pipes:
        x = int(p.x)
        # lower pipe: lip on top, body below; upper pipe: the same, flipped
        lo, up_end = p.lower_y, p.gap_y
        pygame.draw.rect(surface, PIPE, rect(x + PIPE_BODY[0], lo + PIPE_LIP, PIPE_BODY[1] - PIPE_BODY[0], PIPE_H))
        pygame.draw.rect(surface, PIPE, rect(x + PIPE_BODY[0], up_end - PIPE_H, PIPE_BODY[1] - PIPE_BODY[0],
                                             PIPE_H - PIPE_LIP))
        for ly in (lo, up_end - PIPE_LIP):
            pygame.draw.rect(surface, PIPE, rect(x, ly, PIPE_W, PIPE_LIP))
            pygame.draw.rect(surface, OUTLINE, rect(x, ly, PIPE_W, PIPE_LIP), 2)
        pygame.draw.rect(surface, PIPE_DARK, rect(x + 38, lo + PIPE_LIP, 8, PIPE_H))
        pygame.draw.rect(surface, PIPE_DARK, rect(x + 38, up_end - PIPE_H, 8, PIPE_H - PIPE_LIP))
    target = game.target_pipe()
    pygame.draw.rect(surface, TARGET, rect(BIRD_X - 8, int(target.gap_y + GAP / 2) - 1, 4, 2))
    _draw_bird(surface, game, rect)
    base = int(BASEY)
    pygame.draw.rect(surface, GROUND, rect(0, base, SCREEN_W, SCREEN_H - base))
    pygame.draw.rect(surface, GRASS, rect(0, base, SCREEN_W, 12))
    shift = (game.frame * 4) % 24
    for sx in range(-shift, SCREEN_W, 24):
        pygame.draw.rect(surface, PIPE_DARK, rect(sx, base + 4, 12, 8))
    pygame.draw.rect(surface, OUTLINE, rect(0, base, SCREEN_W, 2))
    _draw_number(surface, game.score, SCREEN_W // 2, 30, rect)
    _draw_number(surface, game_index + 1, 20, SCREEN_H - 40, rect, scale=1)


def _draw_bird(surface, game, rect) -> None:
    pygame = require_pygame()
    y = int(game.y)
    mask = BIRD_MASKS[game.wing]
    for r in range(0, BIRD_H, 2):
        a, b = mask[r]
        pygame.draw.rect(surface, BIRD, rect(BIRD_X + a, y + r, b - a, 2))
    # wing (left middle), eye (upper right), beak (right middle) inside the mask
    wing_row = {0: 6, 1: 10, 2: 14}[game.wing]
    pygame.draw.rect(surface, WING, rect(BIRD_X + 4, y + wing_row, 10, 4))
    pygame.draw.rect(surface, EYE, rect(BIRD_X + 18, y + 2, 8, 8))
    pygame.draw.rect(surface, BLACK, rect(BIRD_X + 22, y + 4, 2, 4))
    pygame.draw.rect(surface, BEAK, rect(BIRD_X + 22, y + 14, 10, 4))


def _draw_number(surface, value: int, cx: int, top: int, rect, scale: int = 2) -> None:
    pygame = require_pygame()
    text = str(int(value))
    width = 16 * scale
    x0 = cx - len(text) * width // 2
    for i, ch in enumerate(text):
        for sx, sy, w, h in _DIGITS[int(ch)]:
            pygame.draw.rect(surface, WHITE, rect(x0 + i * width + sx * scale, top + sy * scale, w * scale, h * scale))


class Recorder:
    """Records every ``every``-th frame (at most ``limit``) and writes a GIF or a PNG strip."""

    def __init__(self, path, every: int = 2, limit: int = 300):
        self.path = Path(path)
        self.kind = self.path.suffix.lower()
        if self.kind not in (".gif", ".png"):
            raise ValueError(f"--render: the file must end in .gif or .png, got {self.path.name!r}")
        self.every = max(1, int(every))
        self.limit = max(1, int(limit))
        if self.kind == ".png":   # a strip of at most 12 frames side by side, 12 frames apart
            self.limit = min(self.limit, 12)
            self.every = max(self.every, 12)
        self.pygame = require_pygame()
        self.frames = []          # RGB bytes of each recorded frame
        self._seen = 0
        self._surface = self.pygame.Surface((SCREEN_W, SCREEN_H))

    def frame(self, game, game_index: int = 0) -> bool:
        if len(self.frames) < self.limit and (self._seen % self.every == 0 or game.crashed):
            draw(self._surface, game, game_index)
            self.frames.append(self.pygame.image.tobytes(self._surface, "RGB"))
        self._seen += 1
        return True

    def save(self):
        """Encode and write atomically; returns the path (None when nothing was recorded)."""
        from empc_cli.fileio import atomic_write_bytes

        if not self.frames:
            return None
        data = self._png() if self.kind == ".png" else self._gif()
        return atomic_write_bytes(self.path, data)

    def _gif(self) -> bytes:
        delay_cs = max(2, round(100 * self.every / 30))  # 30 fps game time
        try:
            from PIL import Image
        except ImportError:
            return encode_gif(self.frames, SCREEN_W, SCREEN_H, PALETTE, delay_cs)
        images = [Image.frombytes("RGB", (SCREEN_W, SCREEN_H), f) for f in self.frames]
        buf = io.BytesIO()
        images[0].save(buf, format="GIF", save_all=True, append_images=images[1:], duration=delay_cs * 10,
                       loop=0)
        return buf.getvalue()

    def _png(self) -> bytes:
        pygame = self.pygame
        strip = pygame.Surface((SCREEN_W * len(self.frames), SCREEN_H))
        for i, f in enumerate(self.frames):
            strip.blit(pygame.image.frombytes(f, (SCREEN_W, SCREEN_H), "RGB"), (i * SCREEN_W, 0))
        buf = io.BytesIO()
        pygame.image.save(strip, buf, "strip.png")
        return buf.getvalue()


class Window:
    """A real pygame window showing the game at 30 fps; closing it (or Esc) stops the run."""

    def __init__(self, fps: int = 30):
        pygame = self.pygame = require_pygame()
        pygame.display.init()
        self.screen = pygame.display.set_mode((SCREEN_W, SCREEN_H))
        pygame.display.set_caption("empc — Flappy Bird played by explicit MPC")
        self.clock = pygame.time.Clock()
        self.fps = fps

    def frame(self, game, game_index: int = 0) -> bool:
        pygame = self.pygame
        for event in pygame.event.get():
            if event.type == pygame.QUIT or (event.type == pygame.KEYDOWN and event.key == pygame.K_ESCAPE):
                return False
        draw(self.screen, game, game_index)
        pygame.display.flip()
        self.clock.tick(self.fps)
        return True

    def close(self) -> None:
        self.pygame.display.quit()
