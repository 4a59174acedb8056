"""The census driver: runs census cases in batches, and the census, rerun, compare and
reclassify commands (``scripts/census.py`` is their entry point, ``viz/census.py`` their
command line; the cases, classes and tables are ``study/census.py``).

  python scripts/census.py census  --out runs/census           # paper planner, traced
  python scripts/census.py compare --out runs/compare          # paper vs robust, fresh seeds
  python scripts/census.py rerun   --source runs/census --out runs/design
  python scripts/census.py reclassify runs/census

Cases are grouped by the number of wall slots their maze needs (one compiled program per
group, fixed batch size, the last batch padded with repeats: ``batches.run_planned``) and
run with the floating peg on CPU. Each case has its own time
limit (``instances.time_limit``: three times the optimal completion time, at least 30 s); a
group runs to the longest limit in it and an outcome reached after a case's own limit
counts as a timeout. Every failure is classified from its trace (``census.classify``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import jax
import numpy as np

from mjx_explorer.loop import metrics as metrics_lib
from mjx_explorer.loop import rollout as rollout_lib
from mjx_explorer.study import configs as configs_lib
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.study import batches as batches_lib
from mjx_explorer.study.census import (CLASSES, PROFILES, SHIPPED, TRACE_KEYS, Case, brief,
                                       case_key, census_tables, classify, compare_tables, family,
                                       gen_specs, plan_census, sample_cases)
from mjx_explorer.world import maze as maze_lib
from mjx_explorer.world import scene as scene_lib
from mjx_explorer.world import catalog


def wall_slots(spec: str, slots: tuple[int, ...] = ()) -> int:
  """The wall slots of ``spec``'s group: the least of ``slots`` (``--slots``) that holds its
  walls; without one, the maze's own count rounded up to 8."""
  need = catalog.wall_slots([spec])
  return min([s for s in slots if s >= need] or [need])


def slot_list(text: str) -> tuple[int, ...]:
  """``--slots``: comma-separated wall-slot counts, e.g. ``16,32,56``."""
  try:
    return tuple(int(v) for v in text.split(",") if v.strip())
  except ValueError:
    raise argparse.ArgumentTypeError(f"{text!r}: give wall-slot counts, e.g. 16,32,56") from None


def run_cases(cases: list[Case], planner: str = "paper", trace_every: int = 50,
              batch: int = 64, keep_trace=lambda r: r["outcome"] != "success",
              log=print, robot: str = "peg",
              checkpoint=None, backend: str = "mjx",
              slots: tuple[int, ...] = ()) -> tuple[list[dict], dict[int, dict]]:
  """Runs every case; returns (one result dict per case, {case index: trace dict}).

  The trace (numpy, time-major, cut at the case's outcome or limit) is kept for the cases
  where ``keep_trace(result)`` holds. ``planner``: "paper", "robust" or "switch".
  ``backend``: the physics (``configs.BACKENDS``; the CLI's default: ``configs.default_backend``).
  ``slots``: the allowed wall-slot counts (``wall_slots``).
  """
  results: list[dict | None] = [None] * len(cases)
  traces: dict[int, dict] = {}
  groups: dict[tuple[int, int], list[int]] = {}
  for i, c in enumerate(cases):
    groups.setdefault((catalog.clutter_slots([c.maze]), wall_slots(c.maze, slots)), []).append(i)
  # A group's remainder below half a batch rides in the next larger group of the same
  # clutter count (more wall slots than it needs) instead of a mostly padded batch.
  keys_sorted = sorted(groups)
  for a, b in zip(keys_sorted, keys_sorted[1:]):
    if a[0] == b[0] and len(groups[a]) > batch and 0 < len(groups[a]) % batch < batch // 2:
      extra = sorted(groups[a], key=lambda i: cases[i].limit())[-(len(groups[a]) % batch):]
      groups[b] = groups[b] + extra
      groups[a] = [i for i in groups[a] if i not in extra]
    elif a[0] == b[0] and len(groups[a]) < batch // 2:
      groups[b], groups[a] = groups[b] + groups[a], []
  for (n_clutter, n_walls), idx in sorted(groups.items()):
    if not idx:
      continue
    # Variants apart, then by time limit: a batch runs until its slowest case, and the
    # paper's timeouts would hold the robust cases' batches to the limit.
    idx = sorted(idx, key=lambda i: (cases[i].variant, cases[i].limit()))
    duration = max(cases[i].limit() for i in idx)
    duration = math.ceil(duration / (trace_every * 1e-3)) * trace_every * 1e-3
    sc = scene_lib.SceneConfig(robot=robot, n_walls=n_walls, n_clutter=n_clutter)
    cfg = rollout_lib.RolloutConfig(scene=sc, duration=duration, trace_every=trace_every,
                                    planner=planner, backend=backend)
    size, clock = min(batch, len(idx)), [time.time()]

    def done(bt, met, trace, n_walls=n_walls, duration=duration, size=size, clock=clock):
      chunk = [p.index for p in bt.real]
      for b, i in enumerate(chunk):
        res = _result(cases[i], met, b)
        results[i] = res
        if trace is not None and keep_trace(res):
          traces[i] = _trace(trace, b, res["duration"], trace_every * 1e-3)
      log(f"  walls {n_walls:>2} batch {idx.index(chunk[0]) // size + 1}/{-(-len(idx) // size)} "
          f"({len(chunk)} cases, limit {duration:.0f} s): {time.time() - clock[0]:.0f} s, "
          f"{sum(r['outcome'] == 'success' for r in (results[i] for i in chunk))} ok")
      clock[0] = time.time()
      if checkpoint is not None:
        checkpoint(results, traces)

    batches_lib.run_planned(cfg, [cases[i].planned(i) for i in idx], size, on_batch=done)
  return results, traces


