"""The world's compiled fast path gives bitwise the trajectories of the general path, and the
native Chipmunk calls give bitwise Pymunk's batch API results."""

from __future__ import annotations

import numpy as np
import pymunk
import pymunk.batch as pb
import pytest

from crowdsim import _world_step
from crowdsim._chipmunk_native import NativeSpace, step_space
from crowdsim.pedestrians import CrowdState, Orca, SocialForce
from crowdsim.pedestrians.base import Clock, Drive, PedestrianModel, Surroundings
from crowdsim.world import Obstacles, World, WorldConfig


class ThroughDrive(PedestrianModel):
    """The same model seen only through ``drive`` (no fast hook): the general path."""

    def __init__(self, inner: PedestrianModel) -> None:
        self.inner = inner

    def reset(self, crowd: CrowdState, rng: np.random.Generator) -> None:
        self.inner.reset(crowd, rng)

    def drive(self, crowd: CrowdState, surroundings: Surroundings, clock: Clock) -> Drive:
        return self.inner.drive(crowd, surroundings, clock)


def _crowd(n: int, seed: int) -> CrowdState:
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n)))
    grid = np.stack(np.meshgrid(np.arange(side), np.arange(side)), -1).reshape(-1, 2)[:n]
    start = 1.0 + 0.52 * grid + rng.uniform(-0.05, 0.05, (n, 2))
    goal = rng.uniform(1.0, 1.0 + 0.52 * side, (n, 2))
    return CrowdState.create(start, goal, speed=rng.uniform(1.0, 1.6, n))


def _trajectory(
    model: PedestrianModel, n: int, seed: int, controlled: bool, polygon: bool = False
) -> list[np.ndarray]:
    side = 2.0 + 0.52 * int(np.ceil(np.sqrt(n)))
    obstacles = Obstacles.box(0, 0, side, side)
    if polygon:  # the robot walks past it (robot-wall contacts through Obstacles.clearance)
        box = np.array([[1.2, 0.6], [2.2, 0.6], [2.2, 1.1], [1.2, 1.1]]) + [side / 2 - 1.7, 0.0]
        obstacles = Obstacles(segments=obstacles.segments, polygons=(box,))
    world = World(
        _crowd(n, seed), model, obstacles, n_robots=1, config=WorldConfig(leave_at_goal=True),
    )  # fmt: skip
    world.reset(np.random.default_rng(seed), robot_positions=np.array([[side / 2, -0.0]]))
    out = []
    for step in range(12):
        world.begin_step()
        if controlled:
            world.command(np.array([0, 3]), np.array([[0.5, 0.2], [-0.3, 0.4]]))
        for k in range(world.clock.substeps):
            t = (step * world.clock.substeps + k + 1) * world.clock.dt
            robot = np.array([[side / 2 + 0.3 * np.sin(t), 0.8 * t, 0.3 * np.cos(t), 0.8]])
            world.substep(robot)
            crowd = world.crowd
            out += [crowd.position.copy(), crowd.velocity.copy(), crowd.active.copy()]
        c = world.contacts
        out += [np.array(sorted(c.ped_ped)), np.array(sorted(c.ped_wall))]
        out += [np.array(sorted(c.robot_ped)), c.min_clearance.copy()]
        out += [np.array(sorted(c.robot_wall), np.int64)]
        out += [np.array([c.wall_corrections, world.nan_events, world.clock.tick])]
    return out


@pytest.mark.parametrize("make", [SocialForce, Orca])
@pytest.mark.parametrize(("controlled", "polygon"), [(False, False), (True, False), (True, True)])
def test_fast_path_equals_the_general_path_bitwise(make, controlled, polygon) -> None:
    fast = _trajectory(make(), 30, 4, controlled, polygon)
    general = _trajectory(ThroughDrive(make()), 30, 4, controlled, polygon)
    assert len(fast) == len(general)
    for a, b in zip(fast, general, strict=True):
        assert a.tobytes() == b.tobytes()
    block = 3 * WorldConfig().substeps + 6  # per env step: states, then the contact record
    assert sum(fast[i].size for i in range(3 * WorldConfig().substeps, len(fast), block)) > 0
    if polygon:  # the robot crossed the box: its wall contacts were compared too
        assert sum(fast[i].size for i in range(block - 1, len(fast), block)) > 0


