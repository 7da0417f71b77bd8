"""Digit walks on its own: short CI forms (the long forms are marked slow)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from robot.sim import DigitSim


def _walk(sim: DigitSim, v: float, dth: float, duration: float, ramp: float = 0.2) -> None:
    sim.advance(sim.start_delay)
    vc = 0.0
    while sim.time < duration and not sim.fell:
        vc += float(np.clip(v - vc, -ramp, ramp))
        sim.set_command(vc, dth)
        sim.advance(0.4)


def test_walks_forward_and_keeps_the_gait() -> None:
    sim = DigitSim(seed=0, n_pedestrian_slots=1)
    sim.reset(1.0, -2.0, 0.5)
    _walk(sim, 0.6, 0.0, 6.0)
    assert not sim.fell, sim.fall_reason
    steps = sim.footsteps
    assert len(steps) >= 10
    sides = [s.side for s in steps]
    assert all(a != b for a, b in zip(sides, sides[1:], strict=False))  # alternating feet
    # Steady state: step length v T along the heading, width 0.4 m across it.
    h = np.array([math.cos(0.5), math.sin(0.5)])
    n = np.array([-math.sin(0.5), math.cos(0.5)])
    xy = np.array([[s.x, s.y] for s in steps[-6:]]) - (1.0, -2.0)
    along = np.diff(xy @ h)
    across = np.abs(np.diff(xy @ n))
    assert np.mean(along) == pytest.approx(0.6 * 0.4, abs=0.04)
    assert np.mean(across) == pytest.approx(0.4, abs=0.06)
    assert abs(math.remainder(sim.heading() - 0.5, 2 * math.pi)) < 0.05
    assert sim.pelvis_position()[2] > 0.9


def test_fast_walking_keeps_joint_speeds_and_pelvis_yaw() -> None:
    """At 1.0 m/s: every joint below its published peak speed, pelvis yaw <= 5 deg p-p."""
    from robot.trials import ramp_commands, run_trial

    r = run_trial(ramp_commands(1.0, 0.0, 0.0, 14), seed=0, heading=0.0)
    assert not r.fell, r.fall_reason
    assert r.max_joint_speed_ratio < 1.0, r.joint_speed_ratio
    assert r.pelvis_yaw_pp <= math.radians(5.0)


@pytest.mark.parametrize("cost", [None, 0.1])
def test_the_stance_foot_yaw_moment_costs_enough_to_walk_changing_commands_at_1_3(
    cost: float | None,
) -> None:
    """The falls above 1.15 m/s: the swing leg's yaw reaction held the stance foot at its
    yaw-friction limit, and the re-solve with that moment pinned gave up pelvis height until
    the stance foot lifted off. With the foot's yaw moment costed (WalkerParams.
    stance_yaw_moment_cost) the arms and torso carry it first: the changing-command trial
    that fell (1.3 m/s, dth +-0.065, v_lat +-0.075 flipped at 0.03 per step, seed 2) holds,
    with the moment pinned in few ticks; with the default (None: 1e-3) it falls."""
    from dataclasses import replace

    from robot.envelope import trial_commands
    from robot.gait import WalkerParams
    from robot.trials import run_trial

    params = replace(WalkerParams(), stance_yaw_moment_cost=cost)
    sim = DigitSim(seed=2, n_pedestrian_slots=1, params=params)
    commands = trial_commands(1.3, 0.065, 0.075, "flipped", 6.0, (0.03, 0.03), seed=2)
    r = run_trial(commands, seed=2, sim=sim)
    limited = sim.controller.foot_yaw_limited_ticks / sim.controller.single_support_ticks
    if cost is None:
        assert r.fell
        return
    assert not r.fell, r.fall_reason
    assert limited < 0.15
    assert r.max_joint_speed_ratio < 1.0, r.joint_speed_ratio


@pytest.mark.parametrize("height_weight", [1.0, 10.0])
def test_the_pelvis_height_is_held_first_where_the_foot_cannot_hold_the_yaw(
    height_weight: float,
) -> None:
    """Changing validation seed 2019 of docs/digit_envelope_next.json's region (cost 0.1):
    at 1.3 m/s, then slowing while the turn grows, the turn asks the stance foot for more yaw
    moment than friction gives. With the pelvis height task weighted as the others (1), the
    solve trades pelvis height for that moment: the pelvis rises above 1.05 m, the foot
    unloads and it falls at 11.2-11.6 s; weighted 10 (WalkerParams.height_weight) the height holds
    and it walks on."""
    import json
    from dataclasses import replace
    from pathlib import Path

    from robot.changing_commands import changing_commands
    from robot.envelope import BASELINE_SPEED, BASELINE_STEPS
    from robot.gait import WalkerParams
    from robot.limits import LocomotionLimits
    from robot.trials import run_trial

    saved = json.loads((Path(__file__).parents[2] / "docs/digit_envelope_next.json").read_text())
    region = LocomotionLimits.from_dict(saved["limits"])
    commands = changing_commands(region, np.random.default_rng(2019), 24)
    commands = np.vstack([np.tile([BASELINE_SPEED, 0.0, 0.0], (BASELINE_STEPS, 1)), commands])
    # the mechanism of the controller without the joint-speed bound (with it, on by default,
    # height 1 falls too, at 10.96 s, by torso tilt before the pelvis has risen)
    params = replace(WalkerParams(), stance_yaw_moment_cost=0.1, height_weight=height_weight,
                     joint_speed_margin=None)  # fmt: skip
    sim = DigitSim(seed=2019, n_pedestrian_slots=1, params=params)
    z = []  # pelvis height at the step ends
    pelvis = sim.map.pelvis
    r = run_trial(commands, seed=2019, sim=sim,
                  progress=lambda _k: z.append(float(sim.data.xpos[pelvis][2])))  # fmt: skip
    if height_weight == 1.0:
        # 11.2 s on session 12's machine, 11.55 s on an AMD EPYC one (the rollout's last bits
        # are the platform's): the window only places the fall in the slowing turn
        assert r.fell and 10.5 < r.fall_time < 12.5 and max(z) > 1.05
        return
    assert not r.fell, r.fall_reason
    assert max(z) < 1.03


def test_far_outside_the_envelope_falls() -> None:
    fast = DigitSim(seed=0, n_pedestrian_slots=1)
    _walk(fast, 2.5, 0.0, 8.0, ramp=0.5)
    assert fast.fell
    spin = DigitSim(seed=0, n_pedestrian_slots=1)
    _walk(spin, 0.3, 1.0, 10.0)
    assert spin.fell


def test_same_seed_same_run() -> None:
    runs = []
    for _ in range(2):
        sim = DigitSim(seed=3, n_pedestrian_slots=2)
        _walk(sim, 0.4, 0.1, 2.4)
        runs.append(sim.qpos)
    assert np.array_equal(runs[0], runs[1])


def test_pedestrian_capsule_pushes_the_robot() -> None:
    sim = DigitSim(seed=0, n_pedestrian_slots=4)
    sim.advance(0.2)
    assert sim.pedestrian_contacts() == []
    # Slot 0 overlaps the torso's front: a physical contact, attributed to slot 0.
    sim.set_pedestrians([[0.35, 0.0]], [[-1.0, 0.0]], radius=0.3)
    sim.advance(0.002)
    contacts = sim.pedestrian_contacts()
    assert contacts and {c.slot for c in contacts} == {0}
    assert max(c.normal_force for c in contacts) > 1.0
    sim.set_pedestrians(np.zeros((0, 2)), np.zeros((0, 2)))
    sim.advance(0.002)
    assert sim.pedestrian_contacts() == []


def measured_envelope():  # noqa: ANN201 - LocomotionLimits
    """The envelope measured in docs/digit_envelope.json (robot.limits.MEASURED once written)."""
    from robot.limits import MEASURED, PUBLISHED

    if MEASURED is not None:
        return MEASURED
    # the safe box (v_sag -0.36..0.675, dth 0.27, v_lat 0.27) capped at the published bounds
    return PUBLISHED.with_updates(v_sag_max=0.675, v_lat_max=0.27)


def test_measured_envelope_matches_the_stored_trials() -> None:
    import json
    from pathlib import Path

    from robot.envelope import EnvelopeGrid, consistency_problems, safe_box, safe_limits
    from robot.limits import MEASURED

    # the box measured on the model before its arms and motor curves (docs/digit_envelope_box.json)
    saved = json.loads((Path(__file__).parents[2] / "docs" / "digit_envelope_box.json").read_text())
    grid = EnvelopeGrid(**{k: tuple(v) if isinstance(v, list) else v
                           for k, v in saved["grid"].items()})  # fmt: skip
    box = safe_box(saved["rows"], grid)
    assert (box.v_sag_min, box.v_sag_max, box.v_lat_max, box.dth_max) == (-0.36, 0.675, 0.27, 0.27)
    lim = safe_limits(saved["rows"], grid)
    ref = measured_envelope()
    assert (lim.v_sag_min, lim.v_sag_max, lim.v_lat_max, lim.dth_max) == (
        ref.v_sag_min,
        ref.v_sag_max,
        ref.v_lat_max,
        ref.dth_max,
    )
    assert consistency_problems(lim) == []
    if MEASURED is not None:  # written by `crowdsim envelope --from-json <that file> --write`
        assert MEASURED == lim


def test_measured_region_matches_the_stored_trials() -> None:
    """docs/digit_envelope.json (crowdsim envelope --validate 20) is robot.limits.REGION: the
    held and stepped trials' region with the changing trials' bounds on the change per step
    (and its top speed cut where every changing trial fell), its turn bound at the slow speeds
    scaled by the speeding-up trials (robot/envelope_ramps.py); it holds two of the issue's goal
    commands and the measured box, 1.3 m/s straight only for held and stepped commands, and no
    validation trial fell (region edge; commands changing every step)."""
    import json
    from pathlib import Path

    from robot.envelope import EnvelopeGrid, consistency_problems, safe_region
    from robot.envelope_changes import with_change_bounds
    from robot.envelope_ramps import ramp_cells, ramp_scales, with_ramp_bounds
    from robot.limits import MEASURED, REGION

    saved = json.loads((Path(__file__).parents[2] / "docs" / "digit_envelope.json").read_text())
    grid = EnvelopeGrid(**{k: tuple(v) if isinstance(v, list) else v
                           for k, v in saved["grid"].items()})  # fmt: skip
    held = safe_region(saved["rows"], grid)
    changing = with_change_bounds(held, saved["changes"], grid)
    assert len(saved["ramps"]) >= len(ramp_cells(changing))  # every ramp of that region ran
    region = with_ramp_bounds(changing, saved["ramps"])
    assert region == REGION and consistency_problems(region) == []
    assert 0.0 < min(ramp_scales(saved["ramps"]).values()) < 1.0 == max(
        ramp_scales(saved["ramps"]).values()
    )
    assert held.contains(1.3, 0.0, 0.0) and not region.contains(1.3, 0.0, 0.0)
    for v, dth, v_lat in ((1.0, 0.2617, 0.0), (0.6, 0.0, 0.3)):
        assert region.contains(v, dth, v_lat)
    for v in np.linspace(MEASURED.v_sag_min, MEASURED.v_sag_max, 50):
        assert region.contains(v, MEASURED.dth_max, MEASURED.v_lat_max)
    for key, first in (("validation", 1000), ("validation_changing", 2000)):
        trials = saved[key]
        assert len(trials) >= 20 and not any(t["fell"] for t in trials)
        assert min(t["seed"] for t in trials) >= first  # seeds never used for measuring


def test_the_yaw_moment_costed_region_reaches_1_3_m_s() -> None:
    """docs/digit_envelope_next.json (crowdsim envelope --seeds 2 --validate 20, with the
    stance foot's yaw moment costed 0.1, WalkerParams.stance_yaw_moment_cost; not
    robot.limits.REGION): the region derived from its trials, with every speed's corner shrunk
    where all changing trials fell (and the smaller corner's trials in the file), holds the
    issue's three commands, 1.3 m/s straight among them; no trial at its edge fell, two of 20
    sequences of commands changing every step did."""
    import json
    from pathlib import Path

    from robot.envelope import EnvelopeGrid, consistency_problems, safe_region
    from robot.envelope_changes import change_cells, shrink_corners, with_change_bounds
    from robot.envelope_ramps import ramp_cells, with_ramp_bounds
    from robot.limits import REGION

    path = Path(__file__).parents[2] / "docs" / "digit_envelope_next.json"
    saved = json.loads(path.read_text())
    grid = EnvelopeGrid(**{k: tuple(v) if isinstance(v, list) else v
                           for k, v in saved["grid"].items()})  # fmt: skip
    held = safe_region(saved["rows"], grid)
    corners = shrink_corners(held, saved["changes"], saved["rows"], grid)
    assert corners != held  # 1.3 and 1.45 m/s kept smaller corners
    assert change_cells(corners, grid, saved["changes"]) == []  # every corner's trials ran
    changing = with_change_bounds(corners, saved["changes"], grid)
    assert len(saved["ramps"]) >= len(ramp_cells(changing))
    region = with_ramp_bounds(changing, saved["ramps"])
    assert json.loads(json.dumps(region.as_dict())) == saved["limits"]
    assert consistency_problems(region) == []
    for v, dth, v_lat in ((1.3, 0.0, 0.0), (1.0, 0.2617, 0.0), (0.6, 0.0, 0.3)):
        assert region.contains(v, dth, v_lat)
    assert region.v_sag_max > REGION.v_sag_max
    for key, first in (("validation", 1000), ("validation_changing", 2000)):
        assert len(saved[key]) >= 20 and min(t["seed"] for t in saved[key]) >= first
    assert not any(t["fell"] for t in saved["validation"])
    # why it is not REGION yet: two changing sequences fell (docs/digit.md)
    assert [t["seed"] for t in saved["validation_changing"] if t["fell"]] == [2003, 2019]


def _random_run(seed: int, seconds: float):  # noqa: ANN202 - TrialResult
    from robot.limits import REGION
    from robot.trials import random_commands, run_trial

    n = int(round(seconds / 0.4))
    return run_trial(random_commands(np.random.default_rng(seed), n, REGION), seed=seed)


def test_random_commands_inside_the_envelope_short() -> None:
    r = _random_run(11, 8.0)
    assert not r.fell, r.fall_reason
    assert r.duration == pytest.approx(8.0)
    assert r.speed_error <= 0.1


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(10))
def test_random_commands_inside_the_envelope_60s(seed: int) -> None:
    r = _random_run(seed, 60.0)
    assert not r.fell, r.fall_reason
    assert r.speed_error <= 0.1


def test_turns_180_degrees_while_walking() -> None:
    from robot.trials import ramp_commands, run_trial

    dth = 0.25
    r = run_trial(ramp_commands(0.4, dth, 0.0, 14), seed=2)
    assert not r.fell, r.fall_reason
    assert r.total_turn >= math.pi
    assert r.total_turn == pytest.approx(14 * dth, abs=0.1)
    assert r.heading_error < 0.1  # mean |pelvis yaw - commanded heading| at step ends
    # It walked while turning: the CoM went round a curve, not on the spot.
    com = np.asarray(r.com_xy)
    assert np.linalg.norm(com[-1] - com[0]) > 0.8


def _push_run(side: float, at: float, newtons: float = 150.0):  # noqa: ANN202
    from robot.trials import ramp_commands, run_trial

    h = float(np.random.default_rng(0).uniform(-math.pi, math.pi))  # run_trial's heading
    force = (-side * newtons * math.sin(h), side * newtons * math.cos(h), 0.0)
    return h, run_trial(ramp_commands(0.5, 0.0, 0.0, 15), seed=0, push=(at, force, 0.1))


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_lateral_push_is_recovered(side: float) -> None:
    """A 150 N push for 0.1 s (15 N s) sideways at the pelvis while walking at 0.5 m/s."""
    h, r = _push_run(side, 3.0)
    assert not r.fell, r.fall_reason
    assert r.step_speed[-1] == pytest.approx(0.5, abs=0.1)
    assert abs(math.remainder(r.yaw[-1] - h, 2 * math.pi)) < 0.1


@pytest.mark.slow
@pytest.mark.parametrize("side", [1.0, -1.0])
@pytest.mark.parametrize("at", [2.8, 2.9, 3.0, 3.1, 3.2, 3.3, 3.4, 3.5])
def test_lateral_push_is_recovered_at_every_phase(side: float, at: float) -> None:
    _, r = _push_run(side, at)
    assert not r.fell, r.fall_reason


def test_numba_and_numpy_controllers_agree() -> None:
    qpos = []
    for backend in ("numpy", "numba"):
        sim = DigitSim(seed=0, n_pedestrian_slots=1, backend=backend)
        sim.set_command(0.4, 0.1, 0.05)
        sim.advance(sim.start_delay + 0.8)
        qpos.append(sim.qpos)
    np.testing.assert_allclose(qpos[0], qpos[1], atol=1e-8)


def test_external_mjcf_through_joint_name_mapping(tmp_path) -> None:  # noqa: ANN001
    from robot.robot_map import LEG_JOINTS, SIDES, JointNames
    from robot.sim import default_model_path

    text = default_model_path().read_text()
    mapping = {}
    for side in SIDES:
        for j in LEG_JOINTS:
            role = f"{side}_{j}"
            new = f"{j}_joint_{side[0]}"
            text = text.replace(f'name="{role}"', f'name="{new}"')
            text = text.replace(f'joint="{role}"', f'joint="{new}"')
            mapping[role] = new
    text = text.replace('name="pelvis"', 'name="base"')
    path = tmp_path / "other_digit.xml"
    path.write_text(text)
    names = JointNames(joints=mapping, pelvis_body="base")
    sim = DigitSim(model_path=path, names=names, n_pedestrian_slots=1)
    sim.set_command(0.3, 0.0)
    sim.advance(sim.start_delay + 2.0)
    assert not sim.fell, sim.fall_reason
    assert len(sim.footsteps) >= 4
    with pytest.raises(ValueError, match="model has no body named .pelvis."):
        DigitSim(model_path=path, n_pedestrian_slots=1)