def _result(case: Case, met: dict, b: int) -> dict:
  """Scalar metrics of row ``b`` (the case's own time limit applied by ``run_planned``)."""
  out = {k: np.asarray(v)[b].tolist() for k, v in met.items()}
  out["outcome"] = metrics_lib.OUTCOMES[int(out["outcome"])]
  out["limit"] = case.limit()
  geom = catalog.geometry(case.maze)
  out["progress"] = float(maze_lib.progress(geom, np.asarray(out["x_final"])))
  out["length"] = geom.length
  return out


def _trace(trace, b: int, t_end: float, every: float) -> dict:
  n = int(round(t_end / every)) + 1
  pick = lambda a: np.asarray(a)[:n, b]  # noqa: E731
  return {"t": pick(trace.t), "x": pick(trace.x)[:, :2], "x_des": pick(trace.x_des),
          "f_est": pick(trace.f_est), "f_true": pick(trace.f_true),
          "mode": pick(trace.mode).astype(np.int8), "u1": pick(trace.u1)[:, :2]}


# ----------------------------------------------------------------------------- census


def backend_entry(args) -> dict:
  """The results file's ``backend`` key: present where not MJX (absent: MJX, the backend of
  every earlier census; the regression oracle's census.json stays text-identical)."""
  return {} if args.backend == "mjx" else {"backend": args.backend}


def add_backend(p: argparse.ArgumentParser) -> None:
  p.add_argument("--backend", choices=configs_lib.BACKENDS, default=configs_lib.default_backend(),
                 help="physics (default: configs.default_backend(); c = MuJoCo C, experimental)")


def cmd_census(args) -> int:
  out = Path(args.out)
  out.mkdir(parents=True, exist_ok=True)
  cases = plan_census(args.per_shipped, args.n_gen, args.seed)
  print(f"census: {len(cases)} cases ({len(SHIPPED)} shipped x {args.per_shipped} + "
        f"{args.n_gen} generated, x {len(PROFILES)} profiles), paper planner", flush=True)
  t0 = time.time()
  results, traces = run_cases(cases, "paper", args.trace_every, args.batch,
                              log=lambda s: print(s, flush=True), robot=args.robot,
                              backend=args.backend, slots=args.slots)
  rows = []
  for i, (c, r) in enumerate(zip(cases, results)):
    row = {"case": dataclasses.asdict(c), "family": family(c.maze), **brief(r)}
    if r["outcome"] != "success":
      row["class"], row["info"] = classify(c, r, traces[i])
    rows.append(row)
  (out / "census.json").write_text(json.dumps({"rows": rows, "classes": CLASSES,
                                               "seconds": time.time() - t0, "robot": args.robot,
                                               "seed": args.seed, **backend_entry(args)},
                                              indent=1))
  np.savez_compressed(out / "traces.npz", **{f"{i}_{k}": v for i, tr in traces.items()
                                             for k, v in tr.items()})
  print(census_tables(rows))
  print(f"wrote {out / 'census.json'} ({time.time() - t0:.0f} s)")
  return 0


