"""The full-body solve's joint-speed bound (robot/wbc.py speed_pins, WalkerParams.
joint_speed_margin): its active set, both backends, and the walk it keeps under the limits."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np

from robot.gait import WalkerParams
from robot.robot_map import RobotMap
from robot.sim import DigitSim, default_model_path
from robot.wbc import TaskSpaceController


def _controller() -> TaskSpaceController:
    m = mujoco.MjModel.from_xml_path(str(default_model_path()))
    rmap = RobotMap(m)
    return TaskSpaceController(m, rmap.actuated_dofs, rmap.torque_limit,
                               speed_limit=rmap.speed_limit)  # fmt: skip


def test_speed_pins_put_the_joints_that_would_run_too_fast_on_the_bound() -> None:
    w = _controller()
    qvel = np.zeros(w.nv)
    w.last_qdd = np.zeros(w.nv)
    assert w.speed_pins(qvel, 0.9, 0.001, np.zeros(0, np.int64)) is None
    fast, slow, free = (int(d) for d in w.actuated[[3, 2, 10]])
    lim = w.speed_limit[[3, 2, 10]]
    qvel[[fast, slow, free]] = 0.89 * lim
    w.last_qdd[[fast, slow, free]] = [200.0, -200.0, 200.0]  # speeding up, slowing, speeding up
    dofs, qdd = w.speed_pins(qvel, 0.9, 0.001, np.array([free], np.int64))
    assert dofs.tolist() == [fast]  # the slowing joint and the excluded one are left alone
    np.testing.assert_allclose(qvel[fast] + qdd * 0.001, 0.9 * lim[0])
    # an earlier round's pins stay; a joint reversing past the other bound is pinned there
    qvel[slow] = -0.5
    w.last_qdd[slow] = -0.9 * lim[1] / 0.001
    dofs2, qdd2 = w.speed_pins(qvel, 0.9, 0.001, np.array([free], np.int64), (dofs, qdd))
    assert dofs2.tolist() == [fast, slow]
    np.testing.assert_allclose(qvel[slow] + qdd2[1] * 0.001, -0.9 * lim[1])


def test_numba_and_numpy_bound_agree() -> None:
    """A bound at 0.3 of the limits is active at 0.4 m/s: both backends walk it alike."""
    params = replace(WalkerParams(), joint_speed_margin=0.3)
    qpos, active = [], []
    for backend in ("numpy", "numba"):
        sim = DigitSim(seed=0, n_pedestrian_slots=1, backend=backend, params=params)
        sim.set_command(0.4, 0.1, 0.05)
        sim.advance(sim.start_delay + 0.8)
        qpos.append(sim.qpos)
        active.append(sim.controller.speed_bound_ticks)
    assert active[0] == active[1] > 50
    np.testing.assert_allclose(qpos[0], qpos[1], atol=1e-8)


def test_the_bound_keeps_the_swing_knee_under_its_limit_braking_from_1_45() -> None:
    """Up to 1.45 m/s, then braking 0.4 m/s per step (the walker's cap): the ALIP puts the
    braking step's foot far ahead and the swing knee extends faster than its motor's no-load
    speed in late swing (1.02 of it) unless the solve bounds it; with the bound at 0.97 it
    stays under and the walk holds."""
    from robot.trials import ramp_commands, run_trial

    braking = [[v, 0.0, 0.0] for v in (1.05, 0.65, 0.25, 0.25, 0.25)]
    commands = np.vstack([np.tile([0.3, 0.0, 0.0], (5, 1)), ramp_commands(1.45, 0.0, 0.0, 10),
                          braking])  # fmt: skip
    ratios = {}
    for margin in (None, 0.97):
        params = replace(WalkerParams(), stance_yaw_moment_cost=0.1, height_weight=3.0,
                         joint_speed_margin=margin)  # fmt: skip
        r = run_trial(commands, seed=5, params=params)
        assert not r.fell, r.fall_reason
        ratios[margin] = r.joint_speed_ratio
    worst = max(ratios[None], key=ratios[None].get)
    assert worst.endswith("knee") and ratios[None][worst] > 1.0, ratios[None]
    assert max(ratios[0.97].values()) < 0.98, ratios[0.97]
