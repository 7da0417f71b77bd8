"""Pedestrian bodies in MuJoCo: a person walking into Digit pushes it through real dynamics."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from robot.crowd_bodies import (
    FOOT_FRICTION,
    PED_CONAFFINITY,
    PED_CONTYPE,
    PED_HEIGHT,
    PERSON_TIMECONST,
)
from robot.limits import PEDESTRIAN_RADIUS
from robot.sim import DigitSim, default_model_path

RADIUS = PEDESTRIAN_RADIUS  # the crowd's disc (robot.limits)
SPEED = 1.0  # m/s, head-on
START = 1.0  # m ahead of the CoM
WINDOW = 1.0  # s of the approach simulated


def _contact_load(
    model: mujoco.MjModel, data: mujoco.MjData, geoms: set[int]
) -> tuple[float, float]:
    """Summed normal force (N) and deepest penetration (m) of the contacts of ``geoms`` with
    the robot (the floor that a person stands on left out)."""
    f6 = np.zeros(6)
    force, depth = 0.0, 0.0
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    for i in range(data.ncon):
        c = data.contact[i]
        if floor in (int(c.geom1), int(c.geom2)):
            continue
        if int(c.geom1) in geoms or int(c.geom2) in geoms:
            mujoco.mj_contactForce(model, data, i, f6)
            force += f6[0]
            depth = max(depth, -float(c.dist))
    return force, depth


def head_on(kind: str, timeconst: float = PERSON_TIMECONST) -> np.ndarray:
    """(ticks, 3) time since onset, normal force and penetration of a 1 m/s head-on person
    against standing Digit: ``dynamic`` the pedestrian body of robot/crowd_bodies.py driven by
    its servo, ``per_tick`` the reference, a mocap capsule with the same geom moved along the
    same path every 1 ms tick (the solver sees no velocity of it). ``timeconst``: the
    capsule's contact time constant (MuJoCo's default is 0.02 s)."""
    sim = DigitSim(seed=0, n_pedestrian_slots=1 if kind == "dynamic" else 0)
    sim.advance(0.2)
    start = sim.com_position()[:2] + [START, 0.0]
    if kind == "dynamic":
        model, data = sim.model, sim.data
        geoms = {int(g) for g in sim.ped_geoms}
        model.geom_solref[sim.ped_geoms] = [timeconst, 1.0]
        sim.set_pedestrians([start], [[-SPEED, 0.0]], radius=RADIUS)
    else:
        spec = mujoco.MjSpec.from_file(str(default_model_path()))
        body = spec.worldbody.add_body(name="person", mocap=True, pos=[start[0], start[1], 0])
        body.add_geom(
            name="person_geom", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[RADIUS, 0.5 * PED_HEIGHT - RADIUS, 0.0], pos=[0.0, 0.0, 0.5 * PED_HEIGHT],
            contype=PED_CONTYPE, conaffinity=PED_CONAFFINITY, solref=[timeconst, 1.0],
        )  # fmt: skip
        model = spec.compile()
        data = mujoco.MjData(model)
        data.qpos[:], data.qvel[:], data.time = sim.data.qpos, sim.data.qvel, sim.data.time
        data.qacc_warmstart[:] = sim.data.qacc_warmstart
        geoms = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "person_geom")}
    t0 = data.time
    rows = []
    for _ in range(int(round(WINDOW / model.opt.timestep))):
        if kind == "dynamic":
            sim.advance(model.opt.timestep)
        else:
            data.mocap_pos[0, :2] = start + [-SPEED * (data.time - t0), 0.0]
            mujoco.mj_step1(model, data)
            data.ctrl[:] = sim.controller.control(data)  # the same standing controller
            mujoco.mj_step2(model, data)
        force, depth = _contact_load(model, data, geoms)
        rows.append((data.time - t0, force, depth))
    out = np.array(rows)
    onset = np.flatnonzero(out[:, 1] > 0)[0]
    out[:, 0] -= out[onset, 0]
    return out[onset:]


IMPACT = 0.15  # s after onset: the impact, before the two motions part ways


def _peak(run: np.ndarray) -> tuple[float, float]:
    """Peak normal force (N) in the impact and the penetration (m) at that instant."""
    impact = run[run[:, 0] <= IMPACT]
    k = int(np.argmax(impact[:, 1]))
    return float(impact[k, 1]), float(impact[k, 2])


def test_head_on_peak_matches_the_per_tick_reference() -> None:
    """The issue's check, with MuJoCo's default contact (where a capsule moved every tick is
    the reference): the driven body's impact peak is within 20% of the per-tick capsule's."""
    dynamic, _ = _peak(head_on("dynamic", 0.02))
    reference, _ = _peak(head_on("per_tick", 0.02))
    assert dynamic == pytest.approx(reference, rel=0.2)


def test_person_compliance_is_iso_ts_15066_like() -> None:
    """With the person's compliance the impact peaks at about 1 kN over a few cm, a secant
    stiffness in ISO/TS 15066's body range (10-75 N/mm; chest and pelvis 25 N/mm); the
    velocity-blind per-tick capsule with the same compliance sinks several times deeper."""
    force, depth = _peak(head_on("dynamic"))
    assert 400.0 < force < 1500.0
    assert 0.01 < depth < 0.06
    assert 10e3 < force / depth < 75e3
    blind = head_on("per_tick")
    assert blind[blind[:, 0] <= IMPACT, 2].max() > 2.0 * depth


def test_servo_follows_the_reference_and_stays_bounded() -> None:
    """Unobstructed, a driven body tracks its straight path to the millimetre; its servo
    force never exceeds the friction bound mu m g."""
    sim = DigitSim(seed=0, n_pedestrian_slots=2)
    sim.set_pedestrians([[5.0, 5.0], [-5.0, 5.0]], [[1.2, 0.0], [0.0, -0.8]], radius=RADIUS)
    t0 = sim.time
    for _ in range(5):
        sim.advance(0.05)
        p = sim.peds.positions(sim.data)
        np.testing.assert_allclose(p[0], [5.0 + 1.2 * (sim.time - t0), 5.0], atol=2e-3)
        np.testing.assert_allclose(p[1], [-5.0, 5.0 - 0.8 * (sim.time - t0)], atol=2e-3)
        f = sim.data.qfrc_applied[sim.peds.dofs].reshape(2, 2)
        assert (np.hypot(f[:, 0], f[:, 1]) <= sim.peds.force_limit + 1e-9).all()  # mu N


def test_digit_commanded_into_a_wall_never_passes_it() -> None:
    """A wall 0.8 m ahead across Digit's path: walking at 0.5 m/s into it for 6 s, Digit is
    stopped by it or falls; no part of the robot ever gets past the wall's far face."""
    wall_x, half = 0.8, 0.05
    sim = DigitSim(
        seed=0, n_pedestrian_slots=0, obstacle_segments=[[[wall_x, -3.0], [wall_x, 3.0]]]
    )
    sim.set_command(v_sag=0.5, dth=0.0)
    touched = False
    far = -np.inf
    for _ in range(120):
        sim.advance(0.05)
        touched |= sim.obstacle_contact() is not None
        robot = sim.data.geom_xpos[sim.map.robot_geoms]
        far = max(far, float(robot[:, 0].max()))
        if sim.fell:
            break
    assert touched
    assert far < wall_x + half
    assert sim.com_position()[0] < wall_x


