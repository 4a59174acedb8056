"""The C backend's diagnostics (study/backend_probe.py; scripts/backend_diverge.py and
backend_contacts.py are their entry points): flags, and MJX's traced run of one instance.
The C side's physics is tests/test_backend_c.py's."""

import json
from pathlib import Path

import numpy as np
import pytest

import one_line
from mjx_explorer.study import backend_probe

CONFIG = Path(__file__).resolve().parents[1] / "examples" / "backend_equivalence_cpu.toml"


@pytest.mark.parametrize("main, argv, flag", [
    (backend_probe.diverge_main, ["x.toml", "--index", "z"], "--index"),
    (backend_probe.diverge_main, ["missing.toml"], "missing.toml"),
    (backend_probe.contacts_main, ["t.npz", "--wall-geom", "cone"], "--wall-geom"),
])
def test_bad_input_is_one_line_naming_it(main, argv, flag, capsys):
  one_line.assert_one_line(main, argv, flag, capsys)


def test_diverge_traces_every_step_of_mjx_and_caches_it(tmp_path, capsys):
  out, cache = tmp_path / "d.json", tmp_path / "inst"
  argv = [str(CONFIG), "--index", "1", "--duration", "0.1", "--skip", "c,onestep",
          "--json", str(out), "--cache", str(cache)]
  assert backend_probe.diverge_main(argv) == 0
  rec = json.loads(out.read_text())
  assert "mjx_metrics" in rec and "c_metrics" not in rec
  z = np.load(f"{cache}_mjx.npz", allow_pickle=True)
  assert z["qpos"].shape[0] == 100  # every one of the 100 steps
  # the cached trace answers the contacts probe without a new run: no peg contact in 0.1 s
  assert backend_probe.contacts_main([f"{cache}_mjx.npz", "--config", str(CONFIG),
                                      "--index", "1", "--every", "1"]) == 0
  assert "no state with a peg contact" in capsys.readouterr().out
