"""Tests of pmdyn.kinematics.rotations and pmdyn.mechanisms.srspm.kinematics (conventions §1, §3, §4.3, book Appendix D).

Reference numbers printed in conventions §1 (book Appendix D) are compared with half a unit in their last
printed digit.
Derivatives are checked three ways: against central finite differences (tolerances from the step),
against an independent sympy derivation, and against each other (J xdot = qdot).
"""

import numpy as np
import pytest
import sympy as sp

from pmdyn.errors import KinematicsError
from pmdyn.kinematics import rotations as rt
from pmdyn.mechanisms.srspm import kinematics as srspm
from pmdyn.mechanisms.srspm.parameters import SRSPMParameters

X0 = np.array([0.0, 0.0, 1.1, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def params():
    return SRSPMParameters.thesis()


def workspace_poses(n, seed):
    """Random poses in the box |x|, |y| <= 0.3, z in [0.8, 1.4], |c_k| <= 0.15."""
    rng = np.random.default_rng(seed)
    lo = np.array([-0.3, -0.3, 0.8, -0.15, -0.15, -0.15])
    hi = np.array([0.3, 0.3, 1.4, 0.15, 0.15, 0.15])
    return lo + (hi - lo) * rng.random((n, 6))


def cayley_by_inverse(c):
    """R = (I - S)^-1 (I + S), the defining form, by a linear solve (independent of rt.cayley)."""
    S = np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
    return np.linalg.solve(np.eye(3) - S, np.eye(3) + S)


# ================================================================================================ rotations
def test_skew_and_vee():
    rng = np.random.default_rng(0)
    v, w = rng.normal(size=(2, 5, 4, 3))
    S = rt.skew(v)
    assert S.shape == (5, 4, 3, 3)
    np.testing.assert_allclose(np.einsum("...ij,...j->...i", S, w), np.cross(v, w), atol=1e-15)
    np.testing.assert_array_equal(S, -np.swapaxes(S, -1, -2))
    np.testing.assert_array_equal(rt.vee(S), v)
    np.testing.assert_array_equal(rt.skew(v[0, 0]), S[0, 0])  # single-vector path = batched path
    # vee takes (3,2), (1,3), (2,1) and does not symmetrise
    M = np.arange(9.0).reshape(3, 3)
    np.testing.assert_array_equal(rt.vee(M), [M[2, 1], M[0, 2], M[1, 0]])
    with pytest.raises(KinematicsError):
        rt.skew(np.zeros(4))


def test_elementary_rotations():
    a = 0.3
    c, s = np.cos(a), np.sin(a)
    np.testing.assert_array_equal(rt.rot_x(a), [[1, 0, 0], [0, c, -s], [0, s, c]])
    np.testing.assert_array_equal(rt.rot_y(a), [[c, 0, s], [0, 1, 0], [-s, 0, c]])
    np.testing.assert_array_equal(rt.rot_z(a), [[c, -s, 0], [s, c, 0], [0, 0, 1]])
    angles = np.linspace(-2, 2, 7).reshape(7, 1)
    assert rt.rot_y(angles).shape == (7, 1, 3, 3)
    np.testing.assert_array_equal(rt.rot_y(angles)[3, 0], rt.rot_y(angles[3, 0]))


def test_cayley_is_a_rotation():
    rng = np.random.default_rng(1)
    c = rng.normal(scale=2.0, size=(200, 3))
    R = rt.cayley(c)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape), atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-14)
    for k in range(0, 200, 17):
        np.testing.assert_allclose(R[k], cayley_by_inverse(c[k]), atol=1e-14)
        np.testing.assert_array_equal(rt.cayley(c[k]), rt.cayley(c[k]))
        np.testing.assert_allclose(rt.cayley(c[k]), R[k], atol=1e-15)  # single path = batched path


