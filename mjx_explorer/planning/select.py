"""Which planner runs: the one table of planners (``TABLE``) and the one place that reads
``RolloutConfig.planner``.

Each ``Planner`` entry says how the planner starts (its state layout), its FSM step, which
of the planner-specific ``Params`` fields (``OWN_FIELDS``) it reads, whether it has a soft
logic and whether ``run --planner`` offers it. ``NAMES`` (the config's ``planner`` choices,
``study.configs.SWEEP``), ``RUN_CHOICES`` (``run --planner``) and ``unread`` (the
fields-that-are-read rule of ``user_input.IGNORED``) derive from it: a new planner is one entry.

Planners: ``"paper"`` (the literal Algorithms 1-2 and FSM, ``planning.fsm``), ``"robust"``
(``planning.robust``) and ``"switch"`` (both in one program, chosen per instance by the
traced ``Params.variant``: one compiled program serves a comparison sweep). The logic is
the state's (``planning.logic.of``): ``init_for(..., temperature=None)`` starts the exact
planner, a temperature T the soft one (the paper's planner only; it takes its reading
statically, ``state.init``).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp

from mjx_explorer import params as params_lib
from mjx_explorer.planning import fsm, robust
from mjx_explorer.planning import state as state_lib

StepFn = Callable[..., state_lib.PlannerState]


def _switch(state: state_lib.PlannerState, x: jax.Array, f: jax.Array,
            params: params_lib.Params, dt: float, slot: Any = None) -> state_lib.PlannerState:
  """Both planners; the robust one's state where ``Params.variant`` > 0.5."""
  paper = fsm.step(state, x, f, params, dt, slot)
  rob = robust.step(state, x, f, params, dt, slot)
  use = params.variant > 0.5
  # Both push the same positions: take the ring buffer from one (no copy).
  merged = jax.tree_util.tree_map(lambda r, p: jnp.where(use, r, p),
                                  rob.replace(history=None), paper.replace(history=None))
  return merged.replace(history=paper.history)


OWN_FIELDS: dict[str, str] = {
    "variant": "is read by planner {readers} only (it picks the paper's or the robust planner "
               "per instance)",
    "reading": "a reading of the paper's planner: planner \"{name}\" has none (use planner "
               "{readers})",
}
"""The ``Params`` fields that only some planners read, each with the reason a planner that
does not read it refuses a value (``{name}``: that planner, ``{readers}``: those that read
it). Every other ``Params`` field is read by every planner or by the controller."""


@dataclasses.dataclass(frozen=True)
class Planner:
  """One planner.

  Attributes:
    name: its ``RolloutConfig.planner`` value.
    step: the FSM step ``(state, x, f, params, dt, slot=None) -> state``.
    reads: the ``OWN_FIELDS`` it reads (the others are refused when set, ``unread``).
    robust: its state carries ``state.RobustFields`` (``init_for``).
    soft: it runs under the soft logic too (a temperature; else the exact logic only).
    run: ``run --planner`` offers it (``switch`` serves comparison sweeps).
    help: one line, for ``--help`` texts.
  """

  name: str
  step: StepFn
  reads: tuple[str, ...]
  robust: bool
  soft: bool
  run: bool
  help: str


TABLE: tuple[Planner, ...] = (
    Planner("paper", fsm.step, reads=("reading",), robust=False, soft=True, run=True,
            help="the paper's literal Algorithms 1-2 and FSM (planning.fsm)"),
    Planner("robust", robust.step, reads=(), robust=True, soft=False, run=True,
            help="the robust variant (planning.robust, docs/ROBUSTNESS.md)"),
    Planner("switch", _switch, reads=("reading", "variant"), robust=True, soft=False,
            run=False, help="both in one program, Params.variant 0 (paper) or 1 (robust) per "
                            "instance"),
)
"""The planners, in the order the configs list them."""

BY_NAME: dict[str, Planner] = {p.name: p for p in TABLE}
NAMES: tuple[str, ...] = tuple(BY_NAME)
"""The planners ``RolloutConfig.planner`` names (a sweep or tuning config's ``planner``)."""
RUN_CHOICES: tuple[str, ...] = tuple(p.name for p in TABLE if p.run)
"""The choices of ``run --planner``."""


def get(planner: str) -> Planner:
  """The table entry of ``planner``; ValueError naming the choices for an unknown one."""
  if planner not in BY_NAME:
    hint = "; the soft planner is \"paper\" with a temperature" if planner == "relaxed" else ""
    raise ValueError(f"planner: unknown planner {planner!r} (choose {', '.join(NAMES)}"
                     f"{hint})")
  return BY_NAME[planner]


def check(planner: str, temperature: Any = None) -> None:
  """Raises ValueError for an unknown planner, or a soft logic of a planner that has none
  (the robust rules exist under the exact logic only)."""
  if not get(planner).soft and temperature is not None:
    soft = " or ".join("the paper's" if p.name == "paper" else f"the {p.name!r}"
                       for p in TABLE if p.soft)
    raise ValueError(f"planner {planner!r}: the soft logic (a temperature) runs {soft} "
                     "planner only")


def readers(field: str) -> tuple[str, ...]:
  """The planners that read the planner-specific ``Params`` field ``field``."""
  return tuple(p.name for p in TABLE if field in p.reads)


def unread(planner: str) -> dict[str, str]:
  """``{field: reason}``: the ``OWN_FIELDS`` that ``planner`` does not read, each with why
  a value is refused (``user_input.IGNORED``)."""
  entry = get(planner)
  return {field: why.format(name=planner,
                            readers=" or ".join(f"\"{r}\"" for r in readers(field)))
          for field, why in OWN_FIELDS.items() if field not in entry.reads}


def has_reading(planner: str) -> bool:
  """Whether ``Params.reading`` means anything to the planner (the robust FSM has none)."""
  return "reading" in get(planner).reads


def step_for(planner: str) -> StepFn:
  """The FSM step ``(state, x, f, params, dt, slot=None) -> state`` of a planner."""
  return get(planner).step


def init_for(planner: str, x0: jax.Array, heading: jax.Array, temperature: Any = None,
             reading: int = 0, history_len: int = params_lib.MAX_HISTORY
             ) -> state_lib.PlannerState:
  """The planner state at t = 0: Exploration from ``x0`` (2,), m, along ``heading`` (2,).

  ``temperature``: None for the exact logic, else T of the soft one, whose static
  ``reading`` this is (the exact logic reads ``Params.reading``). The robust fields are
  carried by the planners whose entry says ``robust`` ("robust" and "switch").
  """
  check(planner, temperature)
  return state_lib.init(x0, heading, history_len, temperature, robust=get(planner).robust,
                        reading=reading)


def plan_step(planner: str, state: state_lib.PlannerState, x: jax.Array, f: jax.Array,
              params: params_lib.Params, dt: float, slot: Any = None
              ) -> state_lib.PlannerState:
  """``step_for(planner)(state, x, f, params, dt, slot)``."""
  return step_for(planner)(state, x, f, params, dt, slot)
