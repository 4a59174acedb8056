"""Tests of mjx_explorer.world.maze: files, validation, wall geometry oracles, generator (NumPy only)."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from mjx_explorer.world import catalog
from mjx_explorer.world import limits
from mjx_explorer.world import maze as maze_lib

W, T = 0.045, 0.01
OFF = W / 2 + T / 2  # wall centre line from the channel centre line, m
SHIPPED = ("l_corner", "maze1", "maze1_cluttered", "maze2", "maze3")


def _maze(segments, origin=(0.5, -0.1), heading=0.0, **extra) -> maze_lib.Maze:
  data = dict(name="t", channel_width=W, wall_thickness=T, wall_height=0.04,
              origin=list(origin), heading=heading, segments=segments, **extra)
  return maze_lib.parse(data, "t.toml")


def _point_seg(p, walls):
  """Distance (N, W) from points p (N, 2) to wall centre lines (W, 4); independent oracle."""
  a, b = walls[None, :, :2], walls[None, :, 2:]
  ab = b - a
  u = np.clip(np.sum((p[:, None] - a) * ab, -1) / np.sum(ab * ab, -1), 0, 1)
  return np.linalg.norm(p[:, None] - a - u[..., None] * ab, axis=-1)


def _samples(geom, n=25):
  """Points (M, 2) along the centre polyline, n per piece, both ends included."""
  u = np.linspace(0.0, 1.0, n)[None, :, None]
  a, b = geom.centerline[:-1, None], geom.centerline[1:, None]
  return (a + u * (b - a)).reshape(-1, 2)


# ------------------------------------------------------------------------------ shipped mazes

def test_shipped_names():
  assert set(SHIPPED) <= set(maze_lib.shipped_names())


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_loads_validates_and_round_trips(name):
  m = maze_lib.load_shipped(name)
  assert m.name == name and m.description
  geom = maze_lib.validate(m)
  assert maze_lib.parse(tomllib.loads(maze_lib.to_toml(m)), m.source) == m
  r = np.linalg.norm(geom.walls.reshape(-1, 2), axis=-1)
  assert limits.REACH[0] <= r.min() and r.max() <= limits.REACH[1]
  assert len(geom.walls) <= 40  # SceneConfig.n_walls default


def test_maze1_length_is_the_papers_exploration_distance():
  assert maze_lib.build(maze_lib.resolve("maze1")).length == pytest.approx(1.06, abs=0.01)
  kinds = [s.kind for s in maze_lib.resolve("maze1").segments]
  assert "arc" in kinds and kinds[-2:] == ["corner", "line"]


def test_cluttered_maze_is_maze1_with_screws_in_straight_parts():
  m, m1 = maze_lib.resolve("maze1_cluttered"), maze_lib.resolve("maze1")
  assert m.segments == m1.segments and m.origin == m1.origin and 3 <= len(m.clutter) <= 4
  geom = maze_lib.build(m)
  for c in m.clutter:
    k = np.searchsorted(geom.centerline_s, c.at) - 1
    assert m.segments[geom.piece_segment[k]].kind == "line"
  # First screw: 0.12 m up the first line (heading +y), 8 mm to its left (-x), turned 30 deg.
  np.testing.assert_allclose(geom.clutter[0], [0.42 - 0.008, -0.42 + 0.12, 0.004, 0.015,
                                               math.radians(120.0), 0.0], atol=1e-12)


def test_maze2_mostly_curved_and_maze3_u_shaped():
  m2, m3 = maze_lib.resolve("maze2"), maze_lib.resolve("maze3")
  g2, g3 = maze_lib.build(m2), maze_lib.build(m3)
  assert 0.8 <= g2.length <= 1.0 and 0.6 <= g3.length <= 0.8
  assert sum(s.length for s in m2.segments if s.kind == "arc") > 0.7 * g2.length
  np.testing.assert_allclose(g3.exit_dir, -g3.entry_dir, atol=1e-12)


def test_unknown_shipped_name_lists_the_known_ones(tmp_path):
  with pytest.raises(maze_lib.MazeError, match="maze1_cluttered"):
    maze_lib.load_shipped("no_such_maze")
  path = tmp_path / "mine.toml"
  path.write_text(maze_lib.to_toml(maze_lib.resolve("l_corner")))
  assert maze_lib.resolve(str(path)).segments == maze_lib.resolve("l_corner").segments


# ---------------------------------------------------------------------------- geometry oracles

def test_straight_line_walls_parallel_at_offset_and_cap_closes_the_entry():
  geom = maze_lib.build(_maze([{"line": 0.3}], origin=(0.45, -0.15), heading=90.0))
  left, right, cap = geom.walls
  # Heading +y: left is -x. Walls start OFF behind the entry, where the cap is.
  np.testing.assert_allclose(left, [0.45 - OFF, -0.15 - OFF, 0.45 - OFF, 0.15], atol=1e-12)
  np.testing.assert_allclose(right, [0.45 + OFF, -0.15 - OFF, 0.45 + OFF, 0.15], atol=1e-12)
  np.testing.assert_allclose(cap, [0.45 + OFF, -0.15 - OFF, 0.45 - OFF, -0.15 - OFF], atol=1e-12)
  assert geom.length == pytest.approx(0.3)
  np.testing.assert_allclose(geom.exit, [0.45, 0.15], atol=1e-12)
  assert list(geom.wall_segment) == [0, 0, -1]


def test_l_corner_miter_points():
  geom = maze_lib.build(maze_lib.resolve("l_corner"))
  # Entry (0.50, -0.10) heading +x, corner at (0.70, -0.10), left turn: the outer (right)
  # wall closes the corner at (0.70 + OFF, -0.10 - OFF); the inner one at (0.70 - OFF, -0.10 + OFF).
  outer, inner = np.array([0.70 + OFF, -0.10 - OFF]), np.array([0.70 - OFF, -0.10 + OFF])
  left, right = geom.walls[:2], geom.walls[2:4]
  np.testing.assert_allclose(right[0, 2:], outer, atol=1e-12)
  np.testing.assert_allclose(right[1, :2], outer, atol=1e-12)
  np.testing.assert_allclose(left[0, 2:], inner, atol=1e-12)
  np.testing.assert_allclose(right[1, 2:], [0.70 + OFF, 0.08], atol=1e-12)
  assert geom.length == pytest.approx(0.38) and len(geom.walls) == 5


def test_arc_vertices_on_the_arc_and_chords_turn_at_most_arc_step():
  m = _maze([{"line": 0.1}, {"arc": 0.1, "turn": -90.0}, {"line": 0.1}],
            origin=(0.5, -0.2), heading=90.0)
  geom = maze_lib.build(m)
  pieces = np.flatnonzero(geom.piece_segment == 1)
  verts = geom.centerline[np.r_[pieces, pieces[-1] + 1]]
  # Heading +y at (0.5, -0.1), turning right: centre at (0.6, -0.1).
  np.testing.assert_allclose(np.linalg.norm(verts - [0.6, -0.1], axis=-1), 0.1, atol=1e-12)
  d = np.diff(geom.centerline, axis=0)
  turns = np.degrees(np.abs(np.diff(np.unwrap(np.arctan2(d[:, 1], d[:, 0])))))
  assert len(pieces) == 6 and turns.max() <= 15.0 + 1e-9
  assert geom.length == pytest.approx(0.2 + 0.1 * math.pi / 2)
  assert geom.centerline_s[-1] < geom.length
  np.testing.assert_allclose(geom.exit_dir, [1.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("name", SHIPPED)
def test_free_width_is_half_the_channel_everywhere(name):
  geom = maze_lib.build(maze_lib.resolve(name))
  free = _point_seg(_samples(geom), geom.walls).min(-1) - T / 2
  np.testing.assert_allclose(free, W / 2, atol=1e-9)


@pytest.mark.parametrize("seed", range(20))
def test_free_width_of_generated_mazes_never_narrower(seed):
  # Where a corner's inner wall nearly folds next to an arc turning the other way, the
  # channel is locally up to ~0.1 mm wider than w; it is never narrower.
  geom = maze_lib.build(catalog.generate(seed))
  free = _point_seg(_samples(geom), geom.walls).min(-1) - T / 2
  assert free.min() >= W / 2 - 1e-9 and free.max() <= W / 2 + 5e-4


@pytest.mark.parametrize("name", SHIPPED)
def test_each_side_at_offset_mid_piece_and_walls_closed(name):
  geom = maze_lib.build(maze_lib.resolve(name))
  n = (len(geom.walls) - 1) // 2
  left, right, cap = geom.walls[:n], geom.walls[n:2 * n], geom.walls[-1]
  mid = 0.5 * (geom.centerline[:-1] + geom.centerline[1:])
  for side in (left, right):
    np.testing.assert_allclose(_point_seg(mid, side).min(-1), OFF, atol=1e-9)
    np.testing.assert_array_equal(side[:-1, 2:], side[1:, :2])
  np.testing.assert_array_equal(cap, np.r_[right[0, :2], left[0, :2]])


# -------------------------------------------------------------------------------- bad inputs

GOOD = """name = "bad"
channel_width = 0.045
wall_thickness = 0.01
wall_height = 0.04
origin = [0.50, -0.10]
heading = 0.0
segments = [
  { line = 0.20 },
  { corner = 90.0 },
  { line = 0.18 },
]
"""
SPIRAL = ("segments = [{ line = 0.2 }, { corner = 90.0 }, { line = 0.12 }, { corner = 90.0 }, "
          "{ line = 0.12 }, { corner = 90.0 }, { line = %s }]")
SQUARE = ("segments = [{ line = 0.2 }, { corner = 90.0 }, { line = 0.2 }, { corner = 90.0 }, "
          "{ line = 0.2 }, { corner = 90.0 }, { line = 0.2 }, { corner = 90.0 }, { line = 0.1 }]")


def _edit(text: str, old: str, new: str) -> str:
  assert old in text
  return text.replace(old, new)


BAD = {
    "unknown_kind": (_edit(GOOD, "{ corner = 90.0 }", "{ spiral = 90.0 }"),
                     "segments[1]: unknown segment kind 'spiral' (expected line, arc or corner)"),
    "negative_width": (_edit(GOOD, "channel_width = 0.045", "channel_width = -0.01"),
                       "channel_width: must be > 0, got -0.01"),
    "missing_field": (_edit(GOOD, "heading = 0.0\n", ""), "heading: missing"),
    "self_intersecting": (_edit(GOOD, GOOD[GOOD.index("segments"):], SQUARE),
                          "segments: path intersects itself (segment 0 and segment 6)"),
    "outside_reach": (_edit(GOOD, "{ line = 0.20 }", "{ line = 0.30 }"),
                      "segments[0]: point (0.83, -0.13) outside the Panda's reach"),
    "toml_syntax": (_edit(GOOD, "wall_height = 0.04", "wall_height = = 0.04"),
                    "syntax: invalid TOML"),
    "unknown_top_field": (_edit(GOOD, "channel_width", "chanel_width = 0.045\nchannel_width"),
                          "chanel_width: unknown field"),
    "arc_too_tight": (_edit(GOOD, "{ corner = 90.0 }", "{ arc = 0.03, turn = 90.0 }"),
                      "segments[1].arc: radius must be > "),
    "arc_missing_turn": (_edit(GOOD, "{ corner = 90.0 }", "{ arc = 0.1 }"),
                         "segments[1].turn: missing"),
    "corner_too_sharp": (_edit(GOOD, "{ corner = 90.0 }", "{ corner = 150.0 }"),
                         "segments[1].corner: must be in [-135, 135]"),
    # A 120 deg corner, then an arc drawn as one 90 deg chord: the joint turns by 165 deg.
    "joint_too_sharp": (_edit(_edit(GOOD, "{ line = 0.18 },", "{ arc = 0.1, turn = 90.0 },"),
                              "corner = 90.0", "corner = 120.0") + "arc_step = 90.0\n",
                        "segments[2]: the path turns by more than 150 deg"),
    "corner_first": (_edit(GOOD, "{ line = 0.20 },", "{ corner = 90.0 },"),
                     "segments[0]: a corner must sit between"),
    # The exit comes back to 0.06 m < w + 2t of the first line, far along the path.
    "comes_back_near_itself": (_edit(GOOD, GOOD[GOOD.index("segments"):], SPIRAL % "0.06"),
                               "segments: path intersects itself (segment 0 and segment 6)"),
    "u_bottom_too_short": (_edit(GOOD, "{ line = 0.18 },", "{ line = 0.02 }, { corner = 90.0 }, "
                                 "{ line = 0.1 },"), "segments: path intersects itself"),
    "empty_segments": (_edit(GOOD, GOOD[GOOD.index("segments"):], "segments = []"),
                       "segments: must be a non-empty array"),
    "clutter_beyond_end": (GOOD + "[[clutter]]\nat = 0.5\n",
                           "clutter[0].at: must be in [0, 0.3800]"),
    "clutter_in_wall": (GOOD + "[[clutter]]\nat = 0.1\noffset = 0.02\n",
                        "clutter[0].offset: screw"),
    "clutter_typo": (GOOD + "[[clutter]]\nat = 0.1\nradus = 0.004\n", "clutter[0].radus: unknown"),
    "string_width": (_edit(GOOD, "channel_width = 0.045", 'channel_width = "wide"'),
                     "channel_width: must be a finite number"),
}


def test_good_base_files_are_valid(tmp_path):
  path = tmp_path / "bad.toml"
  path.write_text(GOOD)
  assert maze_lib.load(path).segments == maze_lib.resolve("l_corner").segments
  path.write_text(_edit(GOOD, GOOD[GOOD.index("segments"):], SPIRAL % "0.05"))
  assert maze_lib.build(maze_lib.load(path)).length == pytest.approx(0.49)


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_names_file_and_field_in_one_line(tmp_path, case):
  text, expected = BAD[case]
  path = tmp_path / "bad.toml"
  path.write_text(text)
  with pytest.raises(maze_lib.MazeError) as info:
    maze_lib.load(path)
  msg = str(info.value)
  assert "\n" not in msg and msg.startswith(f"{path}: ")
  assert expected in msg, msg


def test_parse_error_names_the_given_source():
  data = {k: v for k, v in tomllib.loads(GOOD).items() if k != "heading"}
  with pytest.raises(maze_lib.MazeError, match=r"^x\.toml: heading: missing$"):
    maze_lib.parse(data, "x.toml")


# --------------------------------------------------------------------------------- generator

def test_generate_50_seeds_valid_and_within_options():
  mazes = [catalog.generate(seed) for seed in range(50)]
  for seed, m in enumerate(mazes):
    geom = maze_lib.validate(m)
    assert m.name == f"gen-{seed}" and 3 <= len(m.segments) <= 6
    assert m.segments[0].kind == "line" and m.segments[0].length >= 0.08
    for s in m.segments:
      if s.kind == "line":
        assert 0.06 <= s.length <= 0.22
      elif s.kind == "arc":
        assert 0.06 <= s.radius <= 0.15 and 30.0 <= abs(s.turn) <= 90.0
      else:
        assert abs(s.turn) == 90.0
    assert geom.walls[:, 0::2].min() >= 0.15
    assert maze_lib.parse(tomllib.loads(maze_lib.to_toml(m)), m.source) == m
  assert len({maze_lib.to_toml(m) for m in mazes}) == 50


def test_generate_is_deterministic():
  assert catalog.generate(7) == catalog.generate(7)
  a = catalog.generate(np.random.default_rng(7))
  assert a == catalog.generate(np.random.default_rng(7))
  assert catalog.generate(7) != catalog.generate(8)


def test_generate_options_are_obeyed():
  for seed in range(10):
    m = catalog.generate(seed, n_segments=(5, 5), corner_prob=0.0, max_walls=30)
    assert len(m.segments) == 5 and all(s.kind != "corner" for s in m.segments)
    assert len(maze_lib.build(m).walls) <= 30


def test_generate_many_distinct_and_reproducible():
  mazes = catalog.generate_many(3, 6)
  assert len({m.name for m in mazes}) == 6
  assert all(catalog.generate(int(m.name[4:])) == m for m in mazes)
  assert catalog.generate_many(3, 6) == mazes


# ----------------------------------------------------------------------------- exit, progress

def test_is_past_exit():
  geom = maze_lib.build(maze_lib.resolve("l_corner"))
  e, d = geom.exit, geom.exit_dir
  np.testing.assert_allclose(e, [0.70, 0.08], atol=1e-12)
  side = np.array([-d[1], d[0]])
  pts = np.stack([e + 0.01 * d, e - 0.01 * d, e + 0.01 * d + 0.3 * side,
                  e + 0.01 * d + 0.8 * W * side, geom.entry])
  np.testing.assert_array_equal(maze_lib.is_past_exit(geom, pts), [True, False, False, True, False])
  assert maze_lib.is_past_exit(geom, np.broadcast_to(pts, (2, 5, 2))).shape == (2, 5)
  assert bool(maze_lib.is_past_exit(geom, e + 0.01 * d))


def test_progress_along_the_centre_line():
  geom = maze_lib.build(maze_lib.resolve("l_corner"))
  pts = np.array([geom.entry, [0.60, -0.09], [0.71, -0.10], [0.70, 0.0], geom.exit + [0, 0.05]])
  s = maze_lib.progress(geom, pts)
  np.testing.assert_allclose(s, [0.0, 0.10, 0.20, 0.30, 0.38], atol=1e-12)
  assert maze_lib.progress(geom, pts[1]) == pytest.approx(0.10)
