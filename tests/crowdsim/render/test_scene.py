"""Scene tree of an episode: every geom drawn, pedestrians per frame, plans, ghost, goal."""

from __future__ import annotations

import numpy as np
import pytest

from crowdsim.recording import PED_KIND_NAMES, EpisodeRecord
from crowdsim.render.mjcf_geoms import RobotModel, pose_matrix, quat_wxyz_to_matrix
from crowdsim.render.scene import ROOT, build_scene

EPS = 1e-3  # a little after a frame time, where the viewer shows that frame


def test_every_robot_geom_has_an_object(episode, toy_visible_geoms):
    scene = build_scene(episode())
    paths = scene.object_paths()
    robot_geoms = {p.rsplit("/", 1)[1] for p in paths if "/digit_0/digit/" in p}
    assert robot_geoms == toy_visible_geoms
    assert len(set(paths)) == len(paths)


def test_pedestrian_count_per_frame_matches_episode(episode):
    rec = episode(duration=6.0, n_peds=6)
    scene = build_scene(rec)
    expected = np.isfinite(rec.ped_positions[..., 0]).sum(axis=1)
    assert expected.min() < expected.max()  # the episode has entries and exits
    for k, t in enumerate(rec.times):
        assert scene.visible_count(f"{ROOT}/peds", t + EPS) == expected[k], k


def test_pedestrian_kind_colour_follows_episode(episode):
    rec = episode(duration=6.0)
    scene = build_scene(rec)
    for k, t in enumerate(rec.times):
        for j, pid in enumerate(rec.ped_ids.tolist()):
            if not np.isfinite(rec.ped_positions[k, j, 0]):
                continue
            name = PED_KIND_NAMES[int(rec.ped_kind[k, j])]
            shown = [
                p.rsplit("/", 1)[1]
                for p in scene.object_paths()
                if p.startswith(f"{ROOT}/peds/p{pid}/") and scene.visible(p, t + EPS)
            ]
            assert shown == [name], (k, pid)


def test_pedestrian_positions_interpolate_between_frames(episode):
    rec = episode()
    scene = build_scene(rec)
    (track,) = [t for t in scene.tracks[f"{ROOT}/peds/p12"] if t.prop == "position"]
    mid = 0.5 * (rec.times[3] + rec.times[4])
    np.testing.assert_allclose(
        track.at(mid)[:2], 0.5 * (rec.ped_positions[3, 2] + rec.ped_positions[4, 2]), atol=1e-9
    )


def _world_geom_pose(scene, body_path, local, t):
    tracks = {tr.prop: tr for tr in scene.tracks[body_path]}
    pos = tracks["position"].at(t)
    x, y, z, w = tracks["quaternion"].at(t)
    body = pose_matrix(pos, np.array([w, x, y, z]) / np.linalg.norm([w, x, y, z]))
    return body @ local


def test_robot_moves_with_mujoco_states(episode):
    import mujoco

    rec = episode()
    track = rec.robots["digit_0"]
    scene = build_scene(rec, robot_fps=None)  # every MuJoCo state kept
    robot = RobotModel.from_xml(rec.model_xml)
    data = mujoco.MjData(robot.model)
    for i in (0, 123, len(track.qpos_times) - 1):
        data.qpos[:] = track.qpos[i]
        mujoco.mj_kinematics(robot.model, data)
        for spec in robot.geoms:
            pose = _world_geom_pose(
                scene, f"{ROOT}/robots/digit_0/digit/{spec.body}", spec.local, track.qpos_times[i]
            )
            np.testing.assert_allclose(pose[:3, 3], data.geom_xpos[spec.geom_id], atol=1e-9)


def test_decimation_keeps_ends(episode):
    rec = episode(mujoco_rate=1000.0)
    scene = build_scene(rec, robot_fps=30.0)
    (pos,) = [
        t for t in scene.tracks[f"{ROOT}/robots/digit_0/digit/pelvis"] if t.prop == "position"
    ]
    assert len(pos.times) <= 30 * rec.times[-1] + 2
    assert pos.times[0] == 0.0 and pos.times[-1] == pytest.approx(rec.times[-1])


def test_plans_ghost_goal_and_footsteps(episode):
    rec = episode()
    track = rec.robots["digit_0"]
    scene = build_scene(rec)
    base = f"{ROOT}/robots/digit_0"
    paths = set(scene.object_paths())
    assert {f"{base}/goal/disc", f"{base}/ghost/body"} <= paths
    assert {f"{base}/path/m{j}" for j in range(8)} | {
        f"{base}/path/s{j}" for j in range(7)
    } <= paths
    k = 5
    (wp,) = [t for t in scene.tracks[f"{base}/path/m3"] if t.prop == "position"]
    np.testing.assert_allclose(wp.at(rec.times[k] + 0.2)[:2], track.planner_path[k, 3])
    # the MPC had no plan at frame 0: its markers are hidden then, shown afterwards
    assert not scene.visible(f"{base}/mpc/m0", rec.times[0] + EPS)
    assert scene.visible(f"{base}/mpc/m0", rec.times[1] + EPS)
    (ghost,) = [t for t in scene.tracks[f"{base}/ghost"] if t.prop == "position"]
    np.testing.assert_allclose(ghost.at(rec.times[k])[:2], track.ground_truth[k])
    # footprints appear at their touchdown time
    t_touch = track.footsteps[2, 0]
    assert not scene.visible(f"{base}/steps/f2", t_touch - 0.05)
    assert scene.visible(f"{base}/steps/f2", t_touch + 0.05)


def test_lip_backend_robot_follows_com(episode):
    rec = episode()
    track = rec.robots["digit_0"]
    track.qpos = track.qpos_times = None
    track.heading[:] = np.linspace(0.0, 1.0, rec.n_frames)
    scene = build_scene(rec)
    tracks = {t.prop: t for t in scene.tracks[f"{ROOT}/robots/digit_0/digit"]}
    k = 4
    np.testing.assert_allclose(tracks["position"].at(rec.times[k])[:2], track.com[k])
    x, y, z, w = tracks["quaternion"].at(rec.times[k])
    rot = quat_wxyz_to_matrix(np.array([w, x, y, z]))
    yaw = np.arctan2(rot[1, 0], rot[0, 0])
    assert yaw == pytest.approx(track.heading[k], abs=1e-9)


def test_robot_without_model_gets_a_marker():
    rec = EpisodeRecord.empty(dt=0.4, n_steps=3, ped_ids=[], robot_ids=["r"])
    rec.robots["r"].com[:] = [[0, 0], [1, 0], [2, 0], [3, 0]]
    rec.robots["r"].heading[:] = 0.0
    scene = build_scene(rec)
    assert f"{ROOT}/robots/r/marker/body" in scene.object_paths()


def test_obstacles_and_grid(episode):
    rec = episode()
    scene = build_scene(rec)
    paths = scene.object_paths()
    assert f"{ROOT}/grid" in paths
    assert sum(p.startswith(f"{ROOT}/obstacles/") for p in paths) == len(rec.obstacles)
