"""Shared by the tests of the scene-level options (the peg shape, the friction cone): a
config file written for one test, and the options ``run`` gives ``instances.scene_for``."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable, Sequence

import pytest

from mjx_explorer import cli
from mjx_explorer.study import instances as instances_lib


def write_config(tmp_path: Path, text: str) -> Path:
  """``text`` as a TOML file of its own under ``tmp_path``."""
  path = tmp_path / f"c{abs(hash(text))}.toml"
  path.write_text(text)
  return path


class _Stop(Exception):
  pass


def scene_options_of(call: Callable[[], Any], monkeypatch) -> dict:
  """The keyword options ``call()`` passes to ``instances.scene_for``; stops there, before
  any compile."""
  seen = {}

  def scene_for(instances, **options):
    seen.update(options)
    raise _Stop
  monkeypatch.setattr(instances_lib, "scene_for", scene_for)
  with pytest.raises(_Stop):
    call()
  return seen


def run_scene_options(argv: Sequence[str], monkeypatch) -> dict:
  """The keyword options ``cli.main(["run", *argv])`` passes to ``scene_for``."""
  return scene_options_of(lambda: cli.main(["run", *argv]), monkeypatch)
