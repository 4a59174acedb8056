"""Calibration: ``mjx-explorer calibrate CONFIG.toml`` fits physics to the paper's Fig. 6.

Experiment 1 of Kato et al. 2022 (maze 1, Fig. 6; docs/FACTS.md): every profile completes,
with the CT, ED, F_avg and dx_max of ``PAPER``. A candidate is one value of each factor (a
world field of ``configs.WORLD_KEYS`` or a physics ``Params`` field) within its plausible
range; it runs the three profiles from ``starts`` randomised starts each (the same starts
and noise seeds for every candidate: common random numbers; the world factors and their
physical ranges are those of ``fields.TABLE``), and its distance is

  D = w_complete (1 - P_all) + sum_m w_m mean_profiles |mean_m - paper_m| / paper_m,

P_all = p_high p_low p_self (success rates; independent trials, as the paper's three runs),
the metrics m of CT, ED, F_avg, dx_max averaged over the profile's successes (F_avg and
dx_max over all its starts when none succeeds; CT and ED then count an error of 1).

Search: a Latin hypercube over the factor box (``design``: scipy.stats.qmc by default; space-filling, no
gradient through aborts and contact needed), then ``rounds - 1`` refinements, each a new
hypercube in a box around the best candidate so far, ``refine`` times smaller per round;
the baseline (the base scene, no factor changed) runs first. Each candidate's row is
appended to history.csv when its batch finishes (a kill loses at most the batch in
flight); the same command resumes from the history, refusing a changed config.

Files in the out folder: calibrate.json (normalised config, hash), history.csv,
report.md, scene.toml (the best candidate as a scene preset; also ``scene_out``).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import sys
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from mjx_explorer import user_input
from mjx_explorer import params as params_lib
from mjx_explorer.user_input import REQUIRED, Field, error
from mjx_explorer.study import configs as configs_lib
from mjx_explorer.study import design as design_lib
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.study import results as results_lib
from mjx_explorer.study import scenes as scenes_lib
from mjx_explorer.study import stats
from mjx_explorer.world import limits
from mjx_explorer.world import fields as fields_lib
from mjx_explorer.world import catalog

PAPER: dict[str, dict[str, float]] = {
    "high": {"ct": 31.0, "ed": 1.16, "f_avg": 23.0, "dx_max": 0.04},
    "low": {"ct": 36.0, "ed": 1.13, "f_avg": 18.0, "dx_max": 0.10},
    "self-tuning": {"ct": 32.0, "ed": 1.13, "f_avg": 11.0, "dx_max": 0.04},
}
"""Fig. 6 of the paper (docs/FACTS.md): one trial per profile, all three completed."""

METRICS = ("ct", "ed", "f_avg", "dx_max")
PROFILES = tuple(PAPER)

SCHEMA: user_input.Schema = {
    "name": Field("str", None, nonempty=True), "seed": Field("int", 0, lo=0),
    "robot": Field("choice", "peg", choices=configs_lib.ROBOTS),
    "duration": Field("num", 60.0, positive=True, unit="s", hi=limits.MAX_DURATION,
                      hi_why=limits.MAX_DURATION_WHY),
    "maze": Field("str", "maze1", nonempty=True),
    "starts": Field("int", 8, lo=1), "candidates": Field("int", 16, lo=1),
    "rounds": Field("int", 1, lo=1), "refine": Field("num", 0.35, positive=True),
    "batch": Field("int", 1, lo=1),
    "design": Field("choice", "lhs", choices=design_lib.DESIGNS,
                    unit="lhs: scipy.stats.qmc Latin hypercube (centred-discrepancy optimised); "
                         "sobol: scrambled Sobol; maximin: the former hand-written design"),
    "lateral": Field("range", (-0.006, 0.006)), "heading": Field("range", (-6.0, 6.0), hi=limits.MAX_HEADING,
                                                  hi_why=limits.MAX_HEADING_WHY),
    "scene": Field("str", None, what="a scene preset path", nonempty=True),
    "scene_out": Field("str", None, what="a file path", nonempty=True),
    "out": Field("str", None, what="a folder path", nonempty=True),
    "backend": configs_lib.backend_field(),
    "factors": Field("table", REQUIRED),
    "weights": Field("table", keys={"complete": Field("num", 1.0, nonneg=True),
                                    **{m: Field("num", 0.25, nonneg=True) for m in METRICS}})}
"""The keys of a calibration config (examples/calibrate_cpu.toml)."""


@dataclasses.dataclass(frozen=True)
class CalibrateConfig:
  """A validated calibration config (module docstring; examples/calibrate_cpu.toml)."""

  name: str
  seed: int
  robot: str
  duration: float
  maze: str
  starts: int
  candidates: int
  rounds: int
  refine: float
  batch: int
  lateral: tuple[float, float]
  heading: tuple[float, float]
  scene: scenes_lib.Scene | None
  scene_out: str | None
  out: str
  names: tuple[str, ...]
  lo: tuple[float, ...]
  hi: tuple[float, ...]
  weights: tuple[tuple[str, float], ...]
  source: str = "<config>"
  design: str = "lhs"
  backend: str = "mjx"  # the physics of every rollout (configs.default_backend when absent)

  def to_dict(self) -> dict:
    """What the results depend on (hashed; ``out`` and ``scene_out`` left out)."""
    return {"name": self.name, "seed": self.seed, "robot": self.robot,
            "duration": self.duration, "maze": self.maze, "starts": self.starts,
            "candidates": self.candidates, "rounds": self.rounds, "refine": self.refine,
            "batch": self.batch, "lateral": list(self.lateral), "heading": list(self.heading),
            "scene": None if self.scene is None else {"world": dict(self.scene.world),
                                                      "params": dict(self.scene.params)},
            "factors": {n: [a, b] for n, a, b in zip(self.names, self.lo, self.hi)},
            "weights": dict(self.weights),
            # only where not the former design: the hashes of configs made with it stay
            **({"design": self.design} if self.design != "maximin" else {}),
            # likewise: absent means MJX, the backend of every earlier calibration
            **({"backend": self.backend} if self.backend != "mjx" else {})}

  @property
  def hash(self) -> str:
    text = json.dumps(self.to_dict(), separators=(",", ":"), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _factor(name: str, v: Any, source: str) -> tuple[float, float]:
  field = f"factors.{name}"
  world = name in configs_lib.WORLD_KEYS
  if not world and (name not in params_lib.RULES or not params_lib.RULES[name].tunable
                    or name in scenes_lib.METHOD_FIELDS):
    known = ", ".join(configs_lib.WORLD_KEYS + tuple(
        k for k, r in params_lib.RULES.items() if r.tunable and k not in scenes_lib.METHOD_FIELDS))
    raise error(source, field, f"not a physics factor (known: {known})")
  lo, hi = user_input.check_range(v, source, field)
  if not lo < hi:
    raise error(source, field, f"empty range: lo {lo:g} >= hi {hi:g}")
  if world:
    for x in (lo, hi):
      user_input.check_world_value(name, x, source, field)
  else:
    problem = params_lib.check_bounds(name, lo, hi)
    if problem:
      raise error(source, field, problem)
  return lo, hi


def parse(data: Mapping, source: str = "<config>") -> CalibrateConfig:
  """A ``CalibrateConfig`` from a parsed TOML table; raises ``user_input.UserError`` (one line)."""
  c = user_input.check_schema(data, SCHEMA, source)
  name = Path(source).stem if c["name"] is None else c["name"]
  if not c["factors"]:
    raise error(source, "factors", "no factors: give name = [lo, hi] for at least one")
  _check_size(c, source)
  bounds = {k: _factor(k, v, source) for k, v in c["factors"].items()}
  try:
    catalog.geometry(c["maze"])
  except ValueError as err:
    raise error(source, "maze", str(err)) from None
  user_input.check_mazes([c["maze"]], source,
                           family={k: [*bounds.get(k, ())] for k in fields_lib.GEOMETRY_KEYS},
                           family_fields={k: f"factors.{k}" for k in fields_lib.GEOMETRY_KEYS})
  scene = None
  if c["scene"] is not None:
    try:
      scene = scenes_lib.load(c["scene"])
    except user_input.UserError as err:
      raise error(source, "scene", str(err)) from None
  return CalibrateConfig(
      name, c["seed"], c["robot"], c["duration"], c["maze"], c["starts"], c["candidates"],
      c["rounds"], c["refine"], c["batch"], c["lateral"], c["heading"], scene, c["scene_out"],
      c["out"] or f"runs/{name}", tuple(bounds), tuple(b[0] for b in bounds.values()),
      tuple(b[1] for b in bounds.values()), tuple(sorted(c["weights"].items())), source,
      c["design"], c["backend"] or configs_lib.default_backend())


def _check_size(c: Mapping[str, Any], source: str) -> None:
  """A calibration whose instances or design would not fit in memory, or whose batch is
  more than a round holds, is refused before any file (issue 26: a huge ``candidates``
  was a traceback after the manifest was written)."""
  per = 3 * c["starts"]  # the three profiles' starts of one candidate
  user_input.check_memory(per, user_input.PLANNED_BYTES, source, "starts",
                          "instances per candidate")
  user_input.check_memory((c["candidates"] + 1) * per, user_input.PLANNED_BYTES, source,
                          "candidates", "instances per round")
  user_input.check_memory(c["candidates"] ** 2 * len(c["factors"]), 8, source, "candidates",
                          "pairwise terms of the design (quadratic in the candidates)")
  if c["batch"] > c["candidates"] + 1:
    raise error(source, "batch", f"{c['batch']} candidates per compiled batch, more than a "
                f"round holds (candidates + 1 = {c['candidates'] + 1}, with the baseline); the "
                "rest would be padding: lower it")


def load(path: str | Path) -> CalibrateConfig:
  return parse(user_input.read_toml(path), str(path))


# ----------------------------------------------------------------------------- objective


def profile_stats(success: np.ndarray, met: Mapping[str, np.ndarray]) -> dict[str, float]:
  """Success rate and the metric means of one profile's starts (module docstring)."""
  success = np.asarray(success, bool)
  out = {"p": float(success.mean()) if success.size else 0.0, "n": int(success.size),
         "k": int(success.sum())}
  for m in METRICS:
    v = np.asarray(met[m], float)
    sel = v[success] if success.any() else (v if m in ("f_avg", "dx_max") else v[:0])
    sel = sel[np.isfinite(sel)]
    out[m] = float(sel.mean()) if sel.size else float("nan")
  return out


