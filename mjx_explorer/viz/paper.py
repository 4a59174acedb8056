"""The paper's figures, shared by the CLI and the notebooks (matplotlib is imported lazily).

Trajectory plots follow the paper's Fig. 6: maze walls, the desired path (dashed) and the
actual path coloured by FSM mode, motion-vector arrows, stiffness ellipses along the path
and force arrows; time plots of force, tracking error and mode (``trajectory_figure``).

Time plots (``time_figure``): force with the FSM thresholds, tracking error and the
stiffness along the path and along the contact force (from u1 and k_max/k_min).
Every function returns its figure; ``save`` writes a PNG (``write_trajectory_plot`` both).
Sweep and tuning plots are in ``viz/study.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Sequence

import numpy as np

from mjx_explorer.planning import modes as modes_lib
from mjx_explorer.world import maze as maze_lib
from mjx_explorer.viz import pyplot as pyplot_lib

MODE_COLOURS = modes_lib.COLOURS
"""Colour of each FSM mode, indexed by mode (``planning.modes``)."""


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
  for m, mode_info in enumerate(modes_lib.MODES):
    pts = np.where((mode[:, None] == m) & live[:, None], x, np.nan)
    ax.plot(pts[:, 0], pts[:, 1], color=mode_info.colour, lw=2.0, label=mode_info.name,
            zorder=4)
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
  plt = pyplot_lib.pyplot()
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
    pyplot_lib.pyplot().close(fig)


def write_trajectory_plot(path: Path, geometry, trace, titles: Sequence[str],
                          gains: Sequence[tuple[float, float]], ends) -> list[Path]:
  """Saves ``trajectory_figure`` (the path after each outcome greyed) to ``path``.

  Returns ``[path]``, or ``[]`` with one line on stderr where no plot can be drawn.
  """
  try:
    if getattr(geometry, "dim", 2) == 3:  # a 3-D maze: plan and side views (viz.maze3d)
      from mjx_explorer.viz import maze3d as maze3d_viz  # noqa: PLC0415
      fig = maze3d_viz.trajectory_figure(geometry, trace, titles, ends=ends)
    else:
      fig = trajectory_figure(geometry, trace, titles, gains, ends=ends)
    save(fig, path)
  except RuntimeError as err:
    print(f"mjx-explorer: no plot: {err}", file=sys.stderr)
    return []
  return [path]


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
  plt = pyplot_lib.pyplot()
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
