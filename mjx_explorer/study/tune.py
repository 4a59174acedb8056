"""Tuning the planner's gains and thresholds: ``mjx-explorer tune CONFIG.toml``.

The tuned parameters live in a normalised space, u_i = (p_i - lo_i) / (hi_i - lo_i) in [0, 1]
(the config's bounds), where one optax optimiser (Adam by default) descends the objective

  J = mean over instances of  F_avg + w_ct CT / (L / v_ref) + w_ed ED / L + penalty (1 - success)

(L: the maze's optimal path length, v_ref = 0.04 m/s the paper's v_constE, so CT / (L / v_ref)
is CT relative to the optimal time; an episode that does not pass the exit counts CT = the
horizon). Four estimators feed the same loop (``ESTIMATORS``; ``study.estimators`` has the
pure parts):

  ``"grad"``: pathwise, ``jax.grad`` through the MJX closed loop with the relaxed planner
    (``loop.differentiable.soft_rollout``: sigmoid gates of temperature T, soft metrics,
    checkpointed blocks of steps); per-instance gradients, non-finite ones counted and left out.
  ``"zeroth"``: randomised smoothing on the EXACT planner: the gradient of the Gaussian-smoothed
    objective J_sigma(u) = E J(project(u + sigma eps)), estimated from P antithetic pairs per
    training instance, each with its own direction eps_{k,i} ~ N(0, I) (sigma in normalised
    units: sigma (hi - lo) in each parameter's own), all 2 P n_train rollouts in one program:
    g = mean_{k,i} (J(u + sigma eps_{k,i}) - J(u - sigma eps_{k,i})) eps_{k,i} / (2 sigma).
  ``"blend"``: Suh et al. (ICML 2022)'s alpha-order gradient per parameter, alpha g_grad +
    (1 - alpha) g_zeroth with alpha from the empirical variances of both means under their
    confidence-interval rule (``estimators.alpha_of``): alpha = 0 (zeroth-order) where no
    pathwise sample is finite or where the two disagree by more than the tolerated bias gamma.
  ``"es"``: evosax (``estimators.Search``): OpenAI-ES (antithetic, centred ranks, the config's
    optax optimiser) or CMA-ES, a population of 2 P points each run on every training
    instance (exact planner); the strategy moves u itself (no optax step).

Budget: ``episodes_per_iteration`` counts the simulated episodes of one estimate, a backward
pass as the forward episode it replays (``grad``: 2 per instance, ``zeroth``: 2 P, ``blend``:
2 + 2 P, ``es``: 2 P).

After each update u is projected: each parameter into its bounds, then k_min <= k_max and
f_low < f_high < f_abort (``project``). Held-out mazes are evaluated with the exact planner
before (the starting values, by default the paper's) and after tuning.

Files in the out folder (nothing is written when the config is invalid):
  history.csv  one row per iteration: objective and success rate of the estimator at the
               iterate (zeroth, blend: the mean over the perturbed rollouts, an estimate of
               J_sigma; es: the population's mean), samples, non-finite samples, |g|, the
               parameters, the gradient (es: the step of the strategy's mean), and for
               blend the weight alpha_<name> of the pathwise gradient per parameter.
  tuned.json   every ``Params`` field (a flat table: ``mjx-explorer run --params tuned.json``,
               or a sweep config's ``[params]``).
  report.md    the objective before/after on the held-out and training mazes (exact planner).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import sys
import time
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np
import optax

from mjx_explorer import user_input
from mjx_explorer import params as params_lib
from mjx_explorer.loop import differentiable
from mjx_explorer.loop import metrics as metrics_lib
from mjx_explorer.loop import rollout as rollout_lib
from mjx_explorer.study import batches as batches_lib
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.study import configs as configs_lib
from mjx_explorer.study import estimators as est_lib
from mjx_explorer.study import files as files_lib
from mjx_explorer.study import results as results_lib
from mjx_explorer.study import scenes as scenes_lib
from mjx_explorer.study.configs import (MazeSet, Objective, TuneConfig, load_tune as load_config,
                                        parse_tune as parse_config)
from mjx_explorer.study.tune_space import (V_REF, feasible, finite_mean, from_unit,
                                           objective_value, params_at, project, project_values,
                                           to_unit)
from mjx_explorer.world import maze as maze_lib
from mjx_explorer.world import scene as scene_lib
from mjx_explorer.world import catalog

Config = TuneConfig
__all__ = ["Config", "MazeSet", "Objective", "parse_config", "load_config", "feasible",
           "project_values", "project", "to_unit", "from_unit", "Tuner", "run", "write"]


# ---------------------------------------------------------------------------- instances


@dataclasses.dataclass(frozen=True)
class Instances:
  """One set's instances: labels, path lengths (m) and stacked worlds and keys."""

  labels: tuple[str, ...]
  lengths: np.ndarray
  worlds: Any
  keys: jax.Array

  def __len__(self) -> int:
    return len(self.labels)


