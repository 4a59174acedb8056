"""Throughput of the bare MJX step against the full explorer loop, side by side.

For each wall geometry and batch size, one run measures on the same scene, the same
batch of mazes and the same initial states:

  (a) bare: ``jit(vmap(scan of mjx.step))`` with each instance's maze fields set by
      ``scene.with_world`` inside the vmapped function (as the rollout does) and a
      constant control (the gravity compensation ``ctrl0``): the ratio's denominator;
  (b) explorer: ``rollout.advance`` (sensing, planner FSM, self-tuning impedance,
      torque law, metrics, MJX step) with ``trace_every=0`` and one scan block of the
      measured length, so the ``while_loop`` runs every step.

No instance may finish inside the measured steps: the run is far shorter than any maze
(steps * v_explore << maze length), the time limit is far away and ``f_abort`` is huge;
the script checks that every instance ran every step and none is done.

Reported: compile time (lower + compile, s); steady env-steps/s (median of ``--repeats``
rounds after one warm-up call; bare and explorer are timed in interleaved rounds so
that both see the same background load); the explorer/bare ratio by wall time and by
the process's CPU time (robust on a shared CPU); the XLA buffer sizes of each compiled
program (arguments + outputs + temporaries, MiB) and XLA's cost model of one step
(bytes accessed per instance); on GPU, the process's ``peak_bytes_in_use``.

``--profile`` (or ``--profile-only``) also times explorer variants with stages stubbed
out (``RolloutConfig.stages``, ``loop/stages.py``) and with a shorter planner history,
to show where the explorer's extra time goes; it also counts the full copies of the
position history that the compiled step loop makes. ``--write FILE --label L`` replaces
the sections ``L: <robot>`` (and ``L: <robot>, where the explorer's time goes``) of FILE
and keeps the rest; ``--json`` keeps the raw numbers and ``--from-json`` re-renders them.
Timing and XLA probes: ``bench_measure.py``; tables and sections: ``bench_report.py``.

Examples:
  python scripts/benchmark.py --robot panda --batch 1,16,64 --steps 500 \\
      --wall-geom capsule,box --write docs/BENCHMARKS.md --label "CPU (2 cores)"
  python scripts/benchmark.py --robot peg --batch 1024,4096,16384,32768 --steps 1000 \\
      --wall-geom capsule,box --profile --write docs/BENCHMARKS.md --label "GPU (1x H100)"
  python scripts/benchmark.py --robot peg --profile-only --profile-batch 64 --repeats 7
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import os
import shlex
import sys
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from mjx_explorer.study import bench_c
from mjx_explorer.study import bench_measure
from mjx_explorer.study import bench_report
from mjx_explorer.study import bench_window
from mjx_explorer import compat
from mjx_explorer import params as params_lib
from mjx_explorer.control import controller
from mjx_explorer.control import impedance
from mjx_explorer.loop import rollout
from mjx_explorer.planning import fsm as planner_lib
from mjx_explorer.study import batches as batches_lib
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.study import summary as summary_lib
from mjx_explorer.world import scene as scene_lib
from mjx_explorer.world import catalog

DEFAULT_MAZES = ("maze1", "maze2", "maze3", "l_corner", "gen:0", "gen:1", "gen:2", "gen:3")
"""Shipped and generated mazes without clutter (40 wall slots), cycled over the batch."""



# ----------------------------------------------------------------------------- setup


def instances(mazes: Sequence[str], perturb: bool) -> list[instances_lib.Instance]:
  """One instance per maze; with ``perturb`` a start offset and heading that differ per maze."""
  out = []
  for i, spec in enumerate(mazes):
    lateral = heading = 0.0
    if perturb:
      u = (i % 5) / 2.0 - 1.0  # -1 .. 1
      lateral, heading = 0.006 * u, -6.0 * u
    out.append(instances_lib.Instance(maze=spec, lateral=lateral, heading=heading, seed=i))
  return out


def distinct(scene: scene_lib.SceneConfig, insts: Sequence[instances_lib.Instance],
             params: params_lib.Params) -> batches_lib.Batch:
  """The batch of the distinct instances (``batches.make``, no padding), all under
  ``params``: their worlds and noise keys, built once and tiled over each measured batch."""
  values = tuple(params_lib.to_dict(params).items())
  return batches_lib.make(scene, [instances_lib.Planned(i, inst, values)
                                  for i, inst in enumerate(insts)])


def tile(tree: Any, batch: int) -> Any:
  """Cycles the leading axis of every leaf of ``tree`` to length ``batch``."""
  n = jax.tree_util.tree_leaves(tree)[0].shape[0]
  idx = jnp.arange(batch) % n
  return jax.tree_util.tree_map(lambda x: x[idx], tree)


class Scene:
  """Model, per-maze worlds and initial states of one scene config (built once)."""

  def __init__(self, robot: str, wall_geom: str, mazes: Sequence[str], steps: int,
               perturb: bool, planner: str = "paper", window: int = 0, window_every: int = 20,
               settle: float = 0.0, cone: str = "pyramidal"):
    insts = instances(mazes, perturb)
    self.scene = instances_lib.scene_for(insts, robot=robot, wall_geom=wall_geom,
                                         window=window, window_every=window_every, cone=cone)
    # One block of exactly `steps`: the while_loop runs once; the time limit never fires.
    self.cfg = rollout.RolloutConfig(scene=self.scene, duration=3600.0, trace_every=0,
                                     block=steps, planner=planner)
    self.steps = steps
    self.model = scene_lib.put_model(self.scene)
    self.params = params_lib.make("self-tuning", f_abort=1e6)
    # Worlds and initial states of the distinct instances only (IK runs on the host),
    # tiled over the batch; every instance gets its own noise key.
    built = distinct(self.scene, insts, self.params)
    self.worlds = built.worlds
    self.state = jax.jit(functools.partial(rollout.init_batch, self.cfg))(
        self.model, built.worlds, built.keys)
    self.settle = settle
    if settle > 0:
      self.state = settled(self.cfg, self.model, built.worlds, self.params, self.state, settle)
    self.contacts = active_contacts(self.state)
    self.shortest = min(catalog.geometry(s).length for s in mazes)

  def batch(self, n: int) -> tuple[scene_lib.World, rollout.State]:
    state = tile(self.state, n)
    state = state.replace(key=jax.random.split(jax.random.PRNGKey(1), n))
    return tile(self.worlds, n), state


def settled(cfg: rollout.RolloutConfig, m: mjx.Model, worlds: scene_lib.World,
            params: params_lib.Params, state: rollout.State, seconds: float) -> rollout.State:
  """``state`` explored for ``seconds`` (one untimed block of the explorer): the timed steps
  then start where the pegs press on walls, as in a sweep, instead of from free space. MJX's
  contact solver is a ``while_loop`` that stops at once without an active constraint and,
  vmapped, runs as long as the batch's busiest lane: a contact-free benchmark never pays it."""
  n = max(int(round(seconds / cfg.dt)), 1)
  run = jax.jit(lambda m, w, p, s: rollout.advance(dataclasses.replace(cfg, block=n), m, w, p, s, n))
  return run(m, worlds, params, state).state


