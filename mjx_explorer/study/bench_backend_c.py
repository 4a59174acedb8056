"""The C physics backend beside the MJX explorer, side by side (issue 25).

For each batch size, on the same scene, the same mazes and the same initial states
(``benchmark.Scene``), timed in interleaved rounds (every program sees the same load):

  (a) MJX explorer: ``rollout.advance`` over the whole run (one XLA program, full scene);
  (b) MJX explorer with the wall window (``--window K``, default 16: the K that passes its
      CPU equivalence sweep, docs/BENCHMARKS.md "Wall window"; 0: leave it out);
  (c) C-backend explorer: ``loop/backend_c.Runner`` (MuJoCo C ``mujoco.batch.Batch`` on
      ``--threads`` threads, the JAX controller and planner one jitted call per step);
  (d) bare MuJoCo C: ``Batch.step()`` once per control step with a constant command (the
      gravity compensation), the same batch object as (c): the physics alone;
  (e) with ``--parts P`` (P > 1): the C-backend explorer pipelined in P parts
      (``Runner(parts=P)``: P C batches, the JAX step of one part beside the C step of the
      previous one), its C batches on ``--part-threads`` threads each; its metrics must
      equal (c)'s bit for bit (the script checks it: ``check_parts``).

Per control step of (c) the wall time splits into C physics (``Batch.step``), the JAX step
(dispatch to result) and the host's copies; the JAX step's fixed call cost is measured
beside it as an empty jitted call with the same arguments and outputs. No instance may
finish inside the run (f_abort 1e6, steps << maze length); the script checks it.

``--cone elliptic`` runs every program under the elliptic friction cone (the cone under which
MJX and MuJoCo C simulate the same friction; docs/FIDELITY.md M15).

``--write FILE --label L`` replaces the section ``L / <robot> / C backend`` of FILE and
keeps the rest (``bench_report.write_section``); ``--json`` keeps the raw numbers.

Example (the row of docs/BENCHMARKS.md):
  python scripts/bench_backend_c.py --robot panda --batch 64 --steps 500 --repeats 5 \\
      --write docs/BENCHMARKS.md --label "CPU (2 cores)"
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shlex
import statistics
import sys
import time
from pathlib import Path
from typing import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from mjx_explorer.study import bench_report
from mjx_explorer.study import benchmark
from mjx_explorer.loop import backend_c
from mjx_explorer.loop import rollout
from mjx_explorer.study import summary as summary_lib
from mjx_explorer.world import robot as robot_lib


def cpu_name() -> str:
  """The CPU's model name (/proc/cpuinfo), or the platform's."""
  try:
    with open("/proc/cpuinfo") as f:
      for line in f:
        if line.startswith("model name"):
          return line.split(":", 1)[1].strip()
  except OSError:
    pass
  return bench_report.platform.processor() or bench_report.platform.machine()


def c_config(sc: benchmark.Scene) -> rollout.RolloutConfig:
  """The C backend's rollout config of one timed call of ``sc``: one block of its steps."""
  return dataclasses.replace(sc.cfg, duration=sc.steps * sc.cfg.dt, block=sc.steps,
                             backend="c")