def maze_specs(ms: MazeSet) -> list[str]:
  """The set's maze specs: the listed ones, then ``gen:<seed>`` for the generated ones."""
  return list(ms.mazes) + instances_lib.generated(ms.seed, ms.n_generated)


def geometries(config: TuneConfig, key: str) -> list[tuple[str, maze_lib.Geometry]]:
  """(spec, geometry) of every maze of the ``"train"`` or ``"heldout"`` set."""
  ms = getattr(config, key)
  out = []
  for spec in maze_specs(ms):
    try:
      out.append((spec, catalog.geometry(spec, ms.generator)))
    except (maze_lib.MazeError, RuntimeError, TypeError, ValueError) as err:
      raise user_input.error(
          config.source, f"{key}.generator" if spec.startswith("gen:") else f"{key}.mazes",
          f"{spec}: {str(err).splitlines()[0]}") from None
  return out


def instances(config: TuneConfig, key: str, scene: scene_lib.SceneConfig,
              geoms: Sequence[tuple[str, maze_lib.Geometry]]) -> Instances:
  """Mazes x starts (``instances.draw_starts`` from the set's seed)."""
  ms = getattr(config, key)
  insts = instances_lib.draw_starts([s for s, _ in geoms], ms.starts, ms.seed, ms.lateral,
                                    ms.heading)
  insts = [dataclasses.replace(i, **dict(config.world)) for i in insts]  # --scene, [world]
  try:
    worlds = instances_lib.worlds(scene, insts, ms.generator)
  except ValueError:  # a start out of reach: name its maze
    bad = next(i for i in insts if instances_lib.world_error(scene, i, ms.generator))
    raise user_input.error(config.source, f"{key}.mazes", f"{bad.maze}: "
                           f"{instances_lib.world_error(scene, bad, ms.generator)}") from None
  length = dict(geoms)
  return Instances(tuple(f"{i.maze}#{j % ms.starts}" for j, i in enumerate(insts)),
                   np.array([length[i.maze].length for i in insts]), worlds,
                   instances_lib.keys(insts))


def check_dims(config: TuneConfig, train_g, held_g) -> int:
  """The planner's vector size of a tuning run: 3 where its mazes are 3-D (issue 29), else 2.

  A 3-D maze is tuned by the gradient-free estimators only ("zeroth", "es": the exact planner
  on 3-vectors); the pathwise gradient ("grad", "blend") runs the relaxed planner and the soft
  metrics of ``loop.differentiable``, which are planar.

  Raises:
    UserError: planar and 3-D mazes in one run (one compiled program has one vector size),
      or a pathwise estimator on a 3-D maze: one line naming the file and the field.
  """
  dims = {(key, spec): getattr(g, "dim", 2)
          for key, gs in (("train", train_g), ("heldout", held_g)) for spec, g in gs}
  three = [(k, s) for (k, s), d in dims.items() if d == 3]
  if not three:
    return 2
  key, spec = three[0]
  flat = [(k, s) for (k, s), d in dims.items() if d != 3]
  if flat:
    raise user_input.error(config.source, f"{flat[0][0]}.mazes",
                           f"{flat[0][1]} is planar and {key}.mazes' {spec} is 3-D: one "
                           "tuning run has one planner vector size")
  if config.estimator in ("grad", "blend"):
    raise user_input.error(config.source, "estimator",
                           f"{config.estimator!r} (the pathwise gradient) is planar (the relaxed "
                           f"planner and soft metrics of loop/differentiable.py), and "
                           f"{key}.mazes' {spec} is 3-D: use \"zeroth\" or \"es\"")
  return 3


