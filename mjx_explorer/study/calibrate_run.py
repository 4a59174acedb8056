"""Running a calibration (``study.calibrate``): history, resume, report, scene preset.

``run`` evaluates the baseline and every round's design, ``batch`` candidates per compiled
batch through one ``Runner``, appending each candidate's row to history.csv as its batch
finishes; a resumed run skips the rows on disk (the manifest calibrate.json must hold the
same config hash). ``report`` and ``best_scene`` read the history alone.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from mjx_explorer import user_input
from mjx_explorer.user_input import UserError
from mjx_explorer.study import calibrate as cal
from mjx_explorer.study import configs as configs_lib
from mjx_explorer.study import files as files_lib
from mjx_explorer.study import integrity
from mjx_explorer.study import results as results_lib
from mjx_explorer.study import scenes as scenes_lib
from mjx_explorer.study import stats

BASELINE = -1
"""Candidate number of the baseline (the base scene, no factor changed), round 0."""


def read_history(path: Path) -> dict[str, np.ndarray] | None:
  if not path.exists() or path.stat().st_size == 0:
    return None
  return results_lib.read_table(path)


def drop_torn_line(path: Path) -> None:
  """A kill or a full disk mid-append leaves a last line without its newline (a row cut
  short, or a number cut to fewer digits): dropped, so its candidates run again."""
  if not path.exists():
    return
  text = path.read_text(encoding="utf-8")
  if text and not text.endswith("\n"):
    results_lib.write_atomic(path, text[:text.rfind("\n") + 1])


def _prepare(config: cal.CalibrateConfig, out: Path) -> None:
  """The manifest: written on the first run; a resume with another config is refused."""
  files_lib.out_folder(out, f"{config.source}: out")
  out.mkdir(parents=True, exist_ok=True)
  man = out / "calibrate.json"
  if man.exists():
    old = json.loads(man.read_text(encoding="utf-8"))
    if old.get("config_hash") != config.hash:
      raise UserError(f"{config.source}: {out}: holds a calibration of another config "
                      f"(hash {str(old.get('config_hash'))[:12]}); use another out folder")
    results_lib.check_inputs(man, old)  # the maze and scene files, the versions (issue 15)
    return
  results_lib.write_atomic(man, json.dumps({"format": "mjx-explorer-calibrate/1",
                                            "config": config.to_dict(),
                                            "config_hash": config.hash,
                                            "inputs": integrity.inputs(config.to_dict())},
                                           indent=1) + "\n")


def _best_u(config: cal.CalibrateConfig, hist, before_round: int) -> np.ndarray | None:
  if hist is None:
    return None
  sel = (hist["round"] < before_round) & (hist["candidate"] != BASELINE)
  if not sel.any():
    return None
  i = np.flatnonzero(sel)[np.argmin(hist["distance"][sel])]
  return np.array([(hist[n][i] - lo) / (hi - lo)
                   for n, lo, hi in zip(config.names, config.lo, config.hi)])


def run(config: cal.CalibrateConfig, out: str | Path | None = None, quiet: bool = True,
        max_batches: int | None = None) -> dict:
  """Runs or resumes the calibration into ``out``; returns the best row and the files."""
  from mjx_explorer.loop import rollout as rollout_lib
  from mjx_explorer.study import instances as instances_lib
  from mjx_explorer.loop import runner as runner_lib
  from mjx_explorer.study import batches as batches_lib
  out = Path(out or config.out)
  _prepare(config, out)
  path = out / "history.csv"
  columns = cal.history_columns(config)
  drop_torn_line(path)
  hist = read_history(path)
  if hist is not None and tuple(hist) != columns:
    raise UserError(f"{path}: columns differ from this config's history")
  done = set() if hist is None else {(int(r), int(c)) for r, c in
                                     zip(hist["round"], hist["candidate"])}
  # sized from the baseline's instances; a floor where a factor sets floor_gap (the
  # baseline holds the peg clear above it, like the nominal scene)
  scene = instances_lib.scene_for([p.instance for p in cal.planned(config, None)],
                                  robot=config.robot, floor="floor_gap" in config.names)
  cfg = rollout_lib.RolloutConfig(scene=scene, duration=config.duration, backend=config.backend)
  per = 3 * config.starts
  runner, batches = None, 0
  log = (lambda *a: None) if quiet else (lambda m: print(m, file=sys.stderr, flush=True))
  for r in range(config.rounds):
    pts = cal.round_points(config, r, _best_u(config, hist, r))
    cands = ([(BASELINE, None)] if r == 0 else []) + [
        (i, cal.values_of(config, u)) for i, u in enumerate(pts)]
    todo = [(i, v) for i, v in cands if (r, i) not in done]
    for g in range(0, len(todo), config.batch):
      if max_batches is not None and batches >= max_batches:
        return finish(config, out, complete=False)
      group = todo[g:g + config.batch]
      plist = [p for j, (_, v) in enumerate(group) for p in cal.planned(config, v, j * per)]
      runner = runner or runner_lib.runner_for(cfg)
      t0 = time.perf_counter()
      (batch, met, _), = batches_lib.run_planned(cfg, plist, config.batch * per, runner=runner,
                                                 source=config.source)
      wall = (time.perf_counter() - t0) / len(group)
      rows = [cal.history_row(config, r, i, v or {}, cal.split_stats(config, met, j * per), wall)
              for j, (i, v) in enumerate(group)]
      text = "".join(results_lib.csv_line([results_lib.fmt(x) for x in row]) for row in rows)
      if not path.exists() or path.stat().st_size == 0:
        text = results_lib.csv_line(columns) + text
      results_lib.append(path, text)
      batches += 1
      for row in rows:
        log(f"round {r} candidate {row[1]}: D = {row[len(config.names) + 2]:.3f}, "
            f"P_all = {row[len(config.names) + 3]:.2f}")
    hist = read_history(path)
  return finish(config, out, complete=True)


def finish(config: cal.CalibrateConfig, out: Path, complete: bool) -> dict:
  """Writes report.md and scene.toml (and ``scene_out``) from the history so far."""
  hist = read_history(out / "history.csv")
  if hist is None:
    return {"complete": complete, "best": None}
  best = int(np.argmin(hist["distance"]))
  text = scene_text(config, hist, best, complete)
  results_lib.write_atomic(out / "scene.toml", text)
  if config.scene_out and complete:
    Path(config.scene_out).parent.mkdir(parents=True, exist_ok=True)
    results_lib.write_atomic(Path(config.scene_out), text)
  results_lib.write_atomic(out / "report.md", report(config, hist, complete))
  return {"complete": complete, "best": {k: hist[k][best] for k in hist}}


def scene_text(config: cal.CalibrateConfig, hist, i: int, complete: bool) -> str:
  """The scene preset of history row ``i``: the base scene with the row's factor values."""
  world = dict(config.scene.world) if config.scene else {}
  params = dict(config.scene.params) if config.scene else {}
  if int(hist["candidate"][i]) != BASELINE:
    for n in config.names:
      (world if n in configs_lib.WORLD_KEYS else params)[n] = float(hist[n][i])
  fit = {"config": config.source, "config_hash": config.hash, "round": int(hist["round"][i]),
         "candidate": int(hist["candidate"][i]), "distance": float(hist["distance"][i]),
         "p_all": float(hist["p_all"][i]), "starts_per_profile": int(config.starts),
         "complete": complete, "backend": config.backend}
  return scenes_lib.to_toml(f"{config.name}", "Fitted by mjx-explorer calibrate to Fig. 6 of "
                            "Kato et al. 2022 (docs/CALIBRATION.md)", world, params, fit)


