"""Sweeps at scale: ``mjx-explorer sweep CONFIG.toml`` (``mjx-explorer run --replay`` reruns a row).

A sweep runs ``instances`` explorers, ``chunk`` at a time through ONE compiled program (the
last chunk is padded with copies of its last instance to the full size: ``batches``), and
appends each finished chunk to ``results.csv`` at once (``results``), so that a killed
sweep loses at most the chunk in flight and the same command resumes it.

Instance ``i`` is assigned the grid cell ``i % n_cells``, the cells being the cartesian
product of the ``[grid]`` values (in listing order) times ``world.mazes``; its random
parameters, start perturbation, friction, noise seed and generated-maze seed come from
``numpy.random.default_rng([seed, i])``, so it is the same whatever the chunking.

Files in the out folder:
  sweep.json   manifest written before any compute: format, the normalised config, its
               sha256 ``config_hash``, the scene slots (robot, n_walls, n_clutter), chunking,
               the JAX backend and device count it was started on.
  results.csv  one row per instance (``results.columns``): index, chunk, cell, maze (concrete,
               e.g. ``gen:123``), lateral (m), heading (deg), friction ('' = the model's), seed
               (sensor-noise PRNG), the solref columns, every ``Params`` field, every metric.
  summary.md, summary.json   success rate (Wilson 95 %), distributions, marginals, failures.

Devices: each chunk is sharded over every JAX device (``sharding``: the instance axis split
over ``Mesh(jax.devices(), ("instances",))``, the model replicated), padded with copies of
its last instance to a multiple of the device count; the padded lanes are dropped and the
rows written exactly as on one device. On several hosts (``JAX_COORDINATOR_ADDRESS`` set,
see ``sharding.initialize_from_env``) every process runs the same command; process 0 alone
reads and writes the out folder and decides which chunks to run.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np

from mjx_explorer import user_input
from mjx_explorer import params as params_lib
from mjx_explorer import progress as progress_lib
from mjx_explorer.loop import rollout as rollout_lib
from mjx_explorer.loop import runner as runner_lib
from mjx_explorer.loop import sharding
from mjx_explorer.study import batches as batches_lib
from mjx_explorer.study import files as files_lib
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.study import results as results_lib
from mjx_explorer.study import scenes as scenes_lib
from mjx_explorer.study import summary as summary_lib
from mjx_explorer.study.configs import GEN_ANY, WORLD_KEYS, SweepConfig
from mjx_explorer.world import fields as fields_lib
from mjx_explorer.world import maze as maze_lib


def _defaults() -> dict[str, float]:
  base = params_lib.Params()
  return {k: float(getattr(base, k)) for k in params_lib.FIELDS}


def plan_one(config: SweepConfig, i: int) -> instances_lib.Planned:
  """Instance ``i`` of the sweep, from ``default_rng([seed, i])`` alone.

  Draw order (fixed whatever the config holds): noise seed, generated-maze seed, lateral,
  heading, the ``first`` world fields of ``fields.TABLE`` (friction), then the ``[random]``
  parameters in listing order, then every later world field in table order (solref, solimp,
  maze family, floor gap: a new field is drawn last, so that configs without it draw what
  they drew before it existed). Every world field consumes its draw, range or not
  (``WorldField.draw``); a world field of [grid] replaces its draw. Parameter
  precedence: defaults < profile (params or grid) < [params] < [grid] < [random].
  """
  rng = np.random.default_rng([config.seed, i])
  noise_seed = int(rng.integers(0, 2**31 - 1))
  maze_seed = int(rng.integers(0, 2**31 - 1))
  lateral = float(rng.uniform(*config.lateral))
  heading = float(rng.uniform(*config.heading))
  world = {f.name: f.draw(rng, getattr(config, f.name)) for f in fields_lib.FIRST}
  drawn = {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in config.random}
  world |= {f.name: f.draw(rng, getattr(config, f.name)) for f in fields_lib.LATER}
  cell = i % config.n_cells
  combo, spec = config.cell(cell)
  world |= {k: float(v) for k, v in combo.items() if k in WORLD_KEYS}
  fixed = dict(config.params)
  profile = combo.get("profile", fixed.get("profile"))
  values = (_defaults() | params_lib.PROFILES.get(profile, {})
            | {k: v for k, v in fixed.items() if k != "profile"}
            | {k: v for k, v in combo.items() if k != "profile" and k not in WORLD_KEYS}
            | drawn)
  values = {k: float(np.float32(values[k])) for k in params_lib.FIELDS}
  maze = f"gen:{maze_seed}" if spec == GEN_ANY else spec
  inst = instances_lib.Instance(maze, lateral, heading, noise_seed, **world)
  return instances_lib.Planned(i, inst, tuple(values.items()), cell=cell,
                               chunk=i // config.chunk)


def plan(config: SweepConfig) -> list[instances_lib.Planned]:
  """Every instance of the sweep, its parameters validated (before any compute).

  Raises:
    user_input.UserError: ``<source>: <section>.<field>: instance <i>: <problem>``.
  """
  planned = [plan_one(config, i) for i in range(config.instances)]
  try:
    params_lib.check_params(params_lib.stack([p.values for p in planned], np.float64))
  except params_lib.ParamsError:
    for p in planned:
      try:
        params_lib.check_params(params_lib.Params(**p.values))
      except params_lib.ParamsError as err:
        raise user_input.error(config.source, _blame(config, str(err)),
                               f"instance {p.index} (cell {p.cell}): {err}") from None
  return planned


def _blame(config: SweepConfig, message: str) -> str:
  """``section.field`` of the config that set a field a ``ParamsError`` message names.

  The message's own field comes first (``f_low: 8 >= f_high 7``), then the others it names;
  a field of [grid] wins over one of [random], then [params].
  """
  words = message.replace(":", " ").split()
  names = [w for w in dict.fromkeys(words) if w in params_lib.FIELDS] or ["params"]
  for section, keys in (("grid", dict(config.grid)), ("random", dict(config.random))):
    for name in names:
      if name in keys:
        return f"{section}.{name}"
  return f"params.{names[0]}"


def planner_dim(planned, scene) -> int:
  """The planner's vector size of the sweep (``loop.rollout.dim``): 3 for 3-D mazes (their
  scene has box slabs; ``instances.scene_for`` refuses a mix of planar and 3-D mazes), 2
  otherwise. It sizes ``x_final``'s columns (``results.columns``)."""
  if scene.wall_geom != "box":
    return 2
  return getattr(planned[0].instance.geometry(), "dim", 2) if planned else 2


