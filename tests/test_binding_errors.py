"""The exceptions are the binding's: defined in crashmc._core, re-exported by crashmc.errors,
picklable (a Dask worker's error reaches the caller whole), and raised by the core's errors
through one mapping; the extension imports nothing from the Python package."""

from __future__ import annotations

import pickle
from pathlib import Path

import pytest

import crashmc
from crashmc import _core, errors, mc
from crashmc.case import CaseError


def test_the_exceptions_are_defined_in_the_binding():
    assert errors.InputError is _core.InputError is crashmc.InputError
    assert errors.InternalError is _core.InternalError
    assert issubclass(_core.InputError, ValueError) and issubclass(_core.InternalError, RuntimeError)
    assert _core.InputError.__module__ == "crashmc._core"
    # the extension raises them itself: it names no module of the Python package
    assert b"crashmc.errors" not in Path(_core.__file__).read_bytes()


def test_a_core_error_arrives_as_input_error_naming_the_argument():
    with pytest.raises(crashmc.InputError) as info:
        mc.run("momentum", {"m1": 1500.0}, n=1000, seed=1)
    assert info.value.arg == "m2" and "missing" in info.value.rule


@pytest.mark.parametrize(
    "error",
    [
        errors.InputError("m1", "must be > 0", -1.0),
        errors.InputError("m1", "must be > 0", show_value=False),
        CaseError("case.toml", "vehicle1.mass", "must be > 0", 3),
    ],
)
def test_input_errors_pickle_whole(error):
    back = pickle.loads(pickle.dumps(error))
    assert type(back) is type(error) and str(back) == str(error) and back.args == error.args
    assert vars(back) == vars(error)


def test_the_record_layout_refuses_an_index_outside_the_record():
    layout = _core.RecordLayout(3, 4, 1, 2)
    assert layout.width == 3 + 4 + 1 + 2 + 2 * (1 + layout.CHECKS + layout.DERIVED)
    assert layout.output(0) == 3 and layout.aux(0) == 7 and layout.log_likelihood == 8 and layout.status == 9
    assert layout.item_log_likelihood(1) == 10 + 6 and layout.item_derived(1, 2) == 16 + 1 + 2 + 2
    for bad in (lambda: layout.input(3), lambda: layout.output(4), lambda: layout.aux(1), lambda: layout.item_check(2, 0)):
        with pytest.raises(IndexError):
            bad()
    with pytest.raises(ValueError):
        layout.item_check(0, layout.CHECKS)