def active_contacts(state: rollout.State) -> float:
  """Contacts per instance with a negative distance (penetrating: active in the solver)."""
  return float(np.mean(np.sum(np.asarray(compat.contacts(state.d).dist) < 0, axis=-1)))


def bare_program(steps: int, donate: bool = False) -> Callable:
  """(a): jit(vmap(scan of mjx.step)) with per-instance maze fields, constant ctrl; with
  ``donate`` the data argument donated (compiled for XLA's cost model only, never called)."""

  def run(m: mjx.Model, worlds: scene_lib.World, d: mjx.Data) -> mjx.Data:
    def one(world, d):
      m_i = scene_lib.with_world(m, world)
      d, _ = jax.lax.scan(lambda d, _: (mjx.step(m_i, d), None), d, None, length=steps)
      return d
    return jax.vmap(one)(worlds, d)

  return jax.jit(run, donate_argnums=(2,) if donate else ())


def explorer_program(cfg: rollout.RolloutConfig, steps: int, donate: bool = False) -> Callable:
  """(b): the rollout's jitted ``advance`` over ``steps`` control steps (traced afresh); with
  ``donate`` the state argument donated (for XLA's cost model only, never called)."""

  def run(m, worlds, params, state):
    return rollout.advance(cfg, m, worlds, params, state, steps)

  return jax.jit(run, donate_argnums=(3,) if donate else ())


