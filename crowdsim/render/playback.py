"""One self-contained ``playback.html`` per episode: the Meshcat viewer with the animation inside.

The file inlines Meshcat's viewer script (``meshcat/viewer/dist/main.min.js`` of the installed
meshcat package) and the scene as msgpack commands in base64, decoded synchronously in order
(Meshcat's own static export goes through ``fetch`` of data URLs, which is asynchronous). It
opens from ``file://`` and fetches nothing. Animation keyframes are float32 typed arrays, so a
60 s MuJoCo episode fits well under 20 MB; if it would not, MuJoCo frames are decimated further,
then the env frames (:func:`write_playback`): a long run's page is thinned, never refused.

Example:
    >>> import tempfile, pathlib
    >>> from crowdsim.recording import EpisodeRecord, take_frames
    >>> rec = EpisodeRecord.empty(dt=0.4, n_steps=5, ped_ids=[1], robot_ids=[])
    >>> rec.ped_positions[:, 0, 0] = range(6)
    >>> out = write_playback(rec, pathlib.Path(tempfile.mkdtemp()) / "playback.html")
    >>> out.read_text().count("MeshCat.Viewer") >= 1
    True
"""

from __future__ import annotations

import base64
import html
import json
from dataclasses import replace
from importlib import resources
from pathlib import Path

import numpy as np
import umsgpack

from crowdsim.recording import EpisodeRecord, take_frames
from crowdsim.render.scene import ROOT, Scene, Track, build_scene
from crowdsim.render.story import episode_story, title_fields

FLOAT32_EXT = 0x17  # msgpack-lite's extension code for Float32Array (Meshcat's decoder)
DEFAULT_MAX_BYTES = 20_000_000
FPS_LADDER = (60.0, 30.0, 15.0, 8.0, 4.0, 2.0, 1.0)
INTERPOLATE_DISCRETE = 2300  # THREE.InterpolateDiscrete
_JS_TYPES = {"position": "vector3", "scale": "vector3", "quaternion": "quaternion"}


def viewer_js() -> str:
    """The Meshcat viewer bundle shipped with the installed meshcat package."""
    dist = resources.files("meshcat").joinpath("viewer", "dist", "main.min.js")
    return dist.read_text(encoding="utf-8")


def _f32(values: np.ndarray) -> umsgpack.Ext:
    return umsgpack.Ext(FLOAT32_EXT, np.ascontiguousarray(values, dtype="<f4").tobytes())


def lower_track(track: Track) -> dict:
    """A Three.js KeyframeTrack JSON with flat typed arrays (``times``/``values``)."""
    if track.prop == "visible":
        return {
            "name": ".visible",
            "type": "boolean",
            "times": _f32(track.times),
            "values": [bool(v) for v in track.values],
        }
    out = {
        "name": "." + track.prop,
        "type": _JS_TYPES[track.prop],
        "times": _f32(track.times),
        "values": _f32(np.asarray(track.values).reshape(-1)),
    }
    if track.discrete:
        out["interpolation"] = INTERPOLATE_DISCRETE
    return out


def animation_command(scene: Scene, *, play: bool = True) -> dict:
    """One set_animation command: a clip per animated path, all of the episode's duration."""
    animations = [
        {
            "path": path,
            "clip": {
                "fps": 1.0,  # keyframe times are seconds
                "name": "default",
                "duration": max(scene.duration, 1e-3),
                "tracks": [lower_track(t) for t in tracks],
            },
        }
        for path, tracks in scene.tracks.items()
    ]
    return {
        "type": "set_animation",
        "path": "",
        "animations": animations,
        "options": {"play": play, "repetitions": float("inf")},
    }


def encode_commands(scene: Scene, *, play: bool = True) -> list[str]:
    """Base64 msgpack of every command, in the order the viewer must apply them."""
    cmds = list(scene.commands)
    if scene.tracks:
        cmds.append(animation_command(scene, play=play))
    return [base64.b64encode(umsgpack.packb(c)).decode("ascii") for c in cmds]


_BOOT_JS = (Path(__file__).parent / "assets" / "playback_overlay.js").read_text(encoding="utf-8")
_STYLE = (Path(__file__).parent / "assets" / "playback_overlay.css").read_text(encoding="utf-8")