def scene_config(config: SweepConfig, planned):
  """The one scene whose wall and clutter slots hold every instance's maze."""
  try:
    return instances_lib.scene_for([p.instance for p in planned], robot=config.robot,
                                   peg=config.peg, cone=config.cone,
                                   window=config.window, window_every=config.window_every,
                                   window_label=f"{config.source}: window")
  except maze_lib.MazeError as err:
    raise user_input.UserError(f"{config.source}: world.mazes: {err}") from None


PLAN_NOTE = 20000
"""Sweeps of more instances say that they are planning (and for about how long) first."""
MAX_START_CHECKS = 64
"""Mazes whose extreme starts ``check_starts`` builds before a sweep writes anything."""


def check_starts(config: SweepConfig, planned, scene) -> None:
  """Builds, per maze (the first ``MAX_START_CHECKS``), the worlds of its two instances of
  extreme ``lateral``: a start out of the Panda's reach fails here, before any file.

  Raises:
    user_input.UserError: as ``batches.make`` (``<source>: world: instance <i> ...``).
  """
  by_maze: dict[str, list] = {}
  for p in planned:
    by_maze.setdefault(p.instance.maze, []).append(p)
  for group in list(by_maze.values())[:MAX_START_CHECKS]:
    ends = {min(group, key=lambda p: p.instance.lateral).index: None,
            max(group, key=lambda p: p.instance.lateral).index: None}
    for i in ends:
      batches_lib.make(scene, [planned[i]], 1, config.source)


