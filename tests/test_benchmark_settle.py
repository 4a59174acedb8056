"""scripts/benchmark.py --settle: the timed steps start where a sweep's do, in contact
(issue 27: a contact-free benchmark never pays the contact solver's iterations)."""

import numpy as np
import pytest

from mjx_explorer.study import benchmark


@pytest.mark.slow
def test_settled_scene_starts_later_and_in_contact():
  free = benchmark.Scene("peg", "capsule", ["l_corner"], 10, True)
  pressed = benchmark.Scene("peg", "capsule", ["l_corner"], 10, True, settle=6.0)
  assert free.contacts == 0.0
  assert np.allclose(np.asarray(pressed.state.d.time), 6.0, atol=1e-3)
  assert pressed.contacts > 0.0
  worlds, state = pressed.batch(3)  # tiled from the settled state, as bench_one times it
  assert np.allclose(np.asarray(state.d.time), 6.0, atol=1e-3)


def test_negative_settle_is_one_line(capsys):
  with pytest.raises(SystemExit) as e:
    benchmark.parse_args(["--settle", "-1"])
  assert e.value.code == 2
  err = capsys.readouterr().err.strip().splitlines()
  assert "--settle" in err[-1] and "-1" in err[-1]
