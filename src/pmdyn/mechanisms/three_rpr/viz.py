"""What the planar 3-RPR looks like: the visuals of its bodies for :func:`pmdyn.viz.mechanism.mechanism_scene`
(its bodies are placed by the description itself; the plane of motion is the scene's x-y plane)."""

from __future__ import annotations

import numpy as np

from ...viz.scene import Cylinder, SceneObject, Sphere, homogeneous, slab

__all__ = ["visuals"]


def visuals(params):
    """The platform triangle, each leg's cylinder and rod as rods along the leg (the body frame's x axis), the
    base and platform pivots as spheres."""
    along_x = homogeneous(np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]), None)   # z -> x

    def rod(length, start, radius, color):
        return (Cylinder(length, radius), homogeneous(None, [start, 0.0, 0.0]) @ along_x, color, 1.0)

    flat = np.column_stack([params.platform_points, np.zeros(3)])
    bodies = {"platform": [(slab(flat, 0.02, centred=True), np.eye(4), 0x3f7cc4, 0.85)]}
    bodies["platform"] += [(Sphere(0.02), homogeneous(None, b), 0xb8342c, 1.0) for b in flat]
    for i in range(1, 4):
        bodies[f"cylinder{i}"] = [rod(2 * params.cylinder_com, -params.cylinder_com, 0.02, 0xd9892b)]
        bodies[f"rod{i}"] = [rod(2 * params.rod_com, -params.rod_com, 0.012, 0xc9ced6)]
    fixed = [SceneObject(f"base/rjoint{i + 1}", Sphere(0.025), 0x2b2f36, transform=homogeneous(None, [*a, 0.0]))
             for i, a in enumerate(params.base_points)]
    return bodies, fixed
