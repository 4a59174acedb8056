"""Paired tank on/off on a finished sweep (docs/PASSIVITY.md, issue 18).

A tank = 1 row whose tank never limited K (limited_share 0) ran bitwise the tank = 0
trajectory (the tank selects K_new every step; tests/test_energy.py), so its outcome is the
paper's. Every tank = 1 row that the tank did limit is run again with tank = 0 (the same
instance, seed and other params, at the sweep's batch width, so the floats are the sweep's),
plus unlimited rows as controls in the spare lanes (their metrics must come back equal).
Prints the pairs whose outcome changed, with the commands that replay each side.

With ``--select`` / ``--set`` the rows are the sweep's rows where FIELD = VALUE, run again
with the given overrides (e.g. the tank = 0 rows with a small tank: a paired study of a tank
that the sweep did not run), in the sweep's batch width, no controls.

  python scripts/tank_pairs.py runs/tank_cpu/results.csv [--out pairs.json] [--index I ...]
  python scripts/tank_pairs.py runs/tank_cpu/results.csv --select tank=0 --set tank=1 \
      --set tank_init=0 --set tank_min=0 --set tank_max=0.005 --out strict.json
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import mjx_explorer  # noqa: F401  (sets the XLA CPU flag first)

from mjx_explorer import params
from mjx_explorer.loop import rollout as rollout_lib
from mjx_explorer.study import batches as batches_lib
from mjx_explorer.study import replay as replay_lib
from mjx_explorer.study import results as results_lib
from mjx_explorer.study import runner as runner_lib
from mjx_explorer.study import summary

KEYS = ("outcome", "ct", "f_avg", "f_peak", "e_injected", "nonpassive_share", "limited_share")


def flipped(rep: replay_lib.Replay, overrides: dict[str, float]):
  values = tuple((k, overrides.get(k, v)) for k, v in rep.planned.params)
  params.validate(params.Params(**dict(values)))
  return dataclasses.replace(rep.planned, params=values)


def pairs(spec: list[str]) -> dict[str, float]:
  return {k: float(v) for k, _, v in (s.partition("=") for s in spec)}


def main() -> None:
  ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  ap.add_argument("results")
  ap.add_argument("--out", default=None, help="pairs JSON (default: beside the results)")
  ap.add_argument("--index", type=int, nargs="*", help="only these rows")
  ap.add_argument("--select", action="append", default=[], metavar="FIELD=VALUE")
  ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE")
  args = ap.parse_args()
  path = Path(args.results)
  res, _ = results_lib.read_results(path)
  rows = res.rows()
  select, overrides = pairs(args.select) or {"tank": 1.0}, pairs(args.set) or {"tank": 0.0}
  on = [r for r in rows if all(float(r[k]) == v for k, v in select.items())]
  limited = on if args.set else [r for r in on if float(r["limited_share"]) > 0.0]
  if args.index:
    limited = [r for r in on if int(r["index"]) in set(args.index)]
  controls = [] if args.set else [r for r in on if float(r["limited_share"]) == 0.0]
  reps = [replay_lib.load_replay(f"{path}:{r['index']}") for r in limited]
  if not reps:
    print(f"{len(on)} rows with {select}, none limited: every outcome is the paper's")
    return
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
                           + [f"--set {k}={v:g}" for k, v in pairs(args.set).items()])})
  bad_ctrl = [r["index"] for r in out_rows if r["control"] and any(
      r["rerun"][k] != r["sweep"][k] for k in KEYS if k != "limited_share")]
  changed = [r for r in out_rows if not r["control"]
             and r["rerun"]["outcome"] != r["sweep"]["outcome"]]
  report = {"results": str(path), "select": select, "overrides": overrides,
            "selected_rows": len(on), "rerun": len(reps),
            "controls": len(ctrl), "controls_differing": bad_ctrl,
            "outcome_changed": len(changed), "pairs": out_rows}
  target = Path(args.out) if args.out else path.parent / "tank_pairs.json"
  target.write_text(json.dumps(summary.jsonable(report), indent=1) + "\n")
  print(f"{len(on)} rows with {select}, {len(reps)} rerun with {overrides}; controls "
        f"{len(ctrl)}, differing {bad_ctrl or 'none'}; outcome changed in {len(changed)}:")
  for r in changed:
    print(f"  {r['index']} {r['maze']} variant {r['variant']} share {r['tank_share']}: sweep "
          f"{r['sweep']['outcome']}, rerun {r['rerun']['outcome']} | {r['replay_sweep']} | "
          f"{r['replay_rerun']}")
  print(f"-> {target}")


if __name__ == "__main__":
  main()
