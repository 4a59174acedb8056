"""The modes of the planner's finite state machine (Sec. III-C), declared once.

``MODES`` is the one list: its order is the int32 ``PlannerState.mode`` (and the order of
the soft logic's weights w = (w_E, w_B, w_R)); the metrics (``t_<key>``, time spent in the
mode), the census, the plots (colour, legend) and every ``branches(...)`` call of a planner
(``ordered``) read it from here. The transitions between the modes are the planners'
(``planning.fsm``, ``planning.robust``).
"""

from __future__ import annotations

import dataclasses
from typing import Any


@dataclasses.dataclass(frozen=True)
class Mode:
  """One FSM mode.

  Attributes:
    name: the paper's name ("Exploration"), as legends print it.
    key: short name; ``t_<key>`` is the metric of the time spent in the mode, s.
    colour: matplotlib colour of the mode in path and time plots.
    about: what the planner does in it.
  """

  name: str
  key: str
  colour: str
  about: str


MODES: tuple[Mode, ...] = (
    Mode("Exploration", "explore", "tab:green", "moves x_d along the exploration direction "
         "(Algorithm 1)"),
    Mode("Bouncing", "bounce", "tab:orange", "moves x_d away from the obstacle (Algorithm 2)"),
    Mode("Error", "error", "tab:red", "holds x_d: the force passed f_abort (absorbing)"),
)
"""The FSM's modes; a mode's index in this tuple is its ``PlannerState.mode`` value."""

EXPLORE, BOUNCE, ERROR = range(len(MODES))
"""The mode indices (int), in ``MODES`` order."""

N_MODES = len(MODES)
NAMES: tuple[str, ...] = tuple(m.name for m in MODES)
"""Names of the FSM modes, indexed by mode."""
KEYS: tuple[str, ...] = tuple(m.key for m in MODES)
COLOURS: tuple[str, ...] = tuple(m.colour for m in MODES)


def ordered(**by_key: Any) -> tuple[Any, ...]:
  """The values given per mode key (``explore=..., bounce=..., error=...``) in mode order,
  as ``logic.branches`` takes one update per mode; every mode must be given, no other."""
  if set(by_key) != set(KEYS):
    raise TypeError(f"one value per FSM mode ({', '.join(KEYS)}); got {', '.join(by_key)}")
  return tuple(by_key[k] for k in KEYS)
