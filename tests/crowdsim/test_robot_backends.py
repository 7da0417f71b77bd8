"""The robot stacks behind the env's backends: planner path -> MPC -> LIP map or MuJoCo."""

from __future__ import annotations

import numpy as np
import pytest

import crowdsim.robot_backends as rb
from crowdsim.backend import RobotBackend, make_backend
from crowdsim.low_levels import LipLowLevel, MujocoLowLevel
from robot.lip import LipState, advance


def walk(robot: RobotBackend, steps: int, peds=None, goal=(6.0, 0.0)):
    peds = np.zeros((0, 4)) if peds is None else peds
    infos = []
    state = None
    for _ in range(steps):
        here = np.array([robot.state().x, robot.state().y])
        path = here + np.column_stack([0.3 * np.arange(1, 9), np.zeros(8)])
        robot.begin_step(path, np.array(goal), peds)
        for _ in range(8):
            state = robot.advance(0.05, peds)
        infos.append(robot.end_step())
    return state, infos


def test_mujoco_stack_walks_the_lip_stacks_speed_on_the_same_path() -> None:
    """Digit in MuJoCo, commanded by the same MPC on the same straight path, settles at the
    speed of the LIP model the MPC plans with (the plan is anchored at the CoM, and the state
    it plans from is the LIP-equivalent velocity of the step walked)."""
    from robot.limits import DEFAULT_LIMITS

    v = 0.7 * DEFAULT_LIMITS.v_sag_max
    speeds = {}
    for name in ("lip", "mujoco"):
        robot = make_backend(name)
        robot.reset(np.zeros(2), 0.0)
        xs = []
        for _ in range(30):
            s = robot.state()
            path = np.array([s.x, s.y]) + np.column_stack([v * 0.4 * np.arange(1, 9), np.zeros(8)])
            robot.begin_step(path, np.array([s.x + 20.0, 0.0]), np.zeros((0, 4)))
            for _ in range(8):
                robot.advance(0.05, np.zeros((0, 4)))
            robot.end_step()
            xs.append(robot.state().x)
        assert not robot.fell
        speeds[name] = (xs[-1] - xs[19]) / (10 * 0.4)  # the last 4 s, steady walking
    assert speeds["lip"] > 0.9 * v
    assert abs(speeds["mujoco"] - speeds["lip"]) < 0.03 * speeds["lip"], speeds


def test_registry_names_the_issue_backends() -> None:
    assert isinstance(make_backend("lip"), rb.RobotStack)
    assert isinstance(make_backend("lip").low, LipLowLevel)
    assert not isinstance(make_backend("lip_direct"), rb.RobotStack)


def test_lip_stack_executes_the_mpc_first_step_exactly() -> None:
    robot = make_backend("lip")
    robot.reset(np.zeros(2), 0.0)
    path = np.column_stack([0.3 * np.arange(1, 9), np.zeros(8)])
    robot.begin_step(path, np.array([6.0, 0.0]), np.zeros((0, 4)))
    res = robot.mpc.solve(LipState(0, 0, 0, 0), path, np.array([6.0, 0.0]), np.zeros((0, 4)))
    for _ in range(8):
        state = robot.advance(0.05, np.zeros((0, 4)))
    robot.end_step()
    expected = advance(LipState(0, 0, 0, 0), res.u_f[0], res.u_dth[0])
    assert state.x == pytest.approx(expected.x, abs=1e-9)
    assert robot.low.state.xdot == pytest.approx(expected.xdot, abs=1e-9)


def test_the_stacks_cbf_covers_everyone_near_not_only_three() -> None:
    """Five people within 3 m (two behind, one at each side, one ahead): the stack's MPC
    gives each a CBF row (k = 3 left two out); the one 3.8 m to the side gets none."""
    robot = make_backend("lip")
    cfg = robot.mpc.config
    assert (cfg.cbf_range, cfg.n_pedestrians) == (rb.CBF_RANGE, rb.CBF_ROWS)
    assert rb.CBF_RANGE >= 3.0
    robot.reset(np.zeros(2), 0.0)
    peds = np.array(
        [[-1.5, 0.3, 1.2, 0.0], [-2.5, -0.5, 1.3, 0.0], [0.5, 2.0, 0.0, -0.5],
         [0.8, -2.2, 0.0, 0.6], [2.5, 0.9, -0.8, 0.0], [0.0, 3.8, 0.0, 0.0]]
    )  # fmt: skip
    path = np.column_stack([0.2 * np.arange(1, 9), np.zeros(8)])
    from robot.mpc import build_problem

    prob = build_problem(robot.low.lip_state(), path, np.array([6.0, 0.0]), peds, cfg)
    assert sorted(prob.ped_index.tolist()) == [0, 1, 2, 3, 4]


