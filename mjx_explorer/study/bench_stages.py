"""Where the explorer's overhead goes: XLA bytes and CPU time per stage of the control step.

One run on one scene and batch (default: Panda, 40 capsule walls, batch 64) compiles:

- whole programs, as scripts/benchmark.py builds them (``jit`` of a scan of ``--steps``
  steps over the batch): the bare MJX step of the full scene; the explorer with every term
  computed (``stages.DEFAULT``, the program before the static switches); the explorer as
  ``loop.runner`` compiles it for the batch's Params (``rollout.for_batch``: the terms at
  their zero default compiled out); the same without the energy ledger (``ledger`` off, a
  caller's choice: the tank is off at the defaults, so the energy stage goes);
- each stage alone (``loop/stages.py``): ``jit(vmap(stage))`` on the Step that the stages
  before it made from the batch's initial state (donated), returning only what the stage
  wrote (bytes: no loop, so no carried copies), and the same stage in a scan of ``--steps`` repeats on
  its own output (CPU time).

Bytes: XLA's cost model of the compiled CPU program (``compiled.cost_analysis()``,
'bytes accessed', loop bodies counted once) divided by the batch: exact and unaffected by
other load. CPU time: process CPU time per env-step, best of ``--repeats`` interleaved
rounds of every program (other load only ever adds time). Stages alone do not add up to the
whole program: XLA fuses across stages in the step, and the whole programs also count the
loop's carried copies.

``--json FILE`` keeps the raw numbers; ``--write DOC`` replaces the section
``bench:stages / <robot>`` of DOC, rendered from the JSON (``--from-json FILE`` re-renders
without measuring; tests/test_bench_stages.py checks docs/BENCHMARKS.md against
docs/bench/cpu_panda_stages.json).

Example (the quiet-machine rerun):
  python scripts/bench_stages.py --robot panda --batch 64 --steps 200 --repeats 7 \\
      --json docs/bench/cpu_panda_stages.json --write docs/BENCHMARKS.md
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path
from typing import Any, Sequence

from mjx_explorer.study import doc_tables

KEY = "stages / {robot}"
"""The section name in the document (prefix ``bench``)."""

WHOLE = (
    ("bare", "bare MJX step (scripts/benchmark.py (a))"),
    ("general", "explorer, every term computed (stages.DEFAULT)"),
    ("shipped", "explorer as the runner compiles it (rollout.for_batch at these Params)"),
    ("lean", "the same without the energy ledger (stages ... .without('ledger'))"),
)


# ----------------------------------------------------------------------------- measuring


def _inputs(cfg, m, world, params, slot):
  from mjx_explorer.loop import stages as stages_lib  # noqa: PLC0415
  from mjx_explorer.world import robot as robot_lib  # noqa: PLC0415
  from mjx_explorer.world import scene as scene_lib  # noqa: PLC0415
  slot, shared = slot
  return stages_lib.Inputs(cfg=cfg, spec=robot_lib.get(cfg.scene.robot),
                           ids=scene_lib.ids(cfg.scene), m=scene_lib.with_world(m, world),
                           world=world, params=params, slot=slot, lockstep=shared)


def _slot(cfg, params, s):
  """(ring-buffer slot, ``stages.Lockstep``) of a batched Step, as ``rollout.advance``
  makes them outside ``vmap``."""
  from mjx_explorer.loop import rollout  # noqa: PLC0415
  planner = s.prev.planner
  return (planner.count[0] % planner.history.shape[1],
          rollout.lockstep(cfg, params, planner))


def stage_inputs(cfg, m, worlds, params, state) -> list:
  """The batched Step before each stage of ``cfg.stages`` (every field filled: the fields
  a later stage makes are taken from a whole step, so each Step has one structure)."""
  import jax  # noqa: PLC0415
  from mjx_explorer.loop import stages as stages_lib  # noqa: PLC0415

  def all_steps(worlds, params, state):
    s = stages_lib.begin(state)
    slot = _slot(cfg, params, s)

    def one(w, s):
      inp = _inputs(cfg, m, w, params, slot)
      out = [s]
      for st in cfg.stages.sequence:
        out.append(st.fn(out[-1], inp))
      return out
    return jax.vmap(one)(worlds, s)

  steps = jax.jit(all_steps)(worlds, params, state)  # one compile: the Step before each stage
  full = steps[-1]
  return [s.replace(**{f: getattr(full, f) for f in _fields(s) if getattr(s, f) is None})
          for s in steps[:-1]]


def _fields(s) -> list[str]:
  import dataclasses  # noqa: PLC0415
  return [f.name for f in dataclasses.fields(s)]


def alone_program(cfg, m, i: int):
  """``jit(vmap(stage i))`` returning only the Step fields the stage wrote, the Step donated
  (so a stage that updates a buffer in place, the planner's history, is counted as in the
  step loop, not as a copy into a fresh output)."""
  import jax  # noqa: PLC0415
  st = cfg.stages.sequence[i]

  def run(worlds, params, s):
    slot = _slot(cfg, params, s)

    def one(w, s):
      out = st.fn(s, _inputs(cfg, m, w, params, slot))
      return {f: getattr(out, f) for f in _fields(out) if getattr(out, f) is not getattr(s, f)}
    return jax.vmap(one)(worlds, s)
  return jax.jit(run, donate_argnums=2)


def looped_program(cfg, m, i: int, steps: int):
  """Stage i in a scan of ``steps`` repeats on its own output (for CPU time)."""
  import jax  # noqa: PLC0415
  st = cfg.stages.sequence[i]

  def run(worlds, params, s):
    def body(s, _):
      slot = _slot(cfg, params, s)
      return jax.vmap(lambda w, s: st.fn(s, _inputs(cfg, m, w, params, slot)))(worlds, s), None
    return jax.lax.scan(body, s, None, length=steps)[0]
  return jax.jit(run)


def measure(args: argparse.Namespace) -> dict:
  import dataclasses  # noqa: PLC0415

  import jax  # noqa: PLC0415

  from mjx_explorer.study import bench_measure  # noqa: PLC0415
  from mjx_explorer.study import bench_report  # noqa: PLC0415
  from mjx_explorer.study import benchmark  # noqa: PLC0415
  from mjx_explorer.loop import rollout  # noqa: PLC0415

  sc = benchmark.Scene(args.robot, args.wall_geom, benchmark.DEFAULT_MAZES, args.steps, False)
  worlds, state = sc.batch(args.batch)
  general = sc.cfg
  shipped = rollout.for_batch(general, sc.params)
  lean = dataclasses.replace(shipped, stages=shipped.stages.without("ledger"))
  cfgs = {"general": general, "shipped": shipped, "lean": lean}
  programs, labels = [(benchmark.bare_program(sc.steps), (sc.model, worlds, state.d))], ["bare"]
  for name in ("general", "shipped", "lean"):
    programs.append((benchmark.explorer_program(cfgs[name], sc.steps),
                     (sc.model, worlds, sc.params, state)))
    labels.append(name)
  alone = []
  for name in ("general", "shipped"):
    cfg = cfgs[name]
    inputs = stage_inputs(cfg, sc.model, worlds, sc.params, state)
    for i, st in enumerate(cfg.stages.sequence):
      compiled = alone_program(cfg, sc.model, i).lower(worlds, sc.params, inputs[i]).compile()
      cost = bench_measure.xla_cost(compiled)
      alone.append({"config": name, "stage": st.name, "xla_cost": cost})
      if (name == "shipped" or args.time_general) and not args.bytes_only:
        programs.append((looped_program(cfg, sc.model, i, sc.steps),
                         (worlds, sc.params, inputs[i])))
        labels.append(f"{name}/{st.name}")
      print(f"  {name:<8} {st.name:<15} {cost.get('bytes accessed', 0) / args.batch / 1e3:8.2f} KB",
            flush=True)
  # The same whole programs with the carried state donated: XLA then runs the loop in the
  # argument buffers, so the entry's copies of the state into the loop drop out of the count.
  donated, f64 = {}, {}
  for label, (prog, pargs) in zip(labels[:4], programs[:4]):
    fn = prog.__wrapped__ if hasattr(prog, "__wrapped__") else None
    if fn is None:
      continue
    compiled = jax.jit(fn, donate_argnums=len(pargs) - 1).lower(*pargs).compile()
    donated[label] = bench_measure.xla_cost(compiled)
    f64[label] = compiled.as_text().count("f64[")  # float64 values in the compiled program
  timed = {}
  if args.bytes_only:  # XLA's cost model only: exact on a busy machine, no timing
    for label, (prog, pargs) in zip(labels, programs):
      timed[label] = {"compile_s": None, "cpu_s": [], "times_s": [],
                      "xla_cost": bench_measure.xla_cost(prog.lower(*pargs).compile())}
  else:
    results = bench_measure.measure(programs, args.batch * sc.steps, args.repeats)
    for label, r in zip(labels, results):
      del r["out"]
      timed[label] = {k: r[k] for k in ("compile_s", "cpu_s", "times_s", "xla_cost")}
  env = bench_report.environment()
  env["load"] = ("not measured (--bytes-only: XLA's cost model, no timing)" if args.bytes_only
                 else bench_report.load_summary(False))
  return {"robot": args.robot, "wall_geom": args.wall_geom, "n_walls": sc.scene.n_walls,
          "batch": args.batch, "steps": sc.steps,
          "repeats": 0 if args.bytes_only else args.repeats,
          "unused": {k: sorted(c.stages.unused) for k, c in cfgs.items()},
          "whole": {k: timed[k] for k, _ in WHOLE}, "whole_donated": donated, "alone": alone,
          "f64_in_hlo": f64,
          "looped": {k: v for k, v in timed.items() if "/" in k},
          "env": env, "command": args.command}


def one_step(args: argparse.Namespace) -> dict:
  """XLA bytes of ONE step, no loop: `jit(vmap(step))` with the state donated (updated in
  place, as inside the loop), for the bare MJX step and the explorer's configs. The whole
  programs above also count what a loop adds once per program or per block (the entry's
  copies of the carried state, the inner scan's start inside ``advance``'s while loop)."""
  import dataclasses  # noqa: PLC0415

  import jax  # noqa: PLC0415
  from mujoco import mjx  # noqa: PLC0415

  from mjx_explorer.study import bench_measure  # noqa: PLC0415
  from mjx_explorer.study import benchmark  # noqa: PLC0415
  from mjx_explorer.loop import rollout  # noqa: PLC0415
  from mjx_explorer.world import scene as scene_lib  # noqa: PLC0415

  sc = benchmark.Scene(args.robot, args.wall_geom, benchmark.DEFAULT_MAZES, args.steps, False)
  worlds, state = sc.batch(args.batch)
  m = sc.model
  general = sc.cfg
  shipped = rollout.for_batch(general, sc.params)
  lean = dataclasses.replace(shipped, stages=shipped.stages.without("ledger"))
  out = {}

  def bare(worlds, d):
    return jax.vmap(lambda w, d: mjx.step(scene_lib.with_world(m, w), d))(worlds, d)
  c = jax.jit(bare, donate_argnums=1).lower(worlds, state.d).compile()
  out["bare"] = bench_measure.xla_cost(c)
  for name, cfg in (("general", general), ("shipped", shipped), ("lean", lean)):
    def step(worlds, params, s, cfg=cfg):
      slot = s.planner.count[0] % s.planner.history.shape[1]
      shared = rollout.lockstep(cfg, params, s.planner)
      return jax.vmap(lambda w, s: rollout.control_step(cfg, m, w, params, s, slot,
                                                        shared)[0])(worlds, s)
    c = jax.jit(step, donate_argnums=2).lower(worlds, sc.params, state).compile()
    out[name] = bench_measure.xla_cost(c)
    print(f"  one step {name:<8} {out[name]['bytes accessed'] / args.batch / 1e3:8.1f} KB "
          f"(bare {out['bare']['bytes accessed'] / args.batch / 1e3:.1f})", flush=True)
  return out


# ----------------------------------------------------------------------------- rendering


def _kb(cost: dict, batch: int) -> float:
  return cost.get("bytes accessed", float("nan")) / batch / 1e3


def _alone_kb(cost: dict, batch: int) -> float:
  """A stage alone: a stage that writes nothing (switched off) compiles to an empty program,
  whose cost analysis has no bytes: 0."""
  return cost.get("bytes accessed", 0.0) / batch / 1e3


def _us(r: dict, batch: int, steps: int) -> float:
  cpu = r.get("cpu_s") or []
  return min(cpu) / (batch * steps) * 1e6 if cpu else float("nan")


def _fmt(x: float, spec: str) -> str:
  return "-" if x != x else format(x, spec)


def render(data: dict) -> str:
  """The section (markers included) of one run's JSON."""
  b, n = data["batch"], data["steps"]
  env = data["env"]
  whole = data["whole"]
  kb = {k: _kb(whole[k]["xla_cost"], b) for k in whole}
  kd = {k: _kb(v, b) for k, v in data.get("whole_donated", {}).items()}
  us = {k: _us(whole[k], b, n) for k in whole}
  prov = (f"CPU scale: {env['cpu_count']} cores ({env['cpu']}, shared with other jobs: "
          f"{env['load']}); {data['robot']}, {data['n_walls']} {data['wall_geom']} walls, "
          f"batch {b}, {n} steps per call, {data['repeats']} interleaved rounds; jax "
          f"{env['jax']}, mujoco-mjx {env['mujoco_mjx']}, XLA_FLAGS `{env['xla_flags'] or '(none)'}`; "
          f"date {env['date']}, code {env['commit']}; command `{data['command']}`; raw data "
          f"docs/bench/cpu_{data['robot']}_stages.json (scripts/bench_stages.py).")
  lines = [f"## Where the explorer's overhead goes: {data['robot']}, per stage (CPU)", ""]
  base = data.get("baseline_whole")
  if base:
    lines += [f"The whole programs as scripts/benchmark.py builds them (a scan of "
              f"{base['steps']} steps; XLA counts the loop body once and the entry's copies "
              f"of the carried state), measured {base['date']} at code {base['commit']} "
              f"(before the stage list; its results are bitwise those of today's general "
              f"path): bare {_kb(base['bare'], b):,.1f} KB / step, explorer "
              f"{_kb(base['explorer'], b):,.1f} KB / step, "
              f"{_kb(base['explorer'], b) / _kb(base['bare'], b):.3f}x bare.", ""]
  if whole:
    lines += ["Whole programs (a scan of the step over the batch, as scripts/benchmark.py "
           "builds them). KB / step: XLA's cost model of the compiled CPU program (bytes "
           "accessed, loop body once, carried copies included) per instance; exact, "
           "load-free. us / step: process CPU time per env-step, best round (noisy on this "
           "shared machine: preliminary). Donated: the same program with the carried state "
           "donated (the loop then runs in the argument's buffers: the entry's copies of the "
           "state drop out of the count).", "",
           "| program | switched off | KB / step | vs bare | KB / step, donated | vs bare "
           "| us / step | vs bare |",
           "|---|---|---:|---:|---:|---:|---:|---:|"]
    for k, what in WHOLE:
      if k not in whole:
        continue
      off = ", ".join(data["unused"].get(k, [])) or ("-" if k == "bare" else "none")
      don = (f"{kd[k]:,.1f} | {kd[k] / kd['bare']:.3f}" if k in kd and "bare" in kd
             else "- | -")
      lines.append(f"| {what} | {off} | {_fmt(kb[k], ',.1f')} "
                   f"| {_fmt(kb[k] / kb['bare'], '.3f')} | {don} | {_fmt(us[k], '.2f')} "
                   f"| {_fmt(us[k] / us['bare'], '.2f')} |")
    lines.append("")
  before = data.get("before") or {}
  if before:
    lines += [f"Before: the columns marked so are the same programs at code {before['commit']} "
              f"(measured {before['date']}; its raw numbers are kept in this JSON's "
              "`before`), where the planner read its history per instance.", ""]
  one = data.get("one_step")
  if one:
    ob = _kb(one["bare"], b)
    one_b = before.get("one_step") or {}
    lines += ["One step, no loop (`jit(vmap(step))`, the state donated so it is updated "
              "in place as inside the loop; measured "
              f"{data['one_step_env']['date']}, code {data['one_step_env']['commit']}): what "
              "one env-step itself accesses, without the loop's carried copies that the whole "
              "programs count once per program or per block.", ""]
    if one_b:
      lines += ["| program | switched off | KB / step | vs bare | KB / step, before "
                "| vs bare, before |", "|---|---|---:|---:|---:|---:|"]
    else:
      lines += ["| program | switched off | KB / step | vs bare |", "|---|---|---:|---:|"]
    for k, what in WHOLE:
      if k in one:
        off = ", ".join(data["unused"].get(k, [])) or ("-" if k == "bare" else "none")
        row = f"| {what} | {off} | {_kb(one[k], b):,.1f} | {_kb(one[k], b) / ob:.3f} |"
        if one_b:
          kb_b = _kb(one_b[k], b) if k in one_b else float("nan")
          row += (f" {_fmt(kb_b, ',.1f')} | "
                  f"{_fmt(kb_b / _kb(one_b['bare'], b), '.3f')} |")
        lines.append(row)
    lines.append("")
  lines += ["Each stage alone (`loop/stages.py`; the named_scope of the step): "
            "KB / step of `jit(vmap(stage))` on the Step the stages before it made, "
            "returning only what it wrote; us / step of the stage in a scan on its own "
            "output. Share: of the sum over the controller's stages (physics excluded). "
            "Not additive with the whole programs: XLA fuses across stages.", "",
            "| stage | KB / step, every term | share | KB / step, as compiled | share "
            "| us / step, every term | us / step, as compiled |"
            + (" KB / step, as compiled, before |" if before.get("alone") else ""),
            "|---|---:|---:|---:|---:|---:|---:|" + ("---:|" if before.get("alone") else "")]
  alone = {(a["config"], a["stage"]): _alone_kb(a["xla_cost"], b) for a in data["alone"]}
  alone_b = {(a["config"], a["stage"]): _alone_kb(a["xla_cost"], b)
             for a in before.get("alone", [])}

  def bef(s):
    if not alone_b:
      return ""
    v = alone_b.get(("shipped", s), float("nan"))
    return f" {_fmt(v, ',.2f')} |"
  looped = {k: _us(v, b, n) for k, v in data["looped"].items()}

  def t(c, s):
    return _fmt(looped.get(f"{c}/{s}", float("nan")), ".2f")

  def t_sum(c):
    return _fmt(sum(looped.get(f"{c}/{s}", float("nan")) for s in ctrl), ".2f")

  stages = list(dict.fromkeys(a["stage"] for a in data["alone"]))
  ctrl = [s for s in stages if s != "physics"]
  tot = {c: sum(alone[(c, s)] for s in ctrl) for c in ("general", "shipped")}
  for s in stages:
    g, sh = alone[("general", s)], alone[("shipped", s)]
    share = (lambda v, c: "-" if s == "physics" else f"{v / tot[c]:.0%}")
    lines.append(f"| {s} | {g:,.2f} | {share(g, 'general')} | {sh:,.2f} | {share(sh, 'shipped')} "
                 f"| {t('general', s)} | {t('shipped', s)} |{bef(s)}")
  tot_b = (f" {sum(alone_b.get(('shipped', s), float('nan')) for s in ctrl):,.2f} |"
           if alone_b else "")
  lines.append(f"| controller stages, sum | {tot['general']:,.2f} | 100% | {tot['shipped']:,.2f} "
               f"| 100% | {t_sum('general')} | {t_sum('shipped')} |{tot_b}")
  notes = list(data.get("notes") or [])
  if data.get("f64_in_hlo"):
    notes.append("float64 in the compiled whole programs (donated; `f64[` in the HLO text): "
                 + ", ".join(f"{k} {v}" for k, v in data["f64_in_hlo"].items()) + ".")
  if notes:
    lines += [""] + [f"- {note}" for note in notes]
  body = "\n".join(lines)
  return doc_tables.section(KEY.format(robot=data["robot"]), prov, body, prefix="bench")


