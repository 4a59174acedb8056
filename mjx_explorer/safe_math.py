"""Small vector helpers with finite values and gradients everywhere (single-instance, pure)."""

from __future__ import annotations

import jax
import jax.numpy as jnp


def safe_norm(v: jax.Array, eps: float = 1e-9) -> jax.Array:
  """Euclidean norm of ``v`` (n,) whose value and gradient are finite at v = 0.

  Double-where: below ``eps`` the square root sees 1, so its derivative is never 1/0.
  """
  sq = jnp.sum(v * v)
  small = sq < eps * eps
  return jnp.where(small, 0.0, jnp.sqrt(jnp.where(small, 1.0, sq)))


def safe_normalise(v: jax.Array, fallback: jax.Array, eps: float = 1e-9) -> jax.Array:
  """``v / ||v||`` for ``v`` (n,), or ``fallback`` (n,) where ||v|| < eps (finite gradient)."""
  n = safe_norm(v, eps)
  small = n < eps
  return jnp.where(small, fallback, v / jnp.where(small, 1.0, n))
