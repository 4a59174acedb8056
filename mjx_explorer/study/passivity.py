"""The passivity studies of docs/PASSIVITY.md (issue 18): paired tank on/off reruns of a
finished sweep, the tables of a tank sweep, and the lanes of the tank figure.

  python scripts/tank_pairs.py runs/tank_cpu/results.csv [--out pairs.json] [--index I ...]
  python scripts/passivity_tables.py runs/tank_cpu/results.csv [--by-maze]
  python scripts/passivity_figure.py [--duration 60] [--out docs/figures/passivity_maze1.png]

(the figure itself is ``viz/passivity.py``). Every run goes through ``batches.make`` and a
``runner.Runner``, as a sweep's does.
"""

from __future__ import annotations

import csv
import dataclasses
import json
from itertools import groupby
from pathlib import Path

import numpy as np

from mjx_explorer import params as params_lib
from mjx_explorer.user_input import UserError
from mjx_explorer.loop import rollout as rollout_lib
from mjx_explorer.study import batches as batches_lib
from mjx_explorer.study import entry
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.study import replay as replay_lib
from mjx_explorer.study import results as results_lib
from mjx_explorer.loop import runner as runner_lib
from mjx_explorer.study import stats
from mjx_explorer.study import summary

# ----------------------------------------------------------------------------- tank pairs

KEYS = ("outcome", "ct", "f_avg", "f_peak", "e_injected", "nonpassive_share", "limited_share")
"""The metrics a pair compares, sweep against rerun."""


def flipped(rep: replay_lib.Replay, overrides: dict[str, float]) -> instances_lib.Planned:
  """The replayed row's planned instance with ``overrides`` of its ``Params`` (validated)."""
  values = tuple((k, overrides.get(k, v)) for k, v in rep.planned.params)
  params_lib.check_params(params_lib.Params(**dict(values)))
  return dataclasses.replace(rep.planned, params=values)


def pairs(spec: list[str], flag: str = "--set") -> dict[str, float]:
  """``NAME=VALUE`` items as a dict (a malformed one is a user error naming ``flag``)."""
  out = {}
  for s in spec:
    k, eq, v = s.partition("=")
    try:
      out[k.strip()] = float(v)
    except ValueError:
      eq = ""
    if not eq or not k.strip():
      raise UserError(f"{flag}: {s!r}: give NAME=VALUE with a number")
  return out


def tank_pairs(path: Path, select: dict[str, float], overrides: dict[str, float],
               index: list[int] | None = None, out: Path | None = None,
               command_sets: dict[str, float] | None = None) -> dict | None:
  """Reruns the selected rows of the sweep ``path`` with ``overrides``, at the sweep's batch
  width (so the floats are the sweep's), plus unlimited rows as controls in the spare lanes
  when ``command_sets`` is empty. Writes the report JSON to ``out`` and returns it (None:
  nothing to rerun)."""
  res, _ = results_lib.read_results(path)
  rows = res.rows()
  on = [r for r in rows if all(float(r[k]) == v for k, v in select.items())]
  limited = on if command_sets else [r for r in on if float(r["limited_share"]) > 0.0]
  if index:
    limited = [r for r in on if int(r["index"]) in set(index)]
  controls = [] if command_sets else [r for r in on if float(r["limited_share"]) == 0.0]
  reps = [replay_lib.load_replay(f"{path}:{r['index']}") for r in limited]
  if not reps:
    print(f"{len(on)} rows with {select}, none limited: every outcome is the paper's")
    return None
  width = reps[0].config.chunk
  n_ctrl = (-len(reps)) % width
  ctrl = [replay_lib.load_replay(f"{path}:{r['index']}") for r in controls[:n_ctrl]]
  todo = reps + ctrl
  cfg = rollout_lib.RolloutConfig(scene=reps[0].scene, duration=reps[0].config.duration,
                                  planner=reps[0].config.planner)
  runner = runner_lib.runner_for(cfg)
  names = results_lib.metric_columns()
  out_rows = []
  for start in range(0, len(todo), width):
    part = todo[start:start + width]
    batch = batches_lib.make(part[0].scene, [flipped(r, overrides) for r in part], width,
                             part[0].config.source)
    met, _ = runner.run_batch(batch)
    for lane, rep in enumerate(part):
      cells = dict(zip(names, results_lib.metric_cells(met, lane)))
      out_rows.append({"index": rep.index, "maze": rep.row["maze"], "control": rep in ctrl,
                       "variant": rep.row["variant"], "tank_share": rep.row["tank_share"],
                       "sweep": {k: rep.row[k] for k in KEYS},
                       "rerun": {k: cells[k] for k in KEYS},
                       "replay_sweep": summary.replay_command(path, rep.index),
                       "replay_rerun": " ".join(
                           ["python scripts/tank_pairs.py", str(path), "--index", str(rep.index)]
                           + [f"--select {k}={v:g}" for k, v in select.items()]
                           + [f"--set {k}={v:g}" for k, v in (command_sets or {}).items()])})
  bad_ctrl = [r["index"] for r in out_rows if r["control"] and any(
      r["rerun"][k] != r["sweep"][k] for k in KEYS if k != "limited_share")]
  changed = [r for r in out_rows if not r["control"]
             and r["rerun"]["outcome"] != r["sweep"]["outcome"]]
  report = {"results": str(path), "select": select, "overrides": overrides,
            "selected_rows": len(on), "rerun": len(reps),
            "controls": len(ctrl), "controls_differing": bad_ctrl,
            "outcome_changed": len(changed), "pairs": out_rows}
  target = out or path.parent / "tank_pairs.json"
  target.write_text(json.dumps(summary.jsonable(report), indent=1) + "\n")
  print(f"{len(on)} rows with {select}, {len(reps)} rerun with {overrides}; controls "
        f"{len(ctrl)}, differing {bad_ctrl or 'none'}; outcome changed in {len(changed)}:")
  for r in changed:
    print(f"  {r['index']} {r['maze']} variant {r['variant']} share {r['tank_share']}: sweep "
          f"{r['sweep']['outcome']}, rerun {r['rerun']['outcome']} | {r['replay_sweep']} | "
          f"{r['replay_rerun']}")
  print(f"-> {target}")
  return report


