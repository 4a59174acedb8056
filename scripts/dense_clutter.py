"""Writes mazes/maze1_cluttered_dense.toml: maze 1 with many ordinary screws along its path.

  python scripts/dense_clutter.py            # writes the maze file
  python scripts/dense_clutter.py --check    # exit 1 if the file differs from what it writes

The entry point of ``mjx_explorer.study.dense_clutter`` (the driver and its documentation).
"""

import sys

import mjx_explorer  # noqa: F401  (sets the XLA CPU flag before jax starts)
from mjx_explorer.study import dense_clutter

if __name__ == "__main__":
  sys.exit(dense_clutter.main())
