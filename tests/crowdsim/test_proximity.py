"""The distance metrics accumulated frame by frame are bitwise the whole-episode resample's."""

from __future__ import annotations

import numpy as np
import pytest

from crowdsim.metrics import EpisodeLog, robot_metrics
from crowdsim.proximity import ProximityMetrics
from crowdsim.recording import EpisodeRecord


def _dense(a: np.ndarray, dense: int) -> np.ndarray:
    """The whole-episode grid metrics.py used before streaming (the specification)."""
    t = a.shape[0]
    if t < 2:
        return a
    s = np.linspace(0.0, t - 1, (t - 1) * dense + 1)
    i0 = np.minimum(np.floor(s).astype(int), t - 2)
    w = (s - i0).reshape((-1,) + (1,) * (a.ndim - 1))
    return a[i0] * (1 - w) + a[i0 + 1] * w


def _zone(clearance: np.ndarray, limit: float, dt: float) -> dict:
    inside = clearance < limit
    entries = int(np.sum(inside[1:] & ~inside[:-1]) + (1 if inside.size and inside[0] else 0))
    return {"threshold": limit, "entries": entries, "time": float(inside.sum() * dt)}


def reference(rec: EpisodeRecord, com: np.ndarray, end: int, r_robot: float) -> dict:
    ped = np.asarray(rec.ped_positions, float)
    dense = 10
    if ped.shape[1]:
        dist = np.linalg.norm(_dense(ped[:end], dense) - _dense(com[:end], dense)[:, None], axis=-1)
        radius = np.asarray(rec.ped_radius, float)[None, :]
        clear = np.where(np.isnan(dist), np.inf, dist - radius - r_robot)
        dist = np.where(np.isnan(dist), np.inf, dist)
        min_dist = float(dist.min()) if np.isfinite(dist).any() else None
        min_clear = float(clear.min()) if np.isfinite(clear).any() else None
        closest = clear.min(axis=1)
    else:
        min_dist = min_clear = None
        closest = np.full(max((end - 1) * dense + 1, 1), np.inf)
    sample_dt = rec.dt / dense
    return {
        "min_distance": min_dist,
        "min_clearance": min_clear,
        "personal_space_intrusions": {
            "intimate": _zone(closest, 0.45, sample_dt),
            "personal": _zone(closest, 1.2, sample_dt),
        },
    }


def _record(rng: np.random.Generator, steps: int, peds: int, gaps: bool) -> EpisodeRecord:
    rec = EpisodeRecord.empty(0.4, steps, list(range(peds)), ["digit_0"])
    track = rec.robots["digit_0"]
    track.com[:] = np.cumsum(rng.normal(0.0, 0.3, (steps + 1, 2)), axis=0)
    track.heading[:] = 0.0
    track.goal[:] = track.com[rng.integers(0, steps + 1)] + rng.normal(0, 0.3, 2)
    rec.ped_positions[:] = track.com[:, None] + rng.normal(0.0, 1.5, (steps + 1, peds, 2))
    rec.ped_radius = rng.uniform(0.2, 0.3, peds)
    if gaps:  # people absent for a while, appearing and leaving
        absent = rng.random((steps + 1, peds)) < 0.2
        rec.ped_positions[absent] = np.nan
    return rec


@pytest.mark.parametrize("seed", range(12))
def test_accumulated_distances_are_the_whole_episode_grid_bitwise(seed: int) -> None:
    rng = np.random.default_rng(seed)
    steps = int(rng.integers(0, 40))
    peds = int(rng.integers(0, 6))
    rec = _record(rng, steps, peds, gaps=seed % 2 == 1)
    log = EpisodeLog(goal_tolerance={"digit_0": 0.5}, robot_radius={"digit_0": 0.3})
    if seed % 3 == 2:  # a fall part way: the path ends there
        log.fall_time["digit_0"] = float(rng.uniform(0, steps * 0.4 + 0.01))
        rec.robots["digit_0"].fell = True
    m = robot_metrics(rec, "digit_0", log)
    track = rec.robots["digit_0"]
    com = np.asarray(track.com, float)
    d_goal = np.linalg.norm(com - track.goal, axis=1)
    reached = np.flatnonzero(d_goal <= 0.5)
    end = reached[0] + 1 if reached.size else rec.n_frames
    if "digit_0" in log.fall_time:
        end = min(end, int(np.floor(log.fall_time["digit_0"] / 0.4 + 1e-9)) + 1)
    want = reference(rec, com, max(end, 1), 0.3)
    for key, value in want.items():
        assert m[key] == value, key  # == on floats: the same bits (None == None)


def test_a_fall_reported_late_still_ends_the_path_where_it_happened() -> None:
    """The live accumulator learns of a fall after the step it happened in: the steps after
    it are still pending then, not folded into the minima."""
    rng = np.random.default_rng(3)
    rec = _record(rng, 30, 4, gaps=False)
    acc = ProximityMetrics({"digit_0": (np.array([1e6, 1e6]), 0.5, 0.3)}, rec.ped_radius)
    com = np.asarray(rec.robots["digit_0"].com, float)
    for k in range(rec.n_frames):
        acc.add_frame(rec.ped_positions[k], {"digit_0": com[k]})
        if k == 21:  # fell during step 20 -> 21, reported after frame 21
            acc.note_fall("digit_0", 20.5 * 0.4)
    end = int(np.floor(20.5 + 1e-9)) + 1
    got = acc.robot("digit_0", end)
    assert got == reference(rec, com, end, 0.3)


def test_memory_is_the_crowd_not_the_episode() -> None:
    """Pending steps stay a handful however long the run (no goal, no fall)."""
    acc = ProximityMetrics({"digit_0": (np.array([1e6, 0.0]), 0.5, 0.3)}, np.full(3, 0.25))
    for k in range(500):
        acc.add_frame(np.zeros((3, 2)) + k, {"digit_0": np.array([k * 0.5, 1.0])})
    robot = acc.robots["digit_0"]
    assert len(robot.steps) <= 3 and len(robot.ends) <= 4
    assert robot.n_folded >= 496


@pytest.mark.parametrize("steps", [3, 127, 129, 1400])
def test_stl_robustness_in_pieces_is_the_whole_signals(steps: int) -> None:
    """metrics._always evaluates stlcgpp's always over pieces: the same bits as in one go."""
    import torch

    from crowdsim.metrics import _always
    from planners.stl import LocomotionSpecs

    specs = LocomotionSpecs()
    rng = np.random.default_rng(steps)
    vel = torch.as_tensor(rng.normal(0.3, 0.3, (steps, 2)), dtype=torch.float32)
    turn = torch.as_tensor(rng.normal(0.0, 0.2, (steps, 1)), dtype=torch.float32)
    if specs.limits.is_region:  # a region's turn signal carries the speed (metrics._stl)
        turn = torch.cat([turn, vel[:, :1]], dim=1)
    for formula, signal in ((specs.phi_vel, vel), (specs.phi_dth, turn)):
        whole = float(formula.robustness(signal, approx_method="true"))
        assert _always(formula, signal) == whole
