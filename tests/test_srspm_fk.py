"""Complete forward kinematics of the SRSPM by homotopy continuation (pmdyn.mechanisms.srspm.fk, .homotopy)."""

import numpy as np
import pytest
import sympy as sp

from pmdyn.errors import KinematicsError
from pmdyn.mechanisms.srspm.fk import forward_kinematics
from pmdyn.kinematics import homotopy as hom
from pmdyn.mechanisms.srspm import kinematics as kin
from pmdyn.mechanisms.srspm import fk
from pmdyn.mechanisms.srspm import tracking as trk
from pmdyn.kinematics.rotations import cayley
from pmdyn.mechanisms.srspm.parameters import SRSPMParameters

PARAMS = SRSPMParameters.thesis()
X0 = np.array([0.0, 0.0, 1.1, 0.0, 0.0, 0.0])
LEGS0 = kin.ik(PARAMS, X0)[0]


@pytest.fixture(scope="module")
def reference():
    return forward_kinematics(PARAMS, LEGS0)


def _pose_distance(A, x):
    """max-abs distance of pose x to each row of A (m and Cayley units)."""
    return np.max(np.abs(np.asarray(A) - x), axis=1)


# ---------------------------------------------------------------------------------------------------------
# the symbolic formulation

def test_leg_condition_reduces_to_a_quadric_modulo_the_study_quadric():
    z, a, b, l = fk.symbols()
    ee = sum(x * x for x in z[:4])
    numerator = fk.loop_closure_numerator()            # |e|^4 (|p + R a - b|^2 - l^2), R and p from (e, g)
    _, remainder = sp.reduced(sp.expand(numerator - ee * fk.leg_quadric()), [fk.study_quadric()], *z)
    assert remainder == 0
    # ... while the difference itself is not zero: the reduction needs the Study quadric
    assert sp.expand(numerator - ee * fk.leg_quadric()) != 0
    # the quadric is homogeneous of degree 2 in z and its matrix is half the Hessian
    Q = fk.leg_quadric()
    assert sp.Poly(Q, *z).is_homogeneous and sp.Poly(Q, *z).total_degree() == 2
    zv = sp.Matrix(z)
    assert sp.expand((zv.T * fk.leg_quadric_matrix() * zv)[0, 0] - Q) == 0
    # the 4 |g|^2 term shared by every leg: the excess component e = 0, g.g = 0
    assert sp.expand(Q.subs({s: 0 for s in z[:4]}) - 4 * sum(x * x for x in z[4:])) == 0


def test_numeric_quadric_matrices_match_the_symbolic_matrix():
    z, a, b, l = fk.symbols()
    f = sp.lambdify([a, b, l], fk.leg_quadric_matrix(), modules="numpy")
    rng = np.random.default_rng(1)
    for _ in range(3):
        av, bv = rng.normal(size=3) + 1j * rng.normal(size=3), rng.normal(size=3) + 1j * rng.normal(size=3)
        lv = rng.normal() + 1j * rng.normal()
        ref = np.array(f(av, bv, lv), dtype=complex)
        assert np.allclose(fk.quadric_matrices(av, bv, lv ** 2), ref, atol=1e-12)


def test_study_parameters_of_a_pose_satisfy_every_quadric():
    rng = np.random.default_rng(2)
    x = X0 + np.r_[rng.uniform(-0.1, 0.1, 3), rng.uniform(-0.2, 0.2, 3)]
    legs = kin.ik(PARAMS, x)[0]
    zs = fk.pose_to_study(x)
    A = fk.quadric_matrices(PARAMS.platform_points, PARAMS.base_points, legs ** 2)
    assert np.abs(np.einsum("kij,i,j->k", A, zs, zs)).max() < 1e-14
    assert abs(zs[:4] @ zs[4:]) < 1e-15
    p, R = fk.study_to_pose(3.7 * zs)                    # projective: any scale gives the same pose
    assert np.allclose(p, x[:3], atol=1e-15) and np.allclose(R, cayley(x[3:]), atol=1e-15)


# ---------------------------------------------------------------------------------------------------------
# the generic instance: completeness of the start system

