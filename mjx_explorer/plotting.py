"""Matplotlib figures shared by the CLI and the notebooks (matplotlib is imported lazily).

Trajectory plots follow the paper's Fig. 6: maze walls, the desired path (dashed) and the
actual path coloured by FSM mode, motion-vector arrows, stiffness ellipses along the path
and force arrows; time plots of force, tracking error and mode.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from mjx_explorer import maze as maze_lib
from mjx_explorer import planner as planner_lib

MODE_COLOURS = ("tab:green", "tab:orange", "tab:red")


def _plt():
  try:
    import matplotlib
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
                    k_min: float | None = None, ellipses: int = 12, arrows: int = 12) -> None:
  """Desired (dashed red) and actual path coloured by mode; ellipses and force arrows."""
  x = np.asarray(trace.x)[:, index, :2]
  xd = np.asarray(trace.x_des)[:, index]
  mode = np.asarray(trace.mode)[:, index]
  ax.plot(xd[:, 0], xd[:, 1], "r--", lw=1.0, label="desired", zorder=3)
  for m, colour in enumerate(MODE_COLOURS):
    pts = np.where(mode[:, None] == m, x, np.nan)
    ax.plot(pts[:, 0], pts[:, 1], color=colour, lw=2.0, label=planner_lib.MODE_NAMES[m], zorder=4)
  n = len(x)
  if n > 2 and arrows:
    idx = np.linspace(0, n - 1, arrows).astype(int)
    u1 = np.asarray(trace.u1)[idx, index, :2]
    f = np.asarray(trace.f_est)[idx, index]
    ax.quiver(x[idx, 0], x[idx, 1], u1[:, 0], u1[:, 1], color="tab:blue", scale=25, width=0.004,
              zorder=6, label="motion vector")
    ax.quiver(x[idx, 0], x[idx, 1], f[:, 0], f[:, 1], color="gold", scale=300, width=0.004,
              zorder=6, label="force")
  if k_max is not None and k_min is not None and n > 2 and ellipses:
    from matplotlib.patches import Ellipse
    idx = np.linspace(0, n - 1, ellipses).astype(int)
    u1 = np.asarray(trace.u1)[idx, index, :2]
    scale = 0.03 / max(k_max, k_min)
    for p, u in zip(x[idx], u1):
      angle = np.degrees(np.arctan2(u[1], u[0]))
      ax.add_patch(Ellipse(p, 2 * k_max * scale, 2 * k_min * scale, angle=angle, fill=False,
                           ec="tab:purple", lw=0.8, zorder=5))
  ax.legend(loc="best", fontsize=7)


def trajectory_figure(geometry: maze_lib.Geometry, trace, titles: Sequence[str],
                      stiffness: Sequence[tuple[float, float]] | None = None):
  """One panel per traced instance (the paper's Fig. 6 layout) plus force/mode time plots."""
  plt = _plt()
  n = len(titles)
  fig, axes = plt.subplots(2, n, figsize=(5.2 * n, 8.5), squeeze=False,
                           gridspec_kw={"height_ratios": [3, 1]})
  t = np.asarray(trace.t)[:, 0]
  for i, title in enumerate(titles):
    ax = axes[0, i]
    draw_maze(ax, geometry)
    k = stiffness[i] if stiffness else (None, None)
    draw_trajectory(ax, trace, i, *k)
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
    ax2.set_xlabel("t (s)")
    ax2.legend(fontsize=7)
  fig.tight_layout()
  return fig


def save(fig, path) -> None:
  fig.savefig(path, dpi=110)
  _plt().close(fig)
