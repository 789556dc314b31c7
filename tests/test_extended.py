"""The generic extended-space formulation (pmdyn.formulations.extended) and every layer above it on any
registered mechanism: simulate / Trajectory / CSV, the CLI, the controllers' generated actuator kinematics."""

import dataclasses
import math

import numpy as np
import pytest

from pmdyn import cli
from pmdyn.control import ComputedTorque, circle, error_ode_solution, simulate_tracking
from hand_kinematics import leg_kinematics
from pmdyn.errors import KinematicsError, ParameterError
from pmdyn.formulations.extended import (ActuatorKinematics, ActuatorSpace, Specification, TaskSpace, models,
                                         register, specification)
from pmdyn.mechanisms.six_rss.specification import SixRSSTask
from pmdyn.mechanisms.srspm.specification import SPEC as SRSPM, ExtendedTask
from pmdyn.mechanisms.srspm.kinematics import ik
from pmdyn.mechanisms.six_rss import description as six_rss
from pmdyn.simulation import make_formulation, read_csv, simulate

SIX_RSS_HOME = np.array([0, 0, 0.3, 0, 0, 0.0])


@pytest.fixture(scope="module")
def six():
    return SixRSSTask()


def test_registry_lists_both_mechanisms_with_sizes_from_the_description():
    known = models()
    assert {"srspm", "six-rss"} <= set(known)
    for spec in known.values():
        form = TaskSpace(spec)
        mech = form.model.mechanism
        assert form.n_indep == len(spec.task) and form.n_inputs == len(mech.inputs)
        assert form.projection.n == mech.n and len(form.projection.dep) == mech.k
    with pytest.raises(ParameterError, match="model"):
        specification("no-such-model")
    with pytest.raises(ParameterError, match="registered already"):
        register(dataclasses.replace(SRSPM))
    with pytest.raises(ParameterError, match="params must be SixRSSParameters"):
        TaskSpace("six-rss", params=SRSPM.default_parameters())


def test_generic_task_space_is_the_srspm_formulation():
    a, b = ExtendedTask(compiled=False), TaskSpace("srspm", compiled=False)
    y = a.initial_state([0.02, -0.01, 1.05, 0.01, 0.02, -0.03], [0.1, 0, -0.2, 0.05, 0, 0.01])
    np.testing.assert_array_equal(a.rhs(0.0, y), b.rhs(0.0, y))
    assert ExtendedTask(compiled=False).reduced is None and not ExtendedTask(compiled=False).compiled


def test_generated_closed_form_matches_the_numeric_ik():
    # a specification without a numeric IK uses the closed form generated from its symbolic IK
    bare = dataclasses.replace(SRSPM, name="srspm-generated-ik", configuration=None)
    form, ref = TaskSpace(bare, compiled=False), ExtendedTask(compiled=False)
    x = np.array([0.05, -0.02, 1.1, 0.02, -0.01, 0.03])
    np.testing.assert_allclose(form.configuration(x), ref.configuration(x), rtol=0, atol=1e-14)
    y = np.concatenate([x, [0.1, 0.2, -0.1, 0.01, 0.02, 0.0]])
    np.testing.assert_allclose(form.rhs(0.0, y), ref.rhs(0.0, y), rtol=1e-12, atol=1e-12)
    stroked = TaskSpace(bare, dataclasses.replace(ref.params, stroke=(0.5, 1.0)), compiled=False)
    with pytest.raises(KinematicsError, match="leg 1 .stroke_max."):
        stroked.configuration(np.array([0, 0, 1.5, 0, 0, 0.0]))


