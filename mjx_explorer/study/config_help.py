"""The ``--help`` epilogs of ``sweep``, ``tune`` and ``calibrate``: every field of the config
with its kind, default and unit (``user_input.describe`` of the schema), and the examples to start
from; built only when help is shown."""

from __future__ import annotations

from pathlib import Path

from mjx_explorer import user_input
from mjx_explorer import params as params_lib
from mjx_explorer.study import configs

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def epilog(command: str) -> str:
  """The epilog of ``command`` ("sweep", "tune" or "calibrate"): its config's fields with
  their defaults, and the examples to start from."""
  if command == "calibrate":
    from mjx_explorer.study import calibrate
    return ("Start from examples/calibrate_cpu.toml (docs/CALIBRATION.md). Fields of the "
            "config (TOML), with their defaults:\n  " + "\n  ".join(
                user_input.describe(calibrate.SCHEMA)))
  schema = {"sweep": configs.SWEEP, "tune": configs.TUNE}[command]
  examples = sorted(p.name for p in EXAMPLES.glob(
      "*.toml") if ("tune" in p.name) == (command == "tune") and "calibrate" not in p.name)
  params = ", ".join(params_lib.FIELDS)
  return ("Start from a file in examples/ (" + ", ".join(examples) + "; each says what it "
          "runs and how long). Fields of the config (TOML), with their defaults:\n  "
          + "\n  ".join(user_input.describe(schema))
          + f"\nParams fields of [params], [grid], [random]"
          + (", [tune]" if command == "tune" else "") + f": {params} (and profile = "
          + " | ".join(params_lib.PROFILES) + ").")
