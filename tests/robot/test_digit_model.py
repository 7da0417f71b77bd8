"""The Digit-like model: figures, and nothing but its own feet holding it up."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from robot.model.build import build_xml
from robot.sim import DigitSim, default_model_path


@pytest.fixture(scope="module")
def sim() -> DigitSim:
    return DigitSim(seed=0, n_pedestrian_slots=4)


def test_committed_model_matches_generator() -> None:
    assert default_model_path().read_text() == build_xml()


def test_model_figures(sim: DigitSim) -> None:
    m = sim.model
    assert m.opt.timestep <= 0.001
    assert m.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert np.allclose(m.opt.gravity, [0.0, 0.0, -9.81])
    assert 47.0 < sim.map.mass < 49.0
    com_height = sim.com_position()[2]
    assert 0.9 < com_height < 1.0
    # Six torque-driven joints per leg with the published peak torques, one per arm.
    assert m.nu == 14
    assert sim.map.arm_roles == ["left_shoulder_pitch", "right_shoulder_pitch"]
    limits = dict(zip([m.actuator(i).name for i in range(m.nu)], sim.map.torque_limit, strict=True))
    assert limits["left_knee_motor"] == pytest.approx(231.3)
    assert limits["right_hip_pitch_motor"] == pytest.approx(216.9)
    assert limits["left_ankle_roll_motor"] == pytest.approx(42.0)
    assert all(m.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT for i in range(m.nu))


def test_nothing_holds_the_robot(sim: DigitSim) -> None:
    m = sim.model
    assert m.neq == 0  # no weld / connect / joint equality anywhere
    robot_bodies = [b for b in range(m.nbody) if m.body_rootid[b] == sim.map.pelvis]
    assert all(m.body_mocapid[b] == -1 for b in robot_bodies)
    assert m.nmocap == 0
    sim.reset()
    sim.advance(0.2)
    assert not np.any(sim.data.xfrc_applied)
    # Applied joint forces only drive the pedestrian bodies' slide joints, never the robot.
    robot_dofs = [j for j in range(m.nv) if m.body_rootid[m.dof_bodyid[j]] == sim.map.pelvis]
    assert not np.any(sim.data.qfrc_applied[robot_dofs])
    assert set(np.flatnonzero(sim.data.qfrc_applied)) <= set(sim.peds.dofs.ravel().tolist())
    # The root is a free joint: the robot is not attached to the world.
    assert m.jnt_type[m.body_jntadr[sim.map.pelvis]] == mujoco.mjtJoint.mjJNT_FREE


def test_every_robot_geom_renderable(sim: DigitSim) -> None:
    m = sim.model
    for g in sim.map.robot_geoms:
        assert m.geom_rgba[g, 3] > 0.0
        assert m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH


def test_unactuated_robot_falls() -> None:
    sim = DigitSim(seed=0, n_pedestrian_slots=1)
    sim.reset()
    # Zero torques instead of the controller: it must collapse.
    for _ in range(1500):
        mujoco.mj_step(sim.model, sim.data)
        sim._check_fall()
        if sim.fell:
            break
    assert sim.fell


def test_standing_keyframe_has_the_soles_on_the_floor() -> None:
    m = mujoco.MjModel.from_xml_path(str(default_model_path()))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    assert d.site("left_sole").xpos[2] < -0.05  # the default pose: straight legs, in the floor
    mujoco.mj_resetDataKeyframe(m, d, m.key("stand").id)
    mujoco.mj_forward(m, d)
    for side in ("left", "right"):
        assert abs(d.site(f"{side}_sole").xpos[2]) < 1e-5
    assert d.body("pelvis").xpos[2] == pytest.approx(1.0, abs=1e-6)
    assert 0.95 < d.subtree_com[d.body("pelvis").id][2] < 0.98


def test_actuators_follow_their_torque_speed_curve(sim: DigitSim) -> None:
    """Full torque up to half the published peak speed, none along the motion at it."""
    m, d, rm = sim.model, sim.data, sim.map
    assert rm.speed_limit[list(rm.actuated_roles).index("left_hip_pitch")] == pytest.approx(8.51)
    for a, role in enumerate(rm.actuated_roles):
        dof, peak, w_max = rm.actuated_dofs[a], rm.torque_limit[a], rm.speed_limit[a]
        for speed, available in ((0.0, peak), (0.5 * w_max, peak), (0.75 * w_max, 0.5 * peak),
                                 (w_max, 0.0), (1.2 * w_max, -0.4 * peak)):  # fmt: skip
            sim.reset()
            d.qvel[dof] = speed
            d.ctrl[:] = 0.0
            d.ctrl[a] = 1e9  # clamped to ctrlrange: the most the motor can push along +qdot
            mujoco.mj_forward(m, d)
            assert d.actuator_force[a] == pytest.approx(available, abs=1e-6), (role, speed)
            d.ctrl[a] = -1e9  # braking is always available up to the peak torque
            mujoco.mj_forward(m, d)
            assert d.actuator_force[a] == pytest.approx(-peak, abs=1e-6), (role, speed)
    sim.reset()