def test_srspm_actuator_kinematics_match_the_hand_written_ones():
    kin = ExtendedTask().kinematics
    p = kin.params
    rng = np.random.default_rng(3)
    for _ in range(4):
        x = np.array([0, 0, 1.0, 0, 0, 0]) + rng.uniform(-0.2, 0.2, 6)
        v, a = rng.normal(size=6), rng.normal(size=6)
        for got, want in zip(kin(x, v, a), leg_kinematics(p, x, v, a)):
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(kin(x, v)[2], leg_kinematics(p, x, v)[2], rtol=1e-12, atol=1e-12)
    with pytest.raises(ParameterError, match="ActuatorKinematics"):
        leg_kinematics(SixRSSTask().params, np.array([0, 0, 0.3, 0, 0, 0.0]), np.zeros(6))


def test_six_rss_actuator_kinematics_match_the_projection_and_finite_differences(six):
    kin = six.kinematics
    rng = np.random.default_rng(5)
    x = SIX_RSS_HOME + rng.uniform(-0.02, 0.02, 6)
    v, a = rng.normal(size=6) * 0.1, rng.normal(size=6) * 0.1
    th, thd, thdd, J = kin(x, v, a)
    th_ref, thd_ref = six.actuator_rates(x, v)
    np.testing.assert_allclose(th, six_rss.ik(six.params, x)[0], atol=1e-14)
    np.testing.assert_allclose(th, th_ref, atol=1e-14)
    np.testing.assert_allclose(thd, thd_ref, atol=1e-12)
    np.testing.assert_allclose(J @ v, thd, atol=1e-13)
    h = 1e-5                                     # thdd = d/dt thd along x(t) = x + v t + a t^2 / 2
    fd = (kin(x + v * h + a * h * h / 2, v + a * h)[1] - kin(x - v * h + a * h * h / 2, v - a * h)[1]) / (2 * h)
    np.testing.assert_allclose(thdd, fd, atol=1e-7)
    with pytest.raises(KinematicsError):
        kin(np.array([0, 0, 3.0, 0, 0, 0]), np.zeros(6))


def test_six_rss_through_simulate_csv_and_the_cli(tmp_path, capsys):
    traj = simulate(SIX_RSS_HOME, model="six-rss", t_end=0.1, samples=4, checks=True)
    assert traj.model == "six-rss" and traj.header[7:13] == [f"theta_{i}" for i in range(1, 7)]
    assert traj.checks.max() < 1e-9 and abs(traj.delta_energy_percent).max() < 1e-4
    path = tmp_path / "six.csv"
    traj.to_csv(path)
    cols = read_csv(path)
    assert list(cols) == traj.header
    np.testing.assert_array_equal(cols["theta_3"], traj.legs[:, 2])
    act = simulate(SIX_RSS_HOME, model="six-rss", formulation="ecs-actuator", t_end=0.1, samples=4)
    np.testing.assert_allclose(act.pose, traj.pose, atol=1e-5)      # two formulations, tolerances 1e-6
    out = tmp_path / "cli.csv"
    assert cli.main(["simulate", "--model", "six-rss", "--x0", "0", "0", "0.3", "0", "0", "0", "--t-end", "0.1",
                     "--samples", "4", "-o", str(out)]) == cli.EXIT_OK
    np.testing.assert_allclose(read_csv(out)["z"], traj.pose[:, 2], rtol=1e-12)
    assert cli.main(["simulate", "--model", "six-rss", "--formulation", "task", "--x0", "0", "0", "0.3", "0", "0",
                     "0", "-o", str(out)]) == cli.EXIT_USAGE
    assert cli.main(["simulate", "--model", "six-rss", "--x0", "0", "0", "0.3", "-o", str(out)]) == cli.EXIT_USAGE
    assert "--x0 needs 6 numbers" in capsys.readouterr().err
    assert cli.main(["models"]) == cli.EXIT_OK
    listing = capsys.readouterr().out
    assert "six-rss:" in listing and "theta_1" in listing and "srspm:" in listing and "l1" in listing