# ----------------------------------------------------------------------------- programs


@functools.lru_cache(maxsize=16)
def grad_program(cfg: rollout_lib.RolloutConfig, names: tuple[str, ...], objective: Objective,
                 temperature: float, block: int, truncate: int = 0) -> Callable:
  """jit(vmap over instances of value_and_grad in u of J(relaxed soft rollout)).

  ``f(m, base, lo, hi, u, worlds, keys) -> (J (n,), dJ/du (n, d), metrics)``; the metrics
  hold the soft ones, ``hard_success`` (the exact outcome of the relaxed trajectory) and
  ``cut_steps`` (steps whose non-finite reverse pass ``differentiable.nan_barrier`` dropped).
  """
  def one(m, base, lo, hi, u, world, key):
    def value(u, probe):
      p = params_at(base, names, lo, hi, u)
      soft, state = differentiable.soft_rollout(cfg, m, world, p, key, temperature, block, probe,
                                         truncate)
      soft["hard_success"] = (state.acc.outcome == metrics_lib.SUCCESS).astype(jnp.float32)
      return objective_value(objective, soft, world.length), soft
    (j, met), (g, cut) = jax.value_and_grad(value, argnums=(0, 1), has_aux=True)(
        u, jnp.zeros((), jnp.float32))
    return j, g, {**met, "cut_steps": cut}

  return jax.jit(jax.vmap(one, in_axes=(None, None, None, None, None, 0, 0)))


@functools.lru_cache(maxsize=16)
def exact_program(cfg: rollout_lib.RolloutConfig, objective: Objective) -> Callable:
  """jit of the exact rollout of a batch: ``f(m, params (batched), worlds, keys) -> (J, met)``.

  With ``cfg.backend == "c"``: the same function on MuJoCo C physics (``loop/backend_c``;
  ``m`` is then unused), for the gradient-free estimators and the evaluation.
  """
  if cfg.backend == "c":
    return _c_exact_program(cfg, objective)

  def run(m, params, worlds, keys):
    res = rollout_lib.rollout(cfg, m, worlds, params, keys)
    met = metrics_lib.objective_metrics(res.state.acc, cfg.dt, cfg.duration)
    return objective_value(objective, met, worlds.length), met

  return jax.jit(run)


def _c_exact_program(cfg: rollout_lib.RolloutConfig, objective: Objective) -> Callable:
  """``exact_program`` on the C backend: a ``backend_c.Runner`` run of the batch, the
  objective from its final metric accumulators (as the MJX program's)."""
  from mjx_explorer.loop import backend_c  # noqa: PLC0415
  runner = backend_c.Runner(cfg, segment=cfg.duration)

  def run(m, params, worlds, keys):
    del m
    runner.run(worlds, params, keys)
    met = metrics_lib.objective_metrics(runner.last_state.acc, cfg.dt, cfg.duration)
    return objective_value(objective, met, worlds.length), met
  return run


# ---------------------------------------------------------------------------- estimators


@dataclasses.dataclass(frozen=True)
class Estimate:
  """One estimator call at an iterate: objective, success rate, dJ/du, instance counts.

  ``n_bad``: instances (zeroth: instance pairs; es: population members) left out as
  non-finite; ``cut_steps``: control steps, summed over instances, whose non-finite reverse
  pass was cut (``grad``, ``blend``). ``alpha``: the blend's weight of the pathwise gradient
  per parameter. ``next_u``: the iterate an ES strategy moved to (then ``grad`` is that step).
  """

  value: float
  success: float
  grad: np.ndarray
  n: int
  n_bad: int
  cut_steps: int = 0
  alpha: np.ndarray | None = None
  next_u: np.ndarray | None = None


def episodes_per_iteration(config: TuneConfig, n_train: int) -> int:
  """Episodes one estimate simulates, a backward pass counted as the forward one it replays."""
  per = {"grad": 2, "zeroth": 2 * config.zeroth_pairs, "blend": 2 + 2 * config.zeroth_pairs,
         "es": 2 * config.population}[config.estimator]
  return per * n_train


