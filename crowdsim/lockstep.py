"""One env step of the world and the robots in lock-step (the seed paper's coupling).

At the step start every live robot's backend gets its path (world frame), goal and the
pedestrians now (:meth:`RobotBackend.begin_step`, where the MPC plans); then for each Pymunk
substep every live robot advances dt first and the world substeps with the robots' new
states, so each side sees the other as it is at that substep. Fallen-out robots (episode over
for them) stand still as obstacles. A backend with ``see_robots(robots, ids)`` is also handed
the other robots (their proxies' [x, y, vx, vy, radius] at the step start and every substep).

Example:
    >>> import numpy as np
    >>> from crowdsim.backend import RobotStates, make_backend
    >>> from crowdsim.pedestrians import CrowdState, SocialForce
    >>> from crowdsim.world import World
    >>> world = World(CrowdState.create([[3.0, 2.0]], [[3.0, -2.0]]), SocialForce())
    >>> world.reset(np.random.default_rng(0), robot_positions=np.zeros((1, 2)))
    >>> backend = make_backend("lip_direct")
    >>> states = RobotStates.zeros(1)
    >>> states[0] = backend.reset(np.zeros(2), 0.0, None)
    >>> path = np.column_stack([0.3 * np.arange(1, 9), np.zeros(8)])[None]
    >>> infos = advance(world, [backend], states, np.ones(1, bool), path, np.array([[4.0, 0.0]]))
    >>> bool(states.position[0, 0] > 0.0), world.clock.tick
    (True, 8)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from crowdsim.backend import RobotBackend, RobotStates
from crowdsim.errors import CrowdsimError
from crowdsim.world import World


def advance(
    world: World,
    backends: Sequence[RobotBackend],
    robots: RobotStates,
    alive: np.ndarray,
    paths: np.ndarray,
    goals: np.ndarray,
) -> list[dict[str, Any]]:
    """Advance one env step; ``robots`` is updated in place; returns each robot's
    backend info (empty for robots that are not alive).

    ``paths`` (m, 8, 2) are relative to each robot, ``goals`` (m, 2) in the world frame."""
    world.begin_step()
    peds = world.pedestrians()
    live = [r for r in range(len(backends)) if alive[r]]
    others = _robot_views(world, backends, live)
    for r in live:
        if r in others:
            others[r](world.robot_state)
        backends[r].begin_step(robots.position[r] + paths[r], goals[r], peds)
    dt, substeps = world.clock.dt, world.clock.substeps
    stopped = ~alive if len(live) < len(backends) else None  # robots whose episode is over
    for k in range(substeps):
        nxt = world.robot_state.copy()
        if stopped is not None:
            nxt[stopped, 2:] = 0.0
        for r in live:
            if r in others:
                others[r](world.robot_state)
            state = backends[r].advance(dt, peds)
            row = state.as_array()
            if not np.isfinite(row).all():
                raise CrowdsimError(f"robot backend of robot {r} returned a non-finite state")
            robots.array[r] = row  # (RobotStates.__setitem__'s row, built once)
            nxt[r] = (state.x, state.y, state.vx, state.vy)  # its proxy's [x, y, vx, vy]
        world.substep(nxt)
        if k + 1 < substeps:  # the people the next substep's backends see
            peds = world.pedestrians()
    return [backends[r].end_step() if alive[r] else {} for r in range(len(backends))]


def _robot_views(world: World, backends: Sequence[RobotBackend], live: list[int]) -> dict:
    """Per live robot whose backend has ``see_robots``: a function handing it the other
    robots' [x, y, vx, vy, radius] (their proxies now; robots whose episode is over stand
    where they stopped) and ids."""
    m = len(backends)
    if m < 2:
        return {}
    radius = np.array(
        [float(getattr(b, "radius", world.config.robot_radius)) for b in backends]
    )
    names = [str(getattr(b, "id", f"robot_{r}")) for r, b in enumerate(backends)]
    views = {}
    for r in live:
        see = getattr(backends[r], "see_robots", None)
        if see is None:
            continue
        rest = [j for j in range(m) if j != r]
        ids = [names[j] for j in rest]

        def view(states: np.ndarray, see=see, rest=rest, ids=ids) -> None:
            see(np.column_stack([states[rest], radius[rest]]), ids)

        views[r] = view
    return views
