"""The private APIs of MuJoCo MJX and JAX this package uses, in one place.

MJX has no public call for the per-contact forces of a step (``contact_force_dim`` of
``mujoco.mjx._src.support``), keeps its contact list under ``Data._impl`` (``d.contact`` is
deprecated), and jax has no public way to ask whether its backends exist yet without
creating them (``jax._src.xla_bridge._backends``). Every user imports them from here, so an
upgrade that moves one breaks this module only, and ``check`` (run by tests/test_compat.py)
names what moved and where it was. The imports happen at the first call: importing this
module imports neither mujoco nor jax (``xla_flags`` runs before jax starts its backend).
"""

from __future__ import annotations

import importlib
import sys
from typing import Any

SUPPORT = "mujoco.mjx._src.support"
"""MJX's module of helpers (``contact_force_dim``)."""

XLA_BRIDGE = "jax._src.xla_bridge"
"""jax's backend registry (``_backends``: the backends created so far)."""

PRIVATE: tuple[tuple[str, str], ...] = (
    (f"{SUPPORT}.contact_force_dim", "the contact forces of one contact dimension "
     "(control.sensing.true_contact_force)"),
    ("mujoco.mjx.Data._impl.contact", "the step's contacts: geom1, geom2, dim, frame "
     "(control.sensing.true_contact_force)"),
    (f"{XLA_BRIDGE}._backends", "whether jax created its backends (xla_flags: a flag set "
     "after that is ignored)"),
)
"""(the private name, what this package takes from it and where)."""


def contact_force_dim(m: Any, d: Any, dim: int) -> tuple[Any, Any]:
  """(forces (c, 6) in each contact's frame, indices (c,) into the contact list) of the
  contacts of dimension ``dim`` (MJX's ``support.contact_force_dim``)."""
  return importlib.import_module(SUPPORT).contact_force_dim(m, d, dim)


def contacts(d: Any) -> Any:
  """The contact list of an ``mjx.Data`` (``geom1``, ``geom2``, ``dim``, ``frame``, ...)."""
  return d._impl.contact  # pylint: disable=protected-access


def backends_created() -> bool:
  """Whether jax has created its backends (read without importing jax or creating them)."""
  bridge = sys.modules.get(XLA_BRIDGE)
  return bool(bridge is not None and getattr(bridge, "_backends", None))


def check() -> list[str]:
  """What moved: one line per private name of ``PRIVATE`` that this mujoco / jax does not
  have where this module looks (empty when all are there). Imports mujoco and jax and
  creates jax's CPU backend."""
  import jax
  import mujoco
  from mujoco import mjx

  problems = []
  versions = f"mujoco {mujoco.__version__}, jax {jax.__version__}"

  def moved(name: str, detail: str) -> None:
    what = dict(PRIVATE)[name]
    problems.append(f"{name} ({what}) is gone or changed under {versions}: {detail}; update "
                    "mjx_explorer/compat.py")

  try:
    fn = importlib.import_module(SUPPORT).contact_force_dim
    if not callable(fn):
      moved(f"{SUPPORT}.contact_force_dim", "not callable")
  except (ImportError, AttributeError) as err:
    moved(f"{SUPPORT}.contact_force_dim", repr(err))

  model = mujoco.MjModel.from_xml_string(
      "<mujoco><worldbody><geom type='plane' size='1 1 0.1'/><body pos='0 0 0.05'>"
      "<freejoint/><geom type='sphere' size='0.1'/></body></worldbody></mujoco>")
  m = mjx.put_model(model)
  d = mjx.forward(m, mjx.make_data(m))
  try:
    c = contacts(d)
    missing = [f for f in ("geom1", "geom2", "dim", "frame") if not hasattr(c, f)]
    if missing:
      moved("mujoco.mjx.Data._impl.contact", f"no field {', '.join(missing)}")
    else:
      forces, idx = contact_force_dim(m, d, int(c.dim[0]))
      if forces.shape[-1] != 6 or len(idx) != 1:
        moved(f"{SUPPORT}.contact_force_dim", f"returned shapes {forces.shape}, {len(idx)} "
              "for one sphere on a plane (expected (1, 6), 1)")
  except AttributeError as err:
    moved("mujoco.mjx.Data._impl.contact", repr(err))

  jax.devices()  # creates the backend: it must now be seen
  if not backends_created():
    moved(f"{XLA_BRIDGE}._backends", "no backend seen after jax.devices()")
  return problems
