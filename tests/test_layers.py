"""The import direction of the package's folders (README "Layout"), checked on the source.

Every module's ``mjx_explorer`` imports, top-level and inside functions, read with ``ast``:
a folder imports only the layers below it, so the data path reads one way
(maze file -> world -> control and planning -> loop -> studies -> figures -> cli).
"""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "mjx_explorer"

CORE = ("__init__", "xla_flags", "warp_quiet", "compat", "pytree", "params", "safe_math",
        "progress")
"""Ground floor: modules directly in the package that import no other layer."""

ALLOWED = {
    "core": {"core"},
    "world": {"core", "world"},
    "control": {"core", "world", "control"},
    "planning": {"core", "planning"},
    "loop": {"core", "world", "control", "planning", "loop"},
    "config": {"core", "world", "planning", "config"},
    "study": {"core", "world", "control", "planning", "loop", "config", "study"},
    "viz": {"core", "world", "control", "planning", "loop", "config", "study", "viz"},
    "cli": {"core", "world", "control", "planning", "loop", "config", "study", "viz", "cli"},
}
"""Layer -> the layers its modules may import."""

PENDING: set[tuple[str, str]] = set()
"""Known arrows back up, (module or layer, layer it imports), each until a step removes it
(the last, planning -> control for ``safe_norm``, went when the planners imported
``linalg``, now ``safe_math``). Delete an entry once its arrow is gone."""


def layer(module: str) -> str:
  """The layer of a dotted module path below ``mjx_explorer`` (``"world.scene"`` -> world)."""
  head = module.split(".")[0]
  if head == "user_input":  # user errors and the config schema engine (was config.py)
    return "config"
  if head == "cli":
    return head
  if head == "run_flags":  # the flags of cli's run command: part of the cli layer
    return "cli"
  return "core" if head in CORE or head == "" else head


def imports(path: Path) -> set[str]:
  """Dotted ``mjx_explorer`` submodules that ``path`` imports (``""`` for the package)."""
  out = set()
  for node in ast.walk(ast.parse(path.read_text())):
    if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
      if node.module == "mjx_explorer":
        out |= {a.name for a in node.names}
      elif node.module.startswith("mjx_explorer."):
        out.add(node.module[len("mjx_explorer."):])
    elif isinstance(node, ast.Import):
      out |= {a.name[len("mjx_explorer."):] if a.name != "mjx_explorer" else ""
              for a in node.names if a.name.split(".")[0] == "mjx_explorer"}
  return out


MODULES = sorted(p for p in PACKAGE.rglob("*.py"))


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PACKAGE)))
def test_imports_run_down_the_layers(path):
  rel = path.relative_to(PACKAGE)
  own = layer(".".join(rel.with_suffix("").parts))
  bad = sorted(m for m in imports(path) if layer(m) not in ALLOWED[own]
               and not {(rel.as_posix(), layer(m)), (own, layer(m))} & PENDING)
  assert not bad, f"{rel} ({own}) imports {bad}: only {sorted(ALLOWED[own])} may be imported"


def test_every_folder_is_a_layer():
  folders = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
  assert folders <= set(ALLOWED), folders - set(ALLOWED)
  loose = {p.stem for p in PACKAGE.glob("*.py")} - set(CORE) - {"user_input", "cli", "run_flags"}
  assert not loose, f"modules outside every layer: {sorted(loose)}"