def donated_costs(programs: Sequence[tuple[str, Callable, tuple]]) -> dict:
  """XLA's cost model of each program compiled with its carried state donated. The timed
  programs are not donated (every round reuses its inputs), so their loop starts with one
  copy of the state, most of it the planner's position history (32 KB per instance), which
  the cost model, counting the loop's body once, adds to the step; a run that donates, or a
  long segment, does not pay it per step. The programs are compiled, never called."""
  return {name: bench_measure.compile_program(prog, args)["xla_cost"] for name, prog, args in programs}


def check_explorer(sc: Scene, state0: rollout.State, result: rollout.Result) -> dict:
  """Steps every instance ran in the call and how many finished (must be all / none)."""
  ran = np.rint((np.asarray(result.state.d.time) - np.asarray(state0.d.time)) / sc.cfg.dt)
  done = int(np.sum(np.asarray(result.state.acc.done)))
  mode_steps = np.asarray(result.state.acc.mode_steps).sum(0)
  return {"steps_min": int(ran.min()), "steps_max": int(ran.max()), "done": done,
          "bounce_steps": int(mode_steps[planner_lib.BOUNCE])}


def bench_one(sc: Scene, batch: int, repeats: int, win: Scene | None = None,
              donated: bool = False) -> dict:
  """Bare and explorer at one batch size, side by side (interleaved timing); with ``win``
  (the same instances in a windowed scene) the windowed explorer in the same rounds."""
  worlds, state = sc.batch(batch)
  programs = [(bare_program(sc.steps), (sc.model, worlds, state.d)),
              (explorer_program(sc.cfg, sc.steps), (sc.model, worlds, sc.params, state))]
  if win is not None:
    w_worlds, w_state = win.batch(batch)
    programs.append((explorer_program(win.cfg, win.steps),
                     (win.model, w_worlds, win.params, w_state)))
  bare, expl, *windowed = bench_measure.measure(programs, batch * sc.steps, repeats)
  del bare["out"]
  if donated:
    entries = {"bare": bare, "explorer": expl, **({"windowed": windowed[0]} if windowed else {})}
    donors = [bare_program(sc.steps, True), explorer_program(sc.cfg, sc.steps, True)] + (
        [explorer_program(win.cfg, win.steps, True)] if win is not None else [])
    costs = donated_costs([(name, prog, args) for name, prog, (_, args)
                           in zip(entries, donors, programs)])
    for name, cost in costs.items():
      entries[name]["xla_cost_donated"] = cost
  check = check_explorer(sc, state, expl.pop("out"))
  if check["steps_min"] != sc.steps or check["done"]:
    print(f"WARNING: explorer did not run {sc.steps} live steps on every instance: {check}",
          file=sys.stderr)
  row = {"robot": sc.scene.robot, "wall_geom": sc.scene.wall_geom,
         "n_walls": sc.scene.n_walls, "batch": batch, "steps": sc.steps,
         "settle_s": sc.settle, "active_contacts": sc.contacts,
         "bare": bare, "explorer": expl,
         "ratio": expl["env_steps_per_s"] / bare["env_steps_per_s"],
         "ratio_cpu_time": expl["env_steps_per_cpu_s"] / bare["env_steps_per_cpu_s"],
         "check": check}
  if win is not None:
    out = windowed[0].pop("out")
    check_w = check_explorer(win, w_state, out)
    check_w["overflow"] = int(np.asarray(out.state.window.overflow).sum())
    if check_w["steps_min"] != sc.steps or check_w["done"] or check_w["overflow"]:
      print(f"WARNING: windowed explorer: {check_w}", file=sys.stderr)
    row.update(windowed=windowed[0], window=win.scene.window,
               window_every=win.scene.window_every, check_window=check_w,
               ratio_window=windowed[0]["env_steps_per_s"] / bare["env_steps_per_s"])
  return row


