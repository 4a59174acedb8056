"""The per-instance world fields, declared once: ``TABLE`` (issue 23, item 1).

A world field is a physical property of one instance's world beyond its maze, start and
noise seed: the contact of every colliding pair, the maze family member, the floor. Each
``WorldField`` entry says everything the rest of the package needs to know about it, and
the rest derives from the table: ``study.instances.Instance`` (one attribute per entry),
the sweep config's ``[world]`` schema and ``SweepConfig`` (``study.configs``), the results
columns (``study.results``), the scene presets' ``[world]`` keys (``study.scenes``), the
flags of ``mjx-explorer run`` (``run_flags``), the sweep's random draws (``study.sweep``) and
the calibration's world factors (``study.calibrate``). Adding a field is one entry here plus
its physics (the ``make_world`` keyword or ``catalog.geometry`` argument it feeds).

The simulation these fields parameterise is the peg-in-maze exploration of Kato et al.,
RA-L 2022 (Sec. IV: a 30 mm PLA peg on a Panda in 3D-printed PLA mazes); the paper gives
none of them a value, so each nominal is an assumption (docs/REPRODUCTION.md, "Contact
parameters: the value in force").
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import numbers
from typing import Any, Callable, Mapping

from mjx_explorer.world import contact
from mjx_explorer.world import limits

CONTACT, MAKE_WORLD, GEOMETRY = "contact", "make_world", "geometry"
"""Where a field's value goes: a contact keyword of ``scene.make_world`` (set on every
colliding geom by ``scene.contact_fields``), another keyword of ``scene.make_world`` (its
own model fields), or a keyword of ``catalog.geometry`` (the maze family member, before
any model field)."""

FLOOR_GAP = 0.002
"""m: the nominal gap between the peg's bottom and the maze's base plate at the z set-point:
the peg is held 2 mm clear (the model before the floor existed; ``scene.PEG_CLEARANCE``)."""


@dataclasses.dataclass(frozen=True)
class WorldField:
  """One per-instance world field: what it is, its limits, and where it goes.

  Attributes:
    name: the field's name: the ``Instance`` attribute, the sweep config's ``[world]`` and
      ``[grid]`` key, the results column and the scene preset's ``[world]`` key.
    unit: "m", "s" or "-" (dimensionless).
    nominal: the value of an instance that gives none; None: the maze's own (family fields).
    lo, hi: the physical range, open (``lo_open``, ``hi_open``) or closed at each end.
    lo_why, hi_why: why each bound, one phrase each (the error message quotes it).
    writes: the model field(s) or geometry the value sets.
    target: ``CONTACT``, ``MAKE_WORLD`` or ``GEOMETRY``: the builder whose keyword ``name``
      it is.
    first: friction's historic place, before every later field: drawn before the sweep's
      ``[random]`` parameters and its column before ``seed``. A new field is not ``first``:
      it is drawn after all others and its column comes after theirs, so a config or a
      results file without it draws and reads what it did before it existed.
    help: one line for ``run --help`` and the config docs.
    lo_steps: if > 0 the lower bound is ``lo_steps`` timesteps (``lo`` at 1 ms) instead.
  """

  name: str
  unit: str
  nominal: float | None
  lo: float
  hi: float
  lo_why: str
  hi_why: str
  writes: str
  target: str
  help: str
  lo_open: bool = False
  hi_open: bool = False
  first: bool = False
  lo_steps: float = 0.0

  @property
  def column(self) -> str:
    """Its column of results.csv ('' in a row: the nominal)."""
    return self.name

  @property
  def preset_key(self) -> str:
    """Its key under a scene preset's ``[world]``."""
    return self.name

  @property
  def flag(self) -> str:
    """Its flag of ``mjx-explorer run``."""
    return "--" + self.name.replace("_", "-")

  def draw(self, rng, bounds: tuple[float, float] | None) -> float | None:
    """A sweep's value: uniform over the config's ``[lo, hi]``; None without a range.

    One uniform is consumed either way, so whether one field has a range never shifts the
    draws of another (``sweep.plan_one``)."""
    x = float(rng.uniform(*(bounds or (0.0, 1.0))))
    return x if bounds is not None else None

  def low(self, timestep: float = 0.001) -> float:
    return self.lo_steps * timestep if self.lo_steps else self.lo

  def problem(self, value: Any, timestep: float = 0.001) -> str | None:
    """Why ``value`` is outside the physical range (one phrase), or None."""
    unit = "" if self.unit == "-" else f" {self.unit}"
    if (isinstance(value, bool) or not isinstance(value, numbers.Real)
        or not math.isfinite(value)):
      return f"must be a finite number, got {value!r}"
    lo = self.low(timestep)
    if value < lo or (self.lo_open and value == lo):
      bound = (f">= {self.lo_steps:g} timesteps ({lo:g} s; {self.lo_why})" if self.lo_steps
               else f"{'>' if self.lo_open else '>='} {lo:g}{unit} ({self.lo_why})")
      return f"must be {bound}, got {value!r}"
    if value > self.hi or (self.hi_open and value == self.hi):
      return (f"must be {'<' if self.hi_open else '<='} {self.hi:g}{unit} ({self.hi_why}), "
              f"got {value!r}")
    return None

  def range_text(self) -> str:
    lo = (f"{self.lo_steps:g} timesteps" if self.lo_steps else f"{self.lo:g}")
    return f"{'(' if self.lo_open else '['}{lo}, {self.hi:g}{')' if self.hi_open else ']'}"


