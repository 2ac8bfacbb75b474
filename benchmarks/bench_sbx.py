"""What an SBX (JAX) agent costs ``pendubot compare``: its load, and its jitted predict on a
batch that shrinks, with and without :mod:`agents.policies.sbx_models`' two cuts.

Every measurement runs in a fresh interpreter (JAX caches its compiled programs for the
process), the old and the new way alternating, ``--repeat`` times (median of the CPU
seconds):

* ``load``: ``load_agent`` of the model (jax, flax and sbx imported before the clock
  starts), the fresh model built as SBX builds it (real init) or in
  :func:`agents.policies.sbx_models.shapes_only_init`; and the XLA programs compiled. Its
  children also time the import of jax, flax and sbx (SB3 and torch imported already), which
  neither way changes;
* ``predict``: :func:`agents.policies.sbx_models.sbx_action` on ``--sizes`` batch sizes,
  from 1681 rows (compare's 41 x 41 map) down to 89 (its suite), once each, unpadded
  (``model.predict`` as before) or padded to :func:`agents.policies.sbx_models.bucket_size`;
  the jitted predict's compiles are counted.

and, in this process, the rounding on observations inside the env's box: the largest
difference between the padded and the unpadded action over the batch sizes 1 to 300, the
number of sizes where they differ, and whether a padded row's action is the same in every
batch (against a batch of 2048 rows).
Run pinned to one core::

    taskset -c 1 python -m benchmarks.bench_sbx [--model PATH] [--repeat 2] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.provenance import ROOT, module_env, provenance, write_results

#: The JAX side's libraries (the provenance records the torch side's).
JAX_LIBRARIES = ("jax", "jaxlib", "flax", "optax", "sbx-rl")

#: The child's code: one measurement, printed as JSON (``{which}``: load or predict, ``{new}``).
CHILD = """
import contextlib, json, time
import numpy as np
from agents.policies.sb3_models import load_agent
t0 = time.process_time()
import jax, flax.linen, sbx
import agents.policies.sbx_models as sm
imports = time.process_time() - t0
names = []
def listen(event, duration, **kw):
    if event.endswith("backend_compile_duration"):
        names.append(str(kw.get("fun_name")))
jax.monitoring.register_event_duration_secs_listener(listen)
if not {new}:
    sm.shapes_only_init = contextlib.nullcontext
t0 = time.process_time()
agent = load_agent("auto", {path!r})
load = time.process_time() - t0
out = {{"load_cpu_s": load, "load_compiles": len(names), "imports_cpu_s": imports}}
if "{which}" == "predict":
    names.clear()
    x = np.random.default_rng(0).uniform(-1, 1, (1681, 6)).astype(np.float32)
    sizes = {sizes!r}
    t0 = time.process_time()
    for n in sizes:
        if {new}:
            sm.sbx_action(agent.model, x[:n])
        else:
            agent.model.predict(x[:n], deterministic=True)
    out = {{"predict_cpu_s": time.process_time() - t0,
           "predict_compiles": sum("select_action" in f for f in names)}}
