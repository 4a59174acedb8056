"""The control step as a flat list of stages, one signature each (in the spirit of MJX's
``forward.py``): every stage is ``(s: Step, inp: Inputs) -> Step``.

``Inputs`` is what a step reads and never writes (as MJX's ``Model``): the static config, the
model with the instance's world, the world, the ``Params`` and the planner's ring-buffer
slot. ``Step`` is the step's working state (as MJX's ``Data``): the rollout state the step
started from and every quantity a stage has made so far. ``rollout.control_step`` runs
``Stages.sequence`` in order, each under ``jax.named_scope(stage.name)`` (profiles and the
stage table of docs/BENCHMARKS.md name them):

  kinematics -> sensing -> delay -> metrics -> planning -> stiffness -> energy_tank ->
  torque_law -> limits -> joint_friction -> physics

Two functions are not stages but the physics under them, which the C backend
(``loop/backend_c``) swaps: ``Stages.physics`` (m, d) -> d, the step of the world, and
``Stages.true_force`` (m, d, peg_geom) -> (3,), N, the contact force on the peg read for
evaluation (metrics, energy port, trace).

Static switches (``Stages.unused``): terms that are exact zeros for every instance of a
batch cost nothing. ``unused_terms(params)`` names the ``Params`` terms at their zero
default over a whole concrete batch (and ``instance_lags`` where the lags are one for the
batch); ``rollout.for_batch`` adds them. A switched-off term gives the same numbers as the
general path at that default (tests/test_stages.py):

  joint_friction  Params.joint_friction = 0: no friction torque (qfrc_applied stays 0)
  latency         Params.latency rounds to 0: no delay line (the planner sees f_filt)
  bias            Params.bias_x = bias_y = payload_error = 0: no bias added to the
                  estimate, no gravity-compensation error in the torque law
  tank            Params.tank = 0: the tank only observed (K = K_new, no limit computed)
  instance_lags   Params.h and Params.m one value for the whole batch (an unbatched Params,
                  or a batch whose lanes all have the same): ``rollout.advance`` passes
                  them outside ``vmap`` (``Lockstep``), so the planner reads x_{t-h} and
                  x_{t-m} at one index for the batch (bit for bit the same positions)
  ledger          (never from Params; a caller's choice) no energy ledger; with ``tank``
                  also off the energy stage is skipped and the ``e_*`` metrics keep their
                  initial values (0; tank_low inf)

A ``Stages`` is static and hashable, part of the compiled program's config:
``stages.swap(sensing=f)`` replaces one stage's function, which is how scripts/benchmark.py
and scripts/bench_stages.py measure what each one costs.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from mjx_explorer import params as params_lib
from mjx_explorer import pytree
from mjx_explorer.control import controller
from mjx_explorer.control import energy as energy_lib
from mjx_explorer.control import impedance
from mjx_explorer.control import kinematics as kinematics_lib
from mjx_explorer.control import sensing as sensing_lib
from mjx_explorer.loop import metrics as metrics_lib
from mjx_explorer.planning import modes as modes_lib
from mjx_explorer.planning import select


TERMS = ("joint_friction", "latency", "bias", "tank", "instance_lags", "ledger")
"""Terms a static switch can turn off (``Stages.unused``; the module docstring)."""
PARAM_TERMS = TERMS[:5]
"""The terms ``unused_terms`` reads from ``Params`` (the ledger is a caller's choice)."""


@pytree.dataclass
class Lockstep:
  """What every instance of a lockstep batch shares in one step, made outside ``vmap``
  (``rollout.advance``), so that the planner's reads of its position history (x_{t-h} of
  Eq. 18, x_{t-m} of Algorithm 2, the robust planner's fixed lags: ``planning.state.past``)
  take one index for the whole batch: a dynamic slice of the batched (B, L + 1, D) buffer.
  With a per-instance index each read is a gather, which XLA's cost model charges the whole
  (L + 1, D) buffer of every instance (32 KB per read at L = 4000, D = 2: the stage table of
  docs/BENCHMARKS.md). The positions read are the same, bit for bit (tests/test_stages.py).

  Attributes:
    count: int32, the planner step count of every instance (``init_batch`` starts all at 0
      and ``advance`` steps them together; the same premise as the shared ring-buffer slot).
    h, m: ``Params.h`` and ``Params.m`` of the whole batch (unbatched scalars), where a
      batched ``Params`` has one value in every lane (the ``instance_lags`` switch); None:
      the instance's own (an unbatched ``Params`` is one for the batch already).
  """

  count: jax.Array
  h: Any = None
  m: Any = None

  def planner(self, state: Any) -> Any:
    """The planner state with the shared count (the value every lane has)."""
    return state.replace(count=jnp.asarray(self.count, state.count.dtype))

  def params(self, params: params_lib.Params) -> params_lib.Params:
    """``params`` with the batch's one h and m, where shared."""
    if self.h is None:
      return params
    return params.replace(h=self.h, m=self.m)


@dataclasses.dataclass(frozen=True)
class Inputs:
  """What one control step of one instance reads and never writes.

  Attributes:
    cfg: the static ``rollout.RolloutConfig``. spec: its ``robot.RobotSpec``. ids: the
    scene's ``scene.Ids``. m: the MJX model with the instance's world (``scene.with_world``).
    world: the instance's ``scene.World``. params: its ``Params``. slot: the planner's
    ring-buffer slot of this step (lockstep batch) or None (``planning.state.record``).
    lockstep: the batch's shared planner count and lags (``Lockstep``), or None (each
    instance reads its history at its own index).
  """

  cfg: Any
  spec: Any
  ids: Any
  m: mjx.Model
  world: Any
  params: params_lib.Params
  slot: Any = None
  lockstep: Any = None

  @property
  def dt(self) -> float:
    return self.cfg.dt

  @property
  def n(self) -> int:
    return self.spec.n_dof

  @property
  def stages(self) -> "Stages":
    return self.cfg.stages

  def off(self, term: str) -> bool:
    """Whether ``term`` (``TERMS``) is switched off for this compiled program."""
    return term in self.cfg.stages.unused


@pytree.dataclass
class Step:
  """One control step in the making: the state it started from and what the stages made.

  Attributes:
    prev: the ``rollout.State`` at the step's start (read only).
    d: MJX data (``physics`` writes the next one; ``limits``/``joint_friction`` its inputs).
    key: the PRNG key after this step's draw. f_filt: (3,) filtered estimate, N.
    f_delay: the delay line of estimates. f_seen: (3,) the estimate the planner sees, N.
    f_true: (3,) true contact force on the peg, N (evaluation only).
    acc: the metrics accumulator. planner: the planner state after planning.
    tcp: ``kinematics.TcpState``. basis: (3, 3) self-tuning basis U (Eq. 9).
    motion: (3,) x_d,t - x_d,t-1, m. x_des: (3,) desired position, m.
    k, damp: (3, 3) stiffness N/m and damping N s/m of the step (Eq. 9-12; K after the tank).
    energy: ``energy.EnergyState``. f_c: (3,) Cartesian force (Eq. 3), N.
    tau: (n,) joint torque (Eq. 1-2, then limited), N m. friction: (n,) joint friction
    torque to apply, N m (None: none).
  """

  prev: Any
  d: mjx.Data
  key: jax.Array
  f_filt: jax.Array
  f_delay: Any
  acc: metrics_lib.Accumulator
  planner: Any
  basis: jax.Array
  energy: Any
  f_seen: Any = None
  f_true: Any = None
  tcp: Any = None
  motion: Any = None
  x_des: Any = None
  k: Any = None
  damp: Any = None
  f_c: Any = None
  tau: Any = None
  friction: Any = None


def begin(state: Any) -> Step:
  """The ``Step`` of a ``rollout.State`` before any stage ran."""
  return Step(prev=state, d=state.d, key=state.key, f_filt=state.f_filt, f_delay=state.f_delay,
              acc=state.acc, planner=state.planner, basis=state.basis, energy=state.energy)


# ----------------------------------------------------------------------------- the stages


def kinematics(s: Step, inp: Inputs) -> Step:
  """Tcp pose, velocity, Jacobian and the one damped Gram matrix of the step."""
  return s.replace(tcp=kinematics_lib.tcp_state(inp.spec, inp.m, s.d, inp.ids.tcp_site,
                                                inp.ids.peg_body, inp.params.pinv_damping))


def sensing(s: Step, inp: Inputs) -> Step:
  """The filtered force estimate from joint torques only: noise, pinv(J^T), bias, low-pass."""
  key, k_noise = jax.random.split(s.key)
  f_filt = sensing_lib.sense(k_noise, s.f_filt, s.tcp, sensing_lib.tau_ext(s.d, inp.n),
                             inp.params, inp.dt, with_bias=not inp.off("bias"))
  return s.replace(key=key, f_filt=f_filt, f_seen=f_filt)


def delay(s: Step, inp: Inputs) -> Step:
  """What the planner (and the log) sees: the estimate ``Params.latency`` steps old."""
  if inp.off("latency"):
    return s
  f_delay, f_seen = sensing_lib.delay(s.f_delay, s.f_filt, inp.params.latency)
  return s.replace(f_delay=f_delay, f_seen=f_seen)


def metrics(s: Step, inp: Inputs) -> Step:
  """The true contact force (evaluation only), the outcome of the pose reached so far and
  the metrics of the step (``metrics.update``)."""
  f_true = inp.stages.true_force(inp.m, s.d, inp.ids.peg_geom)
  x, prev = s.tcp.x, s.prev
  n = prev.planner.x_des.shape[-1]  # 2 (planar) or 3 (3-D maze): static
  success = metrics_lib.past_exit(inp.world, x[:n])
  error = prev.planner.mode == modes_lib.ERROR
  acc = metrics_lib.update(s.acc, x[:n], prev.planner.x_des, s.f_seen[:n], f_true[:n],
                           prev.planner.mode, success, error,
                           prev.acc.steps >= inp.cfg.n_steps, f_est3=s.f_seen)
  return s.replace(f_true=f_true, acc=acc)


def planning(s: Step, inp: Inputs) -> Step:
  """Algorithms 1-2 and the FSM; a finished instance holds x_d. On D-vectors, D the planner
  state's (static): the planar problem x[:2], f[:2] on a planar maze (the paper), the full
  x and f in a 3-D maze (``world.scene3d``; docs/MAZES_3D.md). In a lockstep batch
  (``inp.lockstep``) the planner runs on the batch's shared count (and lags), the same
  values as each instance's own: its history reads are then one index for the batch."""
  old = s.prev.planner
  n = old.x_des.shape[-1]  # 2 (planar: x, y) or 3 (3-D maze): static
  state, params = old, inp.params
  if inp.lockstep is not None:
    state, params = inp.lockstep.planner(old), inp.lockstep.params(params)
  planned = select.plan_step(inp.cfg.planner, state, s.tcp.x[:n], s.f_seen[:n], params,
                             inp.dt, inp.slot)
  # Only x_d, the mode and the bounce count are frozen: selecting the whole state would
  # copy the position ring buffer every step.
  done = s.acc.done
  return s.replace(planner=planned.replace(
      x_des=jnp.where(done, old.x_des, planned.x_des),
      mode=jnp.where(done, old.mode, planned.mode),
      n_bounces=jnp.where(done, old.n_bounces, planned.n_bounces)))


def stiffness(s: Step, inp: Inputs) -> Step:
  """The self-tuning impedance (Eq. 9-12) along the motion x_d,t - x_d,t-1."""
  planar = s.planner.x_des.shape[-1] == 2  # static: a 3-D maze's x_d has its own z
  motion = s.planner.x_des - s.prev.planner.x_des
  if planar:
    motion = jnp.concatenate([motion, jnp.zeros(1)])
  basis = impedance.motion_basis(motion, s.basis)
  k, damp = impedance.stiffness_damping(basis, inp.params.k_max, inp.params.k_min,
                                        inp.params.zeta)
  x_des = (jnp.concatenate([s.planner.x_des, inp.world.z_des[None]]) if planar  # "floor_gap"
           else s.planner.x_des)
  return s.replace(motion=motion, basis=basis, k=k, damp=damp, x_des=x_des)


def energy_tank(s: Step, inp: Inputs) -> Step:
  """The energy ledger and the tank's limit on the change of K (``control.energy``;
  ``Params.tank``: K_new if 0), and the passivity observer's sums."""
  tank, ledger = not inp.off("tank"), not inp.off("ledger")
  if not (tank or ledger):
    return s
  x, v, dt = s.tcp.x, s.tcp.v, inp.dt
  k, energy, led = energy_lib.step(
      s.energy, inp.params, s.k, s.damp, s.x_des - x, s.motion / dt - v, s.motion, s.f_true,
      v, dt, s.prev.planner.count == 0, tank=tank)
  acc = metrics_lib.update_energy(s.acc, led) if ledger else s.acc
  return s.replace(k=k, energy=energy, acc=acc)


def torque_law(s: Step, inp: Inputs) -> Step:
  """Eq. 3 (Cartesian force and moment), the null-space posture and Eq. 1-2 with the
  robot's bias-force compensation, short of the gravity-compensation error
  (``Params.payload_error``: its weight (0, 0, -payload_error G) at the tcp, through J^T,
  is what the compensation misses; switched off with the ``bias`` term)."""
  tcp, d, n, p = s.tcp, s.d, inp.n, inp.params
  f_c = impedance.cartesian_force(s.k, s.damp, s.x_des, tcp.x, s.motion / inp.dt, tcp.v)
  moment = controller.rotational_moment(tcp, inp.world.rot_des, p.k_rot, p.zeta_rot)
  posture = (controller.null_space_torque(tcp, d.qpos[:n], d.qvel[:n], inp.world.q_null,
                                          p.k_null) if inp.spec.has_rotation else None)
  tau = controller.joint_torque(inp.spec, tcp, f_c, moment, posture, d.qfrc_bias[:n])
  if not inp.off("bias"):
    tau = tau + tcp.jac[:3].T @ payload_weight(p)
  return s.replace(f_c=f_c, tau=tau)


def payload_weight(params: params_lib.Params) -> jax.Array:
  """The unmodelled weight of the gravity-compensation error (3,), N: (0, 0, -payload_error G)."""
  w = -params_lib.G * jnp.asarray(params.payload_error, jnp.float32)
  return jnp.stack([jnp.zeros_like(w), jnp.zeros_like(w), w])


def limits(s: Step, inp: Inputs) -> Step:
  """The torque-rate and torque limits against the last command."""
  return s.replace(tau=controller.limit_torque(inp.spec, s.tau, s.d.ctrl[:inp.n], inp.dt))


def joint_friction(s: Step, inp: Inputs) -> Step:
  """The joint friction (``Params.joint_friction``) that opposes the motion."""
  if inp.off("joint_friction"):
    return s
  return s.replace(friction=controller.joint_friction(inp.spec, s.d.qvel[:inp.n],
                                                      inp.params.joint_friction))


def physics(s: Step, inp: Inputs) -> Step:
  """The command applied (ctrl; the friction as qfrc_applied) and one step of the world
  (``Stages.physics``: ``mjx.step``, or none on the C backend)."""
  n, d = inp.n, s.d
  fields = {"ctrl": d.ctrl.at[:n].set(s.tau)}
  if s.friction is not None:
    fields["qfrc_applied"] = d.qfrc_applied.at[:n].set(s.friction)
  return s.replace(d=inp.stages.physics(inp.m, d.replace(**fields)))


@dataclasses.dataclass(frozen=True)
class Stage:
  """One stage: its ``named_scope`` and its function (s, inp) -> s."""

  name: str
  fn: Callable[[Step, Inputs], Step]


SEQUENCE: tuple[Stage, ...] = tuple(Stage(f.__name__, f) for f in (
    kinematics, sensing, delay, metrics, planning, stiffness, energy_tank, torque_law,
    limits, joint_friction, physics))
"""The explorer's control step as the paper describes it (and the ledger beyond it)."""


@dataclasses.dataclass(frozen=True)
class Stages:
  """The stages of ``control_step`` and the physics under them.

  Attributes:
    sequence: the stages in order (``SEQUENCE``).
    physics: (m, d) -> d, one step of the world (``mjx.step``).
    true_force: (m, d, peg_geom) -> contact force on the peg (3,), N (evaluation only).
    unused: the ``TERMS`` switched off for every instance of the batch.
  """

  sequence: tuple[Stage, ...] = SEQUENCE
  physics: Callable = mjx.step
  true_force: Callable = sensing_lib.true_contact_force
  unused: frozenset = frozenset()

  def __post_init__(self):
    bad = sorted(set(self.unused) - set(TERMS))
    if bad:
      raise ValueError(f"unused: unknown terms {bad} (known: {', '.join(TERMS)})")

  @property
  def names(self) -> tuple[str, ...]:
    return tuple(st.name for st in self.sequence)

  def swap(self, **fns: Callable) -> "Stages":
    """These stages with the named stages' functions replaced (same order and scopes)."""
    unknown = sorted(set(fns) - set(self.names))
    if unknown:
      raise ValueError(f"unknown stages {unknown} (stages: {', '.join(self.names)})")
    return dataclasses.replace(self, sequence=tuple(
        Stage(st.name, fns.get(st.name, st.fn)) for st in self.sequence))

  def without(self, *terms: str) -> "Stages":
    """These stages with ``terms`` switched off too."""
    return dataclasses.replace(self, unused=frozenset(self.unused) | frozenset(terms))


DEFAULT = Stages()
"""The explorer as the paper describes it (every term computed)."""


def run_sequence(stages: Stages, s: Step, inp: Inputs) -> Step:
  """The stages in order, each under its ``jax.named_scope``."""
  for st in stages.sequence:
    with jax.named_scope(st.name):
      s = st.fn(s, inp)
  return s


def _all_zero(x: Any) -> bool:
  if isinstance(x, jax.core.Tracer):
    return False
  return bool(np.all(np.asarray(x) == 0.0))


def _one_value(x: Any) -> bool:
  if isinstance(x, jax.core.Tracer):
    return False
  a = np.asarray(x)
  return bool(np.all(a == a.flat[0])) if a.size else True


def unused_terms(params: params_lib.Params) -> frozenset:
  """The ``Params`` terms at their zero default in every instance of a concrete (possibly
  batched) ``Params``: joint friction 0, latency rounding to 0, bias and payload error 0,
  tank off; and ``instance_lags`` where h and m each have one value in every instance.
  Traced params (under ``jit``/``grad``) give none: a term one differentiates stays on."""
  out = set()
  if _one_value(params.h) and _one_value(params.m):
    out.add("instance_lags")
  if _all_zero(params.joint_friction):
    out.add("joint_friction")
  if not isinstance(params.latency, jax.core.Tracer) and bool(
      np.all(np.round(np.asarray(params.latency)) == 0.0)):
    out.add("latency")
  if _all_zero(params.bias_x) and _all_zero(params.bias_y) and _all_zero(params.payload_error):
    out.add("bias")
  if not isinstance(params.tank, jax.core.Tracer) and bool(
      np.all(np.asarray(params.tank) <= 0.5)):
    out.add("tank")
  return frozenset(out)