def sizes(args: argparse.Namespace) -> list[dict]:
  """The cost-versus-maze-size rows: maze 1 cut to ~``--maze-sizes`` walls, full scene and
  windowed, at one batch (``--size-batch``)."""
  import tempfile  # noqa: PLC0415
  out = []
  with tempfile.TemporaryDirectory() as folder:
    for target in args.maze_sizes:
      path, n = bench_window.size_maze(target, Path(folder))
      geom = args.wall_geom[0]
      full = Scene(args.robot, geom, [str(path)], args.steps, False, args.planner, cone=args.cone)
      win = Scene(args.robot, geom, [str(path)], args.steps, False, args.planner,
                  args.window or 8, args.window_every, cone=args.cone)
      r = bench_one(full, args.size_batch, args.repeats, win)
      r.update(maze_walls=n, target_walls=target)
      out.append(r)
      print(f"  size {n:>4} walls, batch {args.size_batch}: bare "
            f"{bench_report.rate(r['bare']['env_steps_per_s'])}, explorer "
            f"{bench_report.rate(r['explorer']['env_steps_per_s'])}, windowed "
            f"{bench_report.rate(r['windowed']['env_steps_per_s'])}, overflow "
            f"{r['check_window']['overflow']}", flush=True)
  return out


# ----------------------------------------------------------------------------- profile


def _no_true_force(m, d, peg_geom):
  """True-force stub: no contact force read (the evaluation-only quantity)."""
  del m, d, peg_geom
  return jnp.zeros(3)


def _no_sensing(s, inp):
  """Sensing stub: the previous estimate (no noise, no pinv(J^T) solve, no low-pass)."""
  del inp
  return s.replace(f_seen=s.f_filt)


def _no_posture(s, inp):
  """Torque law without the null-space posture (no damped pseudo-inverse, no projector)."""
  tcp, n, p = s.tcp, inp.n, inp.params
  f_c = impedance.cartesian_force(s.k, s.damp, s.x_des, tcp.x, s.motion / inp.dt, tcp.v)
  moment = controller.rotational_moment(tcp, inp.world.rot_des, p.k_rot, p.zeta_rot)
  posture = jnp.zeros(n) if inp.spec.has_rotation else None
  return s.replace(f_c=f_c, tau=controller.joint_torque(inp.spec, tcp, f_c, moment, posture,
                                                        s.d.qfrc_bias[:n]))


def _straight_planner(s, inp):
  """Planner stub: Exploration along the current direction, no FSM, no history."""
  pl = s.planner
  return s.replace(planner=pl.replace(
      x_des=pl.x_des + pl.direction * inp.params.v_explore * inp.dt))


def _count_only(s, inp):
  """Metrics stub: the step count (the timeout needs it) and one sum that keeps the true
  contact force alive (else XLA would drop ``true_contact_force`` as dead code)."""
  f_true = inp.stages.true_force(inp.m, s.d, inp.ids.peg_geom)
  acc = s.acc
  return s.replace(f_true=f_true, acc=acc.replace(
      steps=acc.steps + 1, f_true_sum=acc.f_true_sum + f_true[0] + s.f_seen[0]))