def test_srspm_csv_columns_are_unchanged():
    from pmdyn.simulation import csv_header
    traj = simulate([0, 0, 1.1, 0, 0, 0], t_end=0.01, samples=1)
    assert traj.header == csv_header("srspm") == csv_header() and traj.model == "srspm"
    assert make_formulation("ecs-task", model="six-rss").spec.name == "six-rss"


def test_computed_torque_tracks_the_six_rss_through_the_same_code(six):
    ref = circle(radius=0.05, height=0.35, period=1.0)
    ctl = ComputedTorque(six, ref)
    x0, xd0, _ = ref(0.0)
    res = simulate_tracking(ctl, x0, xd0, t_end=0.5, samples=10)
    assert res.error.max() < 1e-8 and np.abs(res.actuator_error).max() < 1e-8
    # from an offset start the crank-angle error follows the linear error ODE (exact feedback linearisation)
    x1 = x0.copy()
    x1[2] -= 0.01
    res = simulate_tracking(ctl, x1, np.zeros(6), t_end=0.3, samples=15)
    th_d0, thd_d0, _, _ = ctl.desired(0.0)
    e0 = th_d0 - six_rss.ik(six.params, x1)[0]
    np.testing.assert_allclose(res.actuator_error, error_ode_solution(res.t, e0, thd_d0), rtol=0, atol=1e-7)
    assert res.forces.shape == (16, 6) and math.isfinite(res.forces.sum())


def test_actuator_space_six_rss_starts_on_the_ik_branch():
    form = ActuatorSpace("six-rss")
    y0 = form.initial_state(SIX_RSS_HOME, [0, 0, 0.1, 0, 0, 0])
    np.testing.assert_allclose(y0[:6], six_rss.ik(form.params, SIX_RSS_HOME)[0], atol=1e-14)
    q = form.configuration(y0[:6])
    np.testing.assert_allclose(form.pose(q), SIX_RSS_HOME, atol=1e-12)
    assert isinstance(Specification, type) and ik is not None


@pytest.mark.parametrize("model, x0", [("six-rss", SIX_RSS_HOME), ("srspm", np.array([0, 0, 1.1, 0, 0, 0.0]))])
def test_scene_of_each_mechanism_is_placed_by_its_description(model, x0):
    from pmdyn import viz
    scene = viz.mechanism_scene(model)
    frames = viz.mechanism_frames(model, np.stack([x0, x0 + [0, 0, 0.02, 0, 0, 0]]))
    assert set(frames) <= set(scene.names) and frames["platform"].shape == (2, 4, 4)
    np.testing.assert_allclose(frames["platform"][:, :3, 3], [x0[:3], x0[:3] + [0, 0, 0.02]], atol=1e-15)
    form = TaskSpace(model, compiled=False)
    mech = form.model.mechanism
    q = form.configuration(x0)
    # every body's frame is its description's rotation and centre of mass at the IK coordinates
    body = mech.bodies[1]
    subs = dict(zip(mech.coordinates, q))
    subs.update({s: v for s, v in zip(mech.parameters, form.p)})
    np.testing.assert_allclose(frames[body.name][0, :3, 3], np.array(body.position.evalf(subs=subs), float)[:, 0],
                               atol=1e-12)
    anim = viz.animate(scene, [0.0, 0.1], frames)
    assert anim is not None