class CExplorer:
  """(c) and (d) on one batch: the C-backend runner, its C batch, the empty-call probe;
  with ``parts`` > 1, (e): the runner pipelined in that many parts, one C batch each."""

  def __init__(self, sc: benchmark.Scene, batch: int, nthread: int, parts: int = 1):
    self.steps = sc.steps
    cfg = c_config(sc)
    self.runner = backend_c.Runner(cfg, segment=cfg.duration, nthread=nthread, timing=True,
                                   parts=parts)
    self.worlds, state = sc.batch(batch)
    self.keys = state.key  # sc.batch's keys: the MJX rows start from the same noise
    self.params = sc.params
    self.n = robot_lib.get(sc.scene.robot).n_dof
    t0 = time.perf_counter()
    self.c_batches = self.runner.batches(self.worlds)
    self.setup_s = time.perf_counter() - t0
    self.c_batch = self.c_batches[0]  # the whole batch with one part: (d) steps it
    self.ctrl0 = [np.array(b.bind("ctrl")) for b in self.c_batches]
    self.qpos0 = [np.array(b.bind("qpos")) for b in self.c_batches]

  def reset(self) -> None:
    """Back to the initial state (outside the timed region)."""
    for b, qpos0, ctrl0 in zip(self.c_batches, self.qpos0, self.ctrl0):
      backend_c.reset_to_start(b, qpos0, ctrl0)

  def explorer(self) -> tuple[float, float, backend_c.Timing, dict]:
    """(c) once: wall s, CPU s, the step's parts, the metrics."""
    self.reset()
    self.runner.timing = backend_c.Timing()
    c0, t0 = time.process_time(), time.perf_counter()
    met, _ = self.runner.run(self.worlds, self.params, self.keys, c_batch=self.c_batches)
    return time.perf_counter() - t0, time.process_time() - c0, self.runner.timing, met

  def bare(self) -> tuple[float, float]:
    """(d) once: ``Batch.step()`` per control step, the constant command."""
    self.reset()
    b = self.c_batch
    c0, t0 = time.process_time(), time.perf_counter()
    for _ in range(self.steps):
      b.step()
    return time.perf_counter() - t0, time.process_time() - c0

  def empty_call_us(self, calls: int = 300) -> float:
    """The fixed cost of one jitted step call: the same arguments (the packed state donated
    and returned, the C views converted) and a command out, nothing computed, us (one part:
    the whole batch)."""
    packer = self.runner._packer  # noqa: SLF001 (built by the first run)
    state = self.runner._init(self.runner.model, self.worlds, self.keys)  # noqa: SLF001
    bufs = packer.pack(state)
    views = {f: self.c_batch.bind(f) for f in backend_c.FIELDS + ("time",)}
    batch, n = self.keys.shape[0], self.n
    empty = jax.jit(lambda w, p, bufs, f: (bufs, jnp.zeros((batch, 2 * n)) + f["qpos"][:, :1]),
                    donate_argnums=2)
    bufs, out = empty(self.worlds, self.params, bufs, views)
    np.asarray(out)
    t0 = time.perf_counter()
    for _ in range(calls):
      bufs, out = empty(self.worlds, self.params, bufs, views)
      np.asarray(out)
    return (time.perf_counter() - t0) / calls * 1e6


def with_walls(sc: benchmark.Scene, n_walls: int) -> benchmark.Scene:
  """``sc`` rebuilt with ``n_walls`` wall slots (the mazes' walls in the first, the rest
  parked): the issue's rows at 160 walls, where the full-scene MJX step pays for every slot
  and MuJoCo C's broad phase does not. ``n_walls`` <= the mazes' own: ``sc`` unchanged."""
  if n_walls <= sc.scene.n_walls:
    return sc
  from mjx_explorer.loop import rollout  # noqa: PLC0415
  from mjx_explorer.world import scene as scene_lib  # noqa: PLC0415
  insts = benchmark.instances(sc.mazes, sc.perturb)
  sc.scene = dataclasses.replace(sc.scene, n_walls=n_walls)
  sc.cfg = dataclasses.replace(sc.cfg, scene=sc.scene)
  sc.model = scene_lib.put_model(sc.scene)
  built = benchmark.distinct(sc.scene, insts, sc.params)
  sc.worlds = built.worlds
  sc.state = jax.jit(lambda m, w, k: rollout.init_batch(sc.cfg, m, w, k))(
      sc.model, built.worlds, built.keys)
  return sc


def make_scene(args, n_walls: int, window: int = 0) -> benchmark.Scene:
  """The benchmark scene of ``args`` (robot, wall geometry, mazes, steps) with ``n_walls``
  wall slots (0: the mazes' own)."""
  sc = benchmark.Scene(args.robot, args.wall_geom, args.mazes, args.steps, False,
                       window=window, cone=args.cone)
  sc.mazes, sc.perturb = args.mazes, False
  return with_walls(sc, n_walls) if not window else sc


def _median_rate(times: Sequence[float], env_steps: int) -> float:
  return env_steps / statistics.median(times)


def _step_us(timing: backend_c.Timing, wall: float) -> dict:
  return {"physics": timing.physics / timing.steps * 1e6, "jax": timing.jax / timing.steps * 1e6,
          "host": timing.host / timing.steps * 1e6,
          "other": (wall - timing.physics - timing.jax - timing.host) / timing.steps * 1e6}


def _same_metrics(a: dict, b: dict) -> bool:
  """Whether two runs' metrics are equal bit for bit (NaN equal to NaN)."""
  return set(a) == set(b) and all(
      np.array_equal(np.asarray(a[k]), np.asarray(b[k]),
                     equal_nan=np.asarray(a[k]).dtype.kind in "fc") for k in a)


