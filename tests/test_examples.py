"""Every config under examples/ loads with its command's own loader (a sweep, a tuning or a
calibration config), so that a documented command never stops at its first line: the
checks are the loaders' (one line naming file and field), run without any compute."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from mjx_explorer.study import calibrate
from mjx_explorer.study import configs

EXAMPLES = sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.toml"))


def _loader(path: Path):
  data = tomllib.loads(path.read_text(encoding="utf-8"))
  if "factors" in data:
    return calibrate.load
  if "tune" in data:
    return configs.load_tune
  return configs.load_sweep


def test_there_are_examples_of_every_kind():
  kinds = {_loader(p) for p in EXAMPLES}
  assert kinds == {calibrate.load, configs.load_tune, configs.load_sweep}


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.name)
def test_the_example_loads(path):
  config = _loader(path)(path)
  assert config is not None
