"""What an episode came to, in words a reader checks at a glance (no plotting, no rendering).

Shared by the playback page (crowdsim.render.story), the figures (crowdsim.plots) and the CLI:
when the goal was reached (as metrics.py counts it), the outcome sentence, the named title
fields, and the measured ground speed per frame.

Example:
    >>> import numpy as np
    >>> from crowdsim.recording import EpisodeRecord
    >>> rec = EpisodeRecord.empty(dt=0.4, n_steps=5, ped_ids=[], robot_ids=["digit_0"])
    >>> track = rec.robots["digit_0"]
    >>> track.com[:] = np.stack([np.arange(6) * 0.3, np.zeros(6)], 1)
    >>> track.goal[:] = [1.5, 0.0]
    >>> outcome_line("digit_0", track, rec.times)
    'digit_0: reached its goal at 1.6 s, no contact'
"""

from __future__ import annotations

import math

import numpy as np

from crowdsim.recording import EpisodeRecord, RobotTrack


def reached_time(track: RobotTrack, times: np.ndarray) -> float | None:
    """First frame time within the goal tolerance (as metrics.py counts it), else None."""
    com = np.asarray(track.com, float)
    goal = np.asarray(track.goal, float)
    if not np.all(np.isfinite(goal)):
        return None
    d = np.linalg.norm(com - goal, axis=1)
    hit = np.flatnonzero(np.isfinite(d) & (d <= track.goal_tolerance))
    return float(times[hit[0]]) if hit.size else None


def measured_speed(com: np.ndarray, dt: float) -> np.ndarray:
    """Ground speed of the CoM per frame (m/s): centred differences over frames, NaN-safe.

    Walking sways the CoM sideways every step; averaging consecutive frames (as the STL
    metric does) keeps that sway out of the speed a viewer reads.
    """
    com = np.asarray(com, float)
    n = com.shape[0]
    if n < 2:
        return np.zeros(n)
    v = np.linalg.norm(np.diff(com, axis=0), axis=1) / dt  # (n-1,) speed over step k -> k+1
    out = np.empty(n)
    out[0], out[-1] = v[0], v[-1]
    out[1:-1] = 0.5 * (v[:-1] + v[1:])
    return out


def outcome_line(rid: str, track: RobotTrack, times: np.ndarray) -> str:
    """One sentence a reader can check at a glance: goal, contacts, fall."""
    t_goal = reached_time(track, times)
    parts = [f"reached its goal at {t_goal:.1f} s" if t_goal is not None
             else "did not reach its goal"]  # fmt: skip
    contacts = np.asarray(track.contacts, float).reshape(-1, 3)
    if len(contacts):
        when = ", ".join(f"{t:.1f} s" for t in contacts[:, 0])
        parts.append(f"{len(contacts)} contact{'s' if len(contacts) > 1 else ''} ({when})")
    else:
        parts.append("no contact")
    if track.fell:
        t = track.fall_time
        parts.append(f"fell at {t:.1f} s" if math.isfinite(t) else "fell")
    return f"{rid}: " + ", ".join(parts)


def title_fields(record: EpisodeRecord) -> list[tuple[str, str]]:
    """(name, value) pairs of the title; each field named, so no value reads as another."""
    meta = record.meta
    fields = [
        ("scenario", meta.get("scenario", "")),
        ("planner", meta.get("planners", meta.get("planner", ""))),
        ("backend", meta.get("backends", meta.get("backend", ""))),
        ("seed", meta.get("seed", "")),
    ]
    return [(k, v) for k, v in fields if v]


__all__ = ["measured_speed", "outcome_line", "reached_time", "title_fields"]
