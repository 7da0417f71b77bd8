"""A scenario's dataset crowd as the env replays it: the recording staged, the substitute chosen.

The env replays a registered scene's all_data file; other files, splits or start frames, and
the observed start of a substitution, are staged here as such a file in a private folder
(issue 18's ``Scene`` object, which hands the env in-memory tracks, would remove the staging).

Example:
    >>> from crowdsim.scenario import validate_scenario
    >>> sc = validate_scenario({"version": 1, "name": "x", "crowd": {"dataset": {
    ...     "scene": "zara1", "substitute": 3}}, "robots": [{"substitute": True}]})
    >>> sc.crowd.dataset.observed, OBSERVED_FRAMES
    (True, 8)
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

    env: dict[str, Any]  # scene, recording, substitute, data_dir
    history: np.ndarray | None = None  # (8, 2) substituted pedestrian's observed positions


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


def replay_setup(sc: Scenario, seed: int, staging: Path | None) -> ReplaySetup:
    """Stage the replayed recording for the env and choose the substituted pedestrian.

    With ``crowd.dataset.observed`` (default) the robot takes over the substituted pedestrian
    after its first 8 frames (3.2 s): the recording is staged without those frames of that
    pedestrian (so the env starts the robot at its 8th), and they are returned as the robot's
    observed past, as in the planner's training windows.
    """
    from crowdsim.data.reader import read_tracks
    from crowdsim.data.scenes import SCENES
    from crowdsim.substitution import choose_pedestrian

    ds = sc.crowd.dataset
    assert ds is not None
    source = _source_file(sc)
    tracks = read_tracks(source)  # a malformed file fails here, naming file:line
    lines = [ln for ln in source.read_text().splitlines() if ln.split()]
    staged = ds.files is not None or ds.split != "all_data" or ds.start_frame is not None
    if ds.start_frame is not None:
        lines = [ln for ln in lines if float(ln.split()[0]) >= ds.start_frame]
        if not lines:
            raise UserError(
                f"crowd.dataset.start_frame {ds.start_frame} is after the last frame of {source}"
            )
        staging_tracks = True
    else:
        staging_tracks = False
    substitute: Any = ds.substitute if ds.substitute is not None else "auto"
    history = None
    if ds.substitute is not None:
        if staging_tracks:  # choose among what is left after start_frame
            tracks = _tracks_of_lines(lines, source)
        if substitute == "auto":
            substitute = choose_pedestrian(tracks)
        elif substitute == "random":
            substitute = random_substitute(tracks, seed)
        substitute = int(substitute)
        if ds.observed:
            frames, pos = tracks.track(substitute) if substitute in tracks.ids else ([], [])
            if len(frames) > OBSERVED_FRAMES + 1:
                history = np.asarray(pos[:OBSERVED_FRAMES], float)
                cut = int(frames[OBSERVED_FRAMES - 1])
                lines = [
                    ln
                    for ln in lines
                    if not (
                        int(round(float(ln.split()[1]))) == substitute
                        and float(ln.split()[0]) < cut
                    )
                ]
                staged = True
    if not staged:
        scene = SCENES[ds.scene.lower()]
        names = [r.value for r in scene.recordings]
        recording = names.index(ds.recording) if ds.recording else 0
        return ReplaySetup(
            {
                "scene": scene.name,
                "recording": recording,
                "substitute": substitute,
                "data_dir": str(source.parents[1]),
            }  # fmt: skip
        )
    if staging is None:
        raise UserError("internal: replaying a staged file needs a staging folder")
    folder = staging / "all_data"
    folder.mkdir(parents=True, exist_ok=True)
    (folder / f"{_STAGE_RECORDING}.txt").write_text("\n".join(lines) + "\n")
    env = {"scene": _STAGE_SCENE, "recording": 0, "substitute": substitute,
           "data_dir": str(staging)}  # fmt: skip
    return ReplaySetup(env, history)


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


def random_substitute(tracks: Any, seed: int) -> int:
    """A pedestrian id drawn with ``seed`` among the tracks of at least 8 s that travel 6 m
    and keep 0.6 m from everyone over their first 5.2 s (the observed 3.2 s and 2 s more), so
    the robot does not start in contact (``substitute: random``). ``tracks``: a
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
    ids = np.sort(tracks.ids[ok])
    if ids.size == 0:
        raise UserError(
            f"{tracks.source}: no track fit for substitute: random (8 s, 6 m, 0.6 m gap)"
        )
    return int(np.random.default_rng(seed).choice(ids))
