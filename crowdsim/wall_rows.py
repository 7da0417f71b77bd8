"""The MPC's barrier points for walls and obstacle edges: which walls, and how far off.

The robot stack (crowdsim/robot_backends.py) hands the MPC's CBF the nearest walls as points
at rest, three per wall (the closest point and one either side along it), and the CBF keeps
the CoM one disc radius R (0.7 m: both bodies and a clearance) from each point, as from a
standing person. Two things made that fail in a doorway (ZARA2 bench seed 3: Digit starts in a
1.0 m passage, docs/reproduction.md "session 13: walls and doorways"):

- the two *nearest* segments were often two edges of one corner (one side of the passage):
  the barrier pushed Digit off that side into the other, which had no row, and back;
- a passage narrower than 2 R cannot hold both sides' barriers anywhere, so every plan needed
  slack and the L1-penalised slack swung turn and side step into the walls.

Here the walls are picked by side: a segment whose closest point lies in about the same
direction from the CoM as a chosen one's (within ``SAME_SIDE_COS``) and near its points (a
corner's other edge) is left out, so a passage gets a row set on each side. And the margin
adapts to the free width: for two walls across the CoM (their directions apart by more than
37 degrees, fully from 73: a gap's two corners ahead) with a free passage between their
closest points (the midpoint as far from every wall as from those two), each is kept at half
the passage less ``CENTRE_BAND`` instead of R, never below the contact distance (robot
radius + wall half thickness) + ``CONTACT_SLACK`` + ``SWAY``; a passage where that does not
fit keeps R (Digit stays out of it). The margin is carried to the MPC's one disc radius by
moving each wall's points away from the CoM, behind the wall, by R - margin. Side points
stay on their segment (none beyond its ends: no wall is there).

Example:
    >>> import numpy as np
    >>> walls = np.array([[[-3.0, -0.5], [3.0, -0.5]], [[-3.0, 0.5], [3.0, 0.5]]])
    >>> pts, nearest = wall_points(np.zeros(2), walls, 0.7, 0.35)
    >>> nearest, sorted({round(float(y), 2) for y in pts[:, 1]})  # held 0.45 m off each wall
    (0.5, [-0.75, 0.75])
"""

from __future__ import annotations

import numpy as np

from crowdsim.obstacles import segment_distance

N_WALLS = 2  # walls (sides) that get rows, three points each
SPACING = 0.45  # m between a wall's points along it
RANGE = 2.0  # m: walls farther than this from the CoM get no row
# a wall whose closest point is this similar in direction (cosine) to a chosen one's and
# within COVER of its points is the same side (a corner's other edge): no rows of its own
SAME_SIDE_COS = 0.8
COVER = 0.45  # m
# a pair of walls is across the CoM from a cosine of ACROSS_FROM (60 degrees) on, fully at
# ACROSS_FULL (90 degrees: a gap's corners seen from where the barrier stops Digit before it)
ACROSS_FROM, ACROSS_FULL = 0.8, 0.3
# the midpoint between the two closest points is a free passage when its own clearance is at
# least this fraction of half their distance (a concave corner's: 0.71 at 90 degrees)
FREE_FROM, FREE_FULL = 0.8, 0.95
CENTRE_BAND = 0.05  # m: half the passage less this, so its centre line keeps a band
CONTACT_SLACK = 0.02  # m, crowdsim.robot_backends.CONTACT_SLACK (discs this close touch)
SWAY = 0.05  # m beyond touching: MuJoCo Digit strays from the LIP plan between steps


def _ramp(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """0 at ``lo``, 1 at ``hi``, linear between (either order)."""
    return np.clip((x - lo) / (hi - lo), 0.0, 1.0)


def wall_points(
    here: np.ndarray,
    segments: np.ndarray,
    radius: float,
    reach: float,
    n_walls: int = N_WALLS,
) -> tuple[np.ndarray, float]:
    """(k, 4) barrier points [x, y, 0, 0] of the walls near ``here`` (k <= 3 ``n_walls``) for
    a CBF disc of ``radius``, and the distance to the nearest segment (inf: none).

    ``segments`` (s, 2, 2): walls and obstacle edges; ``reach``: the CoM's distance from a
    segment at which the robot touches it (robot radius + wall half thickness)."""
    segs = np.asarray(segments, float).reshape(-1, 2, 2)
    if segs.shape[0] == 0:
        return np.zeros((0, 4)), float("inf")
    a, ab = segs[:, 0], segs[:, 1] - segs[:, 0]
    length2 = np.maximum((ab * ab).sum(-1), 1e-18)
    t = np.clip(((here - a) * ab).sum(-1) / length2, 0.0, 1.0)
    closest = a + t[:, None] * ab
    away = here - closest
    d = np.linalg.norm(away, axis=1)
    nearest = float(d.min())
    near = np.argsort(d, kind="stable")
    near = near[d[near] < RANGE]
    if near.size == 0:
        return np.zeros((0, 4)), nearest
    # the direction from each wall to the CoM (on a segment: its left normal)
    unit = ab / np.sqrt(length2)[:, None]
    normal = np.column_stack([-unit[:, 1], unit[:, 0]])
    u = np.where(d[:, None] > 1e-9, away / np.maximum(d, 1e-12)[:, None], normal)
    chosen: list[int] = []
    points: list[np.ndarray] = []  # each chosen wall's points along it (before any shift)
    for j in near.tolist():
        if any(float(u[j] @ u[c]) > SAME_SIDE_COS and
               float(np.linalg.norm(pts - closest[j], axis=1).min()) < COVER
               for c, pts in zip(chosen, points, strict=True)):  # fmt: skip
            continue  # one side with a chosen wall, and its points cover this one's
        step = SPACING / np.sqrt(length2[j])
        ts = [t[j]] + [float(s) for s in np.clip([t[j] - step, t[j] + step], 0.0, 1.0)
                       if abs(float(s) - t[j]) > 1e-9]  # fmt: skip
        chosen.append(j)
        points.append(np.array([a[j] + s * ab[j] for s in ts]))
        if len(chosen) == n_walls:
            break
    margin = _margins(chosen, near, closest, u, segs, radius, reach)
    out = [pts - (radius - m) * u[i] for i, m, pts in zip(chosen, margin, points, strict=True)]
    pts = np.concatenate(out)
    return np.concatenate([pts, np.zeros((pts.shape[0], 2))], axis=1), nearest


def _margins(
    chosen: list[int],
    near: np.ndarray,
    closest: np.ndarray,
    u: np.ndarray,
    segs: np.ndarray,
    radius: float,
    reach: float,
) -> list[float]:
    """Each chosen wall's margin: ``radius``, or less across a free passage that fits."""
    floor = reach + CONTACT_SLACK + SWAY
    out = []
    for i in chosen:
        others = near[near != i]
        if others.size == 0:
            out.append(radius)
            continue
        gap = np.linalg.norm(closest[others] - closest[i], axis=1)
        passage = 0.5 * gap - CENTRE_BAND
        across = _ramp(u[others] @ u[i], ACROSS_FROM, ACROSS_FULL)
        mid = 0.5 * (closest[others] + closest[i])
        free = _ramp(segment_distance(mid, segs) / np.maximum(0.5 * gap, 1e-9),
                     FREE_FROM, FREE_FULL)  # fmt: skip
        weight = np.where(passage >= floor, across * free, 0.0)  # too narrow: stay out
        m = radius - weight * (radius - np.minimum(passage, radius))
        out.append(float(m.min()))
    return out