TABLE: tuple[WorldField, ...] = (
    WorldField(
        "friction", "-", contact.FRICTION, 0.0, 2.0, lo_open=True,
        lo_why="0 is a frictionless contact, which no printed part is",
        hi_why="dry polymer contacts stay below about 1 (PLA on PLA 0.2-0.7); 2 is beyond "
               "rubber on rubber",
        writes="geom_friction[:, 0] of every colliding geom (peg, walls, screws, the floor)",
        target=CONTACT, first=True,
        help="sliding friction of every contact pair (nominal: PLA on PLA)"),
    WorldField(
        "solref_timeconst", "s", contact.SOLREF_TIMECONST, 0.002, 0.05, lo_steps=2.0,
        lo_why="MuJoCo raises smaller values to that",
        hi_why="softer contacts let a 20 N push sink the peg about 2 cm, through a 10 mm wall "
               "(penetration ~ F (dmax tc zeta)^2 / m)",
        writes="geom_solref[:, 0] of every colliding geom", target=CONTACT,
        help="contact solref time constant"),
    WorldField(
        "solref_dampratio", "-", contact.SOLREF_DAMPRATIO, 0.0, 2.0, lo_open=True,
        lo_why="an undamped or negative ratio is no contact MuJoCo honours as one",
        hi_why="MuJoCo's contact stiffness falls as 1/zeta^2: at 2 it is 4 times softer, "
               "a 20 N push sinks the peg past 1 cm",
        writes="geom_solref[:, 1] of every colliding geom", target=CONTACT,
        help="contact solref damping ratio"),
    WorldField(
        "solimp_dmin", "-", contact.SOLIMP[0], 0.0, 1.0, lo_open=True, hi_open=True,
        lo_why="MuJoCo clamps to [0.0001, 0.9999]", hi_why="MuJoCo clamps to [0.0001, 0.9999]",
        writes="geom_solimp[:, 0] of every colliding geom", target=CONTACT,
        help="contact solimp dmin (impedance at zero penetration)"),
    WorldField(
        "solimp_width", "m", contact.SOLIMP[2], 0.0, 0.01, lo_open=True,
        lo_why="a zero width is a step MuJoCo does not take",
        hi_why="the impedance would still be rising when the peg is through a 10 mm wall",
        writes="geom_solimp[:, 2] of every colliding geom", target=CONTACT,
        help="contact solimp width (penetration over which the impedance rises)"),
    WorldField(
        "channel_width", "m", None, limits.PEG_DIAMETER + limits.CLEARANCE,
        limits.MAX_CHANNEL_WIDTH, lo_why="the 30 mm peg plus 2 mm clearance",
        hi_why=limits.MAX_CHANNEL_WIDTH_WHY,
        writes="the maze family member's walls (catalog.family)", target=GEOMETRY,
        help="maze family: free channel width (each maze checks its own members)"),
    WorldField(
        "arc_scale", "-", None, 0.0, 4.0, lo_open=True,
        lo_why="a radius must be positive",
        hi_why="no physics of its own beyond each maze's family check (maze 1 fails above "
               "1.2, maze 3 passes 4); it catches a radius given in mm",
        writes="the maze family member's arc radii, length kept (catalog.family)",
        target=GEOMETRY, help="maze family: arc radii scale, centre-line length kept"),
    WorldField(
        "floor_gap", "m", FLOOR_GAP, -0.02, 0.01,
        lo_why="20 mm into the floor is 6-20 N of normal force at the paper's 300-1000 N/m, "
               "the order of its contact forces; deeper makes the maze a friction test",
        hi_why="the shipped 40 mm walls are capsule rods 15-25 mm above the floor, which meet "
               "the peg's straight side only up to a 10 mm gap; higher, its rounded bottom rides "
               "over them",
        writes="the z set-point x_d,z (World.z_des), the start height (World.x0, qpos0) and "
               "the floor geom's geom_pos (the scene has a floor: SceneConfig.floor)",
        target=MAKE_WORLD,
        help="gap between the peg's bottom and the floor at the z set-point (<= 0 presses on it)"),
)
"""Every world field, in the order of ``Instance``, the sweep's draws and the columns.

Notes on single entries:

- friction: the one sliding friction of every colliding geom; MuJoCo's ``fricmix`` max
  rule with equal values leaves it in force for every pair (``contact`` module docstring),
  the floor's pair included: a separate floor friction is not a field.
- floor_gap: with a value the scene has a floor (``scene.SceneConfig.floor``): a plane at
  the maze's ``floor_z`` colliding with the peg only (the screws already drag over it by
  their joint friction), with the instance's contact values. The peg starts at
  ``max(floor_gap, 0)`` above it and is held at ``floor_gap``; at ``floor_gap <= 0`` the z
  impedance presses it down with a normal force of k_z |floor_gap| (k_z = ``k_min``: the
  stiffness ellipsoid's axis across the motion, Eq. 9-11 of the paper). An instance without
  a value (None) keeps the scene of before the field existed: no floor geom at all, the
  peg held ``FLOOR_GAP`` above where the floor would be, so the nominal model and its
  compiled program stay exactly the old ones. An explicit ``floor_gap = 0.002`` has the
  floor, 2 mm below the peg: no contact force, and on the CPU the same trajectory bit for
  bit (the floating peg on l_corner, 1.5 s, batch 2, measured 2026-12-18), but it is
  another model and program, so that identity is not promised.
"""