@pytest.mark.parametrize("axis, elementary", [(0, rt.rot_x), (1, rt.rot_y), (2, rt.rot_z)])
@pytest.mark.parametrize("value", [-3.0, -0.4, 0.15, 1.0, 7.5])
def test_cayley_about_an_axis_is_rotation_by_twice_atan(axis, elementary, value):
    c = np.zeros(3)
    c[axis] = value
    np.testing.assert_allclose(rt.cayley(c), elementary(2 * np.arctan(value)), atol=1e-15)


def test_cayley_inverse_round_trip():
    rng = np.random.default_rng(2)
    c = rng.normal(scale=1.5, size=(100, 3))
    np.testing.assert_allclose(rt.cayley_inverse(rt.cayley(c)), c, rtol=1e-12, atol=1e-13)
    # from an axis-angle rotation: c = tan(angle/2) k
    k = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
    angle = 2.5
    K = rt.skew(k)
    R = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
    np.testing.assert_allclose(rt.cayley_inverse(R), np.tan(angle / 2) * k, rtol=1e-13)
    with pytest.raises(KinematicsError, match="pi"):
        rt.cayley_inverse(rt.rot_x(np.pi))


def _rdot_fd(c, cdot, h=1e-5):
    return (rt.cayley(c + h * cdot) - rt.cayley(c - h * cdot)) / (2 * h)


def test_angular_velocities_match_rotation_rate():
    # central difference with h = 1e-5: truncation ~ h^2 |R'''| ~ 1e-9, rounding ~ eps / h ~ 1e-11
    rng = np.random.default_rng(3)
    for _ in range(20):
        c, cdot = rng.normal(scale=0.7, size=(2, 3))
        R, Rdot = rt.cayley(c), _rdot_fd(c, cdot)
        np.testing.assert_allclose(rt.omega_body(c, cdot), rt.vee(R.T @ Rdot), atol=1e-8)
        np.testing.assert_allclose(rt.omega_world(c, cdot), rt.vee(Rdot @ R.T), atol=1e-8)
        np.testing.assert_allclose(rt.cayley_rate_body(c) @ cdot, rt.omega_body(c, cdot), atol=1e-15)
        np.testing.assert_allclose(rt.cayley_rate_world(c) @ cdot, rt.omega_world(c, cdot), atol=1e-15)
        # omega_w = R omega_b
        np.testing.assert_allclose(R @ rt.omega_body(c, cdot), rt.omega_world(c, cdot), atol=1e-14)
    # at c = 0, omega = 2 cdot (conventions §3)
    np.testing.assert_allclose(rt.omega_body(np.zeros(3), [0.1, 0.2, 0.3]), [0.2, 0.4, 0.6], atol=1e-16)
    # batched and explicit-matrix forms agree with the single ones
    c, cdot = rng.normal(size=(2, 8, 3))
    np.testing.assert_allclose(np.einsum("nij,nj->ni", rt.cayley_rate_body(c), cdot), rt.omega_body(c, cdot),
                               atol=1e-15)
    np.testing.assert_allclose(rt.cayley_rate_world(c)[5], rt.cayley_rate_world(c[5]), atol=1e-16)


def test_angular_accelerations():
    # omega along c(t) = c0 + v t + a t^2/2, differentiated at t = 0 by central differences (h = 1e-5)
    rng = np.random.default_rng(4)
    h = 1e-5
    for _ in range(10):
        c0, v, a = rng.normal(scale=0.6, size=(3, 3))
        for omega, alpha in ((rt.omega_world, rt.alpha_world), (rt.omega_body, rt.alpha_body)):
            fd = (omega(c0 + h * v + h * h / 2 * a, v + h * a) - omega(c0 - h * v + h * h / 2 * a, v - h * a)) / (2 * h)
            np.testing.assert_allclose(alpha(c0, v, a), fd, atol=1e-8)


