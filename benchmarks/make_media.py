"""The README's pictures: the expert and the shipped PPO side by side, and the RL comparison.

* ``docs/media/expert_vs_ppo.gif``: the two policies on ``PendubotTrack-v2`` from the paper's
  initial state (:data:`agents.evaluation.paper.PAPER_STATE`,
  :data:`~agents.evaluation.paper.PAPER_EXO_STATE`), 30 s at 10 frames per second, drawn by
  :mod:`agents.evaluation.video` (what ``pendubot render --format gif`` writes), kept under
  1 MB (:data:`MAX_GIF_BYTES`);
* ``docs/media/rl_comparison.png``: every method of the committed RL comparison
  (``benchmarks/results/rl_comparison_v2/results.json``) against the expert: success rates
  and the nominal RMS tracking error, mean over the seeds, each seed a dot;
* ``docs/media/media.json``: the stamp. It holds the SHA-256 of the media's *inputs* (the
  shipped PPO's model file, the rendering and video code, this script, the comparison's
  results and the scenario's numbers: :func:`inputs`), the hash of each output file, what the
  episodes did and the provenance (:func:`benchmarks.provenance.provenance`).

``--check`` recomputes the inputs' hash and compares it with the stamp's, and checks that the
committed files are the ones the stamp names: it tells stale media by their inputs, never by
their pixels (a GIF drawn on another machine may differ in a pixel), and runs no episode.
``python -m benchmarks.regenerate_docs --check`` runs the same check (:func:`stale`)::

    python -m benchmarks.make_media            # regenerate docs/media/ (about a minute)
    python -m benchmarks.make_media --check    # exit 1, naming what changed, if stale

What the stamp does not follow: the dynamics and the controllers' code. A change there that
moves the arm changes the env's version or a committed results file, and is regenerated with
them by hand.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from benchmarks.provenance import ROOT, provenance, write_results

#: where the media stand, relative to the repository
MEDIA_DIR = Path("docs/media")
GIF = "expert_vs_ppo.gif"
FIGURE = "rl_comparison.png"
STAMP = "media.json"
#: the command that regenerates the media (the stamp's provenance and the check's hint)
COMMAND = "python -m benchmarks.make_media"

#: the GIF: policies, scenario, length, frame rate and panel size
POLICIES = ("expert", "shipped:ppo")
SCENARIO = "paper"
DURATION = 30.0
FPS = 10
SIZE = 320
#: the README's GIF must stay small
MAX_GIF_BYTES = 1_000_000

#: the results the figure is drawn from
RL_RESULTS = Path("benchmarks/results/rl_comparison_v2/results.json")
RL_PROVENANCE = RL_RESULTS.with_name("provenance.json")
#: the files the media are made from (the shipped PPO is ``shipped:ppo``)
INPUT_FILES = (
    Path("agents/shipped/ppo.zip"),
    Path("pendubot_env/rendering.py"),
    Path("agents/evaluation/video.py"),
    Path("benchmarks/make_media.py"),
    RL_RESULTS,
    RL_PROVENANCE,
)


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def scenario() -> dict[str, Any]:
    """The numbers of the GIF's episodes: env, control period, start, length, drawing."""
    from agents.evaluation.paper import PAPER_EXO_STATE, PAPER_STATE
    from agents.evaluation.video import ENV_ID

    return {
        "env_id": ENV_ID,
        "dt": 0.01,
        "scenario": SCENARIO,
        "state": list(PAPER_STATE),
        "exo_state": list(PAPER_EXO_STATE),
        "policies": list(POLICIES),
        "duration_s": DURATION,
        "fps": FPS,
        "size": SIZE,
    }


def inputs(root: Path) -> dict[str, Any]:
    """What the media are made from: each input file's SHA-256 and the scenario."""
    files = {}
    for rel in INPUT_FILES:
        path = root / rel
        files[str(rel)] = _sha256(path) if path.is_file() else None
    return {"files": files, "scenario": scenario()}


