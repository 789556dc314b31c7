"""The inverse dynamics organised around the platform's twist and wrench (pmdyn.symbolic.newton_euler) against
the ECS -> task-space inverse dynamics of ExtendedTask (its numpy path), and against the forward dynamics."""

import numpy as np
import pytest

from pmdyn.mechanisms.srspm.inverse_ne import TwistInverse
from pmdyn.mechanisms.srspm.specification import ExtendedTask


@pytest.fixture(scope="module")
def twist():
    return TwistInverse(ExtendedTask(compiled=False))


def _states(n, seed):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        x = np.r_[rng.uniform(-0.2, 0.2, 2), rng.uniform(0.9, 1.3), rng.uniform(-0.15, 0.15, 3)]
        yield x, rng.normal(0, 0.5, 6), rng.normal(0, 2, 6)


def test_twist_inverse_equals_the_extended_space_inverse(twist):
    task = twist.task
    for x, xd, xdd in _states(12, 5):
        f, Qx = twist(x, xd, xdd)
        f_ref, Qx_ref = task.inverse_dynamics_reference(None, x, xd, xdd)
        assert np.max(np.abs(f - f_ref)) <= 1e-10 * max(1.0, np.max(np.abs(f_ref)))
        assert np.max(np.abs(Qx - Qx_ref)) <= 1e-10 * max(1.0, np.max(np.abs(Qx_ref)))


def test_twist_inverse_inverts_the_forward_dynamics(twist):
    task = twist.task
    for x, xd, xdd in _states(4, 6):
        f, _ = twist(x, xd, xdd)
        task.inputs = f
        assert np.allclose(task.accelerations(0.0, np.r_[x, xd])[0], xdd, rtol=1e-9, atol=1e-9)
    task.inputs = np.zeros(6)