def bench_batch(sc: benchmark.Scene, win: benchmark.Scene | None, batch: int, repeats: int,
                nthread: int, parts: int = 1, part_threads: int | None = None) -> dict:
  """(a)-(d) at one batch size, and (e) with ``parts`` > 1, interleaved rounds after one
  warm-up each."""
  from mjx_explorer.study import bench_measure  # noqa: PLC0415
  worlds, state = sc.batch(batch)
  programs = [(benchmark.explorer_program(sc.cfg, sc.steps), (sc.model, worlds, sc.params, state))]
  if win is not None:
    w_worlds, w_state = win.batch(batch)
    programs.append((benchmark.explorer_program(win.cfg, win.steps),
                     (win.model, w_worlds, win.params, w_state)))
  compiled = [bench_measure.compile_program(p, a) for p, a in programs]
  for e in compiled:
    jax.block_until_ready(e["compiled"](*e["args"]))
  c = CExplorer(sc, batch, nthread)
  t0 = time.perf_counter()
  c.explorer()  # warm-up: compiles the step
  c_compile = time.perf_counter() - t0
  c.bare()
  cp = None
  if parts > 1:
    cp = CExplorer(sc, batch, part_threads or nthread, parts=parts)
    cp.explorer()  # warm-up: compiles the part's step
  env_steps = batch * sc.steps
  times = {k: [] for k in ("mjx", "window", "c", "bare_c") + (("c_parts",) if cp else ())}
  cpu = {k: [] for k in times}
  parts_t, met, met_p, p_parts = [], None, None, []
  for _ in range(repeats):
    bench_measure.wait_idle()
    for key, e in zip(("mjx", "window"), compiled):
      c0, t0 = time.process_time(), time.perf_counter()
      out = jax.block_until_ready(e["compiled"](*e["args"]))
      times[key].append(time.perf_counter() - t0)
      cpu[key].append(time.process_time() - c0)
      if key == "mjx":
        check = benchmark.check_explorer(sc, state, out)
    wall, cpu_s, timing, met = c.explorer()
    times["c"].append(wall)
    cpu["c"].append(cpu_s)
    parts_t.append(timing)
    if cp is not None:
      wall, cpu_s, timing, met_p = cp.explorer()
      times["c_parts"].append(wall)
      cpu["c_parts"].append(cpu_s)
      p_parts.append(timing)
    wall, cpu_s = c.bare()
    times["bare_c"].append(wall)
    cpu["bare_c"].append(cpu_s)
  empty_us = c.empty_call_us()
  steps_run = [p.steps for p in parts_t]
  best = min(range(repeats), key=lambda r: times["c"][r])
  p = parts_t[best]
  row = {"robot": sc.scene.robot, "wall_geom": sc.scene.wall_geom, "n_walls": sc.scene.n_walls,
         "batch": batch, "steps": sc.steps, "threads": nthread,
         "window": win.scene.window if win is not None else 0,
         "compile_s": {"mjx": compiled[0]["compile_s"],
                       "window": compiled[1]["compile_s"] if win is not None else None,
                       "c": c_compile},
         "c_setup_s": c.setup_s, "times_s": times, "cpu_s": cpu,
         "rate": {k: (_median_rate(v, env_steps) if v else None) for k, v in times.items()},
         "rate_cpu": {k: (_median_rate(v, env_steps) if v else None) for k, v in cpu.items()},
         "step_us": {**_step_us(p, times["c"][best]), "empty_call": empty_us},
         "check_mjx": check,
         **({} if cp is None else {
             "parts": parts, "part_threads": part_threads or nthread,
             "step_us_parts": _step_us(p_parts[min(range(repeats),
                                                   key=lambda r: times["c_parts"][r])],
                                       min(times["c_parts"])),
             "check_parts": {"identical": _same_metrics(met, met_p),
                             "steps": [t.steps for t in p_parts]}}),
         "check_c": {"steps": steps_run, "done": int(np.sum(met["outcome"] != 2) +
                                                      np.sum(met["duration"] < sc.steps * sc.cfg.dt - 1e-9))}}
  if check["steps_min"] != sc.steps or check["done"] or row["check_c"]["done"] or \
      min(steps_run) != sc.steps:
    print(f"WARNING: not every instance ran every step live: {row['check_mjx']} {row['check_c']}",
          file=sys.stderr)
  if cp is not None and not row["check_parts"]["identical"]:
    print("WARNING: the pipelined run's metrics differ from the whole batch's", file=sys.stderr)
  return row


