"""Main effects of a randomised design (a sweep whose instances draw every factor uniformly
from its range): per factor, the instances in the lower and the upper half of its range,
per profile success (Wilson 95 %), aborts, mean F_avg and dx_max (all instances), CT and ED
(successes); the spread is the largest change of a profile's success rate between the
halves, and factors are listed by it (docs/CALIBRATION.md, docs/FIDELITY.md). A ``[grid]``
factor other than the profile (a reading, say) is split by its levels instead of halves;
the spread is then the largest change between any two levels. Where the rows hold another
reading of F_avg (``READINGS``: the 3-D one, FIDELITY.md H2; the contact-time one and its
contact share, H14), the table gains its column.
``scripts/sensitivity.py`` writes the table; ``study.fidelity`` renders it into FIDELITY.md.
"""

from __future__ import annotations

import numpy as np

from mjx_explorer import params as params_lib
from mjx_explorer.study import configs as configs_lib
from mjx_explorer.study import stats

PROFILES = tuple(params_lib.PROFILES)

READINGS = (("f_avg_3d", "F_avg 3-D (N)", 1), ("f_avg_contact", "F_avg contact (N)", 1),
            ("contact_share", "contact share", 2))
"""The other readings of F_avg (column, header, decimals), shown where the rows hold them."""


def factors(config) -> dict[str, tuple]:
  """The factors of a sweep config: [random] and the [world] ranges as (lo, hi), then the
  [grid] factors other than the profile as ``Levels``."""
  out = dict(config.random)
  for k in configs_lib.WORLD_KEYS:
    r = getattr(config, k)
    if r is not None and r[0] < r[1]:
      out[k] = r
  for k, values in config.grid:
    if k != "profile" and len(values) > 1:
      out[k] = Levels(tuple(values))
  return out


class Levels(tuple):
  """The levels of a categorical (grid) factor, each its own group in ``table``."""


def profile_mask(rows, profile: str) -> np.ndarray:
  p = params_lib.PROFILES[profile]
  return (rows["k_max"] == p["k_max"]) & (rows["k_min"] == p["k_min"])


def cell(rows, mask) -> dict:
  ok = rows["outcome"][mask] == "success"
  k, n = int(ok.sum()), int(mask.sum())
  lo, hi = stats.wilson(k, n)
  mean = lambda m, sel: float(np.nanmean(rows[m][mask][sel])) if sel.any() else float("nan")
  every = np.ones(n, bool)
  return {"k": k, "n": n, "lo": lo, "hi": hi, "aborts": int((rows["outcome"][mask] == "error").sum()),
          "f_avg": mean("f_avg", every), "dx_max": mean("dx_max", every),
          **{k: mean(k, every) if k in rows else float("nan") for k, _, _ in READINGS},
          "ct": mean("ct", ok), "ed": mean("ed", ok)}


def groups(rows, name: str, rng: tuple) -> list[tuple[str, np.ndarray]]:
  """(label, row mask) of each group of factor ``name``: the two halves of a range
  ``(lo, hi)`` split at its middle, or one group per level of ``Levels``."""
  if isinstance(rng, Levels):
    return [(f"{v:g}", rows[name] == v) for v in rng]
  lo, hi = rng
  mid = 0.5 * (lo + hi)
  return [(f"{lo:g}-{mid:.3g}", rows[name] < mid), (f"{mid:.3g}-{hi:g}", rows[name] >= mid)]


def table(rows, facs: dict[str, tuple]) -> list[tuple[str, float, list]]:
  out = []
  rate = lambda c: c["k"] / c["n"] if c["n"] else float("nan")
  for name, rng in facs.items():
    halves = [(label, {p: cell(rows, sel & profile_mask(rows, p)) for p in PROFILES})
              for label, sel in groups(rows, name, rng)]
    spread = max(abs(rate(a[1][p]) - rate(b[1][p])) for p in PROFILES
                 for i, a in enumerate(halves) for b in halves[i + 1:])
    out.append((name, spread, halves))
  return sorted(out, key=lambda t: -t[1])


def markdown(rows, entries) -> str:
  f = lambda v, d: "-" if not np.isfinite(v) else f"{v:.{d}f}"
  extra = [(k, d) for k, _, d in READINGS if k in rows]
  lines = ["| factor | half | profile | success [95 % CI] | aborts | F_avg (N) | "
           + "".join(f"{h} | " for k, h, _ in READINGS if k in rows)
           + "dx_max (m) | CT (s) | ED (m) | spread |",
           "|---|---|---|---|---|---|" + "---|" * len(extra) + "---|---|---|---|"]
  for name, spread, halves in entries:
    for label, cells in halves:
      for p in PROFILES:
        c = cells[p]
        lines.append(f"| {name} | {label} | {p} | {c['k']}/{c['n']} [{c['lo']:.2f}, {c['hi']:.2f}] "
                     f"| {c['aborts']} | {f(c['f_avg'], 1)} | "
                     + "".join(f"{f(c[k], d)} | " for k, d in extra)
                     + f"{f(c['dx_max'], 3)} | {f(c['ct'], 1)} | {f(c['ed'], 2)} | {spread:.2f} |")
  total = {p: cell(rows, profile_mask(rows, p)) for p in PROFILES}
  lines += ["", "All instances: " + "; ".join(
      f"{p} {c['k']}/{c['n']} [{c['lo']:.2f}, {c['hi']:.2f}]" for p, c in total.items())]
  return "\n".join(lines) + "\n"


