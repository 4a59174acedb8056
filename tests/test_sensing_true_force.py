"""sensing.true_contact_force reads each contact dimension's run of the contact list as static
slices: the same numbers as the constant-index gathers it replaced, bit for bit."""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

from mjx_explorer import compat
from mjx_explorer.control import sensing

_SPHERE = ("<body pos='{x} 0 0.1'><freejoint/><geom type='sphere' size='0.1' mass='1' "
           "condim='{c}'/></body>")


def _state(condims):
  bodies = "".join(_SPHERE.format(x=0.3 * i, c=c) for i, c in enumerate(condims))
  model = mujoco.MjModel.from_xml_string(
      "<mujoco><option timestep='0.002'/><worldbody><geom type='plane' size='2 2 0.1' "
      f"condim='1'/>{bodies}</worldbody></mujoco>")
  data = mujoco.MjData(model)
  data.qvel[:] = np.tile([0.3, -0.2, 0.0, 0.0, 0.0, 0.0], len(condims))  # sliding: friction
  for _ in range(300):
    mujoco.mj_step(model, data)
  m = mjx.put_model(model)
  return m, mjx.put_data(model, data)


def _gathered(m, d, peg_geom):
  """The former code: every contact dimension through constant-index gathers."""
  contact = compat.contacts(d)
  total = jnp.zeros(3)
  for dim in sorted(set(np.asarray(contact.dim).tolist())):
    local, idx = compat.contact_force_dim(m, d, dim)
    if idx.size == 0:
      continue
    world = jnp.einsum("ci,cij->cj", local[:, :3], contact.frame[idx])
    sign = (jnp.where(contact.geom2[idx] == peg_geom, 1.0, 0.0)
            - jnp.where(contact.geom1[idx] == peg_geom, 1.0, 0.0))
    total = total + jnp.sum(sign[:, None] * world, axis=0)
  return total


def test_slices_give_the_gathers_numbers():
  # condims 3, 1, 3: two contact dimensions, each one run of MJX's contact list (sorted by
  # dimension), so each its own slices.
  for condims in ((3, 3, 3), (3, 1, 3)):
    m, d = _state(condims)
    assert sorted(set(np.asarray(compat.contacts(d).dim).tolist())) == sorted(set(condims))
    for geom in range(1, len(condims) + 1):
      ours = jax.jit(sensing.true_contact_force, static_argnums=2)(m, d, geom)
      ref = jax.jit(_gathered, static_argnums=2)(m, d, geom)
      np.testing.assert_array_equal(np.asarray(ours), np.asarray(ref))
      assert float(ours[2]) > 9.0  # each sphere's weight, upwards
