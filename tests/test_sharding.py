"""Tests of multi-device sweeps (mjx_explorer.loop.sharding): 2 fake CPU devices give 1 device's rows.

XLA creates its CPU devices once per process, so each sweep runs in a subprocess with
``--xla_force_host_platform_device_count`` = 1 or 2 (and the CPU flag of ``xla_flags``).
The sweep is test_sweep's config, shortened: 5 instances in chunks of 3 (the last padded
from 2 to 3 lanes by the sweep; on 2 devices every chunk is padded again from 3 to 4 lanes,
2 per device), the floating peg, 2.5 s episodes.
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from mjx_explorer import params as params_lib
from mjx_explorer.study import results as results_lib
from mjx_explorer.study import configs
from mjx_explorer.study import sweep
from test_sweep import BASE, _write

# One xdist worker runs this module: its module-scoped fixture is built once (README).
pytestmark = pytest.mark.xdist_group(__name__)

CONFIG = (BASE.replace("instances = 10", "instances = 5").replace("chunk = 4", "chunk = 3")
          .replace("duration = 5.0", "duration = 2.5"))

# Runs the sweep of argv[1] into argv[2] and writes, as JSON to argv[3], how the step
# program's outputs were laid out: a spy around the runner's jitted advance (the same
# program: its trace count is what Runner.programs counts).
SCRIPT = """
import json, sys
import mjx_explorer
import jax
from mjx_explorer.loop import rollout
from mjx_explorer.loop import runner as runner_lib
from mjx_explorer.study import configs
from mjx_explorer.study import sweep
config = configs.load_sweep(sys.argv[1])
scene = sweep.scene_config(config, sweep.plan(config))
runner = runner_lib.runner_for(rollout.RolloutConfig(scene=scene, duration=config.duration,
                                                planner=config.planner))
advance_for, seen = runner._advance_for, []
def spy_for(observe, cfg=None):
  jitted = advance_for(observe, cfg)
  def spy(*args):
    result = jitted(*args)
    done = result.state.acc.done
    seen.append({"devices": len(done.sharding.device_set), "spec": str(done.sharding.spec),
                 "shards": [list(s.data.shape) for s in done.addressable_shards]})
    return result
  return spy
runner._advance_for = spy_for
result = sweep.run(config, sys.argv[2])
manifest = json.load(open(sys.argv[2] + "/sweep.json"))
json.dump({"device_count": jax.device_count(), "complete": result.complete,
           "manifest_devices": manifest["devices"],
           "programs": result.programs, "calls": seen}, open(sys.argv[3], "w"))
"""


def _sweep(folder, devices: int) -> subprocess.Popen:
  """Starts the sweep of CONFIG on ``devices`` fake CPU devices in a subprocess."""
  folder.mkdir(parents=True, exist_ok=True)
  path = _write(folder, CONFIG)
  env = {k: v for k, v in os.environ.items() if k not in ("XLA_FLAGS", "JAX_PLATFORMS")}
  env.update(JAX_PLATFORMS="cpu", XLA_FLAGS=f"--xla_force_host_platform_device_count={devices} "
             "--xla_cpu_use_fusion_emitters=false")
  return subprocess.Popen([sys.executable, "-c", SCRIPT, str(path), str(folder / "out"),
                           str(folder / "layout.json")], env=env, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
  """{devices: (rows, layout)} of the same sweep on 1 and on 2 devices (run side by side)."""
  root = tmp_path_factory.mktemp("sharding")
  procs = {n: _sweep(root / f"d{n}", n) for n in (1, 2)}
  out = {}
  for n, proc in procs.items():
    log, _ = proc.communicate(timeout=300)
    assert proc.returncode == 0, log
    config = configs.load_sweep(root / f"d{n}" / "sweep.toml")
    rows = results_lib.read_results(root / f"d{n}" / "out" / "results.csv", config)[0].rows()
    out[n] = rows, json.loads((root / f"d{n}" / "layout.json").read_text())
  return out


def test_sharded_program_spans_two_devices(runs):
  for n, (_, layout) in runs.items():
    assert layout["device_count"] == n and layout["complete"] and layout["programs"] == 1
    assert layout["manifest_devices"] == {"backend": "cpu", "count": n}
    assert len(layout["calls"]) == 2  # one segment per chunk, both chunks
    lanes = -(-3 // n) * n  # the chunk's 3 lanes padded to a multiple of n: 3 or 4
    for call in layout["calls"]:
      assert call["devices"] == n and call["shards"] == [[lanes // n]] * n
      if n > 1:  # (jax calls the layout of a 1-device mesh P())
        assert call["spec"] == "P('instances',)"


def test_two_devices_write_the_rows_of_one(runs):
  """The same rows, floats to rtol 1e-4.

  Each device compiles the batch at its own width (2 lanes on 2 devices against 3 on 1),
  and XLA's floats depend on the width in the last bits (see ``replay.run_replay``), so
  the float metrics are compared with a tight tolerance; the instances, their parameters,
  outcomes and bounce counts must be equal.
  """
  (one, _), (two, _) = runs[1], runs[2]
  assert [r["index"] for r in one] == [r["index"] for r in two] == [str(i) for i in range(5)]
  assert list(one[0]) == list(two[0]) == list(results_lib.columns())
  exact = results_lib.INSTANCE_COLUMNS + params_lib.FIELDS + ("outcome", "success", "n_bounces")
  floats = [k for k in results_lib.metric_columns() if k not in exact]
  for a, b in zip(one, two):
    assert {k: a[k] for k in exact} == {k: b[k] for k in exact}
    np.testing.assert_allclose([float(b[k]) for k in floats], [float(a[k]) for k in floats],
                               rtol=1e-4, atol=1e-7, err_msg=a["index"])
