"""Test setup: import mjx_explorer first so XLA's CPU flag is set before jax starts.

The suite runs on two pytest-xdist workers (README). Modules whose tests compile for minutes
are collected first, each module kept contiguous (so a module-scoped fixture is built once
per worker), so that the last tests dealt out are short ones and both workers finish
together. The order changes nothing a test checks: every test is independent.
"""

import mjx_explorer  # noqa: F401

HEAVY_FIRST = ("test_tune.py", "test_regression.py", "test_notebooks.py", "test_window.py",
               "test_relaxed.py", "test_rollout.py", "test_cli.py", "test_scene.py",
               "test_sweep.py", "test_sharding.py", "test_calibration_fields.py",
               "test_energy.py", "test_viz_paper.py", "test_xla_flag.py")
"""Test modules, costliest first (measured with --durations on 2 cores, 2026-12-16)."""


def pytest_collection_modifyitems(config, items):
  rank = {name: i for i, name in enumerate(HEAVY_FIRST)}
  items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: files stay whole
