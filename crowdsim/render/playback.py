"""One self-contained ``playback.html`` per episode: the Meshcat viewer with the animation inside.

The file inlines Meshcat's viewer script (``meshcat/viewer/dist/main.min.js`` of the installed
meshcat package) and the scene as msgpack commands in base64, decoded synchronously in order
(Meshcat's own static export goes through ``fetch`` of data URLs, which is asynchronous). It
opens from ``file://`` and fetches nothing. Animation keyframes are float32 typed arrays, so a
60 s MuJoCo episode fits well under 20 MB; if it would not, MuJoCo frames are decimated further.

Example:
    >>> import tempfile, pathlib
    >>> from crowdsim.recording import EpisodeRecord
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
from importlib import resources
from pathlib import Path

import numpy as np
import umsgpack

from crowdsim.recording import EpisodeRecord
from crowdsim.render.scene import (
    GHOST_COLOUR,
    KIND_COLOURS,
    MPC_COLOUR,
    PATH_COLOUR,
    ROOT,
    Scene,
    Track,
    build_scene,
)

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


_LEGEND = [
    ("replayed pedestrian", KIND_COLOURS["replay"]),
    ("reactive pedestrian", KIND_COLOURS["reactive"]),
    ("agent pedestrian", KIND_COLOURS["agent"]),
    ("substituted pedestrian (ground truth)", GHOST_COLOUR),
    ("planner path", PATH_COLOUR),
    ("MPC footsteps", MPC_COLOUR),
]

_BOOT = """
(function () {
  function decode(s) {
    var bin = atob(s), n = bin.length, out = new Uint8Array(n);
    for (var i = 0; i < n; i++) out[i] = bin.charCodeAt(i);
    return out;
  }
  var pane = document.getElementById("meshcat-pane");
  var viewer = new MeshCat.Viewer(pane);
  window.viewer = viewer;
  var cmds = JSON.parse(document.getElementById("crowdsim-commands").textContent);
  for (var i = 0; i < cmds.length; i++) viewer.handle_command_bytearray(decode(cmds[i]));
  viewer.gui.open();
  if (viewer.gui.__folders.Scene) viewer.gui.__folders.Scene.close();
  var label = document.getElementById("crowdsim-time");
  function tick() {
    label.textContent = "t = " + viewer.animator.time.toFixed(1) + " s / "
      + viewer.animator.duration.toFixed(1) + " s";
    requestAnimationFrame(tick);
  }
  tick();
  window.crowdsimReady = true;
})();
"""


def render_html(
    scene: Scene, *, title: str = "crowdsim playback", play: bool = True, notes: str = ""
) -> str:
    """The complete HTML text of a scene's playback (``notes``: one more HUD line)."""
    cmds = json.dumps(encode_commands(scene, play=play))
    legend = "".join(
        f'<div><span style="background:#{c:06x}"></span>{html.escape(n)}</div>' for n, c in _LEGEND
    )
    return f"""<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<title>{html.escape(title)}</title>
<style>
  body {{ margin: 0; }}
  #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
  #crowdsim-hud {{ position: absolute; left: 8px; top: 8px; padding: 6px 8px;
    font: 12px sans-serif; color: #fff; background: rgba(0, 0, 0, 0.45); border-radius: 4px; }}
  #crowdsim-hud span {{ display: inline-block; width: 10px; height: 10px; margin-right: 6px; }}
  #crowdsim-time {{ font-weight: bold; margin-bottom: 4px; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="crowdsim-hud"><div>{html.escape(title)}</div><div>{html.escape(notes)}</div>
<div id="crowdsim-time"></div>{legend}</div>
<script type="application/json" id="crowdsim-commands">{cmds}</script>
<script>
{viewer_js()}
</script>
<script>{_BOOT}</script>
</body>
</html>
"""


def _title(record: EpisodeRecord) -> str:
    parts = [record.meta.get(k, "") for k in ("scenario", "planners", "planner", "seed")]
    parts = [p for p in parts if p]
    return "crowdsim: " + " / ".join(parts) if parts else "crowdsim playback"


def write_playback(
    record: EpisodeRecord, path: Path, *, max_bytes: int = DEFAULT_MAX_BYTES
) -> Path:
    """Write the episode's self-contained playback HTML to ``path``; returns ``path``.

    MuJoCo states are kept at up to 60 frames per second and decimated (30, 15, ... 1 fps)
    until the file fits ``max_bytes``; raises ValueError if even 1 fps does not fit.
    """
    path = Path(path)
    title = _title(record)
    fell = [rid for rid, track in record.robots.items() if track.fell]
    notes = f"fell: {', '.join(fell)}" if fell else ""
    text = ""
    for fps in FPS_LADDER:
        text = render_html(build_scene(record, robot_fps=fps), title=title, notes=notes)
        if len(text.encode("utf-8")) <= max_bytes:
            break
        if not any(t.qpos is not None for t in record.robots.values()):
            break  # nothing left to decimate
    size = len(text.encode("utf-8"))
    if size > max_bytes:
        raise ValueError(f"playback of {size} bytes exceeds max_bytes={max_bytes}")
    path.write_text(text, encoding="utf-8")
    return path


__all__ = ["ROOT", "render_html", "write_playback", "viewer_js"]