def test_generic_instance_has_exactly_40_finite_nonsingular_solutions():
    g = fk.generic_start()
    assert len(g.paths.status) == fk.BEZOUT == 128
    assert len(g.solutions) == fk.GENERIC_ROOT_COUNT == 40
    assert g.classes == {"pose": 40, "excess": 88, "singular": 0, "diverged": 0, "failed": 0,
                         "distinct poses": 40}
    A = np.concatenate([fk.quadric_matrices(g.parameters[:, :3], g.parameters[:, 3:6], g.parameters[:, 6]),
                        fk._STUDY[None]])
    F, J = fk._system(A, g.chart)(g.solutions)
    assert np.abs(F).max() < 1e-12
    assert np.linalg.cond(J).max() < 1e6                  # nonsingular
    assert np.abs(g.solutions[:, :4]).max(axis=1).min() > 1e-2   # e != 0: all are poses
    assert len(fk._distinct(g.solutions, 1e-6)) == 40     # and distinct
    assert generic_is_cached()


def generic_is_cached():
    return fk.generic_start.cache_info().currsize >= 1 and fk.generic_start() is fk.generic_start()


# ---------------------------------------------------------------------------------------------------------
# the SRSPM

def test_reference_legs_all_real_solutions(reference):
    r = reference
    assert r.complete and r.n_paths == 40 and r.n_start_paths == 128
    assert r.n_nonsingular + r.n_singular + r.n_excess + r.n_diverged + r.n_failed == r.n_paths
    assert r.n_real <= r.n_complex <= r.bound == 40
    # measured for the thesis geometry (semi-regular, planar): 28 finite complex poses, 12 at infinity, 8 real
    assert (r.n_complex, r.n_excess, r.n_real) == (28, 12, 8)
    assert r.representable.all() and r.poses.shape == (8, 6)
    # loop closure by the closed-form IK
    l = kin.ik(PARAMS, r.poses)[0]
    assert np.abs(l - LEGS0).max() <= 1e-10 and r.max_residual <= 1e-10
    # no duplicates
    D = np.max(np.abs(r.poses[:, None] - r.poses[None]), axis=-1) + np.eye(len(r.poses))
    assert D.min() > 1e-3
    # the reference pose and its mirror image are among them
    assert _pose_distance(r.poses, X0).min() < 1e-12
    assert _pose_distance(r.poses, X0 * np.r_[1, 1, -1, 1, 1, 1]).min() < 1e-12


def test_multistart_solutions_are_a_subset(reference):
    search = trk.track_nearest(PARAMS, [0.0], LEGS0[None, :], X0, n_starts=400, seed=0)
    found = search.solutions[0][:, :6]
    assert len(found) == 8
    assert max(_pose_distance(reference.poses, y).min() for y in found) < 1e-9


def test_more_real_solutions_than_the_multistart_at_a_high_pose():
    # legs of the heave pose z = 1.5 m: 16 real solutions, 8 of them half turns, which Cayley parameters (and
    # so the random-start Newton search) cannot represent
    legs = kin.ik(PARAMS, [0, 0, 1.5, 0, 0, 0])[0]
    r = forward_kinematics(PARAMS, legs)
    assert r.complete and r.n_real == 16 and int((~r.representable).sum()) == 8
    assert r.poses.shape == (8, 6)
    res = np.abs(fk.leg_lengths(PARAMS, r.positions, r.rotations) - legs).max()
    assert res <= 1e-10 and r.max_residual <= 1e-10
    assert np.allclose(1 + np.trace(r.rotations[~r.representable], axis1=1, axis2=2), 0, atol=1e-8)


def test_round_trips_on_random_workspace_poses():
    rng = np.random.default_rng(7)
    for _ in range(4):
        axis = rng.normal(size=3)
        c = np.tan(np.radians(rng.uniform(0, 25)) / 2) * axis / np.linalg.norm(axis)
        x = np.r_[rng.uniform(-0.25, 0.25, 2), rng.uniform(0.8, 1.3), c]
        legs = kin.ik(PARAMS, x)[0]
        r = forward_kinematics(PARAMS, legs)
        assert r.complete and r.max_residual <= 1e-10
        assert _pose_distance(r.poses, x).min() < 1e-9
        assert np.abs(kin.ik(PARAMS, r.poses)[0] - legs).max() <= 1e-10


