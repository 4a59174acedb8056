"""The census command line: the study's commands (``study/census_run.py``) and the two that
draw figures, examples and replay (``scripts/census.py`` is the entry point).

  python scripts/census.py census  --out runs/census           # paper planner, traced
  python scripts/census.py compare --out runs/compare          # paper vs robust, fresh seeds
  python scripts/census.py replay  --case '{"maze": "l_corner", ...}' --png docs/x.png
  python scripts/census.py examples --source runs/census --rows 3,17 --out docs
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Sequence

import numpy as np

from mjx_explorer.user_input import UserError
from mjx_explorer.study import census_run
from mjx_explorer.study import entry
from mjx_explorer.study.census import Case, brief, classify
from mjx_explorer.viz import paper as paper_plots
from mjx_explorer.viz import pyplot as pyplot_lib
from mjx_explorer.world import catalog


def cmd_examples(args) -> int:
  """One replayable example per census class: reruns the chosen census rows with both
  variants (trace every 20 steps), writes docs/census_<class>.png and a JSON of the cases."""
  src = json.loads((Path(args.source) / "census.json").read_text())["rows"]
  picks = [int(i) for i in args.rows.split(",")]
  out = Path(args.out)
  out.mkdir(parents=True, exist_ok=True)
  record = []
  for i in picks:
    row = src[i]
    cases = [Case(**{**row["case"], "variant": v}) for v in (0, 1)]
    results, traces = census_run.run_cases(cases, "switch", 20, batch=2,
                                           keep_trace=lambda r: True, log=lambda s: None,
                                           robot=args.robot, slots=args.slots)
    slug = row["class"].replace("timeout: ", "timeout-").replace("abort: ", "abort-")
    slug = slug.replace(" ", "-")
    png = out / f"census_{slug}.png"
    plot_cases(cases, results, traces, png, title=f"{row['case']['maze']} {row['case']['profile']}")
    example = {"class": row["class"], "census_row": i, "case": row["case"], "png": png.name}
    for c, r, k in zip(cases, results, range(2)):
      name = "paper" if c.variant == 0 else "robust"
      example[name] = {key: brief(r).get(key, r[key]) for key in (
          "outcome", "ct", "duration", "f_avg", "n_bounces", "progress")}
      if r["outcome"] != "success":
        example[name]["class"] = classify(c, r, traces[k])[0]
    record.append(example)
    print(json.dumps(example), flush=True)
  (out / "census_examples.json").write_text(json.dumps(record, indent=1))
  return 0


def case_spec(text: str) -> dict:
  """``--case``: a JSON object of ``Case`` fields (a user error names the flag)."""
  try:
    spec = json.loads(text)
  except ValueError as err:
    raise UserError(f"--case: not JSON ({err})") from None
  known = {f.name for f in dataclasses.fields(Case)}
  if not isinstance(spec, dict) or "maze" not in spec or set(spec) - known:
    raise UserError(f"--case: a JSON object of Case fields with a maze, from {sorted(known)}")
  return spec


def cmd_replay(args) -> int:
  """Runs one case (JSON) with a trace and plots it."""
  spec = case_spec(args.case)
  variants = [0, 1] if args.both else [int(spec.get("variant", 0))]
  cases = [Case(**{**spec, "variant": v}) for v in variants]
  results, traces = census_run.run_cases(cases, "switch", args.trace_every, batch=len(cases),
                                         keep_trace=lambda r: True, log=lambda s: None,
                                         robot=args.robot, slots=args.slots)
  for c, r in zip(cases, results):
    line = {k: r[k] for k in ("outcome", "ct", "duration", "f_avg", "n_bounces", "progress")}
    if r["outcome"] != "success":
      line["class"] = classify(c, r, traces[cases.index(c)])[0]
    print(("paper " if c.variant == 0 else "robust ") + json.dumps(line))
  if args.png:
    plot_cases(cases, results, traces, args.png, args.title)
  return 0


def plot_cases(cases, results, traces, png, title=None) -> None:
  """One figure (``viz.paper.trajectory_figure``) of cases that share a maze."""
  n = max(len(traces[i]["t"]) for i in range(len(cases)))

  def pad(a):
    return np.concatenate([a, np.repeat(a[-1:], n - len(a), axis=0)]) if len(a) < n else a

  class T:  # the trace layout trajectory_figure reads: (T, B, ...)
    pass
  tr = T()
  for k in ("t", "x", "x_des", "f_est", "f_true", "mode"):
    setattr(tr, k, np.stack([pad(traces[i][k]) for i in range(len(cases))], axis=1))
  tr.t = np.broadcast_to(np.arange(n)[:, None] * float(traces[0]["t"][1] - traces[0]["t"][0])
                         + float(traces[0]["t"][0]), (n, len(cases)))
  tr.u1 = np.zeros(tr.x.shape[:2] + (3,))
  if all("u1" in traces[i] for i in range(len(cases))):
    tr.u1[..., :2] = np.stack([pad(traces[i]["u1"]) for i in range(len(cases))], axis=1)
  titles = []
  for c, r in zip(cases, results):
    name = "paper" if c.variant == 0 else "robust"
    titles.append(f"{title or c.maze} {name}: {r['outcome']}")
  fig = paper_plots.trajectory_figure(catalog.geometry(cases[0].maze), tr, titles)
  fig.set_dpi(60)
  fig.savefig(png, dpi=60)
  pyplot_lib.pyplot().close(fig)


def build_parser(prog: str = "census.py") -> entry.Parser:
  ap = entry.parser(prog, __doc__)
  sub = entry.subparsers(ap)
  census_run.add_commands(sub)
  p = sub.add_parser("examples", help="one replayable example per census class, with figures")
  p.add_argument("--source", default="runs/census")
  p.add_argument("--rows", required=True, help="census rows, one per class")
  p.add_argument("--out", default="docs")
  p.add_argument("--robot", default="peg", choices=["peg", "panda"])
  p.set_defaults(func=cmd_examples)
  p = sub.add_parser("replay", help="one case (JSON) with a trace, and its figure")
  p.add_argument("--case", required=True, help="JSON of Case fields")
  p.add_argument("--both", action="store_true", help="paper and robust side by side")
  p.add_argument("--png")
  p.add_argument("--title")
  p.add_argument("--trace-every", type=int, default=20)
  p.add_argument("--robot", default="peg", choices=["peg", "panda"])
  p.set_defaults(func=cmd_replay)
  census_run.add_slots(ap)
  return ap


def main(argv: Sequence[str] | None = None, prog: str = "census.py") -> int:
  return entry.main(build_parser(prog), argv)