def _repeat(tree: Any, m: int) -> Any:
  """Every leaf's batch repeated ``m`` times, whole (``concatenate([a] * m)`` in one op)."""
  return jax.tree_util.tree_map(lambda a: jnp.tile(a, (m,) + (1,) * (a.ndim - 1)), tree)


class Tuner:
  """The compiled programs and instances of one config; ``estimate(u, it)`` and ``evaluate``."""

  evaluates = True
  """Whether ``evaluate`` runs the instances (a ``tune_compare`` tuner's returns NaN: every
  method's result is evaluated together afterwards)."""

  def __init__(self, config: TuneConfig, n_walls: int = 0):
    """``n_walls``: the least number of wall slots (runs of several configs then share
    their compiled programs); the scene has a multiple of 8 slots that fits every maze."""
    self.config = config
    train_g, held_g = geometries(config, "train"), geometries(config, "heldout")
    geoms = [g for _, g in train_g + held_g]
    self.dim = check_dims(config, train_g, held_g)
    walls = max([n_walls] + [len(g.slabs) if self.dim == 3 else len(g.walls) for g in geoms])
    self.scene = scene_lib.SceneConfig(
        robot=config.robot, n_walls=8 * -(-walls // 8),
        n_clutter=max(len(g.clutter) for g in geoms),
        floor=dict(config.world).get("floor_gap") is not None,  # fields.TABLE: floor_gap
        **({"wall_geom": "box"} if self.dim == 3 else {}))  # 3-D slabs are boxes (scene3d)
    self.cfg = rollout_lib.RolloutConfig(scene=self.scene, duration=config.duration,
                                         backend=config.backend)
    self.train = instances(config, "train", self.scene, train_g)
    self.heldout = instances(config, "heldout", self.scene, held_g)
    self.model = scene_lib.put_model(self.scene)
    self.lo, self.hi = jnp.asarray(config.lo, jnp.float32), jnp.asarray(config.hi, jnp.float32)
    n = len(self.train)
    self.es_batch = {"es": 2 * config.population * n, "zeroth": 2 * config.zeroth_pairs * n,
                     "blend": 2 * config.zeroth_pairs * n}.get(config.estimator, 0)
    if config.estimator == "es":
      self.search = est_lib.Search(config.es_strategy, config.population, config.sigma,
                                   make_optimizer(config), len(config.names), config.seed)
    if config.estimator in ("grad", "blend"):
      self.grad_cfg = rollout_lib.RolloutConfig(
          scene=differentiable.differentiable_scene(self.scene), duration=config.duration)
      self.grad_model = differentiable.differentiable_model(self.scene)

  def params(self, u: np.ndarray) -> dict[str, float]:
    return from_unit(self.config, u)

  def estimate(self, u: np.ndarray, iteration: int) -> Estimate:
    return {"grad": lambda: self.grad_estimate(u), "zeroth": lambda: self.zeroth_estimate(u, iteration),
            "blend": lambda: self.blend_estimate(u, iteration),
            "es": lambda: self.es_estimate(u, iteration)}[self.config.estimator]()

  def pathwise(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
    """Per-instance relaxed objective (n,), clipped pathwise gradients (n, d), metrics."""
    c = self.config
    fn = grad_program(self.grad_cfg, c.names, c.objective, c.temperature, c.block, c.truncate)
    base = params_lib.as_arrays(params_lib.Params(**self.params(u)))
    j, g, met = fn(self.grad_model, base, self.lo, self.hi, jnp.asarray(u, jnp.float32),
                   self.train.worlds, self.train.keys)
    g = np.asarray(g, np.float64)
    if c.clip > 0:
      norm = np.linalg.norm(g, axis=-1, keepdims=True)
      g = np.where(norm > c.clip, g * c.clip / np.where(norm > 0, norm, 1.0), g)
    return np.asarray(j), g, {k: np.asarray(v) for k, v in met.items()}

  def grad_estimate(self, u: np.ndarray) -> Estimate:
    """Pathwise gradient of the relaxed objective, mean over finite instances."""
    j, g, met = self.pathwise(u)
    return self._combine(j, g, met["success"], int(np.nansum(met["cut_steps"])))

  def _combine(self, j: np.ndarray, g: np.ndarray, success: np.ndarray,
               cut_steps: int = 0) -> Estimate:
    value, grad, n_bad = finite_mean(j, g)
    ok = np.isfinite(j) & np.all(np.isfinite(g), axis=-1)
    rate = float(np.mean(success[ok])) if ok.any() else float("nan")
    return Estimate(value, rate, grad, len(j), n_bad, cut_steps)

  def exact(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact-planner J and success (m, n_train) of m points u (m, d) on every training
    instance, in one program of ``es_batch`` rollouts (the points projected first)."""
    c, n = self.config, len(self.train)
    values = [self.params(project(c, p)) for p in points]
    params = params_lib.stack([v for v in values for _ in range(n)])
    worlds, keys = _repeat((self.train.worlds, self.train.keys), len(points))
    j, met = exact_program(self.cfg, c.objective)(self.model, params, worlds, keys)
    return (np.asarray(j, np.float64).reshape(len(points), n),
            np.asarray(met["success"], np.float64).reshape(len(points), n))

  def zeroth_samples(self, u: np.ndarray, iteration: int
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Randomised smoothing on the exact planner: per-sample gradients (P n, d), and J and
    success (2 P, n) of the 2 P n rollouts (directions ``estimators.smoothing_directions``).

    Instance i runs its own pairs u +- sigma eps_{k,i}; the (2 P n) rollouts form one batch
    ordered point-major, so the points are laid out as (2 P n) and read back by instance.
    """
    c, n, d = self.config, len(self.train), len(self.config.names)
    eps = est_lib.smoothing_directions(c.seed, iteration, c.zeroth_pairs, n, d)   # (P, n, d)
    pts = np.stack([u + c.zeroth_sigma * eps, u - c.zeroth_sigma * eps], axis=1)  # (P, 2, n, d)
    values = [self.params(project(c, p)) for p in pts.reshape(-1, d)]
    params = params_lib.stack(values)
    m = 2 * c.zeroth_pairs
    worlds, keys = _repeat((self.train.worlds, self.train.keys), m)
    j, met = exact_program(self.cfg, c.objective)(self.model, params, worlds, keys)
    j = np.asarray(j, np.float64).reshape(c.zeroth_pairs, 2, n)
    success = np.asarray(met["success"], np.float64).reshape(m, n)
    samples = est_lib.zeroth_samples(j[:, 0], j[:, 1], eps, c.zeroth_sigma)       # (P, n, d)
    return samples.reshape(-1, d), j.reshape(m, n), success

  def zeroth_estimate(self, u: np.ndarray, iteration: int) -> Estimate:
    """Zeroth-order gradient of the smoothed exact objective; its value: the mean J over the
    2 P n perturbed rollouts (an estimate of J_sigma(u)), likewise the success rate."""
    samples, j, success = self.zeroth_samples(u, iteration)
    mom = est_lib.mean_and_variance(samples)
    ok = np.isfinite(j)
    value = float(np.mean(j[ok])) if ok.any() else float("nan")
    rate = float(np.mean(success[ok])) if ok.any() else float("nan")
    grad = np.nan_to_num(mom.mean, nan=0.0)
    return Estimate(value, rate, grad, len(samples), len(samples) - mom.n)

  def blend_estimate(self, u: np.ndarray, iteration: int) -> Estimate:
    """Suh et al.'s alpha-order blend of the pathwise and the zeroth-order gradient."""
    c = self.config
    j1, g1, met = self.pathwise(u)
    g1 = np.where(np.isfinite(j1)[:, None], g1, np.nan)
    samples, j0, success = self.zeroth_samples(u, iteration)
    b = est_lib.blend(g1, samples, c.gamma, c.delta)
    ok = np.isfinite(j0)
    value = float(np.mean(j0[ok])) if ok.any() else float("nan")
    rate = float(np.mean(success[ok])) if ok.any() else float("nan")
    n = len(samples) + len(g1)
    return Estimate(value, rate, b.grad, n, n - b.first.n - b.zeroth.n,
                    int(np.nansum(met["cut_steps"])), alpha=b.alpha)

  def es_estimate(self, u: np.ndarray, iteration: int) -> Estimate:
    """One evosax generation: ask 2 P points, run each on every training instance (exact
    planner, projected), tell the mean J per point; returns the step to the new mean.

    The value and success rate are the population's means (the strategy never runs its
    mean); members with a non-finite mean J get the worst finite fitness and are counted.
    """
    c = self.config
    if iteration == 0 or self.search.state is None:
      self.search.init(u)
    pop = self.search.ask(iteration)
    j, success = self.exact(pop)
    fitness = np.array([finite_mean(row)[0] for row in j])
    new = self.search.tell(iteration, pop, fitness, lambda m: project(c, m))
    ok = np.isfinite(fitness)
    value = float(np.mean(fitness[ok])) if ok.any() else float("nan")
    rate = float(np.mean(success[ok])) if ok.any() else float("nan")
    return Estimate(value, rate, new - np.asarray(u, np.float64), len(pop), int((~ok).sum()),
                    next_u=new)

  def evaluate(self, sets: Sequence[tuple[Instances, Mapping[str, float]]]
               ) -> list[dict[str, np.ndarray]]:
    """Exact-planner metrics and J per instance of each (instances, params) pair.

    All pairs run in batches of one size (the estimate's batch for the exact-planner
    estimators, else all at once), so such a run compiles one exact program.
    """
    n_all = sum(len(s) for s, _ in sets)
    size = self.es_batch or n_all
    params = params_lib.stack([v for s, v in sets for _ in range(len(s))])
    worlds = jax.tree_util.tree_map(lambda *a: jnp.concatenate(a), *[s.worlds for s, _ in sets])
    keys = jnp.concatenate([s.keys for s, _ in sets])
    fn = exact_program(self.cfg, self.config.objective)
    parts = []
    for start in range(0, n_all, size):
      idx = np.array(batches_lib.pad(range(start, min(start + size, n_all)), size))
      take = lambda a: a[idx]
      j, met = fn(self.model, jax.tree_util.tree_map(take, params),
                  jax.tree_util.tree_map(take, worlds), keys[idx])
      parts.append({"objective": np.asarray(j), **{k: np.asarray(v) for k, v in met.items()}})
    merged = {k: np.concatenate([p[k] for p in parts])[:n_all] for k in parts[0]}
    out, start = [], 0
    for s, _ in sets:
      out.append({k: v[start:start + len(s)] for k, v in merged.items()})
      start += len(s)
    return out


# --------------------------------------------------------------------------------- loop


@dataclasses.dataclass
class TuneResult:
  """What a tuning run produced (also written to the out folder)."""

  history: list[dict[str, Any]]
  initial: dict[str, float]
  tuned: dict[str, float]
  evaluation: dict[str, dict[str, dict[str, float]]]  # set -> "initial"/"tuned" -> summary
  n_bad: int
  wall_s: float
  evaluated: bool = True  # False: the tuner skipped the evaluation (``Tuner.evaluates``)


def make_optimizer(config: TuneConfig) -> optax.GradientTransformation:
  return {"adam": optax.adam, "sgd": optax.sgd}[config.optimizer](config.lr)


def summarize(met: Mapping[str, np.ndarray]) -> dict[str, float]:
  """Means over the finite instances of a set (and how many were not finite)."""
  ok = np.isfinite(met["objective"])
  mean = lambda k: float(np.mean(met[k][ok])) if ok.any() else float("nan")
  succ = met["success"] > 0.5
  ct = met["ct"][ok & succ]
  return {"objective": mean("objective"), "success": mean("success"), "f_avg": mean("f_avg"),
          "ct_success": float(np.mean(ct)) if ct.size else float("nan"), "ed": mean("ed"),
          "n": int(ok.size), "n_nonfinite": int((~ok).sum())}


def run(config: TuneConfig, out: str | Path | None = None, quiet: bool = True,
        tuner: Tuner | None = None) -> TuneResult:
  """Tunes, evaluates before/after on the held-out and training mazes, writes the files."""
  t0 = time.perf_counter()
  tuner = tuner or Tuner(config)
  log = (lambda *a: None) if quiet else (lambda msg: print(msg, file=sys.stderr, flush=True))
  log(f"tune {config.name}: estimator {config.estimator}, {len(tuner.train)} training and "
      f"{len(tuner.heldout)} held-out instances, robot {config.robot}, {config.duration:g} s, "
      f"{config.iterations} iterations; tuning {', '.join(config.names)}")
  initial = dict(config.base)
  u = to_unit(config, initial)
  opt = make_optimizer(config)
  state = opt.init(jnp.asarray(u, jnp.float32))
  history, n_bad = [], 0
  for it in range(config.iterations):
    t_it = time.perf_counter()
    est = tuner.estimate(u, it)
    n_bad += est.n_bad
    values = tuner.params(u)
    history.append({
        "iteration": it, "estimator": config.estimator, "objective": est.value,
        "success": est.success, "instances": est.n, "nonfinite": est.n_bad,
        "cut_steps": est.cut_steps,
        "grad_norm": float(np.linalg.norm(est.grad)), "wall_s": time.perf_counter() - t_it,
        **{k: values[k] for k in config.names},
        **{f"grad_{k}": float(g) for k, g in zip(config.names, est.grad)},
        **({} if est.alpha is None else
           {f"alpha_{k}": float(a) for k, a in zip(config.names, est.alpha)})})
    log(f"tune it {it + 1}/{config.iterations}: objective {est.value:.4g} success "
        f"{est.success:.2f} nonfinite {est.n_bad}/{est.n} cut {est.cut_steps} "
        f"|g| {history[-1]['grad_norm']:.3g} "
        + " ".join(f"{k}={values[k]:.4g}" for k in config.names)
        + f" ({history[-1]['wall_s']:.1f} s)")
    if est.n_bad == est.n:
      log("tune: no finite estimate at this iterate; update skipped")
      continue
    if est.next_u is not None:  # an ES strategy moved (and projected) u itself
      u = est.next_u
      continue
    updates, state = opt.update(jnp.asarray(est.grad, jnp.float32), state)
    u = project(config, np.asarray(optax.apply_updates(jnp.asarray(u, jnp.float32), updates)))
  tuned = tuner.params(u)
  log("tune: evaluating the initial and tuned parameters with the exact planner")
  names = ("heldout", "train")
  sets = [(getattr(tuner, s), p) for s in names for p in (initial, tuned)]
  mets = tuner.evaluate(sets)
  evaluation = {s: {"initial": summarize(mets[2 * i]), "tuned": summarize(mets[2 * i + 1])}
                for i, s in enumerate(names)}
  result = TuneResult(history, initial, tuned, evaluation, n_bad, time.perf_counter() - t0,
                      tuner.evaluates)
  written = write(config, result, Path(out or config.out))
  h = evaluation["heldout"]
  log((f"tune: held-out objective {h['initial']['objective']:.4g} (initial) -> "
       f"{h['tuned']['objective']:.4g} (tuned); " if result.evaluated else "tune: ")
      + f"wrote {', '.join(str(w) for w in written)}")
  return result


# -------------------------------------------------------------------------------- files


def write(config: TuneConfig, result: TuneResult, out: Path) -> list[Path]:
  """history.csv, tuned.json and report.md in ``out``."""
  out.mkdir(parents=True, exist_ok=True)
  cols = list(result.history[0]) if result.history else ["iteration"]
  results_lib.write_csv(out / "history.csv", cols, [[row[c] for c in cols]
                                                    for row in result.history])
  tuned = {k: float(np.float32(v)) for k, v in result.tuned.items()}
  results_lib.write_atomic(out / "tuned.json", json.dumps(tuned, indent=1) + "\n")
  results_lib.write_atomic(out / "report.md", report(config, result))
  return [out / "history.csv", out / "tuned.json", out / "report.md"]


def sigma_text(config: TuneConfig, sigma: float) -> str:
  """A normalised smoothing std in each parameter's units: ``k_max 60 N/m`` style text."""
  return ", ".join(f"{k} {sigma * (b - a):.3g}" for k, a, b in zip(config.names, config.lo,
                                                                 config.hi))


def describe_estimator(config: TuneConfig) -> str:
  """The estimator's settings, for the report."""
  c = config
  zeroth = (f"exact planner, {c.zeroth_pairs} antithetic pairs per instance, Gaussian smoothing "
            f"sigma = {c.zeroth_sigma:g} normalised = {sigma_text(c, c.zeroth_sigma)}")
  return {"grad": f"relaxed planner, T = {c.temperature:g}",
          "zeroth": zeroth,
          "blend": f"alpha-order blend of the pathwise gradient (relaxed planner, T = "
                   f"{c.temperature:g}) and the zeroth-order one ({zeroth}); gamma = {c.gamma:g}, "
                   f"delta = {c.delta:g}",
          "es": f"evosax {c.es_strategy}, exact planner, population {2 * c.population}, sigma = "
                f"{c.sigma:g} normalised = {sigma_text(c, c.sigma)}"}[c.estimator]


def report(config: TuneConfig, result: TuneResult) -> str:
  """The short markdown report: objective before/after, parameters, settings."""
  o = config.objective
  lines = [f"# Tuning report: {config.name}", "",
           f"Estimator `{config.estimator}` ({describe_estimator(config)})"
           + f", {config.optimizer} lr {config.lr:g} (normalised units), "
           f"{config.iterations} iterations, robot `{config.robot}`, physics backend "
           f"`{config.backend}`, horizon "
           f"{config.duration:g} s; {result.wall_s:.0f} s wall time.", "",
           f"Objective per instance: J = F_avg + {o.w_ct:g} CT / (L / {V_REF:g} m/s) + "
           f"{o.w_ed:g} ED / L + {o.penalty:g} (1 - success) (CT = horizon without success). "
           + ("Evaluated with the exact planner:" if result.evaluated else
              "Not evaluated in this run: `scripts/tune_compare.py` evaluates every method's "
              "result together on the held-out mazes (its heldout.csv.gz)."), ""]
  if result.evaluated:
    lines += ["| set | parameters | instances | objective | success | F_avg (N) | CT of "
              "successes (s) | ED (m) |", "|---|---|---|---|---|---|---|---|"]
  for s, label in (("heldout", "held-out"), ("train", "training")) if result.evaluated else ():
    for k, name in (("initial", "initial (paper)"), ("tuned", "tuned")):
      e = result.evaluation[s][k]
      lines.append(f"| {label} | {name} | {e['n']} | {e['objective']:.3f} | {e['success']:.2f} "
                   f"| {e['f_avg']:.2f} | {e['ct_success']:.2f} | {e['ed']:.3f} |")
  lines += ["", "| parameter | initial | tuned | bounds |", "|---|---|---|---|"]
  for k, a, b in zip(config.names, config.lo, config.hi):
    lines.append(f"| {k} | {result.initial[k]:.5g} | {result.tuned[k]:.5g} | [{a:g}, {b:g}] |")
  n_est = sum(r["instances"] for r in result.history)
  cut = sum(r.get("cut_steps", 0) for r in result.history)
  lines += ["", f"Non-finite instance estimates left out: {result.n_bad} of {n_est}"
            + (f"; control steps whose non-finite reverse pass was cut: {cut}"
               if config.estimator in ("grad", "blend") else "") + ".", ""]
  n_train = result.evaluation["train"]["initial"]["n"]
  per = episodes_per_iteration(config, n_train)
  steps = int(round(config.duration / 0.001))
  lines += [f"Simulation budget: {per} episodes x {steps} control steps per iteration "
            f"({len(result.history) * per * steps:.4g} steps in all; a backward pass counts as "
            "the forward episode it replays; the held-out evaluation not counted).", ""]
  if result.history:
    first, last = result.history[0], result.history[-1]
    lines.append(f"Training objective of the estimator: {first['objective']:.4g} (iteration 0) "
                 f"-> {last['objective']:.4g} (iteration {last['iteration']}).")
  return "\n".join(lines) + "\n"


def main(args: argparse.Namespace) -> int:
  """``mjx-explorer tune CONFIG.toml [--out DIR] [--quiet]``."""
  scene = scenes_lib.load(getattr(args, "scene", None))
  config = (load_config(args.config) if scene is None else configs_lib.parse_tune(
      scenes_lib.tune_data(user_input.read_toml(args.config), scene), args.config))
  files_lib.out_folder(args.out or config.out, "--out" if args.out else f"{config.source}: out")
  tuner = Tuner(config)  # builds every maze and world: input errors surface before compute
  try:
    run(config, args.out, quiet=args.quiet, tuner=tuner)
  except KeyboardInterrupt:  # the files are written at the end: nothing to resume from
    print("\nmjx-explorer: interrupted; a tuning run does not resume: run the same command to "
          "start it again", file=sys.stderr)
    return 130
  return 0
