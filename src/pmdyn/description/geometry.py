"""Geometry that more than one mechanism is built from: semi-regular hexagons, the masses and inertias of
cylinders and tubes (numpy only)."""

from __future__ import annotations

import numpy as np

__all__ = ["semi_regular_vertices", "solid_cylinder", "tube"]


def _rz(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def semi_regular_vertices(r, gamma):
    """Vertices of a semi-regular hexagon by the companion code's routine (conventions §1).

    ``v1' = (r, 0, 0)``, ``v2' = Rz(2 gamma) v1'``, ``v3' = Rz(2pi/3) v1'``, ``v4' = Rz(2pi/3) v2'``,
    ``v5' = Rz(4pi/3) v1'``, ``v6' = Rz(4pi/3) v2'``, then every vertex is rotated by ``Rz(pi/3 - gamma)``
    (the notebooks' angle; thesis §3.1.1 writes ``2pi/3 - 2gamma``, see conventions §8 item 1), so the
    polar angles are ``pi/3 -+ gamma``, ``pi -+ gamma``, ``5pi/3 -+ gamma``.

    Parameters
    ----------
    r : float
        Circumradius (m).
    gamma : float
        Half the angle subtended at the centre by a vertex pair (rad).

    Returns
    -------
    ndarray, shape (6, 3)
        Vertex coordinates (m), ``z = 0``.
    """
    r = float(r)
    gamma = float(gamma)
    v1 = np.array([r, 0.0, 0.0])
    v2 = _rz(2.0 * gamma) @ v1
    r120, r240 = _rz(2.0 * np.pi / 3.0), _rz(4.0 * np.pi / 3.0)
    v = np.array([v1, v2, r120 @ v1, r120 @ v2, r240 @ v1, r240 @ v2])
    return v @ _rz(np.pi / 3.0 - gamma).T


def solid_cylinder(rho, radius, length):
    """Mass (kg) and inertia about the COM (kg m^2, z along the axis) of a solid cylinder."""
    m = rho * np.pi * radius**2 * length
    ixx = m * (3.0 * radius**2 + length**2) / 12.0
    return m, np.diag([ixx, ixx, m * radius**2 / 2.0])


def tube(rho, r_outer, r_inner, length):
    """Mass (kg) and inertia about the COM (kg m^2, z along the axis) of a thick-walled tube."""
    m = rho * np.pi * (r_outer**2 - r_inner**2) * length
    r2 = r_outer**2 + r_inner**2
    ixx = m * (3.0 * r2 + length**2) / 12.0
    return m, np.diag([ixx, ixx, m * r2 / 2.0])
