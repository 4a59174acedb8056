"""Tests of the 3-D maze format (``format = 2``, world/maze3d.py): planar files unchanged,
the shipped 3-D mazes, one-line errors, the path length, slab geometry, the generator."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from mjx_explorer import cli
from mjx_explorer.world import limits, maze3d
from mjx_explorer.world import maze as maze_lib

DATA = Path(__file__).parent / "data" / "maze2d_parse.json"
SHIPPED_3D = ("ramp", "shaft", "helix")
MAZE_3D_DIR = maze_lib.MAZE_DIR / "3d"


def _load3(name: str) -> maze3d.Maze3:
  return maze_lib.load(MAZE_3D_DIR / f"{name}.toml")


def _table(**over) -> dict:
  data = dict(format=2, name="t", channel_width=0.045, channel_height=0.07,
              wall_thickness=0.01, origin=[0.45, -0.25, 0.12], heading=90.0,
              segments=[{"line": 0.12}, {"line": 0.2, "rise": 0.07}, {"line": 0.12}])
  data.update(over)
  return data


# ------------------------------------------------------------------ planar files unchanged

def _json(value):
  return json.loads(json.dumps(value))


def test_planar_files_parse_to_the_objects_of_before():
  """Every shipped planar maze parses to the Maze and Geometry recorded by the parser of
  before the 3-D format (tests/data/maze2d_parse.json, written at commit 46f2d76): every
  recorded field is equal (fields added since, if any, are not compared)."""
  before = json.loads(DATA.read_text())
  assert set(before) <= set(maze_lib.shipped_names())  # mazes added later: not recorded
  for name, rec in before.items():
    maze = maze_lib.load_shipped(name)
    now = dataclasses.asdict(maze)
    for i, c in enumerate(rec["maze"]["clutter"]):  # the recorded fields of each screw
      assert {k: _json(now["clutter"][i])[k] for k in c} == c, name
    rest = {k: v for k, v in rec["maze"].items() if k != "clutter"}
    assert {k: _json(now[k]) for k in rest} == rest, name
    geom = maze_lib.build(maze)
    for field, value in rec["geometry"].items():
      # to 1e-12, not bit for bit: numpy's float64 trig dispatches by CPU (SVML on AVX-512),
      # so the last bits of a rebuilt geometry may differ on another host (issue 26, item 0)
      now_f = np.asarray(getattr(geom, field), float)
      want = np.asarray(value, float)
      want = want.reshape(now_f.shape) if want.size == 0 else want  # an empty (0, 6) array
      np.testing.assert_allclose(now_f, want, rtol=1e-12, atol=1e-14, err_msg=f"{name}: {field}")


@pytest.mark.parametrize("name", maze_lib.shipped_names())
def test_format_1_is_the_planar_format(name):
  maze = maze_lib.load_shipped(name)
  data = tomllib.loads((maze_lib.MAZE_DIR / f"{name}.toml").read_text())
  assert maze_lib.parse({**data, "format": 1}, maze.source) == maze
  assert not maze3d.is_3d(maze)


# ------------------------------------------------------------------------- shipped 3-D mazes

@pytest.mark.parametrize("name", SHIPPED_3D)
def test_shipped_3d_mazes_validate_climb_and_round_trip(name):
  maze = _load3(name)
  assert isinstance(maze, maze3d.Maze3) and maze.name == name and maze.description
  geom = maze_lib.validate(maze)
  assert maze3d.is_3d(geom) and geom.climb >= 0.05
  assert maze_lib.parse(tomllib.loads(maze3d.to_toml(maze)), maze.source) == maze
  assert name not in maze_lib.shipped_names()  # planar tools keep listing planar mazes only


def test_one_shipped_3d_maze_has_a_vertical_shaft():
  assert any(s.kind == "shaft" for s in _load3("shaft").segments)


def test_shipped_3d_mazes_are_in_the_pandas_reach_by_ik():
  """Every centre-line vertex (the peg's centre) is reached by the scene's IK with the peg
  vertical, and the IK's flange pose puts the TCP there (MuJoCo C)."""
  from mjx_explorer.world import scene
  cfg = scene.SceneConfig(n_walls=4)
  for name in SHIPPED_3D:
    geom = maze_lib.build(_load3(name))
    for p in geom.centerline:
      scene.solve_ik(cfg, p)  # raises ValueError outside the reach


# ------------------------------------------------------------------------ path length

def test_path_length_on_a_hand_computed_maze():
  segs = [{"line": 0.12}, {"line": 0.2, "rise": 0.05}, {"line": 0.1}, {"shaft": 0.1},
          {"line": 0.1}, {"arc": 0.1, "turn": 90.0, "rise": 0.03}, {"line": 0.05}]
  maze = maze_lib.parse(_table(origin=[0.5, -0.35, 0.1], heading=90.0, segments=segs), "t.toml")
  by_hand = (0.12 + math.sqrt(0.2**2 + 0.05**2) + 0.1 + 0.1 + 0.1
             + math.sqrt((0.1 * math.pi / 2) ** 2 + 0.03**2) + 0.05)
  geom = maze_lib.build(maze)
  assert geom.length == pytest.approx(by_hand, rel=1e-12)
  assert geom.climb == pytest.approx(0.05 + 0.1 + 0.03)
  # the chords of the helix are shorter than the helix, the rest is exact
  assert by_hand - 0.01 < geom.centerline_s[-1] < by_hand


# --------------------------------------------------------------------------- slab geometry

def _inside(slabs, p, margin=0.0):
  """(N, W) whether points p (N, 3) lie inside each slab box (grown by margin)."""
  rot = np.stack([maze3d._quat2mat(q) for q in slabs[:, 3:7]])
  local = np.einsum("wji,nwj->nwi", rot, p[:, None] - slabs[None, :, :3])
  return np.all(np.abs(local) <= slabs[None, :, 7:] + margin, -1)


def _free(g, d, n, u, p, shrink):
  """(N,) whether points p (N, 3) lie in the free box of some centre-line piece (its length
  by w by H in the piece's frame d, n, u), shrunk by ``shrink`` (m)."""
  a, b = g.centerline[:-1], g.centerline[1:]
  mid, half = (a + b) / 2, np.linalg.norm(b - a, axis=-1) / 2
  rel = p[:, None] - mid[None]
  loc = np.stack([np.sum(rel * d, -1), np.sum(rel * n, -1), np.sum(rel * u, -1)], -1)
  lim = np.stack([half, np.full_like(half, g.channel_width / 2),
                  np.full_like(half, g.channel_height / 2)], -1) - shrink
  return np.all(np.abs(loc) < lim[None], -1).any(-1)


@pytest.mark.parametrize("name", SHIPPED_3D + ("gen",))
def test_slabs_leave_the_channel_free_and_close_it(name):
  """Points of each piece's free cross-section lie in no slab, and every point of the wall
  centre lines (both sides, floor, ceiling: w/2 + t/2 and H/2 + t/2 off the centre line)
  that is not in the free channel (the opening of a shaft or a corner) lies in a slab.

  Slabs are flat boxes on chords: at the joints of a helix's chords the neighbouring floor
  and side boxes (lengthened to close the joints' outer wedges) reach up to 4 mm into
  the channel's corners (w/2, H/2); elsewhere they keep out of it (0.5 mm checked).
  """
  maze = maze3d.generate(3, shaft_prob=0.6) if name == "gen" else _load3(name)
  g = maze_lib.build(maze)
  w, hh, t = g.channel_width, g.channel_height, g.wall_thickness
  d, n, u = maze3d._frames(g.centerline, np.full(len(g.centerline) - 1,
                                                 math.radians(maze.heading)))
  helix = any(s.kind == "arc" and s.rise != 0 for s in maze.segments)
  margin = 4e-3 if helix else 0.5e-3
  free, walls = [], []
  for k in range(len(g.centerline) - 1):
    a, b = g.centerline[k], g.centerline[k + 1]
    for f in np.linspace(0.0, 1.0, 21):
      c = a + f * (b - a)
      for sy in np.linspace(-1, 1, 5):
        for sz in np.linspace(-1, 1, 5):
          free.append(c + sy * (w / 2 - margin) * n[k] + sz * (hh / 2 - margin) * u[k])
      for sy, sz in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        walls.append(c + sy * (w / 2 + t / 2) * n[k] + sz * (hh / 2 + t / 2) * u[k])
  free, walls = np.array(free), np.array(walls)
  assert not _inside(g.slabs, free).any()
  walls = walls[~_free(g, d, n, u, walls, 1e-6)]
  assert len(walls) > 0 and _inside(g.slabs, walls, 1e-9).any(-1).all()
  behind = g.entry - (w / 2 + t / 2) * g.entry_dir
  assert _inside(g.slabs, behind[None], 1e-9).any()


def test_slab_quaternions_are_mujocos():
  import mujoco
  g = maze_lib.build(_load3("helix"))
  for q in g.slabs[:, 3:7]:
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, q)
    np.testing.assert_allclose(mat.reshape(3, 3), maze3d._quat2mat(q), atol=1e-12)
    assert np.linalg.norm(q) == pytest.approx(1.0)


