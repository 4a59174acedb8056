"""Resume integrity of a sweep (and calibration) folder (issue 15): the manifest's content hashes of every maze
file and the package version; a resume with any of them changed is refused in one line naming
what changed, and a sweep whose start fails writes nothing.

No compute: ``max_chunks=0`` writes the manifest and runs no chunk, so these tests never
compile a rollout.
"""

import json
from pathlib import Path

import pytest

from mjx_explorer import cli
from mjx_explorer.study import configs
from mjx_explorer.study import sweep
from mjx_explorer.world import maze as maze_lib

CONFIG = """\
name = "integrity"
seed = 1
instances = 4
chunk = 2
robot = "{robot}"
duration = 2.0
out = "{out}"

[world]
mazes = ["{maze}", "l_corner"]
lateral = [-0.004, 0.004]
"""


def _setup(tmp_path: Path, robot: str = "peg", maze_text: str | None = None):
  maze = tmp_path / "my_maze.toml"
  maze.write_text(maze_text or (maze_lib.MAZE_DIR / "l_corner.toml").read_text())
  config = tmp_path / "sweep.toml"
  config.write_text(CONFIG.format(robot=robot, out=tmp_path / "out", maze=maze))
  return maze, config, tmp_path / "out"


def _cli(config: Path, capsys, *extra: str) -> tuple[int, str]:
  capsys.readouterr()
  code = cli.main(["sweep", str(config), "--quiet", *extra])
  return code, capsys.readouterr().err


def test_manifest_records_the_hash_of_every_maze_file_and_the_version(tmp_path):
  from mjx_explorer.study import integrity
  maze, config, out = _setup(tmp_path)
  sweep.run(configs.load_sweep(config), out, max_chunks=0)
  man = json.loads((out / "sweep.json").read_text())
  files = man["inputs"]["files"]
  assert set(files) == {str(maze), "l_corner"}
  assert files[str(maze)] == integrity.sha256_file(maze)
  assert files["l_corner"] == integrity.sha256_file(maze_lib.MAZE_DIR / "l_corner.toml")
  assert man["inputs"]["versions"]["mjx_explorer"] == integrity.versions()["mjx_explorer"]


def test_resume_after_editing_a_maze_file_is_refused(tmp_path, capsys):
  """The issue's case: the same wall count (so the scene slots agree), another maze."""
  maze, config, out = _setup(tmp_path)
  sweep.run(configs.load_sweep(config), out, max_chunks=0)
  before = {p.name: p.read_bytes() for p in out.iterdir()}
  maze.write_text(maze.read_text().replace("line = 0.20", "line = 0.21"))
  code, err = _cli(config, capsys, "--out", str(out))
  assert code == 2, err
  assert err.count("\n") == 1 and "Traceback" not in err, err
  assert str(maze) in err and "changed since the study in this folder started" in err, err
  assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_resume_with_unchanged_inputs_is_accepted(tmp_path):
  maze, config, out = _setup(tmp_path)
  cfg = configs.load_sweep(config)
  sweep.run(cfg, out, max_chunks=0)
  result = sweep.run(cfg, out, max_chunks=0)  # no refusal
  assert result.ran_chunks == () and not result.complete


def test_resume_with_another_package_version_is_refused(tmp_path, capsys, monkeypatch):
  from mjx_explorer.study import integrity
  maze, config, out = _setup(tmp_path)
  sweep.run(configs.load_sweep(config), out, max_chunks=0)
  real = integrity.versions()
  monkeypatch.setattr(integrity, "versions", lambda: {**real, "mjx_explorer": "9.9.9"})
  code, err = _cli(config, capsys, "--out", str(out))
  assert code == 2 and err.count("\n") == 1, err
  assert "mjx_explorer" in err and "9.9.9" in err, err


def test_failed_start_writes_nothing(tmp_path, capsys):
  """A start the Panda cannot reach (a floor far above the arm): refused before any file."""
  text = (maze_lib.MAZE_DIR / "l_corner.toml").read_text() + "floor_z = 0.9\n"
  maze, config, out = _setup(tmp_path, robot="panda", maze_text=text)
  code, err = _cli(config, capsys)
  assert code == 2, err
  assert err.count("\n") == 1 and "Traceback" not in err and "reach" in err, err
  assert not out.exists()


def test_replay_after_editing_a_maze_file_is_refused(tmp_path, capsys):
  """A replay rebuilds its row's world from the maze file: an edited file would replay
  another maze under the old row."""
  maze, config, out = _setup(tmp_path)
  sweep.run(configs.load_sweep(config), out, max_chunks=0)
  (out / "results.csv").write_text("")
  maze.write_text(maze.read_text().replace("line = 0.18", "line = 0.19"))
  capsys.readouterr()
  code = cli.main(["run", "--replay", f"{out / 'results.csv'}:0", "--quiet"])
  err = capsys.readouterr().err
  assert code == 2 and err.count("\n") == 1, err
  assert str(maze) in err and "changed since the study in this folder started" in err, err