BY_NAME: Mapping[str, WorldField] = {f.name: f for f in TABLE}
KEYS: tuple[str, ...] = tuple(f.name for f in TABLE)
"""Every world field's name, in table order."""
CONTACT_KEYS: tuple[str, ...] = tuple(f.name for f in TABLE if f.target == CONTACT)
"""The contact fields (``scene.contact_fields``): friction, solref and solimp."""
MAKE_WORLD_KEYS: tuple[str, ...] = tuple(f.name for f in TABLE if f.target in (CONTACT, MAKE_WORLD))
"""Every keyword of ``scene.make_world`` beyond the start: the contact fields, the floor."""
GEOMETRY_KEYS: tuple[str, ...] = tuple(f.name for f in TABLE if f.target == GEOMETRY)
"""The ``catalog.geometry`` keywords (the maze family): channel_width, arc_scale."""
FIRST: tuple[WorldField, ...] = tuple(f for f in TABLE if f.first)
LATER: tuple[WorldField, ...] = tuple(f for f in TABLE if not f.first)


def check_value(name: str, value: Any, timestep: float = 0.001) -> None:
  """Raises ValueError ``"<name>: <problem>"`` if ``value`` is outside the field's range."""
  problem = BY_NAME[name].problem(value, timestep)
  if problem:
    raise ValueError(f"{name}: {problem}")


def check_all(values: Mapping[str, Any], timestep: float = 0.001) -> None:
  """``check_value`` of every given value that is not None, in table order."""
  for f in TABLE:
    if values.get(f.name) is not None:
      check_value(f.name, values[f.name], timestep)


def nominal(name: str) -> float | None:
  return BY_NAME[name].nominal


def contact_values(**given: float | None) -> dict[str, float]:
  """The contact values in force for these keywords (``None`` or absent: the nominal)."""
  unknown = set(given) - set(CONTACT_KEYS)
  if unknown:
    raise TypeError(f"contact_values: unknown field(s) {sorted(unknown)}")
  return {k: float(BY_NAME[k].nominal if given.get(k) is None else given[k])
          for k in CONTACT_KEYS}


def declare(kind: Any) -> Callable[[type], type]:
  """A class decorator (under ``dataclasses.dataclass``) that appends one field per table
  entry, of annotation ``kind`` and default None, after the class's own fields: how
  ``Instance`` and ``SweepConfig`` get theirs."""
  def add(cls: type) -> type:
    notes = dict(inspect.get_annotations(cls))  # the class's own, in order
    for f in TABLE:
      notes[f.name] = kind
      setattr(cls, f.name, None)
    cls.__annotations__ = notes
    return cls
  return add
