"""Sweep and tuning plots and tables (matplotlib is imported lazily).

Sweep plots (rows of ``results.read_results(...).rows()``): ``success_heatmap`` over two
columns, ``success_by`` one column, ``distributions`` (CT / F_avg histograms by group).
Tuning plots: ``tuning_curve`` (objective per iteration from a history CSV), ``before_after``.
Every function returns its figure (or a ``SuccessGrid`` holding it); ``paper.save`` writes a PNG.
``metrics_markdown``: a Markdown table of per-instance metrics.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping, Sequence

import numpy as np
from mjx_explorer.viz import pyplot as pyplot_lib



# ----------------------------------------------------------------------------- sweep plots


def _column(rows: Sequence[Mapping[str, Any]], key: str) -> np.ndarray:
  """A column of results rows (text cells as read from results.csv, or numbers) as floats
  where every cell is a number, else as strings."""
  vals = [r[key] for r in rows]
  try:
    return np.array([float(v) for v in vals], float)
  except (TypeError, ValueError):
    return np.array([str(v) for v in vals], object)


def _fmt_level(v: Any) -> str:
  return f"{v:g}" if isinstance(v, (float, np.floating)) else str(v)


def levels(values: np.ndarray, bins: int = 5, max_levels: int = 10
           ) -> tuple[list[str], np.ndarray]:
  """(labels, level index per value): the distinct values if at most ``max_levels`` (numbers
  sorted), else ``bins`` equal-width bins of a numeric column (labels ``lo-hi``); a text
  column with more distinct values keeps the ``max_levels - 1`` most frequent and groups the
  rest as ``other``."""
  values = np.asarray(values)
  uniq = list(dict.fromkeys(values.tolist()))
  numeric = values.dtype != object
  if not numeric and len(uniq) > max_levels:
    names, counts = np.unique(values.astype(str), return_counts=True)
    keep = set(names[np.argsort(-counts, kind="stable")[:max_levels - 1]].tolist())
    kept = [v for v in uniq if v in keep]
    where = {v: j for j, v in enumerate(kept)}
    idx = np.array([where.get(v, len(kept)) for v in values.tolist()], int)
    return [str(v) for v in kept] + ["other"], idx
  if len(uniq) <= max_levels or not numeric:
    if numeric:
      uniq = sorted(uniq)
    where = {v: j for j, v in enumerate(uniq)}
    return [_fmt_level(v) for v in uniq], np.array([where[v] for v in values.tolist()], int)
  edges = np.linspace(values.min(), values.max(), bins + 1)
  idx = np.clip(np.searchsorted(edges, values, side="right") - 1, 0, bins - 1)
  num = lambda v: f"{v:.0f}" if abs(v) >= 100 else f"{v:.3g}"
  return [f"{num(a)}-{num(b)}" for a, b in zip(edges[:-1], edges[1:])], idx


@dataclasses.dataclass
class SuccessGrid:
  """Success rates over two parameters: ``rate[iy, ix]`` (NaN where a cell is empty).

  ``success`` and ``n`` are the counts; ``image`` the heat map's ``AxesImage`` once drawn.
  """

  x: str
  y: str
  x_labels: list[str]
  y_labels: list[str]
  success: np.ndarray
  n: np.ndarray
  figure: Any = None
  image: Any = None

  @property
  def rate(self) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
      return np.where(self.n > 0, self.success / np.maximum(self.n, 1), np.nan)


def success_grid(rows: Sequence[Mapping[str, Any]], x: str, y: str, bins: int = 5,
                 max_levels: int = 10, outcome: str = "outcome") -> SuccessGrid:
  """Counts of successes per (x, y) cell of sweep results rows (``results.read_results``)."""
  if not rows:
    raise ValueError("success_grid: no rows")
  xl, xi = levels(_column(rows, x), bins, max_levels)
  yl, yi = levels(_column(rows, y), bins, max_levels)
  ok = np.array([str(r[outcome]) == "success" for r in rows])
  n = np.zeros((len(yl), len(xl)), int)
  k = np.zeros((len(yl), len(xl)), int)
  np.add.at(n, (yi, xi), 1)
  np.add.at(k, (yi, xi), ok.astype(int))
  return SuccessGrid(x, y, xl, yl, k, n)


def success_heatmap(rows: Sequence[Mapping[str, Any]], x: str, y: str, ax=None,
                    bins: int = 5, max_levels: int = 10, title: str | None = None,
                    annotate: bool = True) -> SuccessGrid:
  """Heat map of the success rate over two parameters (or ``maze``), each cell labelled
  ``rate`` and ``k/n``. Returns the ``SuccessGrid`` with its ``figure`` and ``image``
  (``image.get_array()`` holds the plotted rates, masked where a cell is empty)."""
  plt = pyplot_lib.pyplot()
  grid = success_grid(rows, x, y, bins, max_levels)
  if ax is None:
    fig, ax = plt.subplots(figsize=(1.2 * len(grid.x_labels) + 2.6,
                                    0.9 * len(grid.y_labels) + 1.8))
  else:
    fig = ax.figure
  rate = np.ma.masked_invalid(grid.rate)
  cmap = plt.get_cmap("RdYlGn").with_extremes(bad="0.85")
  im = ax.imshow(rate, origin="lower", cmap=cmap, vmin=0.0, vmax=1.0, aspect="auto")
  long = max(len(l) for l in grid.x_labels) > 5
  ax.set_xticks(range(len(grid.x_labels)), grid.x_labels, rotation=25 if long else 0,
                ha="right" if long else "center")
  ax.set_yticks(range(len(grid.y_labels)), grid.y_labels)
  ax.set_xlabel(x)
  ax.set_ylabel(y)
  if annotate:
    for iy in range(len(grid.y_labels)):
      for ix in range(len(grid.x_labels)):
        n = grid.n[iy, ix]
        text = "-" if n == 0 else f"{grid.rate[iy, ix]:.2f}\n{grid.success[iy, ix]}/{n}"
        ax.text(ix, iy, text, ha="center", va="center", fontsize=8)
  fig.colorbar(im, ax=ax, label="success rate")
  ax.set_title(title or f"success rate ({int(grid.n.sum())} instances)")
  grid.figure, grid.image = fig, im
  fig.tight_layout()
  return grid


def success_by(rows: Sequence[Mapping[str, Any]], key: str, ax=None, bins: int = 5,
               max_levels: int = 10):
  """Bar chart of the success rate per value of one column, with Wilson 95 % intervals."""
  from mjx_explorer.study import stats
  plt = pyplot_lib.pyplot()
  labels, idx = levels(_column(rows, key), bins, max_levels)
  ok = np.array([str(r["outcome"]) == "success" for r in rows])
  if ax is None:
    fig, ax = plt.subplots(figsize=(0.8 * len(labels) + 2.5, 3.0))
  else:
    fig = ax.figure
  rates, lo, hi = [], [], []
  for j in range(len(labels)):
    k, n = int(ok[idx == j].sum()), int((idx == j).sum())
    a, b = stats.wilson(k, n)
    r = k / n if n else np.nan
    rates.append(r), lo.append(r - a), hi.append(b - r)
  ax.bar(range(len(labels)), rates, yerr=[lo, hi], color="tab:green", alpha=0.7, capsize=3)
  ax.set_xticks(range(len(labels)), labels)
  ax.set_ylim(0, 1.05)
  ax.set_xlabel(key)
  ax.set_ylabel("success rate")
  fig.tight_layout()
  return fig


METRIC_LABELS = {"ct": "CT (s, successes)", "ed": "ED (m)", "f_avg": "F_avg (N)",
                 "f_avg_true": "F_avg true (N)", "dx_max": "dx_max (m)", "f_peak": "F_peak (N)"}


def distributions(rows: Sequence[Mapping[str, Any]], by: str | None = None,
                  metrics: Sequence[str] = ("ct", "f_avg"), bins: int = 15,
                  max_levels: int = 6):
  """Histograms of metrics per group (``by``: a column such as ``maze``, ``profile`` or a
  grid parameter; None: all rows). CT counts successes only; non-finite values are left out."""
  plt = pyplot_lib.pyplot()
  if by is None:
    labels, idx = ["all"], np.zeros(len(rows), int)
  else:
    labels, idx = levels(_column(rows, by), bins=max_levels, max_levels=max_levels)
  ok = np.array([str(r["outcome"]) == "success" for r in rows])
  fig, axes = plt.subplots(1, len(metrics), figsize=(4.2 * len(metrics), 3.2), squeeze=False)
  for ax, key in zip(axes[0], metrics):
    vals = _column(rows, key).astype(float)
    keep = np.isfinite(vals) & (ok if key == "ct" else True)
    finite = vals[keep]
    edges = np.linspace(finite.min(), finite.max() + 1e-9, bins + 1) if finite.size else bins
    for j, label in enumerate(labels):
      sel = vals[keep & (idx == j)]
      name = label if by is None else f"{by}={label}"
      ax.hist(sel, bins=edges, histtype="step", lw=1.5, label=f"{name} (n={sel.size})")
    ax.set_xlabel(METRIC_LABELS.get(key, key))
    ax.set_ylabel("instances")
    ax.legend(fontsize=7)
  fig.tight_layout()
  return fig


# --------------------------------------------------------------------------- tuning curves


def read_history(path) -> dict[str, np.ndarray]:
  """A tuning history CSV (``tune.py``'s history.csv, or any with ``iteration, objective``)
  as columns: floats where every cell is a number, else strings."""
  import csv
  with open(path, newline="", encoding="utf-8") as f:
    rows = list(csv.DictReader(f))
  if not rows:
    return {}
  return {k: _column(rows, k) for k in rows[0]}


_HISTORY_META = ("iteration", "estimator", "objective", "success", "instances", "nonfinite",
                 "grad_norm", "wall_s")


def tuning_curve(history, params: Sequence[str] | None = None, label: str | None = None,
                 axes=None):
  """Objective per iteration (and success rate, and the tuned parameters when present).

  Args:
    history: a history CSV path, a dict of columns, or a list of row dicts; needs
      ``objective``; ``iteration`` defaults to the row number.
    params: parameter columns to plot (default: every column that is not a metric or a
      ``grad_`` column); each is drawn relative to its first value.
    axes: (objective axes, parameter axes or None) to draw several runs on one figure.
  """
  plt = pyplot_lib.pyplot()
  if isinstance(history, (str, bytes)) or hasattr(history, "__fspath__"):
    cols = read_history(history)
  elif isinstance(history, Mapping):
    cols = {k: np.asarray(v) for k, v in history.items()}
  else:
    rows = list(history)
    cols = {k: _column(rows, k) for k in rows[0]} if rows else {}
  if "objective" not in cols:
    raise ValueError("tuning_curve: the history has no 'objective' column")
  obj = np.asarray(cols["objective"], float)
  it = np.asarray(cols.get("iteration", np.arange(len(obj))), float)
  if params is None:
    params = [k for k, v in cols.items() if k not in _HISTORY_META and not k.startswith("grad_")
              and np.asarray(v).dtype != object]
  from matplotlib.ticker import MaxNLocator
  if axes is None:
    n = 2 if params else 1
    fig, ax = plt.subplots(1, n, figsize=(5.4 * n, 3.4), squeeze=False, layout="constrained")
    ax_obj, ax_par = ax[0, 0], (ax[0, 1] if params else None)
  else:
    ax_obj, ax_par = axes
    fig = ax_obj.figure
  ax_obj.plot(it, obj, "o-", ms=3, lw=1.2, label=label or "objective")
  ax_obj.xaxis.set_major_locator(MaxNLocator(integer=True))
  ax_obj.set_xlabel("iteration")
  ax_obj.set_ylabel("objective J")
  if "success" in cols and axes is None:
    ax_s = ax_obj.twinx()
    ax_s.plot(it, np.asarray(cols["success"], float), "s--", ms=3, lw=0.8, color="tab:green",
              alpha=0.7, label="success")
    ax_s.set_ylim(-0.05, 1.05)
    ax_s.set_ylabel("success rate", color="tab:green")
  ax_obj.legend(fontsize=7, loc="upper right")
  if ax_par is not None and params:
    for k in params:
      v = np.asarray(cols[k], float)
      ref = v[0] if v.size and v[0] != 0 else 1.0
      ax_par.plot(it, v / ref, lw=1.2, label=f"{k} (start {v[0]:.4g})")
    ax_par.axhline(1.0, color="0.5", lw=0.6)
    ax_par.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax_par.set_xlabel("iteration")
    ax_par.set_ylabel("value / start value")
    ax_par.legend(fontsize=7)
  if fig.get_layout_engine() is None:
    fig.tight_layout()
  return fig


def before_after(table: Mapping[str, Mapping[str, float]], metrics: Sequence[str] = (
    "objective", "success", "f_avg", "ct_success"), ax=None):
  """Grouped bars of metrics before/after tuning: ``table[label][metric]``, e.g.
  ``{"initial": {...}, "tuned": {...}}`` (``tune.TuneResult.evaluation["heldout"]``)."""
  plt = pyplot_lib.pyplot()
  labels = list(table)
  fig, axes = plt.subplots(1, len(metrics), figsize=(2.6 * len(metrics), 3.0), squeeze=False)
  for ax, key in zip(axes[0], metrics):
    vals = [float(table[l].get(key, np.nan)) for l in labels]
    ax.bar(range(len(labels)), vals, color=[f"C{j}" for j in range(len(labels))])
    ax.set_xticks(range(len(labels)), labels)
    ax.set_title(METRIC_LABELS.get(key, key), fontsize=9)
  fig.tight_layout()
  return fig


# ---------------------------------------------------------------------------------- tables


TABLE_COLUMNS = (("outcome", "outcome", None), ("ct", "CT (s)", "{:.1f}"),
                 ("ed", "ED (m)", "{:.3f}"), ("f_avg", "F_avg (N)", "{:.1f}"),
                 ("f_peak", "F_peak (N)", "{:.1f}"), ("dx_max", "dx_max (m)", "{:.3f}"),
                 ("n_bounces", "bounces", "{:.0f}"))


def metrics_markdown(metrics: Mapping[str, Any], labels: Sequence[str],
                     columns: Sequence[tuple[str, str, str | None]] = TABLE_COLUMNS,
                     extra: Mapping[str, Sequence[Any]] | None = None) -> str:
  """A Markdown table of per-instance metrics (``Runner.run``'s dict), one row per label.

  ``extra``: more columns ``{heading: values per row}`` appended (e.g. the paper's numbers).
  """
  from mjx_explorer.loop import metrics as metrics_lib
  heads = ["run"] + [h for _, h, _ in columns] + list(extra or {})
  lines = ["| " + " | ".join(heads) + " |", "|" + "---|" * len(heads)]
  for i, label in enumerate(labels):
    cells = [str(label)]
    for key, _, fmt in columns:
      v = np.asarray(metrics[key])[i]
      if key == "outcome":
        cells.append(metrics_lib.OUTCOMES[int(v)])
      elif not np.isfinite(float(v)):
        cells.append("-")
      else:
        cells.append(fmt.format(float(v)) if fmt else str(v))
    cells += [str(vals[i]) for vals in (extra or {}).values()]
    lines.append("| " + " | ".join(cells) + " |")
  return "\n".join(lines)