def p_all_bounds(hist, i: int) -> tuple[float, float]:
  """Product of the three profiles' Wilson 95 % bounds: a conservative range of P_all."""
  lo, hi = 1.0, 1.0
  for p in cal.PROFILES:
    a, b = stats.wilson(int(hist[f"{p}_k"][i]), int(hist[f"{p}_n"][i]))
    lo, hi = lo * a, hi * b
  return lo, hi


def report(config: cal.CalibrateConfig, hist, complete: bool, top: int = 10) -> str:
  f = lambda v, d: "-" if not np.isfinite(v) else f"{v:.{d}f}"
  order = np.argsort(hist["distance"], kind="stable")
  base = np.flatnonzero(hist["candidate"] == BASELINE)
  rows = list(order[:top]) + [b for b in base if b not in order[:top]]
  lines = [f"# Calibration {config.name}{'' if complete else ' (incomplete)'}", "",
           f"{config.source}: maze {config.maze}, robot {config.robot}, {config.starts} starts "
           f"per profile, {len(hist['distance'])} candidates evaluated; distance weights "
           f"{dict(config.weights)}; physics backend {config.backend}. Target: Fig. 6 "
           "(docs/FACTS.md).", "",
           "| round | cand. | " + " | ".join(config.names) + " | D | P_all [bounds] | "
           + " | ".join(f"{p} ok, F_avg, dx_max, CT, ED" for p in cal.PROFILES) + " |",
           "|" + "---|" * (4 + len(config.names) + len(cal.PROFILES))]
  for i in rows:
    lo, hi = p_all_bounds(hist, i)
    cand = "baseline" if hist["candidate"][i] == BASELINE else str(int(hist["candidate"][i]))
    vals = ["-" if cand == "baseline" else f"{hist[n][i]:.4g}" for n in config.names]
    per = [f"{int(hist[f'{p}_k'][i])}/{int(hist[f'{p}_n'][i])}, {f(hist[f'{p}_f_avg'][i], 1)}, "
           f"{f(hist[f'{p}_dx_max'][i], 3)}, {f(hist[f'{p}_ct'][i], 1)}, "
           f"{f(hist[f'{p}_ed'][i], 2)}" for p in cal.PROFILES]
    lines.append(f"| {int(hist['round'][i])} | {cand} | " + " | ".join(vals)
                 + f" | {hist['distance'][i]:.3f} | {hist['p_all'][i]:.2f} [{lo:.2f}, {hi:.2f}] | "
                 + " | ".join(per) + " |")
  lines += ["", "P_all bounds: the product of the three profiles' Wilson 95 % bounds.",
            "Paper (Fig. 6): " + "; ".join(
                f"{p}: CT {v['ct']:g} s, ED {v['ed']:g} m, F_avg {v['f_avg']:g} N, dx_max "
                f"{v['dx_max']:g} m" for p, v in cal.PAPER.items())]
  return "\n".join(lines) + "\n"


def main(args: argparse.Namespace) -> int:
  """``mjx-explorer calibrate CONFIG.toml [--out DIR] [--quiet]``."""
  data = user_input.read_toml(args.config)
  if getattr(args, "scene", None):
    scenes_lib.load(args.scene)  # its errors name the --scene file, not the config's key
    data = {**data, "scene": args.scene}  # --scene replaces the config's base scene
  config = cal.parse(data, args.config)
  try:
    res = run(config, args.out, quiet=args.quiet)
  except KeyboardInterrupt:
    return files_lib.interrupted("finished candidates are in history.csv")
  out = Path(args.out or config.out)
  if not args.quiet:
    print((out / "report.md").read_text(encoding="utf-8"))
  return 0 if res["complete"] else 1
