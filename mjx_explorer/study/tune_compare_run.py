"""The command line of the estimator comparison (issue 28; ``study/tune_compare.py`` holds
the runs and tables, docs/TUNING.md; ``scripts/tune_compare.py`` is the entry point).

  # CPU scale (docs/tuning/compare_cpu): the peg, 4 training mazes, 3 seeds
  nice -n 10 python scripts/tune_compare.py run examples/tune_compare_cpu.toml \
      --seeds 0 1 2 --budget 24 --out docs/tuning/compare_cpu
  # the tables from the committed raw data
  python scripts/tune_compare.py render docs/tuning/compare_cpu
"""

from __future__ import annotations

import dataclasses
import datetime
import platform
import subprocess
import sys
import time
from pathlib import Path
from typing import Sequence

import jax

from mjx_explorer.user_input import UserError
from mjx_explorer.study import table_inputs
from mjx_explorer.study import entry
from mjx_explorer.study import tune
from mjx_explorer.study import tune_compare as tc


def _commit() -> str:
  try:
    return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True, check=True).stdout.strip()
  except (OSError, subprocess.CalledProcessError):
    return "not recorded"


def _machine() -> str:
  dev = jax.devices()[0]
  cpu = ""
  try:
    cpu = next(l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name"))
  except (OSError, StopIteration):
    pass
  return f"{dev.platform} {getattr(dev, 'device_kind', '')} ({cpu or platform.processor()})".strip()


def _base(args) -> tune.TuneConfig:
  """The config, with ``--n-train`` generated training mazes when given."""
  base = tune.load_config(args.config)
  if getattr(args, "n_train", None):
    base = dataclasses.replace(base, train=dataclasses.replace(base.train, n_generated=args.n_train))
  return base


def read_meta(folder: Path) -> dict:
  """A comparison folder's meta.json (a missing one is a user error naming it)."""
  path = folder / "meta.json"
  if not path.is_file():
    raise UserError(f"{path}: no such file (the folder of a 'run' of this command)")
  return table_inputs.read_json(path)


def cmd_run(args) -> int:
  base = _base(args)
  out = Path(args.out)
  t0 = time.perf_counter()
  meta = {"config": args.config, "n_train": args.n_train, "methods": args.methods, "seeds": args.seeds,
          "budget_episodes_per_instance": args.budget, "quality_pairs": args.quality_pairs,
          "quality_points": args.points,
          "commit": _commit(), "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d"),
          "machine": _machine(), "command": args.command,
          "zeroth_pairs": base.zeroth_pairs, "zeroth_sigma": base.zeroth_sigma,
          "es_sigma": base.sigma, "es_population": 2 * base.population, "gamma": base.gamma,
          "delta": base.delta, "names": list(base.names)}
  tc.write_meta(out, meta)
  # The scene's wall slots span every seed's mazes; with no method (the quality alone) they
  # are the blend's, which has the same mazes as any method of a seed.
  configs = [tc.method_config(base, m, s, args.budget) for s in args.seeds
             for m in (args.methods or ["blend"])]
  n_walls = tc.wall_slots(configs)
  if args.quality_pairs:
    tc.quality(tc.method_config(base, "blend", args.seeds[0], args.budget),
               {k: tc.POINTS[k] for k in tc.POINTS if k in args.points},
               args.quality_pairs, out, n_walls)
    meta["quality_wall_s"] = time.perf_counter() - t0
    tc.write_meta(out, meta)
  if args.methods:
    tc.compare(base, args.methods, args.seeds, args.budget, out)
  meta["wall_s"] = time.perf_counter() - t0
  tc.write_meta(out, meta)
  return 0


def cmd_heldout(args) -> int:
  base = _base(args)
  out = Path(args.out)
  meta = read_meta(out)
  if not meta["methods"]:
    raise UserError(f"{out / 'meta.json'}: methods: none were run (a quality-only folder)")
  configs = [tc.method_config(base, m, s, meta["budget_episodes_per_instance"])
             for s in meta["seeds"] for m in meta["methods"]]
  t0 = time.perf_counter()
  done = tc.heldout_from_runs(base, out, tc.wall_slots(configs))
  meta["heldout_runs"] = done
  meta["heldout_wall_s"] = time.perf_counter() - t0
  meta["heldout_command"] = args.command
  tc.write_meta(out, meta)
  return 0


def cmd_render(args) -> int:
  out = Path(args.folder)
  meta = read_meta(out)
  names = meta["names"]
  if (out / "heldout.csv.gz").exists():
    runs = table_inputs.read_csv(out / "runs.csv.gz")
    held = table_inputs.read_csv(out / "heldout.csv.gz")
    print(tc.compare_table(runs, held), "\n")
    print(tc.tuned_table(held, names), "\n")
  if (out / "quality.csv.gz").exists():
    print(tc.quality_table(table_inputs.read_csv(out / "quality.csv.gz"), names,
                           meta["zeroth_pairs"], args.gammas or [meta["gamma"]], meta["delta"]))
  return 0


def build_parser(prog: str = "tune_compare.py") -> entry.Parser:
  """The flags of ``scripts/tune_compare.py``: run, heldout, render."""
  ap = entry.parser(prog, __doc__)
  sub = entry.subparsers(ap)
  r = sub.add_parser("run")
  r.add_argument("config")
  r.add_argument("--methods", nargs="*", default=list(tc.METHODS[:4]), choices=tc.METHODS)
  r.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
  r.add_argument("--budget", type=int, default=24,
                 help="episodes per training instance per run (a backward pass = 1 episode)")
  r.add_argument("--quality-pairs", type=int, default=16,
                 help="zeroth-order pairs per instance of the reference (0: no quality run)")
  r.add_argument("--n-train", type=int, default=0,
                 help="generated training mazes per seed (0: the config's train.n_generated)")
  r.add_argument("--points", nargs="+", default=list(tc.POINTS), choices=list(tc.POINTS),
                 help="the quality's parameter points (default: all, in this order)")
  r.add_argument("--out", required=True)
  r.set_defaults(func=cmd_run)
  h = sub.add_parser("heldout", help="the held-out evaluation of the runs a cut 'run' finished")
  h.add_argument("config")
  h.add_argument("--n-train", type=int, default=0)
  h.add_argument("--out", required=True)
  h.set_defaults(func=cmd_heldout)
  q = sub.add_parser("render")
  q.add_argument("folder")
  q.add_argument("--gammas", nargs="*", type=float, help="the blend's thresholds to show")
  q.set_defaults(func=cmd_render)
  return ap


def main(argv: Sequence[str] | None = None, prog: str = "tune_compare.py") -> int:
  """Runs a sub-command; the run's meta.json records the command line."""
  argv = list(sys.argv[1:] if argv is None else argv)
  ap = build_parser(prog)
  ap.set_defaults(command=" ".join(["python", "scripts/tune_compare.py", *argv]))
  return entry.main(ap, argv)