def test_lip_stack_walks_forward_within_bounds() -> None:
    robot = make_backend("lip")
    robot.reset(np.zeros(2), 0.0)
    state, infos = walk(robot, 10)
    assert 1.5 < state.x < 6.5 and abs(state.y) < 0.3
    for info in infos:
        assert -0.1 - 1e-6 <= info["v_sag_cmd"] <= 1.0 + 1e-6
        assert abs(info["dth_cmd"]) <= 0.2617 + 1e-6
        assert not info["fell"]


def test_contact_onsets_are_attributed_once() -> None:
    robot = make_backend("lip")
    robot.reset(np.zeros(2), 0.0)
    robot.ids_provider = lambda: np.array([42])
    # a pedestrian standing on the path: the robot walks into it (the CBF keeps it off, so
    # place it on the robot's position after the first step)
    walk(robot, 2)
    here = robot.state()
    ped = np.array([[here.x + 0.5, here.y, 0.0, 0.0]])
    walk(robot, 3, peds=ped)
    events = robot.contacts
    assert len(events) <= 1
    if events:
        assert events[0].ped_id == 42 and events[0].attribution == "robot_hit_person"
    # a person running into a standing robot
    robot2 = make_backend("lip")
    robot2.reset(np.zeros(2), 0.0)
    robot2._detect_contacts(np.zeros(2), np.zeros(2), np.array([[0.5, 0.0, -1.5, 0.0]]),
                            np.array([7]))  # fmt: skip
    robot2._detect_contacts(np.zeros(2), np.zeros(2), np.array([[0.45, 0.0, -1.5, 0.0]]),
                            np.array([7]))  # fmt: skip
    assert [(e.ped_id, e.attribution) for e in robot2.contacts] == [(7, "person_hit_robot")]


def test_mujoco_stack_walks_and_records_states() -> None:
    robot = make_backend("mujoco", qpos_rate=50.0)
    robot.reset(np.zeros(2), 0.0)
    state, infos = walk(robot, 6)
    assert not state.fell and state.x > 0.5
    low = robot.low
    assert len(low.qpos_times) == 1 + 6 * 20  # 50 Hz over 2.4 s, plus the reset frame
    assert np.allclose(np.diff(low.qpos_times), 0.02)
    assert len(low.footsteps) >= 5


def test_mujoco_person_walking_into_digit_is_one_attributed_contact() -> None:
    robot = make_backend("mujoco")
    robot.reset(np.zeros(2), 0.0)
    robot.ids_provider = lambda: np.array([7])
    for k in range(6):
        s = robot.state()
        path = np.array([s.x, s.y]) + np.column_stack([0.1 * np.arange(1, 9), np.zeros(8)])
        robot.begin_step(path, np.array([5.0, 0.0]), np.zeros((0, 4)))
        for j in range(8):
            x = 2.0 - 1.0 * (0.4 * k + 0.05 * (j + 1))  # walks west at 1 m/s through Digit
            robot.advance(0.05, np.array([[x, 0.0, -1.0, 0.0]]))
        robot.end_step()
    events = robot.contacts
    # one event per contact onset, however many substeps it lasts and in however many
    # simulators it shows; a robot knocked back can be walked into again (a second onset)
    assert 1 <= len(events) <= 2
    assert all(e.ped_id == 7 and e.attribution == "person_hit_robot" for e in events)
    assert events[0].source == "both"  # seen by the Pymunk discs and the MuJoCo capsule
    gaps = np.diff([e.time for e in events])
    assert all(g > rb.CONTACT_GAP for g in gaps)
    assert robot.state().x < 0.0  # pushed back: the contact is physical in MuJoCo


def test_an_mpc_exception_makes_a_safe_stop_not_a_crash() -> None:
    robot = make_backend("lip")
    robot.reset(np.zeros(2), 0.0)
    walk(robot, 3)
    v_before = robot.low.state.xdot

    def broken(*args, **kwargs):
        raise TypeError("solver bug")

    robot.mpc.solve = broken
    _, infos = walk(robot, 1)
    assert infos[0]["mpc_status"] == "error" and infos[0]["dth_cmd"] == 0.0
    assert robot.errors == ["TypeError: solver bug"]
    assert abs(robot.low.state.xdot) < abs(v_before)  # decelerating


