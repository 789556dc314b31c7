"""Scene and frames of the 6-RSS manipulator (thesis §6.3), with the scene API of :mod:`pmdyn.viz.scene`.

Objects of :func:`six_rss_scene`:

``base``                 the base plate, a thin hexagon through the R-joint centres ``b_i`` (top face at ``z = 0``)
``base/rjoint<i>``       a short cylinder at ``b_i`` along the joint axis (tangent to the base circle)
``crank<i>``             a rod of length ``L`` from ``b_i``, frame ``R_z(rho_i) R_x(theta_i)`` (z along the crank)
``coupler<i>``           a rod of length ``r`` from the crank tip ``s_i``, frame ``R_y(phi_i) R_x(psi_i)``
``crank<i>/tip``         a sphere at the crank tip (spherical joint)
``platform``             the platform plate through the ``a_i`` in the platform frame
``platform/sjoint<i>``   a sphere at ``a_i`` (spherical joint)

Every moving object's frame is the model's body frame (:func:`pmdyn.mechanisms.six_rss.description.extended_mechanism`,
coupler frame R_y(phi) R_x(psi); a coupler is drawn as a cylinder, so its free spin about its own axis does not
show), placed by the closed-form IK (:func:`pmdyn.mechanisms.six_rss.description.ik`). Radii and plate
thicknesses are visual choices, not model parameters.
"""

from __future__ import annotations

import numpy as np

from pmdyn.kinematics.rotations import cayley, rot_x, rot_y, rot_z
from pmdyn.mechanisms.six_rss.description import ik

from ...viz.scene import Cylinder, Scene, SceneObject, Sphere, homogeneous, plate, platform_objects, slab

__all__ = ["six_rss_scene", "six_rss_frames", "COLORS"]

COLORS = dict(base=0x5b6370, rjoint=0x2b2f36, crank=0xd9892b, coupler=0xc9ced6, platform=0x3f7cc4,
              sjoint=0xb8342c)



def six_rss_scene(params, pose=None, *, name="six-rss", crank_radius=0.02, coupler_radius=0.012,
                  plate_thickness=0.02, joint_size=0.05):
    """The 6-RSS as a :class:`~pmdyn.viz.scene.Scene`.

    Parameters
    ----------
    params : SixRSSParameters
    pose : array_like (6,), optional
        Initial pose ``(x, y, z, c1, c2, c3)``; default ``(0, 0, 1.1, 0, 0, 0)``, the free fall's start.
    name : str
        Root name of the scene.
    crank_radius, coupler_radius, plate_thickness, joint_size : float
        Visual sizes (m).

    Examples
    --------
    >>> from pmdyn.mechanisms.six_rss.description import SixRSSParameters
    >>> scene = six_rss_scene(SixRSSParameters.thesis())
    >>> len(scene), "coupler6" in scene
    (32, True)
    """
    pose = np.array([0.0, 0.0, 1.1, 0.0, 0.0, 0.0]) if pose is None else np.asarray(pose, dtype=float)
    b, a = params.base_points, params.platform_points
    rho = params.crank_axis_angles
    top = float(b[:, 2].mean())
    objects = [SceneObject("base", plate(b, top - plate_thickness, top),
                           COLORS["base"])]
    for i in range(6):
        # the joint axis is the crank frame's x: a cylinder along z turned onto it, centred on b_i
        R = rot_z(rho[i]) @ rot_y(np.pi / 2)
        objects.append(SceneObject(f"base/rjoint{i + 1}", Cylinder(2 * joint_size, joint_size / 2), COLORS["rjoint"],
                                   transform=homogeneous(R, b[i] - R @ [0.0, 0.0, joint_size])))
    frames = six_rss_frames(params, pose)
    for i in range(6):
        n = i + 1
        objects.append(SceneObject(f"crank{n}", Cylinder(params.crank_length, crank_radius), COLORS["crank"],
                                   transform=frames[f"crank{n}"]))
        objects.append(SceneObject(f"crank{n}/tip", Sphere(joint_size / 2), COLORS["sjoint"],
                                   transform=homogeneous(None, [0.0, 0.0, params.crank_length])))
        objects.append(SceneObject(f"coupler{n}", Cylinder(params.coupler_length, coupler_radius), COLORS["coupler"],
                                   transform=frames[f"coupler{n}"]))
    objects += platform_objects(a, plate_thickness, joint_size, COLORS["platform"], COLORS["sjoint"],
                                frames["platform"])
    reach = float(np.max(np.linalg.norm(b[:, :2], axis=1)))
    return Scene(name, objects, camera=(2.1 * reach, -1.7 * reach, 1.6 * reach), target=(0.0, 0.0, 0.35 * reach))


