"""``Runner.run_batches``: the one loop over batches, results and progress by callbacks."""

from __future__ import annotations

import types

from mjx_explorer.loop import runner as runner_lib


def _runner(n_segments: int):
  """A Runner whose ``run_batch`` calls ``on_segment`` once per segment (no compile)."""
  r = object.__new__(runner_lib.Runner)
  r.n_segments = n_segments
  calls = []

  def run_batch(batch, on_segment=None, **options):
    calls.append((batch.name, options))
    for k in range(n_segments):
      if on_segment is not None:
        on_segment(k)
    return {"lanes": batch.n_real}, None
  r.run_batch = run_batch
  return r, calls


def test_batches_run_in_order_with_lanes_done_and_their_metrics():
  r, calls = _runner(2)
  batches = [types.SimpleNamespace(name="a", n_real=4), types.SimpleNamespace(name="b", n_real=2)]
  seen, progress = [], []
  r.run_batches(iter(batches), on_batch=lambda i, b, met, tr: seen.append((i, b.name, met)),
                on_progress=lambda i, done, force: progress.append((i, done, force)),
                hold=1.0)
  assert calls == [("a", {"hold": 1.0}), ("b", {"hold": 1.0})]
  assert seen == [(0, "a", {"lanes": 4}), (1, "b", {"lanes": 2})]
  # before each batch and after it (forced); between segments at most 0.99 of the batch
  assert progress == [(0, 0, True), (0, 2.0, False), (0, 0 + 4 * 0.99, False), (0, 4, True),
                      (1, 4, True), (1, 5.0, False), (1, 4 + 2 * 0.99, False), (1, 6, True)]


def test_without_progress_no_segment_callback_is_passed():
  r, calls = _runner(3)
  r.run_batches([types.SimpleNamespace(name="a", n_real=1)])
  assert calls == [("a", {})]