def main(argv: Sequence[str] | None = None) -> int:
  p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                              formatter_class=argparse.RawDescriptionHelpFormatter)
  p.add_argument("--robot", choices=("panda", "peg"), default="panda")
  p.add_argument("--wall-geom", default="capsule")
  p.add_argument("--batch", type=int, default=64)
  p.add_argument("--steps", type=int, default=200)
  p.add_argument("--repeats", type=int, default=5)
  p.add_argument("--time-general", action="store_true",
                 help="also time each stage of the every-term program (more compiles)")
  p.add_argument("--bytes-only", action="store_true",
                 help="XLA's bytes only (whole programs, stages alone, one step): no timing, "
                      "for a busy machine")
  p.add_argument("--json", type=Path, help="write the raw numbers here")
  p.add_argument("--add-one-step", type=Path,
                 help="measure the one-step programs only and add them to this JSON")
  p.add_argument("--from-json", type=Path, help="render this JSON instead of measuring")
  p.add_argument("--before", type=Path,
                 help="an earlier run's JSON: its stages alone, one step and baseline are kept "
                      "under 'before' (rendered as 'before' columns)")
  p.add_argument("--notes", type=Path,
                 help="a text file of notes, one a line, kept in the JSON's 'notes'")
  p.add_argument("--write", type=Path, help="replace the section in this markdown file")
  args = p.parse_args(argv)
  if args.add_one_step:
    data = json.loads(args.add_one_step.read_text(encoding="utf-8"))
    args.robot, args.wall_geom, args.batch = data["robot"], data["wall_geom"], data["batch"]
    args.steps = data["steps"]
    data["one_step"] = one_step(args)
    from mjx_explorer.study import bench_report  # noqa: PLC0415 (moved into the package)
    data["one_step_env"] = {k: v for k, v in bench_report.environment().items()
                            if k in ("date", "commit")}
    args.add_one_step.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n",
                                 encoding="utf-8")
  else:
    # the extra inputs are read before anything is measured or written (bad input: exit 2)
    extra = {}
    try:
      if args.before:
        old = json.loads(args.before.read_text(encoding="utf-8"))
        extra["before"] = {"commit": old["env"]["commit"], "date": old["env"]["date"],
                           "alone": old["alone"], "one_step": old.get("one_step")}
        if "baseline_whole" in old:
          extra["baseline_whole"] = old["baseline_whole"]
      if args.notes:
        extra["notes"] = [ln.strip() for ln in
                          args.notes.read_text(encoding="utf-8").splitlines() if ln.strip()]
      data = (json.loads(args.from_json.read_text(encoding="utf-8")) if args.from_json
              else None)
    except (OSError, ValueError) as err:
      print(f"{err.filename if isinstance(err, OSError) else 'input'}: {err}", file=sys.stderr)
      return 2
    except KeyError as err:
      print(f"{args.before}: field {err} missing (env.commit, env.date, alone)", file=sys.stderr)
      return 2
    if data is None:
      args.command = "python scripts/bench_stages.py " + shlex.join(argv if argv is not None
                                                                    else sys.argv[1:])
      data = measure(args)
      if args.bytes_only:
        data["one_step"] = one_step(args)
        data["one_step_env"] = {k: data["env"][k] for k in ("date", "commit")}
    data.update(extra)
    if args.json:
      args.json.parent.mkdir(parents=True, exist_ok=True)
      args.json.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n", encoding="utf-8")
  text = render(data)
  print(text)
  if args.write:
    doc_tables.write_section(args.write, KEY.format(robot=data["robot"]), text, prefix="bench")
  return 0


if __name__ == "__main__":
  sys.exit(main())