def six_rss_frames(params, pose):
    """World transforms of the moving objects of :func:`six_rss_scene` for one pose (6,) or K poses (K, 6).

    Returns
    -------
    dict
        ``name -> (4, 4)`` (or ``(K, 4, 4)``) for ``platform``, ``crank<i>`` and ``coupler<i>``.

    Raises
    ------
    KinematicsError
        From the IK (unreachable pose, coupler gimbal).

    Examples
    --------
    >>> from pmdyn.mechanisms.six_rss.description import SixRSSParameters
    >>> f = six_rss_frames(SixRSSParameters.thesis(), [[0, 0, 0.3, 0, 0, 0], [0, 0, 0.4, 0, 0, 0]])
    >>> f["crank1"].shape
    (2, 4, 4)
    """
    X = np.asarray(pose, dtype=float)
    single = X.ndim == 1
    X = np.atleast_2d(X)
    rho = params.crank_axis_angles
    out = {"platform": [], **{f"crank{i + 1}": [] for i in range(6)}, **{f"coupler{i + 1}": [] for i in range(6)}}
    for x in X:
        theta, phi, psi = ik(params, x)
        out["platform"].append(homogeneous(cayley(x[3:]), x[:3]))
        for i in range(6):
            Rc = rot_z(rho[i]) @ rot_x(theta[i])
            s = params.base_points[i] + params.crank_length * Rc[:, 2]
            out[f"crank{i + 1}"].append(homogeneous(Rc, params.base_points[i]))
            out[f"coupler{i + 1}"].append(homogeneous(rot_y(phi[i]) @ rot_x(psi[i]), s))
    return {k: (np.asarray(v)[0] if single else np.asarray(v)) for k, v in out.items()}


def visuals(params):
    """What the bodies of the 6-RSS's description look like in :func:`pmdyn.viz.mechanism.mechanism_scene`:
    base and platform plates, cranks and couplers as rods, joint spheres."""
    rod = 0.012
    bodies = {"platform": [(slab(params.platform_points, 0.02, centred=True), np.eye(4), 0x3f7cc4, 0.85)]}
    bodies["platform"] += [(Sphere(0.025), homogeneous(None, a), 0xb8342c, 1.0) for a in params.platform_points]
    for i in range(1, 7):
        bodies[f"crank{i}"] = [(Cylinder(params.crank_length, rod), homogeneous(None, [0.0, 0.0, -params.crank_com]),
                                0xd9892b, 1.0)]
        at_com = homogeneous(None, [0.0, 0.0, -params.coupler_com])
        bodies[f"coupler{i}"] = [(Cylinder(params.coupler_length, rod * 0.8), at_com, 0xc9ced6, 1.0),
                                 (Sphere(0.022), at_com, 0x2b2f36, 1.0)]
    fixed = [SceneObject("base", slab(params.base_points, 0.02), 0x5b6370)]
    fixed += [SceneObject(f"base/rjoint{i + 1}", Sphere(0.03), 0x2b2f36, transform=homogeneous(None, b))
              for i, b in enumerate(params.base_points)]
    return bodies, fixed
