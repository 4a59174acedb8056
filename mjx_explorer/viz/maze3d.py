"""Trajectory plots of 3-D mazes (``world.maze3d``; issue 29): a plan view and a side view
along the path, one column per traced instance (matplotlib imported lazily)."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from mjx_explorer.planning import modes as modes_lib
from mjx_explorer.world import maze3d
from mjx_explorer.viz import pyplot as pyplot_lib


def trajectory_figure(geometry: maze3d.Geometry3, trace, titles: Sequence[str],
                      ends: Sequence[float] | None = None):
  """Top: the plan (x, y) of the channel (its width drawn around the centre line) and the
  peg's path coloured by FSM mode; bottom: height z against the distance along the centre
  line, the channel's floor and ceiling and the peg's centre. ``ends``: each instance's
  outcome time, s (the path after it is grey)."""
  plt = pyplot_lib.pyplot()
  n = len(titles)
  fig, axes = plt.subplots(2, n, figsize=(5.2 * n, 8.0), squeeze=False,
                           gridspec_kw={"height_ratios": [3, 2]})
  t = np.asarray(trace.t)[:, 0]
  c, s = geometry.centerline, geometry.centerline_s
  half = geometry.channel_height / 2
  for i, title in enumerate(titles):
    x = np.asarray(trace.x)[:, i]
    mode = np.asarray(trace.mode)[:, i]
    after = t > (np.inf if ends is None else float(ends[i]))
    top, side = axes[0, i], axes[1, i]
    top.plot(c[:, 0], c[:, 1], color="0.85", lw=14, solid_capstyle="butt", zorder=1)
    top.plot(c[:, 0], c[:, 1], color="0.5", lw=0.8, ls="--", zorder=2)
    prog = maze3d.progress(geometry, x)
    for k in range(len(c) - 1):  # floor to ceiling of each piece (none for a shaft's)
      rise, run = c[k + 1, 2] - c[k, 2], s[k + 1] - s[k]
      if abs(rise) < 0.99 * run:
        tilt = half * run / (run**2 - rise**2) ** 0.5  # the vertical half-height
        side.fill_between(s[k:k + 2], c[k:k + 2, 2] - tilt, c[k:k + 2, 2] + tilt,
                          color="0.85", lw=0)
    side.plot(s, c[:, 2], color="0.5", lw=0.8, ls="--")
    for k, m in enumerate(modes_lib.MODES):
      sel = (mode == k) & ~after
      top.scatter(x[sel, 0], x[sel, 1], s=3, color=m.colour, label=m.name, zorder=3)
      side.scatter(prog[sel], x[sel, 2], s=3, color=m.colour, zorder=3)
    top.scatter(x[after, 0], x[after, 1], s=2, color="0.6", zorder=3)
    lo, hi = c[:, :2].min(0), c[:, :2].max(0)
    span = max(hi - lo) / 2 + 2 * geometry.channel_width
    mid = (lo + hi) / 2
    top.set_xlim(mid[0] - span, mid[0] + span)
    top.set_ylim(mid[1] - span, mid[1] + span)
    top.set_aspect("equal")
    top.set_xlabel("x (m)")
    top.set_ylabel("y (m)")
    top.set_title(title)
    top.legend(fontsize=7, loc="best")
    side.set_xlabel("distance along the centre line (m)")
    side.set_ylabel("z (m)")
  fig.tight_layout()
  return fig
