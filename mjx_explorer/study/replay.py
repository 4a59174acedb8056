"""One sweep row rebuilt from results.csv and sweep.json, and run again at the sweep's width."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from mjx_explorer import params as params_lib
from mjx_explorer.user_input import UserError
from mjx_explorer.study import batches as batches_lib
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.study import results as results_lib
from mjx_explorer.study import sweep as sweep_lib
from mjx_explorer.loop import runner as runner_lib
from mjx_explorer.study.configs import WORLD_KEYS, SweepConfig, parse_sweep
from mjx_explorer.world import scene as scene_lib


@dataclasses.dataclass(frozen=True)
class Replay:
  """One sweep row rebuilt: the instance, its params, the scene, the duration, the row."""

  csv_path: Path
  index: int
  config: SweepConfig
  scene: scene_lib.SceneConfig
  planned: instances_lib.Planned
  row: dict[str, str]
  devices: dict | None = None  # the manifest's, where it has them


def parse_replay(spec: str) -> tuple[Path, int]:
  """``"runs/x/results.csv:12"`` -> (path, 12)."""
  path, sep, index = spec.rpartition(":")
  if not sep or not path or not index.isdigit():
    raise UserError(f"--replay {spec}: expected PATH:INDEX, e.g. runs/x/results.csv:12")
  return Path(path), int(index)


def load_replay(spec: str) -> Replay:
  """Rebuilds instance INDEX of a results.csv from its row and the sweep.json beside it."""
  path, index = parse_replay(spec)
  if not path.is_file():
    raise UserError(f"--replay {spec}: {path}: no such file")
  man_path = path.parent / "sweep.json"
  if not man_path.is_file():
    raise UserError(f"--replay {spec}: {man_path}: no such file (the sweep's manifest)")
  man = results_lib.read_manifest(man_path)
  results_lib.check_inputs(man_path, man)  # a maze edited since: the row's world is gone
  config = parse_sweep(man["config"], str(man_path))
  results, _ = results_lib.read_results(path, dim=None)  # a 3-D sweep's header too
  if index not in results.lines:
    raise UserError(f"--replay {spec}: index {index} not in {path} ({len(results.lines)} rows)")
  row = dict(zip(results.header, results_lib.parse_line(results.lines[index])))
  check_provenance(spec, man_path, config, row, index)
  inst = instances_lib.Instance(row["maze"], float(row["lateral"]), float(row["heading"]),
                                seed=int(row["seed"]),  # a column added since: the nominal
                                **{k: float(row[k]) if row.get(k) else None for k in WORLD_KEYS})
  values = tuple((k, float(np.float32(row[k]))) for k in params_lib.FIELDS)
  planned = instances_lib.Planned(index, inst, values, cell=int(row["cell"]),
                                  chunk=int(row["chunk"]))
  return Replay(path, index, config, scene_of(man, config), planned, row, man.get("devices"))


def scene_of(man: dict, config: SweepConfig) -> scene_lib.SceneConfig:
  """The scene a sweep compiled, from its manifest (``results.manifest``'s ``scene``)."""
  s = man["scene"]
  return scene_lib.SceneConfig(robot=s["robot"], n_walls=int(s["n_walls"]),
                               n_clutter=int(s["n_clutter"]), window=config.window,
                               window_every=config.window_every,  # a windowed sweep's too
                               floor=bool(s.get("floor", False)),
                               wall_geom=s.get("wall_geom", "capsule"),  # box: clutter
                               peg=s.get("peg", "capsule"),
                               cone=s.get("cone", "pyramidal"))  # absent: MuJoCo's default


def check_provenance(spec: str, man_path: Path, config: SweepConfig, row: dict[str, str],
                     index: int) -> None:
  """Refuses a row that the manifest's config does not plan: a results.csv copied beside
  another sweep's sweep.json (same index, other instance) would otherwise replay a world the
  row never ran in and report it as the sweep's. The config's plan is deterministic (no
  compile), so row ``index`` must carry exactly the planned instance and Params cells."""
  from mjx_explorer.study import sweep as sweep_lib  # noqa: PLC0415 (sweep imports much)
  planned = sweep_lib.plan(config)
  if index >= len(planned):
    raise UserError(f"--replay {spec}: row {index}: the config of {man_path} plans "
                    f"{len(planned)} instances; the results file belongs to another sweep")
  names = results_lib.columns()
  expected = dict(zip(names, results_lib.instance_cells(planned[index])))
  for k, want in expected.items():
    if k in row and row[k] != want:
      raise UserError(f"--replay {spec}: column {k} is {row[k]!r}, but the config of "
                      f"{man_path} plans {want!r} for row {index}: the results file belongs "
                      "to another sweep (replay a row beside its own sweep.json)")


def run_replay(rep: Replay, trace_every: int = 20, progress: bool = False):
  """Runs the replayed instance alone, in a batch as wide as the sweep's chunk; (metrics, trace).

  Every lane holds the instance: XLA compiles a batch of B lanes into a program whose floats
  depend on B (the same instance gives other last bits at B = 2, 32 or 64, and a contact-rich
  episode then other outcomes), not on the lane, nor on recording a trace. At the sweep's
  width the replay is bitwise the sweep's row (same backend and device count: the lanes
  are sharded over the devices as the sweep's were); it costs one chunk's compute.
  """
  cfg = dataclasses.replace(sweep_lib.rollout_config(rep.config, rep.scene),
                            trace_every=trace_every)
  batch = batches_lib.make(rep.scene, [rep.planned], rep.config.chunk, rep.config.source)
  return runner_lib.runner_for(cfg).run_batch(batch, progress="replay " if progress else False)
