"""The env's ``render()``: a numpy top view ("rgb_array") or the live Meshcat view ("human").

:class:`TopView` draws the scene now into an (H, W, 3) uint8 image with numpy alone (no
display, no plotting library): walls dark grey, pedestrians orange (agents purple), robots
blue with a heading tick, each robot's commanded path as blue dots and its goal green.
:class:`HumanView` records the episode (:class:`crowdsim.recorder.EpisodeRecorder`) and
streams it to :class:`crowdsim.render.live.LiveViewer`; its address goes to the log.

Example:
    >>> import crowdsim
    >>> env = crowdsim.parallel_env(render_mode="rgb_array")
    >>> _ = env.reset(seed=0)
    >>> image = env.render()
    >>> image.shape, image.dtype
    ((480, 480, 3), dtype('uint8'))
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

SIZE = 480  # px, the image is square
MARGIN = 1.0  # m around the scene bounds
WALL = (60, 60, 60)
PED = (240, 140, 40)
PED_AGENT = (150, 70, 200)
ROBOT = (30, 90, 220)
PATH = (90, 150, 255)
GOAL = (40, 170, 60)

log = logging.getLogger(__name__)


class TopView:
    """A fixed frame over the scene's bounds (see the module docstring)."""

    def __init__(self, env: Any) -> None:
        x0, y0, x1, y1 = env.scene.bounds
        self.origin = np.array([x0 - MARGIN, y0 - MARGIN])
        span = max(x1 - x0, y1 - y0) + 2 * MARGIN
        self.scale = SIZE / span  # px per m
        self._yy, self._xx = np.mgrid[0:SIZE, 0:SIZE]

    def reset(self, env: Any) -> None:
        return None

    def step(self, env: Any) -> None:
        return None

    def _px(self, p: np.ndarray) -> np.ndarray:
        """World (.., 2) -> pixel (col, row) with y up."""
        q = (np.asarray(p, float) - self.origin) * self.scale
        return np.stack([q[..., 0], SIZE - 1 - q[..., 1]], -1)

    def _disc(self, img: np.ndarray, centre: np.ndarray, radius_m: float, colour) -> None:  # noqa: ANN001
        c = self._px(centre)
        r = max(radius_m * self.scale, 1.5)
        lo = np.maximum(np.floor(c - r).astype(int), 0)
        hi = np.minimum(np.ceil(c + r).astype(int) + 1, SIZE)
        if (hi <= lo).any():
            return
        xx = self._xx[lo[1] : hi[1], lo[0] : hi[0]]
        yy = self._yy[lo[1] : hi[1], lo[0] : hi[0]]
        inside = (xx - c[0]) ** 2 + (yy - c[1]) ** 2 <= r * r
        img[lo[1] : hi[1], lo[0] : hi[0]][inside] = colour

    def _line(self, img: np.ndarray, a: np.ndarray, b: np.ndarray, colour, width: int = 1) -> None:  # noqa: ANN001
        pa, pb = self._px(a), self._px(b)
        n = int(np.ceil(np.abs(pb - pa).max())) + 1
        pts = np.rint(pa + np.linspace(0, 1, n)[:, None] * (pb - pa)).astype(int)
        for dx in range(-(width // 2), width // 2 + 1):
            for dy in range(-(width // 2), width // 2 + 1):
                q = pts + [dx, dy]
                ok = (q >= 0).all(1) & (q < SIZE).all(1)
                img[q[ok, 1], q[ok, 0]] = colour

    def render(self, env: Any) -> np.ndarray:
        img = np.full((SIZE, SIZE, 3), 255, np.uint8)
        world = env.world
        for a, b in np.asarray(world.obstacles.all_segments(), float).reshape(-1, 2, 2):
            self._line(img, a, b, WALL, width=3)
        robots, goals, paths = env.robots, env.robot_goals, env.commanded_paths
        for r in range(len(robots)):
            self._disc(img, goals[r], 0.15, GOAL)
            for p in paths[r]:
                if np.isfinite(p).all():
                    self._disc(img, p, 0.06, PATH)
        crowd = world.crowd
        agents = set(np.asarray(env.scene.ped_agents).tolist())
        for j in np.flatnonzero(crowd.active):
            self._disc(img, crowd.position[j], crowd.radius[j], PED_AGENT if j in agents else PED)
        for r in range(len(robots)):
            here, th = robots.position[r], robots.heading[r]
            self._disc(img, here, env.config.robot_radius, ROBOT)
            tip = here + 2.0 * env.config.robot_radius * np.array([np.cos(th), np.sin(th)])
            self._line(img, here, tip, WALL, width=2)
        return img

    def close(self) -> None:
        return None


class HumanView:
    """The live Meshcat view of the episode being stepped (started at the first render)."""

    def __init__(self, env: Any) -> None:
        from crowdsim.recorder import EpisodeRecorder

        self.recorder = EpisodeRecorder(env, live=True)
        self.viewer = None
        self._shown = -1
        self.recorder.start()

    def reset(self, env: Any) -> None:
        self.close()
        self.recorder.start()

    def step(self, env: Any) -> None:
        self.recorder.capture()

    def render(self, env: Any) -> None:
        from crowdsim.render.live import LiveViewer

        if self.viewer is None:
            self.viewer = LiveViewer(self.recorder.record)
            log.warning("crowdsim live view: %s", self.viewer.url)
        k = self.recorder.frames - 1
        if k > self._shown:
            self.viewer.update(k)
            self._shown = k
        return None

    def close(self) -> None:
        if self.viewer is not None:
            self.viewer.close()
            self.viewer = None
            self._shown = -1


def make_renderer(mode: str, env: Any) -> TopView | HumanView:
    return TopView(env) if mode == "rgb_array" else HumanView(env)
