"""The env's observation history: who was where over the last 3.2 s, robots included.

One :class:`~crowdsim.data.history.History` row per pedestrian of the world, then one per
robot. At reset it holds a dataset scene's recorded past (the 7 frames before the replay's
start), the robots standing at their starts (or walking their substituted pedestrian's
observed past); each step pushes the new positions. The env's observations are read from it
with :func:`~crowdsim.data.windows.gather_neighbours`, as the planner's training windows.

Example:
    >>> import numpy as np
    >>> from crowdsim.env_config import EnvConfig
    >>> from crowdsim.env_scene import build_scene
    >>> env_scene = build_scene(EnvConfig(n_pedestrians=2), np.random.default_rng(0))
    >>> robot_xy = env_scene.robot_start
    >>> history = start_history(env_scene.scene, env_scene.world, robot_xy)
    >>> bool(np.allclose(history.now(2), robot_xy[0]))
    True
"""

from __future__ import annotations

import numpy as np

from crowdsim.data.history import History
from crowdsim.data.windows import PAST_LEN
from crowdsim.scene import Scene
from crowdsim.world import World


def start_history(scene: Scene, world: World, robot_xy: np.ndarray) -> History:
    """The history at reset: the recording's past (dataset scenes), everyone now, the robots
    at their starts for the whole past or along their substituted pedestrians' past."""
    history = History(world.crowd.n + scene.n_robots)
    if scene.replay is not None:
        rep = scene.replay
        for back in range(PAST_LEN - 1, 0, -1):
            row = rep.start_row - back
            if row < 0:
                continue
            present = (rep.first <= row) & (row <= rep.last)
            # slots 0..6 = rows start-7 .. start-1; 7 = now
            history.set_frame(PAST_LEN - 1 - back, np.nan_to_num(rep.positions[row]), present)
    write_history(history, world, robot_xy, push=False)
    # robots have stood still at their start for the last 3.2 s, or walked their
    # substituted pedestrian's observed past
    history.fill(slice(world.crowd.n, None), scene.robot_start)
    for r, sub in enumerate(scene.substitutions or []):
        if sub is not None and sub.past.shape[0]:
            history.fill_past(world.crowd.n + r, sub.past)
    return history


def write_history(history: History, world: World, robot_xy: np.ndarray, push: bool) -> None:
    """Record the pedestrians' and robots' positions now (``push``: as a new frame)."""
    crowd = world.crowd
    positions = np.concatenate([crowd.position, robot_xy])
    present = np.concatenate([crowd.active, np.ones(robot_xy.shape[0], bool)])
    if push:
        history.push(positions, present)
    else:
        history.write_now(positions, present)
