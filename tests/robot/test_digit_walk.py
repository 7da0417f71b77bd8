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


def test_far_outside_the_envelope_falls() -> None:
    fast = DigitSim(seed=0, n_pedestrian_slots=1)
    _walk(fast, 2.5, 0.0, 8.0, ramp=0.5)
    assert fast.fell
    spin = DigitSim(seed=0, n_pedestrian_slots=1)
    _walk(spin, 0.3, 1.0, 6.0)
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
