"""Space-filling designs on the unit cube: scipy.stats.qmc's Latin hypercube and Sobol, and
the former hand-written maximin Latin hypercube (kept so that calibrations made with it
reproduce: a config says ``design = "maximin"``).

A Latin hypercube of n points in d dimensions puts exactly one point in each of the n
equal strata of every axis (McKay, Beckman and Conover, Technometrics 1979); among
``tries`` random ones, ``maximin_lhs`` keeps the one whose closest pair of points is
farthest apart (Johnson, Moore and Ylvisaker 1990), a cheap guard against clumped designs.
``points`` picks one: ``"lhs"`` is ``scipy.stats.qmc.LatinHypercube`` with
``optimization="random-cd"`` (a Latin hypercube whose centred L2 discrepancy is lowered by
random coordinate swaps; Fang et al. 2006), ``"sobol"`` a scrambled Sobol sequence (Owen
scrambling), ``"maximin"`` the hand-written one below.
"""

from __future__ import annotations

import numpy as np


def lhs(rng: np.random.Generator, n: int, d: int) -> np.ndarray:
  """A random Latin hypercube (n, d) in [0, 1): one point per stratum of width 1/n per axis."""
  strata = np.stack([rng.permutation(n) for _ in range(d)], axis=1)
  return (strata + rng.uniform(size=(n, d))) / n


def min_distance(points: np.ndarray) -> float:
  """Smallest distance between two points of a design (inf for fewer than two)."""
  if len(points) < 2:
    return float("inf")
  diff = points[:, None, :] - points[None, :, :]
  dist = np.sqrt(np.sum(diff * diff, axis=-1))
  return float(np.min(dist[np.triu_indices(len(points), 1)]))


def maximin_lhs(rng: np.random.Generator, n: int, d: int, tries: int = 32) -> np.ndarray:
  """The Latin hypercube (n, d) with the largest smallest pairwise distance of ``tries``."""
  best, best_d = None, -1.0
  for _ in range(tries):
    pts = lhs(rng, n, d)
    dist = min_distance(pts)
    if dist > best_d:
      best, best_d = pts, dist
  return best


def in_box(points: np.ndarray, centre: np.ndarray, half: float) -> np.ndarray:
  """Unit-cube ``points`` mapped into the box centre +- half, clipped to the unit cube."""
  lo = np.clip(centre - half, 0.0, 1.0)
  hi = np.clip(centre + half, 0.0, 1.0)
  return lo + points * (hi - lo)


DESIGNS = ("lhs", "sobol", "maximin")


def points(design: str, rng: np.random.Generator, n: int, d: int) -> np.ndarray:
  """``n`` points (n, d) in [0, 1) of ``design`` (``DESIGNS``), drawn from ``rng``."""
  from scipy.stats import qmc  # noqa: PLC0415
  if design == "maximin":
    return maximin_lhs(rng, n, d)
  def make(cls, **kw):  # scipy >= 1.15 names the generator rng, older ones seed
    try:
      return cls(d, rng=rng, **kw)
    except TypeError:
      return cls(d, seed=rng, **kw)
  if design == "lhs":
    return make(qmc.LatinHypercube, optimization="random-cd").random(n)
  if design == "sobol":
    import warnings  # noqa: PLC0415
    with warnings.catch_warnings():  # n not a power of 2 loses the balance property; say so
      warnings.simplefilter("ignore", UserWarning)  # in the docs, not on every run
      return make(qmc.Sobol, scramble=True).random(n)
  raise ValueError(f"design: unknown {design!r} (one of {', '.join(DESIGNS)})")
