"""Command line: ``mjx-explorer {mazes, validate, run, sweep, tune}``.

Every user error (a malformed maze, an impossible parameter, an unknown profile) ends
with one line ``mjx-explorer: error: <file or field>: <problem>`` on stderr, exit code 2,
and nothing written.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import Sequence

import numpy as np

import mjx_explorer  # noqa: F401  (sets the XLA CPU flag before jax starts)
from mjx_explorer import user_input
from mjx_explorer import params as params_lib
from mjx_explorer import run_flags
from mjx_explorer.user_input import UserError, _read_text, read_toml
from mjx_explorer.study import entry as study_entry  # the one-line parser errors
from mjx_explorer.study import files as files_lib  # a full disk is one line naming the file
from mjx_explorer.world import maze as maze_lib
from mjx_explorer.world import limits as limits_lib


def _fail(message: str) -> int:
  print(f"mjx-explorer: error: {message}", file=sys.stderr)
  return 2


# ----------------------------------------------------------------------------- mazes


def cmd_mazes(args: argparse.Namespace) -> int:
  """Lists the shipped mazes with their optimal path length."""
  print(f"{'name':<18} {'length (m)':>10} {'CT* (s)':>8} {'walls':>5} {'clutter':>7}  description")
  v = float(params_lib.Params().v_explore)
  for name in maze_lib.shipped_names():
    mz = maze_lib.load_shipped(name)
    g = maze_lib.build(mz)
    desc = mz.description if len(mz.description) < 60 else mz.description[:57] + "..."
    print(f"{name:<18} {g.length:>10.3f} {g.length / v:>8.1f} {len(g.walls):>5} "
          f"{len(g.clutter):>7}  {desc}")
  return 0


def cmd_validate(args: argparse.Namespace) -> int:
  """Validates maze files; prints one line per file."""
  status = 0
  for path in args.files:
    try:
      g = maze_lib.validate(maze_lib.load(path))
      walls = (f"{len(g.slabs)} slabs, climb {g.climb:.3f} m" if hasattr(g, "slabs")
               else f"{len(g.walls)} walls")  # a 3-D maze (world/maze3d.py) or a planar one
      print(f"{path}: ok (length {g.length:.3f} m, {walls})")
    except maze_lib.MazeError as err:
      print(f"mjx-explorer: error: {err}", file=sys.stderr)
      status = 2
  return status


# ----------------------------------------------------------------------------- params


def parse_overrides(pairs: Sequence[str]) -> dict[str, float]:
  """``["k_max=800", "f_low=4"]`` -> dict; unknown names and non-numbers are user errors."""
  out = {}
  for pair in pairs:
    if "=" not in pair:
      raise UserError(f"--set {pair}: expected NAME=VALUE")
    name, value = pair.split("=", 1)
    name = name.strip()
    if name not in params_lib.FIELDS:
      raise UserError(f"--set {name}: unknown parameter (known: {', '.join(params_lib.FIELDS)})")
    try:
      out[name] = float(value)
    except ValueError:
      raise UserError(f"--set {name}: {value!r} is not a number") from None
    if not math.isfinite(out[name]):
      raise UserError(f"--set {name}: {value!r}: must be a finite number")
  return out


def load_params_file(path: str) -> dict[str, float]:
  """Parameters from a JSON or TOML file (a flat table, or a ``[params]`` table)."""
  if Path(path).suffix == ".json":
    text = _read_text(path)
    try:
      data = json.loads(text)
    except ValueError as err:
      raise UserError(f"{path}: {str(err).splitlines()[0]}") from None
  else:
    data = read_toml(path)
  if isinstance(data, dict) and "params" in data:
    if len(data) > 1:  # a config's other tables would be ignored
      other = next(k for k in data if k != "params")
      raise UserError(f"{path}: {other}: unknown key (a params file is one flat table of "
                      "parameters, or a [params] table alone)")
    data = data["params"]
  if not isinstance(data, dict):
    raise UserError(f"{path}: params: expected a table")
  return user_input.param_values(data, path, "")  # numbers, a known profile (user_input.py)


def profile_params(profile: str, overrides: dict) -> params_lib.Params:
  try:
    return params_lib.make(profile, **overrides)
  except params_lib.ParamsError as err:
    raise UserError(str(err)) from None


# ----------------------------------------------------------------------------- run


def _scalar_metrics(met: dict, i: int) -> dict:
  from mjx_explorer.loop import metrics as metrics_lib
  out = {}
  for k, v in met.items():
    x = np.asarray(v)[i]
    if k == "outcome":
      out[k] = metrics_lib.OUTCOMES[int(x)]
    elif x.ndim:
      out[k] = [float(a) for a in x]
    elif x.dtype == bool:
      out[k] = bool(x)
    elif np.issubdtype(x.dtype, np.integer):
      out[k] = int(x)
    else:
      out[k] = float(x)
  return out


MAX_PLOTTED = 8
"""Instances one trajectory figure shows; a larger run writes no plot and says why."""
LANE_BYTES = 2 * 2**20
"""Host memory of one simulated lane of ``run`` (MJX state, ring buffers, trace), an upper
estimate, bytes: ``--batch`` times the profiles is checked against it before any work."""
BATCH_LATERAL, BATCH_HEADING = 0.008, 6.0
"""Start perturbations of ``--batch`` > 1: lateral offset +-8 mm, heading +-6 deg."""


RUN_FLAGS: user_input.Schema = {
    "duration": user_input.Field("num", None, positive=True, unit="s",
                                 hi=limits_lib.MAX_DURATION, hi_why=limits_lib.MAX_DURATION_WHY),
    "seed": user_input.Field("int", 0, lo=0), "batch": user_input.Field("int", 1, lo=1),
    "noise": user_input.Field("num", None, nonneg=True, unit="N m"),
    "window": user_input.Field("int", 0, lo=0, unit="wall slots"),
    "window_every": user_input.Field("int", 20, lo=1, unit="control steps")}
"""The numeric flags of ``run`` (``user_input.check_flags``; world-field flags:
``fields.check_value``)."""


def check_run_flags(args: argparse.Namespace, n_profiles: int) -> None:
  """The flags of ``run`` that need no maze: durations finite and positive, seed and batch
  in range, --maze a valid spec form, --out a folder (one line naming the flag)."""
  user_input.check_flags(args, RUN_FLAGS)
  user_input.check_memory(args.batch * n_profiles, LANE_BYTES, "--batch", str(args.batch),
                          "instances (--batch x profiles)")
  if args.maze.startswith("gen:") and not args.maze[4:].isdigit():
    raise UserError(f"--maze {args.maze}: expected gen:<seed>, a seed >= 0 (e.g. gen:7)")
  files_lib.out_folder(args.out or f"runs/{Path(args.maze).stem}", "--out")


def cmd_run(args: argparse.Namespace) -> int:
  """Runs one maze with one or all profiles; prints metrics, writes JSON and a plot."""
  from mjx_explorer.loop import rollout as rollout_lib
  from mjx_explorer.study import batches as batches_lib
  from mjx_explorer.study import instances as instances_lib
  from mjx_explorer.loop import runner as runner_lib
  from mjx_explorer.viz import paper as paper_plots
  from mjx_explorer.study import summary as summary_lib
  from mjx_explorer.viz import table as table_lib

  if getattr(args, "replay", None):
    return cmd_replay(args)
  profiles = list(params_lib.PROFILES) if args.profile == "all" else [args.profile]
  check_run_flags(args, len(profiles))
  overrides = load_params_file(args.params) if args.params else {}
  base_profile = overrides.pop("profile", None)
  overrides.update(parse_overrides(args.set or []))
  if args.noise is not None:
    overrides["noise_std"] = args.noise
  from mjx_explorer.study import scenes as scenes_lib
  scene = scenes_lib.load(args.scene)  # its physics < --params < --set and the flags
  if scene is not None:
    overrides = {**dict(scene.params), **overrides}
  for p in profiles:
    if p not in params_lib.PROFILES:
      raise UserError(f"--profile {p}: unknown profile (choose high, low, self-tuning or all)")
  from mjx_explorer.world import fields as fields_lib
  world = {f.name: getattr(args, f.name) for f in fields_lib.TABLE}  # run_flags: a flag each
  for f in fields_lib.TABLE:
    problem = None if world[f.name] is None else f.problem(world[f.name])
    if problem:
      raise UserError(f"{f.flag} {world[f.name]:g}: {problem}")
  try:
    geometry = scenes_lib.apply_instance(instances_lib.Instance(args.maze, **world),
                                         scene).geometry()
  except maze_lib.MazeError as err:  # a maze file's errors name it; a name is --maze's
    where = f"{args.scene}: " if scene else "" if Path(args.maze).is_file() else "--maze "
    raise UserError(f"{where}{err}") from None
  for name, v in overrides.items():  # a field the planner or robot does not read: refused
    problem = user_input.unread(name, v, args.planner, args.robot)
    if problem:
      given = {pair.split("=", 1)[0].strip() for pair in args.set or ()}
      flag = (f"--set {name}" if name in given else "--noise" if name == "noise_std"
              else f"{args.params}: {name}")
      raise UserError(f"{flag}: {problem}")
  if args.batch > 1:
    from mjx_explorer.world import limits
    problem = limits.start_problem(geometry.channel_width, (-BATCH_LATERAL, BATCH_LATERAL))
    if problem:
      raise UserError(f"--batch {args.batch}: {args.maze}: {problem}")
  param_sets = []
  for p in profiles:
    values = dict(params_lib.PROFILES[p]) if not args.params or p != base_profile else {}
    values.update(overrides)
    # A tuned file sets the gains; the profile name decides k_max/k_min unless the file does.
    try:
      param_sets.append(profile_params(p, {k: v for k, v in values.items()}))
    except UserError as err:  # name where the offending value came from
      name = str(err).split(":", 1)[0]
      given = {pair.split("=", 1)[0].strip() for pair in args.set or ()}
      # an ordering names two fields (k_min: 300 > k_max 1.5): blame the one --set gave
      other = next((k for k in given if k in str(err).replace(":", " ").split()), None)
      where = ("--set " if name in given else f"--set {other}: " if other else
               "--noise: " if name == "noise_std" and args.noise is not None else
               f"{args.params}: " if args.params else f"--profile {p}: ")
      raise UserError(f"{where}{err}") from None

  rng = np.random.default_rng(args.seed)
  instances = []
  for _ in profiles:
    for b in range(args.batch):
      lateral = 0.0 if args.batch == 1 else float(rng.uniform(-BATCH_LATERAL, BATCH_LATERAL))
      heading = 0.0 if args.batch == 1 else float(rng.uniform(-BATCH_HEADING, BATCH_HEADING))
      instances.append(scenes_lib.apply_instance(instances_lib.Instance(
          args.maze, lateral, heading, seed=args.seed * 100003 + b, **world), scene))
  v = float(param_sets[0].v_explore)
  duration = (instances_lib.time_limit(geometry.length, v) if args.duration is None
              else args.duration)
  scene_cfg = instances_lib.scene_for(instances, robot=args.robot, peg=args.peg, cone=args.cone,
                                      window=args.window, window_every=args.window_every,
                                      window_label="--window")
  traced = len(instances) <= MAX_PLOTTED and not args.no_plot
  if args.backend is None:  # the one rule of every command (study.configs.default_backend)
    from mjx_explorer.study import configs as configs_lib
    args.backend = configs_lib.default_backend(cone=args.cone, window=args.window)
  if args.backend == "c" and args.window:
    raise UserError("--backend c: the C models hold every wall; --window is MJX's (drop it)")
  cfg = rollout_lib.RolloutConfig(scene=scene_cfg, duration=duration,
                                  trace_every=20 if traced else 0, planner=args.planner,
                                  backend=args.backend)
  out = Path(args.out or f"runs/{Path(args.maze).stem}")
  planned = [instances_lib.Planned(k, inst, tuple(params_lib.to_dict(
      param_sets[k // args.batch]).items())) for k, inst in enumerate(instances)]
  # a start the Panda cannot reach (IK) fails here, before any compile
  batch = batches_lib.make(scene_cfg, planned, source=f"--maze {args.maze}")
  runner = runner_lib.Runner(cfg)
  print(f"maze {args.maze}: optimal path {geometry.length:.3f} m "
        f"(CT* {geometry.length / v:.1f} s); robot {args.robot}, planner {args.planner}, "
        f"backend {args.backend}; "
        f"{len(instances)} instance(s), "
        f"limit {duration:.0f} s", file=sys.stderr)
  met, trace = runner.run_batch(batch, progress="run " if not args.quiet else False)

  out.mkdir(parents=True, exist_ok=True)
  result = {"maze": args.maze, "robot": args.robot, "planner": args.planner,
            "backend": args.backend, "cone": args.cone,
            "optimal_length": geometry.length,
            "contact": fields_lib.contact_values(**instances[0].contact),
            "world": instances[0].world,
            "duration_limit": duration, "profiles": {}}
  rows = []
  for j, p in enumerate(profiles):
    idx = range(j * args.batch, (j + 1) * args.batch)
    per = [_scalar_metrics(met, i) for i in idx]
    entry = {"params": params_lib.to_dict(param_sets[j]), "instances": per}
    if args.batch > 1:
      entry["summary"] = summarize_rows(per, float(param_sets[j].f_abort))
      rows.append((p, entry["summary"], None))
    else:
      rows.append((p, per[0], float(param_sets[j].f_abort)))
    result["profiles"][p] = entry
  print(table_lib.run_table(rows))
  files_lib.write_atomic(out / "metrics.json",
                         json.dumps(summary_lib.jsonable(result), indent=1, allow_nan=False) + "\n")
  written = [out / "metrics.json"]
  if trace is None:
    why = ("--no-plot" if args.no_plot else f"{len(instances)} instances, more than the "
           f"{MAX_PLOTTED} one figure shows (use --batch {MAX_PLOTTED // len(profiles)} or "
           "fewer, or --replay one of a sweep)")
    print(f"no plot: {why}", file=sys.stderr)
  if trace is not None:
    titles = [p if args.batch == 1 else f"{p} #{b}" for p in profiles for b in range(args.batch)]
    gains = [(float(param_sets[j].k_max), float(param_sets[j].k_min))
             for j in range(len(profiles)) for _ in range(args.batch)]
    written += paper_plots.write_trajectory_plot(out / "trajectory.png", geometry, trace, titles,
                                                 gains, np.asarray(met["duration"]))
  print("wrote " + ", ".join(str(w) for w in written), file=sys.stderr)
  return 0


def cmd_replay(args: argparse.Namespace) -> int:
  """``mjx-explorer run --replay PATH:INDEX``: one sweep instance with a trace and a plot.

  Writes metrics.json (the sweep row, the replay's metrics, whether they are identical)
  and trajectory.png into --out (default ``<sweep folder>/replay_<index>``).
  """
  from mjx_explorer.study import instances as instances_lib
  from mjx_explorer.study import replay as replay_lib
  from mjx_explorer.study import results as results_lib
  from mjx_explorer.viz import paper as paper_plots
  from mjx_explorer.study import summary as summary_lib
  from mjx_explorer.viz import table as table_lib
  rep = replay_lib.load_replay(args.replay)
  traced = not getattr(args, "no_plot", False)
  inst, vals = rep.planned.instance, rep.planned.values
  print(f"replay {rep.csv_path}:{rep.index}: maze {inst.maze}, lateral {inst.lateral:.4g} m, "
        f"heading {inst.heading:.3g} deg, friction {inst.friction}, seed {inst.seed}; robot "
        f"{rep.config.robot}, limit {rep.config.duration:g} s; {rep.config.chunk} identical lanes "
        "(the sweep's batch width: bitwise the same floats)", file=sys.stderr)
  here = results_lib.devices()
  if rep.devices is not None and rep.devices != here:
    print(f"note: the sweep started on {rep.devices['count']} {rep.devices['backend']} "
          f"device(s), this replay runs on {here['count']} {here['backend']}: the floats, and "
          "so a contact-rich outcome, may differ", file=sys.stderr)
  met, trace = replay_lib.run_replay(rep, 20 if traced else 0, progress=not args.quiet)
  names = results_lib.metric_columns(np.shape(met["x_final"])[-1])  # 3 in a 3-D maze
  cells = dict(zip(names, results_lib.metric_cells(met, 0)))
  before = {k: rep.row[k] for k in names}
  diff = {k: [before[k], cells[k]] for k in cells if cells[k] != before[k]}
  print(f"{'metric':<12} {'sweep':>22} {'replay':>22}")
  for k in names:
    print(f"{k:<12} {before[k]:>22} {cells[k]:>22}{'  *' if k in diff else ''}")
  print("replay identical to the sweep row" if not diff else
        f"replay differs from the sweep row in {', '.join(diff)} (another backend or version?)")
  out = Path(args.out or rep.csv_path.parent / f"replay_{rep.index}")
  out.mkdir(parents=True, exist_ok=True)
  result = {"replay": f"{rep.csv_path}:{rep.index}", "robot": rep.config.robot,
            "duration_limit": rep.config.duration, "lanes": rep.config.chunk,
            "instance": dataclasses.asdict(inst),
            "params": vals, "sweep_row": before, "metrics": cells, "identical": not diff,
            "differences": diff}
  files_lib.write_atomic(out / "metrics.json",
                         json.dumps(summary_lib.jsonable(result), indent=1, allow_nan=False) + "\n")
  written = [out / "metrics.json"]
  if trace is None:
    print("no plot: --no-plot", file=sys.stderr)
  else:
    written += paper_plots.write_trajectory_plot(
        out / "trajectory.png", inst.geometry(), trace,
        [f"#{rep.index} {inst.maze} ({before['outcome']})"], [(vals["k_max"], vals["k_min"])],
        np.asarray(met["duration"])[:1])
  print("wrote " + ", ".join(str(w) for w in written), file=sys.stderr)
  return 0


def summarize_rows(rows: list[dict], f_abort: float | None = None) -> dict:
  """``viz.table.summary_row``: success rate (Wilson 95 %) and means over instances."""
  from mjx_explorer.viz import table as table_lib
  return table_lib.summary_row(rows, f_abort)


# ----------------------------------------------------------------------------- main


class _Parser(study_entry.Parser):
  """The study drivers' parser (one-line errors: ``<prog>: error: <problem> (see --help)``,
  exit 2) with an epilog computed when help is shown (the config fields)."""

  def __init__(self, *args, lazy_epilog=None, **kwargs):
    super().__init__(*args, **kwargs)
    self.lazy_epilog = lazy_epilog

  def format_help(self) -> str:
    if self.lazy_epilog is not None and self.epilog is None:
      self.epilog = self.lazy_epilog()
    return super().format_help()


def _config_epilog(command: str) -> str:
  from mjx_explorer.study import config_help  # lazy: the schemas import jax
  return config_help.epilog(command)


def build_parser() -> argparse.ArgumentParser:
  ap = _Parser(
      prog="mjx-explorer",
      description="Haptic maze exploration with a self-tuning impedance planner (Kato et al. 2022).")
  sub = ap.add_subparsers(dest="command", required=True, parser_class=_Parser)

  p = sub.add_parser("mazes", help="list the shipped mazes")
  p.set_defaults(func=cmd_mazes)

  p = sub.add_parser("validate", help="validate maze files")
  p.add_argument("files", nargs="+")
  p.set_defaults(func=cmd_validate)

  p = sub.add_parser("run", help="run one maze with the paper's profiles")
  run_flags.add(p)
  p.set_defaults(func=cmd_run)

  for name, module in (("sweep", "sweep"), ("tune", "tune"), ("calibrate", "calibrate_run")):
    p = sub.add_parser(name, help=f"{name} from a TOML config (examples/)",
                       formatter_class=argparse.RawDescriptionHelpFormatter,
                       lazy_epilog=lambda name=name: _config_epilog(name))
    p.add_argument("config")
    p.add_argument("--out", help="output folder (default from the config)")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--scene", help="scene preset TOML (scenes/; the config wins where both "
                                   "set a value)")
    p.set_defaults(func=lambda a, module=module: _sub_module(module, a))
  return ap


def _sub_module(module: str, args: argparse.Namespace) -> int:
  from mjx_explorer.study import sweep, tune  # lazy: jax starts only for the commands that run
  if module == "calibrate_run":
    from mjx_explorer.study import calibrate_run
    return calibrate_run.main(args)
  return {"sweep": sweep, "tune": tune}[module].main(args)


PATH_ARGS = ("config", "out", "scene", "params", "replay")
"""The arguments that name a file or folder: an empty one is refused (it would silently
mean the current folder, or the default one)."""


def _check_paths(args: argparse.Namespace) -> None:
  for name in PATH_ARGS:
    value = getattr(args, name, None)
    if isinstance(value, str) and not value.strip():
      flag = name if name == "config" else f"--{name}"
      raise UserError(f"{flag}: an empty path; give a file or folder (or leave the flag out "
                      "for the default)")


def main(argv: Sequence[str] | None = None) -> int:
  args = build_parser().parse_args(argv)
  try:
    _check_paths(args)
    return args.func(args)
  except (UserError, maze_lib.MazeError, params_lib.ParamsError) as err:
    return _fail(str(err))


if __name__ == "__main__":
  sys.exit(main())