def test_a_signal_inside_the_mpc_is_not_swallowed_as_an_mpc_error() -> None:
    """A SIGTERM/Ctrl-C whose handler ran inside a numba kernel surfaces as a SystemError
    caused by the handler's exception; the safe-stop net must let the interrupt through."""
    from crowdsim.errors import Terminated

    robot = make_backend("lip")
    robot.reset(np.zeros(2), 0.0)
    walk(robot, 1)

    def interrupted(*args, **kwargs):
        try:
            raise Terminated
        except Terminated as cause:
            raise SystemError("CPUDispatcher returned a result with an exception set") from cause

    robot.mpc.solve = interrupted
    with pytest.raises(Terminated):
        walk(robot, 1)
    assert robot.errors == []


def test_lip_stack_stops_short_of_a_wall_its_path_runs_into() -> None:
    """The planner's path runs through a wall 1 m ahead: the MPC's wall rows stop Digit
    before it (no contact); had it got there, the LIP CoM disc would stop at the surface."""
    from crowdsim.world import Obstacles

    robot = make_backend("lip")
    robot.set_obstacles(Obstacles(segments=np.array([[[1.0, -3.0], [1.0, 3.0]]])))
    robot.reset(np.zeros(2), 0.0)
    xs = []
    for _ in range(12):
        here = np.array([robot.state().x, robot.state().y])
        path = here + np.column_stack([0.3 * np.arange(1, 9), np.zeros(8)])
        robot.begin_step(path, np.array([5.0, 0.0]), np.zeros((0, 4)))
        for _ in range(8):
            xs.append(robot.advance(0.05, np.zeros((0, 4))).x)
        robot.end_step()
    assert 0.2 < max(xs) <= 1.0 - robot.radius - 0.05
    assert robot.contacts == []


def test_lip_com_disc_is_stopped_at_a_wall_and_the_touch_is_a_collision() -> None:
    from crowdsim.world import Obstacles

    robot = make_backend("lip")
    robot.set_obstacles(Obstacles(segments=np.array([[[1.0, -3.0], [1.0, 3.0]]])))
    robot.reset(np.zeros(2), 0.0)
    robot.low.advance(0.05)
    pos, vel = robot._obstacle_step(np.array([0.8, 0.1]), np.array([0.5, 0.0]))
    np.testing.assert_allclose(pos, [1.0 - robot.radius - 0.05, 0.1])
    assert np.allclose(vel, 0.0) and robot.low.state.xdot == 0.0
    hits = [e for e in robot.contacts if e.attribution == "robot_hit_obstacle"]
    assert len(hits) == 1 and hits[0].ped_id == -1 and hits[0].robot_speed == pytest.approx(0.5)


def test_a_wall_touch_after_a_persons_shove_is_not_the_robots_fault() -> None:
    """A person walks into Digit standing 0.1 m off a wall; the touch that follows is
    ``pushed_into_obstacle``; walking into the wall by its own plan stays at fault."""
    from crowdsim.world import Obstacles

    def standing_robot():
        robot = make_backend("lip")
        robot.set_obstacles(Obstacles(segments=np.array([[[1.0, -3.0], [1.0, 3.0]]])))
        robot.reset(np.zeros(2), 0.0)
        robot.ids_provider = lambda: np.array([7])
        robot.begin_step(np.zeros((8, 2)), np.zeros(2), np.zeros((0, 4)))  # stand still
        return robot

    reach = 1.0 - standing_robot().radius - 0.05  # the CoM's x when the disc touches
    robot = standing_robot()
    shove = np.array([[-0.45, 0.0, 1.5, 0.0]])  # a person running into Digit from behind
    robot._detect_contacts(np.zeros(2), np.zeros(2), shove, np.array([7]))
    robot.low.advance(0.05)
    robot._obstacle_step(np.array([reach - 0.01, 0.0]), np.array([0.3, 0.0]))
    assert [e.attribution for e in robot.contacts] == ["person_hit_robot", "pushed_into_obstacle"]
    # the same touch long after the shove: nobody pushed, Digit's own
    robot = standing_robot()
    robot._detect_contacts(np.zeros(2), np.zeros(2), shove, np.array([7]))
    for _ in range(30):  # 1.5 s > PUSH_WINDOW
        robot.low.advance(0.05)
    robot._obstacle_step(np.array([reach - 0.01, 0.0]), np.array([0.3, 0.0]))
    assert robot.contacts[-1].attribution == "robot_hit_obstacle"
    # shoved, but its own plan walks it into the wall: at fault
    robot = standing_robot()
    robot.begin_step(np.column_stack([0.3 * np.arange(1, 9), np.zeros(8)]), np.array([5.0, 0]),
                     np.zeros((0, 4)))  # fmt: skip
    assert robot._planned_velocity()[0] > 0.05
    robot._detect_contacts(np.zeros(2), np.zeros(2), shove, np.array([7]))
    robot.low.advance(0.05)
    robot._obstacle_step(np.array([reach - 0.01, 0.0]), np.array([0.3, 0.0]))
    assert robot.contacts[-1].attribution == "robot_hit_obstacle"