def inputs_hash(data: dict[str, Any]) -> str:
    """One SHA-256 of :func:`inputs` (its canonical JSON)."""
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def stale(root: Path = ROOT) -> list[str]:
    """What makes the committed media stale (empty if they are up to date): a missing stamp,
    an input that changed since the stamp, an output that is not the stamped file."""
    media = root / MEDIA_DIR
    try:
        stamp = json.loads((media / STAMP).read_text())
    except (OSError, ValueError):
        return [f"{MEDIA_DIR / STAMP} is missing or not JSON"]
    now = inputs(root)
    problems = []
    if inputs_hash(now) != stamp.get("inputs_sha256"):
        before = stamp.get("inputs", {})
        changed = [f for f, h in now["files"].items() if before.get("files", {}).get(f) != h]
        if now["scenario"] != before.get("scenario"):
            changed.append("the scenario")
        problems.append("inputs changed: " + (", ".join(changed) or "the stamp's hash"))
    for name, meta in stamp.get("outputs", {}).items():
        path = media / name
        if not path.is_file() or _sha256(path) != meta.get("sha256"):
            problems.append(f"{MEDIA_DIR / name} is not the file the stamp names")
    if set(stamp.get("outputs", {})) != {GIF, FIGURE}:
        problems.append(f"the stamp does not name {GIF} and {FIGURE}")
    return problems


# -------------------------------------------------------------------------------- the GIF
def make_gif(root: Path, target: Path) -> list[dict[str, Any]]:
    """The two policies' episodes into ``target``; what each episode did."""
    import numpy as np

    from agents.evaluation.video import VideoSpec, parse_scenario, record, write_videos
    from agents.policies.registry import make_policy, policy_labels
    from agents.policies.sb3_models import shipped_agents

    shipped = Path(shipped_agents()["ppo"]).resolve()
    if shipped != (root / INPUT_FILES[0]).resolve():
        raise RuntimeError(f"shipped:ppo is {shipped}, not {INPUT_FILES[0]}: fix INPUT_FILES")
    start = parse_scenario(SCENARIO)
    trajs = [record(make_policy(p, dt=0.01), start, DURATION) for p in POLICIES]
    labels = policy_labels(list(POLICIES))
    spec = VideoSpec(fps=FPS, size=SIZE, fmt="gif")
    tmp = target.with_name(f".{target.name}.tmp.gif")
    frames = write_videos(trajs, labels, spec, DURATION, [], tmp)
    if tmp.stat().st_size > MAX_GIF_BYTES:
        size = tmp.stat().st_size
        tmp.unlink()
        raise RuntimeError(f"{GIF} is {size} bytes, over {MAX_GIF_BYTES}: lower FPS or SIZE")
    tmp.replace(target)
    return [
        {
            "policy": p,
            "label": lab,
            "frames": frames,
            "steps": len(tr.torque),
            "termination_reason": tr.termination_reason,
            "rms_error_whole_episode": float(np.sqrt(np.mean(tr.tracking_error**2))),
        }
        for p, lab, tr in zip(POLICIES, labels, trajs, strict=True)
    ]


# ----------------------------------------------------------------------------- the figure
CATEGORIES = (("nominal", "nominal"), ("reference", "other references"),
              ("plant", "perturbed plants"))  # fmt: skip


def comparison_rows(res: dict[str, Any]) -> list[dict[str, Any]]:
    """Per method (and the expert, last): the mean success rate of each category over the
    seeds, and each seed's nominal median RMS error (None where every episode fell)."""

    def finite(v: Any) -> float | None:
        return float(v) if v is not None and math.isfinite(float(v)) else None

    rows = []
    methods = [(k, m["jobs"]) for k, m in res["methods"].items()] + [("expert", [res["expert"]])]
    for name, jobs in methods:
        rows.append(
            {
                "method": name,
                "seeds": len(jobs),
                "success": {
                    cat: sum(float(j["suite"][cat]["success_rate"]) for j in jobs) / len(jobs)
                    for cat, _ in CATEGORIES
                },
                "rms": [finite(j["suite"]["nominal"]["rms_error_median"]) for j in jobs],
            }
        )
    return rows


