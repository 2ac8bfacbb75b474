"""Rendering and videos: the env's frames hold the arm and the overlay, ``render_mode="human"``
opens a real window on an X server (Xvfb), and ``pendubot render`` writes decodable videos
under the command line's contract (one-line errors with exit 2 before any work, atomic files,
a manifest)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap

import gymnasium as gym
import numpy as np
import pytest

import pendubot_env  # noqa: F401  (registers the ids)
from agents.cli import main
from agents.evaluation.rollout import Trajectory
from agents.evaluation.video import (
    VideoSpec,
    frame_indices,
    gif_palette,
    parse_scenario,
    record,
    write_videos,
)
from agents.policies.registry import make_policy
from pendubot_env.rendering import COLOURS

PAPER = {"state": (1.3, 0.2, 0.0, 0.0), "exo_state": (0.0, 1.0)}
WHITE = np.array(COLOURS["background"], dtype=np.uint8)


def _pixels(frame: np.ndarray, colour: str) -> np.ndarray:
    """(row, col) of the pixels of ``frame`` in ``COLOURS[colour]``."""
    return np.argwhere(np.all(frame == np.array(COLOURS[colour], dtype=np.uint8), axis=-1))


# ----------------------------------------------------------------------- rgb_array frames
def test_rgb_array_frames_show_the_link_moving_and_the_overlay():
    env = gym.make("PendubotTrack-v2", render_mode="rgb_array")
    expert = make_policy("expert")
    obs, _ = env.reset(seed=0, options=PAPER)
    first = env.render()
    state = None
    for k in range(100):  # 1 s of the expert: link 2 swings from 0.2 rad onto the reference
        action, state = expert.predict(obs[None], state=state, episode_start=np.array([k == 0]))
        obs, *_ = env.step(action[0])
    later = env.render()
    env.close()
    assert first.shape == later.shape == (500, 500, 3) and first.dtype == np.uint8
    for name in ("link1", "link2", "reference"):
        assert len(_pixels(first, name)) > 50, name
    # link 2's pixels moved: their centroid is elsewhere
    c0, c1 = _pixels(first, "link2").mean(axis=0), _pixels(later, "link2").mean(axis=0)
    assert np.hypot(*(c1 - c0)) > 5.0
    # the overlay (time, torque, error; top left) is drawn text, and changes with the state
    box = (slice(0, 70), slice(0, 160))
    assert np.any(first[box] != WHITE) and np.any(later[box] != WHITE)
    assert not np.array_equal(first[box], later[box])


def test_the_label_and_the_status_are_written_at_the_bottom():
    from pendubot_env.params import PendubotParams
    from pendubot_env.rendering import PendubotRenderer

    ren = PendubotRenderer(PendubotParams(), human=False, fps=25, size=320)
    x = (np.pi / 2, 0.0, 0.0, 0.0)
    bare = ren.draw(x, 0.0, 0.0, 0.0)
    labelled = ren.draw(x, 0.0, 0.0, 0.0, label="expert", status="terminated: q1_bound")
    assert bare is not None and labelled is not None and bare.shape == (320, 320, 3)
    bottom = (slice(240, 320), slice(0, 200))
    assert np.all(bare[bottom] == WHITE)
    assert np.any(labelled[bottom] != WHITE)
    assert len(_pixels(labelled[bottom], "status")) > 0  # the status in red


# ------------------------------------------------------------------ human mode, under Xvfb
HUMAN_SCRIPT = textwrap.dedent(
    """
    import json, gymnasium as gym, numpy as np, pygame
    import pendubot_env  # noqa: F401
    env = gym.make("PendubotTrack-v2", render_mode="human")
    env.reset(seed=0, options={"state": (1.3, 0.2, 0.0, 0.0), "exo_state": (0.0, 1.0)})
    for _ in range(5):
        env.step(np.array([0.5], np.float32))
    surface = pygame.display.get_surface()
    shown = np.transpose(pygame.surfarray.array3d(surface), (1, 0, 2))
    colours = {tuple(c) for c in np.unique(shown.reshape(-1, 3), axis=0).tolist()}
    print(json.dumps({
        "driver": pygame.display.get_driver(),
        "window": int(pygame.display.get_wm_info().get("window", 0)),
        "size": list(surface.get_size()),
        "caption": pygame.display.get_caption()[0],
        "colours": sorted(colours),
    }))
    env.close()
    """
)


@pytest.fixture
def xvfb_display():
    """A fresh Xvfb server (Debian's ``xvfb``, installed by ``.ci/run``); its display name."""
    exe = shutil.which("Xvfb")
    if exe is None:
        pytest.fail("Xvfb is not installed (apt-get install xvfb; .ci/run installs it)")
    read, write = os.pipe()
    proc = subprocess.Popen(
        [exe, "-displayfd", str(write), "-screen", "0", "640x640x24", "-nolisten", "tcp"],
        pass_fds=(write,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    os.close(write)
    with os.fdopen(read) as fh:  # Xvfb writes the display number it chose once it is ready
        number = fh.readline().strip()
    try:
        assert number.isdigit(), "Xvfb did not start"
        yield f":{number}"
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_human_mode_opens_a_real_window_on_an_x_server(xvfb_display):
    env = {k: v for k, v in os.environ.items() if k != "SDL_VIDEODRIVER"}
    env["DISPLAY"] = xvfb_display
    out = subprocess.run(
        [sys.executable, "-c", HUMAN_SCRIPT], env=env, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    info = json.loads(out.stdout.strip().splitlines()[-1])
    assert info["driver"] == "x11"  # not the dummy driver: a window on the X server
    assert info["window"] > 0 and info["size"] == [500, 500]
    assert info["caption"] == "PendubotTrack"
    shown = {tuple(c) for c in info["colours"]}
    assert {COLOURS["link1"], COLOURS["link2"], COLOURS["reference"]} <= shown


# --------------------------------------------------------------------------- the videos
def _traj(steps: int, dt: float = 0.01, terminated: bool = False) -> Trajectory:
    t = np.arange(steps + 1) * dt
    state = np.zeros((steps + 1, 4))
    state[:, 0] = np.pi / 2 + 0.5 * np.sin(t)
    exo = np.stack([np.sin(t), np.cos(t)], axis=1)
    return Trajectory(
        dt=dt, tau_max=4.0, time=t, state=state, exo_state=exo, torque=np.ones(steps),
        reward=np.zeros(steps), terminated=terminated,
        termination_reason="q1_bound" if terminated else "",
    )  # fmt: skip


def test_frames_show_the_nearest_sample_and_hold_the_last():
    idx = frame_indices(_traj(100), fps=25, duration=2.0)  # the episode lasts 1 s
    assert len(idx) == 51 and idx[0] == 0 and idx[1] == 4 and idx[25] == 100
    assert np.all(idx[25:] == 100)


def test_scenarios_parse_and_bad_ones_are_refused():
    assert parse_scenario("paper").options == PAPER and parse_scenario("paper").seed is None
    assert parse_scenario("seed:7").seed == 7 and parse_scenario("seed:7").options is None
    for bad in ("seed:-1", "seed:", "seed:x", "Paper", "seed:1.5", "seed:٣"):
        with pytest.raises(ValueError, match="--scenario"):
            parse_scenario(bad)


@pytest.mark.parametrize(
    "kwargs", [{"fps": 0}, {"fps": 101}, {"size": 100}, {"size": 330}, {"fmt": "avi"}]
)
def test_video_spec_refuses_bad_values(kwargs):
    with pytest.raises(ValueError):
        VideoSpec(**kwargs)


def test_mp4_and_side_by_side_decode_with_moving_content(tmp_path):
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")  # the video extra, in CI's test extra
    trajs = [_traj(100), _traj(50, terminated=True)]
    spec = VideoSpec(fps=10, size=160)
    targets = [tmp_path / "a.mp4", tmp_path / "b.mp4"]
    n = write_videos(trajs, ["a", "b"], spec, 1.0, targets, tmp_path / "ab.mp4")
    assert n == 11
    for path, width in [(targets[0], 160), (tmp_path / "ab.mp4", 320)]:
        reader = imageio_ffmpeg.read_frames(str(path))
        meta = reader.__next__()
        assert tuple(meta["size"]) == (width, 160) and meta["fps"] == 10
        frames = [np.frombuffer(f, np.uint8).reshape(160, width, 3) for f in reader]
        assert len(frames) == n
        assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).max() > 100  # it moves


def test_gif_holds_one_frame_per_tick_in_the_palette(tmp_path):
    from PIL import Image

    spec = VideoSpec(fps=10, size=160, fmt="gif")
    n = write_videos([_traj(100)], ["a"], spec, 1.0, [tmp_path / "a.gif"])
    with Image.open(tmp_path / "a.gif") as im:
        assert im.n_frames == n == 11 and im.size == (160, 160)
        assert im.info["duration"] == 100 and im.info["loop"] == 0
        first = np.array(im.convert("RGB"))
        im.seek(n - 1)
        last = np.array(im.convert("RGB"))
    assert not np.array_equal(first, last)
    palette = np.array(gif_palette()).reshape(-1, 3)
    assert (first.reshape(-1, 3)[:, None, :] == palette[None]).all(-1).any(-1).all()
    assert np.all(first[120, 40] == WHITE)  # the background stays white


def test_record_runs_the_scenario_on_the_v2_env():
    traj = record(make_policy("expert"), parse_scenario("paper"), 0.5)
    assert len(traj.torque) == 50 and np.allclose(traj.state[0], PAPER["state"])
    again = record(make_policy("zero"), parse_scenario("seed:3"), 0.1)
    other = record(make_policy("zero"), parse_scenario("seed:4"), 0.1)
    assert not np.allclose(again.state[0], other.state[0])


# ------------------------------------------------------------------- pendubot render
def test_render_writes_each_video_the_side_by_side_and_a_manifest(tmp_path, capsys):
    pytest.importorskip("imageio_ffmpeg")
    out = tmp_path / "run"
    argv = ["render", "--policy", "expert,zero", "--duration", "0.5", "--fps", "10",
            "--size", "160", "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    names = {"expert.mp4", "zero.mp4", "side_by_side.mp4", "rollouts.json"}
    assert {p.name for p in out.iterdir()} == names | {"run_manifest.json"}
    manifest = json.loads((out / "run_manifest.json").read_text())
    assert manifest["status"] == "complete" and set(manifest["files"]) == names
    summary = json.loads((out / "rollouts.json").read_text())
    assert [r["label"] for r in summary["rollouts"]] == ["expert", "zero"]
    assert summary["rollouts"][0]["frames"] == 6 and summary["rollouts"][0]["steps"] == 50
    assert "wrote" in capsys.readouterr().out
    # a rerun needs --overwrite; with it, the previous run's files are replaced
    assert main(argv) == 2
    assert main([*argv[:-2], "--format", "gif", "--out", str(out), "--overwrite"]) == 0
    assert {p.name for p in out.iterdir()} == {
        "expert.gif", "zero.gif", "side_by_side.gif", "rollouts.json", "run_manifest.json",
    }  # fmt: skip


BAD = {
    "unknown-policy": ["--policy", "expert,nope"],
    "empty-name": ["--policy", "expert,,zero"],
    "twice": ["--policy", "zero,zero"],
    "too-many": ["--policy", ",".join(["expert", "zero", "expert-paper", "first-order-smc",
                                       "block-control", "nonlinear-regulator",
                                       "linear-regulator", "shipped:ppo", "shipped:bc"])],
    "scenario": ["--scenario", "seed:-2"],
    "scenario-word": ["--scenario", "random"],
    "duration-0": ["--duration", "0"],
    "duration-long": ["--duration", "31"],
    "duration-nan": ["--duration", "nan"],
    "fps": ["--fps", "0"],
    "size": ["--size", "100"],
    "threads": ["--threads", "0"],
    "gif-memory": ["--policy", "expert,zero,expert-paper", "--format", "gif", "--size", "960"],
}  # fmt: skip


@pytest.mark.parametrize("name", list(BAD))
def test_render_user_errors_are_one_line_exit_2_and_write_nothing(name, tmp_path, capsys):
    out = tmp_path / "new" / "run"
    assert main(["render", *BAD[name], "--out", str(out)]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and err[0].startswith("pendubot render: error: "), err
    assert not (tmp_path / "new").exists()


def test_an_unknown_format_is_argparse_s_exit_2(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["render", "--format", "avi", "--out", str(tmp_path / "run")])
    assert exc.value.code == 2
    assert "invalid choice: 'avi'" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


def test_render_refuses_a_used_directory_before_any_work(tmp_path, capsys):
    out = tmp_path / "used"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert main(["render", "--policy", "zero", "--out", str(out)]) == 2
    assert "already holds" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def test_a_failure_while_encoding_leaves_no_partial_video(tmp_path, monkeypatch, capsys):
    pytest.importorskip("imageio_ffmpeg")
    import agents.evaluation.video as video

    real = video.render_panels

    def broken(*args, **kwargs):  # three frames reach the encoders, then the disk is full
        for j, panels in enumerate(real(*args, **kwargs)):
            if j == 3:
                raise OSError(28, "No space left on device")
            yield panels

    monkeypatch.setattr(video, "render_panels", broken)
    out = tmp_path / "run"
    code = main(["render", "--policy", "zero,expert", "--duration", "1", "--size", "160",
                 "--out", str(out)])  # fmt: skip
    assert code == 3  # an output that cannot be written
    assert "No space left on device" in capsys.readouterr().err
    left = sorted(p.name for p in out.iterdir())
    assert left == ["run_manifest.json"], left  # no video, whole or partial; no temporary file
    assert json.loads((out / "run_manifest.json").read_text())["status"] == "failed"
