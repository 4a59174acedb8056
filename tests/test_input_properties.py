"""Property-based tests of every subcommand's inputs (issue 26 item 2), with ``hypothesis``.

Strategies generate valid sweep, tune, calibrate and scene configs, maze files and ``run``
flags, then mutate one field (a wrong type, an out-of-range number: inf, nan, huge,
negative, zero; an unknown key, an empty string, a table where a value belongs or the
reverse, a list of the wrong length, a missing key). The property, through ``cli.main``:

  accepted (it reaches the compute, which is stubbed to raise ``Accepted``: parse,
  validate and plan run, nothing compiles), or exit 2 with exactly one stderr line naming a
  field (or flag) that exists in the input, no traceback, and the folder byte-identical.

A mutation of a field's type or shape must be blamed on that field itself. Every input runs
under a 20 s alarm, so that unbounded work before the compute fails as a ``TimeoutError``.
Each failure hypothesis found is fixed and kept below as an ``@example``.

Profiles: ``ci`` (the default: derandomized, a fixed number of examples per test, about
30 s for the module on the 2-core CPU) and ``long`` (``HYPOTHESIS_PROFILE=long``: random,
20x the examples).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import signal
import tempfile
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, example, given, settings, strategies as st

from mjx_explorer import cli
from mjx_explorer.world import maze as maze_lib

settings.register_profile("ci", derandomize=True, max_examples=30, deadline=None,
                          database=None, print_blob=True,
                          suppress_health_check=[HealthCheck.too_slow,
                                                 HealthCheck.data_too_large])
settings.register_profile("long", max_examples=600, deadline=None,
                          suppress_health_check=[HealthCheck.too_slow,
                                                 HealthCheck.data_too_large])
PROFILE = settings.get_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

ALARM_S = 60.0
"""Seconds one input may take before the compute (parse, validate, plan: well under a second
each; 60 s leaves room for a loaded machine, 20 s gave false alarms at load 9 on 2 cores)."""

# ------------------------------------------------------------------------------ TOML text


def _key(k: str) -> str:
  return k if re.fullmatch(r"[A-Za-z0-9_-]+", k) else json.dumps(k)


def _value(v: Any) -> str:
  if isinstance(v, bool):
    return "true" if v else "false"
  if isinstance(v, int):
    return str(v)
  if isinstance(v, float):
    return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf") if math.isinf(v) else repr(v)
  if isinstance(v, str):
    return json.dumps(v, ensure_ascii=False)
  if isinstance(v, list):
    return "[" + ", ".join(_value(x) for x in v) + "]"
  if isinstance(v, dict):
    return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
  raise TypeError(v)


def dumps(data: dict) -> str:
  """TOML text of a dict: scalars first, then one ``[table]`` per top-level table."""
  lines = [f"{_key(k)} = {_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
  for k, v in data.items():
    if isinstance(v, dict):
      lines += ["", f"[{_key(k)}]"] + [f"{_key(a)} = {_value(b)}" for a, b in v.items()]
  return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------ mutations

BAD_NUMBERS = [math.inf, -math.inf, math.nan, 1e300, -1e300, 1e9, -1.0, 0.0, -1, 0, 10**18,
               -(10**18), 2**63 - 1]
WRONG_TYPES = ["", "x", "1.0", True, [], [1.0], [1.0, 2.0, 3.0], ["a", "b"], {}, {"a": 1.0},
               1.5, 7]
UNKNOWN = st.sampled_from(["bogus", "instance", "Duration", "k_maxx", "frictions"])


def paths(data: Any, prefix: str = "") -> list[str]:
  """Every field path of a parsed config: ``a``, ``a.b``, ``a.b[0]``, ``segments[1].line``."""
  out = []
  if isinstance(data, dict):
    for k, v in data.items():
      out.append(prefix + k)
      out += paths(v, prefix + k + ".")
  elif isinstance(data, list):
    base = prefix.rstrip(".")
    for j, v in enumerate(data):
      out.append(f"{base}[{j}]")
      out += paths(v, f"{base}[{j}].")
  return out


def _at(data: Any, steps: tuple) -> Any:
  for k in steps:
    data = data[k]
  return data


def _get_parent(data: Any, path: list) -> Any:
  return _at(data, tuple(path[:-1]))


def _steps(data: Any, prefix: tuple = ()) -> list[tuple]:
  """Every (key or index) path of ``data``, as tuples."""
  out = []
  items = data.items() if isinstance(data, dict) else enumerate(data) if isinstance(
      data, list) else ()
  for k, v in items:
    out.append(prefix + (k,))
    out += _steps(v, prefix + (k,))
  return out


def dotted(steps: tuple) -> str:
  text = ""
  for s in steps:
    text += f"[{s}]" if isinstance(s, int) else ("." if text else "") + s
  return text


@st.composite
def mutated(draw, valid: st.SearchStrategy) -> tuple[dict, str | None, str]:
  """(data, the mutated field's path or None, the kind of mutation) of a valid config with
  at most one field changed."""
  data = json.loads(json.dumps(draw(valid)))  # a deep copy, plain types
  kind = draw(st.sampled_from(["none", "number", "type", "type", "number", "unknown", "delete",
                               "empty"]))
  if kind == "none":
    return data, None, kind
  steps = _steps(data)
  if kind == "unknown":
    tables = [()] + [s for s in steps if isinstance(_at(data, s), dict)]
    where = draw(st.sampled_from(tables))
    table = _at(data, where)
    name = draw(UNKNOWN)
    if name in table:
      return data, None, "none"
    table[name] = draw(st.sampled_from([1.0, "x", [1.0, 2.0]]))
    return data, dotted(where + (name,)), kind
  if not steps:
    return data, None, "none"
  where = draw(st.sampled_from(steps))
  parent = _get_parent(data, list(where))
  if kind == "delete":
    if isinstance(parent, list):
      parent.pop(where[-1])
    else:
      del parent[where[-1]]
    return data, dotted(where), kind  # the message may name the missing field
  old = parent[where[-1]]
  if kind == "number":
    parent[where[-1]] = draw(st.sampled_from(BAD_NUMBERS))
  elif kind == "empty":
    parent[where[-1]] = ""
    if isinstance(old, str):
      kind = "value"  # an empty string for a string: it may be valid (a description)
  else:
    parent[where[-1]] = new = draw(st.sampled_from(WRONG_TYPES))
    if _kind(old) == _kind(new):
      kind = "value"  # another value of the same type: it may be valid
  return data, dotted(where), kind


def _kind(v: Any) -> str:
  return "number" if isinstance(v, (int, float)) and not isinstance(v, bool) else type(v).__name__


# ------------------------------------------------------------------------------ the property


class Accepted(Exception):
  """Raised where the simulation would start: the input was accepted."""


def _accept(*args, **kwargs):
  raise Accepted()


def _alarm(signum, frame):
  raise TimeoutError(f"an input took more than {ALARM_S:g} s before the compute")


def _listing(folder: Path) -> dict[str, bytes]:
  return {str(p.relative_to(folder)): p.read_bytes() if p.is_file() else b"<dir>"
          for p in sorted(folder.rglob("*"))}


FILE_FIELDS = ("syntax", "file")
"""Fields of a whole file: its TOML syntax, its bytes."""


def _named(message: str, files: dict[str, Any], argv: list[str],
           deleted: tuple[str, str] | None = None) -> list[tuple[str, str]]:
  """The (file, field) pairs (file "" for a flag) the one-line message names, outermost
  first (``s.toml: world.mazes[0]: m.toml: name: ...``); asserts that the first exists in
  the input (a ``missing`` one in its schema)."""
  m = re.match(r"mjx-explorer(?: \w+)?: error: (.*)$", message)
  assert m, message
  rest, chain = m.group(1), []
  while True:
    name = next((n for n in sorted(files, key=len, reverse=True)
                 if rest.startswith(n + ": ")), None)
    if name is None:
      break
    field, _, rest = rest[len(name) + 2:].partition(": ")
    chain.append((name, field))
  if chain:
    name, field = chain[0]
    known = set(paths(files[name])) | set(FILE_FIELDS)
    if deleted is not None and name == deleted[0]:  # a deleted key is still the schema's
      known.add(deleted[1])
    assert (field in known or re.sub(r"\[\d+\]$", "", field) in known
            or (len(chain) == 1 and rest.startswith("missing"))), (
        f"{message!r} names {field!r}, not a field of {name}")
    return chain
  flag = re.match(r"(?:argument )?(--[a-z-]+|config)\b", rest)
  assert flag, f"{message!r} names no file or flag of the input"
  if flag.group(1) != "config":
    assert flag.group(1) in argv, f"{message!r} names {flag.group(1)}, not given"
  return [("", flag.group(1))]


def _related(field: str, path: str) -> bool:
  """``field`` is ``path``, a table or list holding it, or an element of it."""
  return (field == path or path.startswith((field + ".", field + "["))
          or field.startswith((path + ".", path + "[")))


def check(files: dict[str, Any], argv: list[str], mutation: tuple[str, str | None, str] | None
          = None, ok_exit: int | None = None) -> str:
  """Runs ``mjx-explorer argv`` over ``files`` (name -> dict (as TOML) or text) in a fresh
  folder, with the compute stubbed; checks the property. Returns "accepted" or the field."""
  from mjx_explorer.loop import runner
  from mjx_explorer.study import tune
  with tempfile.TemporaryDirectory() as tmp, pytest.MonkeyPatch.context() as mp:
    root = Path(tmp)
    mp.chdir(root)
    mp.setattr(runner.Runner, "run", _accept)
    mp.setattr(tune, "run", _accept)
    parsed = {}
    for name, content in files.items():
      text = dumps(content) if isinstance(content, dict) else content
      (root / name).write_text(text.replace("{dir}", tmp), encoding="utf-8")
      parsed[str(root / name)] = content if isinstance(content, dict) else {}
    argv = [a.replace("{dir}", tmp) for a in argv]
    before = _listing(root)
    err, out = io.StringIO(), io.StringIO()
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.setitimer(signal.ITIMER_REAL, ALARM_S)
    try:
      with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        try:
          code = cli.main(argv)
        except SystemExit as e:  # argparse
          code = e.code
        except Accepted:
          return "accepted"
    finally:
      signal.setitimer(signal.ITIMER_REAL, 0)
      signal.signal(signal.SIGALRM, old)
    text = err.getvalue()
    if ok_exit is not None and code == ok_exit:
      return "accepted"
    assert code == 2, (code, text)
    assert text.count("\n") == 1 and text.endswith("\n"), text
    assert "Traceback" not in text, text
    deleted = (str(root / mutation[0]), mutation[1]) if mutation and mutation[2] == "delete" \
        else None
    chain = _named(text.rstrip("\n"), parsed, argv, deleted)
    assert _listing(root) == before, f"{text!r}: the folder changed"
    if mutation is not None and mutation[1] is not None and mutation[2] in ("type", "empty",
                                                                            "unknown"):
      # a wrong type or shape is blamed on that field (or the list or table holding it)
      file, path, _ = mutation
      assert any(n == str(root / file) and _related(f, path) for n, f in chain), (
          f"{text!r}: mutated {file}: {path}")
    named = chain[0][1]
    return named


# ------------------------------------------------------------------------------ strategies

SHIPPED = ["l_corner", "maze1", "maze2"]
_range = lambda lo, hi: st.tuples(st.floats(lo, hi), st.floats(lo, hi)).map(
    lambda t: [min(t), max(t)])
_sym = lambda hi: st.floats(0.0, hi).map(lambda a: [-a, a])


@st.composite
def sweep_configs(draw) -> dict:
  n = draw(st.integers(1, 6))
  d: dict[str, Any] = {"instances": n}
  if draw(st.booleans()):
    d["chunk"] = draw(st.integers(1, n))
  d["robot"] = draw(st.sampled_from(["peg", "peg", "peg", "panda"]))
  d["duration"] = draw(st.floats(0.1, 5.0))
  d["out"] = "out"
  if draw(st.booleans()):
    d["seed"] = draw(st.integers(0, 2**31))
  if draw(st.booleans()):
    d["name"] = draw(st.sampled_from(["s", "my sweep", "x-1"]))
  d["planner"] = draw(st.sampled_from(["paper", "robust", "switch"]))
  params: dict[str, Any] = {}
  if draw(st.booleans()):
    params["profile"] = draw(st.sampled_from(["self-tuning", "high", "low"]))
  if draw(st.booleans()):
    params["noise_std"] = draw(st.floats(0.0, 0.2))
  d["params"] = params
  grid: dict[str, Any] = {}
  if "profile" not in params and draw(st.booleans()):
    grid["profile"] = draw(st.lists(st.sampled_from(["high", "low", "self-tuning"]),
                                    min_size=1, max_size=3, unique=True))
  if draw(st.booleans()):
    grid["f_low"] = draw(st.lists(st.sampled_from([3.0, 4.0, 5.0]), min_size=1, max_size=2,
                                  unique=True))
  world: dict[str, Any] = {
      "mazes": draw(st.lists(st.sampled_from(SHIPPED + ["gen:*", "gen:3"]), min_size=1,
                             max_size=2, unique=True)),
      "lateral": draw(_sym(0.004)), "heading": draw(_sym(6.0))}
  if draw(st.booleans()):
    world["friction"] = draw(_range(0.2, 0.8))
  if draw(st.booleans()):
    world["solref_timeconst"] = draw(_range(0.01, 0.03))
  if draw(st.booleans()):
    world["floor_gap"] = draw(_range(-0.004, 0.002))
  if draw(st.booleans()) and "friction" not in world:
    grid["friction"] = [0.3, 0.5]
  d["grid"] = grid
  if draw(st.booleans()):
    d["random"] = {"k_max": draw(_range(600.0, 1200.0))}
  d["world"] = world
  if draw(st.booleans()):
    d["window_every"] = draw(st.integers(1, 40))
  return d


@st.composite
def scene_presets(draw) -> dict:
  d: dict[str, Any] = {}
  if draw(st.booleans()):
    d["name"] = draw(st.sampled_from(["s", "calibrated"]))
  if draw(st.booleans()):
    d["description"] = "a scene"
  d["world"] = {}
  if draw(st.booleans()):
    d["world"]["friction"] = draw(st.floats(0.2, 0.8))
  if draw(st.booleans()):
    d["world"]["solref_dampratio"] = draw(st.floats(0.5, 1.5))
  d["params"] = {}
  if draw(st.booleans()):
    d["params"]["noise_std"] = draw(st.floats(0.0, 0.2))
  if draw(st.booleans()):
    d["params"]["filter_hz"] = draw(st.floats(20.0, 100.0))
  if draw(st.booleans()):
    d["fit"] = {"distance": 0.5}
  return d


@st.composite
def tune_configs(draw) -> dict:
  d: dict[str, Any] = {"robot": draw(st.sampled_from(["peg", "peg", "panda"])),
                       "duration": draw(st.sampled_from([0.5, 1.0, 2.0])),
                       "iterations": draw(st.integers(1, 3)), "out": "out",
                       "estimator": draw(st.sampled_from(["grad", "es"]))}
  tune = {"k_max": [300.0, 1500.0]}
  if draw(st.booleans()):
    tune["f_low"] = [2.0, 8.0]
  d["tune"] = tune
  if draw(st.booleans()):
    d["objective"] = {"w_ct": draw(st.floats(0.0, 20.0)), "penalty": 20.0}
  if draw(st.booleans()):
    d["optimizer"] = {"name": draw(st.sampled_from(["adam", "sgd"])),
                      "lr": draw(st.floats(0.01, 0.2))}
  if draw(st.booleans()):
    d["es"] = {"population": draw(st.integers(1, 4)), "sigma": 0.05}
  train: dict[str, Any] = {}
  if draw(st.booleans()):
    train["mazes"] = ["l_corner"]
  if not train or draw(st.booleans()):
    train["n_generated"] = draw(st.integers(1, 2))
    if draw(st.booleans()):
      train["generator"] = {"n_segments": [2, 3], "line_length": [
          draw(st.floats(0.03, 0.08)), draw(st.floats(0.08, 0.12))]}
  if draw(st.booleans()):
    train["lateral"] = draw(_sym(0.004))
    train["heading"] = draw(_sym(5.0))
  d["train"] = train
  d["heldout"] = {"mazes": ["maze1"], "starts": draw(st.integers(1, 2))}
  if draw(st.booleans()):
    d["world"] = {"friction": draw(st.floats(0.2, 0.8))}
  return d


@st.composite
def calibrate_configs(draw) -> dict:
  d: dict[str, Any] = {"robot": draw(st.sampled_from(["peg", "peg", "panda"])),
                       "duration": draw(st.sampled_from([1.0, 2.0])),
                       "maze": draw(st.sampled_from(["l_corner", "maze1"])),
                       "starts": draw(st.integers(1, 2)), "candidates": draw(st.integers(1, 3)),
                       "rounds": draw(st.integers(1, 2)), "batch": draw(st.integers(1, 2)),
                       "out": "out"}
  if draw(st.booleans()):
    d["lateral"] = draw(_sym(0.004))
  if draw(st.booleans()):
    d["scene_out"] = "fitted.toml"
  factors = {"friction": draw(_range(0.2, 0.8).filter(lambda r: r[0] < r[1]))}
  if draw(st.booleans()):
    factors["solref_timeconst"] = [0.01, 0.03]
  if draw(st.booleans()):
    factors["noise_std"] = [0.0, 0.1]
  d["factors"] = factors
  if draw(st.booleans()):
    d["weights"] = {"complete": 1.0, "ct": draw(st.floats(0.0, 1.0))}
  return d


@st.composite
def maze_files(draw) -> dict:
  w = draw(st.floats(0.035, 0.06))
  t = draw(st.floats(0.004, 0.015))
  first = {"line": draw(st.floats(0.05, 0.2))}
  turn = draw(st.sampled_from([90.0, -90.0, 45.0]))
  middle = draw(st.sampled_from([{"corner": turn}, {"arc": 0.08, "turn": turn}]))
  d: dict[str, Any] = {"name": "m", "channel_width": w, "wall_thickness": t,
                       "wall_height": draw(st.floats(0.02, 0.05)),
                       "origin": [0.5, -0.1], "heading": draw(st.floats(-10.0, 10.0)),
                       "segments": [first, middle, {"line": draw(st.floats(0.05, 0.15))}]}
  if draw(st.booleans()):
    d["arc_step"] = draw(st.floats(5.0, 30.0))
  if draw(st.booleans()):
    d["description"] = "a maze"
  if draw(st.booleans()):
    d["clutter"] = [{"at": 0.03, "offset": 0.0, "radius": 0.004}]
  return d


# ------------------------------------------------------------------------------ the tests
# The @examples are the failures hypothesis found (each fixed in the code).

_SWEEP = {"instances": 4, "robot": "peg", "duration": 1.0, "out": "out",
          "world": {"mazes": ["l_corner"]}}
_TUNE = {"robot": "peg", "duration": 1.0, "iterations": 1, "out": "out", "estimator": "es",
         "tune": {"k_max": [300.0, 1500.0]}, "train": {"n_generated": 1},
         "heldout": {"mazes": ["maze1"]}}
_CAL = {"robot": "peg", "duration": 1.0, "maze": "l_corner", "starts": 1, "candidates": 1,
        "rounds": 1, "batch": 1, "out": "out", "factors": {"friction": [0.25, 0.5]}}
_MAZE = {"name": "m", "channel_width": 0.045, "wall_thickness": 0.01, "wall_height": 0.04,
         "origin": [0.5, -0.1], "heading": 0.0,
         "segments": [{"line": 0.125}, {"corner": 90.0}, {"line": 0.125}]}


@PROFILE
@given(mutated(sweep_configs()), st.booleans())
@example(({**_SWEEP, "chunk": 10**18}, "chunk", "number"), True)  # padded 10^18 lanes: MemoryError
@example(({**_SWEEP, "grid": {"profile": [[]]}}, "grid.profile[0]", "type"), True)  # TypeError
def test_sweep_configs(case, quiet):
  data, path, kind = case
  check({"s.toml": data}, ["sweep", "{dir}/s.toml"] + ["--quiet"] * quiet,
        ("s.toml", path, kind))


@PROFILE
@given(mutated(tune_configs()))
@example(({**_TUNE, "es": {"population": 10**18}}, "es.population", "number"))
def test_tune_configs(case):
  data, path, kind = case
  check({"t.toml": data}, ["tune", "{dir}/t.toml", "--quiet"], ("t.toml", path, kind))


@PROFILE
@given(mutated(calibrate_configs()))
# a traceback (numpy's MemoryError, 'array is too big') or minutes of work after calibrate.json
@example(({**_CAL, "candidates": 10**18}, "candidates", "number"))
@example(({**_CAL, "candidates": 2**63 - 1}, "candidates", "number"))
@example(({**_CAL, "starts": 10**18}, "starts", "number"))
@example(({**_CAL, "batch": 10**18}, "batch", "number"))
def test_calibrate_configs(case):
  data, path, kind = case
  check({"c.toml": data}, ["calibrate", "{dir}/c.toml", "--quiet"], ("c.toml", path, kind))


@PROFILE
@given(mutated(scene_presets()), st.sampled_from(["run", "sweep", "tune", "calibrate"]))
# blamed the config's (absent) scene key, not the --scene file
@example(({"world": math.inf, "params": {}}, "world", "type"), "calibrate")
# 1e300 passed the scene, became inf in float32 and was blamed on the config's params.noise_std
@example(({"world": {}, "params": {"noise_std": 1e300}}, "params.noise_std", "type"), "sweep")
def test_scene_presets(case, command):
  """A scene preset through every command's --scene (and a calibration's scene key)."""
  data, path, kind = case
  files = {"scene.toml": data}
  if command == "run":
    argv = ["run", "--robot", "peg", "--maze", "l_corner", "--scene", "{dir}/scene.toml",
            "--out", "out"]
  else:
    config = {"sweep": {"instances": 2, "robot": "peg", "duration": 1.0, "out": "out",
                        "world": {"mazes": ["l_corner"]}},
              "tune": {"duration": 1.0, "iterations": 1, "out": "out",
                       "tune": {"k_max": [300.0, 1500.0]}, "train": {"mazes": ["l_corner"]},
                       "heldout": {"mazes": ["maze1"]}},
              "calibrate": {"duration": 1.0, "maze": "l_corner", "starts": 1,
                            "candidates": 1, "out": "out",
                            "factors": {"solref_timeconst": [0.01, 0.03]}}}[command]
    files["c.toml"] = config
    argv = [command, "{dir}/c.toml", "--quiet", "--scene", "{dir}/scene.toml"]
  check(files, argv, ("scene.toml", path, kind))


@PROFILE
@given(mutated(maze_files()), st.sampled_from(["validate", "run", "sweep"]))
# a 1.5 m channel (no upper bound) was blamed on segments: "path intersects itself"
@example(({**_MAZE, "channel_width": 1.5}, "channel_width", "type"), "validate")
# no upper bounds: 10 (mm?) thick walls were "path intersects itself" or an arc's radius,
# 1e300 m tall walls and a 1e300 deg heading (3 walls of garbage) ran
@example(({**_MAZE, "wall_thickness": 10.0, "segments": [{"line": 0.1}, {"arc": 0.08, "turn": 45.0},
                                                          {"line": 0.1}]}, "wall_thickness", "type"),
         "validate")
@example(({**_MAZE, "wall_height": 1e300}, "wall_height", "type"), "run")
@example(({**_MAZE, "heading": 1e300}, "heading", "type"), "sweep")
def test_maze_files(case, command):
  data, path, kind = case
  files = {"m.toml": data}
  if command == "validate":
    argv = ["validate", "{dir}/m.toml"]
  elif command == "run":
    argv = ["run", "--robot", "peg", "--maze", "{dir}/m.toml", "--out", "out"]
  else:
    files["s.toml"] = {"instances": 2, "robot": "peg", "duration": 1.0, "out": "out",
                       "world": {"mazes": ["{dir}/m.toml"], "lateral": [-0.002, 0.002]}}
    argv = ["sweep", "{dir}/s.toml", "--quiet"]
  # validate's exit 0 (an ok line on stdout) is its acceptance
  assert check(files, argv, ("m.toml", path, kind), ok_exit=0 if command == "validate" else None)


VALID_FLAGS = {
    "--duration": ["1.0", "2.5"], "--batch": ["1", "2", "3"], "--seed": ["0", "7"],
    "--noise": ["0.0", "0.1"], "--friction": ["0.3", "0.6"],
    "--solref-timeconst": ["0.01"], "--floor-gap": ["-0.003", "0.002"],
    "--channel-width": ["0.045"], "--profile": ["high", "low", "self-tuning", "all"],
    "--planner": ["paper", "robust"], "--window-every": ["10"],
    "--set": ["k_max=900", "f_low=4", "noise_std=0.02"], "--maze": SHIPPED + ["gen:5"]}
BAD_VALUES = ["-1", "0", "inf", "-inf", "nan", "1e300", "1e9", "", "x", "1.5", "10000000000"]


@st.composite
def run_flags(draw) -> tuple[list[str], str | None]:
  argv = ["run", "--robot", draw(st.sampled_from(["peg", "peg", "panda"])), "--out", "out"]
  flags = draw(st.lists(st.sampled_from(sorted(VALID_FLAGS)), max_size=4, unique=True))
  bad = draw(st.sampled_from([None] + flags)) if flags else None
  for flag in flags:
    if flag == bad:
      value = draw(st.sampled_from(BAD_VALUES))
      if flag == "--set":
        value = draw(st.sampled_from(["k_max", "f_low", "bogus"])) + "=" + value
    else:
      value = draw(st.sampled_from(VALID_FLAGS[flag]))
    argv += [flag, value]
  return argv, bad


@PROFILE
@given(run_flags())
@example((["run", "--robot", "peg", "--out", "out", "--maze", "-1"], "--maze"))  # "-1: name: ..."
# "--profile self-tuning: k_min: 300 > k_max 1.5": blamed the profile, not --set k_max
@example((["run", "--robot", "peg", "--out", "out", "--profile", "self-tuning", "--set",
           "k_max=1.5"], "--set"))
def test_run_flags(case):
  argv, bad = case
  named = check({}, argv)
  if bad is not None and named != "accepted":
    assert named in (bad, "argument " + bad) or named.startswith(bad), (argv, named)


def test_a_generator_line_length_below_the_first_line_is_named():
  """Found by test_faults' first config: numpy's "high - low < 0", blamed on the generator."""
  data = {**_TUNE, "train": {"n_generated": 1, "generator": {"line_length": [0.03, 0.05]}}}
  assert check({"t.toml": data}, ["tune", "{dir}/t.toml", "--quiet"]) == \
      "train.generator.line_length"