def distance(per_profile: Mapping[str, Mapping[str, float]],
             weights: Mapping[str, float]) -> dict[str, float]:
  """D and its parts: ``complete`` = 1 - P_all, and each metric's mean normalised error."""
  p_all = float(np.prod([per_profile[p]["p"] for p in PROFILES]))
  parts = {"p_all": p_all, "complete": 1.0 - p_all}
  total = weights["complete"] * parts["complete"]
  for m in METRICS:
    errs = []
    for p in PROFILES:
      v = per_profile[p][m]
      errs.append(1.0 if not np.isfinite(v) else abs(v - PAPER[p][m]) / PAPER[p][m])
    parts[m] = float(np.mean(errs))
    total += weights[m] * parts[m]
  parts["distance"] = float(total)
  return parts


# ----------------------------------------------------------------------------- candidates


def values_of(config: CalibrateConfig, u: np.ndarray) -> dict[str, float]:
  """Factor values of a unit-cube point (latency rounded: it indexes the delay line)."""
  v = {n: float(lo + x * (hi - lo)) for n, lo, hi, x in zip(config.names, config.lo, config.hi, u)}
  if "latency" in v:
    v["latency"] = float(round(v["latency"]))
  return v


def round_points(config: CalibrateConfig, r: int, best_u: np.ndarray | None) -> np.ndarray:
  """The unit-cube points of round ``r`` (0: the whole box; later: around ``best_u``)."""
  rng = np.random.default_rng([config.seed, r])
  pts = design_lib.points(config.design, rng, config.candidates, len(config.names))
  if r == 0 or best_u is None:
    return pts
  return design_lib.in_box(pts, best_u, 0.5 * config.refine ** r)


