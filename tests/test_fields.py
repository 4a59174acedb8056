"""Tests of the world-field table (mjx_explorer.world.fields, issue 23 item 1).

Every entry reaches the sweep config's schema, the results columns, the scene presets,
``run``'s flags, ``Instance``, ``SweepConfig`` and the calibration's factors; its range check
is one line naming the field; the sweep draws a new entry last; and the new field
``floor_gap`` (its physics: a floor plane and the z set-point) changes a rollout, with the
normal force of the z impedance. CPU, the floating peg; one compiled program (the rollout test).
"""

import dataclasses

import numpy as np
import pytest

import peg_batch
from mjx_explorer import cli
from mjx_explorer import params as params_lib
from mjx_explorer.user_input import UserError
from mjx_explorer.study import calibrate
from mjx_explorer.study import configs
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.study import results
from mjx_explorer.study import scenes
from mjx_explorer.study import sweep
from mjx_explorer.world import fields
from mjx_explorer.world import robot as robot_lib
from mjx_explorer.world import scene as scene_lib
from mjx_explorer.world import catalog

SWEEP = """\
name = "t"
seed = 3
instances = 6
robot = "peg"
duration = 2.0

[world]
mazes = ["l_corner"]
friction = [0.3, 0.6]
"""


def _inside(f: fields.WorldField) -> float:
  """A value inside the field's range (its nominal where it has one)."""
  return f.nominal if f.nominal is not None else 0.5 * (f.low() + f.hi)


def _outside(f: fields.WorldField) -> tuple[float, float]:
  """A value below and one above the field's range."""
  return f.low() - 1e-3 - abs(f.low()), f.hi + 1e-3 + abs(f.hi)


def test_the_table_has_the_fields_of_before_in_their_order_and_floor_gap_last():
  assert fields.KEYS == ("friction", "solref_timeconst", "solref_dampratio", "solimp_dmin",
                         "solimp_width", "channel_width", "arc_scale", "floor_gap")
  assert [f.name for f in fields.FIRST] == ["friction"]
  for f in fields.TABLE:
    assert f.lo_why and f.hi_why and f.writes and f.help and f.unit, f.name
    assert f.low() < f.hi, f.name
    assert f.nominal is None or f.problem(f.nominal) is None, f.name


@pytest.mark.parametrize("name", fields.KEYS)
def test_every_entry_reaches_config_columns_presets_flags_and_factors(name):
  """The one-entry promise: a table entry is a key everywhere, with nothing else edited."""
  f = fields.BY_NAME[name]
  assert name in configs.SWEEP["world"].keys and name in configs.WORLD_KEYS
  assert f.column in results.columns() and f.column in results.INSTANCE_COLUMNS
  assert name in {x.name for x in dataclasses.fields(instances_lib.Instance)}
  assert name in {x.name for x in dataclasses.fields(configs.SweepConfig)}
  preset = scenes.parse({"name": "p", "world": {f.preset_key: _inside(f)}})
  assert dict(preset.world) == {name: _inside(f)}
  args = cli.build_parser().parse_args(["run", f.flag, repr(_inside(f))])
  assert getattr(args, name) == _inside(f)
  lo, hi = f.low(), f.hi
  a, b = lo + 0.25 * (hi - lo), lo + 0.75 * (hi - lo)
  cal = calibrate.parse({"maze": "maze3", "factors": {name: [a, b]}})
  assert cal.names == (name,) and (cal.lo[0], cal.hi[0]) == (a, b)
  if f.target == fields.GEOMETRY:  # the family's value reaches the maze's geometry
    walls = lambda **kw: np.asarray(instances_lib.Instance("maze2", **kw).geometry().walls)
    assert not np.array_equal(walls(**{name: 0.5 * (lo + a)}), walls())
  else:
    assert name in fields.MAKE_WORLD_KEYS


def test_a_sweep_range_of_a_new_field_is_drawn_last_and_written_to_its_column():
  """floor_gap joins a config with one range: every other draw stays what it was."""
  before = configs.parse_sweep(_toml(SWEEP))
  after = configs.parse_sweep(_toml(SWEEP + "floor_gap = [-0.01, 0.0]\n"))
  assert after.floor_gap == (-0.01, 0.0) and before.floor_gap is None
  assert after.to_dict()["world"]["floor_gap"] == [-0.01, 0.0]
  assert before.hash == configs.parse_sweep(_toml(SWEEP)).hash
  for i in range(after.instances):
    old, new = sweep.plan_one(before, i), sweep.plan_one(after, i)
    assert dataclasses.replace(new.instance, floor_gap=None) == old.instance
    assert old.values == new.values
    assert -0.01 <= new.instance.floor_gap <= 0.0
    row = dict(zip(results.columns(), results.row_cells(new, _no_metrics(), 0)))
    assert float(row["floor_gap"]) == new.instance.floor_gap
    assert dict(zip(results.columns(), results.row_cells(old, _no_metrics(), 0)))[
        "floor_gap"] == ""
  planned = sweep.plan(after)
  assert sweep.scene_config(after, planned).floor
  assert not sweep.scene_config(before, sweep.plan(before)).floor


