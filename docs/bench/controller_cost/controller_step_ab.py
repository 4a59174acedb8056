"""One-off A/B of the C backend's JAX step: variants of the controller traced in ONE process
and timed in interleaved rounds (every variant sees the same load), issue 25 / issue 27.

Variants (each a patch of module attributes while its step is traced and compiled; all but
"switched" without the C runner's static switches, ``rollout.for_batch`` -> identity):
  head      ``kinematics.solve_gram`` -> ``jnp.linalg.solve(tcp.gram, b)`` (the code before
            the written-out pivots) and ``jax.random`` for the noise
  nopivot   ``solve_gram`` as checked out (the pivots' permutation written out)
  prng      nopivot + the sensing noise's split and normal with the Threefry-2x32 hash
            written out (below; JAX's CPU lowering is a rolled loop): not taken, no gain
  switched  the code as checked out: nopivot + ``backend_c.Runner``'s static switches (the
            terms at zero for the whole batch compiled out, ``rollout.for_batch``)

On the benchmark scene of scripts/bench_backend_c.py (Panda, 40 capsule wall slots, the 8
mazes, self-tuning, f_abort 1e6): a full run of each case first (metrics and final state
digests: equal digests = the same numbers bit for bit), XLA's cost model of each step, then
the jitted step alone called ``--calls`` times back to back per round on the C fields, wall
time per call, ``--rounds`` interleaved rounds; min and median, the load average per round.

    python docs/bench/controller_cost/controller_step_ab.py --json docs/bench/controller_cost/step_ab.json
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

import mjx_explorer  # noqa: F401
import jax
import jax.numpy as jnp
import numpy as np

from mjx_explorer.control import kinematics
from mjx_explorer.loop import backend_c
from mjx_explorer.loop import rollout as rollout_lib
from mjx_explorer.study import bench_backend_c as bb
from mjx_explorer.study import bench_measure
from mjx_explorer.study import bench_report


# ---- the written-out threefry of the "prng" variant (jax.random's numbers bit for bit: the
# variant's digests equal head's; on the CPU JAX lowers threefry as a rolled loop)

_REAL_SPLIT, _REAL_NORMAL = jax.random.split, jax.random.normal
_ROTATIONS = ((13, 15, 26, 6), (17, 29, 16, 24))
_PARITY = np.uint32(0x1BD11BDA)


def _rotate_left(x: jax.Array, d: int) -> jax.Array:
  return jax.lax.shift_left(x, np.uint32(d)) | jax.lax.shift_right_logical(x, np.uint32(32 - d))


def threefry2x32(k1: jax.Array, k2: jax.Array, x1: jax.Array, x2: jax.Array
                 ) -> tuple[jax.Array, jax.Array]:
  """The Threefry-2x32 hash (20 rounds) of the counter pairs (x1, x2) under the key (k1, k2),
  all uint32, unrolled: the same words as JAX's ``threefry2x32_p``."""
  ks = (k1, k2, k1 ^ k2 ^ _PARITY)
  x1, x2 = x1 + ks[0], x2 + ks[1]
  for i in range(5):
    for r in _ROTATIONS[i % 2]:
      x1 = x1 + x2
      x2 = _rotate_left(x2, r)
      x2 = x1 ^ x2
    x1 = x1 + ks[(i + 1) % 3]
    x2 = x2 + ks[(i + 2) % 3] + np.uint32(i + 1)
  return x1, x2


def _written_out(key: jax.Array) -> bool:
  """Whether ``key`` is a raw threefry key this module reproduces (else: ``jax.random``)."""
  return (not jnp.issubdtype(key.dtype, jax.dtypes.prng_key) and key.dtype == jnp.uint32
          and key.shape == (2,) and bool(jax.config.jax_threefry_partitionable))


def _split2(key: jax.Array) -> tuple[jax.Array, jax.Array]:
  """``jax.random.split(key)``'s two keys, (2,) uint32 each."""
  if not _written_out(key):
    a, b = _REAL_SPLIT(key)
    return a, b
  zero = jnp.zeros(2, jnp.uint32)
  b1, b2 = threefry2x32(key[0], key[1], zero, jnp.arange(2, dtype=jnp.uint32))
  return jnp.stack([b1[0], b2[0]]), jnp.stack([b1[1], b2[1]])


def _bits32(key: jax.Array, n: int) -> jax.Array:
  """``jax.random.bits(key, (n,), uint32)``: (n,) uint32."""
  b1, b2 = threefry2x32(key[0], key[1], jnp.zeros(n, jnp.uint32), jnp.arange(n, dtype=jnp.uint32))
  return b1 ^ b2