def cmd_reclassify(args) -> int:
  """Re-runs ``classify`` on a saved census or comparison (after changing the classes)."""
  folder = Path(args.folder)
  name = "census.json" if (folder / "census.json").exists() else "compare.json"
  data = json.loads((folder / name).read_text())
  z = np.load(folder / "traces.npz")
  for i, row in enumerate(data["rows"]):
    if row["outcome"] != "success" and f"{i}_x" in z:
      tr = {k: z[f"{i}_{k}"] for k in TRACE_KEYS if f"{i}_{k}" in z}
      row["class"], row["info"] = classify(Case(**row["case"]), row, tr)
  data["classes"] = CLASSES
  (folder / name).write_text(json.dumps(data, indent=1))
  print(census_tables(data["rows"]) if name == "census.json" else compare_tables(data["rows"]))
  return 0


def cmd_rerun(args) -> int:
  """Re-runs saved census cases (its failures and ``--n-success`` of its successes) with the
  planner variant ``--variant``: the design set of the robust rules."""
  src = json.loads((Path(args.source) / "census.json").read_text())["rows"]
  rng = np.random.default_rng(0)
  fails = [i for i, r in enumerate(src) if r["outcome"] != "success"]
  oks = [i for i, r in enumerate(src) if r["outcome"] == "success"]
  pick = fails + sorted(rng.choice(oks, size=min(args.n_success, len(oks)), replace=False).tolist())
  if args.only:
    pick = [int(i) for i in args.only.split(",")]
  cases = [Case(**{**src[i]["case"], "variant": args.variant}) for i in pick]
  print(f"rerun: {len(cases)} census cases with variant {args.variant}", flush=True)
  t0 = time.time()
  results, traces = run_cases(cases, "robust" if args.variant else "paper", args.trace_every,
                              args.batch, log=lambda s: print(s, flush=True),
                              backend=args.backend, slots=args.slots)
  rows = []
  for k, (i, c, r) in enumerate(zip(pick, cases, results)):
    row = {"case": dataclasses.asdict(c), "family": family(c.maze), "census_row": i,
           "census_outcome": src[i]["outcome"], "census_class": src[i].get("class"), **brief(r)}
    if r["outcome"] != "success":
      row["class"], row["info"] = classify(c, r, traces[k])
    rows.append(row)
  out = Path(args.out)
  out.mkdir(parents=True, exist_ok=True)
  (out / "census.json").write_text(json.dumps({"rows": rows, "seconds": time.time() - t0,
                                               **backend_entry(args)},
                                              indent=1))
  np.savez_compressed(out / "traces.npz", **{f"{i}_{k}": v for i, tr in traces.items()
                                             for k, v in tr.items()})
  print(census_tables(rows))
  lines = ["", "| census class (paper) | n | now success | abort | timeout |", "|---|---|---|---|---|"]
  for cls in list(CLASSES) + [None]:
    sel = [r for r in rows if r["census_class"] == cls]
    if sel:
      cnt = {o: sum(r["outcome"] == o for r in sel) for o in metrics_lib.OUTCOMES}
      lines.append(f"| {cls or 'success'} | {len(sel)} | {cnt['success']} | {cnt['error']} | "
                   f"{cnt['timeout']} |")
  both = [(src[r["census_row"]], r) for r in rows
          if r["outcome"] == "success" and r["census_outcome"] == "success"]
  if both:
    fa = np.mean([a["f_avg"] for a, _ in both]), np.mean([b["f_avg"] for _, b in both])
    ct = np.mean([a["ct"] for a, _ in both]), np.mean([b["ct"] for _, b in both])
    lines.append(f"\nboth ok: {len(both)}; F_avg census {fa[0]:.2f} -> {fa[1]:.2f} N; "
                 f"CT {ct[0]:.1f} -> {ct[1]:.1f} s")
  print("\n".join(lines))
  print(f"wrote {out / 'census.json'} ({time.time() - t0:.0f} s)")
  return 0


# ----------------------------------------------------------------------------- compare