def _remove_fresh(out: Path, made: list[Path]) -> None:
  """Removes what a sweep start wrote before its first row (the manifest, an empty
  results.csv) and the folders it created, so a corrected config starts afresh."""
  for name in ("sweep.json", "sweep.json.tmp", "results.csv"):
    f = out / name
    if f.exists():
      f.unlink()
  for folder in reversed(made):
    try:
      folder.rmdir()
    except OSError:  # not empty: something else lives there
      break


@dataclasses.dataclass(frozen=True)
class SweepResult:
  """What ``run`` did: the folder, the chunks it ran now, the compiled-program count."""

  out: Path
  ran_chunks: tuple[int, ...]
  skipped_chunks: tuple[int, ...]
  programs: int
  complete: bool
  summary: dict | None


def run(config: SweepConfig, out: str | Path | None = None, quiet: bool = True,
        max_chunks: int | None = None,
        on_chunk: Callable[[int], None] | None = None) -> SweepResult:
  """Runs (or resumes) a sweep into ``out`` (default ``user_input.out``).

  Args:
    max_chunks: stop after running this many chunks (None: all); the sweep resumes later.
    on_chunk: called with the chunk number after its rows are on disk.
  Returns:
    a ``SweepResult``; the summary (also printed unless quiet, and written) once complete.
  """
  out = Path(out or config.out)
  files_lib.out_folder(out, f"{config.source}: out" if out == Path(config.out) else "--out")
  if not quiet and config.instances > PLAN_NOTE:  # ~0.5 ms each on one core
    print(f"sweep {config.name}: planning {config.instances} instances (about "
          f"{config.instances * 5e-4:.0f} s)", file=sys.stderr)
  planned = plan(config)
  scene = scene_config(config, planned)
  primary = sharding.is_primary()  # on several hosts only process 0 touches the files
  fresh = primary and not (out / "sweep.json").exists()
  if fresh:
    check_starts(config, planned, scene)
  made = [p for p in (*reversed(out.parents), out) if not p.exists()]
  try:
    return _run(config, out, planned, scene, primary, quiet, max_chunks, on_chunk)
  except BaseException:
    if fresh and not _has_rows(out, planner_dim(planned, scene)):
      _remove_fresh(out, made)
    raise


def _has_rows(out: Path, dim: int = 2) -> bool:
  try:
    return bool(results_lib.read_results(out / "results.csv", dim=dim)[0].lines)
  except user_input.UserError:
    return True  # a file this start did not write: leave it


def rollout_config(config: SweepConfig, scene) -> rollout_lib.RolloutConfig:
  """The rollout a sweep's chunks run (``run`` and ``run_together``)."""
  return rollout_lib.RolloutConfig(scene=scene, duration=config.duration,
                                   planner=config.planner, backend=config.backend)


