"""Instances spread over every JAX device: a 1-D mesh, the instance axis sharded.

A batch of instances (worlds, PRNG keys, per-instance ``Params``, rollout ``State``) is
split along its leading axis over ``Mesh(jax.devices(), ("instances",))`` with
``NamedSharding(mesh, P("instances"))``; the MJX model and a ``Params`` shared by every
instance are replicated (``P()``). The rollout programs run under ``jax.shard_map``: each
device runs the one-device program on its own slice of the batch, so a control step needs
no communication between devices (automatic partitioning of the same jit would all-reduce
the constraint solver's "any lane unconverged?" test on every solver iteration and the
planner's shared ring-buffer slot on every step). Each device stops its ``while_loop``
once its own instances are done.

The batch is padded with copies of its last instance to a multiple of the device count
(``padded``, ``shard``); callers drop the padded lanes. XLA compiles the per-device width
(lanes / devices) into the floats: a sweep on 2 devices gives other last bits than on 1.

Several hosts: every process runs the same program on the same host data after
``jax.distributed.initialize()`` (``initialize_from_env``); ``jax.devices()`` then lists
every host's devices, ``shard`` builds each process's own shards from the full host array
(``jax.make_array_from_callback``), ``gather`` all-gathers results to every process, and
``is_primary``/``from_primary`` let process 0 alone own the files.
"""

from __future__ import annotations

import functools
import os
from typing import Any, Callable, Sequence

import jax
import numpy as np
from jax.experimental import multihost_utils
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

AXIS = "instances"


def mesh(devices: Sequence[jax.Device] | None = None) -> Mesh:
  """The 1-D mesh ``("instances",)`` over ``devices`` (default: every device, all hosts)."""
  return Mesh(np.array(jax.devices() if devices is None else list(devices)), (AXIS,))


def partition(batched: bool, axis: int = 0) -> P:
  """``P("instances")`` on ``axis`` if ``batched``, else ``P()`` (replicated)."""
  return P(*([None] * axis), AXIS) if batched else P()


def padded(n: int, m: Mesh) -> int:
  """``n`` lanes rounded up to a multiple of the mesh's device count."""
  return -(-n // m.size) * m.size


def pad(tree: Any, lanes: int) -> Any:
  """Host copy of a batched tree with its leading axis padded to ``lanes`` by its last row."""
  def one(x):
    x = np.asarray(x)
    extra = lanes - x.shape[0]
    return x if extra <= 0 else np.concatenate([x, np.repeat(x[-1:], extra, axis=0)])
  return jax.tree_util.tree_map(one, tree)


def put(tree: Any, m: Mesh, batched: bool) -> Any:
  """Global arrays of a host tree (the same on every process): sharded or replicated."""
  sharding = NamedSharding(m, partition(batched))

  def one(x):
    x = np.asarray(x)
    return jax.make_array_from_callback(x.shape, sharding, lambda index: x[index])
  return jax.tree_util.tree_map(one, tree)


def shard(tree: Any, m: Mesh) -> Any:
  """A batched tree padded to ``padded(batch, m)`` lanes, its instance axis sharded."""
  lanes = padded(jax.tree_util.tree_leaves(tree)[0].shape[0], m)
  return put(pad(tree, lanes), m, batched=True)


def replicate(tree: Any, m: Mesh) -> Any:
  """A tree (the MJX model, shared ``Params``) copied whole onto every device."""
  return put(tree, m, batched=False)


def gather(tree: Any) -> Any:
  """Numpy copy of a tree of (possibly sharded, possibly multi-host) arrays, on every process."""
  def one(x):
    if not isinstance(x, jax.Array) or x.is_fully_addressable:
      return np.asarray(x)
    return np.asarray(multihost_utils.process_allgather(x, tiled=True))
  return jax.tree_util.tree_map(one, tree)


def per_device(fn: Callable, m: Mesh, in_specs: tuple, out_specs: Any) -> Callable:
  """``fn`` run by each device on its slice (``jax.shard_map``); jit the result.

  ``check_vma`` is off: ``fn`` is a one-device program that never reduces over devices.
  """
  return jax.shard_map(fn, mesh=m, in_specs=in_specs, out_specs=out_specs, check_vma=False)


def init_batch(cfg, m: Mesh | None) -> Callable:
  """``(model, worlds, keys) -> State``: ``rollout.init_batch`` on each device's slice."""
  from mjx_explorer.loop import rollout as rollout_lib
  fn = functools.partial(rollout_lib.init_batch, cfg)
  return fn if m is None else per_device(fn, m, (partition(False), partition(True), partition(True)),
                                         partition(True))


def advance(cfg, m: Mesh | None, observe: Callable | None = None) -> Callable:
  """``(model, worlds, params, state, n_steps) -> Result``: ``rollout.advance`` per device.

  ``n_steps`` is static (``jit(..., static_argnums=4)``); ``params`` is sharded when batched
  (``rollout.params_axes``), else replicated; a trace (time-major) is sharded on axis 1.
  ``observe``: what the trace records (``rollout.advance``; None: its ``TraceRow``).
  """
  from mjx_explorer.loop import rollout as rollout_lib
  fn = functools.partial(rollout_lib.advance, cfg)
  if observe is not None:
    fn = functools.partial(fn, observe=observe)
  if m is None:
    return fn

  def run(model, worlds, params, state, n_steps: int):
    batched = rollout_lib.params_axes(params) == 0
    out = rollout_lib.Result(state=partition(True), trace=partition(True, 1) if cfg.trace_every else None)
    return per_device(functools.partial(fn, n_steps=n_steps), m,
                      (partition(False), partition(True), partition(batched), partition(True)), out)(
        model, worlds, params, state)
  return run


def is_primary() -> bool:
  """Whether this process writes the files (process 0; always true on one host)."""
  return jax.process_index() == 0


def from_primary(x: np.ndarray) -> np.ndarray:
  """Process 0's value of a host array of the same shape on every process."""
  return np.asarray(multihost_utils.broadcast_one_to_all(np.asarray(x)))


def initialize_from_env() -> bool:
  """``jax.distributed.initialize()`` if ``JAX_COORDINATOR_ADDRESS`` is set; whether it ran.

  ``JAX_NUM_PROCESSES`` and ``JAX_PROCESS_ID`` give the process count and this process's
  rank; unset, jax detects them (SLURM, Open MPI, ...). Call before any computation.
  """
  if not os.environ.get("JAX_COORDINATOR_ADDRESS"):
    return False
  count, rank = os.environ.get("JAX_NUM_PROCESSES"), os.environ.get("JAX_PROCESS_ID")
  jax.distributed.initialize(num_processes=int(count) if count else None,
                             process_id=int(rank) if rank else None)
  return True
