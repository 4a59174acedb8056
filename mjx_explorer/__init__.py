"""mjx_explorer: batched haptic maze exploration with a self-tuning impedance planner.

Kato et al., "A Self-Tuning Impedance-based Interaction Planner for Robotic Haptic
Exploration", RA-L 2022, on thousands of simulated Franka Emika Panda robots in MJX.
"""

from mjx_explorer import warp_quiet, xla_flags

CPU_FLAG_IN_FORCE = xla_flags.ensure()
WARP_LINES_SILENCED = warp_quiet.install()

__version__ = "0.1.0"
