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


# ---- the checked call in C (pmdyn.codegen.fastcall) ---------------------------------------------------------
def _c_call(form):
    form.rhs(0.0, form.initial_state(X0))                  # binds it (on the first call)
    if not form._checked:
        pytest.skip("no C compiler or no Python headers: the Python path is the only one")
    return form._checked


def test_the_c_call_gives_the_kernels_numbers_in_a_new_array(form, y0):
    call = _c_call(form)
    first = call(0.25, y0)
    np.testing.assert_array_equal(first, form.rhs_unchecked(0.25, y0))
    second = call(0.25, y0 + 1e-3)
    assert first is not second and not np.shares_memory(first, second)
    assert not np.shares_memory(first, form.reduced.out) and first.dtype == np.float64 and first.shape == (6,)
    np.testing.assert_array_equal(first, form.rhs(0.25, y0))                # (unchanged by the later call)
    np.testing.assert_array_equal(form.rhs(np.float64(0.25), y0), first)     # a numpy float is a float


def test_the_c_call_passes_on_everything_it_does_not_check(form, y0):
    """What the C call does not pass (returns None for) is what the full checks then word or accept."""
    call = _c_call(form)
    bad = []
    for k, v in [(1, np.nan), (4, np.inf), (5, -np.inf)]:
        y = y0.copy()
        y[k] = v
        bad.append((0.0, y))
    bad += [(np.nan, y0), (np.inf, y0), (0, y0), (None, y0), (0.0, list(y0)), (0.0, y0.astype(np.float32)),
            (0.0, y0[:5]), (0.0, np.concatenate([y0, y0])), (0.0, y0.reshape(2, 3)),
            (0.0, np.repeat(y0, 2)[::2]), (0.0, y0.astype(">f8")), (0.0, y0.view(type("Sub", (np.ndarray,), {})))]
    for t, y in bad:
        assert call(t, y) is None, (t, y)
    assert call(0.0) is None and call(0.0, y0, y0) is None


def test_a_kernel_failure_or_a_non_finite_result_is_passed_on(form, y0):
    """A kernel's failure code and a non-finite result are never returned by the C call (the formulation's full
    path then words them): a stand-in kernel that fails, one that returns NaN, one that succeeds."""
    import ctypes

    from pmdyn.codegen.fastcall import bind

    _c_call(form)
    kernel = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_double),
                              ctypes.c_void_p)
    n = len(y0)

    def rates(value, code):
        def f(y, out, ctx):
            for i in range(n):
                out[i] = value if i == n - 1 else y[i]
            return code
        return kernel(f)

    buffers = np.zeros(n), np.zeros(n), np.zeros(4)
    for value, code, expect in [(1.0, 0, True), (1.0, 3, False), (np.nan, 0, False), (np.inf, 0, False)]:
        f = rates(value, code)
        call = bind(ctypes.cast(f, ctypes.c_void_p).value, *buffers, keep=f)
        out = call(0.0, y0)
        if expect:
            np.testing.assert_array_equal(out, np.concatenate([y0[:-1], [value]]))
        else:
            assert out is None


def test_without_the_c_call_the_python_path_checks(monkeypatch, y0):
    from pmdyn.codegen import fastcall
    monkeypatch.setattr(fastcall, "_MODULE", {"module": None})       # (no compiler or no Python headers)
    form = TaskSpace("3rpr")
    np.testing.assert_array_equal(form.rhs(0.25, y0), form.rhs_unchecked(0.25, y0))
    assert form._checked is False
    y = y0.copy()
    y[4] = np.nan
    with pytest.raises(InputError, match=r"y\[4\] must be finite"):
        form.rhs(0.0, y)
