"""What a sweep's rows depend on beyond its config text: input files and versions.

The manifest (``results.manifest``) hashes the normalised config, but a config names its
mazes by name or path: the walls come from files that may change between a kill and a
resume. ``inputs`` records the sha256 of the content of every file the config names (each
maze file, a shipped maze's ``mazes/<name>.toml``, and any other string of the config that
names an existing file, such as a scene file) and the versions of the package, MuJoCo and
JAX; ``changed`` names the first difference, so that a resume (or a replay) that would mix
rows of two mazes or two versions is refused. Generated mazes (``gen:<seed>``) are code:
the package version covers them.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any, Iterator, Mapping

from mjx_explorer.world import maze as maze_lib


def sha256_file(path: str | Path) -> str:
  return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def versions() -> dict[str, str]:
  """The versions whose change changes the floats: this package, MuJoCo (MJX), JAX."""
  import jax
  import mujoco

  import mjx_explorer
  return {"mjx_explorer": mjx_explorer.__version__, "mujoco": mujoco.__version__,
          "jax": jax.__version__}


def _strings(value: Any) -> Iterator[str]:
  if isinstance(value, str):
    yield value
  elif isinstance(value, Mapping):
    for v in value.values():
      yield from _strings(v)
  elif isinstance(value, (list, tuple)):
    for v in value:
      yield from _strings(v)


def input_file(spec: str) -> Path | None:
  """The file a config string names: a shipped maze's file, an existing path, or None."""
  if spec.startswith("gen:"):
    return None
  if spec in maze_lib.shipped_names():
    return maze_lib.MAZE_DIR / f"{spec}.toml"
  path = Path(spec)
  return path if path.is_file() else None


def file_hashes(config_dict: Mapping) -> dict[str, str]:
  """spec -> sha256 of every file named by a string of the normalised config."""
  out = {}
  for s in _strings(config_dict):
    path = input_file(s)
    if path is not None:
      out[s] = sha256_file(path)
  return dict(sorted(out.items()))


def inputs(config_dict: Mapping) -> dict:
  """The manifest's ``inputs``: ``{"files": {spec: sha256}, "versions": {...}}``."""
  return {"files": file_hashes(config_dict), "versions": versions()}


def changed(old: Mapping, new: Mapping) -> str | None:
  """What differs between a manifest's recorded ``inputs`` and today's, as
  ``<field>: <what>``, or None."""
  old_files, new_files = old.get("files", {}), new["files"]
  for spec in sorted(set(old_files) | set(new_files)):
    if spec not in new_files:
      path = input_file(spec)
      return (f"inputs.files.{spec}: the file is gone (it was hashed when the study started)"
              if path is None else f"inputs.files.{spec}: not hashed when the study started")
    if old_files.get(spec) != new_files[spec]:
      was = str(old_files.get(spec))[:12]
      return (f"inputs.files.{spec}: {input_file(spec)} changed since the study in this "
              f"folder started (sha256 {was} != {new_files[spec][:12]})")
  for name, v in new["versions"].items():
    if name in old.get("versions", {}) and old["versions"][name] != v:
      return (f"inputs.versions.{name}: the study started with {name} "
              f"{old['versions'][name]}, this is {v}")
  return None
