"""Contact parameters of every colliding pair: nominal values, checks, MuJoCo's values in force.

MuJoCo combines the two geoms of a contact pair: the larger friction wins (``opt.fricmix``
max, equal priorities) and solref/solimp are mixed by ``solmix``. So every geom that can
collide (the peg, the walls, the screws) carries the same values, taken from the instance
(``scene.make_world``'s ``friction``, ``solref_timeconst``, ``solref_dampratio``,
``solimp_dmin``, ``solimp_width``; ``None`` means the nominal value below), and the value in force for every pair is exactly that value.
docs/REPRODUCTION.md lists every contact parameter with its value in force; ``in_force``
reads them back from MuJoCo's own contact list.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np


FRICTION = 0.4
"""Nominal sliding friction of every contact (peg-wall, peg-screw, screw-wall): PLA on PLA.

An assumption: tribometer studies of 3D-printed PLA report about 0.2-0.7 (docs/REPRODUCTION.md,
"Contact parameters: the value in force"); a per-instance world field (``scene.make_world(friction=...)``)."""

FRICTION_TORSIONAL, FRICTION_ROLLING = 0.005, 0.0001
"""MuJoCo's defaults. Inert: contacts have condim 3 (sliding friction only)."""

SOLREF_TIMECONST, SOLREF_DAMPRATIO = 0.02, 1.0
"""Nominal contact solref (MuJoCo's default): time constant, s, and damping ratio.

Per-instance world fields. MuJoCo raises a time constant below 2 timesteps to 2 timesteps
(``refsafe``), so smaller values are refused (``check``), never silently changed."""

SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)
"""Nominal contact solimp (MuJoCo's default): dmin, dmax, width (m), midpoint, power.

dmin (impedance at zero penetration) and width (penetration over which the impedance rises
from dmin to dmax) are per-instance world fields ``solimp_dmin`` and ``solimp_width``."""

KEYS = ("friction", "solref_timeconst", "solref_dampratio", "solimp_dmin", "solimp_width")
"""The per-instance contact keywords, in this order everywhere (``values``, ``check``)."""

CONDIM = 3
"""Contact dimensionality: normal and two sliding directions (pyramidal cone, MuJoCo's default)."""


def defaults_xml() -> str:
  """The top-level geom default that every scene geom inherits (robot and maze alike)."""
  v = lambda xs: " ".join(f"{float(x):.9g}" for x in xs)
  return (f'condim="{CONDIM}" friction="{v((FRICTION, FRICTION_TORSIONAL, FRICTION_ROLLING))}" '
          f'solref="{v((SOLREF_TIMECONST, SOLREF_DAMPRATIO))}" solimp="{v(SOLIMP)}"')


NOMINAL = dict(zip(KEYS, (FRICTION, SOLREF_TIMECONST, SOLREF_DAMPRATIO, SOLIMP[0], SOLIMP[2])))


def values(friction: float | None = None, solref_timeconst: float | None = None,
           solref_dampratio: float | None = None, solimp_dmin: float | None = None,
           solimp_width: float | None = None) -> dict[str, float]:
  """The contact values in force for these keywords (``None``: the nominal value)."""
  given = dict(zip(KEYS, (friction, solref_timeconst, solref_dampratio, solimp_dmin,
                          solimp_width)))
  return {k: NOMINAL[k] if v is None else float(v) for k, v in given.items()}


def solimp(dmin: float, width: float) -> tuple[float, ...]:
  """The five solimp values with ``dmin`` and ``width`` set (dmax, midpoint, power nominal)."""
  return (dmin, SOLIMP[1], width, SOLIMP[3], SOLIMP[4])


def check(friction: float | None = None, solref_timeconst: float | None = None,
          solref_dampratio: float | None = None, solimp_dmin: float | None = None,
          solimp_width: float | None = None, timestep: float = 0.001) -> None:
  """Raises ValueError naming the field if a contact value is outside what MuJoCo honours."""
  if friction is not None and not (math.isfinite(friction) and friction > 0.0):
    raise ValueError(f"friction: must be a finite number > 0, got {friction!r}")
  if solref_timeconst is not None and not (
      math.isfinite(solref_timeconst) and solref_timeconst >= 2 * timestep):
    raise ValueError(f"solref_timeconst: must be >= 2 timesteps ({2 * timestep:g} s; MuJoCo "
                     f"raises smaller values to that), got {solref_timeconst!r}")
  if solref_dampratio is not None and not (
      math.isfinite(solref_dampratio) and solref_dampratio > 0.0):
    raise ValueError(f"solref_dampratio: must be a finite number > 0, got {solref_dampratio!r}")
  if solimp_dmin is not None and not (math.isfinite(solimp_dmin) and 0.0 < solimp_dmin < 1.0):
    raise ValueError(f"solimp_dmin: must be in (0, 1) (MuJoCo clamps to [0.0001, 0.9999]), "
                     f"got {solimp_dmin!r}")
  if solimp_width is not None and not (math.isfinite(solimp_width) and solimp_width > 0.0):
    raise ValueError(f"solimp_width: must be a finite number > 0 (m), got {solimp_width!r}")


def in_force(m: mujoco.MjModel, d: mujoco.MjData) -> list[dict]:
  """The parameters MuJoCo C uses for each active contact of ``d`` (call after ``mj_forward``).

  Per contact, after MuJoCo's combination rules: friction (5: sliding x2, torsional,
  rolling x2), solref, solimp, dim, margin and gap; with the model-wide cone, impratio and
  solver iterations beside them.
  """
  out = []
  for c in d.contact[:d.ncon]:
    g1, g2 = int(c.geom1), int(c.geom2)
    out.append({"geom": (g1, g2), "friction": np.array(c.friction), "solref": np.array(c.solref),
                "solimp": np.array(c.solimp), "dim": int(c.dim),
                "margin": float(m.geom_margin[g1] + m.geom_margin[g2]),
                "gap": float(m.geom_gap[g1] + m.geom_gap[g2]),
                "cone": mujoco.mjtCone(m.opt.cone).name, "impratio": float(m.opt.impratio),
                "iterations": int(m.opt.iterations), "ls_iterations": int(m.opt.ls_iterations)})
  return out
