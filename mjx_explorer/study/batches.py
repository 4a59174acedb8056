"""Batches: planned instances -> padded lanes of one compiled width, Params stacked, limits.

XLA compiles the batch width into the floats (the same instance gives other last bits at
2, 32 or 64 lanes), so every driver that must reproduce a row builds its batch here, at the
same width and padded the same way: with copies of the last real lane. ``run_planned`` is
the one driver from planned instances to per-batch metrics (``loop.runner.Runner``).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Iterator, Sequence, TypeVar

import jax
import numpy as np

from mjx_explorer import user_input
from mjx_explorer import params as params_lib
from mjx_explorer.loop import metrics as metrics_lib
from mjx_explorer.loop import rollout as rollout_lib
from mjx_explorer.loop import runner as runner_lib
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.world import scene as scene_lib

T = TypeVar("T")


@dataclasses.dataclass(frozen=True)
class Batch:
  """One compiled width of lanes: the real ones first, then copies of the last.

  Attributes:
    planned: ``instances.Planned`` of every lane. n_real: how many are not padding.
    worlds, params, keys: the stacked inputs of ``Runner.run``.
    limits: per-lane time limit, s (inf: the rollout's duration alone).
  """

  planned: tuple
  worlds: scene_lib.World
  params: params_lib.Params
  keys: jax.Array
  n_real: int
  limits: np.ndarray

  @property
  def real(self) -> tuple:
    return self.planned[:self.n_real]


def pad(items: Sequence[T], lanes: int) -> list[T]:
  """``items`` then copies of its last item, ``lanes`` in all (at least ``len(items)``)."""
  items = list(items)
  return items + [items[-1]] * (lanes - len(items))


def make(scene: scene_lib.SceneConfig, planned: Sequence, lanes: int | None = None,
         source: str = "") -> Batch:
  """The batch of ``planned`` padded to ``lanes`` (default: no padding).

  Raises:
    user_input.UserError: ``<source>: world: instance <i> (...): <problem>`` for a world that
      cannot be built (a start the Panda cannot reach).
  """
  part = pad(planned, lanes or len(planned))
  insts = [p.instance for p in part]
  keys = instances_lib.keys(insts)
  try:
    worlds = instances_lib.worlds(scene, insts)
  except ValueError as err:
    bad = next(p for p in part if instances_lib.world_error(scene, p.instance))
    inst = bad.instance
    raise user_input.error(source or "<config>", "world", f"instance {bad.index} ({inst.maze}, "
                           f"lateral {inst.lateral:.4g} m, heading {inst.heading:.3g} deg): "
                           f"{instances_lib.world_error(scene, inst) or err}") from None
  limits = np.array([np.inf if p.limit is None else p.limit for p in part], np.float64)
  return Batch(tuple(part), worlds, params_lib.stack([p.values for p in part]), keys,
               len(planned), limits)


def batches(scene: scene_lib.SceneConfig, planned: Sequence, size: int,
            source: str = "") -> Iterator[Batch]:
  """Consecutive batches of ``size`` lanes (the last padded): one compiled program."""
  for start in range(0, len(planned), size):
    yield make(scene, planned[start:start + size], size, source)


def apply_limits(met: dict[str, np.ndarray], limits: np.ndarray) -> dict[str, np.ndarray]:
  """Per-lane time limits applied after a run to a longer one: an outcome reached after its
  lane's limit counts as a timeout, and a timeout's duration is the limit."""
  n = len(np.asarray(met["outcome"]))
  limits = np.asarray(limits, np.float64)[:n]
  if np.all(np.isinf(limits)):
    return met
  outcome, duration = np.asarray(met["outcome"]), np.asarray(met["duration"])
  late = (outcome != metrics_lib.TIMEOUT) & (duration > limits)
  out = dict(met)
  out["outcome"] = np.where(late, metrics_lib.TIMEOUT, outcome).astype(outcome.dtype)
  out["success"] = np.where(late, False, np.asarray(met["success"]))
  out["ct"] = np.where(late, np.nan, np.asarray(met["ct"]))
  timeout = out["outcome"] == metrics_lib.TIMEOUT
  out["duration"] = np.where(timeout, np.minimum(duration, limits), duration)
  return out


def run_planned(cfg: rollout_lib.RolloutConfig, planned: Sequence, size: int, *,
                runner: runner_lib.Runner | None = None, source: str = "",
                on_batch: Callable[[Batch, dict, Any], None] | None = None,
                **options) -> list[tuple[Batch, dict, Any]]:
  """Every planned instance in batches of ``size`` lanes through one ``Runner``.

  Each batch's metrics get its lanes' time limits (``apply_limits``) and are cut to
  the real lanes; ``on_batch(batch, metrics, trace)`` follows each batch.
  Returns: (batch, metrics, trace) of every batch.
  """
  runner = runner or runner_lib.Runner(cfg)
  out = []

  def done(_i: int, batch: Batch, met: dict, trace: Any) -> None:
    met = apply_limits({k: np.asarray(v)[:batch.n_real] for k, v in met.items()},
                       batch.limits)
    if on_batch is not None:
      on_batch(batch, met, trace)
    out.append((batch, met, trace))

  runner.run_batches(batches(cfg.scene, planned, size, source), on_batch=done, **options)
  return out
