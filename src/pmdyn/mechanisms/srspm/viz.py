"""Scene and frames of the SRSPM (6-UPS Stewart-Gough platform).

Objects of :func:`srspm_scene` (names are scene paths, see :mod:`pmdyn.viz.scene`):

``base``                 the base plate, a thin hexagon through the U-joint centres ``b_i`` (top face at ``z = 0``)
``base/ujoint<i>``       a block at ``b_i`` (U-joint)
``leg<i>/cylinder``      the lower body "b": a tube of length ``cylinder_length`` from ``b_i`` along ``u_i``
``leg<i>/cylinder/rod``  the upper body "a": a rod of length ``rod_length`` ending at ``a_i``, so it starts at
                         ``a_i - rod_length u_i`` (below ``b_i`` when the leg is shorter than the rod, as modelled)
``platform``             the platform plate, a thin hexagon through the ``a_{l,i}`` in the platform frame
``platform/sjoint<i>``   a sphere at ``a_{l,i}`` (spherical joint)
``world``                (optional) the world frame triad

The leg bodies' frames are the model's leg frame ``R_y(phi_i) R_x(psi_i)`` (``z`` along the leg), with origin
at the body's lower end; the rod is a child of the cylinder (it slides along the cylinder's ``z``), the
joint markers are children of the plates.

Radii and plate thicknesses are visual choices, not model parameters (the model's tube is 40 mm across,
the rod 35 mm).
"""

from __future__ import annotations

import numpy as np

from pmdyn.errors import ParameterError
from pmdyn.kinematics.rotations import cayley
from pmdyn.mechanisms.srspm.kinematics import ik

from ...viz.scene import (Box, Cylinder, Scene, SceneObject, Sphere, Triad, homogeneous, plate, platform_objects,
                          ry_rx, slab)

__all__ = ["srspm_scene", "srspm_frames", "HOME_POSE", "COLORS"]

#: The reference pose of the thesis (conventions §1): platform 1.1 m above the base, level.
HOME_POSE = np.array([0.0, 0.0, 1.1, 0.0, 0.0, 0.0])

COLORS = dict(base=0x5b6370, ujoint=0x2b2f36, cylinder=0xd9892b, rod=0xc9ced6, platform=0x3f7cc4,
              sjoint=0xb8342c)



def srspm_scene(params, pose=None, *, name="srspm", triad=False, cylinder_radius=0.03, rod_radius=0.02,
                plate_thickness=0.02, joint_size=0.05):
    """The SRSPM as a :class:`~pmdyn.viz.scene.Scene`.

    Parameters
    ----------
    params : SRSPMParameters
    pose : array_like (6,), optional
        Initial pose ``(x, y, z, c1, c2, c3)`` of the moving objects; default :data:`HOME_POSE`.
    name : str
        Root name of the scene.
    triad : bool
        Add the world frame triad (meshcat draws its own axes at the origin anyway).
    cylinder_radius, rod_radius, plate_thickness, joint_size : float
        Visual sizes (m): tube and rod radii, plate thickness, U-joint block edge and spherical-joint diameter.

    Examples
    --------
    >>> from pmdyn.mechanisms.srspm.parameters import SRSPMParameters
    >>> scene = srspm_scene(SRSPMParameters.thesis(), [0, 0, 1.1, 0, 0, 0])
    >>> "platform" in scene, scene.name
    (True, 'srspm')
    """
    pose = HOME_POSE if pose is None else np.asarray(pose, dtype=float)
    b = params.base_points
    al = params.platform_points
    objects = []
    top = float(b[:, 2].mean())
    objects.append(SceneObject("base", plate(b, top - plate_thickness, top),
                               COLORS["base"]))
    for i in range(6):
        objects.append(SceneObject(f"base/ujoint{i + 1}", Box((joint_size,) * 3), COLORS["ujoint"],
                                   transform=homogeneous(None, b[i])))
    frames = srspm_frames(params, pose)
    for i in range(6):
        leg = f"leg{i + 1}/cylinder"
        objects.append(SceneObject(leg, Cylinder(params.cylinder_length, cylinder_radius), COLORS["cylinder"],
                                   transform=frames[leg]))
        rod = leg + "/rod"
        objects.append(SceneObject(rod, Cylinder(params.rod_length, rod_radius), COLORS["rod"],
                                   transform=np.linalg.solve(frames[leg], frames[rod])))
    objects += platform_objects(al, plate_thickness, joint_size, COLORS["platform"], COLORS["sjoint"],
                                frames["platform"])
    if triad:
        objects.append(SceneObject("world", Triad(0.5)))
    reach = float(np.max(np.linalg.norm(b[:, :2], axis=1)))
    return Scene(name, objects, camera=(2.1 * reach, -1.7 * reach, 2.0 * reach), target=(0.0, 0.0, 0.45 * reach))


