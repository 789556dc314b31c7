"""The fast argument check of Formulation.rhs refuses exactly what the full checks refuse, with their words."""

import numpy as np
import pytest

from pmdyn.errors import InputError
from pmdyn.formulations.extended import TaskSpace

X0 = [0.05, -0.05, 0.1]


@pytest.fixture(scope="module")
def form():
    return TaskSpace("3rpr")


@pytest.fixture(scope="module")
def y0(form):
    return form.initial_state(X0, [0.1, -0.2, 0.3])


def test_the_common_call_gives_the_unchecked_numbers(form, y0):
    np.testing.assert_array_equal(form.rhs(0.25, y0), form.rhs_unchecked(0.25, y0))
    # what the fast check passes on to the full checks is accepted there: an int time, a list, ints
    np.testing.assert_array_equal(form.rhs(0, list(y0)), form.rhs_unchecked(0.0, y0))
    np.testing.assert_array_equal(form.rhs(np.float32(0.25), y0.astype(np.float32)),
                                  form.rhs_unchecked(0.25, y0.astype(np.float32).astype(float)))
    big = y0.copy()
    big[3:] = 1.7e308                               # the sum overflows: the full check finds every entry finite
    with pytest.raises(Exception) as info:
        form.rhs(0.0, big)
    assert "y[" not in str(info.value)              # (whatever the model says of such rates: not the state)


@pytest.mark.parametrize("bad, words", [
    (np.nan, "y[4] must be finite"), (np.inf, "y[4] must be finite"), (-np.inf, "y[4] must be finite")])
def test_a_non_finite_state_is_named(form, y0, bad, words):
    y = y0.copy()
    y[4] = bad
    with pytest.raises(InputError, match=words.replace("[", r"\[").replace("]", r"\]")):
        form.rhs(0.0, y)


def test_a_wrong_size_or_time_is_named(form, y0):
    with pytest.raises(InputError, match="y must be 6 numbers"):
        form.rhs(0.0, y0[:5])
    with pytest.raises(InputError, match="y must be 6 numbers"):
        form.rhs(0.0, y0.reshape(2, 3))
    with pytest.raises(InputError, match="t must be finite"):
        form.rhs(np.nan, y0)
    with pytest.raises(InputError, match="t must be a real number"):
        form.rhs(None, y0)


def test_a_non_finite_result_is_refused(form, y0, monkeypatch):
    def nan_rates(t, y):
        out = np.zeros(6)
        out[5] = np.nan
        return out
    monkeypatch.setattr(form, "rhs_unchecked", nan_rates)
    with pytest.raises(InputError, match="dy/dt is not finite at t = 0.5 s: entry 5"):
        form.rhs(0.5, y0)
