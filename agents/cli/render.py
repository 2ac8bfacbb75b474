"""``pendubot render``: a video of each policy's rollout, and one side by side.

Parses and checks the options (before any work), runs one episode per policy
(:func:`agents.evaluation.video.record`) and draws them
(:func:`agents.evaluation.video.write_videos`) into ``--out``: ``NAME.mp4`` (or ``.gif``) per
policy, ``side_by_side.mp4`` when several are given, and ``rollouts.json`` with what each
episode did.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents.cli.common import add_threads_argument, use_torch_threads
from agents.outputs import OutputDir, UsageError
from agents.policies.registry import check_distinct, file_stem, make_policy, policy_labels

__all__ = ["add_arguments", "run"]

#: The control period of the videos' episodes, s (the env's default, the agents' training).
DT = 0.01
#: The longest video, s: one episode of the env.
MAX_DURATION = 30.0
#: The most memory the GIFs' frames may take (a GIF is written once all its frames are in).
MAX_GIF_BYTES = 2 * 2**30


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``pendubot render``."""
    parser.add_argument(
        "--policy",
        default="expert",
        metavar="NAME[,NAME...]",
        help="comma-separated policies: controllers, shipped:NAME, ALGO:PATH (default: expert);"
        " several give a side-by-side video too",
    )
    parser.add_argument(
        "--scenario",
        default="paper",
        help="'paper' (the paper's initial state) or 'seed:N' (the env's random start drawn "
        "with seed N); default paper",
    )
    parser.add_argument("--out", type=Path, default=Path("pendubot_render"), help="output dir")
    parser.add_argument("--format", choices=("mp4", "gif"), default="mp4", help="(mp4)")
    parser.add_argument(
        "--duration", type=float, default=MAX_DURATION, help="seconds of the episode (30)"
    )
    parser.add_argument("--fps", type=int, default=25, help="frames per second, 1-100 (25)")
    parser.add_argument(
        "--size", type=int, default=480, help="pixels per policy panel, a multiple of 16 (480)"
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace a previous run in --out (the files of its manifest)",
    )
    add_threads_argument(parser)


def _policy_names(text: str) -> list[str]:
    names = [n.strip() for n in str(text).split(",")]
    if any(not n for n in names):
        raise ValueError(f"--policy has an empty name: {text!r} (names are comma-separated)")
    return check_distinct(names)


def _duration(value: float) -> float:
    if not math.isfinite(value) or not 0.0 < value <= MAX_DURATION:
        raise ValueError(f"--duration must be in (0, {MAX_DURATION:g}] s, got {value!r}")
    return float(value)


def _check_gif_memory(spec: Any, n_policies: int, duration: float) -> None:
    """A GIF's frames wait in memory, a byte per pixel: refuse what would exceed the limit."""
    frames = math.floor(duration * spec.fps + 1e-9) + 1
    videos = n_policies * (2 if n_policies > 1 else 1)  # each one's and the side-by-side
    need = frames * spec.size**2 * videos
    if need > MAX_GIF_BYTES:
        raise ValueError(
            f"the GIFs' {frames} frames would take {need / 2**30:.1f} GiB of memory, over the "
            f"{MAX_GIF_BYTES / 2**30:g} GiB limit: lower --duration, --fps or --size, or use mp4"
        )


def _check_encoder() -> None:
    """MP4 needs the ffmpeg of imageio-ffmpeg: a one-line error before any work if absent."""
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise UsageError(
            'MP4 videos need imageio-ffmpeg: pip install "pendubot[video]" (or --format gif)'
        ) from None


def _stems(labels: list[str]) -> list[str]:
    """File stems for the labels, unique, none of them the side-by-side video's."""
    stems: list[str] = []
    for label in labels:
        stem, n = file_stem(label), 1
        while stem in stems or stem in ("side_by_side", "rollouts"):
            n += 1
            stem = f"{file_stem(label)}_{n}"
        stems.append(stem)
    return stems


def _summary(traj: Any, name: str, label: str, file: str, frames: int) -> dict[str, Any]:
    e = traj.tracking_error
    return {
        "policy": name,
        "label": label,
        "file": file,
        "frames": frames,
        "steps": len(traj.torque),
        "simulated_s": len(traj.torque) * traj.dt,
        "terminated": traj.terminated,
        "termination_reason": traj.termination_reason,
        "rms_error_whole_episode": float(np.sqrt(np.mean(e**2))),
        "max_abs_error": float(np.max(np.abs(e))),
    }


def run(args: argparse.Namespace) -> int:
    """``pendubot render``: check everything, run the episodes, write the videos."""
    from agents.evaluation.video import MAX_PANELS, VideoSpec, parse_scenario, record

    t0 = time.perf_counter()
    try:
        names = _policy_names(args.policy)
        if len(names) > MAX_PANELS:
            raise ValueError(f"--policy: at most {MAX_PANELS} policies, got {len(names)}")
        use_torch_threads(args.threads, names)
        scenario = parse_scenario(args.scenario)
        duration = _duration(args.duration)
        spec = VideoSpec(fps=args.fps, size=args.size, fmt=args.format)
        if spec.fmt == "mp4":
            _check_encoder()
        else:
            _check_gif_memory(spec, len(names), duration)
        out = OutputDir(args.out, command="render", overwrite=args.overwrite)
        policies = [make_policy(n, dt=DT) for n in names]
    except (ValueError, TypeError, FileNotFoundError) as exc:
        raise UsageError(str(exc)) from None
    trajs = [record(p, scenario, duration, dt=DT) for p in policies]
    labels = policy_labels(names)
    files = [f"{s}.{spec.fmt}" for s in _stems(labels)]
    wide = f"side_by_side.{spec.fmt}" if len(names) > 1 else None
    from agents.evaluation.video import write_videos

    with out, contextlib.ExitStack() as stack:
        targets = [stack.enter_context(out.file(f)) for f in files]
        side = stack.enter_context(out.file(wide)) if wide else None
        frames = write_videos(trajs, labels, spec, duration, targets, side)
        stack.close()  # every video renamed into place before the summary names it
        out.write_json(
            "rollouts.json",
            {
                "env_id": "PendubotTrack-v2",
                "dt": DT,
                "scenario": scenario.name,
                "duration_s": duration,
                "fps": spec.fps,
                "size": spec.size,
                "format": spec.fmt,
                "side_by_side": wide,
                "rollouts": [
                    _summary(tr, n, lab, f, frames)
                    for tr, n, lab, f in zip(trajs, names, labels, files, strict=True)
                ],
            },
        )
    for tr, lab in zip(trajs, labels, strict=True):
        end = f"terminated ({tr.termination_reason})" if tr.terminated else "ran to the end"
        print(f"{lab}: {len(tr.torque) * DT:.2f} s simulated, {end}")
    written = ", ".join([*files, *([wide] if wide else []), "rollouts.json"])
    print(
        f"wrote {args.out}/ ({written}; {frames} frames each) in {time.perf_counter() - t0:.1f} s"
    )
    return 0
