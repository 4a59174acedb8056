"""Contact parameters of every colliding pair: nominal values, MuJoCo's rules and values in force.

MuJoCo combines the two geoms of a contact pair: the larger friction wins (``opt.fricmix``
max, equal priorities) and solref/solimp are mixed by ``solmix``. So every geom that can
collide (the peg, the walls, the screws) carries the same values, taken from the instance
(``scene.make_world``'s ``friction``, ``solref_timeconst``, ``solref_dampratio``,
``solimp_dmin``, ``solimp_width``; ``None`` means the nominal value below), and the value in
force for every pair is exactly that value. The fields themselves, their ranges and the
values in force are declared once in ``fields.TABLE`` (``fields.contact_values``,
``fields.check_value``); this module holds MuJoCo's side: the nominal numbers and rules.
docs/REPRODUCTION.md lists every contact parameter with its value in force; ``in_force``
reads them back from MuJoCo's own contact list.
"""

from __future__ import annotations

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
(``refsafe``), so smaller values are refused (``fields.check_value``), never silently changed."""

SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)
"""Nominal contact solimp (MuJoCo's default): dmin, dmax, width (m), midpoint, power.

dmin (impedance at zero penetration) and width (penetration over which the impedance rises
from dmin to dmax) are per-instance world fields ``solimp_dmin`` and ``solimp_width``."""

CONDIM = 3
"""Contact dimensionality: normal and two sliding directions (pyramidal cone, MuJoCo's default)."""


def defaults_xml() -> str:
  """The top-level geom default that every scene geom inherits (robot and maze alike)."""
  v = lambda xs: " ".join(f"{float(x):.9g}" for x in xs)
  return (f'condim="{CONDIM}" friction="{v((FRICTION, FRICTION_TORSIONAL, FRICTION_ROLLING))}" '
          f'solref="{v((SOLREF_TIMECONST, SOLREF_DAMPRATIO))}" solimp="{v(SOLIMP)}"')


def solimp(dmin: float, width: float) -> tuple[float, ...]:
  """The five solimp values with ``dmin`` and ``width`` set (dmax, midpoint, power nominal)."""
  return (dmin, SOLIMP[1], width, SOLIMP[3], SOLIMP[4])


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