def _robot_load(sim: DigitSim) -> tuple[np.ndarray, set[str]]:
    """The persons' force on the robot now (N, world frame) and the robot geoms touched."""
    m, d = sim.model, sim.data
    f6, total, touched = np.zeros(6), np.zeros(3), set()
    for i in range(d.ncon):
        c = d.contact[i]
        g1, g2 = int(c.geom1), int(c.geom2)
        if g1 in sim._slot_of_geom and g2 in sim._robot_geom_set:
            robot, sign = g2, 1.0  # mj_contactForce: the force on geom2 from geom1
        elif g2 in sim._slot_of_geom and g1 in sim._robot_geom_set:
            robot, sign = g1, -1.0
        else:
            continue
        mujoco.mj_contactForce(m, d, i, f6)
        total += sign * (np.asarray(c.frame).reshape(3, 3).T @ f6[:3])
        touched.add(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, robot))
    return total, touched


def test_a_standing_person_rests_its_weight_on_the_floor() -> None:
    """A person stands: the floor carries m g, the body stays at its standing height, and its
    servo's bound is friction on that load."""
    sim = DigitSim(seed=0, n_pedestrian_slots=1)
    sim.set_pedestrians([[3.0, 0.0]], [[0.0, 0.0]])
    sim.advance(0.3)
    peds = sim.peds
    np.testing.assert_allclose(peds.floor_load, peds.mass * 9.81, rtol=1e-3)
    assert abs(peds.heights(sim.data)[0]) < 1e-3
    np.testing.assert_allclose(peds.force_limit, FOOT_FRICTION * peds.floor_load)


