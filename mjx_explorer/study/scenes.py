"""Scene presets: the physics and sensing a study runs in, as one TOML file (``--scene``).

A preset names values of the per-instance world fields (``fields.TABLE``, each under its
``preset_key``: contact friction, solref, solimp, the maze family's channel width and arc
scale, the floor gap) and of the
``Params`` fields that model the robot rather than the method (sensing noise, filter,
bias, latency, joint friction, ...). ``run``, ``sweep`` and ``tune`` take ``--scene FILE``;
the config or the command line wins over the preset wherever both set a value.
scenes/nominal.toml is the project's nominal scene, scenes/calibrated.toml the fit of
``mjx-explorer calibrate`` (docs/CALIBRATION.md).

File::

  name = "calibrated"
  description = "..."
  [world]
  friction = 0.45
  [params]
  noise_std = 0.05
  [fit]            # the calibration's notes (its distance, ...); only ``backend`` is read:
                   # the engine it was fitted on (``Scene.fitted_on``; absent: "mjx")
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path
from typing import Any, Mapping

from mjx_explorer import user_input
from mjx_explorer import params as params_lib
from mjx_explorer.user_input import UserError, error
from mjx_explorer.study import configs as configs_lib
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.world import fields as fields_lib

TOP = ("name", "description", "world", "params", "fit")
METHOD_FIELDS = ("k_max", "k_min", "variant", "reading")
"""Params fields a scene may not set: they choose the method (profile, planner), not physics."""


@dataclasses.dataclass(frozen=True)
class Scene:
  """A validated scene preset: world values and Params values, as sorted pairs."""

  name: str
  world: tuple[tuple[str, float], ...] = ()
  params: tuple[tuple[str, float], ...] = ()
  source: str = "<scene>"
  description: str = ""
  fitted_on: str | None = None  # the physics backend a calibration fitted it on (None: no [fit])


def parse(data: Mapping[str, Any], source: str = "<scene>") -> Scene:
  """A ``Scene`` from a parsed TOML table; raises ``UserError`` naming file and field."""
  if not isinstance(data, Mapping):
    raise error(source, "scene", "expected a table")
  for k in data:
    if k not in TOP:
      raise error(source, k, f"unknown field (expected {', '.join(TOP)})")
  for k in ("world", "params", "fit"):
    if not isinstance(data.get(k, {}), Mapping):
      raise error(source, k, "expected a table")
  keys = {f.preset_key: f.name for f in fields_lib.TABLE}
  world = {}
  for k, v in dict(data.get("world", {})).items():
    if k not in keys:
      raise error(source, f"world.{k}", f"unknown world field (expected "
                  f"{', '.join(keys)})")
    if not user_input.is_num(v):
      raise error(source, f"world.{k}", f"must be a number, got {v!r}")
    user_input.check_world_value(keys[k], float(v), source, f"world.{k}")
    world[keys[k]] = v
  params = dict(data.get("params", {}))
  for k, v in params.items():
    if k in METHOD_FIELDS or k == "profile":
      raise error(source, f"params.{k}", "chooses the method, not the scene (set it in the "
                  "config or with --set)")
    if k not in params_lib.FIELDS:
      raise error(source, f"params.{k}", "unknown parameter")
    user_input.param_number(v, source, f"params.{k}")
  try:
    params_lib.make(**params)
  except params_lib.ParamsError as err:
    raise error(source, f"params.{str(err).split(': ', 1)[0]}",
                str(err).split(": ", 1)[1]) from None
  name = data.get("name", Path(source).stem)
  if not isinstance(name, str):
    raise error(source, "name", f"must be a string, got {name!r}")
  # the backend it was fitted on: [fit].backend, "mjx" where a [fit] table has none (every
  # calibration before the C backend ran on MJX), None without a [fit] table
  fitted_on = None if "fit" not in data else user_input.one_of(
      dict(data["fit"]).get("backend", "mjx"), configs_lib.BACKENDS, source, "fit.backend",
      "backend")
  return Scene(name, tuple(sorted((k, float(v)) for k, v in world.items())),
               tuple(sorted((k, float(v)) for k, v in params.items())), source,
               str(data.get("description", "")), fitted_on)


def engine_note(scene: Scene | None, backend: str) -> str | None:
  """One line where ``scene`` was fitted on another physics backend than ``backend`` runs:
  a fit does not transfer between the engines (docs/FIDELITY.md H15). None otherwise."""
  if scene is None or scene.fitted_on in (None, backend):
    return None
  return (f"note: {scene.source} was fitted on backend {scene.fitted_on!r}, this run uses "
          f"{backend!r}; a fit does not transfer between the engines (docs/FIDELITY.md H15)")


def load(path: str | Path | None) -> Scene | None:
  """Reads and validates a scene preset (None: no preset)."""
  if path is None:
    return None
  return parse(user_input.read_toml(path), str(path))


def apply_instance(inst: instances_lib.Instance, scene: Scene | None) -> instances_lib.Instance:
  """The instance with the scene's world values where it has none of its own."""
  if scene is None:
    return inst
  return dataclasses.replace(inst, **{k: v for k, v in scene.world
                                      if getattr(inst, k) is None})


