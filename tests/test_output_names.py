"""The core owns the output layout: Python's result columns, the default and reconstruction
outputs, and the command line's rows name the core's output columns."""

from __future__ import annotations

import pytest

from crashmc import _core
from crashmc.cli.commands import SPEED_ROWS
from crashmc.cli.report import FIELDS, SOLVE_ROWS
from crashmc.mc.plan import DEFAULT_OUTPUTS, MODELS, RATIO_FORMS, RECONSTRUCTION_OUTPUTS, core_model
from crashmc.results import columns

from conftest import RESULT_OUTPUTS

MODES = {"crash3": ["front/front"], "energy": ["pinned", "sideswipe"], "momentum": list(RATIO_FORMS)}


@pytest.mark.parametrize("cls, names", RESULT_OUTPUTS)
def test_result_columns_are_the_cores(cls, names):
    assert columns(cls) == [*names, "status"]


@pytest.mark.parametrize("model", MODELS)
def test_default_and_reconstruction_outputs_are_core_outputs(model):
    default, recon = DEFAULT_OUTPUTS[model], RECONSTRUCTION_OUTPUTS[model]
    assert len(set(default)) == len(default) and default[: len(recon)] == recon
    for mode in MODES[model]:
        names = core_model(model, mode).output_names
        assert set(default) <= set(names), set(default) - set(names)


def test_crash3_outputs_are_the_core_columns_and_bes():
    assert core_model("crash3", "front/front").output_names == [*_core.CRASH3_OUTPUTS, "bes1", "bes2"]


def test_solve_rows_are_outputs_of_both_methods():
    assert set(SOLVE_ROWS) <= set(_core.ENERGY_OUTPUTS)
    assert set(SOLVE_ROWS) - set(_core.MOMENTUM_OUTPUTS) == {"v1", "v2"}
    assert set(SPEED_ROWS) <= set(_core.SPEED_OUTPUTS) and {"v1", "v2"} <= set(SPEED_ROWS)


def test_every_labelled_field_is_a_core_output():
    outputs = set().union(*(core_model(m, MODES[m][0]).output_names for m in MODELS))
    assert set(FIELDS) - outputs == {"crush_energy"}  # the evidence's crush energy, no model output