def test_fast_path_is_taken_for_reactive_models_only() -> None:
    crowd = _crowd(4, 0)
    for model, fast in ((SocialForce(), True), (Orca(), True), (ThroughDrive(Orca()), False)):
        world = World(crowd, model, Obstacles.box(0, 0, 5, 5), n_robots=0)
        world.reset(np.random.default_rng(0))
        assert world._reactive is fast
        assert (world._fused is not None) is fast  # one compiled call per substep


def test_kernel_table_refuses_arrays_the_kernels_would_misread() -> None:
    world = World(_crowd(4, 0), SocialForce(), Obstacles.box(0, 0, 5, 5), n_robots=1)
    world.reset(np.random.default_rng(0), robot_positions=np.array([[2.5, 2.5]]))
    world.substep(np.array([[2.5, 2.5, 0.0, 0.0]]))
    arrays = dict(zip([s[0] for s in _world_step.TABLE_SLOTS], world._table.arrays, strict=True))
    _world_step.KernelTable(arrays)  # the world's own arrays pass
    for name, bad in (("got", world._got.astype(np.float32)), ("before", world._before.T),
                      ("walls", world._walls[:, None])):  # fmt: skip
        with pytest.raises(TypeError, match=name):
            _world_step.KernelTable({**arrays, name: bad})


def _space(n: int) -> pymunk.Space:
    space = pymunk.Space()
    space.iterations = 10
    for i in range(n):  # a tight row: every neighbour pair in contact
        body = pymunk.Body(70.0, float("inf"))
        body.position = (0.45 * i, 0.01 * (i % 3))
        space.add(body, pymunk.Circle(body, 0.25))
    space.add(pymunk.Segment(space.static_body, (-1, -0.3), (10, -0.3), 0.05))
    return space


def test_native_step_is_pymunk_batch_step_bitwise() -> None:
    batch, native_space = _space(12), _space(12)
    fields = pb.BodyFields.POSITION | pb.BodyFields.VELOCITY
    rows = pb.Buffer()
    pb.get_space_bodies(batch, fields, rows)
    n = len(np.frombuffer(rows.float_buf())) // 4  # bodies Pymunk iterates
    native = NativeSpace.create(native_space, n)
    got = np.zeros((n, 4))
    for k in range(40):
        buf = pb.Buffer()
        pb.get_space_bodies(batch, fields, buf)
        now = np.frombuffer(buf.float_buf()).reshape(-1, 4)
        values = np.concatenate([now, 50.0 * np.sin(np.arange(2 * n) + k).reshape(n, 2)], 1)
        set_buf = pb.Buffer()
        set_buf.set_float_buf(values.ravel().copy())
        pb.set_space_bodies(batch, fields | pb.BodyFields.FORCE, set_buf)
        batch.step(0.05)
        native.set_values[:] = values.ravel()
        step_space(native.addresses, 0.05, got)
        out = pb.Buffer()
        pb.get_space_bodies(batch, fields, out)
        assert np.frombuffer(out.float_buf()).tobytes() == got.tobytes()


def test_a_world_crowd_is_written_in_place_only() -> None:
    """The fused kernels read the world crowd's arrays by address: replacing one raises."""
    world = World(_crowd(4, 0), SocialForce(), Obstacles.box(0, 0, 5, 5), n_robots=0)
    world.reset(np.random.default_rng(0))
    with pytest.raises(AttributeError, match="position"):
        world.crowd.position = np.zeros((4, 2))
    assert type(world.crowd.copy()) is CrowdState  # copies are plain crowds again
