"""Makes the CPU backend of XLA usable for MJX before jax creates it.

jax >= 0.10 on CPU compiles MJX's kinematic chains through XLA's fusion emitters,
which slows a 7-link arm about 1000x (docs/FACTS.md). The flag
``--xla_cpu_use_fusion_emitters=false`` removes that. XLA reads ``XLA_FLAGS`` once,
when jax creates its CPU backend, so the flag is appended here, at import of
``mjx_explorer``, before anything touches jax. GPU runs are left alone: when a CUDA
plugin is installed and ``JAX_PLATFORMS`` does not force the CPU, nothing is changed.
"""

from __future__ import annotations

import importlib.util
import os
import warnings

from mjx_explorer import compat

FLAG = "--xla_cpu_use_fusion_emitters=false"


def _gpu_run() -> bool:
  platforms = os.environ.get("JAX_PLATFORMS", "").lower()
  if platforms:
    return "cpu" not in platforms.split(",")[0]
  return any(importlib.util.find_spec(p) is not None
             for p in ("jax_cuda12_plugin", "jax_cuda13_plugin", "jax_rocm60_plugin"))


def _backend_created() -> bool:
  return compat.backends_created()


def ensure() -> bool:
  """Appends FLAG to XLA_FLAGS on CPU runs; returns whether the flag is in force."""
  flags = os.environ.get("XLA_FLAGS", "")
  if FLAG in flags.split():
    return True
  if _gpu_run():
    return False
  if _backend_created():
    warnings.warn(
        f"mjx_explorer: jax's CPU backend already exists without {FLAG}; MJX will be very "
        "slow on CPU. Import mjx_explorer before using jax, or set XLA_FLAGS yourself.",
        stacklevel=3)
    return False
  os.environ["XLA_FLAGS"] = (flags + " " + FLAG).strip()
  return True


# ---------------------------------------------------------------- the CPU instruction set

ISA_FLAG = "--xla_cpu_max_isa"
"""XLA compiles CPU code for the host's instruction set, so the same program rounds
differently on hosts with different vector units (measured: the sweep_small rows of an
AVX-512 host and of an AVX2 host differ from the sixth digit on; tests/data/regression/
README.md). ``--xla_cpu_max_isa=<ISA>`` caps what XLA may use, so every host that has at
least that ISA compiles the same instructions and gets the same floats."""

ISA_LEVELS = ("SSE4_2", "AVX", "AVX2", "AVX512", "AVX512_VNNI", "AVX512_BF16", "AMX")
"""The levels ``--xla_cpu_max_isa`` accepts, lowest first (an unknown one aborts XLA)."""

_CPUINFO_FLAGS = {"SSE4_2": ("sse4_2",), "AVX": ("avx",), "AVX2": ("avx2", "fma"),
                  "AVX512": ("avx512f", "avx512bw", "avx512dq", "avx512vl"),
                  "AVX512_VNNI": ("avx512_vnni",), "AVX512_BF16": ("avx512_bf16",),
                  "AMX": ("amx_tile",)}


def max_isa(flags: str | None = None) -> str | None:
  """The ``--xla_cpu_max_isa`` value in ``flags`` (default ``$XLA_FLAGS``; last one wins)."""
  value = None
  for f in (os.environ.get("XLA_FLAGS", "") if flags is None else flags).split():
    if f.startswith(ISA_FLAG + "="):
      value = f.split("=", 1)[1].upper()
  return value


def host_isa(cpuinfo: str | None = None) -> str | None:
  """The highest level of ``ISA_LEVELS`` this host's CPU has (from /proc/cpuinfo's flags;
  each level needs the ones below it), or None where that cannot be read (not Linux x86)."""
  if cpuinfo is None:
    try:
      with open("/proc/cpuinfo", encoding="utf-8") as f:
        cpuinfo = f.read()
    except OSError:
      return None
  line = next((l for l in cpuinfo.splitlines() if l.startswith("flags")), None)
  if line is None:
    return None
  have = set(line.split(":", 1)[1].split())
  best = None
  for level in ISA_LEVELS:
    if not set(_CPUINFO_FLAGS[level]) <= have:
      break
    best = level
  return best


def pin_isa(isa: str) -> str:
  """Appends ``--xla_cpu_max_isa=isa`` to XLA_FLAGS unless a cap is already set there (the
  caller's choice wins); returns the cap in force. Call before jax creates its CPU backend."""
  if isa.upper() not in ISA_LEVELS:
    raise ValueError(f"{ISA_FLAG}: unknown level {isa!r} (one of {', '.join(ISA_LEVELS)})")
  current = max_isa()
  if current is not None:
    return current
  if _backend_created():
    raise RuntimeError(f"{ISA_FLAG}: jax's CPU backend already exists; pin the ISA first")
  os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + f" {ISA_FLAG}={isa}").strip()
  return isa.upper()


def effective_isa() -> str | None:
  """The ISA XLA compiles for: the lower of the cap in force and the host's (None: unknown)."""
  host, cap = host_isa(), max_isa()
  if host is None:
    return None
  if cap is None or cap not in ISA_LEVELS:
    return host
  return ISA_LEVELS[min(ISA_LEVELS.index(host), ISA_LEVELS.index(cap))]