STUBS: dict[str, Callable] = {
    "contact": lambda st: dataclasses.replace(st, true_force=_no_true_force),
    "sensing": lambda st: st.swap(sensing=_no_sensing),
    "nullspace": lambda st: st.swap(torque_law=_no_posture),
    "planner": lambda st: st.swap(planning=_straight_planner),
    "metrics": lambda st: st.swap(metrics=_count_only),
}
"""Stubbable parts of the explorer (``loop/stages.py``): name -> ``Stages`` -> ``Stages``."""

VARIANTS: tuple[tuple[str, tuple[str, ...], str, int | None], ...] = (
    ("full explorer", (), "rollout.advance as shipped", None),
    ("- true contact force", ("contact",),
     "physics true_force -> 0 (evaluation-only contact force)", None),
    ("- force sensing", ("sensing",),
     "sensing stage -> previous estimate (no torque noise, no pinv(J^T) solve, no low-pass)",
     None),
    ("- null-space torque", ("nullspace",),
     "torque_law stage without the null-space posture (no damped pseudo-inverse solve, no projector)", None),
    ("- planner FSM", ("planner",),
     "planning stage -> straight Exploration (no FSM, no reads/writes of the history)", None),
    ("planner, 2048-sample history", (),
     "nothing stubbed; the position history cut from 4000 to 2048 samples (>= m = 2000)", 2048),
    ("planner, 64-sample history", (),
     "nothing stubbed; history of 64 samples (a cost probe only: x_{t-m} is then wrong)", 64),
    ("- metrics", ("metrics",), "metrics stage -> step count only (f_true kept alive)", None),
    ("controller only", tuple(STUBS),
     "all stubs above: impedance, torque law, MJX step (4000-sample history carried)", None),
)
"""Profile variants: (label, stubs, what changes, planner history length or None)."""


def stubbed(cfg: rollout.RolloutConfig, names: Sequence[str]) -> rollout.RolloutConfig:
  """``cfg`` with the named stages replaced by their stubs."""
  stages = cfg.stages
  for name in names:
    stages = STUBS[name](stages)
  return dataclasses.replace(cfg, stages=stages)


def profile(sc: Scene, batch: int, repeats: int) -> dict:
  """Explorer variants with parts stubbed, beside the bare step, at one batch size."""
  worlds, state = sc.batch(batch)
  variants = [v for v in VARIANTS
              if not (sc.scene.robot == "peg" and v[1] == ("nullspace",))]  # peg: J = I
  programs = [(bare_program(sc.steps), (sc.model, worlds, state.d))]
  for _, names, _, history in variants:
    s = state
    if history is not None:
      s = s.replace(planner=s.planner.replace(history=s.planner.history[:, :history]))
    programs.append((explorer_program(stubbed(sc.cfg, names), sc.steps),
                     (sc.model, worlds, sc.params, s)))
  results = bench_measure.measure(programs, batch * sc.steps, repeats)
  for r in results:
    del r["out"]
  bare, rows = results[0], []
  for (label, names, what, _), r in zip(variants, results[1:]):
    rows.append({"variant": label, "stubs": list(names), "what": what, **r})
    print(f"  profile {label:<24} {bench_report.rate(r['env_steps_per_s']):>10} env-steps/s "
          f"(compile {r['compile_s']:.1f} s)", flush=True)
  return {"robot": sc.scene.robot, "wall_geom": sc.scene.wall_geom, "batch": batch,
          "steps": sc.steps, "on_gpu": bench_measure.on_gpu(), "bare": bare, "variants": rows}


# ----------------------------------------------------------------------------- main