def test_mujoco_pedestrian_keeps_its_slot_while_near() -> None:
    """A pedestrian driven across Digit's neighbourhood keeps one MuJoCo slot (its body is
    driven on, not re-placed); another arriving takes a free slot."""
    low = MujocoLowLevel(n_slots=4)
    low.reset(np.zeros(2), 0.0)
    slots = []
    for k in range(10):
        peds = np.array([[2.0 - 0.05 * k, 1.0, -1.0, 0.0], [2.5, -1.0 + 0.05 * k, 0.0, 1.0]])
        ids = np.array([11, 12]) if k >= 3 else np.array([11, 99])
        low.set_pedestrians(peds if k >= 3 else peds[:1], ids if k >= 3 else ids[:1], 0.25)
        low.advance(0.05)
        slots.append(low.slot_ids.copy())
    assert all(s[0] == 11 for s in slots)
    assert all(s[1] == 12 for s in slots[3:])
    p = low.sim.peds.positions(low.sim.data)[0]
    np.testing.assert_allclose(p, [2.0 - 0.05 * 9 - 0.05, 1.0], atol=5e-3)


def test_lip_stack_walks_the_planned_lateral_drift() -> None:
    """The LIP low level walks the MPC's plan of a step, sideways drift included: each step's
    end is the plan's S_1, whose drift comes from the lateral commands of the two steps
    before (robot/mpc/lateral.py)."""
    robot = make_backend("lip")
    robot.reset(np.zeros(2), 0.0)
    ped = np.array([[2.0, 0.05, -0.5, 0.0]])  # head on: the plan steps aside
    drifted = 0.0
    for _ in range(6):
        s = robot.state()
        path = np.array([s.x, s.y]) + np.column_stack([0.2 * np.arange(1, 9), np.zeros(8)])
        robot.begin_step(path, np.array([6.0, 0.0]), ped)
        planned = robot.last.mpc_states[1]
        for _ in range(8):
            ped[:, :2] += 0.05 * ped[:, 2:]
            state = robot.advance(0.05, ped)
        robot.end_step()
        assert [state.x, state.y] == pytest.approx(planned[:2].tolist(), abs=1e-9)
        drifted = max(drifted, abs(state.y))
    assert drifted > 0.1