def _toml(text: str) -> dict:
  import tomllib
  return tomllib.loads(text)


def _no_metrics() -> dict:
  """Metrics of one lane, every column zero (the instance cells are what is tested)."""
  import jax.numpy as jnp
  from mjx_explorer.loop import metrics as metrics_lib
  met = metrics_lib.summarize(metrics_lib.init(jnp.zeros(3)), np.int32(0), 0.001)
  return {k: np.asarray(v)[None] for k, v in met.items()}


@pytest.mark.parametrize("name", fields.KEYS)
def test_range_checks_are_one_line_naming_the_field(name):
  f = fields.BY_NAME[name]
  for v in (*_outside(f), float("nan")):
    with pytest.raises(ValueError, match=f"^{name}: must be ") as err:
      fields.check_value(name, v)
    assert "\n" not in str(err.value)
  fields.check_value(name, _inside(f))
  with pytest.raises(UserError, match=f"^s.toml: world.{name}: must be ") as err:
    configs.parse_sweep(_toml(SWEEP.replace("friction = [0.3, 0.6]", "") +
                              f"{name} = [{_inside(f)!r}, {_outside(f)[1]!r}]\n"), "s.toml")
  assert "\n" not in str(err.value)


def test_a_run_flag_out_of_range_is_one_line_naming_the_flag(capsys):
  assert cli.main(["run", "--robot", "peg", "--maze", "l_corner", "--floor-gap", "0.05"]) == 2
  err = capsys.readouterr().err
  assert err.count("\n") == 1 and "--floor-gap 0.05: must be <= 0.01 m" in err, err


def test_the_nominal_scene_has_no_floor_and_a_floor_gap_needs_one():
  nominal = instances_lib.scene_for([instances_lib.Instance("l_corner")], robot="peg")
  floored = instances_lib.scene_for([instances_lib.Instance("l_corner", floor_gap=0.0)],
                                    robot="peg")
  assert not nominal.floor and floored.floor
  assert 'name="floor"' not in scene_lib.mjcf(nominal) and 'name="floor"' in scene_lib.mjcf(floored)
  assert scene_lib.mjcf(nominal) == scene_lib.mjcf(scene_lib.SceneConfig(
      robot="peg", n_walls=nominal.n_walls, n_clutter=nominal.n_clutter))
  idx = scene_lib.ids(floored)
  assert idx.floor_geom in idx.contact_geoms
  mc = scene_lib.model(floored)
  # the floor collides with the peg, not with the walls or the screws (MuJoCo's bit rule)
  collides = lambda a, b: bool(mc.geom_contype[a] & mc.geom_conaffinity[b]
                               or mc.geom_contype[b] & mc.geom_conaffinity[a])
  assert collides(idx.floor_geom, idx.peg_geom)
  assert not any(collides(idx.floor_geom, g) for g in idx.wall_geoms)
  geometry = catalog.geometry("l_corner")
  with pytest.raises(ValueError, match="^floor_gap: the scene has no floor"):
    scene_lib.make_world(nominal, geometry, floor_gap=0.0)
  w = scene_lib.make_world(floored, geometry, floor_gap=-0.005, friction=0.3)
  assert w.geom_pos[idx.floor_geom, 2] == geometry.floor_z
  assert w.geom_friction[idx.floor_geom, 0] == 0.3  # the instance friction, max rule
  assert w.z_des == pytest.approx(scene_lib.tcp_height(geometry, -0.005))
  assert w.x0[2] == pytest.approx(scene_lib.tcp_height(geometry, 0.0))  # starts on the floor


def test_floor_gap_changes_a_rollout_and_presses_with_the_z_stiffness():
  """The floating peg, the high profile (K = 1000 N/m I), 1 s: held 2 mm clear the floor
  carries nothing; 5 mm into it the mean normal force is k_z x 5 mm, the floor's friction
  (the instance's, 0.4) slows the peg, and it rests on the floor, not at the set-point."""
  gaps = (0.002, -0.005)
  insts = [instances_lib.Instance("l_corner", seed=1, floor_gap=g) for g in gaps]
  b = peg_batch.make(insts, duration=1.0)
  p = params_lib.as_arrays(params_lib.make("high"))
  x, f = peg_batch.contact_trace(b, p)
  worlds = b.worlds
  k_z = float(p.k_min)
  floor_z = catalog.geometry("l_corner").floor_z
  clear, pressed = 0, 1
  assert np.all(f[clear] == 0.0)  # never touches
  np.testing.assert_allclose(x[clear, :, 2], np.asarray(worlds.z_des)[clear], atol=2e-4)
  f_z = f[pressed, 50:, 2].mean()  # after the first 50 ms of settling
  assert f_z == pytest.approx(k_z * 0.005, rel=0.1), f_z
  bottom = x[pressed, :, 2] - robot_lib.PEG_RADIUS - robot_lib.PEG_HALF_LENGTH
  assert np.all(np.abs(bottom - floor_z) < 5e-4)  # on the floor (within the solver's give)
  assert np.max(np.abs(x[clear, :, :2] - x[pressed, :, :2])) > 1e-3  # floor friction
