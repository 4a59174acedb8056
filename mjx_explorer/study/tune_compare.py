"""Issue 28: the tuner's estimators compared at one simulation budget, and the quality of
their gradients against a high-sample zeroth-order reference (``scripts/tune_compare.py``).

Comparison (``compare``): every method tunes from the paper's values on its seed's training
mazes (the base config's ``train`` set with its seed shifted by the run's seed) through
``tune.run``, with as many iterations as the budget allows (``iterations_for``: a budget of B
episodes per training instance, a backward pass counted as the forward episode it replays,
``tune.episodes_per_iteration``); then the paper's values and every tuned result run on the
same held-out generated mazes with the exact planner, in one batch.

Gradient quality (``quality``): at a few parameter points, on one training set, the pathwise
per-instance gradients (relaxed planner) and K antithetic zeroth-order pairs per instance
(exact planner, the base config's smoothing sigma). The reference is the mean of all K n
zeroth-order samples: an unbiased estimate of the gradient of the Gaussian-smoothed exact
objective J_sigma (``estimators``' module docstring) on those instances. ``quality_table``
gives each estimator's bias against it and its standard error at the per-iteration budget.

Raw results (``write``): runs.csv.gz (one row per method, seed and iteration: ``tune``'s
history), heldout.csv.gz (one row per method, seed and held-out instance), quality.csv.gz
(one row per gradient sample) and meta.json (settings, commit, date, machine, wall times).
``compare_table`` and ``quality_table`` render them (``study.doc_tables`` kinds).
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from mjx_explorer.study import estimators as est_lib
from mjx_explorer.study import stats
from mjx_explorer.study import tune

METHODS = ("grad", "zeroth", "blend", "es", "es_cma")
"""Methods of the comparison: the four estimators, ``es`` with OpenAI-ES and ``es_cma``."""

POINTS = {"paper": {"k_max": 1000.0, "k_min": 300.0, "f_low": 5.0, "f_high": 7.0},
          "soft-low-thresholds": {"k_max": 1400.0, "k_min": 130.0, "f_low": 2.7, "f_high": 3.2},
          "stiff-high-thresholds": {"k_max": 1400.0, "k_min": 900.0, "f_low": 6.5, "f_high": 10.0}}
"""Parameter points of the gradient-quality table (the paper's; near the 2026-12-15 CPU grad
run's tuned values; a stiff point with high thresholds)."""

HISTORY_KEYS = ("iteration", "objective", "success", "instances", "nonfinite", "cut_steps",
                "grad_norm", "wall_s")


def method_config(base: tune.TuneConfig, method: str, seed: int, budget: int) -> tune.TuneConfig:
  """The base config as method ``method`` (``METHODS``) of run ``seed``: its estimator, the
  seed (directions, ES keys), training mazes of seed ``base.train.seed + seed`` and the
  iterations ``iterations_for`` gives."""
  estimator, strategy = ("es", "cma_es") if method == "es_cma" else (method, "open_es")
  train = dataclasses.replace(base.train, seed=base.train.seed + seed)
  if train.seed == base.heldout.seed and train.generator == base.heldout.generator:
    raise ValueError(f"seed {seed}: its training mazes are the held-out ones")
  c = dataclasses.replace(base, estimator=estimator, es_strategy=strategy, seed=seed,
                          train=train, name=f"{method}_s{seed}")
  return dataclasses.replace(c, iterations=iterations_for(c, budget))


def iterations_for(config: tune.TuneConfig, budget: int) -> int:
  """Iterations within ``budget`` episodes per training instance (at least 1)."""
  return max(1, budget // tune.episodes_per_iteration(config, 1))


class _NoEvaluation(tune.Tuner):
  """A tuner whose before/after evaluation is skipped (``compare`` evaluates all at once)."""

  evaluates = False

  def evaluate(self, sets):
    return [{k: np.full(len(s), np.nan) for k in ("objective", "success", "f_avg", "ct", "ed")}
            for s, _ in sets]


def wall_slots(configs: Sequence[tune.TuneConfig]) -> int:
  """The most walls of any maze of the configs (so every tuner shares one scene)."""
  return max(len(g.walls) for c in configs for key in ("train", "heldout")
             for _, g in tune.geometries(c, key))


def compare(base: tune.TuneConfig, methods: Sequence[str], seeds: Sequence[int], budget: int,
            out: Path, log=print) -> None:
  """Runs every (seed, method) (seed-major: a cut run keeps whole seeds), writing runs.csv.gz
  after each; then the held-out evaluation (heldout.csv.gz)."""
  configs = {(s, m): method_config(base, m, s, budget) for s in seeds for m in methods}
  n_walls = wall_slots(list(configs.values()))
  rows, tuned, walls = [], {}, {}
  for (s, m), c in configs.items():
    t0 = time.perf_counter()
    tuner = _NoEvaluation(c, n_walls)
    res = tune.run(c, out / "runs" / c.name, quiet=False, tuner=tuner)
    walls[(s, m)] = time.perf_counter() - t0
    per = tune.episodes_per_iteration(c, len(tuner.train))
    for r in res.history:
      rows.append({"method": m, "seed": s, "n_train": len(tuner.train),
                   "episodes": per * (r["iteration"] + 1), "steps": tuner.cfg.n_steps,
                   **{k: r[k] for k in HISTORY_KEYS},
                   **{k: r[k] for k in c.names},
                   **{f"grad_{k}": r[f"grad_{k}"] for k in c.names},
                   **{f"alpha_{k}": r.get(f"alpha_{k}", float("nan")) for k in c.names}})
    tuned[(s, m)] = res.tuned
    write_csv(out / "runs.csv.gz", rows)
    log(f"compare: {m} seed {s}: {len(res.history)} iterations, {walls[(s, m)]:.0f} s")
  heldout(base, tuned, walls, n_walls, out)


def heldout(base: tune.TuneConfig, tuned: Mapping[tuple[int, str], Mapping[str, float]],
            walls: Mapping, n_walls: int, out: Path) -> None:
  """The paper's values and each tuned result on the held-out instances (one exact batch)."""
  tuner = tune.Tuner(dataclasses.replace(base, estimator="zeroth"), n_walls)
  tuner.es_batch = 0  # one batch of everything
  keys = [(-1, "paper")] + list(tuned)
  sets = [(tuner.heldout, dict(base.base))] + [(tuner.heldout, tuned[k]) for k in tuned]
  mets = tuner.evaluate(sets)
  rows = []
  for (s, m), met in zip(keys, mets):
    for i, label in enumerate(tuner.heldout.labels):
      rows.append({"method": m, "seed": s, "instance": label,
                   **{k: float(met[k][i]) for k in ("objective", "success", "f_avg", "ct", "ed")},
                   "wall_s": walls.get((s, m), float("nan")),
                   **{k: (base.init if m == "paper" else tuned[(s, m)])[k] for k in base.names}})
  write_csv(out / "heldout.csv.gz", rows)


def heldout_from_runs(base: tune.TuneConfig, out: Path, n_walls: int = 0) -> list[str]:
  """``heldout`` for the runs a cut comparison finished: each ``runs/<method>_s<seed>`` whose
  tuned.json exists and whose rows are in runs.csv.gz (the wall time: the sum of its
  iterations'); returns the runs evaluated."""
  from mjx_explorer.study import table_inputs
  rows = table_inputs.read_csv(out / "runs.csv.gz")
  done = {(int(r["seed"]), r["method"]) for r in rows}
  tuned, walls = {}, {}
  for s, m in sorted(done):
    path = out / "runs" / f"{m}_s{s}" / "tuned.json"
    if path.exists():
      tuned[(s, m)] = json.loads(path.read_text())
      walls[(s, m)] = sum(float(r["wall_s"]) for r in rows
                          if r["method"] == m and int(r["seed"]) == s)
  heldout(base, tuned, walls, n_walls, out)
  return [f"{m}_s{s}" for s, m in tuned]


def quality(base: tune.TuneConfig, points: Mapping[str, Mapping[str, float]], pairs: int,
            out: Path, n_walls: int = 0, log=print) -> None:
  """Pathwise and K = ``pairs`` zeroth-order samples per training instance at each point
  (quality.csv.gz)."""
  c = dataclasses.replace(base, estimator="blend", zeroth_pairs=pairs, name="quality")
  tuner = tune.Tuner(c, n_walls)
  d, rows = len(c.names), []
  for p_idx, (name, values) in enumerate(points.items()):
    t0 = time.perf_counter()
    u = tune.to_unit(c, {**c.init, **values})
    j1, g1, met = tuner.pathwise(u)
    for i in range(len(j1)):
      rows.append({"point": name, "kind": "pathwise", "pair": -1, "instance": i,
                   "j_plus": float(j1[i]), "j_minus": float("nan"),
                   "cut_steps": float(met["cut_steps"][i]),
                   **{f"grad_{k}": float(g1[i, a]) for a, k in enumerate(c.names)},
                   **{k: float(values[k]) for k in c.names}})
    # The directions' key follows the point's place in POINTS, so a run of some points
    # draws what the run of all of them draws for those points.
    key = 1000 + (list(POINTS).index(name) if name in POINTS else p_idx)
    samples, j0, _ = tuner.zeroth_samples(u, key)
    n = len(j1)
    samples = samples.reshape(pairs, n, d)
    j0 = j0.reshape(pairs, 2, n)
    for k in range(pairs):
      for i in range(n):
        rows.append({"point": name, "kind": "zeroth", "pair": k, "instance": i,
                     "j_plus": float(j0[k, 0, i]), "j_minus": float(j0[k, 1, i]),
                     "cut_steps": 0.0,
                     **{f"grad_{q}": float(samples[k, i, a]) for a, q in enumerate(c.names)},
                     **{q: float(values[q]) for q in c.names}})
    write_csv(out / "quality.csv.gz", rows)
    log(f"quality: {name}: {time.perf_counter() - t0:.0f} s")


# ------------------------------------------------------------------------------ files


def write_csv(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
  """Rows as a gzip-compressed CSV (deterministic bytes: no timestamp in the gzip header)."""
  import csv
  import gzip
  import io
  buf = io.StringIO()
  w = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
  w.writeheader()
  w.writerows(rows)
  path.parent.mkdir(parents=True, exist_ok=True)
  tmp = path.with_suffix(".tmp")
  tmp.write_bytes(gzip.compress(buf.getvalue().encode("utf-8"), mtime=0))
  tmp.replace(path)


# ---------------------------------------------------------------------------- tables


def _num(x: str) -> float:
  try:
    return float(x)
  except (TypeError, ValueError):
    return float("nan")


def bootstrap_mean(table: np.ndarray, reps: int = 2000, seed: int = 0) -> tuple[float, float]:
  """95 % percentile interval of the mean of ``table`` (seeds, instances), resampling seeds
  and instances independently (a two-way bootstrap; fixed RNG: a table re-renders alike)."""
  rng = np.random.default_rng(seed)
  s, n = table.shape
  means = np.empty(reps)
  for r in range(reps):
    means[r] = np.nanmean(table[rng.integers(0, s, s)][:, rng.integers(0, n, n)])
  lo, hi = np.nanpercentile(means, [2.5, 97.5])
  return float(lo), float(hi)


def compare_table(runs: list[dict[str, str]], held: list[dict[str, str]]) -> str:
  """Method x held-out objective (mean, 95 % interval), its difference to the paper's values
  (paired per instance), held-out success (pooled, Wilson 95 %), budget, wall time, seeds."""
  paper = {r["instance"]: _num(r["objective"]) for r in held if r["method"] == "paper"}
  p_succ = [_num(r["success"]) for r in held if r["method"] == "paper"]
  n_inst = len(paper)
  methods = [m for m in METHODS if any(r["method"] == m for r in held)]
  head = ("| method | seeds | iterations | budget per run (episodes x steps) | wall time per run "
          "(s) | s per iteration (median, compile excluded) | held-out J | J - paper's, paired "
          "[95 % CI] | held-out success [95 % CI] |")
  lines = [head, "|---|---:|---:|---|---:|---:|---|---|---|"]
  k = int(round(sum(p_succ)))
  lo, hi = stats.wilson(k, len(p_succ))
  pj = np.array([list(paper.values())])
  lines.append(f"| paper's values | - | - | - | - | - | {np.mean(pj):.3f} | - | {k}/{len(p_succ)} "
               f"[{lo:.2f}, {hi:.2f}] |")
  for m in methods:
    rs = [r for r in held if r["method"] == m]
    seeds = sorted({int(r["seed"]) for r in rs})
    j = np.array([[_num(r["objective"]) for r in rs if int(r["seed"]) == s] for s in seeds])
    diff = np.array([[_num(r["objective"]) - paper[r["instance"]] for r in rs
                      if int(r["seed"]) == s] for s in seeds])
    jl, jh = bootstrap_mean(j)
    dl, dh = bootstrap_mean(diff)
    succ = [_num(r["success"]) for r in rs]
    k = int(round(sum(succ)))
    sl, sh = stats.wilson(k, len(succ))
    mr = [r for r in runs if r["method"] == m]
    last = {}
    for r in mr:
      last[r["seed"]] = r
    its = sorted({int(r["iteration"]) + 1 for r in last.values()})
    ep = sorted({int(r["episodes"]) for r in last.values()})
    steps = sorted({int(r["steps"]) for r in last.values()})
    wall = np.mean([_num(r["wall_s"]) for r in rs[::n_inst]])
    per_it = [_num(r["wall_s"]) for r in mr if int(r["iteration"]) > 0]
    per_it = f"{np.median(per_it):.1f}" if per_it else "-"
    lines.append(f"| {m} | {len(seeds)} | {'/'.join(map(str, its))} | "
                 f"{'/'.join(map(str, ep))} x {'/'.join(map(str, steps))} | {wall:.0f} | {per_it} | "
                 f"{np.nanmean(j):.3f} [{jl:.3f}, {jh:.3f}] | {np.nanmean(diff):+.3f} "
                 f"[{dl:+.3f}, {dh:+.3f}] | {k}/{len(succ)} [{sl:.2f}, {sh:.2f}] |")
  return "\n".join(lines)


def tuned_table(held: list[dict[str, str]], names: Sequence[str]) -> str:
  """The tuned values per method: mean [min, max] over the seeds."""
  methods = [m for m in ("paper",) + METHODS if any(r["method"] == m for r in held)]
  lines = ["| method | " + " | ".join(names) + " |", "|---|" + "---:|" * len(names)]
  for m in methods:
    per_seed = {r["seed"]: r for r in held if r["method"] == m}
    cells = []
    for k in names:
      v = np.array([_num(r[k]) for r in per_seed.values()])
      cells.append(f"{v.mean():.4g}" if len(v) == 1 else
                   f"{v.mean():.4g} [{v.min():.4g}, {v.max():.4g}]")
    lines.append(f"| {m} | " + " | ".join(cells) + " |")
  return "\n".join(lines)


def quality_rows(rows: list[dict[str, str]], names: Sequence[str], pairs: int = 2,
                 gammas: Sequence[float] = (1.0,), delta: float = 0.05) -> list[dict[str, Any]]:
  """Per point and parameter: the reference (mean of all K n zeroth-order samples, its
  standard error); the pathwise mean, its bias against the reference and its standard error
  s1 / sqrt(n); the zeroth-order standard error at ``pairs`` pairs per instance
  (s0 / sqrt(pairs n); unbiased for grad J_sigma by construction); for each gamma the blend of
  the pathwise samples with ``pairs`` pairs per instance: over the K / pairs disjoint groups
  of pairs, its mean deviation from the reference of the other pairs (bias), their spread
  (sd) and the mean alpha."""
  out = []
  d = len(names)
  for point in dict.fromkeys(r["point"] for r in rows):
    pr = [r for r in rows if r["point"] == point]
    g1 = np.array([[_num(r[f"grad_{k}"]) for k in names] for r in pr if r["kind"] == "pathwise"])
    z = [r for r in pr if r["kind"] == "zeroth"]
    K = 1 + max(int(r["pair"]) for r in z)
    n = len(g1)
    g0 = np.full((K, n, d), np.nan)
    for r in z:
      g0[int(r["pair"]), int(r["instance"])] = [_num(r[f"grad_{k}"]) for k in names]
    ref = est_lib.mean_and_variance(g0.reshape(-1, d))
    first = est_lib.mean_and_variance(g1)
    s0 = np.sqrt(ref.var * ref.n)  # per-sample sd
    groups = K // pairs
    blend = {}
    for gamma in gammas:
      dev, alphas = [], []
      for g in range(groups):
        sel = np.zeros(K, bool)
        sel[g * pairs:(g + 1) * pairs] = True
        rest = est_lib.mean_and_variance(g0[~sel].reshape(-1, d)).mean
        b = est_lib.blend(g1, g0[sel].reshape(-1, d), gamma, delta)
        dev.append(b.grad - rest)
        alphas.append(b.alpha)
      blend[gamma] = (np.array(dev), np.array(alphas))
    cut = np.mean([_num(r["cut_steps"]) for r in pr if r["kind"] == "pathwise"])
    for a, k in enumerate(names):
      row = {"point": point, "parameter": k, "ref": ref.mean[a], "ref_se": math.sqrt(ref.var[a]),
             "K": K, "n": n, "grad": first.mean[a], "grad_bias": first.mean[a] - ref.mean[a],
             "grad_se": math.sqrt(first.var[a]), "zeroth_se": s0[a] / math.sqrt(pairs * n),
             "cut_steps": cut}
      for gamma, (dev, alphas) in blend.items():
        row[f"blend_bias_{gamma:g}"] = float(np.mean(dev[:, a]))
        row[f"blend_sd_{gamma:g}"] = float(np.std(dev[:, a], ddof=1)) if groups > 1 else math.nan
        row[f"alpha_{gamma:g}"] = float(np.mean(alphas[:, a]))
      out.append(row)
  return out


def quality_table(rows: list[dict[str, str]], names: Sequence[str], pairs: int = 2,
                  gammas: Sequence[float] = (1.0,), delta: float = 0.05) -> str:
  """``quality_rows`` as Markdown (dJ/du: J per normalised unit of each parameter)."""
  head = ["point", "parameter", "reference dJ/du +- se (K pairs x n)", "grad: mean",
          "grad: bias (se)", f"zeroth, {pairs} pairs: se"]
  for gamma in gammas:
    head += [f"blend gamma {gamma:g}: bias (sd)", f"alpha (gamma {gamma:g})"]
  lines = ["| " + " | ".join(head) + " |", "|---|---|" + "---:|" * (len(head) - 2)]
  for q in quality_rows(rows, names, pairs, gammas, delta):
    cells = [q["point"], q["parameter"], f"{q['ref']:+.2f} +- {q['ref_se']:.2f} ({q['K']} x {q['n']})",
             f"{q['grad']:+.2f}", f"{q['grad_bias']:+.2f} ({q['grad_se']:.2f})", f"{q['zeroth_se']:.2f}"]
    for gamma in gammas:
      cells += [f"{q[f'blend_bias_{gamma:g}']:+.2f} ({q[f'blend_sd_{gamma:g}']:.2f})",
                f"{q[f'alpha_{gamma:g}']:.2f}"]
    lines.append("| " + " | ".join(cells) + " |")
  return "\n".join(lines)


def write_meta(out: Path, meta: Mapping[str, Any]) -> None:
  out.mkdir(parents=True, exist_ok=True)
  (out / "meta.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")


# ------------------------------------------------------------ doc_tables kinds


def compare_kind(root: Path, meta: Mapping) -> str:
  """doc_tables kind ``tune-compare``: data [runs.csv.gz, heldout.csv.gz]; meta ``names``."""
  from mjx_explorer.study import table_inputs
  runs, held = (table_inputs.read_csv(p) for p in table_inputs.paths(root, meta)[:2])
  return compare_table(runs, held) + "\n\n" + tuned_table(held, meta["names"])


def quality_kind(root: Path, meta: Mapping) -> str:
  """doc_tables kind ``tune-gradient-quality``: data [quality.csv.gz]; meta ``names``,
  ``pairs``, ``gammas`` (the blend's thresholds shown), ``delta``."""
  from mjx_explorer.study import table_inputs
  rows = table_inputs.read_csv(table_inputs.paths(root, meta)[0])
  return quality_table(rows, meta["names"], meta["pairs"], meta["gammas"], meta["delta"])