def cmd_tank_pairs(args) -> int:
  sets = pairs(args.set, "--set")
  tank_pairs(Path(args.results), pairs(args.select, "--select") or {"tank": 1.0},
             sets or {"tank": 0.0}, args.index, Path(args.out) if args.out else None, sets)
  return 0


def tank_pairs_parser(prog: str = "tank_pairs.py") -> entry.Parser:
  """The flags of ``scripts/tank_pairs.py``."""
  ap = entry.parser(prog, "Paired tank on/off on a finished sweep (docs/PASSIVITY.md, issue 18).")
  ap.add_argument("results")
  ap.add_argument("--out", default=None, help="pairs JSON (default: beside the results)")
  ap.add_argument("--index", type=int, nargs="*", help="only these rows")
  ap.add_argument("--select", action="append", default=[], metavar="FIELD=VALUE")
  ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
  ap.set_defaults(func=cmd_tank_pairs)
  return ap


# ----------------------------------------------------------------------------- tables

FIELDS = ("profile_k", "tank", "tank_share", "variant")


def key(r: dict, by_maze: bool) -> tuple:
  """A results row's group: (maze or "all", profile, tank, tank_share, variant)."""
  prof = {"1000/1000": "high", "300/300": "low", "1000/300": "self-tuning"}.get(
      f"{float(r['k_max']):g}/{float(r['k_min']):g}", f"k {r['k_max']}/{r['k_min']}")
  maze = ("gen:*" if r["maze"].startswith("gen:") else r["maze"]) if by_maze else "all"
  return (maze, prof, float(r["tank"]), float(r["tank_share"]), float(r["variant"]))


def table(rows: list[dict], by_maze: bool) -> str:
  """One row per group (``key``): success with its Wilson 95 % interval, aborts, timeouts,
  mean F_avg and F_peak (N, estimated), mean injected and asked energy (mJ), share of
  non-passive steps, largest passivity-observer deficit (mJ), share of tank-limited steps."""
  rows = sorted(rows, key=lambda r: key(r, by_maze))
  out = []
  for k, grp in groupby(rows, key=lambda r: key(r, by_maze)):
    g = list(grp)
    n = len(g)
    ok = sum(r["outcome"] == "success" for r in g)
    lo, hi = stats.wilson(ok, n)
    f = lambda c: np.array([float(r[c]) for r in g])  # noqa: E731
    out.append((k[0], k[1], f"{k[2]:g}", f"{k[3]:g}", "paper" if k[4] == 0 else "robust", n,
                f"{ok}/{n} = {ok / n:.2f} [{lo:.2f}, {hi:.2f}]",
                sum(r["outcome"] == "error" for r in g), sum(r["outcome"] == "timeout" for r in g),
                f"{f('f_avg').mean():.2f}", f"{f('f_peak').mean():.1f}",
                f"{1e3 * f('e_injected').mean():.2f}", f"{1e3 * f('e_wanted').mean():.2f}",
                f"{f('nonpassive_share').mean():.2%}", f"{1e3 * f('po_deficit').max():.3f}",
                f"{f('limited_share').mean():.2%}", int((f("limited_share") > 0).sum())))
  head = ("maze", "profile", "tank", "tank_share", "planner", "n", "success [95 % CI]", "aborts",
          "timeouts", "F_avg (N)", "F_peak (N)", "injected (mJ)", "asked (mJ)",
          "non-passive steps", "max deficit (mJ)", "tank-limited steps", "rows limited")
  return "\n".join(summary.markdown_table(head, out))


