"""``Runner.run_batches``: the one loop over batches, results and progress by callbacks."""

from __future__ import annotations

import types

import numpy as np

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


def _segmented(n_segments: int, done_after: int):
  """A Runner of ``n_segments`` segments of 10 steps of 0.1 s whose every lane is done
  from segment ``done_after`` on, with a fake compiled advance (no compile)."""
  r = object.__new__(runner_lib.Runner)
  r.n_segments, r.segment_steps, r.model = n_segments, 10, None
  r.cfg = types.SimpleNamespace(dt=0.1)

  def advance(model, worlds, params, state, steps):
    k = state.k + 1
    acc = types.SimpleNamespace(done=np.full(3, k >= done_after))
    new = types.SimpleNamespace(k=k, acc=acc)
    return types.SimpleNamespace(state=new, trace=None if k % 2 else np.array([k]))
  return r, advance


START = types.SimpleNamespace(k=-1)


def test_segments_stop_once_every_lane_has_held_its_outcome():
  # done from segment 1 on: no hold stops there, a hold of 2 s (2 segments) at segment 3
  for hold, stops in ((None, 1), (2.0, 3)):
    r, advance = _segmented(8, 1)
    seen = []
    state, _ = r._segments(advance, None, None, START, lambda k, last: seen.append((k, last)),
                           hold)
    assert seen == [(k, k == stops) for k in range(stops + 1)]
    assert state.k == stops


def test_segments_run_to_the_duration_while_a_lane_is_open():
  r, advance = _segmented(4, 99)
  seen = []
  state, traces = r._segments(advance, None, None, START,
                              lambda k, last: seen.append((k, last)), 0)
  assert seen == [(k, False) for k in range(4)] and state.k == 3
  assert [int(t[0]) for t in traces] == [0, 2]


def test_the_progress_line_follows_segments_and_ends_at_total_on_an_early_stop():
  updates, segments = [], []
  bar = types.SimpleNamespace(update=updates.append)
  runner_lib._shown(bar, 30, 120, segments.append, 0, False)
  runner_lib._shown(bar, 30, 120, segments.append, 1, True)
  assert updates == [30, 60, 120] and segments == [0, 1]
