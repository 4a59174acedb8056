"""The private APIs of MuJoCo MJX and JAX this package uses, in one place.

MJX has no public call for the per-contact forces of a step (``contact_force_dim`` of
``mujoco.mjx._src.support``), keeps its contact list under ``Data._impl`` (``d.contact`` is
deprecated), and jax has no public way to ask whether its backends exist yet without
creating them (``jax._src.xla_bridge._backends``). MJX's Newton solver builds the elliptic
cone's Hessian densely in the constraint rows (``mujoco.mjx._src.solver._update_gradient``),
which ``install_elliptic_hessian`` replaces by the same matrix summed per contact. Every user
imports them from here, so an upgrade that moves one breaks this module only, and ``check``
(run by tests/test_compat.py) names what moved and where it was. The imports happen at the first call: importing this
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

SOLVER = "mujoco.mjx._src.solver"
"""MJX's constraint solver (``_update_gradient``: the Newton step's Hessian and gradient)."""

STOCK_ELLIPTIC = "MJX_EXPLORER_STOCK_ELLIPTIC"
"""Environment variable: set to 1, MJX keeps its own elliptic-cone Newton Hessian
(``install_elliptic_hessian`` does nothing)."""

PRIVATE: tuple[tuple[str, str], ...] = (
    (f"{SUPPORT}.contact_force_dim", "the contact forces of one contact dimension "
     "(control.sensing.true_contact_force)"),
    ("mujoco.mjx.Data._impl.contact", "the step's contacts: geom1, geom2, dim, frame "
     "(control.sensing.true_contact_force)"),
    (f"{XLA_BRIDGE}._backends", "whether jax created its backends (xla_flags: a flag set "
     "after that is ignored)"),
    (f"{SOLVER}._update_gradient", "the Newton Hessian under the elliptic cone, replaced by "
     "an equal one of linear cost in the contacts (install_elliptic_hessian; world.scene)"),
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


_STOCK_UPDATE_GRADIENT: list = []
"""MJX's own ``_update_gradient``, once ``install_elliptic_hessian`` has replaced it."""


def stock_update_gradient():
  """MJX's own ``solver._update_gradient`` (also after ``install_elliptic_hessian``)."""
  solver = importlib.import_module(SOLVER)
  return _STOCK_UPDATE_GRADIENT[0] if _STOCK_UPDATE_GRADIENT else solver._update_gradient


def elliptic_newton_gradient(m: Any, d: Any, ctx: Any) -> Any:
  """MJX's ``solver._update_gradient`` with the elliptic cone's Newton Hessian summed per
  contact; every other solver and cone goes to MJX's own, unchanged.

  MJX (mujoco 4.1.0) builds the Hessian ``J^T C J`` of the elliptic cone from a dense
  ``nefc x nefc`` matrix ``C`` (the constraints' ``D * active`` on its diagonal, each
  contact's cone Hessian added as a block, one update per contact) and multiplies it out:
  its cost grows with the square of the contact slots. The peg's scene has 410 of them
  with box walls and clutter, and there XLA's cost model books 138 MB per instance-step
  against 9.9 MB under the pyramidal cone (docs/BENCHMARKS.md, "Why the elliptic cone was
  slow"). The same matrix is
  ``J^T diag(D * active) J + sum_i J_i^T H_i J_i`` over the contacts ``i`` (their rows
  ``J_i`` of the constraint Jacobian, their cone Hessians ``H_i``), which costs linear
  in the contacts. That is what this computes; the sums run in another order, so it
  agrees with MJX's to float32 rounding, not bit for bit (tests/test_compat.py).
  """
  import numpy as np  # noqa: PLC0415
  from jax import numpy as jp  # noqa: PLC0415
  import jax  # noqa: PLC0415
  solver = importlib.import_module(SOLVER)
  if m.opt.solver != solver.SolverType.NEWTON or m.opt.cone != solver.ConeType.ELLIPTIC:
    return stock_update_gradient()(m, d, ctx)
  impl = d._impl  # pylint: disable=protected-access
  grad = ctx.Ma - d.qfrc_smooth - ctx.qfrc_constraint
  jac = impl.efc_J
  h = (jac.T * (impl.efc_D * ctx.active)) @ jac
  dim = np.asarray(impl.contact.dim)
  address = np.asarray(impl.contact.efc_address)
  cone_dim, cone_address = dim[dim > 1], address[dim > 1]  # the rows of ctx.h
  for condim in np.unique(cone_dim):
    which = np.flatnonzero(cone_dim == condim)
    rows = jac[cone_address[which][:, None] + np.arange(condim)]  # (n, condim, nv)
    block = ctx.h[which, :condim, :condim]
    h = h + jp.einsum("nai,nab,nbj->ij", rows, block, rows)
  h = solver.support.full_m(m, d) + h
  h_sym = (h + h.T) * 0.5  # as MJX: symmetric for the Cholesky factor
  mgrad = jax.scipy.linalg.cho_solve(jax.scipy.linalg.cho_factor(h_sym), grad)
  return ctx.replace(grad=grad, Mgrad=mgrad)


def install_elliptic_hessian() -> bool:
  """Puts ``elliptic_newton_gradient`` in the place of MJX's ``solver._update_gradient``
  (which ``solver.solve`` looks up at each call), unless ``MJX_EXPLORER_STOCK_ELLIPTIC=1``.
  Idempotent; returns whether it is installed. Under the pyramidal cone (the default) the
  replacement calls MJX's own: those programs are unchanged."""
  import os  # noqa: PLC0415
  solver = importlib.import_module(SOLVER)
  if os.environ.get(STOCK_ELLIPTIC, "") == "1":
    return False
  if not _STOCK_UPDATE_GRADIENT:
    _STOCK_UPDATE_GRADIENT.append(solver._update_gradient)
  solver._update_gradient = elliptic_newton_gradient
  return True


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

  try:
    solver = importlib.import_module(SOLVER)
    stock = stock_update_gradient()
    for name in ("SolverType", "ConeType", "support"):
      if not hasattr(solver, name):
        moved(f"{SOLVER}._update_gradient", f"{SOLVER} has no {name}")
    if not callable(stock) or stock.__code__.co_varnames[:3] != ("m", "d", "ctx"):
      moved(f"{SOLVER}._update_gradient", "not a function of (m, d, ctx)")
  except (ImportError, AttributeError) as err:
    moved(f"{SOLVER}._update_gradient", repr(err))

  jax.devices()  # creates the backend: it must now be seen
  if not backends_created():
    moved(f"{XLA_BRIDGE}._backends", "no backend seen after jax.devices()")
  return problems