def _swatch(entry: dict) -> str:
    return f'<span class="sw sw-{entry["shape"]}" style="background:#{entry["colour"]:06x}"></span>'


def hud_html(story: dict, notes: str = "") -> str:
    """The top-left box: named title fields, the outcome per robot, the live readout, legend."""
    esc = html.escape
    title = " ".join(
        f'<span class="field" data-field="{esc(k)}"><i>{esc(k)}</i> {esc(v)}</span>'
        for k, v in story["title"]
    )
    outcomes = "".join(
        f'<div class="outcome">{esc(r["outcome"])}</div>' for r in story["robots"].values()
    )
    legend = "".join(
        f'<div class="entry" data-key="{esc(e["key"])}">{_swatch(e)}{esc(e["label"])}</div>'
        for e in story["legend"]
    )
    extra = f'<div class="outcome">{esc(notes)}</div>' if notes else ""
    return (
        f'<div id="crowdsim-title">{title}</div>{outcomes}{extra}'
        '<div id="crowdsim-time"></div><div id="crowdsim-readout"></div>'
        '<div id="crowdsim-camera">camera: '
        '<button data-mode="follow">follow Digit</button>'
        '<button data-mode="top">top view</button>'
        '<button data-mode="free">free</button></div>'
        f'<div id="crowdsim-legend">{legend}</div>'
    )


def timeline_html(story: dict) -> str:
    """The bottom panel: a speed chart over the episode and the timeline with its marks."""
    duration = max(story["duration"], 1e-6)
    marks = []
    for e in story["events"]:
        left = 100.0 * e["time"] / duration
        text = html.escape(f"{e['label']} at {e['time']:.1f} s")
        short = {"contact": "contact", "fall": "fall", "goal": "goal"}[e["kind"]]
        late = " late" if left > 85 else ""  # label left of the mark near the right end
        marks.append(
            f'<div class="mark mark-{e["kind"]}{late}" data-time="{e["time"]:.3f}" '
            f'data-kind="{e["kind"]}" title="{text}" style="left:{left:.3f}%">'
            f'<span>{short} {e["time"]:.1f} s</span></div>'
        )
    return (
        '<div id="crowdsim-panel">'
        '<canvas id="crowdsim-chart" width="800" height="90"></canvas>'
        f'<div id="crowdsim-timeline">{"".join(marks)}<div id="crowdsim-cursor"></div></div>'
        "</div>"
    )


def render_html(
    scene: Scene,
    *,
    title: str = "crowdsim playback",
    play: bool = True,
    notes: str = "",
    story: dict | None = None,
) -> str:
    """The complete HTML text of a scene's playback (``notes``: one more HUD line).

    ``story`` (:func:`crowdsim.render.story.episode_story`) fills the overlay: title fields,
    outcome, legend, timeline marks, speed readout and the follow camera's track.
    """
    story = story or {"title": [], "robots": {}, "events": [], "legend": [], "duration":
                      scene.duration, "times": [], "envelope": {}, "top": None}  # fmt: skip
    cmds = json.dumps(encode_commands(scene, play=play))
    data = json.dumps(story, separators=(",", ":")).replace("</", "<\\/")
    return f"""<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{html.escape(title)}</title>
<style>
{_STYLE}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="crowdsim-hud">{hud_html(story, notes)}</div>
{timeline_html(story)}
<script type="application/json" id="crowdsim-commands">{cmds}</script>
<script type="application/json" id="crowdsim-story">{data}</script>
<script>
{viewer_js()}
</script>
<script>{_BOOT_JS}</script>
</body>
</html>
"""


def _title(record: EpisodeRecord) -> str:
    fields = title_fields(record)
    return "crowdsim: " + ", ".join(f"{k} {v}" for k, v in fields) if fields else "crowdsim"