def test_general_geometry_has_40_finite_solutions_and_a_half_turn_is_flagged():
    # a non-planar, non-symmetric platform: the generic count 40 is attained; the pose is a half turn
    rng = np.random.default_rng(3)
    params = PARAMS.replace(base_points=PARAMS.base_points + rng.normal(0, 0.05, (6, 3)),
                            platform_points=PARAMS.platform_points + rng.normal(0, 0.05, (6, 3)))
    axis = np.array([1.0, 0.3, 0.2]) / np.linalg.norm([1.0, 0.3, 0.2])
    R = 2 * np.outer(axis, axis) - np.eye(3)              # rotation by pi about the axis
    p = np.array([0.05, 0.02, 1.0])
    legs = fk.leg_lengths(params, p, R)
    r = forward_kinematics(params, legs)
    assert r.complete and r.n_complex == 40 and r.n_excess == 0
    k = np.flatnonzero(~r.representable)
    assert k.size >= 1
    d = [max(np.abs(r.positions[j] - p).max(), np.abs(r.rotations[j] - R).max()) for j in k]
    assert min(d) < 1e-9
    assert len(r.poses) == r.n_real - k.size
    assert r.max_residual <= 1e-10


# ---------------------------------------------------------------------------------------------------------
# errors

@pytest.mark.parametrize("legs, match", [
    (np.ones(5), r"shape \(6,\)"),
    (np.r_[1.0, 1.0, np.nan, 1.0, 1.0, 1.0], "leg 3 length must be finite"),
    (np.r_[1.0, 1.0, 1.0, -0.2, 1.0, 1.0], "leg 4 length must be > 0"),
    (np.r_[0.0, 1.0, 1.0, 1.0, 1.0, 1.0], "leg 1 length must be > 0"),
    ("abc", "real array"),
])
def test_bad_legs_raise_naming_the_cause(legs, match):
    with pytest.raises(KinematicsError, match=match):
        forward_kinematics(PARAMS, legs)


def test_stroke_and_params_are_checked():
    with pytest.raises(KinematicsError, match="leg 1 length 0.5 m is outside the stroke"):
        forward_kinematics(PARAMS.replace(stroke=(0.8, 1.5)), np.r_[0.5, np.ones(5)])
    with pytest.raises(KinematicsError, match="SRSPMParameters"):
        forward_kinematics(object(), LEGS0)


# ---------------------------------------------------------------------------------------------------------
# the generic tracker

def _circle_system(z):
    """x^2 + y^2 - 4 = 0, x y - 1 = 0: four finite solutions."""
    x, y = z[:, 0], z[:, 1]
    F = np.stack([x * x + y * y - 4, x * y - 1], axis=1)
    J = np.stack([np.stack([2 * x, 2 * y], -1), np.stack([y, x], -1)], axis=1)
    return F, J


def _start_system(z):
    F = z ** 2 - 1
    J = np.zeros(z.shape + (2,), dtype=complex)
    J[:, 0, 0], J[:, 1, 1] = 2 * z[:, 0], 2 * z[:, 1]
    return F, J


def test_tracker_finds_all_solutions_of_a_small_system():
    starts = np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]], dtype=complex)
    res = hom.track(hom.straight_line(_circle_system, _start_system, np.exp(0.7j)), starts)
    res.require()
    assert res.counts()["converged"] == 4 and (res.steps > 0).all() and res.seconds > 0
    z, r, cond = hom.newton_polish(_circle_system, res.z)
    assert r.max() < 1e-13 and cond.max() < 1e3
    # the four real roots: x^2 = 2 -+ sqrt 3
    xs = np.sort(z[:, 0].real)
    s = np.sqrt(2 - np.sqrt(3)), np.sqrt(2 + np.sqrt(3))
    assert np.allclose(xs, [-s[1], -s[0], s[0], s[1]], atol=1e-12) and np.abs(z.imag).max() < 1e-12
    assert "4 paths (4 converged)" in res.summary()


def test_tracker_reports_failures_instead_of_nans():
    def blowup(z, t):      # H = z - 1/t: the path z = 1/t diverges as t -> 0
        n = len(z)
        return z - (1.0 / t)[:, None], np.ones((n, 1, 1), dtype=complex), (1.0 / t ** 2)[:, None] + 0j

    res = hom.track(blowup, [[1.0]], t_start=1.0, t_end=0.0, max_norm=1e6)
    assert res.status[0] == hom.DIVERGED and np.isfinite(res.z).all()
    with pytest.raises(hom.HomotopyError, match="path 0: diverged"):
        res.require()
    with pytest.raises(KinematicsError, match="shape"):
        hom.track(blowup, [1.0, 2.0])
    with pytest.raises(KinematicsError, match="not finite"):
        hom.track(blowup, [[np.nan]])
    with pytest.raises(KinematicsError, match="different"):
        hom.track(blowup, [[1.0]], t_start=0.5, t_end=0.5)