# ================================================================================================ IK values
def test_reference_pose_values(params):
    theta, phi, psi = srspm.ik(params, X0)
    # conventions §1, 10 / 6 decimals
    np.testing.assert_allclose(theta, 1.2083279353, rtol=0, atol=5e-11)
    np.testing.assert_allclose(phi, [-0.176180, -0.266725, 0.423902, 0.423902, -0.266725, -0.176180], rtol=0, atol=5e-7)
    np.testing.assert_allclose(psi, [0.390648, 0.337095, -0.050062, 0.050062, -0.337095, -0.390648], rtol=0, atol=5e-7)
    assert theta.shape == phi.shape == psi.shape == (6,)


def test_coplanar_platform_leg_length(params):
    # conventions §1: z = 0, R = I gives l = |b_i - a_{l,i}| = 0.50006 (5 d.p.); the legs are horizontal
    theta, phi, psi = srspm.ik(params, np.zeros(6))
    np.testing.assert_allclose(theta, 0.50006, rtol=0, atol=5e-6)
    np.testing.assert_allclose(np.abs(phi), np.pi / 2, atol=1e-15)


def test_round_trip_rebuilds_platform(params):
    X = workspace_poses(300, seed=10)
    theta, phi, psi = srspm.ik(params, X)
    ez = np.array([0.0, 0.0, 1.0])
    rebuilt = params.base_points + theta[..., None] * (rt.rot_y(phi) @ rt.rot_x(psi) @ ez)
    direct = np.array([x[:3] + params.platform_points @ cayley_by_inverse(x[3:]).T for x in X])
    np.testing.assert_allclose(rebuilt, direct, rtol=0, atol=1e-12)
    np.testing.assert_allclose(srspm.platform_vertices(params, X), direct, rtol=0, atol=1e-14)
    assert np.all(np.abs(psi) < np.pi / 2)


def test_leg_axes(params):
    X = workspace_poses(50, seed=11)
    _, phi, psi = srspm.ik(params, X)
    u = srspm.leg_axes(params, X)
    formula = np.stack([np.sin(phi) * np.cos(psi), -np.sin(psi), np.cos(phi) * np.cos(psi)], axis=-1)
    np.testing.assert_allclose(u, formula, atol=1e-15)
    d = srspm.platform_vertices(params, X) - params.base_points
    np.testing.assert_allclose(u, d / np.linalg.norm(d, axis=-1, keepdims=True), atol=1e-15)
    assert srspm.leg_axes(params, X[0]).shape == (6, 3)


def test_vectorised_equals_loop(params):
    X = workspace_poses(25, seed=12)
    Xd, Xdd = np.random.default_rng(13).normal(size=(2, 25, 6))
    batched = {
        "ik": srspm.ik(params, X),
        "vel": srspm.ik_velocity(params, X, Xd),
        "acc": srspm.ik_acceleration(params, X, Xd, Xdd),
        "jac": srspm.ik_jacobian(params, X),
        "leg": srspm.leg_jacobian(params, X),
        "vert": srspm.platform_vertices(params, X),
        "axes": srspm.leg_axes(params, X),
    }
    assert batched["jac"].shape == (25, 18, 6) and batched["leg"].shape == (25, 6, 6)
    for n in range(25):
        single = {
            "ik": srspm.ik(params, X[n]),
            "vel": srspm.ik_velocity(params, X[n], Xd[n]),
            "acc": srspm.ik_acceleration(params, X[n], Xd[n], Xdd[n]),
            "jac": srspm.ik_jacobian(params, X[n]),
            "leg": srspm.leg_jacobian(params, X[n]),
            "vert": srspm.platform_vertices(params, X[n]),
            "axes": srspm.leg_axes(params, X[n]),
        }
        # rtol 1e-13: the single-pose path builds R from Python floats, so results may differ by a few ulps
        for key, value in single.items():
            if isinstance(value, tuple):
                for a, b in zip(value, batched[key]):
                    np.testing.assert_allclose(a, b[n], rtol=1e-13, atol=1e-14, err_msg=key)
            else:
                np.testing.assert_allclose(value, batched[key][n], rtol=1e-13, atol=1e-14, err_msg=key)
    # a list input works like an array
    np.testing.assert_array_equal(srspm.ik(params, list(X[0]))[0], srspm.ik(params, X[0])[0])


