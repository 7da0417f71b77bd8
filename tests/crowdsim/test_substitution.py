"""Substitution removes exactly one pedestrian and keeps its ground truth."""

from __future__ import annotations

import numpy as np
import pytest

import crowdsim
from crowdsim.data.reader import read_tracks
from crowdsim.errors import UserError
from crowdsim.substitution import choose_pedestrian, substitute


@pytest.fixture(scope="module")
def zara1(data_dir):
    return read_tracks(data_dir / "all_data" / "crowds_zara01.txt")


def test_removes_exactly_one_and_exposes_its_ground_truth(zara1) -> None:
    pid = int(zara1.ids[10])
    sub = substitute(zara1, pid)
    assert sub.ped_id == pid
    assert sub.remaining.ids.size == zara1.ids.size - 1
    assert set(zara1.ids.tolist()) - set(sub.remaining.ids.tolist()) == {pid}
    frames, positions = zara1.track(pid)
    np.testing.assert_array_equal(sub.ground_truth_frames, frames)
    np.testing.assert_array_equal(sub.ground_truth, positions)
    assert (
        sub.start.tolist() == positions[0].tolist() and sub.goal.tolist() == positions[-1].tolist()
    )
    assert sub.start_frame == frames[0]


def test_automatic_choice_is_deterministic_and_walks(zara1) -> None:
    a, b = choose_pedestrian(zara1), choose_pedestrian(zara1)
    assert a == b
    sub = substitute(zara1, "auto")
    assert sub.ped_id == a and np.linalg.norm(sub.goal - sub.start) > 5.0


def test_env_hands_the_pedestrian_to_the_robot(data_dir) -> None:
    env = crowdsim.parallel_env(scene="zara1", data_dir=str(data_dir), backend="lip_direct")
    env.reset(seed=0)
    sub = env.substitution
    assert sub.ped_id not in env.world.crowd.ids.tolist()
    np.testing.assert_array_equal(env.robot_states[0, :2], sub.start)
    np.testing.assert_array_equal(env.robot_goals[0], sub.goal)
    _, _, _, _, infos = env.step({"digit_0": np.zeros((8, 2), np.float32)})
    info = infos["digit_0"]
    expected = np.linalg.norm(env.robot_states[0, :2] - sub.ground_truth[1])
    assert info["substituted_id"] == sub.ped_id
    assert info["displacement_error"] == pytest.approx(expected)
    assert info["ade"] == pytest.approx(expected)


def test_unknown_id_is_a_user_error(zara1) -> None:
    with pytest.raises(UserError, match="no pedestrian with id 99999"):
        substitute(zara1, 99999)