def _ints(s: str) -> list[int]:
  return [int(v) for v in s.split(",") if v]


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
  p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                              formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--robot", choices=("panda", "peg"), default="panda")
  p.add_argument("--batch", type=_ints, default=None,
                 help="batch sizes, comma-separated (default 1,16,64,256 on CPU, "
                      "1024,4096,16384,32768 on GPU)")
  p.add_argument("--steps", type=int, default=1000, help="control steps per timed call")
  p.add_argument("--repeats", type=int, default=3, help="timed calls (median) after a warm-up")
  p.add_argument("--wall-geom", default="capsule,box",
                 help="wall geometries, comma-separated (capsule, box)")
  p.add_argument("--mazes", default=",".join(DEFAULT_MAZES),
                 help="maze specs cycled over the batch (shipped name, path or gen:<seed>)")
  p.add_argument("--planner", default="paper",
                 help="RolloutConfig.planner of the explorer (paper, robust, ...); the "
                      "profile's planner stub replaces the whole planning stage")
  p.add_argument("--donated-cost", action="store_true",
                 help="also compile each program with its state donated (never run) for XLA's "
                      "cost model without the loop's one-time copy of the state")
  p.add_argument("--cone", default="pyramidal", choices=list(scene_lib.CONES),
                 help="the scenes' friction cone (SceneConfig.cone; docs/FIDELITY.md M15)")
  p.add_argument("--settle", type=float, default=0.0, metavar="S",
                 help="explore S seconds (untimed) before timing, so that the timed steps start "
                      "in contact as a sweep's do (default 0: from the starts, in free space)")
  p.add_argument("--perturb", action="store_true",
                 help="start offsets/headings that differ per maze (default: centred starts)")
  p.add_argument("--profile", action="store_true",
                 help="also time explorer variants with parts stubbed out")
  p.add_argument("--profile-only", action="store_true",
                 help="only the profile (its own section in --write)")
  p.add_argument("--profile-batch", type=int, default=None,
                 help="batch of the profile (default: the largest)")
  p.add_argument("--profile-wall-geom", default=None,
                 help="wall geometry of the profile (default: the first)")
  p.add_argument("--wait-idle", type=float, default=0.0,
                 help="CPU only: before each timed round wait up to this many s for the "
                      "machine's other load to end (0: don't wait)")
  p.add_argument("--write", type=Path, default=None, help="markdown file to update")
  p.add_argument("--label", default=None, help="section label in --write (e.g. 'CPU (2 cores)')")
  p.add_argument("--json", type=Path, default=None, help="write the raw numbers here")
  p.add_argument("--mujoco-c", type=int, default=0,
                 help="also time MuJoCo C (mujoco.rollout) on this many threads (-1: all cores)")
  p.add_argument("--mujoco-c-max-batch", type=int, default=4096,
                 help="time MuJoCo C only at batch sizes up to this")
  p.add_argument("--window", type=int, default=8,
                 help="also time the windowed explorer with this many wall slots (0: don't)")
  p.add_argument("--window-every", type=int, default=20,
                 help="refresh period of the window, control steps")
  p.add_argument("--maze-sizes", type=_ints, default=[],
                 help="cost-versus-maze-size rows: maze 1 cut to about these wall counts "
                      "(e.g. 10,40,160,640), full scene and windowed")
  p.add_argument("--size-batch", type=int, default=64, help="batch of the maze-size rows")
  p.add_argument("--from-json", type=Path, default=None,
                 help="measure nothing: print (and --write) the tables of an earlier --json")
  args = p.parse_args(argv)
  if args.write is not None and not args.label and args.from_json is None:
    p.error("--write needs --label")
  if args.settle < 0:
    p.error(f"--settle: {args.settle:g} s; give seconds >= 0")
  args.wall_geom = [g for g in args.wall_geom.split(",") if g]
  for g in args.wall_geom:
    if g not in ("capsule", "box"):
      p.error(f"--wall-geom: unknown {g!r} (choose capsule, box)")
  args.mazes = [m for m in args.mazes.split(",") if m]
  args.profile = args.profile or args.profile_only
  return args


