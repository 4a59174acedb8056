"""One-off (issues 25 and 27, session 12): the C backend, the K = 16 windowed MJX explorer and
the full-scene MJX explorer timed in contact, per segment of a run, on the same instances.

scripts/bench_backend_c.py times every program from the starts, where the pegs touch no
wall, and MJX's contact solver costs the most in contact (docs/BENCHMARKS.md, the settled
benchmark). Here each program runs the benchmark's scene (the Panda, 40 capsule wall
slots, its 8 mazes with perturbed starts, f_abort 1e6) for SETTLE + TIMED s in segments of
0.5 s through its own runner (loop.runner.Runner for MJX, loop.backend_c.Runner for C). The
wall time between segment ends is recorded, and the segments after SETTLE s, when the pegs
press on walls, give the in-contact rate. Free-space segments (the first 0.5 s past the
compile) are reported too. The runs are sequential, so run it on a quiet machine.

  python docs/bench/contact_backends.py --batch 64 --settle 8 --timed 2 --json OUT.json

``--cone elliptic`` (session 14) runs all three under the elliptic friction cone, the cone
under which the C backend's equivalence sweep was run (docs/BENCHMARKS.md); the JSON then
also holds the C backend over the full-scene explorer (``c_over_full_*``).
"""

import argparse
import dataclasses
import datetime
import json
import os
import subprocess
import time

import mjx_explorer  # noqa: F401
import jax
import numpy as np

from mjx_explorer.loop import backend_c
from mjx_explorer.loop import runner as runner_lib
from mjx_explorer.study import benchmark

SEGMENT = 0.5


def timed_run(make_runner, sc, worlds, keys):
  """Wall time of each segment, the C runner's time split at each segment end (or None),
  and the run's metrics."""
  runner = make_runner()
  marks, splits = [], []

  def mark(k):
    marks.append(time.perf_counter())
    t = getattr(runner, "timing", None)
    if t is not None:
      splits.append(dataclasses.asdict(t))

  t0 = time.perf_counter()
  met, _ = runner.run(worlds, sc.params, keys, on_segment=mark)
  return np.diff(np.array([t0] + marks)), splits or None, met


def split_us(splits, first: int) -> dict:
  """us per control step of C physics, the JAX step and the host's copies over the segments
  from ``first`` on (the C runner's ``Timing``, accumulated, differenced)."""
  a, b = splits[first - 1], splits[-1]
  steps = b["steps"] - a["steps"]
  return {k: (b[k] - a[k]) / steps * 1e6 for k in ("physics", "jax", "host")}


def main() -> None:
  ap = argparse.ArgumentParser()
  ap.add_argument("--batch", type=int, default=64)
  ap.add_argument("--settle", type=float, default=8.0)
  ap.add_argument("--timed", type=float, default=2.0)
  ap.add_argument("--threads", type=int, default=0)
  ap.add_argument("--cone", default="pyramidal", choices=("pyramidal", "elliptic"))
  ap.add_argument("--json", required=True)
  a = ap.parse_args()
  duration = a.settle + a.timed
  full = benchmark.Scene("panda", "capsule", benchmark.DEFAULT_MAZES, 500, True, cone=a.cone)
  win = benchmark.Scene("panda", "capsule", benchmark.DEFAULT_MAZES, 500, True, window=16,
                        cone=a.cone)
  worlds, state = full.batch(a.batch)
  keys = state.key
  w_worlds, _ = win.batch(a.batch)
  base = lambda sc: dataclasses.replace(sc.cfg, duration=duration)  # noqa: E731
  nthread = a.threads or os.cpu_count()
  programs = {
      "mjx_full": (lambda: runner_lib.Runner(base(full), segment=SEGMENT), full, worlds),
      "mjx_window16": (lambda: runner_lib.Runner(base(win), segment=SEGMENT), win, w_worlds),
      "c_backend": (lambda: backend_c.Runner(dataclasses.replace(base(full), backend="c"),
                                            segment=SEGMENT, nthread=nthread, timing=True),
                    full, worlds),
  }
  n_settle = int(round(a.settle / SEGMENT))
  out = {"batch": a.batch, "cone": a.cone, "settle_s": a.settle, "timed_s": a.timed, "segment_s": SEGMENT,
         "c_threads": nthread, "rows": {}}
  for name, (make, sc, w) in programs.items():
    seg, splits, met = timed_run(make, sc, w, keys)
    contact = seg[n_settle:]
    steps = int(round(SEGMENT / sc.cfg.dt)) * a.batch
    out["rows"][name] = {
        "segment_s": seg.tolist(),
        "free_env_steps_per_s": steps / float(np.median(seg[1:3])),
        "contact_env_steps_per_s": steps / float(np.median(contact)),
        # lanes that reached the exit within the run (their physics keeps stepping: the
        # batch's cost per segment does not drop)
        "successes": int(np.sum(np.asarray(met["success"]))) if "success" in met else None}
    if splits:
      out["rows"][name]["contact_us_per_step"] = split_us(splits, n_settle)
      out["rows"][name]["free_us_per_step"] = split_us(splits[:3], 1)
    print(name, {k: v for k, v in out["rows"][name].items() if k != "segment_s"}, flush=True)
  r = out["rows"]
  out["c_over_window_contact"] = r["c_backend"]["contact_env_steps_per_s"] / r["mjx_window16"]["contact_env_steps_per_s"]
  out["c_over_window_free"] = r["c_backend"]["free_env_steps_per_s"] / r["mjx_window16"]["free_env_steps_per_s"]
  out["c_over_full_contact"] = r["c_backend"]["contact_env_steps_per_s"] / r["mjx_full"]["contact_env_steps_per_s"]
  out["c_over_full_free"] = r["c_backend"]["free_env_steps_per_s"] / r["mjx_full"]["free_env_steps_per_s"]
  out["commit"] = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                 text=True).stdout.strip()
  out["date"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
  out["load_after"] = os.getloadavg()
  out["jax"] = jax.__version__
  with open(a.json, "w", encoding="utf-8") as f:
    json.dump(out, f, indent=1)
    f.write("\n")
  print({k: v for k, v in out.items() if k != "rows"})


if __name__ == "__main__":
  main()
