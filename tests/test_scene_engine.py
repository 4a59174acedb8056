"""A fitted scene names the physics backend it was fitted on (``[fit].backend``), and a sweep
run on the other engine says so in one line: a fit does not transfer between MJX and
MuJoCo C (docs/FIDELITY.md H15)."""

import pytest

from mjx_explorer import user_input
from mjx_explorer.study import scenes

SWEEP = """name = "s"
instances = 3
robot = "panda"
backend = "{backend}"
[grid]
profile = ["high", "low", "self-tuning"]
"""


def _scene(tmp_path, fit: str):
  p = tmp_path / "scene.toml"
  p.write_text('name = "x"\n[world]\nfriction = 0.3\n' + fit, encoding="utf-8")
  return p


@pytest.mark.parametrize("fit, backend, noted", [
    ('[fit]\nbackend = "c"\n', "mjx", True),
    ('[fit]\nbackend = "c"\n', "c", False),
    ('[fit]\ndistance = 0.3\n', "c", True),      # a [fit] without backend: fitted on MJX
    ('[fit]\ndistance = 0.3\n', "mjx", False),
    ("", "c", False)])                            # not fitted: nothing to say
def test_a_sweep_on_another_engine_than_the_fit_says_so(tmp_path, capsys, fit, backend, noted):
  cfg = tmp_path / "sweep.toml"
  cfg.write_text(SWEEP.format(backend=backend), encoding="utf-8")
  config = scenes.load_sweep(cfg, _scene(tmp_path, fit))
  assert config.backend == backend
  err = capsys.readouterr().err
  assert ("fitted on backend" in err) == noted
  if noted:
    assert len(err.strip().splitlines()) == 1 and "FIDELITY.md H15" in err


def test_the_shipped_fits_name_their_engine():
  assert scenes.load("scenes/fitted_panda_c.toml").fitted_on == "c"
  assert scenes.load("scenes/fitted_panda_gpu.toml").fitted_on == "mjx"
  assert scenes.load("scenes/nominal.toml").fitted_on is None


def test_an_unknown_fit_backend_is_one_line(tmp_path):
  with pytest.raises(user_input.UserError, match=r"scene.toml.*fit.backend.*unknown backend"):
    scenes.load(_scene(tmp_path, '[fit]\nbackend = "warp"\n'))