def make_figure(root: Path, target: Path) -> None:
    """The bar chart of :func:`comparison_rows` into ``target``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    rows = comparison_rows(json.loads((root / RL_RESULTS).read_text()))
    prov = json.loads((root / RL_PROVENANCE).read_text())
    names = [f"{r['method']} ({r['seeds']})" if r["method"] != "expert" else "expert" for r in rows]
    y = np.arange(len(rows))
    fig, (ax_s, ax_e) = plt.subplots(1, 2, figsize=(10, 4.8), sharey=True)
    for i, (cat, label) in enumerate(CATEGORIES):
        ax_s.barh(y + (i - 1) * 0.27, [r["success"][cat] for r in rows], 0.27, label=label)
    ax_s.set(xlim=(0, 1.02), xlabel="success rate (mean over the seeds)", title="success")
    fig.legend(fontsize=8, loc="lower left", ncol=3, title="success on", title_fontsize=8)
    for k, r in enumerate(rows):
        seeds = [v for v in r["rms"] if v is not None]
        colour = "k" if r["method"] == "expert" else "C0"
        if seeds:
            ax_e.barh(k, sum(seeds) / len(seeds), 0.6, color=colour, alpha=0.35)
            ax_e.plot(seeds, [k] * len(seeds), "o", color=colour, ms=4)
        fell = len(r["rms"]) - len(seeds)
        if fell:
            ax_e.text(1.2e-4, k, f"{fell} of {len(r['rms'])} seeds: every episode falls",
                      va="center", fontsize=8, color="0.35")  # fmt: skip
    ax_e.set_xscale("log")
    ax_e.set(xlim=(1e-4, 2.0), xlabel="nominal RMS tracking error, rad (dots: seeds)",
             title="tracking error (log scale)")  # fmt: skip
    ax_e.axvline(0.05, color="0.5", ls=":", lw=1)
    ax_s.set_yticks(y, names)
    ax_s.invert_yaxis()
    for ax in (ax_s, ax_e):
        ax.grid(alpha=0.3, axis="x")
    fig.suptitle(
        "RL agents against the super-twisting expert: PendubotTrack-v2, benchmark suite v1\n"
        f"measured {prov['date']} at commit {prov['commit']} (benchmarks/results/"
        "rl_comparison_v2; success: not terminated and steady-state RMS < 0.05 rad, dotted)",
        fontsize=9,
    )
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    tmp = target.with_name(f".{target.name}.tmp.png")
    fig.savefig(tmp, dpi=100, metadata={"Software": None})
    plt.close(fig)
    tmp.replace(target)


def make(root: Path = ROOT) -> dict[str, Any]:
    """Regenerate the media in ``root`` and write their stamp; return the stamp."""
    stamp_prov = provenance(COMMAND)
    t0 = time.perf_counter()
    media = root / MEDIA_DIR
    media.mkdir(parents=True, exist_ok=True)
    episodes = make_gif(root, media / GIF)
    make_figure(root, media / FIGURE)
    data = inputs(root)
    stamp = {
        "inputs_sha256": inputs_hash(data),
        "inputs": data,
        "outputs": {
            name: {"sha256": _sha256(media / name), "bytes": (media / name).stat().st_size}
            for name in (GIF, FIGURE)
        },
        "episodes": episodes,
        "elapsed_s": round(time.perf_counter() - t0, 1),
        "provenance": stamp_prov,
    }
    write_results(media / STAMP, stamp)
    return stamp


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog=COMMAND, description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="exit 1 if the media are stale")
    parser.add_argument("--root", type=Path, default=ROOT, help="the repository (default: this)")
    args = parser.parse_args(argv)
    if args.check:
        problems = stale(args.root)
        for p in problems:
            print(f"stale media: {p}", file=sys.stderr)
        if problems:
            print(f"regenerate: {COMMAND}", file=sys.stderr)
            return 1
        print("media up to date")
        return 0
    stamp = make(args.root)
    for name, meta in stamp["outputs"].items():
        print(f"wrote {MEDIA_DIR / name} ({meta['bytes']} bytes)")
    print(f"wrote {MEDIA_DIR / STAMP} in {stamp['elapsed_s']} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
