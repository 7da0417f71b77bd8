"""A social-force baseline planner: the robot as a Helbing-Molnar pedestrian, rolled out 3.2 s.

For each robot the observation's neighbours are extrapolated at constant velocity (their last
observed displacement) and the robot is integrated as one social-force pedestrian
(:class:`crowdsim.pedestrians.social_force.SocialForce`, the crowd world's own model) heading
for its goal at a preferred speed; its positions at the 8 future 0.4 s frames are the path.
The rollout knows nothing of Digit's envelope beyond the preferred speed: it is the reactive
baseline the learned planner is compared with.

Example:
    >>> from planners.cvae import example_inputs
    >>> planner = SocialForcePlanner(speed=0.8)
    >>> path = planner.plan(example_inputs(1))
    >>> path.shape, bool(0.5 < path[0, 0, -1, 0] < 3.0)
    ((1, 1, 8, 2), True)
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from crowdsim.data import FRAME_DT, FUTURE_LEN
from crowdsim.errors import UserError
from planners.planner import as_batch
from robot.limits import PEDESTRIAN_RADIUS, ROBOT_RADIUS

ROBOT_V0 = 5.0  # m^2/s^2, pedestrian potential strength for the robot (default of this planner)


class SocialForcePlanner:
    """Robot rolled out as a social-force pedestrian among constant-velocity neighbours."""

    name = "social_force"

    def __init__(self, speed: float = 0.8, substep: float = 0.1, **params: float) -> None:
        from crowdsim.pedestrians.social_force import SocialForce, SocialForceParams

        if speed <= 0:
            raise UserError(f"social_force planner speed must be > 0 m/s, got {speed}")
        steps = FRAME_DT / substep
        if substep <= 0 or abs(steps - round(steps)) > 1e-9:
            raise UserError(f"social_force planner substep must divide {FRAME_DT} s, got {substep}")
        known = {f for f in SocialForceParams.__dataclass_fields__}
        unknown = sorted(set(params) - known)
        if unknown:
            raise UserError(
                f"social_force planner: unknown parameters {unknown}; allowed: {sorted(known)}"
            )
        self.speed = float(speed)
        self.substep = float(substep)
        self.substeps = int(round(steps))
        # Helbing-Molnar's V0 = 2.1 lets a 0.3 m robot disc graze 0.25 m people; the robot uses
        # a stronger potential by default so its plans keep the discs apart. Its neighbours
        # are HM95 sources (the crowd's anticipation of robots is not this planner's), and
        # its goal is a point (how arrived people wait is not this planner's either).
        merged = {"v0": ROBOT_V0, "robot_avoidance": "hm95", "arrival": "hold", **params}
        self.model = SocialForce(SocialForceParams(**merged))

    def plan(
        self,
        observation: Mapping[str, np.ndarray],
        samples: int = 1,
        seed: int | None = 0,
        select: str = "all",
    ) -> np.ndarray:
        """Paths (B, K, 8, 2) relative to each robot; deterministic (K copies of one path)."""
        from crowdsim.pedestrians.base import Clock, CrowdState, Surroundings

        obs = as_batch(observation)
        b = obs["goal"].shape[0]
        out = np.zeros((b, FUTURE_LEN, 2))
        for i in range(b):
            past = obs["ego_past"][i].astype(np.float64)
            nb = obs["neighbours"][i].astype(np.float64)  # (M, 8, 2)
            mask = obs["neighbour_mask"][i]
            seen = mask[:, -1]
            pos0 = nb[seen, -1]
            prev_ok = mask[seen, -2]
            vel0 = np.where(prev_ok[:, None], (nb[seen, -1] - nb[seen, -2]) / FRAME_DT, 0.0)
            crowd = CrowdState.create(
                np.zeros((1, 2)),
                obs["goal"][i][None].astype(np.float64),
                radius=ROBOT_RADIUS,
                speed=self.speed,
            )
            crowd.velocity[0] = (past[-1] - past[-2]) / FRAME_DT
            self.model.reset(crowd, np.random.default_rng(0 if seed is None else seed))
            tick = 0
            for k in range(FUTURE_LEN):
                for _ in range(self.substeps):
                    t = tick * self.substep
                    agents = np.zeros((pos0.shape[0], 5))
                    agents[:, :2] = pos0 + vel0 * t
                    agents[:, 2:4] = vel0
                    agents[:, 4] = PEDESTRIAN_RADIUS
                    surroundings = Surroundings(np.zeros((0, 2, 2)), agents)
                    drive = self.model.drive(
                        crowd, surroundings, Clock(tick, self.substep, self.substeps)
                    )
                    v = np.nan_to_num(drive.velocity[0])
                    crowd.velocity[0] = v
                    crowd.position[0] = crowd.position[0] + v * self.substep
                    tick += 1
                out[i, k] = crowd.position[0]
        paths = np.repeat(out[:, None], samples, axis=1)
        return paths.astype(np.float32)
