"""Running batches of instances: one compiled program per shape, progress, traces.

``Runner`` owns the compiled programs of one ``RolloutConfig`` and runs any batch of that
shape through them, in segments of simulated time so that a long run shows progress; with
``RolloutConfig.backend = "c"`` it runs MuJoCo C physics under the same controller
(``backend_c.Runner``, the same metrics). ``Runner.run_batches`` runs a sequence of batches
and hands each one's metrics and the lanes done back by callbacks: the one loop under the
sweep's chunks and ``study.batches.run_planned`` (planned instances to per-batch metrics).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any, Callable, Iterable

import jax
import numpy as np

from mjx_explorer import params as params_lib
from mjx_explorer.loop import backend_c
from mjx_explorer.loop import rollout as rollout_lib
from mjx_explorer.loop import stages as stages_lib
from mjx_explorer.loop import sharding
from mjx_explorer import progress as progress_lib
from mjx_explorer.world import scene as scene_lib


class Runner:
  """Compiled rollout programs of one ``RolloutConfig`` (compiled once per batch size).

  ``run`` advances in segments of ``segment`` s of simulated time (one jitted call each),
  reporting progress between segments, and stops once every instance has an outcome (and,
  with ``hold``, that long after). With a ``mesh`` (``sharding.mesh()``), ``run`` pads the
  batch to a multiple of its device count, shards the instance axis over it (the model and
  a shared ``Params`` replicated), runs each device's slice with ``jax.shard_map`` and
  gathers the metrics of the real lanes.

  Static switches (``loop/stages.py``): a term at its zero default in every lane of a batch
  (joint friction, latency, bias, tank) is compiled out (``rollout.for_batch``; the same
  numbers). Once a batch has used a term, the runner keeps it on for every later batch, so
  a sweep compiles at most one more program per term that some chunk uses.
  """

  def __init__(self, cfg: rollout_lib.RolloutConfig, segment: float = 5.0,
               mesh: jax.sharding.Mesh | None = None):
    self.cfg = cfg
    # cfg.backend "c": MuJoCo C on the host's threads under the same controller and planner
    # (loop/backend_c.py); the mesh does not apply there.
    self._c = backend_c.Runner(cfg, segment) if cfg.backend == "c" else None
    if self._c is not None:
      self.mesh, self.model = None, self._c.model
      self.segment_steps, self.n_segments = self._c.segment_steps, self._c.n_segments
      return
    self.mesh = mesh  # None: one device, as placed by jax; else the batch is sharded over it
    model = scene_lib.put_model(cfg.scene)
    self.model = model if mesh is None else sharding.replicate(model, mesh)
    step_quantum = max(cfg.block, cfg.trace_every, 1)
    seg = max(int(round(segment / cfg.dt)) // step_quantum, 1) * step_quantum
    self.segment_steps = seg
    self.n_segments = -(-cfg.n_steps // seg)
    self._init = jax.jit(sharding.init_batch(cfg, mesh))
    self._advance: dict[Any, Callable] = {}
    self._traced = 0
    self._used: frozenset = frozenset()  # terms some batch has used (kept on from then)

  @property
  def programs(self) -> int:
    """How many times a step program was traced (one per batch width and observe)."""
    return self._c.programs if self._c is not None else self._traced

  def _advance_for(self, observe: Callable | None,
                   cfg: rollout_lib.RolloutConfig | None = None) -> Callable:
    cfg = cfg or self.cfg
    key = (observe, cfg.stages.unused)
    if key not in self._advance:
      inner = sharding.advance(cfg, self.mesh, observe)

      def counted(*args):
        self._traced += 1  # runs while tracing only
        return inner(*args)
      self._advance[key] = jax.jit(counted, static_argnums=4)
    return self._advance[key]

  def config_for(self, params: params_lib.Params) -> rollout_lib.RolloutConfig:
    """The config this runner compiles for a batch's concrete ``params``: the static
    switches of the ``Params`` terms at their zero default in this batch and in no batch
    run before it used (``stages.unused_terms``), plus the config's own."""
    zero = stages_lib.unused_terms(params)
    self._used = self._used | (frozenset(stages_lib.PARAM_TERMS) - zero)
    off = (zero - self._used) | self.cfg.stages.unused
    if off == self.cfg.stages.unused:
      return self.cfg
    return dataclasses.replace(self.cfg, stages=self.cfg.stages.without(*off))

  def run(self, worlds: scene_lib.World, params: params_lib.Params, keys: jax.Array,
          progress: bool | str = False, on_segment: Callable[[int], None] | None = None,
          observe: Callable | None = None, hold: float | None = None) -> tuple[dict, Any]:
    """Runs a batch to the end; returns (metrics dict of numpy arrays, trace or None).

    Args:
      observe: ``observe(state, row) -> pytree`` recorded every ``cfg.trace_every`` steps
        instead of the ``TraceRow`` (``rollout.advance``); keep it one function object.
      hold: keep running until every lane has had its outcome for ``hold`` s (None: stop
        after the segment in which the last lane got its outcome).
    Returns:
      the metrics and the trace, time-major (T, B, ...) over the real lanes.
    """
    if self._c is not None:
      return self._c.run(worlds, params, keys, progress=progress, on_segment=on_segment,
                         observe=observe, hold=hold)
    batch = keys.shape[0]
    cfg = self.config_for(params)
    if self.mesh is not None:
      worlds, keys = sharding.shard((worlds, keys), self.mesh)
      batched = rollout_lib.params_axes(params) == 0
      params = (sharding.shard if batched else sharding.replicate)(params, self.mesh)
    advance = self._advance_for(observe, cfg)
    total = self.n_segments * self.segment_steps * batch
    with progress_lib.Progress(total, label=progress if isinstance(progress, str) else "",
                               enabled=bool(progress)) as bar:
      shown = functools.partial(_shown, bar, self.segment_steps * batch, total, on_segment)
      state, traces = self._segments(advance, worlds, params, self._init(self.model, worlds, keys),
                                     shown, hold)
    trace = None
    if traces:
      trace = jax.tree_util.tree_map(lambda *xs: np.concatenate(xs, axis=0)[:, :batch], *traces)
    met = rollout_lib.state_metrics(state, self.cfg.dt, gather=sharding.gather, batch=batch)
    return met, trace

  def _segments(self, advance: Callable, worlds: scene_lib.World, params: params_lib.Params,
                state: Any, on_segment: Callable[[int, bool], None],
                hold: float | None) -> tuple[Any, list]:
    """``state`` advanced segment by segment (``advance``), to the duration or until every
    lane has had its outcome for ``hold`` s; ``on_segment(k, last)`` after segment ``k``
    (``last``: the run stops there before its duration). Returns the state and the
    gathered trace of each segment that had one."""
    traces, done_at = [], None
    for k in range(self.n_segments):
      result = advance(self.model, worlds, params, state, self.segment_steps)
      state = result.state
      if result.trace is not None:
        traces.append(sharding.gather(result.trace))
      done_at, last = rollout_lib.segment_stop(
          k, done_at, bool(np.all(sharding.gather(state.acc.done))), self.segment_steps,
          self.cfg.dt, hold)
      on_segment(k, last)
      if last:
        break
    return state, traces

  def run_batch(self, batch, **options) -> tuple[dict, Any]:
    """``run`` of a ``study.batches.Batch`` (its padded lanes included)."""
    return self.run(batch.worlds, batch.params, batch.keys, **options)

  def run_batches(self, batches: Iterable,
                  on_batch: Callable[[int, Any, dict, Any], None] | None = None,
                  on_progress: Callable[[int, float, bool], None] | None = None,
                  **options) -> None:
    """``run_batch`` of each of ``batches`` (``study.batches.Batch``) in turn, the results
    handed back as they come: ``on_batch(i, batch, metrics, trace)`` after batch ``i``.

    ``on_progress(i, done, force)`` counts real lanes (``batch.n_real``) finished over all
    batches: before batch ``i`` and after it with ``force``, between its segments without,
    a batch counting at most 0.99 of its lanes until it has ended. ``options`` go to
    ``run`` (with ``on_progress``, not ``on_segment``).
    """
    finished = 0
    for i, batch in enumerate(batches):
      if on_progress is not None:
        on_progress(i, finished, True)
        options["on_segment"] = functools.partial(self._segment_done, on_progress, i,
                                                  finished, batch.n_real)
      met, trace = self.run_batch(batch, **options)
      finished += batch.n_real
      if on_progress is not None:
        on_progress(i, finished, True)
      if on_batch is not None:
        on_batch(i, batch, met, trace)

  def _segment_done(self, on_progress: Callable[[int, float, bool], None], i: int,
                    finished: float, n: int, k: int) -> None:
    on_progress(i, finished + n * min((k + 1) / self.n_segments, 0.99), False)


def _shown(bar: progress_lib.Progress, steps: int, total: int,
           on_segment: Callable[[int], None] | None, k: int, last: bool) -> None:
  """After segment ``k`` of ``Runner.run``: the progress line at ``k + 1`` segments of
  ``steps`` env-steps (at ``total`` where the run stops early), then ``on_segment(k)``."""
  bar.update((k + 1) * steps)
  if on_segment is not None:
    on_segment(k)
  if last:
    bar.update(total)


@functools.lru_cache(maxsize=2)
def runner_for(cfg: rollout_lib.RolloutConfig) -> Runner:
  """The ``Runner`` of a ``RolloutConfig`` over every device (``sharding.mesh()``), cached:
  one compile per process."""
  return Runner(cfg, mesh=sharding.mesh())
