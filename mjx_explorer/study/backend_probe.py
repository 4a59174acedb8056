"""Where the C backend and MJX part (issue 25): diagnostics of one sweep instance.

``diverge`` (``scripts/backend_diverge.py``):

python scripts/backend_diverge.py examples/backend_equivalence_panda_cpu.toml --index 0

Runs instance ``--index`` of a sweep config on MJX and on the C backend with every step
traced, and prints: the outcome and metrics of each; the first time the tcp positions part
by more than 1e-5, 1e-4, 1e-3 m; and then, along MJX's own trajectory, the one-step physics
of MuJoCo C from MJX's state (qpos, qvel, ctrl, qfrc_applied, the warm start) against MJX's
next state, in free space and in contact: how far each step's qacc and qfrc_constraint
differ, and in which direction (the tcp's sliding direction against the wall).

``--c-iterations N`` / ``--c-ls-iterations N`` / ``--c-tolerance X`` / ``--c-ls-tolerance X``
set the C models' solver options (``backend_c.C_OPTIONS``); ``--mjx-iterations N``
sets both backends' ``SceneConfig.solver_iterations`` and ``ls_iterations``; ``--x64``
runs MJX in float64 (jax_enable_x64). ``--json FILE`` keeps the numbers.

``contacts`` (``scripts/backend_contacts.py``):

python scripts/backend_contacts.py TRACE.npz --wall-geom capsule --json OUT.json

TRACE.npz: an MJX run's per-step states (``scripts/backend_diverge.py --cache``, instance
``--index`` of ``--config``, a scene without clutter slots). Every ``--every``-th state where
MuJoCo C's collision finds a peg contact is run through ``mjx.forward`` (float32, as the
explorer runs) and ``mj_forward`` (float64) on the same instance model with ``--wall-geom``
walls; a state is mismatched where the arm's qacc differs by more than 0.1 rad/s^2. Prints and
writes: the fraction mismatched, in how many of them only C (or only MJX) has a constraint
force on the arm, and up to 4 mismatched states' contacts (distance, position, normal) on both.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import os
import time
from typing import Sequence

import jax
import mujoco
import numpy as np
from mujoco import mjx

from mjx_explorer import compat
from mjx_explorer.loop import backend_c, rollout, runner
from mjx_explorer.study import batches, configs, entry, sweep
from mjx_explorer.world import scene as scene_lib

# ----------------------------------------------------------------------------- diverge


def diverge_parser(prog: str = "backend_diverge.py") -> entry.Parser:
  """The flags of ``scripts/backend_diverge.py``."""
  p = entry.parser(prog, "Where do the C backend and MJX part? One sweep instance on both, "
                         "side by side (issue 25).")
  p.add_argument("config")
  p.add_argument("--index", type=int, default=0)
  p.add_argument("--duration", type=float, default=None)
  p.add_argument("--x64", action="store_true")
  p.add_argument("--clutter-slots", type=int, default=None,
                 help="the scene's clutter slots (default: the sweep's; 0 for an instance "
                      "without clutter: no parked screws in the solver)")
  p.add_argument("--mjx-iterations", type=int, default=None)
  p.add_argument("--c-iterations", type=int, default=None)
  p.add_argument("--c-ls-iterations", type=int, default=None)
  p.add_argument("--c-tolerance", type=float, default=None)
  p.add_argument("--c-ls-tolerance", type=float, default=None)
  p.add_argument("--skip", default="", help="comma list of parts to skip: mjx,c,onestep")
  p.add_argument("--json", default=None)
  p.add_argument("--mjx-onestep", type=int, default=0,
                 help="also MJX's own one step (mjx.forward) from N of its recorded states in "
                      "peg contact, at 4 and 100 iterations, against C's (with --x64: float64)")
  p.add_argument("--cache", default=None, help="keep/reuse MJX's trace in CACHE_mjx.npz")
  p.set_defaults(func=diverge)
  return p



def diverge(args) -> int:
  """One instance of a sweep config on MJX and on C, every step traced (module docstring)."""
  if args.x64:
    jax.config.update("jax_enable_x64", True)
  cfg = configs.load_sweep(args.config)
  planned = sweep.plan(cfg)
  scene = sweep.scene_config(cfg, planned)
  if args.clutter_slots is not None:
    scene = dataclasses.replace(scene, n_clutter=args.clutter_slots)
  if args.mjx_iterations:
    scene = dataclasses.replace(scene, solver_iterations=args.mjx_iterations,
                                ls_iterations=args.mjx_iterations)
  copt = {k: v for k, v in (("iterations", args.c_iterations),
                            ("ls_iterations", args.c_ls_iterations),
                            ("tolerance", args.c_tolerance),
                            ("ls_tolerance", args.c_ls_tolerance)) if v is not None}
  b = batches.make(scene, [planned[args.index]])
  duration = args.duration or cfg.duration
  rcfg = rollout.RolloutConfig(scene=scene, duration=duration, trace_every=1, block=100)
  skip = set(args.skip.split(","))
  out = {"instance": str(planned[args.index].instance), "copt": copt, "x64": args.x64,
         "mjx_iterations": args.mjx_iterations}
  traces, mets = {}, {}

  def observe(state, row):
    d = state.d
    return {"x": row.x, "f_true": row.f_true, "qpos": d.qpos, "qvel": d.qvel, "ctrl": d.ctrl,
            "qfrc_applied": d.qfrc_applied, "qacc_warmstart": d.qacc_warmstart,
            "qfrc_constraint": d.qfrc_constraint, "qacc": d.qacc, "mode": row.mode}

  cache = args.cache and f"{args.cache}_mjx.npz"
  if cache and os.path.exists(cache):
    z = np.load(cache, allow_pickle=True)
    traces["mjx"] = {k: z[k] for k in z.files if k != "met"}
    mets["mjx"] = z["met"].item()
  elif "mjx" not in skip:
    t0 = time.time()
    r = runner.Runner(rcfg, segment=duration)
    met, tr = r.run(b.worlds, b.params, b.keys, observe=observe)
    mets["mjx"] = met
    traces["mjx"] = jax.tree_util.tree_map(lambda a: np.asarray(a)[:, 0], tr)
    print(f"mjx: {time.time() - t0:.0f} s", flush=True)
    if cache:
      np.savez(cache, met=np.array(met, dtype=object), **traces["mjx"])
  if "c" not in skip:
    t0 = time.time()
    saved = dict(backend_c.C_OPTIONS)
    backend_c.C_OPTIONS.update(copt)
    try:
      r = runner.Runner(dataclasses.replace(rcfg, backend="c"), segment=duration)
      met, tr = r.run(b.worlds, b.params, b.keys)
    finally:
      backend_c.C_OPTIONS.clear()
      backend_c.C_OPTIONS.update(saved)
    mets["c"] = met
    traces["c"] = jax.tree_util.tree_map(lambda a: np.asarray(a)[:, 0], tr)
    print(f"c: {time.time() - t0:.0f} s", flush=True)
  for k, met in mets.items():
    out[f"{k}_metrics"] = {m: np.asarray(v)[0].tolist() for m, v in met.items()}
    print(k, {m: round(float(np.asarray(v)[0]), 4) for m, v in met.items()
              if m in ("outcome", "ct", "ed", "f_avg", "f_peak_true", "dx_max", "duration")})
  if "mjx" in traces and "c" in traces:
    xm, xc = traces["mjx"]["x"], np.asarray(traces["c"].x)
    n = min(len(xm), len(xc))
    dist = np.linalg.norm(xm[:n] - xc[:n], axis=-1)
    fm = np.linalg.norm(traces["mjx"]["f_true"][:n], axis=-1)
    first_contact = int(np.argmax(fm > 0)) if np.any(fm > 0) else None
    out["first_contact_s"] = None if first_contact is None else (first_contact + 1) * rcfg.dt
    out["part"] = {}
    for tol in (1e-6, 1e-5, 1e-4, 1e-3, 1e-2):
      k = int(np.argmax(dist > tol)) if np.any(dist > tol) else None
      out["part"][str(tol)] = None if k is None else (k + 1) * rcfg.dt
    print("first MJX contact at", out["first_contact_s"], "s; parts (tol m -> s):", out["part"])
    out["dist_at"] = {str(t): float(dist[int(t / rcfg.dt) - 1]) for t in (1, 2, 5, 10, 15, 19)
                      if int(t / rcfg.dt) <= n}
    print("tcp distance at t:", out["dist_at"])
  if "mjx" in traces and "onestep" not in skip:
    out["onestep"] = one_step(scene, b, traces["mjx"], copt)
  if "mjx" in traces and args.mjx_onestep:
    out["mjx_onestep"] = mjx_one_step(scene, b, traces["mjx"], args.mjx_onestep)
  if args.json:
    with open(args.json, "w") as f:
      json.dump(out, f, indent=1, default=float)
  return 0


def one_step(scene, b, tr, copt):
  """C's one step from MJX's recorded states against MJX's own step, where the peg touches.

  Row k of the trace is the state after step k (qacc: the one step k computed). From row
  k's qpos, qvel, warm start and row k+1's command, ``mj_forward`` gives C's qacc, to compare
  with row k+1's (MJX's). Both are mapped to the tcp (C's site Jacobian) and split along the
  tcp's planar velocity (the sliding direction: friction shows here) and across it. The
  same for C with a converged solver (iterations 100, ls_iterations 50, tolerance 1e-10).
  """
  models = {"c": copy.copy(backend_c.c_models(scene, b.worlds)[0])}
  conv = copy.copy(models["c"])
  conv.opt.iterations, conv.opt.ls_iterations, conv.opt.tolerance = 100, 50, 1e-10
  models["c_converged"] = conv
  for k, v in copt.items():
    setattr(models["c"].opt, k, v)
  datas = {k: mujoco.MjData(m) for k, m in models.items()}
  m0 = models["c"]
  peg = mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_GEOM, "peg")
  site = mujoco.mj_name2id(m0, mujoco.mjtObj.mjOBJ_SITE, "tcp")
  jac = np.zeros((3, m0.nv))
  steps = len(tr["qpos"]) - 1
  rows = []
  for k in range(0, steps):
    acc = {}
    for name, m in models.items():
      d = datas[name]
      d.qpos[:] = tr["qpos"][k]
      d.qvel[:] = tr["qvel"][k]
      d.qacc_warmstart[:] = tr["qacc_warmstart"][k]
      d.ctrl[:] = tr["ctrl"][k + 1]
      d.qfrc_applied[:] = tr["qfrc_applied"][k + 1]
      mujoco.mj_forward(m, d)
      acc[name] = d.qacc.copy()
    d = datas["c"]
    pegc = [c for c in d.contact[:d.ncon] if peg in (c.geom1, c.geom2)]
    if not pegc:
      continue
    fn = 0.0
    f6 = np.zeros(6)
    for i, c in enumerate(d.contact[:d.ncon]):
      if peg in (c.geom1, c.geom2):
        mujoco.mj_contactForce(m0, d, i, f6)
        fn += f6[0]
    mujoco.mj_jacSite(m0, d, jac, None, site)
    v = jac @ d.qvel
    vh = v[:2] / max(np.linalg.norm(v[:2]), 1e-9)
    nh = np.array([-vh[1], vh[0]])
    a = {name: jac @ q for name, q in acc.items()}
    am = jac @ tr["qacc"][k + 1]
    rows.append((k, len(pegc), fn, np.linalg.norm(v[:2]),
                 (a["c"][:2] - am[:2]) @ vh, (a["c"][:2] - am[:2]) @ nh,
                 (a["c_converged"][:2] - am[:2]) @ vh, (a["c_converged"][:2] - a["c"][:2]) @ vh,
                 np.linalg.norm(a["c"][:2] - am[:2]), np.linalg.norm(am[:2])))
  if not rows:
    return {}
  r = np.array(rows)
  res = {"peg_contact_steps": len(r), "peg_contacts": sorted({int(x) for x in r[:, 1]}),
         "normal_force_median_N": float(np.median(r[:, 2])),
         "tcp_speed_median": float(np.median(r[:, 3]))}
  for j, name in ((4, "c_minus_mjx_along_v"), (5, "c_minus_mjx_across_v"),
                  (6, "cconv_minus_mjx_along_v"), (7, "cconv_minus_c_along_v"),
                  (8, "c_minus_mjx_norm"), (9, "mjx_norm")):
    x = r[:, j]
    res[name] = {"mean": float(np.mean(x)), "median": float(np.median(x)),
                 "p05": float(np.quantile(x, 0.05)), "p95": float(np.quantile(x, 0.95))}
  sliding = r[:, 3] > 1e-3
  res["sliding_steps"] = int(sliding.sum())
  for j, name in ((4, "sliding_c_minus_mjx_along_v"), (6, "sliding_cconv_minus_mjx_along_v"),
                  (7, "sliding_cconv_minus_c_along_v")):
    x = r[sliding, j]
    if len(x):
      res[name] = {"mean": float(np.mean(x)), "median": float(np.median(x)),
                   "p05": float(np.quantile(x, 0.05)), "p95": float(np.quantile(x, 0.95))}
  print("one step from MJX's states, peg in contact (tcp acceleration, m/s^2):")
  for k, v in res.items():
    print(f"  {k}: {v}")
  return res


def mjx_one_step(scene, b, tr, n: int):
  """``mjx.forward`` (float32, or float64 under --x64) from up to ``n`` of MJX's recorded
  states where the peg touches, at the scene's iterations and at 100 (ls 50), against C's
  ``mj_forward`` from the same states: tcp acceleration along the sliding direction."""
  world = jax.tree_util.tree_map(lambda x: np.asarray(x[0]), b.worlds)
  mc = scene_lib.c_model(scene, world)
  peg = mujoco.mj_name2id(mc, mujoco.mjtObj.mjOBJ_GEOM, "peg")
  site = mujoco.mj_name2id(mc, mujoco.mjtObj.mjOBJ_SITE, "tcp")
  d = mujoco.MjData(mc)
  ks, acc_c, jacs, vhs = [], [], [], []
  jac = np.zeros((3, mc.nv))
  for k in range(len(tr["qpos"]) - 1):
    d.qpos[:], d.qvel[:] = tr["qpos"][k], tr["qvel"][k]
    d.qacc_warmstart[:] = tr["qacc_warmstart"][k]
    d.ctrl[:], d.qfrc_applied[:] = tr["ctrl"][k + 1], tr["qfrc_applied"][k + 1]
    mujoco.mj_forward(mc, d)
    if not any(peg in (c.geom1, c.geom2) for c in d.contact[:d.ncon]):
      continue
    mujoco.mj_jacSite(mc, d, jac, None, site)
    v = (jac @ d.qvel)[:2]
    ks.append(k)
    acc_c.append(d.qacc.copy())
    jacs.append(jac[:2].copy())
    vhs.append(v / max(np.linalg.norm(v), 1e-9))
  pick = np.linspace(0, len(ks) - 1, min(n, len(ks))).astype(int)
  ks = [ks[i] for i in pick]
  acc_c = np.array([acc_c[i] for i in pick])
  jacs, vhs = np.array([jacs[i] for i in pick]), np.array([vhs[i] for i in pick])
  along = lambda q: np.einsum("bi,bij,bj->b", vhs, jacs, q)
  res = {"states": len(ks), "dtype": str(jax.numpy.zeros(1, float).dtype)}
  a_traced = along(np.stack([tr["qacc"][k + 1] for k in ks]))
  a_c = along(acc_c)
  for iters, ls in ((scene.solver_iterations, scene.ls_iterations), (scene.solver_iterations, 50),
                    (100, scene.ls_iterations), (100, 50)):
    mm = copy.copy(mc)
    mm.opt.iterations, mm.opt.ls_iterations = iters, ls
    m = mjx.put_model(mm)
    f = np.float64 if res["dtype"] == "float64" else np.float32
    dd = mjx.make_data(m)
    def fwd(qpos, qvel, ws, ctrl, qa, m=m, dd=dd):
      return mjx.forward(m, dd.replace(qpos=qpos, qvel=qvel, qacc_warmstart=ws, ctrl=ctrl,
                                       qfrc_applied=qa)).qacc
    stack = lambda key, off: np.stack([tr[key][k + off] for k in ks]).astype(f)
    qacc = np.asarray(jax.jit(jax.vmap(fwd))(stack("qpos", 0), stack("qvel", 0),
                                             stack("qacc_warmstart", 0), stack("ctrl", 1),
                                             stack("qfrc_applied", 1)))
    a = along(qacc)
    if os.environ.get("DIVERGE_DEBUG"):
      print(iters, ls, "c", a_c[:4], "mjx", a[:4])
    x = a_c - a
    res[f"c_minus_mjx_it{iters}_ls{ls}"] = {
        "mean": float(np.mean(x)), "median": float(np.median(x)),
        "p05": float(np.quantile(x, 0.05)), "p95": float(np.quantile(x, 0.95)),
        "frac_over_1e-3": float(np.mean(np.abs(x) > 1e-3)),
        "frac_over_1e-2": float(np.mean(np.abs(x) > 1e-2))}
  print(f"mjx.forward from MJX's states in peg contact ({res['dtype']}), tcp acceleration "
        "along the sliding direction, m/s^2:")
  for k, v in res.items():
    print(f"  {k}: {v}")
  return res


# ----------------------------------------------------------------------------- contacts


def contacts_parser(prog: str = "backend_contacts.py") -> entry.Parser:
  """The flags of ``scripts/backend_contacts.py``."""
  p = entry.parser(prog, "Where MJX and MuJoCo C disagree on the peg's contacts, from the "
                         "same states (issue 25).")
  p.add_argument("trace")
  p.add_argument("--config", default="examples/backend_equivalence_panda_cpu.toml")
  p.add_argument("--index", type=int, default=0)
  p.add_argument("--wall-geom", choices=("capsule", "box"), default="capsule")
  p.add_argument("--every", type=int, default=5)
  p.add_argument("--json", default=None)
  p.set_defaults(func=contacts)
  return p


def contacts(args) -> int:
  """MuJoCo C against ``mjx.forward`` on the peg-contact states of a cached MJX trace."""
  cfg = configs.load_sweep(args.config)
  planned = sweep.plan(cfg)
  sc = dataclasses.replace(sweep.scene_config(cfg, planned), n_clutter=0,
                           wall_geom=args.wall_geom)
  b = batches.make(sc, [planned[args.index]])
  world = jax.tree_util.tree_map(lambda x: np.asarray(x[0]), b.worlds)
  mc = scene_lib.c_model(sc, world)
  z = np.load(args.trace, allow_pickle=True)
  tr = {k: z[k] for k in z.files if k != "met"}
  peg = mujoco.mj_name2id(mc, mujoco.mjtObj.mjOBJ_GEOM, "peg")
  n = 7
  m = mjx.put_model(mc)
  dd = mjx.make_data(m)
  fwd = jax.jit(jax.vmap(lambda q, v, w, c, a: mjx.forward(
      m, dd.replace(qpos=q, qvel=v, qacc_warmstart=w, ctrl=c, qfrc_applied=a))))
  d = mujoco.MjData(mc)

  def c_forward(k):
    d.qpos[:], d.qvel[:], d.qacc_warmstart[:] = tr["qpos"][k], tr["qvel"][k], tr["qacc_warmstart"][k]
    d.ctrl[:], d.qfrc_applied[:] = tr["ctrl"][k + 1], tr["qfrc_applied"][k + 1]
    mujoco.mj_forward(mc, d)

  ks = []
  for k in range(0, len(tr["qpos"]) - 1, args.every):
    d.qpos[:] = tr["qpos"][k]
    mujoco.mj_kinematics(mc, d)
    mujoco.mj_collision(mc, d)
    if any(peg in (c.geom1, c.geom2) for c in d.contact[:d.ncon]):
      ks.append(k)
  if not ks:
    print(f"{args.trace}: no state with a peg contact (every {args.every}th state)")
    return 0
  st = lambda key, off: np.stack([tr[key][k + off] for k in ks]).astype(np.float32)
  dm = fwd(st("qpos", 0), st("qvel", 0), st("qacc_warmstart", 0), st("ctrl", 1),
           st("qfrc_applied", 1))
  qacc_m, qfrc_m = np.asarray(dm.qacc), np.asarray(dm.qfrc_constraint)
  con = compat.contacts(dm)
  diffs, c_only, m_only, other, dforce, shown = [], 0, 0, 0, [], []
  for j, k in enumerate(ks):
    c_forward(k)
    diff = float(np.abs(d.qacc[:n] - qacc_m[j][:n]).max())
    diffs.append(diff)
    if diff <= 0.1:
      continue
    fc, fm = np.linalg.norm(d.qfrc_constraint[:n]), np.linalg.norm(qfrc_m[j][:n])
    c_only += fc > 0.05 >= fm
    m_only += fm > 0.05 >= fc
    other += not (fc > 0.05 >= fm or fm > 0.05 >= fc)
    dforce.append(fc - fm)
    if len(shown) < 4:
      f6 = np.zeros(6)
      cs = []
      for i, c in enumerate(d.contact[:d.ncon]):
        if peg in (c.geom1, c.geom2):
          mujoco.mj_contactForce(mc, d, i, f6)
          cs.append({"geom": [int(c.geom1), int(c.geom2)], "dist": float(c.dist),
                     "pos": c.pos.round(5).tolist(), "normal": c.frame[:3].round(4).tolist(),
                     "normal_force": float(f6[0])})
      g, dist = np.asarray(con.geom)[j], np.asarray(con.dist)[j]
      ms = [{"geom": g[q].tolist(), "dist": float(dist[q]),
             "pos": np.asarray(con.pos)[j][q].round(5).tolist()}
            for q in range(len(dist)) if peg in g[q] and dist[q] < 0.01 or dist[q] == 1.0 and peg in g[q]
            and any(set(g[q]) == set(x["geom"]) for x in cs)]
      shown.append({"t": k * 1e-3, "dqacc_max": diff, "arm_qfrc_constraint_c": float(fc),
                    "arm_qfrc_constraint_mjx": float(fm), "c_contacts": cs, "mjx_contacts": ms})
  res = {"trace": args.trace, "config": args.config, "index": args.index,
         "wall_geom": args.wall_geom, "every": args.every, "peg_contact_states": len(ks),
         "mismatched": int(np.sum(np.array(diffs) > 0.1)),
         "mismatched_frac": float(np.mean(np.array(diffs) > 0.1)),
         "c_pushes_mjx_not": int(c_only), "mjx_pushes_c_not": int(m_only),
         "both_or_neither": int(other),
         "mean_arm_qfrc_constraint_c_minus_mjx": float(np.mean(dforce)) if dforce else 0.0,
         "examples": shown}
  print(json.dumps(res, indent=1))
  if args.json:
    with open(args.json, "w") as f:
      json.dump(res, f, indent=1)
  return 0


def diverge_main(argv: Sequence[str] | None = None, prog: str = "backend_diverge.py") -> int:
  return entry.main(diverge_parser(prog), argv)


def contacts_main(argv: Sequence[str] | None = None, prog: str = "backend_contacts.py") -> int:
  return entry.main(contacts_parser(prog), argv)
