"""The private MuJoCo MJX and JAX names of ``mjx_explorer.compat`` are where it looks, and no
other module reaches for a private API itself."""

import re
from pathlib import Path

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