# ================================================================================================ derivatives
def _trajectory(seed, t):
    """x(t) = x0 + A sin(w t + p) inside the workspace, with exact first and second derivatives."""
    rng = np.random.default_rng(seed)
    x0 = np.array([0.0, 0.0, 1.1, 0.0, 0.0, 0.0]) + rng.uniform(-0.1, 0.1, 6)
    A = rng.uniform(0.02, 0.15, 6)
    w = rng.uniform(0.5, 2.0, 6)
    p = rng.uniform(0, 2 * np.pi, 6)
    t = np.asarray(t)[..., None]
    return x0 + A * np.sin(w * t + p), A * w * np.cos(w * t + p), -A * w**2 * np.sin(w * t + p)


@pytest.mark.parametrize("seed", [20, 21, 22, 23])
def test_velocity_and_acceleration_vs_finite_differences(params, seed):
    t = np.linspace(0.0, 3.0, 31)
    X, Xd, Xdd = _trajectory(seed, t)
    q = np.array(srspm.ik_velocity(params, X, Xd))
    qq = np.array(srspm.ik_acceleration(params, X, Xd, Xdd))
    # Velocity: central difference, h = 1e-4. Truncation h^2/6 |q'''| with |q'''| = O(10) here gives
    # ~2e-8; rounding eps |q| / h ~ 3e-12. Tolerance 1e-6.
    h = 1e-4
    qp = np.array(srspm.ik(params, _trajectory(seed, t + h)[0]))
    qm = np.array(srspm.ik(params, _trajectory(seed, t - h)[0]))
    np.testing.assert_allclose(q, (qp - qm) / (2 * h), rtol=0, atol=1e-6)
    # Acceleration: second central difference, h = 2e-4. Truncation h^2/12 |q''''| ~ 1e-7 for
    # |q''''| = O(30); rounding 4 eps |q| / h^2 ~ 2e-8. Tolerance 1e-6.
    h = 2e-4
    qp = np.array(srspm.ik(params, _trajectory(seed, t + h)[0]))
    q0 = np.array(srspm.ik(params, X))
    qm = np.array(srspm.ik(params, _trajectory(seed, t - h)[0]))
    np.testing.assert_allclose(qq, (qp - 2 * q0 + qm) / h**2, rtol=0, atol=1e-6)
    # the derivatives are not trivially small (the comparison has teeth)
    assert np.abs(q).max() > 0.05 and np.abs(qq).max() > 0.05


def test_jacobian_vs_finite_differences(params):
    # central differences, h = 1e-6: truncation ~ h^2 |q'''| ~ 1e-11, rounding ~ eps / h ~ 2e-10
    h = 1e-6
    for x in workspace_poses(10, seed=30):
        J = srspm.ik_jacobian(params, x)
        assert J.shape == (18, 6)
        fd = np.empty((18, 6))
        for k in range(6):
            e = np.zeros(6)
            e[k] = h
            (lp, fp, sp_), (lm, fm, sm) = srspm.ik(params, x + e), srspm.ik(params, x - e)
            fd[:, k] = np.concatenate([fp - fm, sp_ - sm, lp - lm]) / (2 * h)
        np.testing.assert_allclose(J, fd, rtol=0, atol=1e-8)
        np.testing.assert_allclose(srspm.leg_jacobian(params, x), J[12:], rtol=0, atol=1e-15)


def test_velocity_equals_jacobian_times_rate(params):
    X = workspace_poses(40, seed=31)
    Xd = np.random.default_rng(32).normal(size=(40, 6))
    ld, phid, psid = srspm.ik_velocity(params, X, Xd)
    Jxd = np.einsum("nij,nj->ni", srspm.ik_jacobian(params, X), Xd)
    np.testing.assert_allclose(np.concatenate([phid, psid, ld], axis=-1), Jxd, rtol=0, atol=1e-13)