def planned(config: CalibrateConfig, values: Mapping[str, float] | None,
            first_index: int = 0) -> list[instances_lib.Planned]:
  """The three profiles x ``starts`` instances of one candidate (None: the baseline)."""
  values = dict(values or {})
  base = dict(config.scene.params) if config.scene else {}
  world = {k: v for k, v in values.items() if k in configs_lib.WORLD_KEYS}
  pvals = {**base, **{k: v for k, v in values.items() if k not in configs_lib.WORLD_KEYS}}
  starts = instances_lib.draw_starts([config.maze], config.starts, config.seed,
                                     config.lateral, config.heading)
  out = []
  for j, profile in enumerate(PROFILES):
    p = params_lib.to_dict(params_lib.make(profile, **pvals))
    for s, inst in enumerate(starts):
      inst = scenes_lib.apply_instance(dataclasses.replace(inst, **world), config.scene)
      out.append(instances_lib.Planned(first_index + len(out), inst,
                                       tuple((k, float(np.float32(v))) for k, v in p.items()),
                                       cell=j, label=profile))
  return out


def history_columns(config: CalibrateConfig) -> tuple[str, ...]:
  per = tuple(f"{p}_{m}" for p in PROFILES for m in ("k", "n") + METRICS)
  return (("round", "candidate", *config.names, "distance", "p_all")
          + tuple(f"err_{m}" for m in METRICS) + per + ("wall_s",))


def history_row(config: CalibrateConfig, r: int, cand: int, values: Mapping[str, float],
                per_profile: Mapping[str, Mapping[str, float]], wall_s: float) -> list:
  """One history.csv row (``history_columns``) of a finished candidate."""
  d = distance(per_profile, dict(config.weights))
  row = [r, cand, *[values.get(n, float("nan")) for n in config.names], d["distance"],
         d["p_all"], *[d[m] for m in METRICS]]
  for p in PROFILES:
    row += [per_profile[p]["k"], per_profile[p]["n"], *[per_profile[p][m] for m in METRICS]]
  return row + [wall_s]


def split_stats(config: CalibrateConfig, met: Mapping[str, np.ndarray],
                offset: int) -> dict[str, dict[str, float]]:
  """Per-profile statistics of the candidate whose lanes start at ``offset``."""
  from mjx_explorer.loop import metrics as metrics_lib
  out = {}
  for j, p in enumerate(PROFILES):
    sl = slice(offset + j * config.starts, offset + (j + 1) * config.starts)
    ok = np.asarray(met["outcome"])[sl] == metrics_lib.OUTCOMES.index("success")
    out[p] = profile_stats(ok, {m: np.asarray(met[m])[sl] for m in METRICS})
  return out
