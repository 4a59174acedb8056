"""MuJoCo C physics under the JAX controller and planner (``RolloutConfig.backend = "c"``).

EXPERIMENTAL (issue 25): in free space the trajectory equals MJX's (within 1e-6 m over 1 s,
tests/test_backend_c.py), and one step from the same state in contact gives the same
constraint forces. Over whole runs the equivalence sweeps fail (scripts/backend_equivalence.py,
docs/BENCHMARKS.md "C physics backend"): on 24 pegs narrowly (6 outcomes changed, the 1 um
shifts 6 and 5); on 48 Panda systematically (9 against 2: the stiff profile jams on maze 1's
arc on C and slides on MJX). The cause is MJX's contact set near zero distance, not this
path (docs/BENCHMARKS.md "Why they part": MJX's capsule-box collision drops grazing contacts
that C finds, in float64 too; capsule-capsule contacts flip by float32 rounding). MJX stays
the default (``study.configs.default_backend``).

What is computed where, per 1 ms control step of a batch of B instances:

- **MuJoCo C** (``mujoco.batch.Batch``, persistent, on a thread pool): ``mj_step`` of every
  instance on its own compiled model (``scene.c_spec``: its maze walls, clutter and contact
  values compiled in, plus a net-force contact sensor on the peg). One step computes the
  kinematics, ``cdof`` and ``subtree_com``, the bias forces ``qfrc_bias``, the contacts and
  the constraint solution ``qfrc_constraint``, the sensor, then integrates (Euler). After
  it, as after ``mjx.step``, ``qpos``/``qvel`` are the new state and the derived fields
  those of the state the step started from (the loop's 1 ms of sensing latency).
- **JAX** (one jitted call, vmapped over the batch): ``rollout.control_step`` itself, the
  one controller, sensing and planner path, with two stages swapped: ``physics`` is the
  identity (C steps afterwards) and ``true_force`` reads the contact sensor. Its
  ``mjx.Data`` is assembled from the C fields (qpos, qvel, ctrl, site_xpos, site_xmat,
  subtree_com, cdof, qfrc_bias, qfrc_constraint), so the tcp Jacobian is ``mjx.jac`` on
  C's ``cdof``; float32, as in MJX. Out come the torque command (``ctrl``) and the joint
  friction (``qfrc_applied``), and the controller state (planner, filter, delay line,
  energy tank, metrics) that stays on the JAX side.
- **Host** (Python): float64 C views -> JAX and back, once per step; the "all done?" test
  every ``RolloutConfig.block`` steps; progress per segment. From ``PIPELINE_MIN_BATCH``
  lanes on (``Runner(parts=...)``), the batch runs as two halves, each with its own C batch
  and JAX state, the JAX step of one half beside the C step of the other (the same results).

Every observable of the MJX rollout is there (the force estimate from joint torques with
noise, bias, low-pass and delay; joint friction; metrics and outcomes; the energy ledger;
the true contact force, from the sensor). Not supported, each refused in one line
(``refusal``): the wall window, a custom physics stage, ``observe`` functions (they read
MJX data). The differentiable rollout (``loop/differentiable``) and ``rollout.advance``
are MJX programs; a device mesh does not apply (C runs on the host's threads).
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import time
from typing import Any, Callable

import jax
import jax.numpy as jnp
import mujoco
import mujoco.batch
import numpy as np
from mujoco import mjx

from mjx_explorer import params as params_lib
from mjx_explorer.loop import metrics as metrics_lib
from mjx_explorer.loop import rollout as rollout_lib
from mjx_explorer.loop import stages as stages_lib
from mjx_explorer.world import robot as robot_lib
from mjx_explorer.world import scene as scene_lib

BACKENDS = rollout_lib.BACKENDS

FIELDS = ("qpos", "qvel", "ctrl", "site_xpos", "site_xmat", "subtree_com", "cdof",
          "qfrc_bias", "qfrc_constraint", "sensordata")
"""MjData fields the JAX step reads from MuJoCo C (``sensordata``: the peg's contact sensor)."""

SENSOR = "peg_contact"
"""Name of the net-force contact sensor on the peg in the C models."""

C_OPTIONS: dict[str, Any] = {}
"""``MjOption`` fields set on every C model after compiling (e.g. ``iterations``), beyond the
scene's MJCF; empty: the scene's options, the same as MJX's."""


def check_backend(backend: str) -> None:
  """Raises ValueError (one line) unless ``backend`` is one of ``BACKENDS``."""
  if backend not in BACKENDS:
    raise ValueError(f"backend: unknown {backend!r} (choose {' or '.join(BACKENDS)})")


def refusal(cfg: rollout_lib.RolloutConfig, observe: Callable | None = None) -> str | None:
  """Why the C backend cannot run ``cfg`` (one line), or None."""
  if cfg.scene.window:
    return ("backend 'c': the wall window (window > 0) is an MJX device-side optimisation; "
            "the C models hold every wall (set window = 0)")
  if cfg.stages.physics is not mjx.step:
    return "backend 'c': the physics stage is MuJoCo C's mj_step; a custom physics stage is refused"
  if observe is not None:
    return ("backend 'c': observe functions read MJX data, which the C path does not keep; "
            "trace with the default TraceRow (observe=None)")
  return None


# ----------------------------------------------------------------------------- C models


def c_model(config: scene_lib.SceneConfig, world: scene_lib.World) -> mujoco.MjModel:
  """One instance's C model: ``scene.c_spec`` plus a contact sensor on the peg that reads
  the net contact force in the world frame (3,), N, of every contact involving the peg."""
  spec = scene_lib.c_spec(config, world)
  spec.add_sensor(name=SENSOR, type=mujoco.mjtSensor.mjSENS_CONTACT,
                  objtype=mujoco.mjtObj.mjOBJ_GEOM, objname="peg",
                  # data: force; reduce: 3 = net force (world frame); one slot.
                  intprm=[1 << int(mujoco.mjtConDataField.mjCONDATA_FORCE), 3, 1])
  m = spec.compile()
  for k, v in C_OPTIONS.items():
    setattr(m.opt, k, v)
  return m


_MODELS: dict[tuple, mujoco.MjModel] = {}


def _world_key(config: scene_lib.SceneConfig, world: scene_lib.World) -> tuple:
  h = hashlib.sha1()
  for f in scene_lib.MODEL_FIELDS + scene_lib.SCREW_FIELDS:  # every field c_spec writes
    v = getattr(world, f)
    h.update(b"-" if v is None else np.ascontiguousarray(np.asarray(v, np.float64)).tobytes())
  return (config, h.hexdigest(), tuple(sorted(C_OPTIONS.items())))


def c_models(config: scene_lib.SceneConfig, worlds: scene_lib.World) -> list[mujoco.MjModel]:
  """A C model per instance of a batch of worlds (cached by the worlds' model fields:
  instances that differ only in their start share one)."""
  n = np.shape(worlds.geom_pos)[0]
  out = []
  for i in range(n):
    world = jax.tree_util.tree_map(lambda x, i=i: np.asarray(x[i]), worlds)
    key = _world_key(config, world)
    if key not in _MODELS:
      if len(_MODELS) > 4096:
        _MODELS.clear()
      _MODELS[key] = c_model(config, world)
    out.append(_MODELS[key])
  return out


# ----------------------------------------------------------------------------- JAX step


def _sensor_force(m: mjx.Model, d: mjx.Data, peg_geom: int) -> jax.Array:
  """The true contact force on the peg (3,), world frame, N: the C contact sensor (which
  reports the force the peg exerts, hence the sign), carried in ``d.sensordata``."""
  del m, peg_geom
  return -d.sensordata[:3]


def _hold(m: mjx.Model, d: mjx.Data) -> mjx.Data:
  """The physics stage of the C path: none here (MuJoCo C steps after the JAX call)."""
  del m
  return d


def c_config(cfg: rollout_lib.RolloutConfig) -> rollout_lib.RolloutConfig:
  """``cfg`` with the stages of the C path: physics -> identity, true force -> the sensor
  (a swapped ``true_force``, e.g. a benchmark stub, is kept)."""
  stages = cfg.stages
  swaps = {"physics": _hold}
  if stages.true_force is rollout_lib.stages_lib.DEFAULT.true_force:
    swaps["true_force"] = _sensor_force
  return dataclasses.replace(cfg, stages=dataclasses.replace(stages, **swaps))


class Packer:
  """A batched pytree as a few buffers, to cut the per-call cost of a jitted step.

  A jitted call costs about 2 us per output leaf on the CPU (per input much less); the
  controller state has some 45 leaves. ``pack`` concatenates the small leaves of each dtype
  into one (B, n) buffer and leaves every leaf of more than ``big`` elements per instance
  (the planner's position history) as it is, which donation then updates in place.
  ``unpack`` inverts it, on jax or numpy buffers.
  """

  def __init__(self, example: Any, big: int = 256):
    leaves, self.treedef = jax.tree_util.tree_flatten(example)
    self.shapes = [tuple(np.shape(x)[1:]) for x in leaves]
    self.dtypes = [np.dtype(x.dtype) for x in leaves]
    groups: dict[Any, list[int]] = {}
    for i, (shape, dtype) in enumerate(zip(self.shapes, self.dtypes)):
      size = int(np.prod(shape, dtype=int))
      groups.setdefault(("own", i) if size > big else ("dtype", dtype.str), []).append(i)
    self.groups = list(groups.values())
    self.own = {g[1] for g in groups if g[0] == "own"}

  def pack(self, tree: Any) -> tuple:
    leaves = jax.tree_util.tree_leaves(tree)
    b = leaves[0].shape[0]
    return tuple(leaves[g[0]] if g[0] in self.own else
                 jnp.concatenate([leaves[i].reshape(b, -1) for i in g], axis=1)
                 for g in self.groups)

  def unpack(self, bufs: tuple) -> Any:
    leaves = [None] * len(self.shapes)
    for g, buf in zip(self.groups, bufs):
      if g[0] in self.own:  # kept in its own shape: a reshape here costs XLA copies
        leaves[g[0]] = buf
        continue
      off = 0
      for i in g:
        size = int(np.prod(self.shapes[i], dtype=int))
        leaves[i] = buf[:, off:off + size].reshape((buf.shape[0],) + self.shapes[i])
        off += size
    return jax.tree_util.tree_unflatten(self.treedef, leaves)


def step_fn(cfg: rollout_lib.RolloutConfig, m: mjx.Model, packer: Packer,
            lockstep: bool = True) -> Callable:
  """``(worlds, params, bufs, fields) -> (bufs, command, row, all_done)``, jitted.

  One control step of the whole batch: ``rollout.control_step`` (vmapped) on an ``mjx.Data``
  assembled from the C ``fields`` (a dict of ``FIELDS``, (B, ...) float64 or float32, and
  ``time``, (B,) s), with the C path's stages (``c_config``). ``bufs``: the batched
  ``rollout.State`` (with ``d = None``) packed by ``packer`` (donated); ``command``: (B,
  2 n_dof), the torque command (``ctrl``) then the joint friction (``qfrc_applied``);
  ``row``: the step's batched ``TraceRow`` if ``cfg.trace_every``, else None;
  ``all_done``: () bool, every lane has its outcome after the step. ``lockstep`` False:
  each lane reads its position history at its own index (per-lane gathers; the same
  numbers, slower: the A/B of docs/bench/backend_c_step_ab.json).
  """
  ccfg = c_config(cfg)
  n = robot_lib.get(cfg.scene.robot).n_dof
  dt = cfg.dt

  def one(world, params, state, fields, slot, shared):
    template = mjx.make_data(m)
    d = template.replace(
        time=fields["time"].astype(template.time.dtype) + dt,  # the time the step reaches
        **{k: fields[k].astype(getattr(template, k).dtype) for k in FIELDS if k != "sensordata"},
        sensordata=fields["sensordata"].astype(template.qpos.dtype))
    state, row = rollout_lib.control_step(ccfg, m, world, params, state.replace(d=d), slot,
                                          shared)
    command = jnp.concatenate([state.d.ctrl[:n], state.d.qfrc_applied[:n]])
    return state.replace(d=None), command, row

  def step(worlds, params, bufs, fields):
    state = packer.unpack(bufs)
    # One ring-buffer slot and one history index for the batch, as rollout.advance takes
    # them (lockstep): the history's reads are dynamic slices, not per-lane gathers (the
    # same positions, bit for bit; about 70 us less per step at batch 64 on 2 cores).
    slot = state.planner.count[0] % state.planner.history.shape[1]
    shared = rollout_lib.lockstep(ccfg, params, state.planner) if lockstep else None
    state, command, row = jax.vmap(
        one, in_axes=(0, rollout_lib.params_axes(params), 0, 0, None, None))(
            worlds, params, state, fields, slot, shared)
    # Whether every lane has its outcome: one scalar out, so the host's "all done?" test
    # reads it instead of copying the whole state (the planner history) back every block.
    return (packer.pack(state), command, row if cfg.trace_every else None,
            jnp.all(state.acc.done))

  return jax.jit(step, donate_argnums=2)


def init_fn(cfg: rollout_lib.RolloutConfig) -> Callable:
  """``(m, worlds, keys) -> State`` with ``d = None``: ``rollout.init_batch`` less its MJX
  data (XLA drops the unused MJX forward)."""
  def init(m, worlds, keys):
    return rollout_lib.init_batch(cfg, m, worlds, keys).replace(d=None)
  return jax.jit(init)


# ----------------------------------------------------------------------------- runner


@dataclasses.dataclass
class Timing:
  """Wall time of a run's parts, s: C physics, the JAX step (dispatch to result), the host's
  copies between them; and the control steps run."""

  physics: float = 0.0
  jax: float = 0.0
  host: float = 0.0
  steps: int = 0


PIPELINE_MIN_BATCH = 256
"""Smallest batch that ``Runner`` pipelines in two parts by default (``default_parts``).
Measured on 2 cores beside other load (docs/BENCHMARKS.md "C physics backend"): two parts
ran 0.93x the whole batch at batch 64 in both benchmark runs (docs/bench/
cpu_panda_backend_c_parts.json and _parts_run1.json; the JAX step alone costs 281 us at 32
lanes and 371 us at 64, docs/bench/backend_c_step_ab.json: mostly fixed per call, and two
parts pay it twice) and 1.25x and 1.08x at batch 256; in docs/bench/
backend_c_parts_sizes.json (load 4.5) the median round was 0.93x at 128 and 1.26x at 256."""


def default_parts(batch: int) -> int:
  """Parts ``Runner`` pipelines a batch in when not told: 2 from ``PIPELINE_MIN_BATCH``
  lanes on, else 1 (the results are the same either way)."""
  return 2 if batch >= PIPELINE_MIN_BATCH else 1


def part_bounds(batch: int, parts: int) -> list[tuple[int, int]]:
  """``parts`` contiguous lane ranges [start, stop) covering ``batch`` lanes, as even as
  ``np.array_split`` makes them (at most ``batch`` parts, none empty)."""
  parts = max(1, min(parts, batch))
  edges = np.cumsum([0] + [len(a) for a in np.array_split(np.arange(batch), parts)])
  return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]