def _run(config: SweepConfig, out: Path, planned, scene, primary: bool, quiet: bool,
         max_chunks: int | None, on_chunk: Callable[[int], None] | None) -> SweepResult:
  quiet = quiet or not primary
  dim = planner_dim(planned, scene)
  columns = results_lib.columns(dim)
  results = (results_lib.prepare_folder(out, config, scene, dim) if primary
             else results_lib.Results(columns, {}))
  csv_path = out / "results.csv"
  done = results_lib.complete_chunks(config, results)
  pending = sharding.from_primary(np.array([c not in done for c in range(config.n_chunks)],
                                            np.int32))
  todo = [c for c in range(config.n_chunks) if pending[c]][:max_chunks]
  remaining = sum(min(config.chunk, config.instances - c * config.chunk) for c in todo)
  if not quiet:
    print(f"sweep {config.name}: {config.instances} instances ({config.n_cells} cells) in "
          f"{config.n_chunks} chunk(s) of {config.chunk}; robot {config.robot}, "
          f"backend {config.backend}, "
          f"{config.duration:g} s; {len(done)} chunk(s) already done; "
          f"{sharding.mesh().size} device(s) -> {out}", file=sys.stderr)
  runner = runner_lib.runner_for(rollout_config(config, scene)) if todo else None
  ran = []
  start = time.perf_counter()

  def note(c: int, done: float) -> str:  # Progress rounds rates below 1/s to 0: say more
    rate = done / max(time.perf_counter() - start, 1e-9)
    return f"chunk {c + 1}/{config.n_chunks}" + (f" ({rate:.2g} instances/s)" if rate < 10 else "")

  def write(i: int, batch, met: dict, _trace) -> None:
    rows = [results_lib.row_cells(p, met, j) for j, p in enumerate(batch.real)]
    if len(rows[0]) != len(columns):  # rollout.metrics and metric_columns() disagree
      raise RuntimeError(f"a row has {len(rows[0])} cells, the header {len(columns)}")
    if primary:
      _append_rows(csv_path, columns, rows)
    ran.append(todo[i])
    if on_chunk is not None:
      on_chunk(todo[i])

  chunks = (batches_lib.make(scene, planned[c * config.chunk:(c + 1) * config.chunk],
                             config.chunk, config.source) for c in todo)
  with progress_lib.Progress(max(remaining, 1), unit="instances", label="sweep ",
                             enabled=not quiet and bool(todo)) as bar:
    if todo:
      runner.run_batches(chunks, on_batch=write, on_progress=lambda i, done, force: bar.update(
          done, force=force, extra=note(todo[i], done)))
  n_prog = runner.programs if runner is not None else 0
  if not primary:  # another host's process: it computed, process 0 wrote
    return SweepResult(out, tuple(ran), (), n_prog, len(ran) == int(np.sum(pending)), None)
  complete, summary = _finish(config, out, dim, quiet, n_prog)
  return SweepResult(out, tuple(ran), tuple(sorted(done)), n_prog, complete, summary)


def _finish(config: SweepConfig, out: Path, dim: int, quiet: bool,
            n_prog: int) -> tuple[bool, dict | None]:
  """Once ``out/results.csv`` holds every instance: its summary.json and summary.md."""
  csv_path = out / "results.csv"
  final, _ = results_lib.read_results(csv_path, config, dim)
  complete = len(final.lines) == config.instances
  summary = None
  if complete:
    summary = summary_lib.summarize(config, final.rows(), csv_path)
    md = summary_lib.summary_markdown(summary)
    results_lib.write_atomic(out / "summary.json",
                             json.dumps(summary_lib.jsonable(summary), indent=1) + "\n")
    results_lib.write_atomic(out / "summary.md", md)
    if not quiet:
      print(md)
      print(f"compiled programs: {n_prog}; wrote {csv_path}, {out / 'summary.md'}, "
            f"{out / 'summary.json'}", file=sys.stderr)
  elif not quiet:
    print(f"stopped: {len(final.lines)}/{config.instances} instances in {csv_path}; "
          "run the same command to resume", file=sys.stderr)
  return complete, summary


TOGETHER_SAME = ("robot", "peg", "cone", "duration", "planner", "backend", "chunk",
                 "instances", "window", "window_every")
"""What the sweeps of ``run_together`` must share: one scene, one rollout, one chunking."""


def _append_rows(csv_path: Path, columns, rows) -> None:
  text = "".join(results_lib.csv_line(r) for r in rows)
  if not csv_path.exists() or csv_path.stat().st_size == 0:
    text = results_lib.csv_line(columns) + text
  results_lib.append(csv_path, text)