print(json.dumps(out))
"""


def shrinking_sizes(count: int, first: int = 1681, last: int = 89) -> list[int]:
    """``count`` distinct batch sizes from ``first`` down to ``last``, geometrically spaced."""
    sizes = np.unique(np.round(np.geomspace(first, last, count)).astype(int))[::-1]
    return [int(n) for n in sizes]


def child(which: str, new: bool, path: Path, sizes: list[int]) -> dict[str, float]:
    """One measurement in a fresh interpreter."""
    code = CHILD.format(which=which, new=new, path=str(path), sizes=sizes)
    res = subprocess.run(
        [sys.executable, "-c", code], env=module_env(), capture_output=True, text=True
    )
    if res.returncode != 0:
        raise SystemExit(f"the {which} child exited {res.returncode}:\n{res.stderr[-800:]}")
    return dict(json.loads(res.stdout.strip().splitlines()[-1]))


def measure(path: Path, sizes: list[int], repeat: int) -> list[dict[str, Any]]:
    """The ``load`` and ``predict`` rows, old and new alternating, median of ``repeat``."""
    rows = []
    for which in ("load", "predict"):
        runs: dict[bool, list[dict[str, float]]] = {False: [], True: []}
        for _ in range(repeat):
            for new in (False, True):
                runs[new].append(child(which, new, path, sizes))
        for new, got in runs.items():
            row: dict[str, Any] = {"measure": which, "way": "new" if new else "old"}
            for key in got[0]:
                if key.startswith(which):
                    row[key.removeprefix(which + "_")] = statistics.median(g[key] for g in got)
            if which == "load":
                row["imports_cpu_s"] = statistics.median(g["imports_cpu_s"] for g in got)
            rows.append(row)
    return rows


def rounding(path: Path) -> dict[str, Any]:
    """Padded against unpadded actions over batch sizes 1-300, and the padded rows against
    the same rows of one batch of 2048."""
    from agents.policies.sb3_models import load_agent
    from agents.policies.sbx_models import sbx_action

    agent = load_agent("auto", path)
    model = agent.model
    # observations inside the env's box, as the model sees them (normalised if it was)
    scale = np.array([1.5, 1.5, 5.0, 5.0, 1.3, 1.3])
    x = agent.normalize_obs(np.random.default_rng(1).uniform(-1, 1, (2048, 6)) * scale)
    whole = sbx_action(model, x)
    diffs = []
    same = True
    for n in range(1, 301):
        padded = sbx_action(model, x[:n])
        unpadded = np.asarray(model.predict(x[:n], deterministic=True)[0])
        diffs.append(float(np.max(np.abs(padded - unpadded))))
        same = same and bool(np.array_equal(padded, whole[:n]))
    return {
        "max_abs_difference": max(diffs),
        "sizes_differing": sum(d > 0 for d in diffs),
        "sizes": len(diffs),
        "padded_rows_batch_invariant": same,
    }


def markdown(rows: list[dict[str, Any]], sizes: list[int], rnd: dict[str, Any]) -> str:
    """The rows and the rounding as Markdown."""
    lines = ["| measure | way | CPU s | compiles |", "|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['measure']} | {r['way']} | {r['cpu_s']:.2f} | {r['compiles']:.0f} |")
    imports = [r["imports_cpu_s"] for r in rows if "imports_cpu_s" in r]
    lines.append("")
    lines.append(
        f"import jax, flax and sbx (SB3 and torch imported already): "
        f"{statistics.median(imports):.2f} CPU s (median of the load runs)."
    )
    lines.append(
        f"predict: {len(sizes)} batch sizes, {sizes[0]} down to {sizes[-1]} rows. Padded vs "
        f"unpadded, batch sizes 1-{rnd['sizes']}: max |difference| "
        f"{rnd['max_abs_difference']:.2g}, differing at {rnd['sizes_differing']} sizes; a "
        f"padded row's action is the same in every batch: {rnd['padded_rows_batch_invariant']}"
    )
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", type=Path, default=None, help="model (default: sbx_td3)")
    parser.add_argument("--sizes", type=int, default=50, help="batch sizes of predict (50)")
    parser.add_argument("--repeat", type=int, default=1, help="runs of each (1)")
    parser.add_argument("--json", type=Path, default=None, help="write the results here")
    args = parser.parse_args()
    if args.repeat < 1 or args.sizes < 1:
        parser.error("--repeat and --sizes must be >= 1")
    if args.model is None:
        from agents.policies.sb3_models import shipped_agents

        args.model = shipped_agents()["sbx_td3"]
    if not args.model.is_file():
        parser.error(f"--model {args.model} is not a file")
    command = "python -m benchmarks.bench_sbx " + " ".join(sys.argv[1:])
    prov = provenance(command)
    sizes = shrinking_sizes(args.sizes)
    rows = measure(args.model, sizes, args.repeat)
    rnd = rounding(args.model)
    print(markdown(rows, sizes, rnd))
    if args.json is not None:
        from importlib.metadata import version

        model = args.model.resolve()
        name = str(model.relative_to(ROOT)) if model.is_relative_to(ROOT) else str(model)
        libraries = {lib: version(lib) for lib in JAX_LIBRARIES}
        data = {"provenance": prov, "jax_versions": libraries, "model": name, "sizes": sizes}
        write_results(args.json, {**data, "rows": rows, "rounding": rnd})
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