def test_leg_jacobian_classic_form(params):
    # row i = [u_i, (R a_i x u_i)^T G_w(c)]: at c = 0, G_w = 2 I, so the moment part is 2 (a_i x u_i)
    x = np.array([0.05, -0.1, 1.0, 0.0, 0.0, 0.0])
    u = srspm.leg_axes(params, x)
    J = srspm.leg_jacobian(params, x)
    np.testing.assert_allclose(J[:, :3], u, atol=1e-15)
    np.testing.assert_allclose(J[:, 3:], 2 * np.cross(params.platform_points, u), atol=1e-15)


@pytest.fixture(scope="module")
def sympy_leg_derivatives():
    """q(t) and its first two t-derivatives for one leg along x(t) = x0 + v t + a t^2/2, by sympy.

    Built from R = (I - S(c))^-1 (I + S(c)) and the conventions §4.3 formulas, so neither the Cayley
    closed form nor the chain-rule expressions of the implementation are reused.
    """
    t = sp.Symbol("t", real=True)
    x0 = sp.symbols("x0:6", real=True)
    v = sp.symbols("v0:6", real=True)
    a = sp.symbols("a0:6", real=True)
    al = sp.symbols("al0:3", real=True)
    b = sp.symbols("b0:3", real=True)
    xt = [x0[k] + v[k] * t + a[k] * t**2 / 2 for k in range(6)]
    c = sp.Matrix(xt[3:])
    S = sp.Matrix([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]])
    # (I - S)^-1 = adj(I - S) / det(I - S), written out to keep the expression small
    M = sp.eye(3) - S
    R = (M.adjugate() * (sp.eye(3) + S)) / M.det()
    d = sp.Matrix(xt[:3]) + R * sp.Matrix(al) - sp.Matrix(b)
    l = sp.sqrt(d.dot(d))
    psi = sp.atan2(-d[1], sp.sqrt(d[0] ** 2 + d[2] ** 2))
    phi = sp.atan2(d[0], d[2])
    exprs = []
    for q in (l, phi, psi):
        dq = sp.diff(q, t)
        exprs += [dq.subs(t, 0), sp.diff(dq, t).subs(t, 0)]
    return sp.lambdify([x0, v, a, al, b], exprs, "math")


def test_derivatives_vs_sympy(params, sympy_leg_derivatives):
    f = sympy_leg_derivatives
    rng = np.random.default_rng(40)
    X = workspace_poses(4, seed=41)
    for x in X:
        v, acc = rng.normal(scale=0.5, size=(2, 6))
        ld, phid, psid = srspm.ik_velocity(params, x, v)
        ldd, phidd, psidd = srspm.ik_acceleration(params, x, v, acc)
        Jv = srspm.ik_jacobian(params, x) @ v
        for i in range(6):
            ref = f(list(x), list(v), list(acc), list(params.platform_points[i]), list(params.base_points[i]))
            got = [ld[i], ldd[i], phid[i], phidd[i], psid[i], psidd[i]]
            np.testing.assert_allclose(got, ref, rtol=0, atol=1e-10, err_msg=f"leg {i + 1}")
            np.testing.assert_allclose([Jv[12 + i], Jv[i], Jv[6 + i]], [ref[0], ref[2], ref[4]], rtol=0, atol=1e-10)


# ================================================================================================ errors
def test_bad_input_shapes_and_values(params):
    for bad in (np.zeros(5), np.zeros((2, 3, 6)), np.zeros((3, 5)), 1.0, "pose"):
        with pytest.raises(KinematicsError):
            srspm.ik(params, bad)
    x = X0.copy()
    x[4] = np.nan
    for f in (lambda: srspm.ik(params, x), lambda: srspm.ik_jacobian(params, x),
              lambda: srspm.platform_vertices(params, x), lambda: srspm.leg_axes(params, x)):
        with pytest.raises(KinematicsError, match="finite"):
            f()
    with pytest.raises(KinematicsError, match="xdot.*finite"):
        srspm.ik_velocity(params, X0, [0, 0, np.inf, 0, 0, 0])
    with pytest.raises(KinematicsError, match="xddot"):
        srspm.ik_acceleration(params, X0, np.zeros(6), np.zeros((1, 6)))
    with pytest.raises(KinematicsError, match="xdot"):
        srspm.ik_velocity(params, np.tile(X0, (3, 1)), np.zeros((2, 6)))
    X = np.tile(X0, (5, 1))
    X[3, 0] = np.inf
    with pytest.raises(KinematicsError, match="sample 3"):
        srspm.ik(params, X)


