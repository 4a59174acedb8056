"""The raw data of the generated tables (``study.doc_tables``): readers of the committed files
under docs/ (.csv, .json, either gzipped), a meta's ``data`` as labelled paths, and the small
conversions every renderer shares. The renderers of other modules (``study.fidelity``,
``study.mazes3d``, ``study.tune_compare``) import this module, not the registry, so that the
registry's imports of them run one way.
"""

from __future__ import annotations

import csv
import gzip
import io
import json
import math
from pathlib import Path
from typing import Mapping, Sequence

from mjx_explorer.study import stats

PROFILE_GAINS = {(1000.0, 1000.0): "high", (300.0, 300.0): "low", (1000.0, 300.0): "self-tuning"}
"""A sweep row's profile from its (k_max, k_min) columns (``params.PROFILES``)."""
PROFILE_ORDER = ("high", "low", "self-tuning")


def read_bytes(path: Path) -> bytes:
  raw = path.read_bytes()
  return gzip.decompress(raw) if path.suffix == ".gz" else raw


def read_csv(path: Path) -> list[dict[str, str]]:
  return list(csv.DictReader(io.StringIO(read_bytes(path).decode("utf-8"))))


def read_json(path: Path):
  return json.loads(read_bytes(path).decode("utf-8"))


def labelled(root: Path, meta: Mapping) -> list[tuple[str, Path]]:
  """``meta["data"]`` as (label, path) pairs: a list of paths, one path, or a string
  ``label=path, label=path`` (label "" where none is given)."""
  data = meta["data"]
  items = [d.strip() for d in data.split(",")] if isinstance(data, str) else list(data)
  pairs = [d.split("=", 1) if "=" in d else ("", d) for d in items]
  return [(label, root / rel) for label, rel in pairs]


def paths(root: Path, meta: Mapping) -> list[Path]:
  """The data paths of a meta, in order (labels dropped)."""
  return [p for _, p in labelled(root, meta)]


def num(x) -> float:
  """A cell as a float (nan where it is empty or not a number)."""
  try:
    return float(x)
  except (TypeError, ValueError):
    return math.nan


def mean(vals: Sequence[float]) -> float:
  """The mean of the finite values (nan where there are none)."""
  v = [x for x in vals if math.isfinite(x)]
  return sum(v) / len(v) if v else math.nan


def rate(k: int, n: int) -> str:
  """``k/n = p % [lo, hi]``: a success rate with its Wilson 95 % interval."""
  lo, hi = stats.wilson(k, n)
  return f"{k}/{n} = {100 * k / max(n, 1):.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"
