"""One-off: what the controller/planner program costs (issue 27 item 1, issue 25's JAX step).

Two measures of the per-step JAX work on top of the physics, at the code checked out:

  - XLA's cost model (bytes accessed, loop bodies once) of the compiled CPU programs that
    scripts/benchmark.py builds on its scene (Panda, capsule walls, its 8 mazes, centred
    starts, self-tuning, f_abort 1e6): the bare MJX step and the full-scene explorer
    (``stages.DEFAULT``: every term), per instance-step; and the explorer as the runner
    compiles it (``rollout.for_batch`` at these Params). Exact and load-free.
  - The C backend's jitted JAX step (``backend_c.step_fn``; the scene of
    scripts/bench_backend_c.py, 40 capsule wall slots) at batch 16, 32 and 64: its cost
    model per instance, and its time called back to back on the C fields (as
    docs/bench/backend_c_step_ab.py), minimum and median over interleaved rounds, with the
    1-minute load average before each round.

Digests (sha1 of the final states' bytes) of the explorer program's result and of a C run's
metrics and final JAX state say whether a change kept the numbers bit for bit.

    python docs/bench/controller_cost/controller_cost.py --json docs/bench/controller_cost/cost_<label>.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

import mjx_explorer  # noqa: F401  (the XLA CPU flag before jax starts)
import jax
import numpy as np
from mujoco import mjx

from mjx_explorer.loop import backend_c
from mjx_explorer.loop import rollout as rollout_lib
from mjx_explorer.study import bench_backend_c as bb
from mjx_explorer.study import bench_measure
from mjx_explorer.study import bench_report
from mjx_explorer.study import benchmark
from mjx_explorer.world import scene as scene_lib


def _digest(tree) -> str:
  h = hashlib.sha1()
  for x in jax.tree_util.tree_leaves(tree):
    h.update(np.ascontiguousarray(np.asarray(x)).tobytes())
  return h.hexdigest()[:16]


def _kb(compiled, batch: int) -> float:
  return bench_measure.xla_cost(compiled).get("bytes accessed", float("nan")) / batch / 1e3


def mjx_programs(batch: int, steps: int) -> dict:
  sc = benchmark.Scene("panda", "capsule", benchmark.DEFAULT_MAZES, steps, False)
  worlds, state = sc.batch(batch)
  out = {}
  bare = benchmark.bare_program(steps).lower(sc.model, worlds, state.d).compile()
  out["bare_kb"] = _kb(bare, batch)
  for name, cfg in (("explorer", sc.cfg),
                    ("explorer_for_batch", rollout_lib.for_batch(sc.cfg, sc.params))):
    prog = benchmark.explorer_program(cfg, steps)
    compiled = prog.lower(sc.model, worlds, sc.params, state).compile()
    out[f"{name}_kb"] = _kb(compiled, batch)
    out[f"{name}_f64"] = compiled.as_text().count("f64[")
    res = compiled(sc.model, worlds, sc.params, state)
    out[f"{name}_digest"] = _digest(res.state)
    out[f"{name}_check"] = benchmark.check_explorer(sc, state, res)
  out["explorer_vs_bare"] = out["explorer_kb"] / out["bare_kb"]
  # The same whole explorer program with its state donated (the entry's copies of the carried
  # state drop out), and one step with no loop (jit(vmap(step)), the state donated), as
  # scripts/bench_stages.py's columns.
  def run(m, worlds, params, state):
    return rollout_lib.advance(sc.cfg, m, worlds, params, state, steps)
  donated = jax.jit(run, donate_argnums=3).lower(sc.model, worlds, sc.params, state).compile()
  out["explorer_donated_kb"] = _kb(donated, batch)
  m = sc.model

  def bare1(worlds, d):
    return jax.vmap(lambda w, d: mjx.step(scene_lib.with_world(m, w), d))(worlds, d)
  out["one_step_bare_kb"] = _kb(jax.jit(bare1, donate_argnums=1).lower(worlds, state.d)
                                .compile(), batch)
  for name, cfg in (("general", sc.cfg), ("shipped", rollout_lib.for_batch(sc.cfg, sc.params))):
    def step(worlds, params, s, cfg=cfg):
      slot = s.planner.count[0] % s.planner.history.shape[1]
      shared = rollout_lib.lockstep(cfg, params, s.planner)
      return jax.vmap(lambda w, s: rollout_lib.control_step(cfg, m, w, params, s, slot,
                                                            shared)[0])(worlds, s)
    out[f"one_step_{name}_kb"] = _kb(jax.jit(step, donate_argnums=2).lower(
        worlds, sc.params, state).compile(), batch)
  return out


def c_steps(batches, steps: int, rounds: int, calls: int, threads: int) -> dict:
  sc = bb.make_scene(bb.parse_args(["--steps", str(steps)]), 0)
  cfg = bb.c_config(sc)
  out, probes = {}, {}
  for batch in batches:
    worlds, state = sc.batch(batch)
    r = backend_c.Runner(cfg, segment=cfg.duration, nthread=threads)
    cb = r.batches(worlds)
    met, _ = r.run(worlds, sc.params, state.key, c_batch=cb)
    views = {f: cb[0].bind(f) for f in backend_c.FIELDS + ("time",)}
    bufs = r._packer.pack(r._init(r.model, worlds, state.key))  # noqa: SLF001
    compiled = r._step.lower(worlds, sc.params, bufs, views).compile()  # noqa: SLF001
    out[batch] = {"kb_per_instance": _kb(compiled, batch),
                  "kb_whole": _kb(compiled, 1),
                  "f64": compiled.as_text().count("f64["),
                  "metrics_digest": _digest(met), "state_digest": _digest(r.last_state)}
    probes[batch] = [r._step, worlds, views, bufs, sc.params]  # noqa: SLF001
  raw = {b: [] for b in batches}
  loads = []
  for rnd in range(rounds + 1):  # round 0: warm-up
    loads.append(os.getloadavg()[0])
    for b, pr in probes.items():
      step, worlds, views, bufs, params = pr
      t0 = time.perf_counter()
      for _ in range(calls):
        bufs, command, _, _ = step(worlds, params, bufs, views)
        np.asarray(command)
      if rnd:
        raw[b].append((time.perf_counter() - t0) / calls * 1e6)
      pr[3] = bufs
  for b in batches:
    out[b].update(us_min=float(np.min(raw[b])), us_median=float(np.median(raw[b])),
                  us_raw=raw[b])
  return {"by_batch": {str(b): v for b, v in out.items()}, "loadavg_1min_before_rounds": loads}


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  p.add_argument("--batch", type=int, default=64, help="batch of the MJX cost model")
  p.add_argument("--steps", type=int, default=20, help="steps of the MJX programs' scan")
  p.add_argument("--c-batch", default="16,32,64")
  p.add_argument("--c-steps", type=int, default=300)
  p.add_argument("--rounds", type=int, default=10)
  p.add_argument("--calls", type=int, default=100)
  p.add_argument("--threads", type=int, default=2)
  p.add_argument("--skip-mjx", action="store_true")
  p.add_argument("--skip-c", action="store_true")
  p.add_argument("--json", type=Path, default=None)
  args = p.parse_args(argv)
  commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True).stdout.strip()
  dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--",
                          "mjx_explorer"], capture_output=True, text=True).stdout.split("\n")
  res = {"commit": commit, "dirty": [x for x in dirty if x.strip()],
         "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
         "uptime_before": subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()}
  if not args.skip_mjx:
    res["mjx"] = mjx_programs(args.batch, args.steps)
    print("MJX:", json.dumps(res["mjx"]), flush=True)
  if not args.skip_c:
    res["c"] = c_steps([int(x) for x in args.c_batch.split(",")], args.c_steps, args.rounds,
                       args.calls, args.threads)
    for b, v in res["c"]["by_batch"].items():
      print(f"C step batch {b}: {v['kb_per_instance']:.1f} KB/inst, min {v['us_min']:.0f} us, "
            f"median {v['us_median']:.0f} us, digests {v['metrics_digest']} {v['state_digest']}")
    print("loads", res["c"]["loadavg_1min_before_rounds"])
  res["uptime_after"] = subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
  if args.json is not None:
    env = bench_report.environment()
    env["cpu"] = bb.cpu_name()
    res["environment"] = env
    res["command"] = "python " + " ".join(shlex.quote(a) for a in [Path(sys.argv[0]).as_posix()]
                                          + (sys.argv[1:] if argv is None else list(argv)))
    args.json.write_text(json.dumps(res, indent=1) + "\n")
    print(f"wrote {args.json}")
  return 0


if __name__ == "__main__":
  sys.exit(main())
