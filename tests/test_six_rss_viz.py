"""The 6-RSS scene (pmdyn.mechanisms.six_rss.viz): every body where the model puts it, the loops closed in the drawing."""

import numpy as np
import pytest

from pmdyn.errors import KinematicsError
from pmdyn.kinematics.rotations import cayley
from pmdyn.mechanisms.six_rss.description import SixRSSParameters
from pmdyn.mechanisms.six_rss.viz import six_rss_frames, six_rss_scene


@pytest.fixture(scope="module")
def params():
    return SixRSSParameters.thesis()


def test_scene_holds_every_body(params):
    scene = six_rss_scene(params)
    for i in range(1, 7):
        for name in (f"crank{i}", f"crank{i}/tip", f"coupler{i}", f"base/rjoint{i}", f"platform/sjoint{i}"):
            assert name in scene
    assert len(scene) == 32


def test_frames_close_the_loops(params):
    scene = six_rss_scene(params)
    poses = np.array([[0.01, 0.02, 0.9, 0.02, -0.01, 0.03], [0.0, 0.0, 0.3, 0.0, 0.0, 0.0]])
    world = scene.world_transforms(six_rss_frames(params, poses))
    for k, x in enumerate(poses):
        for i in range(6):
            T = world[f"coupler{i + 1}"][k]
            top = T[:3, 3] + T[:3, :3] @ [0.0, 0.0, params.coupler_length]
            vertex = x[:3] + cayley(x[3:]) @ params.platform_points[i]
            assert np.allclose(top, vertex, rtol=0, atol=1e-14)                      # coupler ends at a_i
            assert np.allclose(world[f"crank{i + 1}/tip"][k][:3, 3], T[:3, 3], rtol=0, atol=1e-14)
            assert np.allclose(world[f"crank{i + 1}"][k][:3, 3], params.base_points[i], rtol=0, atol=0)
            assert np.allclose(world[f"platform/sjoint{i + 1}"][k][:3, 3], vertex, rtol=0, atol=1e-14)


def test_unreachable_pose_raises(params):
    with pytest.raises(KinematicsError):
        six_rss_frames(params, [0.0, 0.0, 3.0, 0.0, 0.0, 0.0])
