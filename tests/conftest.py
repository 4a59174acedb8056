"""Test setup: import mjx_explorer first so XLA's CPU flag is set before jax starts.

The suite runs on two pytest-xdist workers (README). Modules whose tests compile for minutes
are collected first, each module kept contiguous (so a module-scoped fixture is built once
per worker), so that the last tests dealt out are short ones and both workers finish
together. The order changes nothing a test checks: every test is independent.

XLA compiles CPU code for the host's instruction set, and the regression oracles are compared
as text, so the suite caps the instruction set at ``ORACLE_ISA`` (``--xla_cpu_max_isa``, set
here before jax starts, inherited by the xdist workers and every subprocess a test starts).
The cap is not the whole story: on an AVX-512 host (AMD EPYC, 2026-12-24) the same wheels
under the AVX2 cap gave other last bits in 25 of the 32 rows of the sweep oracle's first
chunk (outcomes unchanged), so the program also depends on the host CPU beyond the cap (its
model, which LLVM tunes for). The oracles are therefore compared as text only where the
cap in force and the host's own highest ISA are both ``ORACLE_ISA`` (``exact_oracle``), and
to stated tolerances everywhere else (tests/oracle_compare.py,
tests/data/regression/README.md). A cap already in ``XLA_FLAGS`` wins (that is how the suite
is checked under another ISA).
"""

import platform

from mjx_explorer import xla_flags  # importing the package also sets the fusion flag

ORACLE_ISA = "AVX2"
"""The instruction-set cap the regression oracles were made under, on a host whose own
highest ISA was AVX2 too (a 2-core AMD EPYC without AVX-512)."""


def exact_oracle() -> bool:
  """Whether this process can give the oracles' bits: the cap in force, the ISA XLA compiles
  for and the host's own highest ISA are all ``ORACLE_ISA`` (module docstring: the same cap
  on an AVX-512 host rounds otherwise)."""
  return (xla_flags.max_isa() == ORACLE_ISA and xla_flags.effective_isa() == ORACLE_ISA
          and xla_flags.host_isa() == ORACLE_ISA)

if platform.machine().lower() in ("x86_64", "amd64"):  # the cap names x86 vector units
  xla_flags.pin_isa(ORACLE_ISA)

import mjx_explorer  # noqa: E402,F401

HEAVY_FIRST = ("test_tune.py", "test_regression.py", "test_notebooks.py", "test_backend_c.py",
               "test_faults.py", "test_window.py",
               "test_relaxed.py", "test_rollout.py", "test_cli.py", "test_scene.py",
               "test_sweep.py", "test_sharding.py", "test_calibration_fields.py",
               "test_energy.py", "test_viz_paper.py", "test_xla_flag.py", "test_fields.py",
               "test_input_properties.py")
"""Test modules, costliest first (measured with --durations on 2 cores, 2026-12-16; the C backend,
fault, field and property modules of 2026-12-18 placed by their measured module times)."""


def pytest_collection_modifyitems(config, items):
  rank = {name: i for i, name in enumerate(HEAVY_FIRST)}
  items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: files stay whole
