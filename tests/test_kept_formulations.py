"""simulate keeps the formulations it built for its next call with the same model, formulation, parameters,
backend and path: a kept one must give what a new one gives, whatever the call before it did."""

from __future__ import annotations

import importlib
import threading
from dataclasses import dataclass, replace

import numpy as np
import pytest

import pmdyn
from pmdyn.formulations.registry import specification

sim = importlib.import_module("pmdyn.simulation.simulate")      # the module (pmdyn.simulation.simulate is the function)

X0 = [0.0, 0.0, 1.1, 0.0, 0.0, 0.0]


def _run(**kw):
    kw = {**dict(t_end=0.3, samples=30, method="rkf45", rtol=0.0, atol=1e-8), **kw}
    return pmdyn.simulate(kw.pop("x0", X0), **kw)


def _fresh(**kw):
    sim._BUILT.clear()
    return _run(**kw)


@pytest.mark.parametrize("before", [dict(inputs=[40.0] * 6), dict(x0=[0.05, -0.02, 1.05, 0.01, 0.0, -0.02]),
                                    dict(method="dop853", rtol=1e-9, atol=1e-9), dict(checks=True)])
def test_a_kept_formulation_gives_what_a_new_one_gives(before):
    """After a call with inputs, another start, another method or the checks, the next call equals a fresh run."""
    ref = _fresh()
    _run(**before)
    assert sim._BUILT, "the formulation was not kept"
    again = _run()
    assert np.array_equal(again.state, ref.state) and np.array_equal(again.pose, ref.pose)
    assert np.array_equal(again.legs, ref.legs) and np.array_equal(again.energy, ref.energy)


def test_other_parameters_get_their_own_formulation():
    """A changed parameter set is a new key: its numbers, not the kept formulation's."""
    P = specification("srspm").check_parameters(None)
    heavier = replace(P, platform_mass=P.platform_mass * 2)
    a, b = _fresh(), _run(params=heavier)
    assert not np.allclose(a.pose[-1], b.pose[-1])
    assert np.array_equal(_fresh(params=heavier).state, _run(params=heavier).state)


def test_concurrent_calls_never_share_a_formulation():
    """Threads running one model at once each take their own formulation and get the same numbers."""
    ref = _fresh()
    out, errors = [], []

    def work():
        try:
            out.append(_run().state)
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)

    threads = [threading.Thread(target=work) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert all(np.array_equal(s, ref.state) for s in out)
    assert all(len(kept) <= 2 for kept in sim._BUILT.values())


def test_only_immutable_parameter_sets_are_kept():
    """A parameter set that is not a frozen dataclass is never a key (it could change under the kept formulation)."""
    @dataclass
    class Loose:
        mass: float = 1.0

    spec = specification("srspm")
    assert sim._kept_key(spec, "ecs-task", Loose(), None, True) is None
    assert sim._kept_key(spec, "ecs-task", object(), None, True) is None
    assert sim._kept_key(spec, "ecs-task", spec.check_parameters(None), None, True) is not None
