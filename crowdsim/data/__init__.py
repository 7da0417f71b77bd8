"""ETH/UCY data: the text format, the scene registry, leave-one-out splits, training windows."""

from crowdsim.data.location import resolve_data_dir
from crowdsim.data.reader import FRAME_DT, Tracks, read_tracks
from crowdsim.data.scenes import HELD_OUT_SCENES, RECORDINGS, SCENES, Scene, scene_by_name
from crowdsim.data.splits import Split, leave_one_out
from crowdsim.data.windows import (
    FUTURE_LEN,
    MAX_NEIGHBOURS,
    NEIGHBOUR_RADIUS,
    PAST_LEN,
    Windows,
    build_windows,
)

__all__ = [
    "FRAME_DT",
    "FUTURE_LEN",
    "HELD_OUT_SCENES",
    "MAX_NEIGHBOURS",
    "NEIGHBOUR_RADIUS",
    "PAST_LEN",
    "RECORDINGS",
    "SCENES",
    "Scene",
    "Split",
    "Tracks",
    "Windows",
    "build_windows",
    "leave_one_out",
    "read_tracks",
    "resolve_data_dir",
    "scene_by_name",
]
