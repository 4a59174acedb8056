"""The sweep and tuning configs: their schemas (``user_input.Field`` tables) and typed forms.

``SWEEP`` and ``TUNE`` declare every key a TOML file may hold, with its kind, default and
limits; ``user_input.check_schema`` applies them, the ``user_input.param_*`` helpers check the Params
sections against ``params.RULES``, and the cross-field rules follow here. Every failure is
one line ``<source>: <field>: <problem>`` (``user_input.UserError``).
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
from pathlib import Path
from typing import Any, Mapping

from mjx_explorer import user_input
from mjx_explorer import params as params_lib
from mjx_explorer.user_input import REQUIRED, Field, Range, error
from mjx_explorer.loop import differentiable
from mjx_explorer.planning import select
from mjx_explorer.world import limits
from mjx_explorer.world import robot as robot_lib
from mjx_explorer.world import scene as scene_lib
from mjx_explorer.world import fields as fields_lib

ROBOTS = ("panda", "peg")
BACKENDS = ("mjx", "c")
"""Physics backends (``rollout.RolloutConfig.backend``; ``c`` is MuJoCo C, experimental)."""
C_EQUIVALENT_CONES: tuple[str, ...] = ()
"""The friction cones under which the C backend passes its equivalence sweep on the issue's
Panda sample (scripts/backend_equivalence.py, docs/BENCHMARKS.md "C physics backend"); none
yet. Under the default pyramidal cone it fails: the two engines orient each contact's
friction pyramid differently (docs/FIDELITY.md M15), and MJX's capsule-box collision drops
grazing contacts MuJoCo C finds. Under the elliptic cone seed 25 failed ``passed`` by one
outcome (session 14), and the fresh seed 26 failed ``equivalence.passed_spread``, registered
before it ran (2 outcomes changed against the four probes' largest 1; session 15).
"""


def default_backend(platform: str | None = None, cone: str = "pyramidal",
                    window: int = 0) -> str:
  """The one default of ``backend`` (run, sweep, calibrate, census, tune): ``"c"`` on a CPU
  for a scene whose friction ``cone`` is one the C backend's equivalence holds under
  (``C_EQUIVALENT_CONES``) and that holds every wall (``window`` 0: the window is MJX's);
  else ``"mjx"``; ``"mjx"`` on a GPU. Configs without a cone (tune, calibrate, census) are
  pyramidal.

  ``platform``: jax's platform (``"cpu"``, ``"gpu"``, ...); None asks jax, but only when the
  answer could matter (jax's backend is not created for a cone outside
  ``C_EQUIVALENT_CONES``).
  """
  if cone not in C_EQUIVALENT_CONES or window:
    return "mjx"
  if platform is None:
    import jax  # noqa: PLC0415
    platform = jax.default_backend()
  return "c" if platform == "cpu" else "mjx"


def backend_field() -> Field:
  """The ``backend`` key of every config that runs rollouts (its default: ``default_backend``)."""
  return Field("choice", None, choices=BACKENDS, absent="default_backend(): c on a CPU under "
               "a cone in C_EQUIVALENT_CONES without the window, else mjx",
               unit="physics: mjx, or c = MuJoCo C under the same JAX controller "
               "(experimental, no window; loop/backend_c.py)")
ESTIMATORS = ("grad", "zeroth", "blend", "es")
"""Gradient estimators of ``tune`` (study/tune.py): pathwise, randomised smoothing on the exact
planner, Suh et al. (2022)'s alpha-order blend of the two, evosax evolution strategies."""
ES_STRATEGIES = ("open_es", "cma_es")
"""evosax strategies of estimator "es" (``evosax.algorithms.Open_ES`` / ``CMA_ES``)."""
OPTIMIZERS = ("adam", "sgd")
WORLD_KEYS = fields_lib.KEYS
"""Per-instance world fields: ``[world]`` ranges or ``[grid]`` values (``fields.TABLE``)."""
GEN_ANY = user_input.GEN_ANY
GENERATOR_KEYS = user_input.GENERATOR_KEYS
"""Options of ``catalog.generate`` a tuning set's ``generator`` table may give."""

_RANGE0 = Field("range", (0.0, 0.0))
_LATERAL = Field("range", (0.0, 0.0), unit="m, start offset across the channel")
_HEADING = Field("range", (0.0, 0.0), unit="deg, start heading offset",
                 hi=limits.MAX_HEADING, hi_why=limits.MAX_HEADING_WHY)
_DURATION = dict(hi=limits.MAX_DURATION, hi_why=limits.MAX_DURATION_WHY)


def _world_field(f: fields_lib.WorldField) -> Field:
  """A world field's ``[world]`` key: a uniform range [lo, hi] (``WorldField.draw``)."""
  nominal = ("each maze's own" if f.nominal is None else
             f"the nominal {f.nominal:g}{'' if f.unit == '-' else ' ' + f.unit}")
  unit = "" if f.unit == "-" else f"{f.unit}, "
  return Field("range", None, positive=f.lo >= 0.0,
               unit=f"{unit}{f.help}; physical range {f.range_text()}", absent=nominal)


_WORLD = {"mazes": Field("mazes", ("maze1",), nonempty=True, any_gen=True),
          "lateral": _LATERAL, "heading": _HEADING,
          **{f.name: _world_field(f) for f in fields_lib.TABLE}}

WINDOW: user_input.Schema = {
    "window": Field("int", 0, lo=0, unit="wall slots; 0 = a slot per wall (full scene); "
                    "opt-in, 16 passes the CPU equivalence sweep: docs/BENCHMARKS.md"),
    "window_every": Field("int", 20, lo=1, unit="control steps between refreshes")}
"""The wall window of the scene (``scene.SceneConfig.window``/``window_every``)."""

CONE = Field("choice", "pyramidal", choices=scene_lib.CONES,
             unit="MuJoCo's friction cone; elliptic: isotropic, and MJX and MuJoCo C agree "
                  "under it (docs/FIDELITY.md H15)")
"""The scene's friction cone (``scene.SceneConfig.cone``)."""

SWEEP: user_input.Schema = {
    "name": Field("str", None, absent="the file's stem"), "seed": Field("int", 0, lo=0),
    "instances": Field("int", REQUIRED, lo=1),
    "chunk": Field("int", None, lo=1, absent="instances (one batch)"),
    "robot": Field("choice", "panda", choices=ROBOTS),
    "peg": Field("choice", "capsule", choices=robot_lib.PEG_SHAPES,
                 unit="the peg's collision shape; prism: the paper's flat-ended cylinder "
                      "(world/robot.py, docs/FIDELITY.md H12)"),
    "duration": Field("num", 60.0, positive=True, unit="s", **_DURATION),
    "planner": Field("choice", "paper", choices=select.NAMES),
    "backend": backend_field(),
    "cone": CONE,
    "out": Field("str", None, what="a folder path", nonempty=True, absent="runs/<name>"),
    **WINDOW,
    "params": Field("table", {}), "grid": Field("table", {}), "random": Field("table", {}),
    "world": Field("table", keys=_WORLD)}
"""The keys of a sweep config (examples/sweep_small.toml)."""

_SET = {"mazes": Field("mazes", ()), "n_generated": Field("int", 0, lo=0),
        "seed": Field("int", None, lo=0, absent="the config's seed + 1 (train), + 2 (heldout)"),
        "generator": Field("table", {}, what="table of catalog.generate options ("
                           + ", ".join(GENERATOR_KEYS) + ")"),
        "starts": Field("int", 1, lo=1), "lateral": _LATERAL, "heading": _HEADING}

TUNE: user_input.Schema = {
    "name": Field("str", None, nonempty=True, absent="the file's stem"),
    "robot": Field("choice", "peg", choices=ROBOTS),
    "duration": Field("num", 4.0, positive=True, unit="s", **_DURATION), "seed": Field("int", 0, lo=0),
    "out": Field("str", None, what="a folder path", nonempty=True, absent="runs/<name>"),
    "estimator": Field("choice", "grad", choices=ESTIMATORS),
    "backend": backend_field(),
    "iterations": Field("int", 10, lo=1),
    "objective": Field("table", keys={"w_ct": Field("num", 10.0, nonneg=True),
                                      "w_ed": Field("num", 0.0, nonneg=True),
                                      "penalty": Field("num", 20.0, nonneg=True)}),
    "params": Field("table", {}),
    "tune": Field("table", {}, what="table of Params fields = bounds [lo, hi]"),
    "optimizer": Field("table", keys={"name": Field("choice", "adam", choices=OPTIMIZERS),
                                      "lr": Field("num", 0.05, positive=True)}),
    "grad": Field("table", keys={"temperature": Field("num", differentiable.TEMPERATURE, positive=True),
                                 "block": Field("int", 0, lo=0),
                                 "truncate": Field("int", 0, lo=0),
                                 "clip": Field("num", 0.0, nonneg=True)}),
    "es": Field("table", keys={"population": Field("int", 8, lo=1),
                               "sigma": Field("num", 0.05, positive=True),
                               "strategy": Field("choice", "open_es", choices=ES_STRATEGIES)}),
    "zeroth": Field("table", keys={
        "pairs": Field("int", 2, lo=1, unit="antithetic pairs per training instance"),
        "sigma": Field("num", 0.05, positive=True, hi=1.0,
                       hi_why="a fraction of each bound range",
                       unit="smoothing std, normalised units")}),
    "blend": Field("table", keys={
        "gamma": Field("num", 1.0, positive=True,
                       unit="tolerated bias of the blend, J per normalised unit"),
        "delta": Field("num", 0.05, positive=True, hi=0.5,
                       hi_why="the confidence level is 1 - delta",
                       unit="confidence interval of the zeroth-order estimate")}),
    "train": Field("table", keys=_SET), "heldout": Field("table", keys=_SET),
    "world": Field("table", {})}
"""The keys of a tuning config (examples/tune_small.toml)."""


# ----------------------------------------------------------------------------- sweep


@dataclasses.dataclass(frozen=True)
@fields_lib.declare(Range | None)
class SweepConfig:
  """A validated sweep config (see ``study.sweep`` and examples/sweep_small.toml).

  Attributes:
    name: label of the sweep. seed: base seed of every instance's RNG.
    instances: total number of instances. chunk: instances per compiled batch.
    robot: ``"panda"`` or ``"peg"``. duration: episode time limit, s.
    out: results folder (the CLI's --out overrides it).
    params: fixed values ``(name, value)``, optionally ``("profile", name)``.
    grid: ``(name, values)``: the cartesian product, in listing order (``Params`` fields,
      ``profile`` or ``WORLD_KEYS``: per-instance world values).
    random: ``(name, (lo, hi))``: uniform per instance.
    mazes: maze specs: shipped name, path, ``gen:<seed>`` or ``gen:*`` (one per instance).
    lateral: start offset range, m. heading: start heading range, deg.
    source: the file it came from (for messages).
    planner: a name of ``planning.select.TABLE`` (``RolloutConfig.planner``; with
      ``"switch"`` the grid or params choose per instance through ``variant`` 0/1).
    window, window_every: the wall window (``WINDOW``).
    backend: the physics, ``"mjx"`` or ``"c"`` (``RolloutConfig.backend``).
    peg: the peg's collision shape (``robot.PEG_SHAPES``, ``scene.SceneConfig.peg``).
    Then one attribute per world field of ``fields.TABLE`` (friction, solref_timeconst, ...,
    floor_gap): its ``[world]`` range (lo, hi), or None for the nominal (each maze's own for
    the family).
  """

  name: str
  seed: int
  instances: int
  chunk: int
  robot: str
  duration: float
  out: str
  params: tuple[tuple[str, Any], ...]
  grid: tuple[tuple[str, tuple], ...]
  random: tuple[tuple[str, Range], ...]
  mazes: tuple[str, ...]
  lateral: Range
  heading: Range
  source: str = "<config>"
  planner: str = "paper"
  window: int = 0
  window_every: int = 20
  backend: str = "mjx"
  peg: str = "capsule"
  cone: str = "pyramidal"

  @property
  def n_chunks(self) -> int:
    return -(-self.instances // self.chunk)

  @property
  def combos(self) -> list[dict[str, Any]]:
    """Grid combinations in order (the last grid key varies fastest)."""
    names = [k for k, _ in self.grid]
    return [dict(zip(names, vals)) for vals in itertools.product(*(v for _, v in self.grid))]

  @property
  def n_cells(self) -> int:
    return len(self.combos) * len(self.mazes)

  def cell(self, c: int) -> tuple[dict[str, Any], str]:
    """(grid combination, maze spec) of cell ``c``."""
    return self.combos[c // len(self.mazes)], self.mazes[c % len(self.mazes)]

  def to_dict(self) -> dict:
    """The normalised config (defaults filled, ``out`` and ``source`` left out): hashed."""
    world = {"mazes": list(self.mazes), "lateral": list(self.lateral),
             "heading": list(self.heading)}
    for k in WORLD_KEYS:
      if getattr(self, k) is not None:
        world[k] = list(getattr(self, k))
    return {"name": self.name, "seed": self.seed, "instances": self.instances,
            "chunk": self.chunk, "robot": self.robot, "duration": self.duration,
            "planner": self.planner, "params": dict(self.params),
            "grid": {k: list(v) for k, v in self.grid},
            "random": {k: list(v) for k, v in self.random}, "world": world,
            # only where set: the hash of a full-scene sweep is that of earlier versions
            **({"window": self.window, "window_every": self.window_every}
               if self.window else {}),
            # likewise: absent means MJX, the backend of every earlier sweep
            **({"backend": self.backend} if self.backend != "mjx" else {}),
            # and absent means the capsule peg of every earlier sweep
            **({"peg": self.peg} if self.peg != "capsule" else {}),
            # and absent means MuJoCo's pyramidal cone of every earlier sweep
            **({"cone": self.cone} if self.cone != "pyramidal" else {})}

  @property
  def hash(self) -> str:
    text = json.dumps(self.to_dict(), separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def parse_sweep(data: Mapping, source: str = "<config>") -> SweepConfig:
  """A ``SweepConfig`` from a parsed TOML (or manifest) table; raises ``user_input.UserError``."""
  c = user_input.check_schema(data, SWEEP, source)
  user_input.check_memory(c["instances"], user_input.PLANNED_BYTES, source, "instances",
                          "instances")
  if c["chunk"] is not None and c["chunk"] > c["instances"]:  # padding lanes, no more work
    raise error(source, "chunk", f"{c['chunk']} lanes per compiled batch, more than the "
                f"{c['instances']} instances; the rest would be padding: lower it or leave "
                "it out")
  name = Path(source).stem if c["name"] is None else c["name"]
  fixed = user_input.param_values(c["params"], source)
  world_grid = user_input.world_grid_values(c["grid"], c["world"], source)
  grid = user_input.param_grid({k: v for k, v in c["grid"].items() if k not in WORLD_KEYS},
                               source, fixed)
  order = list(c["grid"])
  grid = tuple(sorted(grid + world_grid, key=lambda kv: order.index(kv[0])))
  rand = user_input.param_ranges(c["random"], source, set(fixed) | set(dict(grid)))
  world = c["world"]
  for k in WORLD_KEYS:
    for v in world[k] or ():
      user_input.check_world_value(k, v, source, f"world.{k}")
  # the fields-that-are-read rule (user_input.IGNORED): a value the planner or robot does not
  # read (a reading under "robust", a variant outside "switch", ...) is refused
  user_input.check_read({"params": fixed, "grid": dict(grid), "random": dict(rand)}, source,
                        c["planner"], c["robot"])
  c["backend"] = c["backend"] or default_backend(cone=c["cone"], window=c["window"])
  if c["backend"] == "c" and c["window"]:
    raise error(source, "backend", "'c' holds every wall in its C models; the wall window "
                "(window > 0) is MJX's: set window = 0 or backend = \"mjx\"")
  # last, the mazes themselves (their geometry built): starts and the family's sizes
  user_input.check_mazes(
      world["mazes"], source, world["lateral"], "world.lateral",
      widths=list(world["channel_width"] or ()) + list(dict(world_grid).get("channel_width", ())),
      family={k: list(world[k] or ()) + list(dict(world_grid).get(k, ()))
              for k in fields_lib.GEOMETRY_KEYS},
      family_fields={k: ("grid." if k in dict(world_grid) else "world.") + k
                     for k in fields_lib.GEOMETRY_KEYS})
  return SweepConfig(
      name, c["seed"], c["instances"], c["chunk"] or c["instances"], c["robot"],
      c["duration"], c["out"] or f"runs/{name}", tuple(fixed.items()), grid, rand,
      world["mazes"], world["lateral"], world["heading"], source, c["planner"],
      window=c["window"], window_every=c["window_every"], backend=c["backend"], peg=c["peg"],
      cone=c["cone"], **{k: world[k] for k in WORLD_KEYS})


def load_sweep(path: str | Path) -> SweepConfig:
  """Reads and validates a sweep TOML file; raises ``user_input.UserError`` (one line)."""
  return parse_sweep(user_input.read_toml(path), str(path))


# ------------------------------------------------------------------------------ tune


@dataclasses.dataclass(frozen=True)
class MazeSet:
  """Training or held-out instances: mazes x starts.

  Attributes:
    mazes: shipped names, paths or ``gen:<seed>`` specs.
    n_generated: further generated mazes, seeds drawn from ``seed`` (``catalog.generate_many``).
    seed: seed of the generated mazes and of the start perturbations and noise seeds.
    generator: keyword options of ``catalog.generate`` (e.g. shorter segments), sorted pairs.
    starts: instances per maze, each with its own start offset, heading and noise seed.
    lateral: start offset range, m. heading: start heading range, deg.
  """

  mazes: tuple[str, ...] = ()
  n_generated: int = 0
  seed: int = 0
  generator: tuple[tuple[str, Any], ...] = ()
  starts: int = 1
  lateral: Range = (0.0, 0.0)
  heading: Range = (0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class Objective:
  """J = F_avg + w_ct CT / (L / v_ref) + w_ed ED / L + penalty (1 - success), per instance."""

  w_ct: float = 10.0
  w_ed: float = 0.0
  penalty: float = 20.0


@dataclasses.dataclass(frozen=True)
class TuneConfig:
  """A validated tuning config (see ``study.tune`` and examples/tune_small.toml).

  Attributes:
    base: every ``Params`` field (defaults < profile < [params]): fixed values and the start.
    names, lo, hi: tuned parameters and their bounds.
    lr: optimiser step size in normalised units (a fraction of each bound range).
    temperature, block: relaxed planner temperature and checkpoint block (0: automatic).
    truncate: steps between cuts of the backpropagated state (0: none). clip: largest norm
      of one instance's gradient (larger ones are scaled down; 0: no clipping).
    population, sigma: antithetic pairs and perturbation size (normalised) of ES (the
      evosax population is 2 x population). es_strategy: ``ES_STRATEGIES``.
    zeroth_pairs, zeroth_sigma: antithetic pairs per training instance and smoothing std
      (normalised) of the zeroth-order estimate ("zeroth" and "blend").
    gamma, delta: the blend's bias threshold and confidence (Suh et al. 2022, Sec. 4).
  """

  name: str
  robot: str
  duration: float
  seed: int
  out: str
  estimator: str
  iterations: int
  objective: Objective
  base: tuple[tuple[str, float], ...]
  names: tuple[str, ...]
  lo: tuple[float, ...]
  hi: tuple[float, ...]
  optimizer: str = "adam"
  lr: float = 0.05
  temperature: float = differentiable.TEMPERATURE
  block: int = 0
  truncate: int = 0
  clip: float = 0.0
  population: int = 8
  sigma: float = 0.05
  train: MazeSet = MazeSet()
  heldout: MazeSet = MazeSet()
  source: str = "<config>"
  world: tuple[tuple[str, float], ...] = ()  # fixed world fields of every instance (WORLD_KEYS)
  es_strategy: str = "open_es"
  zeroth_pairs: int = 2
  zeroth_sigma: float = 0.05
  gamma: float = 1.0
  delta: float = 0.05
  backend: str = "mjx"  # physics of the exact rollouts ("grad" and "blend": MJX only)

  @property
  def init(self) -> dict[str, float]:
    return dict(self.base)


def _maze_set(t: Mapping, key: str, source: str, default_seed: int) -> MazeSet:
  if not t["mazes"] and not t["n_generated"]:
    raise error(source, key, "no mazes: give mazes = [...] and/or n_generated > 0")
  user_input.check_memory((len(t["mazes"]) + t["n_generated"]) * t["starts"],
                          user_input.PLANNED_BYTES, source, f"{key}.starts", "instances")
  options = user_input.check_generator(t["generator"], source, f"{key}.generator")
  gen = tuple(sorted(options.items()))
  specs = list(t["mazes"]) + (["gen:0"] if t["n_generated"] else [])
  user_input.check_mazes(specs, source, t["lateral"], f"{key}.lateral", options)
  seed = default_seed if t["seed"] is None else t["seed"]
  return MazeSet(t["mazes"], t["n_generated"], seed, gen, t["starts"], t["lateral"],
                 t["heading"])


def _base(fixed: Mapping[str, Any], source: str) -> dict[str, float]:
  """Every Params field: defaults < profile (default self-tuning) < [params]."""
  values = user_input.param_values(fixed, source)
  profile = values.pop("profile", "self-tuning")
  try:
    return params_lib.to_dict(params_lib.make(profile, **values))
  except params_lib.ParamsError as err:
    field, problem = str(err).split(": ", 1)
    raise error(source, f"params.{field}", problem) from None


def parse_tune(data: Mapping, source: str = "<config>") -> TuneConfig:
  """A ``TuneConfig`` from a parsed TOML table; raises ``user_input.UserError``."""
  c = user_input.check_schema(data, TUNE, source)
  name = Path(source).stem if c["name"] is None else c["name"]
  base = _base(c["params"], source)
  user_input.check_read({"params": user_input.param_values(c["params"], source),
                         "tune": c["tune"]}, source, "paper", c["robot"], tuned=("tune",))
  backend = c["backend"] or default_backend()
  if backend == "c" and c["estimator"] in ("grad", "blend"):
    raise error(source, "backend", f"'c' (MuJoCo C) has no pathwise gradient; estimator "
                f"\"{c['estimator']}\" differentiates MJX: use backend \"mjx\" or estimator "
                "\"zeroth\" or \"es\"")
  if c["estimator"] in ("grad", "blend") and base["reading"] != 0:
    raise error(source, "params.reading", f"the relaxed planner of estimator "
                f"\"{c['estimator']}\" implements reading 0 only (use estimator \"zeroth\" "
                "or \"es\")")
  names, lo, hi = user_input.param_bounds(c["tune"], source)
  user_input.feasible_box(base, names, lo, hi, source)
  g = c["grad"]
  n_steps = int(round(c["duration"] / 0.001))
  if g["truncate"] and n_steps % g["truncate"]:
    raise error(source, "grad.truncate", f"{g['truncate']} does not divide the {n_steps} "
                f"control steps of duration {c['duration']:g} s")
  if g["block"] and (g["truncate"] or n_steps) % g["block"]:
    raise error(source, "grad.block", f"{g['block']} does not divide the "
                f"{g['truncate'] or n_steps} control steps of a backpropagated window")
  train = _maze_set(c["train"], "train", source, c["seed"] + 1)
  heldout = _maze_set(c["heldout"], "heldout", source, c["seed"] + 2)
  common = set(train.mazes) & set(heldout.mazes)
  if common:
    raise error(source, "heldout.mazes", f"{sorted(common)[0]} is also a training maze")
  if (train.n_generated and heldout.n_generated and train.seed == heldout.seed
      and train.generator == heldout.generator):
    raise error(source, "heldout.seed", "same generated mazes as the training set: use "
                "another seed")
  o, es = c["optimizer"], c["es"]
  n_train = (len(train.mazes) + train.n_generated) * train.starts
  if c["estimator"] == "es":  # 2P x the training instances in one program
    user_input.check_memory(2 * es["population"] * n_train, user_input.PLANNED_BYTES, source,
                            "es.population", "instances per ES iteration")
    if es["strategy"] == "cma_es" and es["population"] < 2:
      raise error(source, "es.population", "cma_es needs a population of >= 4 (2 pairs), "
                  f"got {2 * es['population']}")
  z, b = c["zeroth"], c["blend"]
  if c["estimator"] in ("zeroth", "blend"):  # 2 pairs x the training instances in one program
    user_input.check_memory(2 * z["pairs"] * n_train, user_input.PLANNED_BYTES, source,
                            "zeroth.pairs", "instances per zeroth-order estimate")
  return TuneConfig(
      name, c["robot"], c["duration"], c["seed"], c["out"] or f"runs/{name}", c["estimator"],
      c["iterations"], Objective(**c["objective"]), tuple(base.items()), names, lo, hi,
      o["name"], o["lr"], g["temperature"], g["block"], g["truncate"], g["clip"],
      es["population"], es["sigma"], train, heldout, source, _tune_world(c["world"], source),
      es["strategy"], z["pairs"], z["sigma"], b["gamma"], b["delta"], backend)


def _tune_world(table: Mapping, source: str) -> tuple[tuple[str, float], ...]:
  """A tuning config's ``[world]``: one value per world field (``WORLD_KEYS``)."""
  for k, v in table.items():
    if k not in WORLD_KEYS:
      raise error(source, f"world.{k}", f"unknown world field (expected {', '.join(WORLD_KEYS)})")
    if not user_input.is_num(v):
      raise error(source, f"world.{k}", f"must be a number, got {v!r}")
    user_input.check_world_value(k, float(v), source, f"world.{k}")
  return tuple(sorted((k, float(v)) for k, v in table.items()))


def load_tune(path: str | Path) -> TuneConfig:
  """Reads and validates a tuning TOML file; raises ``user_input.UserError`` (one line)."""
  return parse_tune(user_input.read_toml(path), str(path))