def run_together(configs: dict[str, SweepConfig], outs: dict[str, Path],
                 quiet: bool = True) -> dict[str, SweepResult]:
  """Several sweeps of one scene and one rollout as ONE batch: chunk ``c`` of every sweep
  side by side in one call (``len(configs) x chunk`` lanes), each sweep's rows appended to
  its own folder ``outs[label]`` as the call finishes, and its summary written once it is
  complete; the folders are those ``run`` writes (it resumes them, and they resume here).

  For a GPU, where a batch of several times ``chunk`` lanes costs little more than one of
  ``chunk`` (the equivalence studies' start-shift probes: the same sample four times over,
  each start moved by a micrometre). An instance's result is the one ``run`` gives up to the
  rounding of another batch size (lanes do not interact). One process only (no hosts).

  Raises:
    ValueError: the sweeps differ in one of ``TOGETHER_SAME`` or in their scene.
  """
  labels = list(configs)
  first = configs[labels[0]]
  for k in labels[1:]:
    for f in TOGETHER_SAME:
      if getattr(configs[k], f) != getattr(first, f):
        raise ValueError(f"run_together: {k}: {f} differs from {labels[0]}'s")
  planned = {k: plan(c) for k, c in configs.items()}
  scenes = {k: scene_config(configs[k], planned[k]) for k in labels}
  scene = scenes[labels[0]]
  if any(s != scene for s in scenes.values()):
    raise ValueError("run_together: the sweeps need one scene (the same mazes)")
  dim = planner_dim(planned[labels[0]], scene)
  columns = results_lib.columns(dim)
  done = {}
  for k in labels:
    out = Path(outs[k])
    files_lib.out_folder(out, "--out")
    if not (out / "sweep.json").exists():
      check_starts(configs[k], planned[k], scene)
    done[k] = results_lib.complete_chunks(configs[k], results_lib.prepare_folder(
        out, configs[k], scene, dim))
  todo = [c for c in range(first.n_chunks) if any(c not in done[k] for k in labels)]
  size = first.chunk
  part = {c: {k: planned[k][c * size:(c + 1) * size] for k in labels} for c in todo}
  if not quiet:
    print(f"sweeps {', '.join(labels)} together: {first.instances} instances each in "
          f"{len(todo)} call(s) of {len(labels)} x {size} lanes; backend {first.backend}",
          file=sys.stderr)
  runner = runner_lib.runner_for(rollout_config(first, scene)) if todo else None
  ran = []

  def write(i: int, batch, met: dict, _trace) -> None:
    c = todo[i]
    lane = 0
    for k in labels:
      rows = [results_lib.row_cells(p, met, lane + j) for j, p in enumerate(part[c][k])]
      lane += len(part[c][k])
      if c not in done[k]:
        _append_rows(Path(outs[k]) / "results.csv", columns, rows)
    ran.append(c)

  calls = (batches_lib.make(scene, [p for k in labels for p in part[c][k]], len(labels) * size,
                            first.source) for c in todo)
  lanes = sum(len(v) for c in todo for v in part[c].values())
  with progress_lib.Progress(max(lanes, 1), unit="instances", label="sweeps ",
                             enabled=not quiet and bool(todo)) as bar:
    if todo:
      runner.run_batches(calls, on_batch=write,
                         on_progress=lambda i, n, force: bar.update(n, force=force))
  n_prog = runner.programs if runner is not None else 0
  out_results = {}
  for k in labels:
    complete, summary = _finish(configs[k], Path(outs[k]), dim, True, n_prog)
    out_results[k] = SweepResult(Path(outs[k]), tuple(c for c in ran if c not in done[k]),
                                 tuple(sorted(done[k])), n_prog, complete, summary)
  return out_results


def main(args: argparse.Namespace) -> int:
  """``mjx-explorer sweep CONFIG.toml [--out DIR] [--quiet]``; several hosts: see ``sharding``."""
  sharding.initialize_from_env()
  config = scenes_lib.load_sweep(args.config, getattr(args, "scene", None))
  try:
    result = run(config, args.out, quiet=args.quiet)
  except KeyboardInterrupt:
    return files_lib.interrupted("finished chunks are in results.csv")
  return 0 if result.complete else 1
