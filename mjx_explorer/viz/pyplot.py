"""matplotlib, imported only when a figure is drawn: the one place every plotting module of
``viz`` gets ``pyplot`` from (matplotlib is an optional dependency: the ``notebooks`` extra)."""

from __future__ import annotations


def pyplot():
  """``matplotlib.pyplot``, imported when a figure is drawn (Agg unless a backend is chosen)."""
  try:
    import os
    import sys
    import matplotlib
    # Agg (files only) unless a backend was chosen: pyplot already imported, MPLBACKEND set
    # (Jupyter's inline backend sets it), or running in a Jupyter kernel.
    if ("matplotlib.pyplot" not in sys.modules and not os.environ.get("MPLBACKEND")
        and "ipykernel" not in sys.modules):
      matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
  except ImportError as err:  # pragma: no cover - depends on the install
    raise RuntimeError("plotting needs matplotlib: pip install 'mjx-explorer[notebooks]'") from err
  return plt
