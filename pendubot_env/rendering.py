"""pygame drawing of the Pendubot (imported lazily by the environment and the video writer)."""

from __future__ import annotations

import math
import os
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pendubot_env.params import PendubotParams

__all__ = ["COLOURS", "REFERENCE_LENGTH", "SCREEN", "PendubotRenderer"]

#: The side of a frame in pixels unless ``size`` says otherwise (the env's frames).
SCREEN = 500

#: The length of the reference direction's line, in lengths of link 2.
REFERENCE_LENGTH = 1.3

#: The colours of a frame, RGB: the tests look for them, the GIF palette holds them.
COLOURS: dict[str, tuple[int, int, int]] = {
    "background": (255, 255, 255),
    "horizontal": (180, 180, 180),
    "reference": (40, 170, 70),
    "link1": (30, 90, 200),
    "link2": (230, 130, 30),
    "joint": (0, 0, 0),
    "text": (0, 0, 0),
    "status": (200, 30, 30),
}


class PendubotRenderer:
    """Draws link 1 (blue), link 2 (orange) and the reference direction of link 2 (green),
    with the time, the torque and the tracking error written in the top left corner.

    The reference direction is where link 2 would point if ``q2`` equalled the reference
    ``r = w2``, i.e. the angle ``q1 + r`` from the horizontal; its line is
    :data:`REFERENCE_LENGTH` times link 2's length, so that its end shows beyond link 2's
    tip while the output tracks. The pivot is at the centre of the frame; the arm at full
    length reaches 80 % of the way to the edge.

    Parameters
    ----------
    params : PendubotParams
        The plant: its link lengths set the drawing's scale.
    human : bool
        Draw into a pygame window (``render_mode="human"``, which needs a display) rather
        than an off-screen surface returned as an array (``"rgb_array"``, no display).
    fps : int
        The window's frame rate in human mode.
    size : int
        The side of the square frame, pixels (default :data:`SCREEN`); the text scales
        with it.
    """

    def __init__(
        self, params: PendubotParams, *, human: bool, fps: int, size: int = SCREEN
    ) -> None:
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # no banner on stdout
        try:
            import pygame
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise ImportError('rendering needs pygame: pip install "pendubot[render]"') from exc
        self._pg = pygame
        self.human = human
        self.fps = fps
        self.size = int(size)
        self.scale = 0.8 * (self.size / 2) / (params.l1 + params.l2)
        self.l1, self.l2 = params.l1, params.l2
        pygame.font.init()
        if human:  # an off-screen surface needs no video driver (a server without display)
            pygame.display.init()
            self.screen = pygame.display.set_mode((self.size, self.size))
            pygame.display.set_caption("PendubotTrack")
        else:
            self.screen = pygame.Surface((self.size, self.size))
        self.clock = pygame.time.Clock()
        text_px = max(12, round(0.044 * self.size))
        self.font: Any = pygame.font.Font(None, text_px) if pygame.font.get_init() else None
        self.label_font: Any = (
            pygame.font.Font(None, round(1.25 * text_px)) if self.font is not None else None
        )

    def _pt(self, x: float, y: float) -> tuple[int, int]:
        half = self.size / 2
        return int(half + self.scale * x), int(half - self.scale * y)

    def draw(
        self,
        x: tuple[float, ...],
        ref: float,
        t: float,
        tau: float,
        *,
        label: str | None = None,
        status: str | None = None,
    ) -> NDArray[np.uint8] | None:
        """Draw one frame of the state ``x = (q1, q2, ...)`` with the reference ``ref`` (rad)
        at time ``t`` (s) under the torque ``tau`` (N m).

        ``label`` (a policy's name) is written at the bottom left, ``status`` (e.g. why the
        episode ended) in red above it. Returns the frame as a ``(size, size, 3)`` uint8
        array, or None in human mode (the window is updated instead).
        """
        pg = self._pg
        surf = self.screen
        c = COLOURS
        surf.fill(c["background"])
        q1, q2 = x[0], x[1]
        p1 = (self.l1 * math.cos(q1), self.l1 * math.sin(q1))
        p2 = (p1[0] + self.l2 * math.cos(q1 + q2), p1[1] + self.l2 * math.sin(q1 + q2))
        # the reference direction reaches past link 2's tip, so that it shows while tracked
        lr = REFERENCE_LENGTH * self.l2
        pr = (p1[0] + lr * math.cos(q1 + ref), p1[1] + lr * math.sin(q1 + ref))
        wide = max(2, round(self.size / 62))
        pg.draw.line(surf, c["horizontal"], self._pt(-1.0, 0.0), self._pt(1.0, 0.0), 1)
        pg.draw.line(surf, c["reference"], self._pt(*p1), self._pt(*pr), max(2, wide // 2))
        pg.draw.circle(surf, c["reference"], self._pt(*pr), max(2, wide // 2))
        pg.draw.line(surf, c["link1"], self._pt(0.0, 0.0), self._pt(*p1), wide)
        pg.draw.line(surf, c["link2"], self._pt(*p1), self._pt(*p2), wide)
        pg.draw.circle(surf, c["joint"], self._pt(0.0, 0.0), max(2, round(0.75 * wide)))
        pg.draw.circle(surf, c["joint"], self._pt(*p1), max(2, round(0.6 * wide)))
        if self.font is not None:
            self._write(t, tau, q2 - ref, label, status)
        if self.human:
            pg.event.pump()
            self.clock.tick(self.fps)
            pg.display.flip()
            return None
        return np.transpose(np.array(pg.surfarray.pixels3d(surf)), axes=(1, 0, 2)).copy()

    def _write(
        self, t: float, tau: float, error: float, label: str | None, status: str | None
    ) -> None:
        """The overlay: time, torque and tracking error at the top left; the label and the
        status at the bottom left."""
        surf, font, colour = self.screen, self.font, COLOURS["text"]
        margin = max(4, round(self.size / 50))
        lines = (f"t = {t:5.2f} s", f"tau = {tau:+.2f} N m", f"e = {error:+.3f} rad")
        y = margin
        for text in lines:
            surf.blit(font.render(text, True, colour), (margin, y))
            y += font.get_linesize()
        y = self.size - margin
        if label:
            y -= self.label_font.get_linesize()
            surf.blit(self.label_font.render(label, True, colour), (margin, y))
        if status:
            y -= font.get_linesize()
            surf.blit(font.render(status, True, COLOURS["status"]), (margin, y))

    def close(self) -> None:
        """Close the window (human mode)."""
        if self.human:
            self._pg.display.quit()
