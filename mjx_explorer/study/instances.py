"""Instances and their worlds: maze specs, start perturbations, contact and noise seeds.

An ``Instance`` is one explorer in one world: a maze (shipped name, file path or
``gen:<seed>`` for a generated maze), a start perturbation, the seed of its sensor noise and
one attribute per world field of ``fields.TABLE`` (the contact of every colliding pair, the
maze family member, the floor gap; None: the nominal). A ``Planned`` instance
adds its place in a study and its parameters. ``scene_for`` sizes the scene that holds a
set of instances, ``worlds`` stacks their worlds.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from mjx_explorer.world import catalog
from mjx_explorer.world import fields as fields_lib
from mjx_explorer.world import scene as scene_lib
from mjx_explorer.world import worlds as worlds_lib

Generator = tuple[tuple[str, Any], ...]
"""Sorted keyword options of ``catalog.generate`` for the ``gen:<seed>`` specs."""

@dataclasses.dataclass(frozen=True)
@fields_lib.declare(float | None)
class Instance:
  """One explorer's world. ``maze``: shipped name, path or ``gen:<seed>``.

  Then one attribute per entry of ``fields.TABLE`` (after ``seed``, keyword arguments; None:
  the field's nominal, the maze's own for the family): friction, solref_timeconst (s),
  solref_dampratio, solimp_dmin, solimp_width (m), channel_width (m), arc_scale, floor_gap (m).
  """

  maze: str
  lateral: float = 0.0      # m, start offset across the channel (+ = left)
  heading: float = 0.0      # deg, start heading offset
  seed: int = 0             # sensor-noise PRNG seed

  @property
  def world(self) -> dict[str, float | None]:
    """Every world field's value (``fields.KEYS``; None: the nominal)."""
    return {k: getattr(self, k) for k in fields_lib.KEYS}

  @property
  def contact(self) -> dict[str, float | None]:
    """The contact keywords of ``worlds.make_world`` (``fields.CONTACT_KEYS``)."""
    return {k: getattr(self, k) for k in fields_lib.CONTACT_KEYS}

  @property
  def make_world_kwargs(self) -> dict[str, float | None]:
    """Every keyword of ``worlds.make_world`` it sets (``fields.MAKE_WORLD_KEYS``)."""
    return {k: getattr(self, k) for k in fields_lib.MAKE_WORLD_KEYS}

  def geometry(self, generator: Generator = ()):
    """The geometry of this instance's maze (its family member: ``catalog.family``)."""
    return catalog.geometry(self.maze, generator,
                            **{k: getattr(self, k) for k in fields_lib.GEOMETRY_KEYS})


@dataclasses.dataclass(frozen=True)
class Planned:
  """One instance of a study: where it runs, its world, its parameters and time limit.

  Attributes:
    index: its row in the study. instance: its world.
    params: every ``Params`` field ``(name, value)`` (float32 values as floats).
    cell, chunk: a sweep's grid cell and chunk. limit: its own time limit, s (None: the
      rollout's duration). label: a name for tables.
  """

  index: int
  instance: Instance
  params: tuple[tuple[str, float], ...]
  cell: int = 0
  chunk: int = 0
  limit: float | None = None
  label: str = ""

  @property
  def values(self) -> dict[str, float]:
    return dict(self.params)


def generated(seed: int, n: int) -> list[str]:
  """``n`` generated-maze specs ``gen:<s>`` with distinct seeds drawn from ``seed``."""
  if not n:
    return []
  seeds = np.random.default_rng(seed).choice(2**31 - 1, size=n, replace=False)
  return [f"gen:{int(s)}" for s in seeds]


def scene_for(instances: Sequence[Instance], robot: str = "panda", generator: Generator = (),
              window_label: str = "window", **options) -> scene_lib.SceneConfig:
  """The smallest scene config that holds every instance's maze, with a floor where one sets
  ``floor_gap`` (or ``floor=True`` asks for one: later instances of a study may set it).

  Where a maze of the set has screws (clutter), the walls are boxes from the floor up
  (``wall_geom = "box"``, unless ``options`` name one): a capsule wall is a rod 15-25 mm above
  the floor, which a screw lying on the floor passes under, so that it could neither wedge
  against a wall nor stay in the channel (docs/FIDELITY.md, H12)."""
  mazes = {i.maze for i in instances}
  if catalog.clutter_slots(mazes, generator):
    options.setdefault("wall_geom", "box")
  dims = {getattr(catalog.geometry(s, generator), "dim", 2) for s in mazes}
  if 3 in dims:  # a 3-D maze's floor and ceiling slabs are boxes (world.scene3d)
    if len(dims) > 1:
      from mjx_explorer.user_input import UserError  # noqa: PLC0415
      raise UserError(f"maze: {', '.join(sorted(mazes))}: planar and 3-D mazes in one batch "
                      "(the planner's vector size is one per compiled program)")
    options.setdefault("wall_geom", "box")
  options["floor"] = options.get("floor", False) or any(i.floor_gap is not None
                                                        for i in instances)
  n_walls = catalog.wall_slots(mazes, generator=generator)
  window = options.get("window", 0)
  if window > n_walls:  # before any compute (XLA's top_k would fail half a minute later)
    from mjx_explorer.user_input import UserError  # noqa: PLC0415
    raise UserError(f"{window_label}: {window} wall slots are more than the {n_walls} the "
                    f"scene holds (the most walls of its mazes, rounded up to 8); use at most "
                    f"{n_walls} (the full scene's model) or 0 (the full scene)")
  return scene_lib.SceneConfig(robot=robot, n_walls=n_walls,
                               n_clutter=catalog.clutter_slots(mazes, generator), **options)


def world_of(config: scene_lib.SceneConfig, instance: Instance,
             generator: Generator = ()) -> scene_lib.World:
  """The world of one instance (numpy leaves, unbatched): planar or 3-D (``worlds``)."""
  return worlds_lib.make_world(config, instance.geometry(generator), instance.lateral,
                               instance.heading, **instance.make_world_kwargs)


def worlds(config: scene_lib.SceneConfig, instances: Sequence[Instance],
           generator: Generator = ()) -> scene_lib.World:
  """Stacked worlds of a batch of instances."""
  return scene_lib.stack([world_of(config, i, generator) for i in instances])


def world_error(config: scene_lib.SceneConfig, inst: Instance,
                generator: Generator = ()) -> str | None:
  """Why the world of ``inst`` cannot be built (a start out of reach), or None."""
  try:
    worlds(config, [inst], generator)
  except ValueError as err:  # MazeError too: a family member that is no valid maze
    return str(err)
  return None


def keys(instances: Sequence[Instance]) -> jax.Array:
  return jnp.stack([jax.random.PRNGKey(i.seed) for i in instances])


def time_limit(length: float, v_explore: float) -> float:
  """Episode limit: three times the optimal completion time, at least 30 s."""
  return max(30.0, math.ceil(3.0 * length / v_explore / 5.0) * 5.0)


def draw_starts(specs: Sequence[str], starts: int, seed: int, lateral: tuple[float, float],
                heading: tuple[float, float]) -> list[Instance]:
  """``starts`` instances per maze; instance i draws its start offset (m), heading (deg) and
  noise seed from ``default_rng([seed, i])``."""
  out = []
  for i in range(len(specs) * starts):
    rng = np.random.default_rng([seed, i])
    lat, head = float(rng.uniform(*lateral)), float(rng.uniform(*heading))
    out.append(Instance(specs[i // starts], lat, head, seed=int(rng.integers(0, 2**31 - 1))))
  return out
