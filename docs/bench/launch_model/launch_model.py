"""Does the explorer's GPU time follow the operations its step launches? (issue 27 item 1)

For each commit whose GPU benchmark is committed, the bare MJX step and the full explorer
are compiled here on the CPU (the Panda, batch 64, 40 capsule wall slots, the benchmark's
8 mazes) from a worktree of that commit, and their launched operations per pass through
the loops are counted (``bench_measure.launched_ops_of``, today's code, on the HLO text).
The GPU's time ratio (explorer / bare, side by side in one run) comes from the committed
JSON of that commit's benchmark. Written to launch_model.json beside this file:

  python docs/bench/launch_model/launch_model.py

The CPU-compiled program is not the GPU's (another fusion), and the old commits compile
with today's jax and mujoco, not the versions they ran with on the device.
"""

import json
import pathlib
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT))
from mjx_explorer.study import bench_measure  # noqa: E402

HERE = pathlib.Path(__file__).parent
RUNS = [  # commit, the committed GPU benchmark JSON of that commit
    ("e113e53", "docs/bench/gpu_h200_panda_16384.json"),
    ("0ff1683", "docs/bench/gpu_h100_panda_k16.json"),
    ("789a753", "docs/bench/gpu_h200_panda_k16_4096.json"),
    ("da28460", "docs/bench/gpu_h200_panda_k16_65536.json"),
]
DUMP = '''
import sys, pathlib
here = pathlib.Path(__file__).parent
if (here / "mjx_explorer" / "study" / "benchmark.py").exists():
  from mjx_explorer.study import benchmark as B
else:  # before the study layer: the benchmark was scripts/benchmark.py
  sys.path.insert(1, str(here / "scripts"))
  import benchmark as B
sc = B.Scene("panda", "capsule", ["maze1", "maze2", "maze3", "l_corner", "gen:0", "gen:1",
             "gen:2", "gen:3"], 50, False)
worlds, state = sc.batch(64)
for name, prog, args in (("bare", B.bare_program(50), (sc.model, worlds, state.d)),
                         ("explorer", B.explorer_program(sc.cfg, 50),
                          (sc.model, worlds, sc.params, state))):
  pathlib.Path(sys.argv[1] + "." + name + ".hlo").write_text(prog.lower(*args).compile().as_text())
'''


def count(commit: str) -> dict:
  tree = pathlib.Path(f"/tmp/launch_model_{commit}")
  if not tree.exists():
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "-q", "--detach", str(tree),
                    commit], check=True)
  (tree / "_dump_hlo.py").write_text(DUMP)
  stem = f"/tmp/launch_model_{commit}"
  subprocess.run([sys.executable, str(tree / "_dump_hlo.py"), stem], cwd=tree, check=True,
                 capture_output=True)
  ops = {k: bench_measure.launched_ops_of(pathlib.Path(f"{stem}.{k}.hlo").read_text())
         for k in ("bare", "explorer")}
  subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)], check=True)
  return ops


def main() -> None:
  rows = []
  for commit, bench in RUNS:
    data = json.loads((ROOT / bench).read_text())
    r = data["rows"][0]
    ops = count(commit)
    rows.append({"commit": commit, "bench": bench, "device": data["environment"]["device_kind"],
                 "batch": r["batch"], "bare_env_steps_per_s": r["bare"]["env_steps_per_s"],
                 "explorer_env_steps_per_s": r["explorer"]["env_steps_per_s"],
                 "time_ratio": r["explorer"]["env_steps_per_s"] / r["bare"]["env_steps_per_s"],
                 "ops_bare": ops["bare"], "ops_explorer": ops["explorer"],
                 "ops_ratio": ops["bare"] / ops["explorer"]})
    print(rows[-1], flush=True)
  out = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
         "commit": subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
                                  capture_output=True, text=True).stdout.strip(),
         "machine": "the 2-core AMD EPYC (AVX-512)", "rows": rows}
  (HERE / "launch_model.json").write_text(json.dumps(out, indent=1) + "\n")


if __name__ == "__main__":
  main()