def cmd_compare(args) -> int:
  """Paper vs robust on fresh cases, one compiled program (planner="switch")."""
  out = Path(args.out)
  out.mkdir(parents=True, exist_ok=True)
  rng = np.random.default_rng(args.seed)
  base = []
  gens = gen_specs(args.seed, args.n_gen)
  for spec in gens:  # the target: self-tuning (the paper's parameters) on generated mazes
    base += sample_cases(rng, [spec], ("self-tuning",), seed_base=args.seed * 1_000_000 + len(base))
  shipped = list(args.shipped.split(",")) if args.shipped else []
  for spec in shipped:
    for _ in range(args.per_shipped):
      base += sample_cases(rng, [spec], PROFILES, seed_base=args.seed * 1_000_000 + len(base))
  cases = [dataclasses.replace(c, variant=v) for c in base for v in (0, 1)]
  print(f"compare: {len(base)} fresh instances x (paper, robust) = {len(cases)} cases", flush=True)
  t0 = time.time()
  keep = lambda r: r["outcome"] != "success"  # noqa: E731
  # Resume: rows (and failure traces) of an interrupted run of the same command are kept.
  prior: dict[str, tuple[dict, dict | None]] = {}
  if (out / "compare.json").exists():
    old = json.loads((out / "compare.json").read_text())["rows"]
    z = np.load(out / "traces.npz") if (out / "traces.npz").exists() else {}
    for i, row in enumerate(old):
      tr = {k: z[f"{i}_{k}"] for k in TRACE_KEYS if f"{i}_{k}" in z} or None
      prior[case_key(row["case"])] = (row, tr)
  todo = [c for c in cases if case_key(dataclasses.asdict(c)) not in prior]
  print(f"  {len(cases) - len(todo)} cases kept from an earlier run, {len(todo)} to run",
        flush=True)

  def save(results, traces, final=False):
    rows, trs = [], {}
    new = {case_key(dataclasses.asdict(c)): i for i, c in enumerate(todo)}
    for c in cases:
      key = case_key(dataclasses.asdict(c))
      if key in prior:
        row, tr = prior[key]
      else:
        i = new[key]
        r = results[i]
        if r is None:
          continue
        row, tr = {"case": dataclasses.asdict(c), "family": family(c.maze), **brief(r)}, None
        if r["outcome"] != "success":
          tr = traces[i]
          row["class"], row["info"] = classify(c, r, tr)
      if tr is not None:
        trs[len(rows)] = tr
      rows.append(row)
    (out / "compare.json").write_text(json.dumps(
        {"rows": rows, "seconds": time.time() - t0, "robot": args.robot, "seed": args.seed,
         **backend_entry(args),
         "complete": final, "device": str(jax.devices()[0])}, indent=1))
    np.savez_compressed(out / "traces.npz", **{f"{i}_{k}": v for i, tr in trs.items()
                                               for k, v in tr.items()})
    return rows

  results, traces = run_cases(todo, "switch", args.trace_every, args.batch, keep_trace=keep,
                              backend=args.backend, slots=args.slots,
                              log=lambda s: print(s, flush=True), robot=args.robot,
                              checkpoint=save)
  rows = save(results, traces, final=True)
  print(compare_tables(rows))
  print(f"wrote {out / 'compare.json'} ({time.time() - t0:.0f} s)")
  return 0


# ----------------------------------------------------------------------------- flags


def add_commands(sub) -> None:
  """The sub-commands census, rerun, reclassify and compare (flags as they always were)."""
  p = sub.add_parser("census", help="the paper planner on the census cases, traced")
  add_backend(p)
  p.add_argument("--out", default="runs/census")
  p.add_argument("--seed", type=int, default=1)
  p.add_argument("--per-shipped", type=int, default=8)
  p.add_argument("--robot", default="peg", choices=["peg", "panda"])
  p.add_argument("--n-gen", type=int, default=100)
  p.add_argument("--trace-every", type=int, default=50)
  p.add_argument("--batch", type=int, default=64)
  p.set_defaults(func=cmd_census)
  p = sub.add_parser("rerun", help="saved census cases again with another planner variant")
  add_backend(p)
  p.add_argument("--source", default="runs/census")
  p.add_argument("--out", default="runs/design")
  p.add_argument("--variant", type=int, default=1)
  p.add_argument("--n-success", type=int, default=60)
  p.add_argument("--only", help="comma-separated census row indices")
  p.add_argument("--trace-every", type=int, default=50)
  p.add_argument("--batch", type=int, default=64)
  p.set_defaults(func=cmd_rerun)
  p = sub.add_parser("reclassify", help="classify a saved census or comparison again")
  p.add_argument("folder")
  p.set_defaults(func=cmd_reclassify)
  p = sub.add_parser("compare", help="paper vs robust on fresh cases")
  add_backend(p)
  p.add_argument("--out", default="runs/compare")
  p.add_argument("--seed", type=int, default=2024)
  p.add_argument("--n-gen", type=int, default=1000)
  p.add_argument("--shipped", default="maze1,maze2,maze3,maze1_cluttered")
  p.add_argument("--per-shipped", type=int, default=4)
  p.add_argument("--robot", default="peg", choices=["peg", "panda"])
  p.add_argument("--trace-every", type=int, default=50)
  p.add_argument("--batch", type=int, default=64)
  p.set_defaults(func=cmd_compare)


def add_slots(ap: argparse.ArgumentParser) -> None:
  """``--slots`` (before the sub-command): the allowed wall-slot counts of every group."""
  ap.add_argument("--slots", type=slot_list, default=(),
                  help="allowed wall-slot counts, e.g. 16,32,56")