def srspm_frames(params, pose, legs=None):
    """World transforms of the moving objects of :func:`srspm_scene` for one pose or a trajectory.

    Parameters
    ----------
    params : SRSPMParameters
    pose : array_like, shape (6,) or (K, 6)
        ``(x, y, z, c1, c2, c3)``: platform centre (m) and Cayley parameters.
    legs : array_like, shape (6,) or (K, 6), optional
        Leg lengths ``l_i`` (m), e.g. ``Trajectory.legs``: they place the rod along the leg,
        ``b_i + (l_i - rod_length) u_i``. By default the lengths of the pose (closed-form IK), for which the
        rod ends exactly at ``a_i``.

    Returns
    -------
    dict
        ``name -> (4, 4)`` (or ``(K, 4, 4)``) for ``platform``, ``platform/sjoint<i>``, ``leg<i>/cylinder`` and
        ``leg<i>/cylinder/rod``. The leg bodies' rotation is ``R_y(phi_i) R_x(psi_i)`` with the U-joint angles
        of :func:`pmdyn.mechanisms.srspm.kinematics.ik`.

    Raises
    ------
    KinematicsError
        From the IK (unreachable pose, gimbal singularity); ParameterError for ``legs`` of the wrong shape.

    Examples
    --------
    >>> from pmdyn.mechanisms.srspm.parameters import SRSPMParameters
    >>> frames = srspm_frames(SRSPMParameters.thesis(), [[0, 0, 1.1, 0, 0, 0], [0, 0, 1.2, 0, 0, 0]])
    >>> frames["platform"].shape, float(frames["platform"][1, 2, 3])
    ((2, 4, 4), 1.2)
    """
    X = np.asarray(pose, dtype=float)
    theta, phi, psi = ik(params, X)                      # (..., 6)
    if legs is not None:
        legs = np.asarray(legs, dtype=float)
        if legs.shape != theta.shape or not np.isfinite(legs).all():
            raise ParameterError(f"legs must be finite with shape {theta.shape} (that of the poses), got {legs.shape}")
        theta = legs
    R_leg = ry_rx(phi, psi)                             # (..., 6, 3, 3)
    u = R_leg[..., :, 2]                                 # (..., 6, 3) leg directions
    b = params.base_points
    T_cyl = homogeneous(R_leg, np.broadcast_to(b, u.shape))
    T_rod = homogeneous(R_leg, b + (theta - params.rod_length)[..., None] * u)
    T_plat = homogeneous(cayley(X[..., 3:]), X[..., :3])
    T_s = T_plat[..., None, :, :] @ homogeneous(None, params.platform_points)
    frames = {"platform": T_plat}
    for i in range(6):
        frames[f"platform/sjoint{i + 1}"] = T_s[..., i, :, :]
    for i in range(6):
        frames[f"leg{i + 1}/cylinder"] = T_cyl[..., i, :, :]
        frames[f"leg{i + 1}/cylinder/rod"] = T_rod[..., i, :, :]
    return frames


def visuals(params):
    """What the bodies of the SRSPM's description look like in :func:`pmdyn.viz.mechanism.mechanism_scene`:
    plates, the cylinders from the base joints and the rods to the platform joints."""
    bodies = {"platform": [(slab(params.platform_points, 0.02, centred=True), np.eye(4), 0x3f7cc4, 0.85)]}
    bodies["platform"] += [(Sphere(0.025), homogeneous(None, a), 0xb8342c, 1.0) for a in params.platform_points]
    for i in range(1, 7):
        bodies[f"cylinder{i}"] = [(Cylinder(params.cylinder_length, 0.03),
                                   homogeneous(None, [0.0, 0.0, -params.cylinder_com]), 0xd9892b, 1.0)]
        bodies[f"rod{i}"] = [(Cylinder(params.rod_length, 0.02),
                              homogeneous(None, [0.0, 0.0, params.rod_com - params.rod_length]), 0xc9ced6, 1.0)]
    fixed = [SceneObject("base", slab(params.base_points, 0.02), 0x5b6370)]
    return bodies, fixed
