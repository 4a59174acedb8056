"""What one MJX step of the seed-27 sample's scene holds and costs (session 17), written to
scene_cost.json beside this file: the contact slots by the pair of bodies that own them, the
constraint rows, and XLA's cost model of ``jit(mjx.step)`` for one instance on this machine
(exact and load-free, but the CPU-compiled program, not the GPU's). With ``--split``, also
whether the non-cluttered instances give the same rollout in a scene without the clutter
slots (the parked screws removed): 8 of them, 2 s, each scene once.

  python docs/bench/beq_seed27/scene_cost.py [--split]
"""

import collections
import dataclasses
import json
import pathlib
import subprocess
import sys
import time

import mjx_explorer  # noqa: F401  (first: sets the XLA CPU flag before jax starts)
import jax
import mujoco
import numpy as np
from mujoco import mjx

from mjx_explorer.loop import runner as runner_lib
from mjx_explorer.study import batches as batches_lib
from mjx_explorer.study import configs, sweep
from mjx_explorer.world import scene as scene_lib

HERE = pathlib.Path(__file__).parent
CONFIG = "examples/backend_equivalence_panda_elliptic_seed27_gpu.toml"


def body(mm, g):
  name = mujoco.mj_id2name(mm, mujoco.mjtObj.mjOBJ_BODY, int(mm.geom_bodyid[g])) or "?"
  return name.rstrip("0123456789")  # screw0..3 -> screw


def slots(mm, m) -> dict:
  d = jax.jit(mjx.forward)(m, mjx.make_data(m))
  pairs = collections.Counter(" - ".join(sorted((body(mm, a), body(mm, b))))
                              for a, b in np.asarray(d._impl.contact.geom))
  return {"contact_slots": int(sum(pairs.values())), "by_bodies": dict(pairs),
          "constraint_rows": int(d._impl.nefc), "nv": int(mm.nv)}


def cost(m) -> dict:
  c = jax.jit(mjx.step).lower(m, mjx.make_data(m)).compile().cost_analysis()
  c = c[0] if isinstance(c, list) else c
  return {"kb_per_step": c["bytes accessed"] / 1e3, "mflop_per_step": c["flops"] / 1e6}


def split(cfg, scene) -> dict:
  planned = sweep.plan(cfg)
  sub = [p for p in planned if "clutter" not in p.instance.maze][:8]
  short = dataclasses.replace(cfg, duration=2.0)
  got, secs = {}, {}
  for label, sc in (("clutter slots", scene), ("none", dataclasses.replace(scene, n_clutter=0))):
    r = runner_lib.runner_for(sweep.rollout_config(short, sc))
    t0 = time.perf_counter()
    r.run_batches([batches_lib.make(sc, sub, len(sub), cfg.source)],
                  on_batch=lambda i, b, met, tr, label=label: got.update({label: met}))
    secs[label] = time.perf_counter() - t0
  a, b = got["clutter slots"], got["none"]
  diff = {k: float(np.nanmax(np.abs(np.asarray(a[k], float) - np.asarray(b[k], float))))
          for k in sorted(a) if np.asarray(a[k]).dtype.kind == "f" and not np.all(np.isnan(a[k]))}
  return {"instances": [p.instance.maze for p in sub], "seconds_with_compile": secs,
          "outcomes_equal": bool(np.array_equal(a["outcome"], b["outcome"])),
          "max_abs_difference": diff}


def main() -> None:
  cfg = configs.load_sweep(CONFIG)
  scene = sweep.scene_config(cfg, sweep.plan(cfg))
  mm, m = scene_lib.model(scene), scene_lib.put_model(scene)
  bare = dataclasses.replace(scene, n_clutter=0)
  bare_m = scene_lib.put_model(bare)
  out = {"config": CONFIG, "scene": repr(scene),
         "commit": subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                  text=True).stdout.strip(),
         "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
         "machine": "the 2-core AMD EPYC (AVX-512)", "jax": jax.__version__,
         "mujoco": mujoco.__version__,
         "with_clutter_slots": {**slots(mm, m), **cost(m)},
         "without_clutter_slots": {**slots(scene_lib.model(bare), bare_m), **cost(bare_m)}}
  if "--split" in sys.argv:
    out["split"] = split(cfg, scene)
  (HERE / "scene_cost.json").write_text(json.dumps(out, indent=1) + "\n")
  print(json.dumps(out, indent=1))


if __name__ == "__main__":
  main()
