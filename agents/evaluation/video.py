"""Videos of rollouts: one per policy, and side by side.

An episode is run first (:func:`record`, through :func:`agents.evaluation.rollout.rollout`),
then drawn: each frame is the env's own drawing (:class:`pendubot_env.rendering.PendubotRenderer`,
the ``rgb_array`` frames of ``render_mode="rgb_array"``) of the recorded state at the frame's
time, with the time, the torque applied over the last control period and the tracking error
written on it. A policy whose episode ended early keeps its last frame, marked with the
termination reason, until the video ends.

Frames are streamed to the encoder, so memory does not grow with the duration of an MP4:

* ``mp4``: H.264 by the ffmpeg binary that the ``imageio-ffmpeg`` wheel ships
  (``pip install "pendubot[video]"``), ``yuv420p`` for every player;
* ``gif``: Pillow (a dependency of matplotlib), every frame mapped onto one fixed palette
  (:data:`pendubot_env.rendering.COLOURS` and their blends with white, no dithering), so
  that Pillow stores each frame as its difference from the last; delays are whole
  hundredths of a second, so an ``fps`` that divides 100 plays at exactly that rate.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from agents.evaluation.paper import PAPER_EXO_STATE, PAPER_STATE
from agents.evaluation.rollout import Trajectory, rollout
from agents.policies.base import Policy
from pendubot_env.params import PendubotParams

__all__ = [
    "ENV_ID",
    "MAX_PANELS",
    "VIDEO_FORMATS",
    "Scenario",
    "VideoSpec",
    "VideoWriter",
    "frame_indices",
    "open_writer",
    "parse_scenario",
    "record",
    "render_panels",
    "write_videos",
]

#: The env the videos are recorded on.
ENV_ID = "PendubotTrack-v2"
#: The container formats :func:`open_writer` writes.
VIDEO_FORMATS = ("mp4", "gif")
#: The most policies side by side (a frame is ``MAX_PANELS * size`` pixels wide).
MAX_PANELS = 8
#: The block size of H.264: a frame's width and height are multiples of it.
BLOCK = 16

FloatArray = NDArray[np.float64]
Frame = NDArray[np.uint8]


@dataclass(frozen=True)
class Scenario:
    """Where an episode starts: the paper's case or a seeded random start of the env.

    Attributes
    ----------
    name : str
        ``"paper"`` or ``"seed:N"``, as :func:`parse_scenario` reads it.
    seed : int or None
        The seed of ``env.reset`` (None for the paper's case).
    options : dict or None
        The reset options (the paper's ``state`` and ``exo_state``), None for a random start.
    """

    name: str
    seed: int | None
    options: dict[str, Any] | None


def parse_scenario(text: str) -> Scenario:
    """``"paper"`` (:data:`~agents.evaluation.paper.PAPER_STATE`,
    :data:`~agents.evaluation.paper.PAPER_EXO_STATE`) or ``"seed:N"`` (the env's random
    start drawn with seed ``N >= 0``); anything else is a ``ValueError``."""
    if text == "paper":
        options = {"state": PAPER_STATE, "exo_state": PAPER_EXO_STATE}
        return Scenario("paper", None, options)
    prefix, sep, rest = str(text).partition(":")
    if prefix == "seed" and sep and rest.isdigit() and rest.isascii():
        return Scenario(f"seed:{int(rest)}", int(rest), None)
    raise ValueError(f"--scenario must be 'paper' or 'seed:N' with an integer N >= 0, got {text!r}")


@dataclass(frozen=True)
class VideoSpec:
    """How a video is drawn and encoded.

    Attributes
    ----------
    fps : int
        Frames per second, in ``[1, 100]`` (at most one frame per control period of 0.01 s).
    size : int
        The side of one policy's square panel, pixels: a multiple of 16 in ``[160, 960]``.
    fmt : str
        One of :data:`VIDEO_FORMATS`.
    """

    fps: int = 25
    size: int = 480
    fmt: str = "mp4"

    def __post_init__(self) -> None:
        for name in ("fps", "size"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int):
                raise TypeError(f"{name} must be an int, got {v!r}")
        if not 1 <= self.fps <= 100:
            raise ValueError(f"fps must be in [1, 100], got {self.fps}")
        if not (160 <= self.size <= 960 and self.size % BLOCK == 0):
            raise ValueError(f"size must be a multiple of {BLOCK} in [160, 960], got {self.size}")
        if self.fmt not in VIDEO_FORMATS:
            raise ValueError(f"format must be one of {list(VIDEO_FORMATS)}, got {self.fmt!r}")


def record(policy: Policy, scenario: Scenario, duration: float, *, dt: float = 0.01) -> Trajectory:
    """One episode of ``policy`` on :data:`ENV_ID` from ``scenario``, at most ``duration``
    seconds long (the env's 30 s at most)."""
    import pendubot_env  # noqa: F401  (registers the ids)

    env = gym.make(ENV_ID, dt=dt)
    try:
        steps = max(1, round(duration / dt))
        return rollout(env, policy, seed=scenario.seed, options=scenario.options, max_steps=steps)
    finally:
        env.close()


def frame_indices(traj: Trajectory, fps: int, duration: float) -> NDArray[np.int64]:
    """The sample of ``traj`` shown in each frame of a ``duration``-second video at ``fps``:
    the frame at ``t_j = j / fps`` shows the sample nearest to it, the last one once the
    episode is over."""
    n_frames = max(1, math.floor(duration * fps + 1e-9) + 1)
    k = np.rint(np.arange(n_frames) / fps / traj.dt).astype(np.int64)
    return np.minimum(k, len(traj.time) - 1)


def _status(traj: Trajectory, k: int) -> str | None:
    if k == len(traj.time) - 1 and traj.terminated:
        return f"terminated: {traj.termination_reason}"
    return None


def render_panels(
    trajs: Sequence[Trajectory],
    labels: Sequence[str],
    spec: VideoSpec,
    duration: float,
    params: PendubotParams | None = None,
) -> Iterator[list[Frame]]:
    """For each frame of the video, one ``(size, size, 3)`` panel per trajectory.

    A panel is the env's drawing (:class:`~pendubot_env.rendering.PendubotRenderer`) of the
    trajectory's sample at the frame's time, with ``labels[i]`` written on it and a grey
    border so that panels side by side stay apart.
    """
    from pendubot_env.rendering import PendubotRenderer

    plant = PendubotParams() if params is None else params
    renderers = [PendubotRenderer(plant, human=False, fps=spec.fps, size=spec.size) for _ in trajs]
    indices = [frame_indices(tr, spec.fps, duration) for tr in trajs]
    for j in range(len(indices[0])):
        panels = []
        for tr, lab, idx, ren in zip(trajs, labels, indices, renderers, strict=True):
            k = int(idx[j])
            tau = float(tr.torque[k - 1]) if k > 0 else 0.0  # applied over the last period
            frame = ren.draw(
                tuple(tr.state[k]), float(tr.exo_state[k, 1]), float(tr.time[k]), tau,
                label=lab, status=_status(tr, k),
            )  # fmt: skip
            assert frame is not None
            frame[[0, -1], :] = frame[:, [0, -1]] = 160
            panels.append(frame)
        yield panels


class VideoWriter(Protocol):
    """What :func:`open_writer` yields: frames in, one video file out."""

    def append(self, frame: Frame) -> None: ...


class _Mp4Writer:
    def __init__(self, path: Path, fps: int, shape: tuple[int, ...]) -> None:
        try:
            import imageio_ffmpeg
        except ImportError as exc:
            raise ImportError(
                'MP4 videos need imageio-ffmpeg: pip install "pendubot[video]"'
            ) from exc
        self._gen = imageio_ffmpeg.write_frames(
            str(path), (shape[1], shape[0]), fps=fps, quality=7, macro_block_size=BLOCK
        )
        self._gen.send(None)

    def append(self, frame: Frame) -> None:
        self._gen.send(np.ascontiguousarray(frame))

    def close(self) -> None:
        self._gen.close()


def gif_palette() -> list[int]:
    """The GIF's 256-colour palette: the drawing's colours, each blended with white in
    sixteenths up to three quarters of the way (the anti-aliased text, the panel borders),
    then black.

    Not closer to white: Pillow maps a pixel onto the palette at a reduced precision, which
    would turn the white background into a near-white blend."""
    from pendubot_env.rendering import COLOURS

    white = np.full(3, 255.0)
    rows: list[NDArray[Any]] = []
    for rgb in dict.fromkeys(COLOURS.values()):
        c = np.array(rgb, dtype=float)
        rows += [np.rint(c + (white - c) * s / 16) for s in range(13)]
    rows += [np.zeros(3)] * (256 - len(rows))
    return [int(v) for row in rows for v in row]


class _GifWriter:
    def __init__(self, path: Path, fps: int, shape: tuple[int, ...]) -> None:
        from PIL import Image

        del shape
        self._image = Image
        self._path = path
        self._delay = round(1000 / fps / 10) * 10  # GIF delays are whole hundredths of a second
        self._palette = Image.new("P", (1, 1))
        self._palette.putpalette(gif_palette())
        self._frames: list[Any] = []

    def append(self, frame: Frame) -> None:
        rgb = self._image.fromarray(np.ascontiguousarray(frame))
        self._frames.append(rgb.quantize(palette=self._palette, dither=self._image.Dither.NONE))

    def close(self) -> None:
        first, *rest = self._frames
        first.save(
            self._path, format="GIF", save_all=True, append_images=rest,
            duration=max(10, self._delay), loop=0, optimize=False,
        )  # fmt: skip


@contextlib.contextmanager
def open_writer(path: Path, spec: VideoSpec, shape: tuple[int, ...]) -> Iterator[VideoWriter]:
    """A writer of ``shape`` (height, width, 3) frames into ``path`` in ``spec.fmt``; the
    file is complete when the block ends (write to an atomic temporary path)."""
    writer: _Mp4Writer | _GifWriter
    writer = (_Mp4Writer if spec.fmt == "mp4" else _GifWriter)(path, spec.fps, shape)
    try:
        yield writer
    except BaseException:
        if isinstance(writer, _Mp4Writer):
            writer.close()
        raise
    writer.close()


def write_videos(
    trajs: Sequence[Trajectory],
    labels: Sequence[str],
    spec: VideoSpec,
    duration: float,
    targets: Sequence[Path],
    side_by_side: Path | None = None,
) -> int:
    """Draw ``trajs`` into one video each (``targets[i]``; no target at all writes none)
    and, if ``side_by_side`` is given, all of them next to each other, in one pass over the
    frames. Returns the number of frames of each video."""
    if not 1 <= len(trajs) <= MAX_PANELS:
        raise ValueError(f"between 1 and {MAX_PANELS} policies, got {len(trajs)}")
    if len(targets) not in (0, len(trajs)) or len(labels) != len(trajs):
        raise ValueError("one label per trajectory, and one target per trajectory or none")
    panel = (spec.size, spec.size, 3)
    with contextlib.ExitStack() as stack:
        writers = [stack.enter_context(open_writer(p, spec, panel)) for p in targets]
        wide = None
        if side_by_side is not None:
            shape = (spec.size, spec.size * len(trajs), 3)
            wide = stack.enter_context(open_writer(side_by_side, spec, shape))
        count = 0
        for panels in render_panels(trajs, labels, spec, duration):
            for w, frame in zip(writers, panels, strict=False):
                w.append(frame)
            if wide is not None:
                wide.append(np.concatenate(panels, axis=1))
            count += 1
    return count
