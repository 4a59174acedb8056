"""Typed results of a sweep: the one declared CSV schema, the manifest, resume.

``results.csv`` holds one row per instance (``columns``): the instance columns, every
``Params`` field and every metric of ``rollout.metrics`` (outcome as text; vector metrics
split as ``x_final_x``, ``x_final_y``, and ``x_final_z`` in the sweep of a 3-D maze, whose
planner works on 3-vectors: ``columns(dim)``; the planar header is as it always was). Floats are the shortest text that round-trips their
dtype (float32 or 64), so equal text means bitwise-equal numbers. Each finished chunk is
appended at once (flushed and fsynced, through the file layer ``files``), so a killed sweep loses at most the chunk in flight;
``prepare_folder`` checks the manifest ``sweep.json`` and drops partial chunks on resume.
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import gzip
import io
import json
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from mjx_explorer import params as params_lib
from mjx_explorer.user_input import UserError
from mjx_explorer.loop import metrics as metrics_lib
from mjx_explorer.study import files
from mjx_explorer.study import integrity
from mjx_explorer.study.configs import SweepConfig
from mjx_explorer.world import fields as fields_lib
from mjx_explorer.world import scene as scene_lib

FORMAT = "mjx-explorer-sweep/2"  # 2: contact fields (walls at the instance friction)

WORLD_COLUMNS = tuple(f.column for f in fields_lib.TABLE)
"""One column per world field (``fields.TABLE``); an empty cell means the nominal value (the
maze's own, for the family)."""
INSTANCE_COLUMNS = (("index", "chunk", "cell", "maze", "lateral", "heading")
                    + tuple(f.column for f in fields_lib.FIRST) + ("seed",)
                    + tuple(f.column for f in fields_lib.LATER))
"""The instance columns: friction (a ``first`` field) sits before ``seed`` where it always
has, every later world field after it, a new one last."""


DIMS = (2, 3)
"""The planner's vector sizes (``loop.rollout.dim``): planar mazes 2, 3-D mazes 3."""


@functools.lru_cache(maxsize=2)
def metric_columns(dim: int = 2) -> tuple[str, ...]:
  """Scalar columns of ``rollout.metrics`` for planner vectors of size ``dim`` (vector
  metrics get _x, _y, ... suffixes: ``x_final`` has ``dim`` of them)."""
  import jax.numpy as jnp
  met = metrics_lib.summarize(metrics_lib.init(jnp.zeros(3), dim), np.int32(0), 0.001)
  cols = []
  for k, v in met.items():
    n = int(np.prod(np.shape(v)))
    cols += [k] if np.ndim(v) == 0 else [f"{k}_{'xyzw'[j]}" for j in range(n)]
  return tuple(cols)


WINDOW_COLUMNS = ("window_overflow",)
"""Refreshes of the wall window at which a wall within reach found no slot (0 without a
window; ``Runner.run`` always returns it, after the metrics)."""


def columns(dim: int = 2) -> tuple[str, ...]:
  """The header of a results.csv whose planner vectors have size ``dim`` (2: planar)."""
  return INSTANCE_COLUMNS + params_lib.FIELDS + metric_columns(dim) + WINDOW_COLUMNS


def fmt(x: Any) -> str:
  """Shortest text that round-trips the value in its own dtype ('nan' for NaN)."""
  if isinstance(x, (bool, np.bool_)):
    return str(bool(x))
  if isinstance(x, (int, np.integer)):
    return str(int(x))
  if isinstance(x, np.float32):
    return str(x)
  return repr(float(x))


def metric_cells(met: Mapping[str, np.ndarray], lane: int) -> list[str]:
  """The metric cells of lane ``lane`` of a metrics dict, in ``metric_columns`` order."""
  cells = []
  for k, v in met.items():
    x = np.asarray(v)[lane]
    if k == "outcome":
      cells.append(metrics_lib.OUTCOMES[int(x)])
    elif x.ndim:
      cells += [fmt(a) for a in x.reshape(-1)]
    else:
      cells.append(fmt(x[()]))
  return cells


def instance_cells(p) -> list[str]:
  """The instance and ``Params`` cells of a planned instance (``instances.Planned``)."""
  inst = p.instance
  world = lambda fs: ["" if getattr(inst, f.name) is None else repr(getattr(inst, f.name))
                      for f in fs]
  cells = [str(p.index), str(p.chunk), str(p.cell), inst.maze, repr(inst.lateral),
           repr(inst.heading), *world(fields_lib.FIRST), str(inst.seed),
           *world(fields_lib.LATER)]
  return cells + [str(np.float32(p.values[k])) for k in params_lib.FIELDS]


def row_cells(p, met: Mapping[str, np.ndarray], lane: int) -> list[str]:
  return instance_cells(p) + metric_cells(met, lane)


def csv_line(cells: Sequence[str]) -> str:
  buf = io.StringIO()
  csv.writer(buf, lineterminator="\n").writerow(cells)
  return buf.getvalue()


def parse_line(line: str) -> list[str]:
  return next(csv.reader([line]))


def write_csv(path: Path, header: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
  """A whole CSV file (header, then the rows' cells through ``fmt`` unless text)."""
  text = csv_line(header) + "".join(
      csv_line([c if isinstance(c, str) else fmt(c) for c in r]) for r in rows)
  files.write_atomic(path, text)


def read_table(path: Path) -> dict[str, np.ndarray]:
  """A results or history CSV, or its gzip (``.gz``: committed data), as typed columns:
  numbers as float64 ('' as NaN), text as str."""
  raw = Path(path).read_bytes()
  text = (gzip.decompress(raw) if Path(path).suffix == ".gz" else raw).decode("utf-8")
  rows = list(csv.reader(io.StringIO(text, newline="")))
  out = {}
  for j, name in enumerate(rows[0]):
    cells = [r[j] for r in rows[1:]]
    try:
      out[name] = np.array([float(c) if c else np.nan for c in cells], np.float64)
    except ValueError:
      out[name] = np.array(cells, dtype=str)
  return out


# ------------------------------------------------------------------------- results files


@dataclasses.dataclass(frozen=True)
class Results:
  """What a results.csv holds: its header and one text line per instance, by index."""

  header: tuple[str, ...]
  lines: dict[int, str]        # index -> line (with its newline)

  def rows(self) -> list[dict[str, str]]:
    return [dict(zip(self.header, parse_line(self.lines[i]))) for i in sorted(self.lines)]


def read_results(path: Path, config: SweepConfig | None = None,
                 dim: int | None = 2) -> tuple[Results, bool]:
  """Reads results.csv, dropping a truncated last line and the rows of incomplete chunks.

  Returns (results, repaired): ``repaired`` when something was dropped (the caller
  rewrites the file). Without ``config``, keeps every well-formed row (for replay).
  ``dim``: the planner's vector size the header must have been built with (``columns``);
  None accepts the header of any of ``DIMS`` (a reader that does not know the maze).

  Raises:
    UserError: a malformed row that is not the last, or a foreign header.
  """
  want = columns(2 if dim is None else dim)
  if not path.exists():
    return Results(want, {}), False
  text = path.read_text(encoding="utf-8")
  lines = text.split("\n")
  repaired = not text.endswith("\n") and text != ""
  lines = lines[:-1]  # the piece after the last newline: '' or a truncated line
  if not lines:
    return Results(want, {}), repaired
  header = tuple(parse_line(lines[0]))
  if dim is None and header in {columns(d) for d in DIMS}:
    want = header
  if header != want:
    raise UserError(f"{path}: header: columns differ from this version's "
                    f"({len(header)} vs {len(want)}); use another --out")
  kept: dict[int, str] = {}
  for n, line in enumerate(lines[1:], start=2):
    try:
      cells = parse_line(line)
      index = int(cells[0])
      ok = len(cells) == len(want) and index >= 0 and (
          config is None or index < config.instances)
    except (ValueError, IndexError, csv.Error, StopIteration):
      ok = False
    if not ok:
      if n == len(lines):
        repaired = True
        continue
      raise UserError(f"{path}: line {n}: malformed row; remove it or use another --out")
    if index in kept:
      repaired = True
      continue
    kept[index] = line + "\n"
  if config is not None:
    complete = {c for c in range(config.n_chunks) if all(
        i in kept for i in range(c * config.chunk, min((c + 1) * config.chunk, config.instances)))}
    partial = {i for i in kept if i // config.chunk not in complete}
    repaired |= bool(partial)
    kept = {i: v for i, v in kept.items() if i not in partial}
  return Results(header, kept), repaired


def complete_chunks(config: SweepConfig, results: Results) -> set[int]:
  return {i // config.chunk for i in results.lines}


write_atomic = files.write_atomic
append = files.append


def devices() -> dict:
  """The JAX backend and device count the sweep's chunks are sharded over (``sharding``)."""
  import jax
  return {"backend": jax.default_backend(), "count": jax.device_count()}


def manifest(config: SweepConfig, scene, dim: int = 2) -> dict:
  """sweep.json. ``devices`` records where the folder was started (not checked on resume);
  ``inputs`` the content hash of every file the config names and the versions
  (``integrity``), checked on resume and replay."""
  return {"format": FORMAT, "config_hash": config.hash, "config": config.to_dict(),
          "source": config.source, "n_chunks": config.n_chunks,
          # floor only where set: the manifests of sweeps without one stay as they were
          "scene": {"robot": scene.robot, "n_walls": scene.n_walls, "n_clutter": scene.n_clutter,
                    **({"floor": True} if scene.floor else {}),
                    **({"wall_geom": scene.wall_geom} if scene.wall_geom != "capsule" else {}),
                    **({"peg": scene.peg} if scene.peg != "capsule" else {}),
                    **({"cone": scene.cone} if scene.cone != "pyramidal" else {})},
          "columns": list(columns(dim)), "devices": devices(),
          # under the elliptic cone, which Newton Hessian MJX used (not checked on resume:
          # the two differ by float32 rounding); absent under the pyramid, where they are one
          **({"engine": engine()} if scene.cone == "elliptic" else {}),
          "inputs": integrity.inputs(config.to_dict())}


def engine() -> dict:
  """What the manifest of an elliptic-cone sweep records of MJX's solver: whether its Newton
  Hessian was summed per contact (``compat.elliptic_newton_gradient``, the default) or was
  MJX's own dense one (``MJX_EXPLORER_STOCK_ELLIPTIC=1``); ``scene.ELLIPTIC_HESSIAN``."""
  return {"elliptic_hessian": "per-contact" if scene_lib.ELLIPTIC_HESSIAN else "mjx"}


def check_inputs(path: Path, old: Mapping) -> None:
  """Refuses a manifest whose recorded inputs differ from today's files and versions (one
  line naming what changed). A manifest from before input hashes is let through with a note:
  its maze files cannot be checked."""
  import sys
  if "inputs" not in old:
    print(f"note: {path} predates input hashes: maze files and versions are not checked",
          file=sys.stderr)
    return
  problem = integrity.changed(old["inputs"], integrity.inputs(old.get("config", {})))
  if problem:
    raise UserError(f"{path}: {problem}; rows from before and after would mix: restore it "
                    "or use another --out")


def read_manifest(path: Path) -> dict:
  try:
    data = json.loads(path.read_text(encoding="utf-8"))
  except OSError as err:
    raise UserError(f"{path}: cannot read ({err.strerror})") from None
  except ValueError as err:
    raise UserError(f"{path}: not a sweep manifest ({err})") from None
  if not isinstance(data, dict) or data.get("format") != FORMAT:
    raise UserError(f"{path}: format: not a {FORMAT} manifest")
  return data


def prepare_folder(out: Path, config: SweepConfig, scene, dim: int = 2) -> Results:
  """Checks (or writes) sweep.json; returns the complete chunks' rows of results.csv (whose
  header must be ``columns(dim)``: ``dim`` the planner's vector size).

  Raises:
    UserError: the folder holds another sweep (different config hash or scene).
  """
  path = out / "sweep.json"
  new = manifest(config, scene, dim)
  if path.exists():
    old = read_manifest(path)
    if old.get("config_hash") != new["config_hash"]:
      was = str(old.get("config_hash"))[:12]
      raise UserError(f"{path}: config_hash: the folder holds a different sweep ({was} != "
                      f"{new['config_hash'][:12]} of {config.source}); use another --out")
    check_inputs(path, old)
    if old.get("scene") != new["scene"]:
      raise UserError(f"{path}: scene: the mazes changed since the sweep started "
                      f"({old.get('scene')} != {new['scene']}); use another --out")
  elif (out / "results.csv").exists():
    raise UserError(f"{out / 'results.csv'}: no sweep.json beside it; use another --out")
  out.mkdir(parents=True, exist_ok=True)
  if not path.exists():
    write_atomic(path, json.dumps(new, indent=1) + "\n")
  results, repaired = read_results(out / "results.csv", config, dim)
  if repaired:
    write_atomic(out / "results.csv", csv_line(results.header) + "".join(
        results.lines[i] for i in sorted(results.lines)))
  return results
