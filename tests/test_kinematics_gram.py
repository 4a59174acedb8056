"""kinematics.solve_gram: jnp.linalg.solve on the step's damped Gram matrix, bit for bit and
with its derivatives, without JAX's pivot loop (the permutation's swaps written out)."""

import jax
import jax.numpy as jnp
import numpy as np

from mjx_explorer.control import kinematics


def _tcp(jac, damping=0.05):
  z = jnp.zeros(3)
  return kinematics.TcpState(x=z, v=z, rot=jnp.eye(3), omega=z, jac=jac,
                             gram=kinematics.damped_gram(jac, damping))


def _jacs(n=64, k=6, dof=7):
  return jax.random.normal(jax.random.PRNGKey(0), (n, k, dof))


def test_permutation_equals_jax_pivots_to_permutation():
  mats = jax.random.normal(jax.random.PRNGKey(2), (500, 6, 6))
  _, piv, perm = jax.vmap(jax.lax.linalg.lu)(mats)
  ours = jax.jit(jax.vmap(kinematics._permutation))(piv)  # noqa: SLF001
  np.testing.assert_array_equal(np.asarray(ours), np.asarray(perm))
  assert len({tuple(p) for p in np.asarray(perm).tolist()}) > 50  # many distinct pivotings


def test_vector_and_matrix_solves_equal_jnp_linalg_solve():
  jacs = _jacs()
  taus = jax.random.normal(jax.random.PRNGKey(1), (64, 7))

  def ours(jac, tau):
    tcp = _tcp(jac)
    return kinematics.solve_gram(tcp, jac @ tau), kinematics.solve_gram(tcp, jnp.eye(6))

  def ref(jac, tau):
    gram = kinematics.damped_gram(jac, 0.05)
    return jnp.linalg.solve(gram, jac @ tau), jnp.linalg.solve(gram, jnp.eye(6))

  for a, b in zip(jax.jit(jax.vmap(ours))(jacs, taus), jax.jit(jax.vmap(ref))(jacs, taus)):
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
  jac3 = jacs[0, :3, :3]  # the peg's 3 x 3, eagerly
  np.testing.assert_array_equal(
      np.asarray(kinematics.solve_gram(_tcp(jac3), jac3 @ taus[0, :3])),
      np.asarray(jnp.linalg.solve(_tcp(jac3).gram, jac3 @ taus[0, :3])))


def test_gradients_equal_jnp_linalg_solve():
  jac, tau = _jacs(1)[0], jnp.linspace(-1.0, 1.0, 7)

  def loss(solve, jac, tau):
    return jnp.sum(solve(jac, jac @ tau) ** 2) + jnp.sum(solve(jac, jnp.eye(6)) ** 2)

  def ours(jac, b):
    return kinematics.solve_gram(_tcp(jac), b)

  def ref(jac, b):
    return jnp.linalg.solve(kinematics.damped_gram(jac, 0.05), b)

  g1 = jax.jit(jax.grad(lambda j, t: loss(ours, j, t), argnums=(0, 1)))(jac, tau)
  g0 = jax.jit(jax.grad(lambda j, t: loss(ref, j, t), argnums=(0, 1)))(jac, tau)
  for a, b in zip(g1, g0):
    np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
