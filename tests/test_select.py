"""The planner table (``planning.select.TABLE``) and the FSM's modes (``planning.modes``)
reach every place that names them: the configs' choices, ``run --planner``, the refusal of
unread fields, the metrics' columns and the plots."""

import argparse

import pytest

from mjx_explorer import user_input
from mjx_explorer import params as params_lib
from mjx_explorer import run_flags
from mjx_explorer.planning import fsm, modes, robust, select
from mjx_explorer.study import configs
from mjx_explorer.study import results as results_lib
from mjx_explorer.viz import paper


def test_config_and_run_choices_are_the_table():
  assert select.NAMES == tuple(p.name for p in select.TABLE)
  assert configs.SWEEP["planner"].choices == select.NAMES
  p = argparse.ArgumentParser()
  run_flags.add(p)
  action = next(a for a in p._actions if a.dest == "planner")
  assert tuple(action.choices) == select.RUN_CHOICES == ("paper", "robust")


def test_unread_fields_derive_from_what_each_planner_reads():
  assert set(select.OWN_FIELDS) <= set(params_lib.FIELDS)
  for field in select.OWN_FIELDS:
    assert select.readers(field), f"no planner reads {field}"
  for p in select.TABLE:
    assert user_input.IGNORED[("planner", p.name)] == select.unread(p.name)
    assert set(select.unread(p.name)) == set(select.OWN_FIELDS) - set(p.reads)
    assert select.has_reading(p.name) == ("reading" in p.reads)
  assert set(select.unread("paper")) == {"variant"}
  assert set(select.unread("robust")) == {"variant", "reading"}
  assert select.unread("switch") == {}
  assert select.unread("robust")["reading"].endswith('(use planner "paper" or "switch")')
  assert select.unread("paper")["variant"].startswith('is read by planner "switch" only')


def test_refusals_name_the_table():
  with pytest.raises(ValueError, match="choose paper, robust, switch"):
    select.get("nope")
  with pytest.raises(ValueError, match="runs the paper's planner only"):
    select.check("robust", temperature=0.5)
  assert select.step_for("paper") is fsm.step and select.step_for("robust") is robust.step


def test_modes_reach_metrics_and_plots():
  assert modes.NAMES == ("Exploration", "Bouncing", "Error")
  assert (modes.EXPLORE, modes.BOUNCE, modes.ERROR) == (0, 1, 2)
  columns = results_lib.metric_columns()
  assert all(f"t_{m.key}" in columns for m in modes.MODES)
  assert paper.MODE_COLOURS == tuple(m.colour for m in modes.MODES)
  assert fsm.MODE_NAMES is modes.NAMES and fsm.ERROR == modes.ERROR


def test_ordered_takes_one_update_per_mode():
  assert modes.ordered(error=3, explore=1, bounce=2) == (1, 2, 3)
  with pytest.raises(TypeError, match="one value per FSM mode"):
    modes.ordered(explore=1, bounce=2)
