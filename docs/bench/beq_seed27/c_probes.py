"""Descriptive (not a verdict): the C backend's own sensitivity to +-1 um start shifts on the
registered seed-27 sample, to size the rate test's counts. Run from the frozen worktree."""
import sys, time, dataclasses
import mjx_explorer  # noqa: F401
from pathlib import Path
from mjx_explorer.study import configs, sweep, equivalence
base = configs.load_sweep("examples/backend_equivalence_panda_elliptic_seed27_gpu.toml")
label = sys.argv[1]
m = equivalence.SPREAD_SHIFTS[label]
v = equivalence.shifted(base, 1e-6, {label: m}, backend="c")[label]
t0 = time.time()
sweep.run(v, Path("/tmp/beq27_cprobes") / label, quiet=True)
print(label, f"{time.time() - t0:.0f} s", flush=True)
