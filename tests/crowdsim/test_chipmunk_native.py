"""The native substep writes the bodies' state into their cpBody fields: bitwise what Pymunk's
setters give, and only where the setters' arithmetic is that write."""

from __future__ import annotations

import numpy as np
import pymunk
import pymunk.batch as pb
import pytest

from crowdsim import world as world_module
from crowdsim._chipmunk_native import NativeSpace, body_layout, step_space
from crowdsim.pedestrians import CrowdState
from crowdsim.pedestrians.base import Clock, Drive, PedestrianModel, Surroundings
from crowdsim.world import Obstacles, World


def _space(n: int, moment: float = float("inf")) -> pymunk.Space:
    """A tight row of discs on a wall, with a kinematic body (as a robot's control body)."""
    space = pymunk.Space()
    space.iterations = 10
    for i in range(n):
        body = pymunk.Body(70.0, moment)
        body.position = (0.45 * i, 0.01 * (i % 3))
        space.add(body, pymunk.Circle(body, 0.25))
    robot = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
    robot.position = (2.0, 0.6)
    space.add(robot, pymunk.Circle(robot, 0.3))
    space.add(pymunk.Segment(space.static_body, (-1, -0.3), (10, -0.3), 0.05))
    return space


def test_this_pymunk_takes_the_direct_writes() -> None:
    assert body_layout() is not None
    space = _space(6)
    n = len(space.bodies) + 1  # the static body is iterated too
    assert NativeSpace.create(space, n).direct
    assert not NativeSpace.create(space, n, direct=False).direct


@pytest.mark.parametrize("seed", [0, 1])
def test_direct_writes_step_bitwise_as_the_setters(seed) -> None:
    rng = np.random.default_rng(seed)
    spaces = (_space(12), _space(12))
    n = len(spaces[0].bodies) + 1
    natives = (NativeSpace.create(spaces[0], n), NativeSpace.create(spaces[1], n, direct=False))
    assert natives[0].direct and not natives[1].direct
    start = pb.Buffer()
    pb.get_space_bodies(spaces[0], pb.BodyFields.POSITION | pb.BodyFields.VELOCITY, start)
    got = (np.frombuffer(start.float_buf()).reshape(n, 4).copy(), np.zeros((n, 4)))
    for _ in range(60):
        values = np.concatenate([got[0], 80.0 * rng.standard_normal((n, 2))], 1)
        values[rng.random(n) < 0.2, :2] += 0.01  # some bodies moved by hand (wall fixes)
        values[values == 0.0] = -0.0  # signed zeros go through the setters' arithmetic too
        for native, out in zip(natives, got, strict=True):
            native.set_values[:] = values.ravel()
            step_space(native.addresses, 0.05, out)
        assert got[0].tobytes() == got[1].tobytes()
    arbiters = pb.Buffer()
    pb.get_space_arbiters(spaces[0], pb.ArbiterFields.BODY_A_ID, arbiters)
    assert len(arbiters.int_buf()) > 0  # contacts were solved at the end


def test_bodies_the_write_would_misplace_take_the_setters() -> None:
    rotating = _space(4, moment=10.0)  # finite moment: the angle may change
    assert not NativeSpace.create(rotating, len(rotating.bodies) + 1).direct
    sleeping = _space(4)
    sleeping.sleep_time_threshold = 0.5  # cpBodyActivate's timers matter then
    assert not NativeSpace.create(sleeping, len(sleeping.bodies) + 1).direct
    offset = _space(4)
    next(iter(offset.bodies)).center_of_gravity = (0.1, 0.0)
    assert not NativeSpace.create(offset, len(offset.bodies) + 1).direct
    short = _space(4)
    assert not NativeSpace.create(short, 3).direct  # not the space's body count


class Switching(PedestrianModel):
    """Pushes everyone to the centre; every third substep a changing third of the crowd
    follows a target kinematically (body types switch back and forth, as in mixed scenes)."""

    def drive(self, crowd: CrowdState, surroundings: Surroundings, clock: Clock) -> Drive:
        d = np.array([2.0, 2.0]) - crowd.position
        velocity = 1.5 * d / np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-9)
        kinematic = (np.arange(crowd.n) + clock.tick // 3) % 3 == 0
        target = crowd.position + clock.dt * velocity
        return Drive(velocity, kinematic, target, crowd.active.copy())


_CREATE = NativeSpace.create


def _switching_run(monkeypatch, direct: bool) -> list[bytes]:
    create = _CREATE
    monkeypatch.setattr(world_module.NativeSpace, "create",
                        staticmethod(lambda space, n: create(space, n, direct=direct)))  # fmt: skip
    start = 0.5 + 0.52 * np.stack(np.meshgrid(np.arange(6), np.arange(6)), -1).reshape(-1, 2)
    world = World(CrowdState.create(start, start[::-1]), Switching(), Obstacles.box(0, 0, 4, 4),
                  n_robots=1)  # fmt: skip
    world.reset(np.random.default_rng(0), robot_positions=np.array([[2.0, 3.5]]))
    out = []
    for k in range(60):
        world.substep(np.array([[2.0, 3.5 - 0.01 * k, 0.0, -0.2]]))
        out.append(world.crowd.position.tobytes() + world.crowd.velocity.tobytes())
    assert world._native.direct is direct
    return out


def test_body_type_switches_keep_the_direct_writes_bitwise(monkeypatch) -> None:
    assert _switching_run(monkeypatch, True) == _switching_run(monkeypatch, False)