# ------------------------------------------------------------------------------ bad input

BAD = [
    (dict(format=3), "format"),
    (dict(format=True), "format"),
    (dict(channel_height=0.05), "channel_height"),
    (dict(channel_height=70.0), "channel_height"),
    (dict(origin=[0.45, -0.25]), "origin"),
    (dict(origin=[0.45, -0.25, 0.5]), "origin"),
    (dict(clutter=[{"at": 0.1}]), "clutter"),
    (dict(segments=[{"line": 0.12}, {"line": 0.1, "rise": 0.08}, {"line": 0.1}]),
     "segments[1].rise"),
    (dict(segments=[{"line": 0.12}, {"line": 0.1, "rise": "up"}]), "segments[1].rise"),
    (dict(segments=[{"line": 0.12}, {"shaft": 0.05}, {"line": 0.1}]), "segments[1].shaft"),
    (dict(segments=[{"line": 0.12}, {"shaft": 0.1}]), "segments[1]"),
    (dict(segments=[{"line": 0.12}, {"shaft": 0.1, "rise": 0.1}, {"line": 0.1}]),
     "segments[1].rise"),
    (dict(segments=[{"line": 0.12, "rise": 0.02}, {"line": 0.1}]), "segments[0]"),
    (dict(segments=[{"line": 0.12}, {"line": 0.1, "rise": 0.03}, {"corner": 90.0},
                    {"line": 0.1}]), "segments[2]"),
    (dict(segments=[{"line": 0.12}, {"arc": 0.1, "turn": 90.0, "rise": 0.2},
                    {"line": 0.1}]), "segments[1].rise"),
    (dict(segments=[{"line": 0.12}, {"ramp": 0.1}]), "segments[1]"),
    (dict(origin=[0.75, -0.25, 0.12]), "segments[0]"),
    (dict(segments=[{"line": 0.12}, {"shaft": 0.1}, {"line": 0.05}, {"shaft": -0.1},
                    {"line": 0.1}]), "segments[2]"),
]