@pytest.mark.parametrize("leg", range(6))
def test_leg_too_short_names_the_leg(params, leg):
    # put platform joint `leg` on its base joint: d = 0 for that leg only
    x = np.zeros(6)
    x[3:] = [0.05, -0.03, 0.02]
    x[:3] = params.base_points[leg] - cayley_by_inverse(x[3:]) @ params.platform_points[leg]
    for f in (srspm.ik, srspm.ik_jacobian, srspm.leg_jacobian, srspm.leg_axes):
        with pytest.raises(KinematicsError, match=rf"^leg {leg + 1} has length .* < 1e-09 m") as info:
            f(params, x)
        assert "pose x = [" in str(info.value)
    with pytest.raises(KinematicsError, match=rf"^leg {leg + 1} "):
        srspm.ik_velocity(params, x, np.ones(6))
    srspm.platform_vertices(params, x)  # vertices stay defined


@pytest.mark.parametrize("leg", range(6))
def test_gimbal_singularity_names_the_leg(params, leg):
    # d along +y for one leg: cos psi = 0 and phi is undefined; a generic rotation keeps the other legs regular
    c = np.array([0.04, 0.07, -0.05])
    x = np.concatenate([params.base_points[leg] - cayley_by_inverse(c) @ params.platform_points[leg]
                        + [0.0, 0.4, 0.0], c])
    for f in (srspm.ik, srspm.ik_jacobian, lambda p, x: srspm.ik_acceleration(p, x, x, x)):
        with pytest.raises(KinematicsError, match=rf"^leg {leg + 1} is at its U-joint gimbal singularity"):
            f(params, x)
    # the leg length and axis are still defined there
    np.testing.assert_allclose(srspm.leg_axes(params, x)[leg], [0.0, 1.0, 0.0], atol=1e-15)
    assert srspm.leg_jacobian(params, x).shape == (6, 6)


def test_stroke_limits(params):
    p = params.replace(stroke=(1.0, 1.3))
    srspm.ik(p, X0)  # all legs 1.2083
    for x in (np.array([0.25, 0.1, 1.1, 0, 0, 0]), np.array([-0.2, 0.15, 0.9, 0, 0, 0])):
        # which leg leaves the stroke first, computed here directly (c = 0)
        l = np.linalg.norm(x[:3] + params.platform_points - params.base_points, axis=1)
        out = np.flatnonzero((l < 1.0) | (l > 1.3))
        assert out.size > 0 and out.size < 6
        with pytest.raises(KinematicsError, match=rf"^leg {out[0] + 1} length .* outside the stroke \[1, 1.3\] m"):
            srspm.ik(p, x)
        with pytest.raises(KinematicsError, match="stroke"):
            srspm.leg_jacobian(p, x)
        srspm.ik(params, x)  # reachable without the limit
        srspm.leg_axes(p, x)  # the axis does not depend on the stroke


def test_trajectory_errors_name_the_sample(params):
    X = workspace_poses(8, seed=50)
    leg = 4
    X[5, :3] = params.base_points[leg] - cayley_by_inverse(X[5, 3:]) @ params.platform_points[leg]
    with pytest.raises(KinematicsError, match=rf"^sample 5: leg {leg + 1} has length") as info:
        srspm.ik(params, X)
    assert np.array2string(X[5], precision=6, separator=", ")[:12] in str(info.value)
    with pytest.raises(KinematicsError, match=rf"^sample 5: leg {leg + 1}"):
        srspm.ik_velocity(params, X, np.zeros_like(X))
