"""Kinematics of the tool centre point: pose, velocity, Jacobian and its damped Gram matrix.

One damped Gram matrix serves the whole control step: ``gram = J J^T + lambda^2 I`` with
lambda = ``Params.pinv_damping``. The force estimate (``sensing``) is
F_ext = pinv(J^T) tau = gram^-1 J tau and the null-space projector
(``controller.null_space_torque``) uses J# = J^T gram^-1: both solve with the same matrix
(before, the null space formed its own with a hard-coded lambda = 0.01).

``solve_gram`` is ``jnp.linalg.solve`` on that matrix, bit for bit and with its derivatives,
less one loop: JAX turns the LU's pivots into a permutation with a rolled loop of scatters
(``lax.linalg.lu_pivots_to_permutation``), which under ``vmap`` on the CPU runs a loop over
the instances inside each of the k iterations; here the k swaps are written out as selects.
"""

from __future__ import annotations

import functools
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


def _permutation(pivots: jax.Array) -> jax.Array:
  """The row permutation (k,) of LAPACK-style pivots (k,) (row i swapped with pivots[i], in
  order): ``lax.linalg.lu_pivots_to_permutation``'s integers, the swaps written out."""
  k = pivots.shape[-1]
  rows = jnp.arange(k, dtype=jnp.int32)
  perm = rows
  for i in range(k):
    j = pivots[i]
    at_j = jnp.sum(jnp.where(rows == j, perm, 0))  # perm[j]
    perm = jnp.where(rows == i, at_j, jnp.where(rows == j, perm[i], perm))
  return perm


def factor(gram: jax.Array) -> tuple[jax.Array, jax.Array]:
  """(lu, permutation) of ``gram``: the LU factorisation with partial pivoting that
  ``jnp.linalg.solve`` makes of its matrix (of its value: no gradient flows through it)."""
  lu, pivots, _ = jax.lax.linalg.lu(jax.lax.stop_gradient(gram))
  return lu, _permutation(pivots)


def _lu_solve(lu: jax.Array, perm: jax.Array, b: jax.Array, trans: bool) -> jax.Array:
  """gram^-1 b (trans: gram^-T b) of a vector b (k,) from ``factor``'s (lu, permutation), as
  ``jnp.linalg.solve`` does it (the permuted rows, then the two triangular solves)."""
  tri = jax.lax.linalg.triangular_solve
  x = b[:, None]
  if not trans:
    x = x[perm, :]
    x = tri(lu, x, left_side=True, lower=True, unit_diagonal=True)
    x = tri(lu, x, left_side=True, lower=False)
  else:
    x = tri(lu, x, left_side=True, lower=False, transpose_a=True)
    x = tri(lu, x, left_side=True, lower=True, unit_diagonal=True, transpose_a=True)
    _, ind = jax.lax.sort_key_val(perm, jax.lax.iota(jnp.int32, perm.shape[0]))
    x = x[ind, :]
  return x[:, 0]


def solve_gram(tcp: "TcpState", b: jax.Array) -> jax.Array:
  """gram^-1 b of the step's damped Gram matrix ``tcp.gram``, b (k,) or (k, r):
  ``jnp.linalg.solve(tcp.gram, b)``, bit for bit and with its derivatives
  (``lax.custom_linear_solve`` on the same factorisation), without the pivot loop."""
  a = tcp.gram
  lu, perm = factor(a)
  solve = functools.partial(
      jax.lax.custom_linear_solve, lambda x: a @ x,
      solve=lambda _, x: _lu_solve(lu, perm, x, False),
      transpose_solve=lambda _, x: _lu_solve(lu, perm, x, True))
  return solve(b) if b.ndim == 1 else jax.vmap(solve, 1, 1)(b)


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
