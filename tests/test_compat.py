"""The private MuJoCo MJX and JAX names of ``mjx_explorer.compat`` are where it looks, and no
other module reaches for a private API itself."""

import re
from pathlib import Path

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from mjx_explorer import compat
from mjx_explorer.control import sensing

PACKAGE = Path(__file__).resolve().parents[1] / "mjx_explorer"
PRIVATE = re.compile(r"\b(?:mjx\._src|jax\._src|_impl\b)")


def test_private_apis_are_where_compat_looks():
  problems = compat.check()
  assert not problems, "an upgrade moved a private API:\n" + "\n".join(problems)


def test_only_compat_uses_private_apis():
  users = sorted(str(p.relative_to(PACKAGE)) for p in PACKAGE.rglob("*.py")
                 if p.name != "compat.py" and PRIVATE.search(p.read_text()))
  assert not users, f"{users} use a private API: go through mjx_explorer/compat.py"


def test_true_force_of_a_resting_sphere_is_its_weight():
  """``sensing.true_contact_force`` through compat: a 1 kg sphere at rest on a plane feels
  m g upwards (the contact normal runs plane -> sphere)."""
  model = mujoco.MjModel.from_xml_string(
      "<mujoco><option timestep='0.002'/><worldbody><geom type='plane' size='1 1 0.1'/>"
      "<body pos='0 0 0.1'><freejoint/><geom type='sphere' size='0.1' mass='1'/></body>"
      "</worldbody></mujoco>")
  data = mujoco.MjData(model)
  for _ in range(500):
    mujoco.mj_step(model, data)
  m = mjx.put_model(model)
  d = mjx.forward(m, mjx.put_data(model, data))
  f = np.asarray(sensing.true_contact_force(m, d, 1))
  np.testing.assert_allclose(f, [0.0, 0.0, 9.81], atol=0.05)
  assert float(jnp.sum(jnp.abs(sensing.true_contact_force(m, d, 5)))) == 0.0


def _boxes(cone: str, n: int = 2, shape: str = "box") -> tuple[mujoco.MjModel, mujoco.MjData]:
  """``n`` boxes (4 contacts each) or spheres (1) sliding and spinning on a plane."""
  size = ".05 .04 .05" if shape == "box" else ".05"
  bodies = "".join(f'<body pos="{0.3 * i} {0.1 * (i % 2)} 0.049"><freejoint/>'
                   f'<geom type="{shape}" size="{size}" mass="1"/></body>' for i in range(n))
  mc = mujoco.MjModel.from_xml_string(
      f'<mujoco><option cone="{cone}" iterations="100" ls_iterations="50"/><worldbody>'
      f'<geom type="plane" size="2 2 .1" friction="0.8"/>{bodies}</worldbody></mujoco>')
  md = mujoco.MjData(mc)
  md.qvel[0], md.qvel[8], md.qvel[5] = 0.5, -0.3, 2.0
  return mc, md


def test_elliptic_hessian_is_mjx_s_to_rounding_and_mujoco_c_s():
  """The per-contact elliptic Newton Hessian (``compat.elliptic_newton_gradient``, which
  ``world.scene`` installs) gives MJX's accelerations to float32 rounding, and is as near
  MuJoCo C's as MJX's is; under the pyramidal cone it is MJX's own program (the same jaxpr)."""
  from mujoco.mjx._src import solver  # noqa: PLC0415
  from mjx_explorer.world import scene  # noqa: F401, PLC0415 (installs it)
  assert solver._update_gradient is compat.elliptic_newton_gradient
  stock = compat.stock_update_gradient()
  assert stock is not compat.elliptic_newton_gradient
  variants = (("ours", compat.elliptic_newton_gradient), ("mjx", stock))

  def each(mc, md, make):
    out = {}
    for name, fn in variants:
      solver._update_gradient = fn
      try:
        out[name] = make(mjx.put_model(mc), mjx.put_data(mc, md))
      finally:
        solver._update_gradient = compat.elliptic_newton_gradient
    return out

  mc, md = _boxes("pyramidal")
  jaxprs = each(mc, md, lambda m, d: str(jax.make_jaxpr(mjx.forward)(m, d)))
  assert jaxprs["ours"] == jaxprs["mjx"]
  mc, md = _boxes("elliptic")
  acc = each(mc, md, lambda m, d: np.asarray(jax.jit(lambda m, d: mjx.forward(m, d).qacc)(m, d)))
  mujoco.mj_forward(mc, md)
  scale = np.abs(md.qacc).max()
  assert scale > 100.0  # the boxes slide and spin: the friction cone is in play
  assert 0.0 < np.abs(acc["ours"] - acc["mjx"]).max() < 2e-6 * scale  # another program
  # MuJoCo C (float64, its own tolerance) is as near to ours as to MJX's, within 1e-4
  err = {k: np.abs(v - md.qacc).max() for k, v in acc.items()}
  assert err["ours"] <= err["mjx"] + 2e-6 * scale and err["ours"] < 1e-4 * scale, err


def test_elliptic_hessian_costs_linear_in_the_contacts():
  """XLA's cost estimate of one elliptic ``mjx.forward`` (as lowered) with 8 and 32 spheres
  on a plane (a contact slot each): the per-contact Hessian accesses fewer bytes than MJX's
  dense one, and the saving grows with the slots (MJX's is quadratic in them)."""
  from mujoco.mjx._src import solver  # noqa: PLC0415
  from mjx_explorer.world import scene  # noqa: F401, PLC0415 (installs it)

  def cost(n, fn):
    mc, md = _boxes("elliptic", n, "sphere")
    solver._update_gradient = fn
    try:
      m = mjx.put_model(mc)
      a = jax.jit(lambda m, d: mjx.forward(m, d)).lower(m, mjx.put_data(mc, md)).cost_analysis()
      return float((a[0] if isinstance(a, list) else a)["bytes accessed"])
    finally:
      solver._update_gradient = compat.elliptic_newton_gradient

  stock = compat.stock_update_gradient()
  ratio = {n: cost(n, stock) / cost(n, compat.elliptic_newton_gradient) for n in (8, 32)}
  assert ratio[8] > 1.0 and ratio[32] > 1.5 * ratio[8], ratio


def test_stock_elliptic_hessian_on_request(monkeypatch):
  """``MJX_EXPLORER_STOCK_ELLIPTIC=1``: ``install_elliptic_hessian`` leaves MJX's own."""
  from mujoco.mjx._src import solver  # noqa: PLC0415
  from mjx_explorer.world import scene  # noqa: F401, PLC0415
  stock = compat.stock_update_gradient()
  monkeypatch.setattr(solver, "_update_gradient", stock)
  monkeypatch.setenv(compat.STOCK_ELLIPTIC, "1")
  assert compat.install_elliptic_hessian() is False
  assert solver._update_gradient is stock
  monkeypatch.delenv(compat.STOCK_ELLIPTIC)
  assert compat.install_elliptic_hessian() is True
  assert solver._update_gradient is compat.elliptic_newton_gradient
