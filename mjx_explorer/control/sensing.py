"""External force sensing from joint torques only, as on the real robot.

The planner sees ``F_ext = pinv(J^T) tau_ext`` (damped), where ``tau_ext`` is what
the joint torque sensors measure of the environment: the generalised constraint force
on the arm's joints (``qfrc_constraint``: contacts of the peg with the maze and
clutter, and joint-limit reactions if a limit is hit), plus white sensor noise, then a
first-order low-pass. The true contact force on the peg is computed separately from
the contact solution, for evaluation only.
"""

from __future__ import annotations

import math

import numpy as np

import jax
import jax.numpy as jnp
from mujoco import mjx

from mjx_explorer import compat
from mjx_explorer import params as params_lib
from mjx_explorer.control import kinematics


def tau_ext(d: mjx.Data, n_dof: int) -> jax.Array:
  """Joint torques the environment applies to the arm (n_dof,), N m (N for the peg)."""
  return d.qfrc_constraint[:n_dof]


def low_pass_alpha(filter_hz, dt: float):
  """Smoothing factor of a first-order low-pass with cut-off ``filter_hz``, sampled at ``dt``."""
  return dt / (dt + 1.0 / (2.0 * math.pi * filter_hz))


def sense(key: jax.Array, f_filt: jax.Array, tcp: kinematics.TcpState, tau: jax.Array,
          params: params_lib.Params, dt: float, with_bias: bool = True) -> jax.Array:
  """One sample of the filtered force estimate (3,), N: noise on tau, pinv(J^T), bias, low-pass.

  pinv(J^T) tau = (J J^T + lambda^2 I)^-1 J tau with the step's shared ``tcp.gram``
  (lambda = ``Params.pinv_damping``). ``with_bias`` (static): False leaves the bias out,
  which equals the general path where ``bias_x = bias_y = 0``.
  """
  noisy = tau + params.noise_std * jax.random.normal(key, tau.shape)
  f = kinematics.solve_gram(tcp, tcp.jac @ noisy)[:3]
  if with_bias:
    f = f + bias(params)
  alpha = low_pass_alpha(params.filter_hz, dt)
  return f_filt + alpha * (f - f_filt)


def bias(params: params_lib.Params) -> jax.Array:
  """The estimate's constant bias (3,), world frame, N: ``Params.bias_x/y`` in the plane and,
  along z, the weight of the gravity-compensation error ``-payload_error * G``."""
  return jnp.stack([params.bias_x, params.bias_y,
                    -params_lib.G * jnp.asarray(params.payload_error, jnp.float32)])


def init_delay() -> jax.Array:
  """An empty delay line of force estimates (MAX_LATENCY + 1, 3), N."""
  return jnp.zeros((params_lib.MAX_LATENCY + 1, 3))


def delay(line: jax.Array, f: jax.Array, latency) -> tuple[jax.Array, jax.Array]:
  """Pushes this step's estimate ``f`` and returns (line, the estimate ``latency`` steps old).

  ``latency`` (control steps, ``Params.latency``) is rounded and clipped to the line; 0 gives
  ``f`` itself. Before the line is full the older entries are zero (no force at t < 0).
  """
  line = jnp.concatenate([f[None], line[:-1]])
  lag = jnp.clip(jnp.round(latency).astype(jnp.int32), 0, line.shape[0] - 1)
  return line, line[lag]


def true_contact_force(m: mjx.Model, d: mjx.Data, peg_geom: int) -> jax.Array:
  """Sum of the contact forces acting on the peg (3,), world frame, N (evaluation only).

  Per contact dimension, the contacts' forces in their frames (MJX's
  ``support.contact_force_dim``), rotated to the world and summed with the sign of the
  peg's side. Where a dimension's contacts are one run of the contact list (static: the MJX
  scenes here), their frames and geoms are read as static slices, the same numbers as the
  constant-index gathers they replace, which XLA's cost model charges the whole operand.
  """
  contact = compat.contacts(d)
  if contact.geom1.shape[0] == 0:
    return jnp.zeros(3)
  total = jnp.zeros(3)
  for dim in sorted(set(np.asarray(contact.dim).tolist())):
    local, idx = compat.contact_force_dim(m, d, dim)
    if idx.size == 0:
      continue
    lo, hi = int(idx[0]), int(idx[0]) + idx.size
    run = slice(lo, hi) if np.array_equal(idx, np.arange(lo, hi)) else idx
    world = jnp.einsum("ci,cij->cj", local[:, :3], contact.frame[run])
    # The contact normal points from geom1 to geom2; the force acts on geom2.
    sign = (jnp.where(contact.geom2[run] == peg_geom, 1.0, 0.0)
            - jnp.where(contact.geom1[run] == peg_geom, 1.0, 0.0))
    total = total + jnp.sum(sign[:, None] * world, axis=0)
  return total
