"""Symbolic rotation helpers (sympy): elementary rotations, skew/vee and the Cayley map.

The numeric (numpy) twins live in :mod:`pmdyn.kinematics.rotations`; tests check that both agree.
"""

from ..lazy import sympy as sp


def skew(v):
    """The 3x3 matrix S(v) with S(v) w = v x w.

    Examples
    --------
    >>> import sympy as sp
    >>> skew([1, 2, 3]) * sp.Matrix([0, 0, 1]) == sp.Matrix([1, 2, 3]).cross(sp.Matrix([0, 0, 1]))
    True
    """
    v = sp.Matrix(v)
    return sp.Matrix([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])


def vee(S):
    """Inverse of :func:`skew`: the entries (3,2), (1,3), (2,1) of a skew-symmetric matrix.

    Examples
    --------
    >>> vee(skew([1, 2, 3])).T.tolist()
    [[1, 2, 3]]
    """
    return sp.Matrix([S[2, 1], S[0, 2], S[1, 0]])


def rot_x(a):
    """The rotation matrix by the angle a (rad, symbolic or a number) about the x axis.

    Examples
    --------
    >>> import sympy as sp
    >>> rot_x(sp.pi / 2).tolist()
    [[1, 0, 0], [0, 0, -1], [0, 1, 0]]
    """
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[1, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a):
    """The rotation matrix by the angle a (rad, symbolic or a number) about the y axis.

    Examples
    --------
    >>> import sympy as sp
    >>> rot_y(sp.pi / 2).tolist()
    [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]
    """
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rot_z(a):
    """The rotation matrix by the angle a (rad, symbolic or a number) about the z axis.

    Examples
    --------
    >>> import sympy as sp
    >>> rot_z(sp.pi / 2).tolist()
    [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    """
    c, s = sp.cos(a), sp.sin(a)
    return sp.Matrix([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def cayley(c):
    """Rotation matrix of the Cayley/Gibbs parameters c: R = I + 2/(1 + c.c) (S(c) + S(c)^2).

    A rotation by 2 atan|c| about c/|c|. The thesis calls c "Rodrigues' parameters".

    Examples
    --------
    >>> import sympy as sp
    >>> R = cayley([0, 0, 1])                      # a quarter turn about z: 2 atan(1) = pi/2
    >>> R.tolist()
    [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    """
    c = sp.Matrix(c)
    S = skew(c)
    return sp.eye(3) + 2 / (1 + (c.T * c)[0]) * (S + S * S)
