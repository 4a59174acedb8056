"""One-off (issue 27, session 12): XLA's cost model of the program a sweep runs, to set
beside scripts/benchmark.py's explorer at the same batch. The GPU sweep of 4096 x 40 s ran
about 4 ms a control step where the benchmark's explorer ran 0.8 ms at batch 4096; this
asks whether the sweep's compiled step is the larger program (it is not: the output JSON).

  python docs/bench/sweep_program_cost.py CONFIG.toml OUT_FOLDER JSON
e.g. examples/sweep_gpu.toml cut to 16 instances, chunk 16, 5 s (the session's config:
sed 's/^instances = 4096/instances = 16/; s/^chunk = 4096/chunk = 16/;
s/^duration = 40.0/duration = 5.0/'). It runs the sweep, keeps the first jitted segment
call's arguments (loop.runner.Runner._advance_for wrapped), compiles that call again and
writes bytes accessed and flops of XLA's cost model (loop bodies counted once, as the
benchmark's "XLA KB / step" counts them) per instance.
"""

import datetime
import json
import subprocess
import sys

import mjx_explorer  # noqa: F401
import jax
from mjx_explorer import cli
from mjx_explorer.loop import runner as runner_lib
from mjx_explorer.study import bench_measure


def main(config: str, out: str, json_path: str) -> None:
  cap = {}
  orig = runner_lib.Runner._advance_for

  def advance_for(self, *a, **k):
    adv = orig(self, *a, **k)

    def wrapped(*args):
      cap.setdefault("call", (adv, args))
      return adv(*args)
    return wrapped

  runner_lib.Runner._advance_for = advance_for
  cli.main(["sweep", config, "--out", out, "--quiet"])
  adv, args = cap["call"]
  compiled = adv.lower(*args).compile()
  cost = bench_measure.xla_cost(compiled)
  batch = jax.tree_util.tree_leaves(args[3])[0].shape[0]
  commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True).stdout.strip()
  result = {"config": config, "batch": batch, "segment_steps": int(args[4]),
            "xla_cost": cost, "kb_per_instance_step": cost.get("bytes accessed", 0) / batch / 1e3,
            "xla_bytes": bench_measure.xla_bytes(compiled),
            "history_copies": bench_measure.history_copies(compiled), "commit": commit,
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "jax": jax.__version__, "platform": jax.devices()[0].platform}
  with open(json_path, "w", encoding="utf-8") as f:
    json.dump(result, f, indent=1)
    f.write("\n")
  print(json.dumps(result))


if __name__ == "__main__":
  main(*sys.argv[1:4])