def decimated_in_time(record: EpisodeRecord, every: int) -> EpisodeRecord:
    """A copy of ``record`` keeping every ``every``-th env frame (and the last one).

    The per-frame arrays (times, pedestrians, CoM, plans, commands) are thinned and so are
    the touchdowns (one in ``every``: a footprint is an object of its own, 22,500 of them in a
    9000 s run); contacts, the fall time and dense MuJoCo states are kept as they are.
    """
    if every <= 1 or record.n_frames <= 2:
        return record
    keep = np.unique(np.r_[np.arange(0, record.n_frames, every), record.n_frames - 1])
    robots = {}
    for rid, track in record.robots.items():
        values = dict(vars(track))
        for name in ("com", "heading", "planner_path", "mpc_footsteps", "commands"):
            values[name] = take_frames(values[name], keep)
        if track.ground_truth is not None:
            values["ground_truth"] = take_frames(track.ground_truth, keep)
        values["footsteps"] = np.asarray(track.footsteps).reshape(-1, 3)[::every]
        robots[rid] = type(track)(**values)
    return replace(
        record,
        dt=record.dt * every,
        times=record.times[keep],
        ped_kind=take_frames(record.ped_kind, keep),
        ped_positions=take_frames(record.ped_positions, keep),
        robots=robots,
    )


PROBE_FRAMES = 400  # frames rendered to estimate a long record's page


def _thinning_needed(record: EpisodeRecord, max_bytes: int, fixed: int, title: str) -> int:
    """1 if the page may fit at some frame rate, else the thinning a probe of about
    PROBE_FRAMES frames spread over the episode predicts (the page grows about linearly
    with the frames kept), so that a long run's page is never built whole first."""
    if record.n_frames <= 2 * PROBE_FRAMES:
        return 1
    probe_every = int(np.ceil(record.n_frames / PROBE_FRAMES))
    probe = _render_record(decimated_in_time(record, probe_every), FPS_LADDER[-1], title)
    estimate = fixed + (len(probe.encode("utf-8")) - fixed) * probe_every
    if estimate <= 2 * max_bytes:
        return 1
    return max(2, int(np.ceil((estimate - fixed) / max(max_bytes - fixed, 1))))


def _render_record(record: EpisodeRecord, fps: float, title: str) -> str:
    scene = build_scene(record, robot_fps=fps)
    return render_html(scene, title=title, story=episode_story(record, scene))


def write_playback(
    record: EpisodeRecord,
    path: Path,
    *,
    max_bytes: int = DEFAULT_MAX_BYTES,
    notes: list[str] | None = None,
) -> Path:
    """Write the episode's self-contained playback HTML to ``path``; returns ``path``.

    MuJoCo states are kept at up to 60 frames per second and decimated (30, 15, ... 1 fps)
    until the file fits ``max_bytes``; if even 1 fps does not fit, the env frames are thinned
    in time too (every 2nd, 4th, ... frame). The page is always written: when it had to be
    thinned, or still does not fit, a line saying so is appended to ``notes``.
    """
    path = Path(path)
    title = _title(record)
    text = ""
    fixed = len(viewer_js().encode("utf-8"))  # the page without its scene
    every = _thinning_needed(record, max_bytes, fixed, title)
    if every == 1:
        for fps in FPS_LADDER:
            text = _render_record(record, fps, title)
            if len(text.encode("utf-8")) <= max_bytes:
                break
            if not any(t.qpos is not None for t in record.robots.values()):
                break  # nothing left to decimate
    else:  # far too long for the whole page: never render it whole (memory)
        text = _render_record(decimated_in_time(record, every), FPS_LADDER[-1], title)
    size = len(text.encode("utf-8"))
    while size > max_bytes and every < record.n_frames:
        # the scene grows about linearly with the frames: jump near the right factor first
        ratio = (size - fixed) / max(max_bytes - fixed, 1)
        every = min(max(2 * every, int(np.ceil(every * ratio))), record.n_frames)
        text = _render_record(decimated_in_time(record, every), FPS_LADDER[-1], title)
        size = len(text.encode("utf-8"))
    if notes is not None and every > 1:
        notes.append(
            f"playback.html: 1 frame in {every} kept ({record.dt * every:g} s apart; the "
            f"full record is in episode.npz) to stay under {max_bytes} bytes"
        )
    if notes is not None and size > max_bytes:
        notes.append(f"playback.html: {size} bytes, over max_bytes={max_bytes} at its coarsest")
    path.write_text(text, encoding="utf-8")
    return path


__all__ = ["ROOT", "decimated_in_time", "render_html", "write_playback", "viewer_js"]
