"""Issue 15: the thesis's wrench matrix H against (dl/dx)^-T; conditioning of the extended-space maps."""

import numpy as np
import pytest

from pmdyn.control.wrench import conditioning, jacobians, wrench_matrices
from pmdyn.errors import KinematicsError, SingularityError
from pmdyn.mechanisms.srspm.specification import ExtendedTask


@pytest.fixture(scope="module")
def task():
    return ExtendedTask()


def test_pseudoinverse_H_equals_inverse_transpose(task):
    rng = np.random.default_rng(4)
    for _ in range(10):
        x = np.r_[rng.uniform(-0.3, 0.3, 2), rng.uniform(0.6, 1.4), rng.uniform(-0.2, 0.2, 3)]
        H, Hl = wrench_matrices(task, x)
        assert np.abs(H - Hl).max() < 1e-11 * np.abs(Hl).max()
        Sx, St, _, _, _ = jacobians(task, x)
        # S_theta = S_x dx/dtheta: the chain rule the equality rests on
        assert np.abs(St - Sx @ Hl.T).max() < 1e-10 * np.abs(St).max()
        assert np.array_equal(Sx[:6], np.eye(6))


def test_conditioning_grows_towards_base_plane(task):
    zs = [0.5, 0.05, 0.005]
    c = conditioning(task, [[0, 0, z, 0, 0, 0] for z in zs])
    assert c["ok"].all()
    assert np.all(np.diff(c["J_eta_qx"]) > 0) and np.all(np.diff(c["dl_dx"]) > 0)
    assert c["J_eta_qx"][-1] > 100 * c["J_eta_qx"][0]
    assert c["J_eta_q"].max() < 10            # the task map's per-leg blocks stay well conditioned there


def test_singular_pose_raises(task):
    with pytest.raises((SingularityError, KinematicsError)):
        wrench_matrices(task, [0, 0, 0.0, 0, 0, 0])
    c = conditioning(task, [[0, 0, 0.0, 0, 0, 0]])
    assert not c["ok"][0] or c["dl_dx"][0] > 1e12