def _lanes(tree: Any, lo: int, hi: int) -> Any:
  return jax.tree_util.tree_map(lambda x: x[lo:hi], tree)


def reset_to_start(b: mujoco.batch.Batch, qpos0: Any, ctrl0: Any) -> None:
  """``b`` back at its lanes' initial states: reset (ctrl zeroed), ``qpos0`` (B, nq) and
  ``ctrl0`` (B, <= nu) written, and a forward run (the derived fields of that state)."""
  b.reset(stage=mujoco.mjtStage.mjSTAGE_NONE)
  ctrl0 = np.asarray(ctrl0, np.float64)
  b.bind("qpos")[:] = np.asarray(qpos0, np.float64)
  b.bind("ctrl")[:, :ctrl0.shape[1]] = ctrl0
  b.forward()


@dataclasses.dataclass
class _Part:
  """One pipelined part of a batch: its C batch and views, its lanes' worlds and params,
  its packed JAX state, and the results of its step in flight."""

  b: mujoco.batch.Batch
  fields: dict
  ctrl: np.ndarray
  applied: np.ndarray
  worlds: Any
  params: Any
  bufs: tuple
  command: Any = None
  row: Any = None
  all_done: Any = True


class Runner:
  """The C-backend counterpart of ``loop.runner.Runner`` (same ``run`` and results).

  ``nthread``: MuJoCo C threads of each C batch (None: ``$MJX_EXPLORER_C_THREADS`` or
  every CPU). ``timing``: time the parts of each step (``Timing``; costs a little).

  ``parts`` (default: ``default_parts`` of each run's batch): split the batch into that
  many contiguous parts, each with
  its own C batch (``mujoco.batch.Batch``) and its own JAX state, and pipeline them: while
  the JAX step of part p runs (JAX dispatch is asynchronous; ``Batch.step`` releases the
  GIL), MuJoCo C steps part p - 1 (part P - 1 of the step before, for p = 0). Every part
  still does JAX step t, then C step t; a part's C memory is read by its JAX step only and
  written by its C step only after that JAX step has returned, so no JAX call reads memory
  a C step is writing. The results are those of the whole batch, bit for bit
  (tests/test_backend_c.py): each lane's physics and control are its own, and the shared
  ring-buffer slot and history index are lane 0's planner count, every lane's (lockstep).
  One step program per part width.
  """

  def __init__(self, cfg: rollout_lib.RolloutConfig, segment: float = 5.0,
               nthread: int | None = None, timing: bool = False, parts: int | None = None):
    reason = refusal(cfg)
    if reason:
      raise ValueError(reason)
    self.cfg = cfg
    self.model = scene_lib.put_model(cfg.scene)
    step_quantum = max(cfg.block, cfg.trace_every, 1)
    seg = max(int(round(segment / cfg.dt)) // step_quantum, 1) * step_quantum
    self.segment_steps = seg
    self.n_segments = -(-cfg.n_steps // seg)
    if nthread is None:
      nthread = int(os.environ.get("MJX_EXPLORER_C_THREADS", "0")) or os.cpu_count() or 1
    self.nthread = nthread
    self.parts = None if parts is None else int(parts)
    if self.parts is not None and self.parts < 1:
      raise ValueError(f"backend 'c': parts must be >= 1 (got {self.parts})")
    self._init = init_fn(cfg)
    self._packer: Packer | None = None
    self._steps: dict[frozenset, Callable] = {}  # by the switched-off terms (``run``)
    self._used: frozenset = frozenset()  # terms some batch has used (kept on from then)
    self._step: Callable | None = None  # the last run's, built at its first run
    self.timing = Timing() if timing else None
    self.n_dof = robot_lib.get(cfg.scene.robot).n_dof

  @property
  def programs(self) -> int:
    """Step programs compiled (one per part width and set of static switches;
    ``Runner.programs``'s meaning)."""
    return sum(f._cache_size() for f in self._steps.values())  # noqa: SLF001

  def config_for(self, params: params_lib.Params) -> rollout_lib.RolloutConfig:
    """The config of a batch's step: the static switches of its concrete ``params`` (the
    terms at their zero default in every lane compiled out, ``rollout.for_batch``; the same
    numbers), as ``loop.runner.Runner.config_for`` makes them for MJX: a term some batch
    before used stays on, so a sweep compiles at most one more step per term."""
    switched = rollout_lib.for_batch(self.cfg, params)
    self._used = self._used | (frozenset(stages_lib.PARAM_TERMS)
                               - (switched.stages.unused - self.cfg.stages.unused))
    off = (switched.stages.unused - self._used) | self.cfg.stages.unused
    if off == self.cfg.stages.unused:
      return self.cfg
    return dataclasses.replace(self.cfg, stages=self.cfg.stages.without(*off))

  def batch(self, worlds: scene_lib.World) -> mujoco.batch.Batch:
    """A persistent C batch at the worlds' initial states (forward run: derived fields set)."""
    models = c_models(self.cfg.scene, worlds)
    b = mujoco.batch.Batch(models[0], len(models), nthread=self.nthread, persistent=True)
    b.set_models(models)
    reset_to_start(b, worlds.qpos0, worlds.ctrl0)
    return b

  def parts_for(self, batch: int) -> int:
    """The parts a batch of ``batch`` lanes runs in (``parts``, or ``default_parts``)."""
    return default_parts(batch) if self.parts is None else self.parts

  def batches(self, worlds: scene_lib.World) -> list[mujoco.batch.Batch]:
    """``batch`` of each part's lanes (``part_bounds``): what ``run`` steps."""
    n = np.shape(worlds.qpos0)[0]
    return [self.batch(_lanes(worlds, lo, hi))
            for lo, hi in part_bounds(n, self.parts_for(n))]

  def run(self, worlds: scene_lib.World, params: params_lib.Params, keys: jax.Array,
          progress: bool | str = False, on_segment: Callable[[int], None] | None = None,
          observe: Callable | None = None, hold: float | None = None,
          c_batch: Any = None) -> tuple[dict, Any]:
    """Runs a batch to the end, as ``loop.runner.Runner.run``: (metrics, trace or None).

    ``c_batch``: the C batches to run, one per part, from ``batches(worlds)``, or one batch
    from ``batch(worlds)`` (run whole); default: fresh ones (``batches``).
    """
    from mjx_explorer import progress as progress_lib  # noqa: PLC0415
    reason = refusal(self.cfg, observe)
    if reason:
      raise ValueError(reason)
    cfg, n = self.cfg, self.n_dof
    batch = keys.shape[0]
    if c_batch is None:
      c_batches = self.batches(worlds)
    else:
      c_batches = [c_batch] if isinstance(c_batch, mujoco.batch.Batch) else list(c_batch)
    bounds = part_bounds(batch, len(c_batches))
    if [b.nsim for b in c_batches] != [hi - lo for lo, hi in bounds]:
      raise ValueError(f"backend 'c': C batches of {[b.nsim for b in c_batches]} instances "
                       f"for parts {[hi - lo for lo, hi in bounds]} of {batch} lanes")
    state = self._init(self.model, worlds, keys)  # the whole batch's: the same in any split
    if self._packer is None:
      self._packer = Packer(state)
    switched = self.config_for(params)
    unused = switched.stages.unused
    if unused not in self._steps:
      self._steps[unused] = step_fn(switched, self.model, self._packer)
    self._step = self._steps[unused]
    packer, step = self._packer, self._step
    per_lane = rollout_lib.params_axes(params) == 0
    parts = []
    for b, (lo, hi) in zip(c_batches, bounds):
      views = {k: b.bind(k) for k in FIELDS + ("time", "qfrc_applied")}
      one = len(bounds) == 1
      parts.append(_Part(
          b=b, fields={f: views[f] for f in FIELDS + ("time",)}, ctrl=views["ctrl"],
          applied=views["qfrc_applied"], worlds=worlds if one else _lanes(worlds, lo, hi),
          params=_lanes(params, lo, hi) if per_lane and not one else params,
          bufs=packer.pack(state if one else _lanes(state, lo, hi)),
          all_done=np.all(np.asarray(state.acc.done)[lo:hi])))  # then the step's own flag
    del state
    done = lambda: all(bool(p.all_done) for p in parts)
    tm = self.timing
    clock = time.perf_counter

    def physics(p: _Part) -> None:
      """Part p's command into its C views (waits for its JAX step), then its C step."""
      t1 = clock()
      command = np.asarray(p.command)
      t2 = clock()
      p.ctrl[:, :n] = command[:, :n]
      p.applied[:, :n] = command[:, n:]
      t3 = clock()
      p.b.step()
      if tm is not None:
        tm.jax += t2 - t1
        tm.host += t3 - t2
        tm.physics += clock() - t3

    traces, done_at, rows = [], None, []
    total = self.n_segments * self.segment_steps * batch
    pending = None  # the part whose C step is still to run (the last part of the last step)
    with progress_lib.Progress(total, label=progress if isinstance(progress, str) else "",
                               enabled=bool(progress)) as bar:
      for k in range(self.n_segments):
        for i in range(self.segment_steps):
          if not cfg.trace_every and i % cfg.block == 0 and done():
            break  # as rollout.advance's while_loop: no block once every lane is done
          for p in parts:
            t0 = clock()
            p.bufs, p.command, p.row, p.all_done = step(p.worlds, p.params, p.bufs, p.fields)
            if tm is not None:
              tm.jax += clock() - t0  # the dispatch; physics() adds the wait for the result
            if pending is not None:  # its C step while p's JAX step runs
              physics(pending)
            pending = p
          if len(parts) == 1:
            physics(pending)
            pending = None
          if tm is not None:
            tm.steps += 1
          if cfg.trace_every and (i + 1) % cfg.trace_every == 0:
            rows.append([p.row for p in parts])
        if pending is not None:
          physics(pending)
          pending = None
        if rows:
          rows = [jax.tree_util.tree_map(lambda *xs: np.concatenate(
              [np.asarray(x) for x in xs], axis=0), *r) for r in rows]
          traces.append(jax.tree_util.tree_map(lambda *xs: np.stack(xs), *rows))
          rows = []
        bar.update((k + 1) * self.segment_steps * batch)
        if on_segment is not None:
          on_segment(k)
        done_at, stop = rollout_lib.segment_stop(k, done_at, done(), self.segment_steps, cfg.dt,
                                                 hold)
        if stop:
          bar.update(total)
          break
    state = jax.tree_util.tree_map(
        lambda *xs: np.concatenate(xs, axis=0),
        *[packer.unpack([np.asarray(x) for x in p.bufs]) for p in parts])
    self.last_state = state
    self.last_batch = c_batches[0] if len(c_batches) == 1 else c_batches
    trace = None
    if traces:
      trace = jax.tree_util.tree_map(lambda *xs: np.concatenate(xs, axis=0)[:, :batch], *traces)
    met = metrics_lib.summarize(state.acc, state.planner.n_bounces, cfg.dt)
    met["window_overflow"] = np.zeros(batch, np.int32)
    return met, trace
