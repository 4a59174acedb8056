"""Closed-loop rollout: sensing -> planner FSM -> self-tuning impedance -> torques -> MJX step.

One control step at 1 kHz (Sec. IV-A) for one instance is ``control_step``; a batch of
instances, each with its own maze (``scene.World``), ``Params`` and PRNG key, runs
``vmap(control_step)`` inside ``lax.scan`` blocks. Without a trace, blocks repeat in a
``lax.while_loop`` until every instance has an outcome or the time is up; with a trace,
a nested scan records every ``trace_every``-th step.

Timing: MJX computes the kinematics, bias forces and constraint forces of the state it
integrates from, so the controller at step t reads the quantities of the state the last
physics step started from: one control period (1 ms) of sensing latency, as a real
1 kHz loop has.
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
from mjx_explorer.control import energy as energy_lib
from mjx_explorer.control import impedance
from mjx_explorer.control import sensing
from mjx_explorer.loop import metrics as metrics_lib
from mjx_explorer.loop import stages as stages_lib
from mjx_explorer.planning import fsm as planner_lib
from mjx_explorer.planning import select
from mjx_explorer.world import robot as robot_lib
from mjx_explorer.world import scene as scene_lib
from mjx_explorer.world import window as window_lib


BACKENDS = ("mjx", "c")
"""Physics backends of a rollout (``RolloutConfig.backend``)."""


@dataclasses.dataclass(frozen=True)
class RolloutConfig:
  """Static rollout options (one compiled program per config).

  Attributes:
    scene: the scene (robot, wall and clutter slots).
    duration: time limit of an episode, s; reaching it without an outcome is a timeout.
    trace_every: record every k-th control step (0: no trace, metrics only).
    block: control steps per scan block between the "all done?" checks.
    planner: ``"paper"`` (the literal Algorithms 1-2 and FSM), ``"robust"`` (the robust
      variant of ``planning.robust``) or ``"switch"`` (both, chosen per instance by the
      traced ``Params.variant``: one compiled program serves a comparison sweep).
    temperature: the planner logic's temperature (None: the exact logic; ``select.init_for``).
    stages: the functions of ``control_step``'s stages (``loop/stages.py``).
    backend: the physics under the one controller and planner: ``"mjx"`` (the whole loop
      one XLA program: ``advance``) or ``"c"`` (experimental: MuJoCo C on the host's
      threads, ``control_step`` one jitted call per step on C's fields; ``loop/backend_c``).
      ``loop.runner.Runner`` runs either; ``advance``/``rollout`` are the MJX program.
  """

  scene: scene_lib.SceneConfig = scene_lib.SceneConfig()
  duration: float = 60.0
  trace_every: int = 0
  block: int = 500
  planner: str = "paper"
  temperature: float | None = None
  stages: stages_lib.Stages = stages_lib.DEFAULT
  backend: str = "mjx"

  def __post_init__(self):
    if self.backend not in BACKENDS:
      raise ValueError(f"backend: unknown {self.backend!r} (choose {' or '.join(BACKENDS)})")

  @property
  def dt(self) -> float:
    return self.scene.timestep

  @property
  def n_steps(self) -> int:
    return int(round(self.duration / self.dt))


@pytree.dataclass
class State:
  """Per-instance rollout state."""

  d: mjx.Data
  planner: planner_lib.PlannerState
  basis: jax.Array      # (3, 3) self-tuning basis U (Eq. 9)
  f_filt: jax.Array     # (3,) filtered force estimate, N
  key: jax.Array
  acc: metrics_lib.Accumulator
  window: window_lib.Slots | None = None  # the wall window's slots (SceneConfig.window)
  f_delay: jax.Array | None = None  # (MAX_LATENCY + 1, 3) delay line of estimates, N
  energy: energy_lib.EnergyState | None = None  # last K and the energy tank (control.energy)


@pytree.dataclass
class TraceRow:
  """One recorded control step (per instance)."""

  t: jax.Array         # s
  x: jax.Array         # (3,) tcp position, m
  x_des: jax.Array     # (2,) desired position, m
  f_est: jax.Array     # (2,) filtered force estimate the planner saw, N
  f_true: jax.Array    # (2,) true contact force on the peg, N
  mode: jax.Array      # int32
  u1: jax.Array        # (3,) principal stiffness axis (motion vector)


def dim(world: scene_lib.World) -> int:
  """The planner's vector size: 2 on a planar maze (x, y; the paper), 3 in a 3-D maze
  (``world.scene3d``: its ``heading`` is a 3-vector). Static (an array shape)."""
  return world.heading.shape[-1]


def init_state(cfg: RolloutConfig, m: mjx.Model, world: scene_lib.World,
               key: jax.Array) -> State:
  """The state at t = 0 of one instance."""
  m_i = scene_lib.with_world(m, world)
  d = scene_lib.init_data(m_i, world)
  d = mjx.forward(m_i, d)
  x0 = world.x0
  return State(
      d=d, planner=select.init_for(cfg.planner, x0[:dim(world)], world.heading,
                                   cfg.temperature),
      basis=impedance.initial_basis(world.heading[:2]), f_filt=jnp.zeros(3), key=key,
      acc=metrics_lib.init(x0, dim(world)), window=window_lib.slots_of(world) if cfg.scene.window else None,
      f_delay=sensing.init_delay(), energy=energy_lib.init())


def control_step(cfg: RolloutConfig, m: mjx.Model, world: scene_lib.World,
                 params: params_lib.Params, state: State, slot: Any = None,
                 lockstep: stages_lib.Lockstep | None = None) -> tuple[State, TraceRow]:
  """One 1 kHz control period of one instance (pure; vmap over instances).

  The stages of ``cfg.stages`` (``loop/stages.py``) in order, each ``(step, inputs) ->
  step`` under its ``jax.named_scope``: kinematics -> sensing -> delay -> metrics (outcome
  of the pose reached so far) -> planning -> stiffness -> energy_tank -> torque_law ->
  limits -> joint_friction -> physics.

  ``slot``: the planner's ring-buffer slot of this step when the caller steps a whole batch
  in lockstep (``advance``), else None (see ``planning.state.record``); ``lockstep``: the
  batch's shared planner count and lags of that step (``stages.Lockstep``, ``lockstep``),
  else None (each instance reads its position history at its own index).
  """
  inp = stages_lib.Inputs(cfg=cfg, spec=robot_lib.get(cfg.scene.robot),
                          ids=scene_lib.ids(cfg.scene), m=scene_lib.with_world(m, world),
                          world=world, params=params, slot=slot, lockstep=lockstep)
  s = stages_lib.run_sequence(cfg.stages, stages_lib.begin(state), inp)
  n = dim(world)
  row = TraceRow(t=s.d.time, x=s.tcp.x, x_des=s.planner.x_des, f_est=s.f_seen[:n],
                 f_true=s.f_true[:n], mode=s.planner.mode, u1=s.basis[:, 0])
  return State(d=s.d, planner=s.planner, basis=s.basis, f_filt=s.f_filt, key=s.key,
               acc=s.acc, window=state.window, f_delay=s.f_delay, energy=s.energy), row


def for_batch(cfg: RolloutConfig, params: params_lib.Params) -> RolloutConfig:
  """``cfg`` with the static switches of a concrete batch's ``Params``: the terms at their
  zero default in every instance cost nothing, and lags that are one for the batch are read
  at one index (``stages.unused_terms``); same numbers."""
  unused = stages_lib.unused_terms(params)
  if unused <= cfg.stages.unused:
    return cfg
  return dataclasses.replace(cfg, stages=cfg.stages.without(*unused))


def params_axes(params: params_lib.Params) -> Any:
  """vmap axis of a ``Params``: 0 if its leaves are batched, None if one set serves all."""
  return 0 if jnp.ndim(params.k_max) > 0 else None


def lockstep(cfg: RolloutConfig, params: params_lib.Params,
             planner: planner_lib.PlannerState) -> stages_lib.Lockstep:
  """What the lanes of a lockstep batch share in one step (``stages.Lockstep``), outside
  ``vmap``: the planner count of lane 0 (every lane's: ``advance``'s premise), and, where a
  batched ``Params`` has one h and one m for the batch (the ``instance_lags`` switch,
  ``for_batch``), lane 0's h and m. ``planner``: the batched planner state."""
  count = planner.count[0]
  if params_axes(params) == 0 and "instance_lags" in cfg.stages.unused:
    return stages_lib.Lockstep(count=count, h=params.h[0], m=params.m[0])
  return stages_lib.Lockstep(count=count)


@pytree.dataclass
class Result:
  """Final batched state and the optional trace (time-major: (T, B, ...))."""

  state: State
  trace: Any


def init_batch(cfg: RolloutConfig, m: mjx.Model, worlds: scene_lib.World,
               keys: jax.Array) -> State:
  """Initial states of a batch (leading axis of ``worlds`` and ``keys``)."""
  return jax.vmap(init_state, in_axes=(None, None, 0, 0))(cfg, m, worlds, keys)


def advance(cfg: RolloutConfig, m: mjx.Model, worlds: scene_lib.World,
            params: params_lib.Params, state: State, n_steps: int,
            observe: Callable[[State, TraceRow], Any] | None = None) -> Result:
  """Advances a batch by ``n_steps`` control steps (static); jit this.

  Without a trace the steps run in blocks of ``cfg.block`` inside a ``while_loop`` that
  stops early once every instance has its outcome. With ``cfg.trace_every`` = k, every
  k-th step is recorded (``n_steps`` must be a multiple of k): its ``TraceRow``, or
  ``observe(state, row)`` of each instance (the state after that step) when given.

  Args:
    cfg: static rollout config. m: the scene's MJX model (unbatched).
    worlds: batched ``World``. params: one ``Params`` for all, or batched.
    state: batched ``State``. Every instance must have the same planner step count (true
      for states from ``init_batch`` advanced together, as every caller here does): the
      history is written at one slot shared by the batch (``planning.state.record``) and
      read at one index for the batch (``lockstep``; per instance where the lags are).
      With ``instance_lags`` in ``cfg.stages.unused``, a batched ``params`` must have one h
      and one m in every lane (``for_batch`` switches it only then).
    observe: what a trace records of one instance, a pytree; static (part of the program:
      pass a module-level function, not a fresh lambda per call). Needs ``cfg.trace_every``.
  """
  if observe is not None and cfg.trace_every <= 0:
    raise ValueError("observe needs cfg.trace_every > 0 (the steps it records)")
  step = jax.vmap(lambda w, p, s, slot, shared: control_step(cfg, m, w, p, s, slot, shared),
                  in_axes=(0, params_axes(params), 0, None, None))

  ids = scene_lib.ids(cfg.scene)
  refresh = jax.vmap(lambda slots, walls, xy: window_lib.refresh(
      slots, walls, xy, ids.wall_geoms, cfg.scene.window_reach()))

  def one(s, _):
    # Every instance of a batch has the same planner count (all start at 0 in `init_batch`
    # and step together), so the ring-buffer slot is one unbatched index: an in-place write,
    # and the history's reads take one index for the batch too (``lockstep``).
    slot = s.planner.count[0] % s.planner.history.shape[1]
    shared = lockstep(cfg, params, s.planner)
    if s.window is None:
      return step(worlds, params, s, slot, shared)
    s, row = step(worlds.replace(**s.window.fields()), params, s, slot, shared)
    # The wall window: every window_every steps (one count for the whole batch, so a real
    # branch, not a select), the slots take the walls nearest each peg.
    due = s.planner.count[0] % cfg.scene.window_every == 0
    xy = s.d.site_xpos[:, ids.tcp_site, :2]
    slots = jax.lax.cond(due, lambda w: refresh(w, worlds.walls, xy), lambda w: w, s.window)
    return s.replace(window=slots), row

  if cfg.trace_every > 0:
    def chunk(s, _):
      s, rows = jax.lax.scan(one, s, None, length=cfg.trace_every)
      last = jax.tree_util.tree_map(lambda r: r[-1], rows)
      return s, (last if observe is None else jax.vmap(observe)(s, last))
    state, trace = jax.lax.scan(chunk, state, None, length=n_steps // cfg.trace_every)
    return Result(state=state, trace=trace)

  n_blocks = -(-n_steps // cfg.block)

  def block(carry):
    i, s = carry
    s, _ = jax.lax.scan(lambda c, _: (one(c, None)[0], None), s, None, length=cfg.block)
    return i + 1, s

  def running(carry):
    i, s = carry
    return (i < n_blocks) & ~jnp.all(s.acc.done)

  _, state = jax.lax.while_loop(running, block, (jnp.int32(0), state))
  return Result(state=state, trace=None)


def rollout(cfg: RolloutConfig, m: mjx.Model, worlds: scene_lib.World,
            params: params_lib.Params, keys: jax.Array) -> Result:
  """A whole episode of a batch in one traced program (init + ``cfg.n_steps``); jit this."""
  return advance(cfg, m, worlds, params, init_batch(cfg, m, worlds, keys), cfg.n_steps)


def metrics(cfg: RolloutConfig, result: Result) -> dict[str, np.ndarray]:
  """Host-side per-instance metrics of a finished rollout."""
  return state_metrics(result.state, cfg.dt)


def segment_stop(k: int, done_at: int | None, all_done: bool, segment_steps: int, dt: float,
                 hold: float | None) -> tuple[int | None, bool]:
  """The runners' stopping rule after segment ``k`` (both backends' ``Runner.run``):
  ``(done_at, stop)``, ``done_at`` the first segment after which every lane had its outcome
  (None until then) and ``stop`` once they have held it for ``hold`` s (None: 0, stop at
  once)."""
  if not all_done:
    return done_at, False
  done_at = k if done_at is None else done_at
  return done_at, (k - done_at) * segment_steps * dt >= (hold or 0.0)


def state_metrics(state: State, dt: float, gather: Callable | None = None,
                  batch: int | None = None) -> dict[str, np.ndarray]:
  """``metrics.summarize`` of a (batched) state, then ``window_overflow``: the refreshes of the
  wall window at which a wall within reach found no slot, int32 (0 without a window; reported,
  never hidden). The one copy of both for ``metrics`` and ``runner.Runner.run``.

  ``gather``: host copy of a tree (``sharding.gather`` for a sharded state; None: the arrays
  as they are); ``batch``: keep the first ``batch`` instances (drops a runner's padded
  lanes), None for all.
  """
  gather = gather or (lambda tree: tree)
  keep = (lambda x: x) if batch is None else (lambda x: x[:batch])
  acc, n_bounces = jax.tree_util.tree_map(keep, gather((state.acc, state.planner.n_bounces)))
  met = metrics_lib.summarize(acc, n_bounces, dt)
  met["window_overflow"] = (np.zeros(np.shape(acc.outcome), np.int32) if state.window is None
                            else keep(np.asarray(gather(state.window.overflow))))
  return met