def sweep_data(data: Mapping[str, Any], scene: Scene | None) -> dict[str, Any]:
  """A sweep config table with the scene merged in: its world values become one-point
  ``[world]`` ranges and its parameters join ``[params]``, unless the config sets them
  (in [world], [grid], [params] or [random])."""
  data = dict(data)
  if scene is None:
    return data
  grid, rand = dict(data.get("grid", {})), dict(data.get("random", {}))
  world = dict(data.get("world", {}))
  for k, v in scene.world:
    if k not in world and k not in grid:
      world[k] = [v, v]
  fixed = dict(data.get("params", {}))
  data["params"] = {**{k: v for k, v in scene.params if k not in grid and k not in rand},
                    **fixed}
  data["world"] = world
  return data


def load_sweep(path: str | Path, scene: str | Path | None = None) -> configs_lib.SweepConfig:
  """The sweep config of the TOML file ``path`` with the scene preset ``scene`` merged in
  (``sweep_data``; None: ``configs.load_sweep``); raises ``user_input.UserError`` (one line)."""
  preset = load(scene)
  data = user_input.read_toml(path)
  if preset is not None:
    data = sweep_data(data, preset)
  config = configs_lib.parse_sweep(data, str(path))
  note = engine_note(preset, config.backend)
  if note:
    print(note, file=sys.stderr)
  return config


def tune_data(data: Mapping[str, Any], scene: Scene | None) -> dict[str, Any]:
  """A tuning config table with the scene's parameters under its ``[params]`` (the config
  wins) and its world values as ``world`` (``TuneConfig.world``)."""
  data = dict(data)
  if scene is None:
    return data
  tuned = dict(data.get("tune", {}))
  data["params"] = {**{k: v for k, v in scene.params if k not in tuned},
                    **dict(data.get("params", {}))}
  data["world"] = {**dict(scene.world), **dict(data.get("world", {}))}
  return data


def to_toml(name: str, description: str, world: Mapping[str, float],
            params: Mapping[str, float], fit: Mapping[str, Any] | None = None) -> str:
  """The text of a scene preset file (``parse`` reads it back)."""
  q = lambda s: '"' + str(s).replace("\\", "\\\\").replace('"', '\\"') + '"'
  val = lambda v: (q(v) if isinstance(v, str) else str(v).lower() if isinstance(v, bool)
                   else str(v) if isinstance(v, int) else repr(float(v)))
  lines = [f"name = {q(name)}", f"description = {q(description)}", "", "[world]"]
  lines += [f"{k} = {val(v)}" for k, v in world.items()]
  lines += ["", "[params]"] + [f"{k} = {val(v)}" for k, v in params.items()]
  if fit:
    lines += ["", "[fit]"] + [f"{k} = {val(v)}" for k, v in fit.items()]
  return "\n".join(lines) + "\n"


