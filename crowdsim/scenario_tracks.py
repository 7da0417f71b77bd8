"""A scenario's dataset recording in memory, and the pedestrians its robots take over.

:func:`source_tracks` reads the file a scenario replays (a registered scene's recording, or
``crowd.dataset.files`` / ``split``) once, cut at ``start_frame`` in memory
(:meth:`~crowdsim.data.reader.Tracks.since`); :func:`robot_substitutes` resolves
``crowd.dataset.substitute`` (an id, a list, ``auto``, ``random``, ``{random: n}``) into one
pedestrian id (or None) per robot. :func:`crowdsim.scenario_scene.scenario_scene` builds the
episode's :class:`~crowdsim.scene.Scene` from them.

Example:
    >>> from crowdsim.scenario import validate_scenario
    >>> sc = validate_scenario({"version": 1, "name": "x", "crowd": {"dataset": {
    ...     "scene": "zara1", "substitute": 3}}, "robots": [{"substitute": True}]})
    >>> sc.crowd.dataset.observed, OBSERVED_FRAMES
    (True, 8)
    >>> robot_substitutes(sc, None, seed=0)
    [3]
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from crowdsim.data import FRAME_DT
from crowdsim.errors import UserError
from crowdsim.scenario import Scenario

OBSERVED_FRAMES = 8  # PAST_LEN: the substituted pedestrian's history handed to the robot


def _source_file(sc: Scenario) -> Path:
    from crowdsim.data.location import resolve_data_dir
    from crowdsim.data.scenes import SCENES
    from crowdsim.scenario import dataset_files

    ds = sc.crowd.dataset
    assert ds is not None
    if ds.files is None and ds.split == "all_data":
        scene = SCENES[ds.scene.lower()]
        rec = ds.recording or scene.recordings[0].value
        return resolve_data_dir() / "all_data" / f"{rec}.txt"
    files = dataset_files(sc)
    if ds.files is not None and ds.recording is not None:
        stems = [f.stem for f in files]
        if ds.recording not in stems:
            raise UserError(f"crowd.dataset.recording {ds.recording!r}; allowed: {stems}")
        return files[stems.index(ds.recording)]
    return files[0]


def source_tracks(sc: Scenario):  # noqa: ANN201 - crowdsim.data.reader.Tracks
    """The tracks a scenario replays and its robots may take over: its recording from
    ``start_frame`` (a malformed file fails naming ``file:line``)."""
    from crowdsim.data.reader import read_tracks

    ds = sc.crowd.dataset
    source = _source_file(sc)
    tracks = read_tracks(source)
    if ds is None or ds.start_frame is None:
        return tracks
    try:
        return tracks.since(ds.start_frame)
    except ValueError:
        raise UserError(
            f"crowd.dataset.start_frame {ds.start_frame} is after the last frame of {source}"
        ) from None


def robot_substitutes(sc: Scenario, tracks: Any, seed: int) -> list[int | None]:
    """Per robot of ``sc``: the pedestrian id it takes over (``crowd.dataset.substitute``
    resolved with ``seed``; a robot naming an id gets that one, the others with
    ``substitute: true`` the rest in order), or None."""
    from crowdsim.scenario.substitutes import RandomSubstitutes
    from crowdsim.substitution import choose_pedestrian

    ds = sc.crowd.dataset
    out: list[int | None] = [None] * len(sc.robots)
    if ds is None or ds.substitute is None:
        return out
    sub = ds.substitute
    if sub == "all":
        raise UserError(
            "crowd.dataset.substitute: all is one episode per pedestrian: run it with "
            "crowdsim sweep (or name the pedestrian: --set crowd.dataset.substitute=ID)"
        )
    if sub == "auto":
        ids = [choose_pedestrian(tracks)]
    elif sub == "random":
        ids = [random_substitute(tracks, seed)]
    elif isinstance(sub, RandomSubstitutes):
        ids = random_substitutes(tracks, seed, sub.random)
    elif isinstance(sub, list):
        ids = [int(p) for p in sub]
    else:
        ids = [int(sub)]
    robots = [i for i, r in enumerate(sc.robots) if r.substitute is not False]
    named = {i: int(sc.robots[i].substitute) for i in robots if sc.robots[i].substitute is not True}
    rest = iter(p for p in ids if p not in named.values())
    for i in robots:
        out[i] = named[i] if i in named else next(rest)
    return out


RANDOM_MIN_FRAMES = 20  # 8 s of track
RANDOM_MIN_TRAVEL = 6.0  # m from start to end
RANDOM_START_GAP = 0.6  # m to anyone near the start (robot disc 0.3 + pedestrian 0.25)
RANDOM_START_FRAMES = 13  # the first 5.2 s: the 3.2 s observed start plus 2 s of walking


def substitute_candidates(tracks: Any) -> np.ndarray:
    """Sorted ids of the tracks of at least 8 s that travel 6 m and keep 0.6 m from everyone
    over their first 5.2 s (the observed 3.2 s and 2 s more), so that a robot taking one over
    does not start in contact (docs/reproduction.md). ``tracks``: a
    :class:`~crowdsim.data.reader.Tracks` or the path of an ETH/UCY-format file."""
    from crowdsim.data.reader import Tracks, read_tracks

    if not isinstance(tracks, Tracks):
        tracks = read_tracks(tracks)
    pos, present = tracks.positions, tracks.present
    first = present.argmax(axis=0)
    last = tracks.n_frames - 1 - present[::-1].argmax(axis=0)
    cols = np.arange(tracks.ids.size)
    travel = np.linalg.norm(pos[last, cols] - pos[first, cols], axis=1)
    ok = (present.sum(axis=0) >= RANDOM_MIN_FRAMES) & (travel >= RANDOM_MIN_TRAVEL)
    for j in np.flatnonzero(ok):
        rows = np.arange(first[j], min(first[j] + RANDOM_START_FRAMES, last[j] + 1))
        d = np.linalg.norm(pos[rows] - pos[rows, j][:, None], axis=-1)
        d[:, j] = np.inf
        ok[j] = np.nanmin(np.where(np.isnan(d), np.inf, d)) >= RANDOM_START_GAP
    return np.sort(tracks.ids[ok])


def random_substitute(tracks: Any, seed: int) -> int:
    """A pedestrian id drawn with ``seed`` among :func:`substitute_candidates`
    (``substitute: random``)."""
    from crowdsim.data.reader import Tracks, read_tracks

    if not isinstance(tracks, Tracks):
        tracks = read_tracks(tracks)
    ids = substitute_candidates(tracks)
    if ids.size == 0:
        raise UserError(
            f"{tracks.source}: no track fit for substitute: random (8 s, 6 m, 0.6 m gap)"
        )
    return int(np.random.default_rng(seed).choice(ids))


RANDOM_SHARED_FRAMES = 12  # 4.8 s that every drawn pedestrian is recorded after the start


def random_substitutes(tracks: Any, seed: int, n: int) -> list[int]:
    """``n`` pedestrian ids drawn with ``seed`` among :func:`substitute_candidates` that can
    be taken over together (``substitute: {random: n}``): recorded together for 4.8 s after
    their common start (the latest end of their observed 3.2 s) and 0.6 m from everyone there.

    The candidates are shuffled with the seed; from each in turn as the first, the next ones
    that fit are added; the first set of ``n`` wins (so ``n = 1`` is one seeded draw too)."""
    from crowdsim.data.reader import Tracks, read_tracks

    if not isinstance(tracks, Tracks):
        tracks = read_tracks(tracks)
    ids = substitute_candidates(tracks)
    order = np.random.default_rng(seed).permutation(ids).tolist()
    col = {int(p): int(np.flatnonzero(tracks.ids == p)[0]) for p in order}
    present, pos = tracks.present, tracks.positions
    first = {p: int(present[:, col[p]].argmax()) for p in order}
    last = {p: tracks.n_frames - 1 - int(present[::-1, col[p]].argmax()) for p in order}

    def fits(group: list[int]) -> bool:
        start = max(first[p] + OBSERVED_FRAMES - 1 for p in group)
        if min(last[p] for p in group) - start < RANDOM_SHARED_FRAMES:
            return False
        here = pos[start]
        others = np.flatnonzero(present[start])
        for p in group:
            d = np.linalg.norm(here[others] - here[col[p]], axis=1)
            if (d[others != col[p]] < RANDOM_START_GAP).any() or not present[start, col[p]]:
                return False
        return True

    for anchor in order:
        group = [anchor]
        for p in order:
            if len(group) == n:
                break
            if p != anchor and fits([*group, p]):
                group.append(p)
        if len(group) == n and fits(group):
            return [int(p) for p in group]
    raise UserError(
        f"{tracks.source}: no {n} tracks fit for substitute: {{random: {n}}} together (each 8 s, "
        f"6 m, 0.6 m gap; recorded together {RANDOM_SHARED_FRAMES * FRAME_DT:g} s after their "
        "start)"
    )