@pytest.mark.parametrize("backend", ["lip", "mujoco"])
def test_digit_side_steps_a_pedestrian_head_on_in_a_2_m_corridor(backend) -> None:
    """A 2 m wide walled corridor; a pedestrian walks down it at 1 m/s straight at Digit (0.4 m
    off the centre line, not yielding). Digit steps sideways (lateral commands up to the
    envelope's 0.27 m/s, CoM 0.2-0.3 m off the line) and passes without touching it or a
    wall, on both backends. (The MPC keeps 0.7 m from a wall's CBF points, which leaves the
    CoM a band of +-0.3 m: a pedestrian on the centre line cannot be passed contact-free.)"""
    from crowdsim.world import Obstacles
    from robot.mpc import MpcConfig

    low = rb.LipLowLevel() if backend == "lip" else rb.MujocoLowLevel()
    robot = rb.RobotStack(low, MpcConfig())
    walls = np.array([[[-2.0, -1.0], [14.0, -1.0]], [[-2.0, 1.0], [14.0, 1.0]]])
    robot.set_obstacles(Obstacles(segments=walls))
    robot.reset(np.zeros(2), 0.0)
    ped = np.array([[7.0, 0.4, -1.0, 0.0]])
    closest, lateral, ys, side_error = np.inf, [], [], []
    planned = None
    # the pedestrian passes Digit after about 14 steps (LIP: 16, Digit backs off while it is in
    # the barrier's disc, robot/mpc/slack_replan.py); 4 steps more to walk on
    for _ in range(22):
        here = robot.low.lip_state()  # where the next plan starts: was it the planned S_1?
        if planned is not None:
            side_error.append(float((np.array([here.x, here.y]) - planned[0][:2]) @ planned[1]))
        s = robot.state()
        path = np.column_stack([s.x + 0.24 * np.arange(1, 9), np.zeros(8)])
        robot.begin_step(path, np.array([12.0, 0.0]), ped)
        lateral.append(robot.last.v_lat_cmd)
        th0 = robot.last.mpc_states[0, 2]
        planned = (robot.last.mpc_states[1], np.array([-np.sin(th0), np.cos(th0)]))
        for _ in range(8):
            ped[:, :2] += 0.05 * ped[:, 2:]
            st = robot.advance(0.05, ped)
            closest = min(closest, float(np.hypot(st.x - ped[0, 0], st.y - ped[0, 1])))
            ys.append(st.y)
        robot.end_step()
    assert not robot.fell and robot.contacts == []
    assert closest > robot.radius + robot.ped_radius + rb.CONTACT_SLACK
    assert max(np.abs(lateral)) > 0.2 and min(ys) < -0.2  # it stepped aside (to the right)
    assert robot.state().x > ped[0, 0] + 2.0 and robot.state().x > 1.8  # passed, walking on
    # the MPC's model of the step is what is walked sideways (benchmarks/lateral_tracking.py:
    # MuJoCo 9 mm median, 26 mm p95 over 25 steps)
    side_error = np.abs(side_error)
    tol = 1e-9 if backend == "lip" else 0.02
    assert np.median(side_error) <= tol and np.max(side_error) <= max(tol, 0.05)


def test_a_person_standing_beside_digit_in_place_is_not_walked_into() -> None:
    """Digit steps in place (commanded to stand, its low level walking the steps) beside a
    standing person whose disc its sway (up to 0.4 m/s sideways, alternating each step)
    reaches in about half of each sway (the person in the 2D world only: no MuJoCo slot, so
    that nothing pushes Digit). A person who is there for a moment every 0.3 s (a fresh contact
    onset each time, at every phase of the sway) is never walked into: the sway is not
    Digit moving into anyone (crowdsim.metrics.FAULT_SPEED)."""
    robot = make_backend("mujoco", n_slots=0)
    robot.reset(np.zeros(2), 0.0)
    robot.ids_provider = lambda: np.array([3])
    nobody = np.zeros((0, 4))
    ticks = iter(range(10**6))

    def step(person: np.ndarray | None = None) -> list[np.ndarray]:
        robot.low.command(0.0, 0.0, 0.0, 0.0, 0.0)
        where = []
        for _ in range(8):
            there = person is not None and next(ticks) % 6 == 0
            robot.advance(0.05, person if there else nobody)
            where.append(robot.low.position_velocity()[0])
        robot.end_step()
        return where

    for _ in range(3):
        step()
    sway = np.array(step() + step())  # the pelvis over two steps: a sway to each side
    reach = robot.radius + robot.ped_radius + rb.CONTACT_SLACK
    x = sway[:, 0].mean()
    # the person on the right, where the pelvis is within reach in about half of the sway
    ys = sway[:, 1].min() - reach + np.linspace(0.0, 0.1, 201)
    y = ys[np.argmin([abs(np.median(np.hypot(sway[:, 0] - x, sway[:, 1] - y)) - reach)
                      for y in ys])]  # fmt: skip
    person = np.array([[x, y, 0.0, 0.0]])
    for _ in range(10):
        step(person)
    assert not robot.fell
    assert len(robot.contacts) >= 3, "the sway brings the discs into touch"
    assert all(e.attribution == "person_hit_robot" for e in robot.contacts), robot.contacts