def test_constant_inputs_through_simulate_and_the_cli(tmp_path):
    # the static torques that hold the 6-RSS at a pose keep it there: the forced run stays at rest
    six = SixRSSTask()
    tau, _ = six.inverse_dynamics(None, SIX_RSS_HOME, np.zeros(6), np.zeros(6))
    held = simulate(SIX_RSS_HOME, model="six-rss", t_end=0.2, samples=4, inputs=tau, rtol=1e-10, atol=1e-10)
    assert np.abs(held.pose - SIX_RSS_HOME).max() < 1e-8 and held.settings["inputs"] == tau.tolist()
    free = simulate(SIX_RSS_HOME, model="six-rss", t_end=0.2, samples=4)
    assert free.pose[-1, 2] < SIX_RSS_HOME[2] - 0.1
    with pytest.raises(ParameterError, match="inputs must be 6 numbers"):
        simulate(SIX_RSS_HOME, model="six-rss", t_end=0.2, inputs=[1.0, 2.0])
    with pytest.raises(ParameterError, match="takes no inputs"):
        simulate([0, 0, 1.1, 0, 0, 0], formulation="task", t_end=0.1, inputs=np.zeros(6))
    out = tmp_path / "held.csv"
    args = ["simulate", "--model", "six-rss", "--x0", *map(str, SIX_RSS_HOME), "--t-end", "0.2", "--samples", "4",
            "--rtol", "1e-10", "--atol", "1e-10", "--inputs", *map(repr, tau.tolist()), "-o", str(out)]
    assert cli.main(args) == cli.EXIT_OK
    np.testing.assert_allclose(read_csv(out)["z"], held.pose[:, 2], rtol=1e-12)


# ---- a third mechanism written only through the public description API: a planar 2-RPR (two prismatic legs
# hinged at the base carry a point-mass platform in the vertical x-z plane). Task (x, z), actuated (l1, l2).
@dataclasses.dataclass(frozen=True)
class TwoRPRParameters:
    base: tuple = (-0.6, 0.6)          # m, the hinges on the x axis
    m_p: float = 3.0                   # kg, the platform
    m_c: float = 1.0                   # kg, each cylinder (COM 0.2 m from its hinge)
    m_r: float = 0.5                   # kg, each rod (COM 0.25 m below the platform)
    g: float = 9.81


def _two_rpr():
    from pmdyn.description import Body, Mechanism, rot_y
    import sympy as sp
    x, z, t1, t2, l1, l2 = sp.symbols("x z th_1 th_2 l_1 l_2", real=True)
    m_p, m_c, m_r, J_c, J_r, d_c, d_r, g, b1, b2 = sp.symbols("m_p m_c m_r J_c J_r d_c d_r g b_1 b_2", real=True)
    p = sp.Matrix([x, 0, z])
    bodies = [Body("platform", m_p, sp.eye(3) * 1e-3, p, sp.eye(3))]
    eta = []
    for i, (b, th, l) in enumerate(((b1, t1, l1), (b2, t2, l2)), start=1):
        u = sp.Matrix([sp.cos(th), 0, sp.sin(th)])
        R = rot_y(-th)
        base = sp.Matrix([b, 0, 0])
        bodies.append(Body(f"cylinder{i}", m_c, sp.diag(0, J_c, J_c), base + d_c * u, R))
        bodies.append(Body(f"rod{i}", m_r, sp.diag(0, J_r, J_r), base + (l - d_r) * u, R))
        tip = base + l * u - p
        eta += [tip[0], tip[2]]
    f = sp.symbols("f_1 f_2", real=True)
    return Mechanism("two-rpr-ecs", (x, z, t1, t2, l1, l2), bodies, gravity=(0, 0, -g), constraints=eta,
                     inputs=f, forces=[0, 0, 0, 0, f[0], f[1]])


def _two_rpr_ik():
    import sympy as sp
    x, z, t1, t2, l1, l2 = sp.symbols("x z th_1 th_2 l_1 l_2", real=True)
    values, guards = {}, []
    for i, (b, th, l) in enumerate(((sp.Symbol("b_1", real=True), t1, l1), (sp.Symbol("b_2", real=True), t2, l2)),
                                   start=1):
        dx = x - b
        values[th] = sp.atan2(z, dx)
        values[l] = sp.sqrt(dx ** 2 + z ** 2)
        guards.append((i, "length", values[l] - 1e-9))
    return values, guards


