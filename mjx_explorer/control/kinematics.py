"""Kinematics of the tool centre point: pose, velocity, Jacobian and its damped Gram matrix.

One damped Gram matrix serves the whole control step: ``gram = J J^T + lambda^2 I`` with
lambda = ``Params.pinv_damping``. The force estimate (``sensing``) is
F_ext = pinv(J^T) tau = gram^-1 J tau and the null-space projector
(``controller.null_space_torque``) uses J# = J^T gram^-1: both solve with the same matrix
(before, the null space formed its own with a hard-coded lambda = 0.01).
"""

from __future__ import annotations

from typing import Any

import jax
import jax.numpy as jnp
from mujoco import mjx

from mjx_explorer import pytree
from mjx_explorer.world import robot as robot_lib


@pytree.dataclass
class TcpState:
  """Tool centre point (peg centre) state, world frame.

  x: (3,) position, m. v: (3,) velocity, m/s. rot: (3, 3) orientation. omega: (3,)
  angular velocity, rad/s. jac: (6, n) [jacp; jacr] (arm) or (3, n) (peg) Jacobian.
  gram: (6, 6) or (3, 3) damped Gram matrix J J^T + lambda^2 I (``damped_gram``).
  """

  x: jax.Array
  v: jax.Array
  rot: jax.Array
  omega: jax.Array
  jac: jax.Array
  gram: jax.Array


def damped_gram(jac: jax.Array, damping: Any) -> jax.Array:
  """J J^T + lambda^2 I of a Jacobian ``jac`` (k, n), damping lambda (-): (k, k)."""
  return jac @ jac.T + damping**2 * jnp.eye(jac.shape[0])


def tcp_state(spec: robot_lib.RobotSpec, m: mjx.Model, d: mjx.Data, tcp_site: int,
              peg_body: int, damping: Any) -> TcpState:
  """Position, velocity, Jacobian and its damped Gram matrix of the tcp from MJX data."""
  n = spec.n_dof
  x = d.site_xpos[tcp_site]
  jacp, jacr = mjx.jac(m, d, x, peg_body)
  jacp, jacr = jacp[:n].T, jacr[:n].T
  qd = d.qvel[:n]
  jac = jnp.concatenate([jacp, jacr]) if spec.has_rotation else jacp
  return TcpState(x=x, v=jacp @ qd, rot=d.site_xmat[tcp_site].reshape(3, 3),
                  omega=jacr @ qd, jac=jac, gram=damped_gram(jac, damping))
