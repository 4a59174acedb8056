"""Matplotlib figures shared by the CLI and the notebooks (matplotlib is imported lazily).

Trajectory plots follow the paper's Fig. 6: maze walls, the desired path (dashed) and the
actual path coloured by FSM mode, motion-vector arrows, stiffness ellipses along the path
and force arrows; time plots of force, tracking error and mode (``trajectory_figure``).

Time plots (``time_figure``): force with the FSM thresholds, tracking error and the
stiffness along the path and along the contact force (from u1 and k_max/k_min).
Sweep plots (rows of ``sweep.read_results(...).rows()``): ``success_heatmap`` over two
columns, ``success_by`` one column, ``distributions`` (CT / F_avg histograms by group).
Tuning plots: ``tuning_curve`` (objective per iteration from a history CSV), ``before_after``.
Every function returns its figure (or a ``SuccessGrid`` holding it); ``save`` writes a PNG.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping, Sequence

import numpy as np

from mjx_explorer import maze as maze_lib
from mjx_explorer import planner as planner_lib

MODE_COLOURS = ("tab:green", "tab:orange", "tab:red")


def _plt():
  try:
    import os
    import sys
    import matplotlib
    # Agg (files only) unless a backend was chosen: pyplot already imported, MPLBACKEND set
    # (Jupyter's inline backend sets it), or running in a Jupyter kernel.
    if ("matplotlib.pyplot" not in sys.modules and not os.environ.get("MPLBACKEND")
        and "ipykernel" not in sys.modules):
      matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
  except ImportError as err:  # pragma: no cover - depends on the install
    raise RuntimeError("plotting needs matplotlib: pip install 'mjx-explorer[notebooks]'") from err
  return plt


def draw_maze(ax, geometry: maze_lib.Geometry) -> None:
  """Walls as thick grey segments, the centre line thin, the exit marked."""
  lw = max(geometry.wall_thickness * 400, 1.5)
  for x0, y0, x1, y1 in np.asarray(geometry.walls):
    ax.plot([x0, x1], [y0, y1], color="0.45", lw=lw, solid_capstyle="round", zorder=1)
  c = np.asarray(geometry.centerline)
  ax.plot(c[:, 0], c[:, 1], color="0.8", lw=0.8, ls=":", zorder=0)
  for row in np.asarray(geometry.clutter).reshape(-1, 6):
    x, y, r, half, yaw, _ = row
    d = half * np.array([np.cos(yaw), np.sin(yaw)])
    ax.plot([x - d[0], x + d[0]], [y - d[1], y + d[1]], color="0.2", lw=3, zorder=2)
  ax.plot(*geometry.exit, marker="*", color="gold", ms=14, mec="k", zorder=5)
  ax.set_aspect("equal")
  ax.set_xlabel("x (m)")
  ax.set_ylabel("y (m)")


def draw_trajectory(ax, trace, index: int = 0, k_max: float | None = None,
                    k_min: float | None = None, ellipses: int = 12, arrows: int = 12,
                    end: float | None = None) -> None:
  """Desired (dashed red) and actual path coloured by mode; ellipses and force arrows.

  ``end``: the time of the instance's outcome (metrics' ``duration``), s. What the robot does
  after it (it holds the last x_d, which lies ahead of the peg by the tracking error, so the
  peg keeps moving, e.g. out past the exit) is drawn thin and grey, not as exploration.
  """
  x = np.asarray(trace.x)[:, index, :2]
  xd = np.asarray(trace.x_des)[:, index]
  mode = np.asarray(trace.mode)[:, index]
  live = np.ones(len(x), bool) if end is None else np.asarray(trace.t)[:, index] <= end + 1e-9
  ax.plot(xd[:, 0], xd[:, 1], "r--", lw=1.0, label="desired", zorder=3)
  if not live.all():
    after = np.where(live[:, None], np.nan, x)
    first = int(np.argmin(live))  # the first row after the outcome
    if first > 0:
      after[first - 1] = x[first - 1]  # joined to the live path
    ax.plot(after[:, 0], after[:, 1], color="0.6", lw=0.8, label="after the outcome", zorder=4)
  for m, colour in enumerate(MODE_COLOURS):
    pts = np.where((mode[:, None] == m) & live[:, None], x, np.nan)
    ax.plot(pts[:, 0], pts[:, 1], color=colour, lw=2.0, label=planner_lib.MODE_NAMES[m], zorder=4)
  x = x[live]
  n = len(x)
  if n > 2 and arrows:
    idx = np.linspace(0, n - 1, arrows).astype(int)
    u1 = np.asarray(trace.u1)[live][idx, index, :2]
    f = np.asarray(trace.f_est)[live][idx, index]
    ax.quiver(x[idx, 0], x[idx, 1], u1[:, 0], u1[:, 1], color="tab:blue", scale=25, width=0.004,
              zorder=6, label="motion vector")
    ax.quiver(x[idx, 0], x[idx, 1], f[:, 0], f[:, 1], color="gold", scale=300, width=0.004,
              zorder=6, label="force")
  if k_max is not None and k_min is not None and n > 2 and ellipses:
    from matplotlib.patches import Ellipse
    idx = np.linspace(0, n - 1, ellipses).astype(int)
    u1 = np.asarray(trace.u1)[live][idx, index, :2]
    scale = 0.03 / max(k_max, k_min)
    for p, u in zip(x[idx], u1):
      angle = np.degrees(np.arctan2(u[1], u[0]))
      ax.add_patch(Ellipse(p, 2 * k_max * scale, 2 * k_min * scale, angle=angle, fill=False,
                           ec="tab:purple", lw=0.8, zorder=5))
  ax.legend(loc="best", fontsize=7)


def trajectory_figure(geometry: maze_lib.Geometry, trace, titles: Sequence[str],
                      stiffness: Sequence[tuple[float, float]] | None = None,
                      ends: Sequence[float] | None = None):
  """One panel per traced instance (the paper's Fig. 6 layout) plus force/mode time plots.

  ``ends``: per instance the time of its outcome (metrics' ``duration``), s: the path after
  it is drawn grey and the time plot marks it (see ``draw_trajectory``).
  """
  plt = _plt()
  n = len(titles)
  fig, axes = plt.subplots(2, n, figsize=(5.2 * n, 8.5), squeeze=False,
                           gridspec_kw={"height_ratios": [3, 1]})
  t = np.asarray(trace.t)[:, 0]
  for i, title in enumerate(titles):
    ax = axes[0, i]
    draw_maze(ax, geometry)
    k = stiffness[i] if stiffness else (None, None)
    end = None if ends is None else float(ends[i])
    draw_trajectory(ax, trace, i, *k, end=end)
    ax.set_title(title)
    ax2 = axes[1, i]
    f_est = np.linalg.norm(np.asarray(trace.f_est)[:, i], axis=-1)
    f_true = np.linalg.norm(np.asarray(trace.f_true)[:, i], axis=-1)
    dx = np.linalg.norm(np.asarray(trace.x_des)[:, i] - np.asarray(trace.x)[:, i, :2], axis=-1)
    ax2.plot(t, f_est, lw=1, label="|F_ext| estimated (N)")
    ax2.plot(t, f_true, lw=1, alpha=0.6, label="|F| true (N)")
    ax2.plot(t, 1000 * dx, lw=1, label="dx (mm)")
    ax2.fill_between(t, 0, np.asarray(trace.mode)[:, i] * 5, step="post", alpha=0.15,
                     color="tab:orange", label="mode x 5")
    if end is not None and end < t[-1]:
      ax2.axvline(end, color="0.4", ls=":", lw=1, label="outcome")
    ax2.set_xlabel("t (s)")
    ax2.legend(fontsize=7)
  fig.tight_layout()
  return fig


def save(fig, path, dpi: int = 110, close: bool = True) -> None:
  """Writes ``fig`` to ``path`` (parent folders created); closes it unless ``close=False``
  (a notebook that still shows it)."""
  from pathlib import Path
  Path(path).parent.mkdir(parents=True, exist_ok=True)
  fig.savefig(path, dpi=dpi)
  if close:
    _plt().close(fig)


# ------------------------------------------------------------------------------ time plots


def _col(trace, name: str, index: int) -> np.ndarray:
  """One instance's series of a trace field (time-major trace: (T, B, ...))."""
  return np.asarray(getattr(trace, name))[:, index]


def stiffness_along(trace, index: int, k_max: float, k_min: float,
                    direction: str = "path", min_speed: float = 1e-3,
                    min_force: float = 0.5) -> np.ndarray:
  """Stiffness d^T K d (N/m) along a unit direction d per trace row, from u1 and k_max/k_min.

  K = U diag(k_max, k_min, k_min) U^T (Eq. 9, 11), so d^T K d = k_min + (k_max - k_min)
  (u1 . d)^2. ``direction``: ``"path"``, the tangent of the actual path (NaN where the tcp
  moves slower than ``min_speed`` m/s), or ``"force"``, the direction of the estimated
  contact force (NaN below ``min_force`` N): the stiffness the wall pushes against.
  """
  u1 = _col(trace, "u1", index)[:, :2]
  u1 = u1 / np.maximum(np.linalg.norm(u1, axis=-1, keepdims=True), 1e-12)
  if direction == "path":
    x = _col(trace, "x", index)[:, :2]
    t = _col(trace, "t", index)
    if len(x) < 2:
      return np.full(len(x), np.nan)
    v = np.gradient(x, t, axis=0)
    speed = np.linalg.norm(v, axis=-1)
    d = v / np.maximum(speed, 1e-12)[:, None]
    valid = speed >= min_speed
  elif direction == "force":
    f = _col(trace, "f_est", index)
    mag = np.linalg.norm(f, axis=-1)
    d = f / np.maximum(mag, 1e-12)[:, None]
    valid = mag >= min_force
  else:
    raise ValueError(f"direction: {direction!r} (choose path or force)")
  c = np.sum(u1 * d, axis=-1)
  k = k_min + (k_max - k_min) * c ** 2
  return np.where(valid, k, np.nan)


def shade_modes(ax, t: np.ndarray, mode: np.ndarray, alpha: float = 0.15) -> None:
  """Background spans where the FSM is in Bouncing (orange) or Error (red)."""
  t, mode = np.asarray(t), np.asarray(mode)
  if len(t) == 0:
    return
  edges = np.flatnonzero(np.diff(mode)) + 1
  starts = np.concatenate([[0], edges])
  ends = np.concatenate([edges, [len(t) - 1]])
  for s, e in zip(starts, ends):
    m = int(mode[s])
    if m > 0:
      ax.axvspan(t[s], t[e], color=MODE_COLOURS[m], alpha=alpha, lw=0)


def plot_force(ax, trace, index: int = 0, f_low: float | None = None,
               f_high: float | None = None, f_abort: float | None = None) -> None:
  """|F| estimated (what the planner saw) and true over time, with the FSM thresholds."""
  t = _col(trace, "t", index)
  ax.plot(t, np.linalg.norm(_col(trace, "f_est", index), axis=-1), lw=1, label="|F| estimated")
  ax.plot(t, np.linalg.norm(_col(trace, "f_true", index), axis=-1), lw=1, alpha=0.6,
          label="|F| true")
  for value, name, style in ((f_low, "F_th_low", ":"), (f_high, "F_th_high", "--"),
                             (f_abort, "abort", "-.")):
    if value is not None:
      ax.axhline(float(value), color="0.3", ls=style, lw=0.8, label=name)
  shade_modes(ax, t, _col(trace, "mode", index))
  ax.set_ylabel("force (N)")
  ax.legend(fontsize=7, loc="upper left")


def plot_tracking_error(ax, trace, index: int = 0) -> None:
  """|x_d - x| over time (mm), the quantity whose maximum is dx_max."""
  t = _col(trace, "t", index)
  dx = np.linalg.norm(_col(trace, "x_des", index) - _col(trace, "x", index)[:, :2], axis=-1)
  ax.plot(t, 1000 * dx, lw=1, color="tab:purple", label="|x_d - x|")
  if len(dx):
    ax.axhline(1000 * np.nanmax(dx), color="tab:purple", ls=":", lw=0.8,
               label=f"max {1000 * np.nanmax(dx):.0f} mm")
  shade_modes(ax, t, _col(trace, "mode", index))
  ax.set_ylim(bottom=0)
  ax.set_ylabel("tracking error (mm)")
  ax.legend(fontsize=7, loc="upper left")


def plot_stiffness(ax, trace, index: int, k_max: float, k_min: float) -> None:
  """Stiffness along the path and along the contact force, between k_min and k_max."""
  t = _col(trace, "t", index)
  ax.plot(t, stiffness_along(trace, index, k_max, k_min, "path"), lw=1.2, label="k along path")
  ax.plot(t, stiffness_along(trace, index, k_max, k_min, "force"), lw=1.0, alpha=0.8,
          label="k along force")
  ax.axhline(float(k_max), color="0.3", ls="--", lw=0.8, label="k_max")
  ax.axhline(float(k_min), color="0.3", ls=":", lw=0.8, label="k_min")
  shade_modes(ax, t, _col(trace, "mode", index))
  ax.set_ylim(0, 1.15 * max(float(k_max), float(k_min)))
  ax.set_ylabel("stiffness (N/m)")
  ax.legend(fontsize=7, loc="lower left", ncol=2)


def time_figure(trace, titles: Sequence[str],
                stiffness: Sequence[tuple[float, float]] | None = None,
                thresholds: tuple[float, float, float] | None = (5.0, 7.0, 60.0)):
  """Per traced instance (one column each): force, tracking error and stiffness over time.

  Args:
    trace: a time-major trace (``Runner.run``), instances 0..len(titles)-1 plotted.
    stiffness: (k_max, k_min) per instance; without it the stiffness row is left out.
    thresholds: (F_th_low, F_th_high, abort) lines on the force plot, or None.
  """
  plt = _plt()
  n = len(titles)
  rows = 3 if stiffness else 2
  fig, axes = plt.subplots(rows, n, figsize=(4.6 * n, 2.3 * rows + 0.6), squeeze=False,
                           sharex="col")
  for i, title in enumerate(titles):
    plot_force(axes[0, i], trace, i, *(thresholds or (None, None, None)))
    axes[0, i].set_title(title)
    plot_tracking_error(axes[1, i], trace, i)
    if stiffness:
      plot_stiffness(axes[2, i], trace, i, *stiffness[i])
    axes[-1, i].set_xlabel("t (s)")
  fig.tight_layout()
  return fig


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
  """Counts of successes per (x, y) cell of sweep results rows (``sweep.read_results``)."""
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
  plt = _plt()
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
  from mjx_explorer import stats
  plt = _plt()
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
  plt = _plt()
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
  plt = _plt()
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
  plt = _plt()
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
  from mjx_explorer import metrics as metrics_lib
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
