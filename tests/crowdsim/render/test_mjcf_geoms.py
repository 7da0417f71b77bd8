"""The robot's MuJoCo geoms become Meshcat objects placed where MuJoCo puts them."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from crowdsim.render.mjcf_geoms import RobotModel, capsule_mesh, pose_matrix

DIGIT_XML = Path(__file__).resolve().parents[3] / "robot" / "model" / "digit.xml"


def test_visible_geoms_only(toy_mjcf, toy_visible_geoms):
    robot = RobotModel.from_xml(toy_mjcf)
    names = {g.name for g in robot.geoms}
    # the floor (world body), the group-3 collision box and the mocap proxy are not the robot
    assert names == toy_visible_geoms
    assert {g.kind for g in robot.geoms} == {"box", "sphere", "capsule", "cylinder", "ellipsoid"}


def test_material_colour_used(toy_mjcf):
    robot = RobotModel.from_xml(toy_mjcf)
    head = next(g for g in robot.geoms if g.name == "head")
    assert head.rgba == pytest.approx((0.1, 0.2, 0.8, 1.0), abs=1e-6)


def test_capsule_mesh_extent():
    verts, faces = capsule_mesh(0.05, 0.2)
    assert verts[:, 2].max() == pytest.approx(0.25, abs=1e-6)
    assert verts[:, 2].min() == pytest.approx(-0.25, abs=1e-6)
    assert np.hypot(verts[:, 0], verts[:, 1]).max() == pytest.approx(0.05, abs=1e-6)
    assert faces.max() < len(verts)


def test_geom_world_pose_matches_mujoco(toy_mjcf, episode):
    robot = RobotModel.from_xml(toy_mjcf)
    qpos = episode().robots["digit_0"].qpos[37]
    poses = robot.body_poses(qpos[None])[0]
    data = mujoco.MjData(robot.model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(robot.model, data)
    for spec in robot.geoms:
        world = pose_matrix(poses[spec.body_id, :3], poses[spec.body_id, 3:]) @ spec.local
        np.testing.assert_allclose(world[:3, 3], data.geom_xpos[spec.geom_id], atol=1e-9)
        np.testing.assert_allclose(
            world[:3, :3], data.geom_xmat[spec.geom_id].reshape(3, 3), atol=1e-9
        )


def test_qpos_width_checked(toy_mjcf):
    with pytest.raises(ValueError, match="nq=11"):
        RobotModel.from_xml(toy_mjcf).body_poses(np.zeros((1, 5)))


@pytest.mark.skipif(not DIGIT_XML.exists(), reason="robot/model/digit.xml not in the tree yet")
def test_digit_model_geoms_all_drawn():
    robot = RobotModel.from_xml(DIGIT_XML.read_text())
    assert len(robot.geoms) >= 10
    for spec in robot.geoms:
        obj, local = robot.geom_object(spec)
        assert obj.lower()["geometries"], spec.name
        assert np.all(np.isfinite(local))