def read_rows(path: str | Path) -> list[dict]:
  """A results.csv as dicts, read by column name (any version's columns)."""
  try:
    with open(path, newline="", encoding="utf-8") as f:
      rows = list(csv.DictReader(f))
  except OSError as err:
    raise UserError(f"{path}: cannot read ({err.strerror or err})") from None
  need = {"maze", "k_max", "k_min", "tank", "tank_share", "variant", "outcome"}
  missing = sorted(need - set(rows[0])) if rows else []
  if missing:
    raise UserError(f"{path}: {missing[0]}: no such column (a tank sweep's results.csv)")
  return rows


def cmd_tables(args) -> int:
  print(table(read_rows(args.results), args.by_maze))
  return 0


def tables_parser(prog: str = "passivity_tables.py") -> entry.Parser:
  """The flags of ``scripts/passivity_tables.py``."""
  ap = entry.parser(prog, "The tables of docs/PASSIVITY.md from a tank sweep's results.csv.")
  ap.add_argument("results")
  ap.add_argument("--by-maze", action="store_true")
  ap.set_defaults(func=cmd_tables)
  return ap


# ----------------------------------------------------------------------------- figure lanes

STRICT = {"tank": 1.0, "tank_init": 0.0, "tank_min": 0.0, "tank_max": 0.005}
LANES = (("tank 0 (paper; the default tank never limits here)", {}),
         ("tank 1, 5 mJ tank (init 0, refill 0.5 diss)", STRICT),
         ("tank 1, empty tank (tank_max 0)", {**STRICT, "tank_max": 0.0}))
"""The figure's lanes: the paper's unit (tank 0: the tank only observed), a 5 mJ tank that
starts empty and is refilled by half the dissipation, and an empty tank (tank_max 0: K may
only change in ways that inject nothing)."""
EVERY = 10
"""Control steps between traced rows."""
FIGURE_KEYS = ("outcome", "ct", "f_avg", "f_peak", "e_injected", "e_wanted", "e_dissipated",
               "e_port", "nonpassive_share", "po_deficit", "limited_share", "tank_low")


def observe(state, row):
  """The traced row of the figure: tank energy, the energy ledger, done, position, mode."""
  e = state.acc.energy
  return {"t": row.t, "tank": state.energy.tank, "port": e.port, "injected": e.injected,
          "wanted": e.wanted, "dissipated": e.dissipated, "done": state.acc.done,
          "x": row.x[:2], "mode": row.mode}


def tank_lanes(maze: str = "maze1", duration: float = 60.0,
               lanes=LANES) -> tuple[rollout_lib.RolloutConfig, dict, dict]:
  """The floating peg, self-tuning, paper planner, one start of ``maze``, one lane per entry
  of ``lanes`` in one batch, run for the whole ``duration`` (every ``EVERY`` steps traced).
  Returns (config, trace as numpy (T, lanes), {label: metrics})."""
  ps = [params_lib.make("self-tuning", **kw) for _, kw in lanes]
  inst = instances_lib.Instance(maze)
  cfg = rollout_lib.RolloutConfig(scene=instances_lib.scene_for([inst], robot="peg"),
                                  duration=duration, trace_every=EVERY)
  planned = [instances_lib.Planned(j, inst, tuple(params_lib.to_dict(p).items()))
             for j, p in enumerate(ps)]
  batch = batches_lib.make(cfg.scene, planned)
  met, tr = runner_lib.Runner(cfg, segment=duration).run_batch(batch, observe=observe,
                                                               hold=duration)
  tr = {k: np.asarray(v) for k, v in tr.items()}
  rows = {label: {k: np.asarray(met[k])[j].item() for k in FIGURE_KEYS}
          for j, (label, _) in enumerate(lanes)}
  return cfg, tr, rows


def tank_pairs_main(argv=None, prog: str = "tank_pairs.py") -> int:
  return entry.main(tank_pairs_parser(prog), argv)


def tables_main(argv=None, prog: str = "passivity_tables.py") -> int:
  return entry.main(tables_parser(prog), argv)
