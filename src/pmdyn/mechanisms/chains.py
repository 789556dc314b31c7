"""Small mechanisms used to check the engine: a planar double pendulum, a planar four-bar linkage and a
spatial three-joint chain. Each builder returns the :class:`~pmdyn.description.Mechanism` and a dict of
default parameter values (SI units).

The planar mechanisms move in the vertical x-z plane (gravity along -z); a link at angle t points along
(cos t, 0, sin t), i.e. its rotation is R_y(-t).
"""

from ..lazy import sympy as sp

from ..description import Body, Mechanism, rot_x, rot_y, rot_z


def _planar_link(name, m, J, R, com):
    # slender link along its local x axis: no inertia about the axis itself
    return Body(name, m, sp.diag(0, J, J), com, R)


def double_pendulum():
    """Two links hinged at the origin and at the tip of link 1; angles t1, t2 absolute from the +x axis."""
    t1, t2 = sp.symbols("t1 t2", real=True)
    m1, m2, l1, c1, c2, J1, J2, g = sp.symbols("m1 m2 l1 c1 c2 J1 J2 g", positive=True)
    R1, R2 = rot_y(-t1), rot_y(-t2)
    ex = sp.Matrix([1, 0, 0])
    b1 = _planar_link("link1", m1, J1, R1, c1 * R1 * ex)
    b2 = _planar_link("link2", m2, J2, R2, l1 * R1 * ex + c2 * R2 * ex)
    mech = Mechanism("double-pendulum", (t1, t2), (b1, b2), gravity=(0, 0, -g))
    values = dict(m1=1.0, m2=0.7, l1=0.9, c1=0.45, c2=0.35, J1=0.9**2 / 12, J2=0.7 * 0.7**2 / 12, g=9.81)
    return mech, values


def four_bar():
    """Crank t1 at the origin, coupler t2, rocker t3 hinged at (d, 0, 0); two loop-closure constraints.

    Default lengths a = 0.3, b = 1.0, c = 0.8, d = 1.0 m (a Grashof crank-rocker: the crank turns fully).
    """
    t1, t2, t3 = sp.symbols("t1 t2 t3", real=True)
    a, b, c, d, g = sp.symbols("a b c d g", positive=True)
    m1, m2, m3, J1, J2, J3 = sp.symbols("m1 m2 m3 J1 J2 J3", positive=True)
    ex = sp.Matrix([1, 0, 0])
    R1, R2, R3 = rot_y(-t1), rot_y(-t2), rot_y(-t3)
    crank = _planar_link("crank", m1, J1, R1, a / 2 * R1 * ex)
    coupler = _planar_link("coupler", m2, J2, R2, a * R1 * ex + b / 2 * R2 * ex)
    rocker = _planar_link("rocker", m3, J3, R3, sp.Matrix([d, 0, 0]) + c / 2 * R3 * ex)
    tip_a = a * R1 * ex + b * R2 * ex
    tip_b = sp.Matrix([d, 0, 0]) + c * R3 * ex
    eta = [tip_a[0] - tip_b[0], tip_a[2] - tip_b[2]]
    mech = Mechanism("four-bar", (t1, t2, t3), (crank, coupler, rocker), gravity=(0, 0, -g), constraints=eta)
    values = dict(a=0.3, b=1.0, c=0.8, d=1.0, g=9.81, m1=0.5, m2=1.2, m3=0.9,
                  J1=0.5 * 0.3**2 / 12, J2=1.2 / 12, J3=0.9 * 0.8**2 / 12)
    return mech, values


def spatial_chain():
    """A spatial open chain: a U-joint (q1 about z, q2 about the new y), a prismatic joint q3 along the
    arm, and a wrist q4 about the arm's x axis carrying a body with a full (non-diagonal) inertia."""
    q1, q2, q3, q4 = sp.symbols("q1 q2 q3 q4", real=True)
    m1, m2, c1, g = sp.symbols("m1 m2 c1 g", positive=True)
    I1 = sp.diag(*sp.symbols("I1x I1y I1z", positive=True))
    ixx, iyy, izz, ixy, ixz, iyz = sp.symbols("I2xx I2yy I2zz I2xy I2xz I2yz", real=True)
    I2 = sp.Matrix([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    ez = sp.Matrix([0, 0, 1])
    Ra = rot_z(q1) * rot_y(q2)
    arm = Body("arm", m1, I1, c1 * Ra * ez, Ra)
    Rb = Ra * rot_x(q4)
    tool = Body("tool", m2, I2, q3 * Ra * ez + Rb * sp.Matrix([0.1, 0, 0.05]), Rb)
    mech = Mechanism("spatial-chain", (q1, q2, q3, q4), (arm, tool), gravity=(0, 0, -g))
    values = dict(m1=2.0, m2=1.5, c1=0.4, g=9.81, I1x=0.1, I1y=0.1, I1z=0.01,
                  I2xx=0.05, I2yy=0.04, I2zz=0.03, I2xy=0.004, I2xz=-0.003, I2yz=0.002)
    return mech, values