@pytest.mark.parametrize("over,field", BAD)
def test_bad_3d_fields_fail_in_one_line_naming_the_field(over, field):
  data = _table(**over)
  with pytest.raises(maze_lib.MazeError) as err:
    maze_lib.parse(data, "t.toml")
  msg = str(err.value)
  assert "\n" not in msg and msg.startswith(f"t.toml: {field}:"), msg


def test_cli_validate_3d_ok_and_bad_exit_2(tmp_path, capsys):
  good = MAZE_3D_DIR / "shaft.toml"
  assert cli.main(["validate", str(good)]) == 0
  assert "ok (length 0.380 m" in capsys.readouterr().out
  bad = tmp_path / "bad.toml"
  bad.write_text(good.read_text().replace("{ shaft = 0.10 }", "{ shaft = 0.03 }"))
  assert cli.main(["validate", str(bad)]) == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert len(err) == 1 and f"{bad}: segments[1].shaft:" in err[0]


def test_limits_peg_length_is_the_robots_peg():
  from mjx_explorer.world import robot
  assert limits.PEG_LENGTH == pytest.approx(2 * (robot.PEG_RADIUS + robot.PEG_HALF_LENGTH))


# ------------------------------------------------------------------------------- generator

def test_generator_is_deterministic_per_seed_and_its_mazes_validate():
  mazes = [maze3d.generate(s, min_climb=0.05) for s in range(6)]
  assert [maze3d.generate(s, min_climb=0.05) for s in range(6)] == mazes
  assert len(set(mazes)) == 6
  for m in mazes:
    g = maze3d.validate(m)
    assert g.climb >= 0.05
    assert maze_lib.parse(tomllib.loads(maze3d.to_toml(m)), m.source) == m
  kinds = {s.kind for m in mazes for s in m.segments}
  assert "shaft" in kinds and any(s.rise != 0 for m in mazes for s in m.segments
                                  if s.kind != "shaft")