def table(rows: Sequence[dict]) -> str:
  """The markdown table of the rows and the per-step breakdown of (c) (and of (e), where the
  rows have it)."""
  piped = any("c_parts" in (r["rate"] or {}) for r in rows)
  lines = [
      "| walls | batch | steps | C threads | MJX explorer | MJX explorer, window K "
      "| C-backend explorer | bare MuJoCo C (Batch.step) | C backend / MJX explorer "
      "| C backend / MJX window | C backend / MJX explorer (CPU time) | C backend / bare C |"
      + (" C backend, pipelined parts | pipelined / MJX window | pipelined / C backend |"
         if piped else ""),
      "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
      + ("---:|---:|---:|" if piped else "")]
  for r in rows:
    rt, rc = r["rate"], r["rate_cpu"]
    win = (f"{bench_report.rate(rt['window'])} (K = {r['window']})" if rt["window"] else "-")
    line = (
        f"| {r['n_walls']} {r['wall_geom']} | {r['batch']} | {r['steps']} | {r['threads']} "
        f"| {bench_report.rate(rt['mjx'])} | {win} | {bench_report.rate(rt['c'])} "
        f"| {bench_report.rate(rt['bare_c'])} | {rt['c'] / rt['mjx']:.2f} "
        f"| {'-' if not rt['window'] else format(rt['c'] / rt['window'], '.2f')} "
        f"| {rc['c'] / rc['mjx']:.2f} | {rt['c'] / rt['bare_c']:.2f} |")
    if piped:
      if rt.get("c_parts"):
        same = "" if r["check_parts"]["identical"] else ", metrics DIFFER"
        line += (f" {bench_report.rate(rt['c_parts'])} ({r['parts']} x {r['part_threads']} "
                 f"threads{same}) | "
                 f"{'-' if not rt['window'] else format(rt['c_parts'] / rt['window'], '.2f')} "
                 f"| {rt['c_parts'] / rt['c']:.2f} |")
      else:
        line += " - | - | - |"
    lines.append(line)
  lines += ["", "env-steps/s: median of the timed rounds (wall time). Time per control step "
            "of the C-backend explorer (its fastest round), us, for the whole batch"
            + ("; in the pipelined rows the JAX step is the dispatch plus the wait for the "
               "result that the other part's C step did not hide, and the physics the C "
               "steps of the parts" if piped else "") + ":", "",
            "| walls | batch | C physics (Batch.step) | JAX step (call to result) "
            "| of which the empty call | host copies | loop and checks | total "
            "| per env-step |", "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
  for r in rows:
    breakdown = [(str(r["batch"]), r["step_us"])]
    if "step_us_parts" in r:
      breakdown.append((f"{r['batch']}, pipelined in {r['parts']}", r["step_us_parts"]))
    for label, s in breakdown:
      total = s["physics"] + s["jax"] + s["host"] + s["other"]
      empty = f"{s['empty_call']:.0f}" if "empty_call" in s else "-"
      lines.append(f"| {r['n_walls']} {r['wall_geom']} | {label} | {s['physics']:.0f} "
                   f"| {s['jax']:.0f} | {empty} | {s['host']:.0f} "
                   f"| {s['other']:.0f} | {total:.0f} | {total / r['batch']:.2f} |")
  return "\n".join(lines)


def section_text(args: argparse.Namespace, env: dict, command: str,
                 rows: Sequence[dict]) -> tuple[str, str]:
  """The key and the marked section of ``--write``, from the run's arguments, environment,
  command and rows (also what tests/test_doc_tables.py re-renders from the run's --json:
  mjx_explorer.study.doc_tables, kind "bench-section")."""
  key = f"{args.label} / {args.robot} / C backend"
  setup = (f"CPU: {env['cpu']}, {env['cpu_count']} cores; explorer = self-tuning profile "
           f"(f_abort 1e6), planner 'paper', trace_every 0, {args.steps} control steps per "
           f"timed call; mazes {', '.join(args.mazes)} cycled over the batch; centred "
           f"starts; {args.repeats} interleaved rounds after a warm-up; the C backend "
           "is experimental (its equivalence: the section 'C physics backend')"
           + (f"; every program under the {args.cone} friction cone"
              if args.cone != "pyramidal" else ""))
  return key, bench_report.section(
      key, f"{args.label}: {args.robot}, C physics backend (issue 25)", env, command, setup,
      table(rows))


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
  p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                              formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--robot", choices=("panda", "peg"), default="panda")
  p.add_argument("--batch", type=benchmark._ints, default=[64])  # noqa: SLF001
  p.add_argument("--steps", type=int, default=500)
  p.add_argument("--repeats", type=int, default=5)
  p.add_argument("--wall-geom", default="capsule", choices=("capsule", "box"))
  p.add_argument("--mazes", default=",".join(benchmark.DEFAULT_MAZES))
  p.add_argument("--walls", type=benchmark._ints, default=[0],  # noqa: SLF001
                 help="wall slots of the scene, e.g. 40,160 (0: the mazes' own, 40)")
  p.add_argument("--window", type=int, default=16,
                 help="also time the MJX explorer with this wall window (0: don't)")
  p.add_argument("--cone", default="pyramidal", choices=("pyramidal", "elliptic"),
                 help="the friction cone of every program (MuJoCo's opt.cone)")
  p.add_argument("--threads", type=int, default=0, help="MuJoCo C threads (0: every core)")
  p.add_argument("--parts", type=int, default=1,
                 help="also time the C backend pipelined in this many parts (1: don't)")
  p.add_argument("--part-threads", type=int, default=0,
                 help="MuJoCo C threads of each part's batch (0: --threads)")
  p.add_argument("--wait-idle", type=float, default=0.0,
                 help="before each round wait up to this many s for other load to end")
  p.add_argument("--write", type=Path, default=None)
  p.add_argument("--label", default=None)
  p.add_argument("--json", type=Path, default=None)
  args = p.parse_args(argv)
  if args.write is not None and not args.label:
    p.error("--write needs --label")
  args.mazes = [m for m in args.mazes.split(",") if m]
  args.threads = args.threads or os.cpu_count() or 1
  return args


def main(argv: Sequence[str] | None = None) -> int:
  from mjx_explorer.study import bench_measure  # noqa: PLC0415
  args = parse_args(argv)
  bench_measure.WAIT_IDLE_S = args.wait_idle
  env = bench_report.environment()
  env["cpu"] = cpu_name()
  command = "python " + " ".join(shlex.quote(a) for a in
                                 ([Path(sys.argv[0]).as_posix()] + sys.argv[1:]
                                  if argv is None else ["scripts/bench_backend_c.py", *argv]))
  print(f"# {env['cpu']}, {env['cpu_count']} CPU cores, jax {env['jax']}, mujoco "
        f"{env['mujoco']}; {args.robot}, steps {args.steps}", flush=True)
  rows = []
  for n_walls in args.walls:
    sc = make_scene(args, n_walls)
    # the window's model holds K slots whatever the scene holds: the same at 40 and 160
    win = make_scene(args, n_walls, window=args.window) if args.window else None
    for batch in args.batch:
      r = bench_batch(sc, win, batch, args.repeats, args.threads, args.parts,
                      args.part_threads or None)
      rows.append(r)
      rt = r["rate"]
      print(f"  walls {r['n_walls']}, batch {batch}: MJX {bench_report.rate(rt['mjx'])}, window "
            f"{bench_report.rate(rt['window']) if rt['window'] else '-'}, C backend "
            f"{bench_report.rate(rt['c'])} ({rt['c'] / rt['mjx']:.2f}x MJX), bare C "
            f"{bench_report.rate(rt['bare_c'])}; per step us {r['step_us']}"
            + (f"; pipelined in {args.parts}: {bench_report.rate(rt['c_parts'])}, identical "
               f"{r['check_parts']['identical']}, per step us {r['step_us_parts']}"
               if args.parts > 1 else ""), flush=True)
  body = table(rows)
  print()
  print(body)
  if args.write is not None:
    key, block = section_text(args, env, command, rows)
    bench_report.write_section(args.write, key, block)
    print(f"wrote section '{key}' of {args.write}")
  if args.json is not None:
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(summary_lib.jsonable(
        {"environment": env, "command": command, "rows": rows,
         "busy_before_rounds": bench_report.BUSY_SAMPLES}), indent=1) + "\n")
    print(f"wrote {args.json}")
  return 0


if __name__ == "__main__":
  sys.exit(main())
