"""The video driver (viz/video.py; scripts/make_video.py is its entry point). Its parts:
render.record and render.frames are tests/test_viz_paper.py's."""

import pytest

import one_line
from mjx_explorer.viz import video


def test_the_requested_gl_wins_else_the_environment(monkeypatch):
  monkeypatch.setenv("MUJOCO_GL", "glfw")
  monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)
  video.choose_gl("osmesa")
  import os
  assert os.environ["MUJOCO_GL"] == "osmesa" and os.environ["PYOPENGL_PLATFORM"] == "osmesa"
  monkeypatch.setenv("MUJOCO_GL", "egl")
  video.choose_gl(None)
  assert os.environ["MUJOCO_GL"] == "egl"


@pytest.mark.parametrize("argv, flag", [
    (["--fps", "x"], "--fps"),
    (["--robot", "arm"], "--robot"),
    (["--gl", "vulkan"], "--gl"),
    (["--maze", "no_such_maze", "--robot", "peg"], "no_such_maze"),
])
def test_bad_input_is_one_line_naming_it(argv, flag, capsys, tmp_path, monkeypatch):
  monkeypatch.setenv("MUJOCO_GL", "osmesa")  # choose_gl writes the process's environment
  monkeypatch.setenv("PYOPENGL_PLATFORM", "osmesa")
  assert one_line.exit_code(video.main, [*argv, "--out", str(tmp_path / "v.gif")]) == 2
  lines = [l for l in capsys.readouterr().err.strip().splitlines() if "error" in l]
  assert len(lines) == 1 and flag in lines[0], lines
  assert not (tmp_path / "v.gif").exists()


@pytest.mark.slow
def test_a_short_video_is_written(tmp_path):
  """The entry point in its own process (mujoco picks its GL at import): about 30 s on the
  shared 2-core CPU; its parts are test_viz_paper's render tests."""
  import os
  import subprocess
  import sys
  from pathlib import Path
  out = tmp_path / "v.gif"
  script = Path(__file__).resolve().parents[1] / "scripts" / "make_video.py"
  env = {**os.environ, "MUJOCO_GL": "osmesa", "PYOPENGL_PLATFORM": "osmesa"}
  run = subprocess.run([sys.executable, str(script), "--robot", "peg", "--duration", "0.5",
                        "--width", "64", "--height", "48", "--out", str(out)],
                       env=env, capture_output=True, text=True, check=True)
  assert out.exists() != ("skipped" in run.stderr), run.stderr
