"""Space-filling designs on the unit cube (NumPy only): maximin Latin hypercubes.

A Latin hypercube of n points in d dimensions puts exactly one point in each of the n
equal strata of every axis (McKay, Beckman and Conover, Technometrics 1979); among
``tries`` random ones, ``maximin_lhs`` keeps the one whose closest pair of points is
farthest apart (Johnson, Moore and Ylvisaker 1990), a cheap guard against clumped designs.
scipy.stats.qmc offers the same (and scrambled Sobol), but scipy is not a dependency here.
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
