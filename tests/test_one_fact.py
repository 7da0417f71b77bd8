"""One fact, one place (issue 18): the bodies' radii and the step time that several layers
use come from robot.limits, so each layer's default is the same number."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from crowdsim.env_config import EnvConfig
from crowdsim.pedestrians.base import CrowdState
from crowdsim.robot_backends import WALL_RADIUS, mpc_lip_backend
from crowdsim.scenario import Crowd
from crowdsim.world import WorldConfig
from robot.limits import DEFAULT_LIMITS, PEDESTRIAN_RADIUS, ROBOT_RADIUS
from robot.lip import wrap_angle
from robot.mpc import MpcConfig


def test_the_robot_disc_is_one_number() -> None:
    assert MpcConfig().robot_radius == ROBOT_RADIUS
    assert WorldConfig().robot_radius == ROBOT_RADIUS
    assert EnvConfig().robot_radius == ROBOT_RADIUS
    assert mpc_lip_backend().radius == ROBOT_RADIUS


def test_the_pedestrian_disc_is_one_number() -> None:
    assert MpcConfig().pedestrian_radius == PEDESTRIAN_RADIUS
    assert Crowd().radius == PEDESTRIAN_RADIUS
    crowd = CrowdState.create(np.zeros((2, 2)), np.ones((2, 2)))
    assert np.all(crowd.radius == PEDESTRIAN_RADIUS)
    assert mpc_lip_backend().ped_radius == PEDESTRIAN_RADIUS
    # the MPC's default CBF disc is the two bodies touching
    assert MpcConfig().radius == ROBOT_RADIUS + PEDESTRIAN_RADIUS


def test_the_step_time_and_wall_are_one_number() -> None:
    assert WorldConfig().step_time == EnvConfig().step_time == DEFAULT_LIMITS.step_time
    assert WALL_RADIUS == WorldConfig().wall_radius


def test_the_alip_walker_proximity_sampling_and_dataset_frame_are_the_step_time() -> None:
    import inspect

    from crowdsim.data import FRAME_DT
    from crowdsim.proximity import ProximityMetrics
    from robot.alip import AlipParams
    from robot.gait import WalkerParams  # the MuJoCo walker's gait

    assert AlipParams(mass=1.0, height=1.0).step_time == DEFAULT_LIMITS.step_time
    assert WalkerParams().step_time == DEFAULT_LIMITS.step_time
    assert WalkerParams().step_width == DEFAULT_LIMITS.step_width
    dt = inspect.signature(ProximityMetrics).parameters["dt"].default
    assert dt == DEFAULT_LIMITS.step_time == FRAME_DT  # the dataset's frames by design


def test_one_angle_wrap() -> None:
    """robot.lip.wrap_angle is the one wrap into (-pi, pi] of floats and arrays: no other
    module wraps with math.remainder (which gives -pi for -pi) or its own atan2(sin, cos)."""
    assert wrap_angle(-math.pi) == wrap_angle(math.pi) == math.pi
    assert wrap_angle(np.array([-np.pi, 0.5])).tolist() == [np.pi, 0.5]
    root = Path(__file__).resolve().parents[1]
    own = re.compile(r"math\.remainder\(|arctan2\(np\.sin\(|atan2\(math\.sin\(")
    hits = [
        f"{py.relative_to(root)}:{n}"
        for package in ("robot", "crowdsim", "planners")
        for py in sorted((root / package).rglob("*.py"))
        if py != root / "robot" / "lip.py"
        for n, line in enumerate(py.read_text().splitlines(), 1)
        if own.search(line)
    ]
    assert hits == []
