"""pygame drawing of the Pendubot (imported lazily by the environment)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from pendubot_env.params import PendubotParams

__all__ = ["PendubotRenderer"]

SCREEN = 500


class PendubotRenderer:
    """Draws link 1 (blue), link 2 (orange) and the reference direction of link 2 (green).

    The reference direction is where link 2 would point if ``q2`` equalled the reference
    ``r = w2``, i.e. the angle ``q1 + r`` from the horizontal.
    """

    def __init__(self, params: PendubotParams, *, human: bool, fps: int) -> None:
        try:
            import pygame
        except ImportError as exc:  # pragma: no cover - depends on the install
            raise ImportError('rendering needs pygame: pip install "pendubot[render]"') from exc
        self._pg = pygame
        self.human = human
        self.fps = fps
        self.scale = 0.8 * (SCREEN / 2) / (params.l1 + params.l2)
        self.l1, self.l2 = params.l1, params.l2
        pygame.display.init()
        pygame.font.init()
        if human:
            self.screen = pygame.display.set_mode((SCREEN, SCREEN))
            pygame.display.set_caption("PendubotTrack")
        else:
            self.screen = pygame.Surface((SCREEN, SCREEN))
        self.clock = pygame.time.Clock()
        self.font: Any = pygame.font.Font(None, 22) if pygame.font.get_init() else None

    def _pt(self, x: float, y: float) -> tuple[int, int]:
        return int(SCREEN / 2 + self.scale * x), int(SCREEN / 2 - self.scale * y)

    def draw(
        self, x: tuple[float, ...], ref: float, t: float, tau: float
    ) -> NDArray[np.uint8] | None:
        pg = self._pg
        surf = self.screen
        surf.fill((255, 255, 255))
        q1, q2 = x[0], x[1]
        p1 = (self.l1 * math.cos(q1), self.l1 * math.sin(q1))
        p2 = (p1[0] + self.l2 * math.cos(q1 + q2), p1[1] + self.l2 * math.sin(q1 + q2))
        pr = (p1[0] + self.l2 * math.cos(q1 + ref), p1[1] + self.l2 * math.sin(q1 + ref))
        pg.draw.line(surf, (180, 180, 180), self._pt(-1.0, 0.0), self._pt(1.0, 0.0), 1)
        pg.draw.line(surf, (40, 170, 70), self._pt(*p1), self._pt(*pr), 3)
        pg.draw.line(surf, (30, 90, 200), self._pt(0.0, 0.0), self._pt(*p1), 8)
        pg.draw.line(surf, (230, 130, 30), self._pt(*p1), self._pt(*p2), 8)
        pg.draw.circle(surf, (0, 0, 0), self._pt(0.0, 0.0), 6)
        pg.draw.circle(surf, (0, 0, 0), self._pt(*p1), 5)
        if self.font is not None:
            txt = f"t = {t:5.2f} s   tau = {tau:+.2f} N m   e = {q2 - ref:+.3f} rad"
            surf.blit(self.font.render(txt, True, (0, 0, 0)), (10, 10))
        if self.human:
            pg.event.pump()
            self.clock.tick(self.fps)
            pg.display.flip()
            return None
        return np.transpose(np.array(pg.surfarray.pixels3d(surf)), axes=(1, 0, 2)).copy()

    def close(self) -> None:
        if self.human:
            self._pg.display.quit()
