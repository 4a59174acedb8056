"""The per-instance world of any maze: planar (``scene.make_world``) or 3-D
(``scene3d.make_world``), picked by the geometry's ``dim``.
"""

from __future__ import annotations

from mjx_explorer.world import scene as scene_lib
from mjx_explorer.world import scene3d


def make_world(config: scene_lib.SceneConfig, geometry, lateral: float = 0.0,
               heading_deg: float = 0.0, floor_gap: float | None = None,
               **contact_values: float | None) -> scene_lib.World:
  """The world of one maze's geometry (``maze.Geometry`` or ``maze3d.Geometry3``), one start
  perturbation and contact: ``scene.make_world``'s arguments, errors and result.

  Raises:
    ValueError: as ``scene.make_world`` or ``scene3d.make_world``.
  """
  make = scene3d.make_world if getattr(geometry, "dim", 2) == 3 else scene_lib.make_world
  return make(config, geometry, lateral, heading_deg, floor_gap, **contact_values)