def _two_rpr_values(p):
    return dict(m_p=p.m_p, m_c=p.m_c, m_r=p.m_r, J_c=p.m_c * 0.4 ** 2 / 12, J_r=p.m_r * 0.5 ** 2 / 12, d_c=0.2,
                d_r=0.25, g=p.g, b_1=p.base[0], b_2=p.base[1])


TWO_RPR = Specification(name="two-rpr", title="planar 2-RPR (test mechanism)", mechanism=_two_rpr, task=("x", "z"),
                        actuated=("l_1", "l_2"), inverse_kinematics=_two_rpr_ik, parameters=TwoRPRParameters,
                        parameter_values=_two_rpr_values, defaults=TwoRPRParameters)


@pytest.fixture(scope="module")
def two_rpr():
    from pmdyn.formulations import registry
    yield register(TWO_RPR, replace=True)
    registry.unregister(TWO_RPR.name)                      # the registry is the process's: leave it as found


def test_a_third_mechanism_runs_through_every_layer(two_rpr, tmp_path):
    from pmdyn.control import task_trajectory
    x0 = np.array([0.1, 0.8])
    num, fast = TaskSpace("two-rpr", compiled=False), TaskSpace("two-rpr")
    assert num.n_indep == 2 and num.n_inputs == 2 and num.projection.n == 6
    y = np.array([0.1, 0.8, 0.3, -0.2])
    np.testing.assert_allclose(fast.rhs(0.0, y), num.rhs(0.0, y), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(fast.inverse_dynamics(None, y[:2], y[2:], [0.5, -1.0])[0],
                               num.inverse_dynamics_reference(None, y[:2], y[2:], [0.5, -1.0])[0], rtol=1e-10)
    # energy is conserved in the free motion; task- and actuator-space runs agree
    traj = simulate(x0, model="two-rpr", t_end=0.3, samples=6, method="dop853", rtol=1e-10, atol=1e-10, checks=True)
    assert traj.header == ["t", "x", "z", "l_1", "l_2", "energy"] and traj.checks.max() < 1e-9
    assert abs(traj.delta_energy_percent).max() < 1e-6
    act = simulate(x0, model="two-rpr", formulation="ecs-actuator", t_end=0.3, samples=6, method="dop853",
                   rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(act.pose, traj.pose, atol=1e-7)
    with pytest.raises(ParameterError, match=r"x0 must be 2 numbers \(x, z\)"):
        simulate([0, 0, 1.0], model="two-rpr")
    out = tmp_path / "two.csv"
    assert cli.main(["simulate", "--model", "two-rpr", "--x0", "0.1", "0.8", "--t-end", "0.1", "--samples", "2",
                     "-o", str(out)]) == cli.EXIT_OK
    assert list(read_csv(out)) == traj.header
    # the same controller tracks it: exact feedback linearisation from the generated actuator kinematics
    w = 2 * math.pi
    ref = task_trajectory("two-rpr-circle", 1.0, lambda t: (
        np.array([0.1 * math.cos(w * t), 0.8 + 0.1 * math.sin(w * t)]),
        np.array([-0.1 * w * math.sin(w * t), 0.1 * w * math.cos(w * t)]),
        np.array([-0.1 * w * w * math.cos(w * t), -0.1 * w * w * math.sin(w * t)])))
    ctl = ComputedTorque(fast, ref)
    start = ref(0.0)[0] + [0.02, -0.03]
    res = simulate_tracking(ctl, start, np.zeros(2), t_end=0.4, samples=8)
    th_d0, thd_d0, _, _ = ctl.desired(0.0)
    e0 = th_d0 - ctl.kinematics(start, np.zeros(2))[0]
    np.testing.assert_allclose(res.actuator_error, error_ode_solution(res.t, e0, thd_d0), rtol=0, atol=1e-7)
    from pmdyn import viz
    scene = viz.mechanism_scene("two-rpr", pose=x0)
    assert {"platform", "rod1", "cylinder2"} <= set(scene.names)
    assert viz.mechanism_frames("two-rpr", traj.pose)["platform"].shape == (7, 4, 4)


def test_the_formulation_interface_is_explicit():
    # an abstract base with the driver hooks and an explicit reset: no hidden warm-start state is poked
    from pmdyn.formulations.constrained import Formulation
    with pytest.raises(TypeError, match="abstract"):
        Formulation()
    for cls in (TaskSpace, ActuatorSpace, SixRSSTask):
        assert issubclass(cls, Formulation)
        assert all(callable(getattr(cls, hook)) for hook in ("driver_rhs", "driver_sampler", "driver_sync", "reset"))
    act = ActuatorSpace("six-rss")
    y0 = act.initial_state(SIX_RSS_HOME)
    elsewhere = SIX_RSS_HOME + np.array([0.01, 0, 0.02, 0, 0, 0])
    act.configuration(act.initial_state(elsewhere)[:6])          # the tracker now sits at another pose
    act.reset()
    with pytest.raises(RuntimeError, match="initial_state"):     # reset forgets the warm start
        act.configuration(y0[:6])
    act.reset(SIX_RSS_HOME)                                       # and restarts it on a pose's branch
    np.testing.assert_allclose(act.pose(act.configuration(y0[:6])), SIX_RSS_HOME, atol=1e-12)
    assert TaskSpace("six-rss").reset(SIX_RSS_HOME) is None       # nothing to forget


def _planar_circle(centre, r=0.05, w=2 * math.pi, tilt=0.1):
    def position(t):
        c, s = math.cos(w * t), math.sin(w * t)
        return (centre + np.array([r * c, r * s, tilt * s]), np.array([-r * w * s, r * w * c, tilt * w * c]),
                np.array([-r * w * w * c, -r * w * w * s, -tilt * w * w * s]))
    from pmdyn.control import task_trajectory
    return task_trajectory("planar-circle", 2 * math.pi / w, position)


#: model -> (reference, start offset): a circle of each mechanism's workspace
TRACKED = {
    "srspm": (lambda: circle(radius=0.1, height=1.0, period=2.0), np.array([0.01, -0.01, -0.02, 0.0, 0.01, 0.0])),
    "six-rss": (lambda: circle(radius=0.05, height=0.35, period=1.0), np.array([0.0, 0.005, -0.01, 0.0, 0.0, 0.01])),
    "3rpr": (lambda: _planar_circle(np.array([0.05, -0.05, 0.1])), np.array([0.01, -0.01, 0.02])),
}


@pytest.mark.parametrize("model", list(TRACKED))
def test_one_computed_torque_tracks_all_three_mechanisms(model):
    """The same :class:`ComputedTorque`, given only a model name, on the SRSPM, the 6-RSS and the 3-RPR: on the
    reference it stays there (error < 1e-8), and from an offset start the actuator error follows the linear error
    ODE of the gains (exact feedback linearisation by the generated actuator kinematics) to 1e-7."""
    reference, offset = TRACKED[model]
    ref = reference()
    form = TaskSpace(model)
    ctl = ComputedTorque(form, ref)
    x0, xd0, _ = ref(0.0)
    on = simulate_tracking(ctl, x0, xd0, t_end=0.3, samples=6)
    assert np.abs(on.actuator_error).max() < 1e-8
    start = x0 + offset
    res = simulate_tracking(ctl, start, xd0, t_end=0.3, samples=6)
    th_d0, thd_d0, _, _ = ctl.desired(0.0)
    th0, thd0 = ctl.kinematics(start, xd0)[:2]
    expected = error_ode_solution(res.t, th_d0 - th0, thd_d0 - thd0)
    assert np.abs(expected[0]).max() > 1e-3                       # a real initial error
    np.testing.assert_allclose(res.actuator_error, expected, rtol=0, atol=1e-7)
    assert res.forces.shape == (len(res.t), form.n_inputs) and np.isfinite(res.forces).all()
