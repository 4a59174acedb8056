"""Notebooks: each executes headless at the small scale without error and writes its figures.

The kernel is this interpreter (a kernel spec written to a temporary folder whose argv is
``sys.executable -m ipykernel_launcher``), so the notebooks import the same installed
``mjx_explorer`` as the tests, whatever kernels the machine has registered.
"""

import json
import os
import sys
import time
from pathlib import Path

import pytest

nbclient = pytest.importorskip("nbclient")
nbformat = pytest.importorskip("nbformat")
pytest.importorskip("ipykernel")
pytest.importorskip("matplotlib")

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"

# Figures each notebook must write at the small scale (others may be written too).
EXPECTED = {
    "01_quickstart": ["maze.png", "trajectory.png", "time.png"],
    "02_paper_reproduction": ["fig6_maze1.png", "fig6_maze1_time.png", "fig7_cluttered.png",
                              "fig8_9_maze2_maze3.png"],
    "03_robustness_sweep": ["success_thresholds.png", "success_stiffnesses.png",
                            "success_grid.png", "distributions_k_min.png",
                            "success_marginals.png"],
    "04_tuning": [],  # depends on whether mjx_explorer.study.tune is usable: checked below
    "mazes_3d": ["trajectory_3d.png"],  # issue 29: one short rollout in the 3-D shaft
}


def _tune_usable() -> bool:
  try:
    from mjx_explorer.study import tune
  except Exception:
    return False
  return all(hasattr(tune, a) for a in ("parse_config", "Tuner", "run", "write"))


def _kernel_manager(tmp: Path):
  from jupyter_client.kernelspec import KernelSpecManager
  from jupyter_client.manager import AsyncKernelManager
  spec_dir = tmp / "kernels" / "mjx-explorer-test"
  spec_dir.mkdir(parents=True)
  (spec_dir / "kernel.json").write_text(json.dumps({
      "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
      "display_name": "mjx-explorer test kernel", "language": "python"}))
  ksm = KernelSpecManager(kernel_dirs=[str(tmp / "kernels")], ensure_native_kernel=False)
  return AsyncKernelManager(kernel_name="mjx-explorer-test", kernel_spec_manager=ksm)


def test_committed_notebooks_have_no_outputs():
  paths = sorted(NOTEBOOKS.glob("*.ipynb"))
  assert [p.stem for p in paths] == sorted(EXPECTED)
  for path in paths:
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    assert nb.nbformat == 4
    for cell in nb.cells:
      if cell.cell_type == "code":
        assert not cell.outputs and cell.execution_count is None, f"{path.name}: outputs"
    # One parameter cell at the top sets the scale from MJX_EXPLORER_SCALE.
    params = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(params) == 1 and "MJX_EXPLORER_SCALE" in params[0].source, path.name


# Notebooks 02-04 take 1-2 minutes each at the small scale: `slow` (the suite's 15-minute
# budget on 2 cores); the quickstart runs by default. Their building blocks are tested on
# their own (test_viz_paper, test_sweep, test_viz_study, test_tune);
# `python -m pytest -m slow tests/test_notebooks.py` runs them.
# mazes_3d (about 1 min: one 3-D rollout's compile) is slow too; its parts: test_maze3d (the
# maze and its slabs), test_rollout3d (the closed loop) and the 3-D plot (test_maze3d).
SLOW_NOTEBOOKS = ("02_paper_reproduction", "03_robustness_sweep", "04_tuning", "mazes_3d")


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW_NOTEBOOKS
                                  else n for n in sorted(EXPECTED)])
def test_notebook_runs_at_small_scale(name, tmp_path, monkeypatch):
  figures = tmp_path / "figures"
  monkeypatch.setenv("MJX_EXPLORER_SCALE", "small")
  monkeypatch.setenv("MJX_EXPLORER_FIGURES", str(figures))
  monkeypatch.setenv("MJX_EXPLORER_SWEEP_OUT", str(tmp_path / "sweep"))
  monkeypatch.setenv("XLA_FLAGS", os.environ.get("XLA_FLAGS", "") or
                     "--xla_cpu_use_fusion_emitters=false")
  monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
  nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
  # A last cell reports the kernel's interpreter: it must be this one.
  nb.cells.append(nbformat.v4.new_code_cell("import sys\nprint(sys.executable)"))
  client = nbclient.NotebookClient(
      nb, km=_kernel_manager(tmp_path), timeout=900, startup_timeout=120,
      resources={"metadata": {"path": str(NOTEBOOKS)}})
  t0 = time.perf_counter()
  client.execute()  # raises CellExecutionError on the first failing cell
  print(f"{name}: {time.perf_counter() - t0:.0f} s")
  errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
            if o.output_type == "error"]
  assert not errors
  printed = "".join(o.get("text", "") for o in nb.cells[-1].outputs).strip()
  assert Path(printed) == Path(sys.executable), (printed, sys.executable)
  out = figures / name
  expected = list(EXPECTED[name])
  if name == "04_tuning":
    expected += ["tuning_curve_es.png", "before_after_es.png"] if _tune_usable() else [
        "tuning_curve_random_search.png", "before_after_random_search.png"]
  for fig in expected:
    assert (out / fig).is_file(), f"{name}: {fig} not written"
  pngs = sorted(out.glob("*.png"))
  assert pngs
  for png in pngs:
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000, png.name
