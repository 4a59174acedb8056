"""Test setup: import mjx_explorer first so XLA's CPU flag is set before jax starts."""

import mjx_explorer  # noqa: F401
