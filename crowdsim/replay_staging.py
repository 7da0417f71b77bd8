"""A scenario's dataset crowd as the env replays it: the recording staged, the substitute chosen.

The env replays a registered scene's all_data file; other files, splits or start frames are
staged here as such a file in a private folder
(issue 18's ``Scene`` object, which hands the env in-memory tracks, would remove the staging).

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

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from crowdsim.errors import DataFormatError, UserError
from crowdsim.scenario import Scenario

_STAGE_SCENE, _STAGE_RECORDING = "eth", "biwi_eth"
OBSERVED_FRAMES = 8  # PAST_LEN: the substituted pedestrian's history handed to the robot


@dataclass
class ReplaySetup:
    """How the env replays a scenario's dataset crowd."""

    env: dict[str, Any]  # scene, recording, substitute (one entry per robot), data_dir, ...
    substitutes: list[int | None]  # per robot: the pedestrian id it takes over, or None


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
    """The tracks a scenario's robots may take over: its recording from ``start_frame``."""
    from crowdsim.data.reader import read_tracks

    ds = sc.crowd.dataset
    source = _source_file(sc)
    if ds is None or ds.start_frame is None:
        return read_tracks(source)
    lines = [ln for ln in source.read_text().splitlines() if ln.split()]
    lines = [ln for ln in lines if float(ln.split()[0]) >= ds.start_frame]
    if not lines:
        raise UserError(
            f"crowd.dataset.start_frame {ds.start_frame} is after the last frame of {source}"
        )
    return _tracks_of_lines(lines, source)


def replay_setup(sc: Scenario, seed: int, staging: Path | None) -> ReplaySetup:
    """Stage the replayed recording for the env and choose the substituted pedestrians.

    With ``crowd.dataset.observed`` (default) a robot takes over its pedestrian after the
    pedestrian's first 8 frames (3.2 s), with them as its observed past, as in the planner's
    training windows (the env's ``observed_frames``); several robots start together at the
    latest such frame (:func:`crowdsim.substitution.substitute_many`).
    """
    from crowdsim.data.reader import read_tracks
    from crowdsim.data.scenes import SCENES

    ds = sc.crowd.dataset
    assert ds is not None
    source = _source_file(sc)
    tracks = read_tracks(source)  # a malformed file fails here, naming file:line
    staged = ds.files is not None or ds.split != "all_data" or ds.start_frame is not None
    lines: list[str] = []
    if staged:
        lines = [ln for ln in source.read_text().splitlines() if ln.split()]
    if ds.start_frame is not None:
        lines = [ln for ln in lines if float(ln.split()[0]) >= ds.start_frame]
        if not lines:
            raise UserError(
                f"crowd.dataset.start_frame {ds.start_frame} is after the last frame of {source}"
            )
        tracks = _tracks_of_lines(lines, source)  # choose among what is left
    substitutes = robot_substitutes(sc, tracks, seed)
    common = {
        "substitute": substitutes,
        "observed_frames": OBSERVED_FRAMES if ds.observed else 1,
    }
    if not staged:
        scene = SCENES[ds.scene.lower()]
        names = [r.value for r in scene.recordings]
        recording = names.index(ds.recording) if ds.recording else 0
        env = {"scene": scene.name, "recording": recording, "data_dir": str(source.parents[1])}
        return ReplaySetup({**env, **common}, substitutes)
    if staging is None:
        raise UserError("internal: replaying a staged file needs a staging folder")
    folder = staging / "all_data"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{_STAGE_RECORDING}.txt").write_text("\n".join(lines) + "\n")
    env = {"scene": _STAGE_SCENE, "recording": 0, "data_dir": str(staging)}
    return ReplaySetup({**env, **common}, substitutes)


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


def _tracks_of_lines(lines: list[str], source: Path):  # noqa: ANN202 - Tracks
    import tempfile

    from crowdsim.data.reader import read_tracks

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / source.name
        path.write_text("\n".join(lines) + "\n")
        try:
            tracks = read_tracks(path)
        except DataFormatError as exc:  # name the user's file, not this scratch copy
            raise DataFormatError(str(source), None, f"{exc.problem} (after start_frame)") from None
    return tracks


def named_by_source(exc: UserError, sc: Scenario, staging: str) -> UserError:
    """``exc`` with the runner's staging copy of the recording replaced by the user's file.

    The staged copy holds the user's lines minus the frames cut by ``start_frame`` and the
    substitute's observed past, so a line number of the copy is not one of the user's file.
    """
    text = str(exc)
    if staging not in text or sc.crowd.dataset is None:
        return exc
    source = str(_source_file(sc))
    if isinstance(exc, DataFormatError) and staging in exc.path:
        return DataFormatError(source, None, f"{exc.problem} (in the frames replayed)")
    staged = str(Path(staging) / "all_data" / f"{_STAGE_RECORDING}.txt")
    return UserError(text.replace(staged, source).replace(staging, str(Path(source).parent)))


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
        f"6 m, 0.6 m gap; recorded together {RANDOM_SHARED_FRAMES * 0.4:g} s after their start)"
    )