def test_wall_points_skipped_by_the_distance_bound_are_the_ones_computed() -> None:
    """The wall CBF points: what the bound on the nearest wall's distance skips is what the
    sweep finds (none), bit for bit, along a walk near and far from the walls and a box."""
    from crowdsim.world import Obstacles

    box = np.array([[4.0, 4.0], [5.0, 4.0], [5.0, 5.0], [4.0, 5.0]])
    walls = np.array([[[0.0, 0.0], [12.0, 0.0]], [[0.0, 0.0], [0.0, 12.0]]])
    robot = rb.mpc_lip_backend()
    robot.set_obstacles(Obstacles(segments=walls, polygons=(box,)))
    rng = np.random.default_rng(2)
    here, skipped, near = np.array([6.0, 6.0]), 0, 0
    for _ in range(400):
        here = np.clip(here + rng.normal(0.0, 0.4, 2), -1.0, 13.0)
        got = robot._obstacle_points(here)
        bound = robot._walls_far
        robot._walls_far = (0.0, 0.0, -np.inf)  # no bound: the sweep
        want = robot._obstacle_points(here)
        skipped += bound != robot._walls_far
        near += want.shape[0] > 0
        robot._walls_far = bound
        assert got.shape == want.shape and got.tobytes() == want.tobytes()
    assert skipped > 40 and near > 40  # sweeps skipped, and walls within range


def _walk_along_a_wall(backend: str, offset: float, steps: int = 20) -> tuple[float, float]:
    """The stack on a path parallel to a wall ``offset`` m beside it at 0.75 m/s: the CoM's
    mean speed over the last 10 steps and its smallest distance to the wall."""
    from crowdsim.world import Obstacles

    robot = make_backend(backend)
    robot.set_obstacles(Obstacles(segments=np.array([[[-5.0, offset], [40.0, offset]]])))
    robot.reset(np.zeros(2), 0.0)
    xs, nearest = [], np.inf
    for _ in range(steps):
        s = robot.state()
        path = np.column_stack([s.x + 0.3 * np.arange(1, 9), np.zeros(8)])
        robot.begin_step(path, np.array([30.0, 0.0]), np.zeros((0, 4)))
        for _ in range(8):
            s = robot.advance(0.05, np.zeros((0, 4)))
            nearest = min(nearest, offset - s.y)
        robot.end_step()
        xs.append(s.x)
        assert robot.contacts == [] and not robot.fell
    return (xs[-1] - xs[-11]) / (10 * 0.4), nearest


@pytest.mark.parametrize("backend", ["lip", "mujoco"])
def test_digit_walks_its_pace_along_a_wall_beside_it(backend, monkeypatch) -> None:
    """A wall 0.8 m beside the path (the barrier keeps 0.7 m off its points): Digit walks the
    path's 0.75 m/s along it. Points at rest ahead of it close in as it walks, and the
    barrier's decay held it to about a third of that (corridor_sf, docs/scenarios.md session
    13); the wall's points move along it with Digit (crowdsim.wall_motion)."""
    speed, nearest = _walk_along_a_wall(backend, 0.8)
    assert speed > 0.65 and nearest > 0.6
    monkeypatch.setattr(rb, "WALL_POINTS_MOVE", False)
    slow, _ = _walk_along_a_wall(backend, 0.8)
    assert slow < 0.5


def test_wall_points_move_with_digit_along_their_wall_and_stay_on_it() -> None:
    """Each point moves along the segment it lies on with Digit's speed along that segment,
    no faster than keeps it on the segment over the horizon (3.2 s): no wall beyond its end."""
    from crowdsim.wall_motion import along_walls
    from crowdsim.world import Obstacles

    robot = rb.mpc_lip_backend()
    walls = np.array([[[-5.0, 0.8], [1.0, 0.8]], [[1.0, 0.8], [1.0, 5.0]]])  # a corner ahead
    robot.set_obstacles(Obstacles(segments=walls))
    pts = robot._obstacle_points(np.zeros(2))
    horizon = robot.mpc.config.horizon * robot.limits.step_time
    segs = robot._segments

    def moving(v):
        return along_walls(pts, segs, np.array(v), horizon)

    moving_ = moving([0.8, 0.1])
    np.testing.assert_array_equal(moving_[:, :2], pts[:, :2])
    on_wall = np.isclose(pts[:, 1], 0.8) & (pts[:, 0] < 1.0 - 1e-9)
    assert on_wall.sum() == 3
    np.testing.assert_allclose(moving_[on_wall, 3], 0.0)  # along the wall only
    # 0.8 m/s, or what reaches the wall's end at the horizon's
    want = np.minimum(0.8, (1.0 - pts[on_wall, 0]) / horizon)
    np.testing.assert_allclose(moving_[on_wall, 2], want)
    far = moving([-0.3, 0.0])  # walking back: 6 m of wall behind
    np.testing.assert_allclose(far[on_wall, 2], -0.3)
    np.testing.assert_array_equal(moving([0.0, 0.0])[:, 2:], 0.0)
