"""Tank energy and contact-port power over a maze-1 run (docs/PASSIVITY.md, issue 18).

The floating peg, self-tuning profile, paper planner, one start, three lanes in one batch:
the paper's unit (tank 0: the tank only observed; the default tank and a fixed 40 mJ budget
never limit on this run, docs/PASSIVITY.md), a 5 mJ tank that starts empty and is refilled
by half the dissipation, and an empty tank (tank_max 0: K may only change in ways that
inject nothing). Writes the figure and a JSON of the lanes' metrics.

  python scripts/passivity_figure.py [--duration 60] [--out docs/figures/passivity_maze1.png]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import mjx_explorer  # noqa: F401  (sets the XLA CPU flag first)
import jax
import numpy as np

from mjx_explorer import params
from mjx_explorer.loop import rollout
from mjx_explorer.study import instances as instances_lib
from mjx_explorer.study import summary
from mjx_explorer.viz import paper as paper_plots
from mjx_explorer.world import scene

STRICT = {"tank": 1.0, "tank_init": 0.0, "tank_min": 0.0, "tank_max": 0.005}
LANES = (("tank 0 (paper; the default tank never limits here)", {}),
         ("tank 1, 5 mJ tank (init 0, refill 0.5 diss)", STRICT),
         ("tank 1, empty tank (tank_max 0)", {**STRICT, "tank_max": 0.0}))
EVERY = 10


def observe(state, row):
  e = state.acc.energy
  return {"t": row.t, "tank": state.energy.tank, "port": e.port, "injected": e.injected,
          "wanted": e.wanted, "dissipated": e.dissipated, "done": state.acc.done,
          "x": row.x[:2], "mode": row.mode}


def main() -> None:
  ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
  ap.add_argument("--duration", type=float, default=60.0)
  ap.add_argument("--maze", default="maze1")
  ap.add_argument("--out", default="docs/figures/passivity_maze1.png")
  args = ap.parse_args()
  ps = [params.make("self-tuning", **kw) for _, kw in LANES]
  insts = [instances_lib.Instance(args.maze)] * len(ps)
  cfg = rollout.RolloutConfig(scene=instances_lib.scene_for(insts, robot="peg"),
                              duration=args.duration, trace_every=EVERY)
  worlds, keys = instances_lib.worlds(cfg.scene, insts), instances_lib.keys(insts)
  m = scene.put_model(cfg.scene)
  res = jax.jit(lambda w, p, k: rollout.advance(cfg, m, w, p, rollout.init_batch(cfg, m, w, k),
                                                cfg.n_steps, observe=observe))(
      worlds, instances_lib.stack_params(ps), keys)
  tr = jax.tree_util.tree_map(np.asarray, res.trace)
  met = rollout.metrics(cfg, res)

  import matplotlib.pyplot as plt
  fig, ax = plt.subplots(3, 1, figsize=(7.5, 7.0), sharex=True)
  for j, (label, _) in enumerate(LANES):
    live = ~tr["done"][:, j]
    t = tr["t"][:, j][live]
    ax[0].plot(t, 1e3 * tr["tank"][:, j][live], label=label, lw=1.2)
    power = np.diff(np.concatenate([[0.0], tr["port"][:, j]]))[live] / (EVERY * cfg.dt)
    ax[1].plot(t, 1e3 * power, lw=0.7, label=label)
    ax[2].plot(t, 1e3 * tr["injected"][:, j][live], lw=1.2, label=f"injected, {label}")
  ax[2].plot(tr["t"][:, 0], 1e3 * tr["wanted"][:, 0], "k:", lw=1.0,
             label="injection the unit asks for (tank 0)")
  ax[0].set_ylabel("tank energy (mJ)")
  ax[0].set_title(f"{args.maze}, floating peg, self-tuning: the energy tank (issue 18)")
  ax[1].set_ylabel("port power F_ext . v (mW)")
  ax[2].set_ylabel("cumulative injection (mJ)")
  ax[2].set_xlabel("t (s)")
  for a in ax:
    a.legend(fontsize=7, loc="best")
    a.grid(alpha=0.3)
  out = Path(args.out)
  out.parent.mkdir(parents=True, exist_ok=True)
  paper_plots.save(fig, out)
  keys_ = ("outcome", "ct", "f_avg", "f_peak", "e_injected", "e_wanted", "e_dissipated",
           "e_port", "nonpassive_share", "po_deficit", "limited_share", "tank_low")
  rows = {label: {k: np.asarray(met[k])[j].item() for k in keys_}
          for j, (label, _) in enumerate(LANES)}
  out.with_suffix(".json").write_text(json.dumps(summary.jsonable(rows), indent=1) + "\n")
  print(json.dumps(summary.jsonable(rows), indent=1))


if __name__ == "__main__":
  main()
