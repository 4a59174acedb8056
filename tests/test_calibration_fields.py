"""The calibration's per-instance fields (issue 16): each one changes the simulation.

One batched floating-peg rollout on a small maze with an early arc: lane 0 is nominal, every
other lane differs from it in one field only (contact solimp, the force estimate's bias and
latency, joint friction, the maze family's channel width and arc scale). No dead field: each
lane's trajectory leaves lane 0's. Oracles beside it: the delay line returns the estimate
exactly ``latency`` steps old, the friction torque is Gaz et al.'s formula, a family member
keeps the centre-line length and has the asked-for channel width and radii.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from mjx_explorer import params as params_lib
from mjx_explorer.control import controller
from mjx_explorer.control import sensing
from mjx_explorer.loop import rollout
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.world import catalog
from mjx_explorer.world import maze as maze_lib
from mjx_explorer.world import robot
from mjx_explorer.world import scene

# One xdist worker runs this module: its module-scoped fixture is built once (README).
pytestmark = pytest.mark.xdist_group(__name__)

MAZE = """name = "arc_test"
description = "a short line into a 90 deg arc (calibration field tests)"
channel_width = 0.045
wall_thickness = 0.01
wall_height = 0.04
origin = [0.45, -0.2]
heading = 90.0
segments = [{ line = 0.03 }, { arc = 0.08, turn = -90.0 }, { line = 0.12 }]
"""

WORLD_CASES = {"solimp_dmin": 0.5, "solimp_width": 0.01, "channel_width": 0.038,
               "arc_scale": 0.6}
WITH = {"solimp_width": {"solimp_dmin": 0.5}}
"""Other fields a case's lane sets too, and its reference lane: solimp's width shapes the
impedance between dmin and dmax, so at the nominal dmin 0.9 (dmax 0.95) it moves the final
state by ~3e-7 m, the size of a rounding difference between two CPUs (under
--xla_cpu_max_isa=SSE4_2 it did not clear 1e-6); against the dmin = 0.5 lane it acts."""
REFERENCE = {"solimp_width": "solimp_dmin"}
PARAM_CASES = {"bias_x": 3.0, "bias_y": -3.0, "latency": 20.0, "joint_friction": 1.0}


@pytest.fixture(scope="module")
def maze_path(tmp_path_factory):
  path = tmp_path_factory.mktemp("maze") / "arc_test.toml"
  path.write_text(MAZE, encoding="utf-8")
  return str(path)


@pytest.fixture(scope="module")
def lanes(maze_path):
  """(names, final qpos per lane, f_avg per lane) of one 2.5 s batched peg rollout."""
  names = ["nominal", *WORLD_CASES, *PARAM_CASES]
  insts = [instances_lib.Instance(maze_path, lateral=-0.004, heading=10.0, seed=3,
                                  **({n: WORLD_CASES[n], **WITH.get(n, {})}
                                     if n in WORLD_CASES else {}))
           for n in names]
  ps = [params_lib.make("self-tuning", noise_std=0.0,
                        **({n: PARAM_CASES[n]} if n in PARAM_CASES else {})) for n in names]
  cfg = rollout.RolloutConfig(scene=instances_lib.scene_for(insts, robot="peg"), duration=2.5,
                              block=250)
  worlds = instances_lib.worlds(cfg.scene, insts)
  m = scene.put_model(cfg.scene)
  res = jax.jit(lambda w, p, k: rollout.rollout(cfg, m, w, p, k))(
      worlds, params_lib.stack(ps), instances_lib.keys(insts))
  met = rollout.metrics(cfg, res)
  return names, np.asarray(res.state.d.qpos[:, :3]), met


@pytest.mark.parametrize("field", [*WORLD_CASES, *PARAM_CASES])
def test_every_calibration_field_changes_the_simulation(lanes, field):
  names, qpos, met = lanes
  j, ref = names.index(field), names.index(REFERENCE.get(field, "nominal"))
  assert met["f_peak"][0] > 2.0  # the nominal lane touched a wall: contact fields can act
  assert np.max(np.abs(qpos[j] - qpos[ref])) > 1e-5, (field, qpos[j], qpos[ref])


def test_delay_line_returns_the_estimate_latency_steps_old():
  line = sensing.init_delay()
  fs = [jnp.array([float(t), -float(t), 0.5 * t]) for t in range(1, 12)]
  for lag in (0, 3, 7.4):
    line = sensing.init_delay()
    for t, f in enumerate(fs):
      line, out = sensing.delay(line, f, lag)
      want = fs[t - round(lag)] if t >= round(lag) else jnp.zeros(3)
      np.testing.assert_array_equal(np.asarray(out), np.asarray(want))


def test_bias_is_added_to_the_estimate_in_the_world_frame():
  p = params_lib.make(noise_std=0.0, bias_x=2.0, bias_y=-1.0)
  assert np.allclose(np.asarray(sensing.bias(p)), [2.0, -1.0, 0.0])


def test_joint_friction_is_the_gaz_model():
  spec = robot.panda()
  qd = np.linspace(-0.3, 0.3, 7)
  p1, p2, p3 = (np.array(v) for v in robot.GAZ_FRICTION)
  sig = lambda x: 1.0 / (1.0 + np.exp(-x))
  want = -0.7 * (p1 * sig(p2 * (qd + p3)) - p1 * sig(p2 * p3))
  np.testing.assert_allclose(np.asarray(controller.joint_friction(spec, jnp.asarray(qd), 0.7)),
                             want, rtol=1e-5, atol=1e-7)
  assert np.allclose(np.asarray(controller.joint_friction(spec, jnp.zeros(7), 1.0)), 0.0,
                     atol=1e-7)  # no torque at rest


def test_maze_family_keeps_the_length_and_sets_width_and_radii(maze_path):
  base = catalog.geometry(maze_path)
  member = catalog.geometry(maze_path, (), 0.040, 0.6)
  assert math.isclose(member.length, base.length, rel_tol=1e-12)
  assert member.channel_width == 0.040
  fam = catalog.family(maze_lib.load(maze_path), 0.040, 0.6)
  assert [s.radius for s in fam.segments if s.kind == "arc"] == [pytest.approx(0.048)]
  # The side walls' centre lines lie w/2 + t/2 either side of the entry.
  left, right = member.walls[0, :2], member.walls[len(member.walls) // 2 - 1, :2]
  assert np.linalg.norm(member.entry - member.walls[-1, :2]) > 0  # an entry cap exists
  with pytest.raises(maze_lib.MazeError, match="arc_scale"):
    catalog.geometry(maze_path, (), None, 3.0)


@pytest.mark.parametrize("field, value", [("latency", -1.0), ("latency", 40.0),
                                          ("joint_friction", -0.1)])
def test_bad_values_are_refused_naming_the_field(field, value):
  with pytest.raises(params_lib.ParamsError, match=f"^{field}:"):
    params_lib.make(**{field: value})
