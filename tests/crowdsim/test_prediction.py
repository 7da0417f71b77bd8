"""Social-force rollouts of the people near Digit, as lines for the MPC's barrier."""

from __future__ import annotations

import numpy as np
import pytest

import crowdsim.robot_backends as rb
from crowdsim.backend import make_backend
from crowdsim.prediction import SocialForcePredictor, fit_velocity

FAR = np.array([50.0, 50.0])  # a robot too far away to matter
STANDS = np.repeat(FAR[None], 8, axis=0)


def test_the_fitted_line_of_a_straight_walk_is_its_velocity() -> None:
    t = 0.4 * np.arange(1, 9)
    start = np.array([[1.0, 2.0], [0.0, 0.0]])
    v = np.array([[0.5, -0.2], [0.0, 0.0]])
    positions = start[:, None] + t[None, :, None] * v[:, None]
    np.testing.assert_allclose(fit_velocity(start, positions, 0.4), v, atol=1e-12)


def test_a_lone_walker_keeps_their_velocity() -> None:
    predictor = SocialForcePredictor(0.4, 8)
    peds = np.array([[0.0, 0.0, 1.2, 0.3]])
    fitted = predictor.fitted(peds, FAR, STANDS)
    np.testing.assert_allclose(fitted, peds, atol=1e-9)


def test_people_walking_at_each_other_turn_aside_and_standing_people_stay() -> None:
    predictor = SocialForcePredictor(0.4, 8)
    peds = np.array([[0.0, 0.1, 1.0, 0.0], [4.0, -0.1, -1.0, 0.0], [2.0, 3.0, 0.0, 0.0]])
    out = predictor.rollout(peds, FAR, STANDS)
    assert out[0, -1, 1] > 0.2 and out[1, -1, 1] < -0.2  # each passes on their own side
    np.testing.assert_allclose(out[2], np.repeat(peds[2:3, :2], 8, axis=0))


def test_a_person_walking_at_digit_is_predicted_to_avoid_it() -> None:
    predictor = SocialForcePredictor(0.4, 8)
    peds = np.array([[3.0, 0.1, -1.0, 0.0]])
    fitted = predictor.fitted(peds, np.zeros(2), np.zeros((8, 2)))
    assert fitted[0, 3] > 0.005  # aside, away from the robot (V0 = 2.1: not far)
    t = np.linspace(0.0, 3.2, 321)[:, None]

    def closest(v: np.ndarray) -> float:
        return float(np.linalg.norm(peds[0, :2] + t * v, axis=1).min())

    assert closest(fitted[0, 2:4]) > closest(peds[0, 2:4]) + 0.03


def test_the_stack_plans_with_social_force_lines() -> None:
    robot = make_backend("lip", prediction="social_force_avoiding")
    assert robot.predictor is not None
    robot.reset(np.zeros(2), 0.0)
    peds = np.array([[3.0, 0.1, -1.0, 0.0]])
    path = np.column_stack([0.3 * np.arange(1, 9), np.zeros(8)])
    robot.begin_step(path, np.array([5.0, 0.0]), peds)
    assert robot.last.status in ("solved", "max_iter", "slack")
    with pytest.raises(ValueError, match="prediction"):
        rb.mpc_lip_backend(prediction="oracle")


def test_a_robot_blind_rollout_ignores_digit() -> None:
    blind = SocialForcePredictor(0.4, 8, robot_repels=False)
    peds = np.array([[3.0, 0.1, -1.0, 0.0]])
    near = blind.fitted(peds, np.zeros(2), np.zeros((8, 2)))
    np.testing.assert_allclose(near, blind.fitted(peds, FAR, STANDS), atol=1e-12)