def test_a_person_off_the_floor_has_no_traction_and_lands() -> None:
    """Lifted 0.2 m, a person falls under gravity with no servo force (nothing to push off
    from), lands within the fall time and stands on the floor again."""
    sim = DigitSim(seed=0, n_pedestrian_slots=1)
    sim.set_pedestrians([[3.0, 0.0]], [[1.0, 0.0]])
    sim.advance(0.05)
    sim.data.qpos[sim.peds.z_qpos_adr[0]] += 0.2
    airborne = []
    for _ in range(400):
        sim.advance(0.001)
        if sim.peds.heights(sim.data)[0] > 0.01:
            airborne.append(np.abs(sim.data.qfrc_applied[sim.peds.dofs[0]]).max())
    assert len(airborne) > 100  # about sqrt(2 h / g) = 0.2 s in the air
    assert max(airborne[1:]) == 0.0  # the first tick still had the floor load before the lift
    assert abs(sim.peds.heights(sim.data)[0]) < 1e-3
    np.testing.assert_allclose(sim.peds.floor_load, sim.peds.mass * 9.81, rtol=0.05)


def test_a_person_walking_onto_a_foot_bears_down_by_at_most_its_weight() -> None:
    """A person walks at 0.5 m/s into standing Digit along its left foot's line: its lower
    hemisphere reaches the leg and foot and it leaves the floor, carried by the robot. Until
    Digit falls, the vertical impulse it gives the robot is at most ``m g T`` plus its own
    change of vertical momentum (its z equation: no force holds it up but floor and robot);
    a body held at a fixed height pressed the foot down harder than its weight."""
    sim = DigitSim(seed=0, n_pedestrian_slots=1)
    sim.advance(0.2)
    com = sim.com_position()[:2]
    foot_y = float(sim.data.geom_xpos[sim.map.foot_geoms[0], 1])
    sim.set_pedestrians([[com[0] + 0.8, foot_y]], [[-0.5, 0.0]])
    dz, m, g = sim.peds.z_dofs[0], float(sim.peds.mass[0]), 9.81
    down, touched, lowest_load, vz = [], set(), np.inf, []
    for _ in range(1500):
        sim.advance(0.001)
        if sim.fell:
            break
        force, geoms = _robot_load(sim)
        if geoms:
            down.append(-force[2])
            vz.append(float(sim.data.qvel[dz]))
            touched |= geoms
            lowest_load = min(lowest_load, float(sim.peds.floor_load[0]))
    assert len(down) > 200
    assert any("foot" in name or "shin" in name for name in touched)
    assert lowest_load == 0.0  # all its weight on the robot at times
    impulse, span = 1e-3 * sum(down), 1e-3 * len(down)
    assert impulse <= m * g * span + m * (abs(vz[-1]) + abs(vz[0])) + 1e-6
    assert float(np.median(down)) <= m * g