def _normal(key: jax.Array, shape: tuple[int, ...]) -> jax.Array:
  """``jax.random.normal(key, shape)`` (float32): sqrt(2) erfinv(u), u uniform on
  [nextafter(-1, 0), 1) from the bits' 23 mantissa bits, as ``jax.random.uniform`` makes it."""
  if not _written_out(key) or jax.dtypes.canonicalize_dtype(float) != np.float32:
    return _REAL_NORMAL(key, shape)
  bits = _bits32(key, int(np.prod(shape, dtype=int)))
  float_bits = jax.lax.shift_right_logical(bits, np.uint32(32 - 23)) | np.array(
      1.0, np.float32).view(np.uint32)
  floats = jax.lax.bitcast_convert_type(float_bits, jnp.float32) - jnp.float32(1.0)
  lo = np.nextafter(np.float32(-1.0), np.float32(0.0), dtype=np.float32)
  minval, maxval = jnp.asarray(lo, jnp.float32), jnp.asarray(1.0, jnp.float32)
  u = jax.lax.max(minval, (floats * (maxval - minval) + minval).reshape(shape))
  return jax.lax.mul(np.array(np.sqrt(2), np.float32), jax.lax.erf_inv(u))


def _digest(tree) -> str:
  h = hashlib.sha1()
  for x in jax.tree_util.tree_leaves(tree):
    h.update(np.ascontiguousarray(np.asarray(x)).tobytes())
  return h.hexdigest()[:16]


@contextlib.contextmanager
def patched(variant: str):
  saved = (kinematics.solve_gram, jax.random.split, jax.random.normal, rollout_lib.for_batch)
  if variant != "switched":
    rollout_lib.for_batch = lambda cfg, params: cfg
  if variant == "head":
    kinematics.solve_gram = lambda tcp, b: jnp.linalg.solve(tcp.gram, b)
  if variant == "prng":
    real_split = saved[1]
    jax.random.split = lambda key, num=2: (jnp.stack(_split2(key)) if num == 2
                                           else real_split(key, num))
    jax.random.normal = lambda key, shape=(), dtype=float: _normal(key, tuple(shape))
  try:
    yield
  finally:
    (kinematics.solve_gram, jax.random.split, jax.random.normal,
     rollout_lib.for_batch) = saved


def main(argv=None) -> int:
  p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
  p.add_argument("--variants", default="head,nopivot,prng,switched")
  p.add_argument("--batch", default="16,32,64")
  p.add_argument("--steps", type=int, default=300)
  p.add_argument("--rounds", type=int, default=10)
  p.add_argument("--calls", type=int, default=100)
  p.add_argument("--threads", type=int, default=2)
  p.add_argument("--json", type=Path, default=None)
  args = p.parse_args(argv)
  sc = bb.make_scene(bb.parse_args(["--steps", str(args.steps)]), 0)
  cfg = bb.c_config(sc)
  variants = args.variants.split(",")
  batches = [int(b) for b in args.batch.split(",")]
  probes, out = {}, {}
  for batch in batches:
    worlds, state = sc.batch(batch)
    for v in variants:
      name = f"{v}, batch {batch}"
      r = backend_c.Runner(cfg, segment=cfg.duration, nthread=args.threads)
      cb = r.batches(worlds)
      with patched(v):
        met, _ = r.run(worlds, sc.params, state.key, c_batch=cb)  # traced and compiled here
        views = {f: cb[0].bind(f) for f in backend_c.FIELDS + ("time",)}
        bufs = r._packer.pack(r._init(r.model, worlds, state.key))  # noqa: SLF001
        compiled = r._step.lower(worlds, sc.params, bufs, views).compile()  # noqa: SLF001
      text = compiled.as_text()
      out[name] = {"kb_per_instance": bench_measure.xla_cost(compiled)["bytes accessed"]
                   / batch / 1e3, "while_loops": text.count(" while("),
                   "metrics_digest": _digest(met), "state_digest": _digest(r.last_state),
                   "us": []}
      probes[name] = [compiled, worlds, views, bufs]
      print(name, {k: v for k, v in out[name].items() if k != "us"}, flush=True)
  loads = []
  for rnd in range(args.rounds + 1):  # round 0: warm-up
    loads.append(os.getloadavg()[0])
    for name, pr in probes.items():
      step, worlds, views, bufs = pr
      t0 = time.perf_counter()
      for _ in range(args.calls):
        bufs, command, _, _ = step(worlds, sc.params, bufs, views)
        np.asarray(command)
      if rnd:
        out[name]["us"].append((time.perf_counter() - t0) / args.calls * 1e6)
      pr[3] = bufs
  for name, v in out.items():
    v["us_min"], v["us_median"] = float(np.min(v["us"])), float(np.median(v["us"]))
    print(f"{name:20s} {v['kb_per_instance']:6.2f} KB/inst  min {v['us_min']:6.0f} us  "
          f"median {v['us_median']:6.0f} us  loops {v['while_loops']}  "
          f"{v['metrics_digest']} {v['state_digest']}")
  print("load average before rounds:", loads)
  if args.json is not None:
    env = bench_report.environment()
    env["cpu"] = bb.cpu_name()
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    args.json.write_text(json.dumps({
        "environment": env, "commit": commit,
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "command": "python " + " ".join(shlex.quote(a) for a in [Path(sys.argv[0]).as_posix()]
                                        + (sys.argv[1:] if argv is None else list(argv))),
        "loadavg_1min_before_rounds": loads, "results": out}, indent=1) + "\n")
    print(f"wrote {args.json}")
  return 0


if __name__ == "__main__":
  sys.exit(main())