def main(argv: Sequence[str] | None = None) -> int:
  args = parse_args(argv)
  if args.from_json is not None:
    return bench_report.rerender(args)
  bench_measure.WAIT_IDLE_S = args.wait_idle
  if args.batch is None:
    args.batch = [1024, 4096, 16384, 32768] if bench_measure.on_gpu() else [1, 16, 64, 256]
  env = bench_report.environment()
  command = "python " + " ".join(shlex.quote(a) for a in
                                 ([Path(sys.argv[0]).as_posix()] + sys.argv[1:]
                                  if argv is None else ["scripts/benchmark.py", *argv]))
  print(f"# {env['device_kind']} x{env['n_devices']}, {env['cpu_count']} CPU cores, "
        f"jax {env['jax']}, mujoco {env['mujoco']}; {args.robot}, steps {args.steps}",
        flush=True)
  rows, prof = [], None
  profile_geom = args.profile_wall_geom or args.wall_geom[0]
  for geom in args.wall_geom:
    if args.profile_only and geom != profile_geom:
      continue
    t0 = time.perf_counter()
    sc = Scene(args.robot, geom, args.mazes, args.steps, args.perturb, args.planner,
               settle=args.settle, cone=args.cone)
    win = (Scene(args.robot, geom, args.mazes, args.steps, args.perturb, args.planner,
                 args.window, args.window_every, settle=args.settle, cone=args.cone)
           if args.window else None)
    travel = (args.steps * sc.cfg.dt + args.settle) * float(sc.params.v_explore)
    if travel >= 0.5 * sc.shortest:
      print(f"WARNING: {args.steps} steps travel {travel:.3f} m, close to the shortest maze "
            f"({sc.shortest:.3f} m): instances may finish early", file=sys.stderr)
    print(f"{geom}: scene with {sc.scene.n_walls} wall slots, {len(args.mazes)} mazes "
          f"(setup {time.perf_counter() - t0:.1f} s"
          + (f", settled {args.settle:g} s: {sc.contacts:.2f} active contacts per instance"
             if args.settle else "") + ")", flush=True)
    for batch in ([] if args.profile_only else args.batch):
      r = bench_one(sc, batch, args.repeats, win, donated=args.donated_cost)
      if args.mujoco_c and batch <= args.mujoco_c_max_batch:
        # C's throughput saturates once every thread has a few dozen instances: larger
        # batches would only lengthen the run.
        nthread = os.cpu_count() if args.mujoco_c < 0 else args.mujoco_c
        r["mujoco_c"] = bench_c.mujoco_c(sc, instances(args.mazes, False), batch, args.steps,
                                         args.repeats, nthread)
      rows.append(r)
      print(f"  batch {batch:>6}: bare {bench_report.rate(r['bare']['env_steps_per_s'])} "
            f"(compile {r['bare']['compile_s']:.1f} s), explorer "
            f"{bench_report.rate(r['explorer']['env_steps_per_s'])} (compile "
            f"{r['explorer']['compile_s']:.1f} s), ratio {r['ratio']:.2f}, "
            f"check {r['check']}"
            + (f", MuJoCo C {bench_report.rate(r['mujoco_c']['env_steps_per_s'])}" if "mujoco_c" in r
               else "")
            + (f", windowed {bench_report.rate(r['windowed']['env_steps_per_s'])} "
               f"({r['ratio_window']:.2f} x bare)" if "windowed" in r else ""), flush=True)
    if args.profile and geom == profile_geom:
      pb = args.profile_batch or max(args.batch)
      print(f"  profile at batch {pb}:", flush=True)
      prof = profile(sc, pb, args.repeats)
  size_rows = sizes(args) if args.maze_sizes else []
  bench_report.report(args, env, command, rows, prof, args.write, args.label, size_rows)
  if args.json is not None:
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(summary_lib.jsonable(
        {"environment": env, "command": command, "busy_before_rounds": bench_report.BUSY_SAMPLES, "args": {
            k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
         "rows": rows, "profile": prof, "sizes": size_rows}), indent=1) + "\n")
    print(f"wrote {args.json}")
  return 0


if __name__ == "__main__":
  sys.exit(main())