# ------------------------------------------------------------------- the scene (MuJoCo C)

@pytest.mark.parametrize("name", SHIPPED_3D)
def test_scene_holds_the_slabs_the_peg_moves_free_on_the_axis_and_touches_the_walls(name):
  """MuJoCo C with the maze's slabs in box wall slots (``worlds.make_world`` -> ``scene3d``):
  the vertical peg (floating peg robot) on the centre line touches nothing, and moved to
  the wall (lateral w/2, at mid-piece) or to the floor or ceiling of a level piece it does."""
  import mujoco
  from mjx_explorer.world import scene, worlds
  g = maze_lib.build(_load3(name))
  cfg = scene.SceneConfig(robot="peg", n_walls=64, wall_geom="box")
  world = worlds.make_world(cfg, g)
  assert world.heading.shape == (3,) and world.exit.shape == (3,)
  mc = scene.c_model(cfg, world)
  dc = mujoco.MjData(mc)
  peg = scene.ids(cfg).peg_geom

  def touches(p):
    dc.qpos[:3] = p
    mujoco.mj_forward(mc, dc)
    return any(peg in (c.geom1, c.geom2) for c in dc.contact[:dc.ncon])

  pts = g.centerline
  for a, b in zip(pts[:-1], pts[1:]):
    for f in np.linspace(0.0, 1.0, 6):
      assert not touches(a + f * (b - a)), (a, b, f)
  d, n, u = maze3d._frames(pts, np.full(len(pts) - 1, math.radians(90.0)))
  for k in range(len(pts) - 1):
    mid = (pts[k] + pts[k + 1]) / 2
    assert touches(mid + (g.channel_width / 2) * n[k])
    assert touches(mid - (g.channel_width / 2) * n[k])
    if abs(d[k, 2]) < 1e-9:  # level: the vertical peg's ends reach the floor and ceiling
      reach = (g.channel_height - limits.PEG_LENGTH) / 2 + 0.002  # 2 mm into the slab
      assert touches(mid + reach * u[k]) and touches(mid - reach * u[k])
      assert not touches(mid + (reach - 0.004) * u[k])


def test_scene_refuses_capsule_walls_and_floor_gap_for_3d():
  from mjx_explorer.world import scene, worlds
  g = maze_lib.build(_load3("ramp"))
  with pytest.raises(ValueError, match="wall_geom"):
    worlds.make_world(scene.SceneConfig(robot="peg", n_walls=64), g)
  with pytest.raises(ValueError, match="floor_gap"):
    worlds.make_world(scene.SceneConfig(robot="peg", n_walls=64, wall_geom="box", floor=True),
                      g, floor_gap=0.002)
  with pytest.raises(ValueError, match="scene3d"):  # the planar world is not built for it
    scene.make_world(scene.SceneConfig(robot="peg", n_walls=64, wall_geom="box"), g)


def test_trajectory_plot_of_a_3d_maze(tmp_path):
  """``run``'s plot for a 3-D maze: plan and side views (viz.maze3d), written as a PNG."""
  import types
  from mjx_explorer.viz import paper
  g = maze_lib.build(_load3("shaft"))
  n = 50
  s = np.linspace(0, 1, n)[:, None]
  x = g.centerline[0] + s * (g.centerline[-1] - g.centerline[0])
  trace = types.SimpleNamespace(t=np.linspace(0, 5, n)[:, None], x=x[:, None],
                                mode=np.zeros((n, 1), np.int32))
  out = paper.write_trajectory_plot(tmp_path / "t.png", g, trace, ["self-tuning"], [(0, 0)],
                                    np.array([4.0]))
  assert out == [tmp_path / "t.png"] and out[0].stat().st_size > 10_000


def test_study_scene_for_3d_mazes_has_box_slots_for_the_slabs_and_refuses_mixing():
  from mjx_explorer.user_input import UserError
  from mjx_explorer.study import instances as instances_lib
  helix = str(MAZE_3D_DIR / "helix.toml")
  cfg = instances_lib.scene_for([instances_lib.Instance(helix)], robot="peg")
  assert cfg.wall_geom == "box" and cfg.n_walls >= len(maze_lib.build(_load3("helix")).slabs)
  with pytest.raises(UserError, match="planar and 3-D"):
    instances_lib.scene_for([instances_lib.Instance(helix), instances_lib.Instance("maze1")])