def test_manifest_from_before_input_hashes_resumes_with_a_note(tmp_path, capsys):
  maze, config, out = _setup(tmp_path)
  cfg = configs.load_sweep(config)
  sweep.run(cfg, out, max_chunks=0)
  man = json.loads((out / "sweep.json").read_text())
  del man["inputs"]
  (out / "sweep.json").write_text(json.dumps(man))
  capsys.readouterr()
  assert sweep.run(cfg, out, max_chunks=0).ran_chunks == ()
  assert "predates input hashes" in capsys.readouterr().err


def test_any_file_a_config_names_is_hashed_and_checked(tmp_path):
  """Not only mazes: a scene preset or any other file a config names by path."""
  from mjx_explorer.study import integrity
  scene = tmp_path / "scene.toml"
  scene.write_text("friction = 0.3\n")
  config = {"scene": str(scene), "world": {"mazes": ["maze1", "gen:5", "gen:*"]}, "x": "text"}
  old = integrity.inputs(config)
  assert set(old["files"]) == {str(scene), "maze1"}
  assert integrity.changed(old, integrity.inputs(config)) is None
  scene.write_text("friction = 0.4\n")
  assert integrity.changed(old, integrity.inputs(config)).startswith(f"inputs.files.{scene}:")
  scene.unlink()
  assert "the file is gone" in integrity.changed(old, integrity.inputs(config))


def test_calibration_resume_after_editing_its_maze_is_refused(tmp_path):
  from mjx_explorer import user_input
  from mjx_explorer.study import calibrate, calibrate_run
  maze, _, out = _setup(tmp_path)
  data = user_input.read_toml(Path(__file__).parents[1] / "examples" / "calibrate_cpu.toml")
  data.update(maze=str(maze), out=str(out))
  config = calibrate.parse(data, "cal.toml")
  calibrate_run._prepare(config, out)
  calibrate_run._prepare(config, out)  # unchanged: accepted
  maze.write_text(maze.read_text().replace("line = 0.20", "line = 0.21"))
  with pytest.raises(user_input.UserError, match="changed since the study in this folder"):
    calibrate_run._prepare(config, out)


def _row_of(config_path: Path, index: int) -> str:
  """A results.csv line for planned instance ``index`` of a config (metrics left empty)."""
  from mjx_explorer.study import results as results_lib
  planned = sweep.plan(configs.load_sweep(config_path))[index]
  cells = results_lib.instance_cells(planned)
  cells += [""] * (len(results_lib.columns()) - len(cells))
  return results_lib.csv_line(cells)


def test_replay_of_a_row_from_another_sweep_is_refused(tmp_path, capsys):
  """Issue 26 item 4: a results.csv copied beside another sweep's sweep.json replayed a
  world that row never ran in, exited 0 and wrote a replay. Now the row must be the one
  the manifest's config plans for its index."""
  from mjx_explorer.study import replay, results as results_lib
  maze, config, out = _setup(tmp_path)
  sweep.run(configs.load_sweep(config), out, max_chunks=0)
  other = tmp_path / "other.toml"
  other.write_text(config.read_text().replace("seed = 1", "seed = 2"))
  header = results_lib.csv_line(results_lib.columns())
  (out / "results.csv").write_text(header + _row_of(other, 0))
  capsys.readouterr()
  code = cli.main(["run", "--replay", f"{out / 'results.csv'}:0", "--quiet",
                   "--out", str(tmp_path / "replay")])
  err = capsys.readouterr().err
  assert code == 2 and err.count("\n") == 1 and "Traceback" not in err, err
  assert "belongs to another sweep" in err and "column lateral" in err, err
  assert not (tmp_path / "replay").exists()
  # the folder's own row passes the check (load_replay returns without running anything)
  (out / "results.csv").write_text(header + _row_of(config, 0))
  rep = replay.load_replay(f"{out / 'results.csv'}:0")
  assert rep.planned.instance.lateral == sweep.plan(configs.load_sweep(config))[0].instance.lateral


@pytest.mark.parametrize("argv", [["sweep", "{config}", "--out", ""],
                                  ["sweep", "{config}", "--out", "  "],
                                  ["sweep", "{config}", "--scene", ""],
                                  ["sweep", ""],
                                  ["run", "--maze", "l_corner", "--out", ""]])
def test_empty_paths_are_refused(tmp_path, capsys, monkeypatch, argv):
  """An empty --out silently became the default folder (issue 26 item 4)."""
  _, config, out = _setup(tmp_path)
  monkeypatch.chdir(tmp_path)
  before = sorted(p.name for p in tmp_path.iterdir())
  capsys.readouterr()
  code = cli.main([a.format(config=config) for a in argv])
  err = capsys.readouterr().err
  assert code == 2 and err.count("\n") == 1 and "an empty path" in err, err
  assert sorted(p.name for p in tmp_path.iterdir()) == before
