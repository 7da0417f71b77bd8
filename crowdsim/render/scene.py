"""The Meshcat scene of an episode: objects, static poses and animation tracks.

One :class:`Scene` is built from an :class:`~crowdsim.recording.EpisodeRecord` and is what both
the static playback (crowdsim.render.playback) and the tests read. Everything lives under
``/crowdsim`` (shifted so the scene's centre sits at Meshcat's origin, where the camera orbits):

``grid`` the ground grid; ``obstacles/s<i>`` wall segments as thin boxes; ``peds/p<id>`` one
upright cylinder per pedestrian with one child per kind it takes (``replay``, ``reactive``,
``agent``; the current kind is the visible child); ``robots/<rid>/digit/<body>/<geom>`` every
visible MuJoCo geom of the robot; ``robots/<rid>/ghost`` the substituted pedestrian's ground
truth (magenta); ``robots/<rid>/goal``; ``robots/<rid>/path`` the planner's current path and
``robots/<rid>/mpc`` the MPC's planned footsteps (segments ``s<j>`` and markers ``m<j>``);
``robots/<rid>/steps/f<j>`` executed touchdowns, each appearing at its time;
``robots/<rid>/contacts/c<j>`` contacts with pedestrians and ``robots/<rid>/fall`` the fall,
each appearing where and when it happened.

Example:
    >>> from crowdsim.recording import EpisodeRecord
    >>> rec = EpisodeRecord.empty(dt=0.4, n_steps=2, ped_ids=[3], robot_ids=[])
    >>> rec.ped_positions[:, 0] = [[0, 0], [0.5, 0], [1.0, 0]]
    >>> scene = build_scene(rec)
    >>> scene.visible_count("/crowdsim/peds", 0.4)
    1
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import meshcat.geometry as mg
import numpy as np

from crowdsim.recording import PED_KIND_NAMES, EpisodeRecord, RobotTrack, take_frames
from crowdsim.render.mjcf_geoms import Y_TO_Z, RobotModel
from robot.limits import PEDESTRIAN_RADIUS

ROOT = "/crowdsim"
PED_HEIGHT = 1.7  # m, drawn height of a pedestrian cylinder
KIND_COLOURS = {"replay": 0x4C72B0, "reactive": 0xDD8452, "agent": 0x55A868}
GHOST_COLOUR = 0xFF00FF  # the paper's figure draws the substituted pedestrian's GT in magenta
GOAL_COLOUR = 0x2CA02C  # green: where Digit should end up
CONTACT_COLOUR = 0xE41A1C  # red: where Digit touched someone
FALL_COLOUR = 0x111111
PATH_COLOUR = 0x17BECF
MPC_COLOUR = 0xFFC000
STEP_COLOUR = 0x404040
OBSTACLE_COLOUR = 0x7F7F7F
GRID_COLOUR = 0x9A9A9A
ROBOT_MARKER_COLOUR = 0x2E3A87


@dataclass
class Track:
    """One animated property of one Meshcat path (times in seconds)."""

    prop: str  # position | quaternion | scale | visible
    times: np.ndarray  # (n,)
    values: np.ndarray  # (n, k) floats, or (n,) bools for "visible"
    discrete: bool = False  # step-wise (plans) rather than interpolated (motion)

    def at(self, t: float) -> np.ndarray:
        """The value at time t as the viewer computes it (linear or step; clamped at ends)."""
        i = int(np.searchsorted(self.times, t, side="right")) - 1
        if i < 0:
            return self.values[0]
        if i >= len(self.times) - 1 or self.discrete or self.prop == "visible":
            return self.values[min(i, len(self.times) - 1)]
        t0, t1 = self.times[i], self.times[i + 1]
        w = (t - t0) / (t1 - t0) if t1 > t0 else 0.0
        return (1 - w) * self.values[i] + w * self.values[i + 1]


@dataclass
class Scene:
    """Lowered Meshcat commands (objects, transforms, properties) plus animation tracks."""

    commands: list[dict] = field(default_factory=list)
    tracks: dict[str, list[Track]] = field(default_factory=dict)
    duration: float = 0.0
    camera_position: tuple[float, float, float] = (0.0, -8.0, 6.0)  # world, relative to centre
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))  # shift applied at ROOT

    # -- building ------------------------------------------------------------------------
    def set_object(self, path: str, obj: mg.Object) -> None:
        self.commands.append(lower_object(path, obj))

    def set_transform(self, path: str, matrix: np.ndarray) -> None:
        self.commands.append({"type": "set_transform", "path": path, "matrix": matrix_list(matrix)})

    def set_property(self, path: str, key: str, value) -> None:  # noqa: ANN001 - msgpack value
        self.commands.append(
            {"type": "set_property", "path": path, "property": key, "value": value}
        )

    def animate(self, path: str, track: Track) -> None:
        self.tracks.setdefault(path, []).append(track)

    # -- reading (tests, tools) ----------------------------------------------------------
    def object_paths(self) -> list[str]:
        """Paths that carry a Meshcat object (drawn geometry)."""
        return [c["path"] for c in self.commands if c["type"] == "set_object"]

    def visible(self, path: str, t: float) -> bool:
        """Whether ``path`` and all its animated ancestors are visible at time t."""
        parts = path.split("/")
        for n in range(2, len(parts) + 1):
            prefix = "/".join(parts[:n])
            for track in self.tracks.get(prefix, []):
                if track.prop == "visible" and not bool(track.at(t)):
                    return False
        return True

    def children(self, path: str) -> list[str]:
        """Direct child paths of ``path`` that have objects somewhere below them."""
        out: list[str] = []
        prefix = path.rstrip("/") + "/"
        for p in self.object_paths():
            if p.startswith(prefix):
                child = prefix + p[len(prefix) :].split("/")[0]
                if child not in out:
                    out.append(child)
        return out

    def visible_count(self, path: str, t: float) -> int:
        """How many children of ``path`` show at least one visible object at time t."""
        count = 0
        for child in self.children(path):
            leaves = [p for p in self.object_paths() if p.startswith(child + "/")]
            if any(self.visible(leaf, t) for leaf in leaves):
                count += 1
        return count


def lower_object(path: str, obj: mg.Object) -> dict:
    """A set_object command with deterministic uuids (meshcat's are time-based uuid1)."""
    data = obj.lower()
    mapping = {obj.uuid: f"{path}#o"}
    for field_name in ("geometries", "materials", "textures", "images"):
        for i, item in enumerate(data.get(field_name, [])):
            mapping[item["uuid"]] = f"{path}#{field_name[0]}{i}"
            item["uuid"] = mapping[item["uuid"]]
    data["object"]["uuid"] = mapping[obj.uuid]
    data["object"]["geometry"] = mapping[data["object"]["geometry"]]
    data["object"]["material"] = mapping[data["object"]["material"]]
    return {"type": "set_object", "path": path, "object": data}


def matrix_list(matrix: np.ndarray) -> list[float]:
    return [float(v) for v in np.asarray(matrix, dtype=float).T.ravel()]


def translation(x: float, y: float, z: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def yaw_matrix(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    m = translation(x, y, z)
    m[:2, :2] = [[c, -s], [s, c]]
    return m


def yaw_quat_xyzw(yaw: np.ndarray) -> np.ndarray:
    """Three.js quaternions (x, y, z, w) of rotations about z."""
    yaw = np.asarray(yaw, dtype=float)
    q = np.zeros(yaw.shape + (4,))
    q[..., 2] = np.sin(yaw / 2)
    q[..., 3] = np.cos(yaw / 2)
    return q


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def fill_nan(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows with NaN replaced by the nearest valid row (held); returns (filled, valid mask)."""
    values = np.asarray(values, dtype=float)
    valid = np.all(np.isfinite(values.reshape(values.shape[0], -1)), axis=1)
    if not valid.any():
        return np.zeros_like(values), valid
    idx = np.arange(len(values))
    good = idx[valid]
    nearest = good[np.clip(np.searchsorted(good, idx), 0, len(good) - 1)]
    prev = good[np.clip(np.searchsorted(good, idx, side="right") - 1, 0, len(good) - 1)]
    # before the first valid frame take the next one; after, hold the previous one
    choose = np.where(idx < good[0], nearest, prev)
    return values[choose], valid


def visibility_track(times: np.ndarray, mask: np.ndarray) -> Track | None:
    """A step track with keys only where visibility changes; None when always visible."""
    mask = np.asarray(mask, dtype=bool)
    if mask.all():
        return None
    change = np.flatnonzero(np.diff(mask.astype(np.int8))) + 1
    keys = np.concatenate([[0], change])
    return Track("visible", np.asarray(times)[keys], mask[keys])


def material(colour: int, opacity: float = 1.0) -> mg.MeshLambertMaterial:
    return mg.MeshLambertMaterial(color=colour, opacity=opacity)


def grid_object(xmin: float, xmax: float, ymin: float, ymax: float, step: float = 1.0):
    """Ground grid lines (a LineSegments object) covering the box, on a ``step`` lattice."""
    xs = np.arange(np.floor(xmin / step) * step, np.ceil(xmax / step) * step + 1e-9, step)
    ys = np.arange(np.floor(ymin / step) * step, np.ceil(ymax / step) * step + 1e-9, step)
    pts = []
    for x in xs:
        pts += [[x, ys[0], 0.0], [x, ys[-1], 0.0]]
    for y in ys:
        pts += [[xs[0], y, 0.0], [xs[-1], y, 0.0]]
    position = np.array(pts, dtype=np.float32).T
    return mg.LineSegments(mg.PointsGeometry(position), mg.LineBasicMaterial(color=GRID_COLOUR))


def _bounds(points: list[np.ndarray]) -> tuple[float, float, float, float] | None:
    pts = [np.asarray(p, dtype=float).reshape(-1, 2) for p in points]
    allpts = np.concatenate(pts, axis=0) if pts else np.zeros((0, 2))
    allpts = allpts[np.all(np.isfinite(allpts), axis=1)]
    if len(allpts) == 0:
        return None
    lo, hi = allpts.min(axis=0), allpts.max(axis=0)
    return float(lo[0]), float(hi[0]), float(lo[1]), float(hi[1])


def scene_bounds(record: EpisodeRecord) -> tuple[float, float, float, float]:
    """xmin, xmax, ymin, ymax of everything drawn on the ground."""
    pts = [record.ped_positions, record.obstacles]
    for track in record.robots.values():
        pts += [track.com, track.goal]
    return _bounds(pts) or (-5.0, 5.0, -5.0, 5.0)


def focus_bounds(record: EpisodeRecord) -> tuple[float, float, float, float]:
    """The part the camera frames: the robots' start, path and goal (else the whole scene)."""
    pts = []
    for track in record.robots.values():
        pts += [track.com, track.goal]
    return _bounds(pts) or scene_bounds(record)


def add_ground(
    scene: Scene,
    bounds: tuple[float, float, float, float],
    focus: tuple[float, float, float, float] | None = None,
) -> None:
    """Grid over ``bounds``; the camera orbits the centre of ``focus`` (default: bounds).

    Meshcat's camera orbits its origin, so the whole scene is shifted to put the focus there.
    Meshcat's own grid and axes are hidden (they would sit at the shifted origin).
    """
    fxmin, fxmax, fymin, fymax = focus or bounds
    # the grid reaches at least 6 m around the focus (a live view knows little at its start)
    xmin, xmax = min(bounds[0], fxmin - 6.0), max(bounds[1], fxmax + 6.0)
    ymin, ymax = min(bounds[2], fymin - 6.0), max(bounds[3], fymax + 6.0)
    margin = 2.0
    cx, cy = 0.5 * (fxmin + fxmax), 0.5 * (fymin + fymax)
    scene.offset = np.array([-cx, -cy, 0.0])
    scene.set_transform(ROOT, translation(-cx, -cy, 0.0))
    scene.set_object(
        f"{ROOT}/grid", grid_object(xmin - margin, xmax + margin, ymin - margin, ymax + margin)
    )
    scene.set_property("/Grid", "visible", False)
    scene.set_property("/Axes", "visible", False)
    extent = max(fxmax - fxmin, fymax - fymin, 5.0) + 2.0
    # from the -y side, looking down at ~37 degrees; Meshcat's camera frame is y-up
    dist, height = 0.9 * extent, 0.68 * extent
    scene.camera_position = (0.0, -dist, height)
    camera = "/Cameras/default/rotated/<object>"
    scene.set_property(camera, "position", [0.0, height, dist])
    scene.set_property(camera, "fov", 50.0)
    scene.set_property(camera, "far", 10.0 * max(xmax - xmin, ymax - ymin, extent) + 100.0)


def add_obstacles(scene: Scene, segments: np.ndarray, height: float = 1.0) -> None:
    for i, (a, b) in enumerate(np.asarray(segments, dtype=float).reshape(-1, 2, 2)):
        d = b - a
        length = float(np.hypot(*d))
        if not np.isfinite(length) or length <= 0:
            continue
        path = f"{ROOT}/obstacles/s{i}"
        scene.set_object(path, mg.Mesh(mg.Box([length, 0.1, height]), material(OBSTACLE_COLOUR)))
        mid = 0.5 * (a + b)
        scene.set_transform(path, yaw_matrix(mid[0], mid[1], height / 2, np.arctan2(d[1], d[0])))


def ped_cylinder(radius: float, colour: int, opacity: float = 1.0) -> mg.Mesh:
    return mg.Mesh(mg.Cylinder(PED_HEIGHT, float(radius)), material(colour, opacity))


def upright() -> np.ndarray:
    """Local transform standing a Three.js (y-axis) cylinder up, its base on the ground."""
    return translation(0.0, 0.0, PED_HEIGHT / 2) @ Y_TO_Z


def kind_name(code: int) -> str:
    return PED_KIND_NAMES.get(int(code), "replay")


def add_pedestrians(scene: Scene, record: EpisodeRecord) -> None:
    times = record.times
    for j, pid in enumerate(record.ped_ids.tolist()):
        path = f"{ROOT}/peds/p{pid}"
        filled, valid = fill_nan(record.ped_positions[:, j])
        if not valid.any():
            continue
        kinds = record.ped_kind[:, j]
        present = sorted({int(k) for k in kinds[valid]})
        for code in present:
            name = kind_name(code)
            child = f"{path}/{name}"
            scene.set_object(child, ped_cylinder(record.ped_radius[j], KIND_COLOURS[name]))
            scene.set_transform(child, upright())
            if len(present) > 1:
                track = visibility_track(times, kinds == code)
                if track is not None:
                    track.discrete = True
                    scene.animate(child, track)
        pos = np.concatenate([filled, np.zeros((len(times), 1))], axis=1)
        scene.animate(path, Track("position", times, pos))
        track = visibility_track(times, valid)
        if track is not None:
            scene.animate(path, track)


def add_polyline(
    scene: Scene,
    path: str,
    times: np.ndarray,
    points: np.ndarray,
    colour: int,
    z: float,
    marker: mg.Geometry,
    thickness: float = 0.03,
) -> None:
    """Per-frame polylines (T, N, 2) as N markers and N-1 segment boxes with step tracks."""
    points = np.asarray(points, dtype=float)
    n = points.shape[1]
    for j in range(n):
        mpath = f"{path}/m{j}"
        filled, valid = fill_nan(points[:, j])
        if not valid.any():
            continue
        scene.set_object(mpath, mg.Mesh(marker, material(colour)))
        pos = np.concatenate([filled, np.full((len(times), 1), z)], axis=1)
        scene.animate(mpath, Track("position", times, pos, discrete=True))
        track = visibility_track(times, valid)
        if track is not None:
            scene.animate(mpath, track)
    for j in range(n - 1):
        a, b = points[:, j], points[:, j + 1]
        valid = np.all(np.isfinite(a), axis=1) & np.all(np.isfinite(b), axis=1)
        if not valid.any():
            continue
        spath = f"{path}/s{j}"
        scene.set_object(spath, mg.Mesh(mg.Box([1.0, thickness, thickness]), material(colour)))
        d = np.where(valid[:, None], b - a, 1e-4)
        length = np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-4)
        mid, _ = fill_nan(np.where(valid[:, None], 0.5 * (a + b), np.nan))
        yaw, _ = fill_nan(np.where(valid, np.arctan2(d[:, 1], d[:, 0]), np.nan)[:, None])
        pos = np.concatenate([mid, np.full((len(times), 1), z)], axis=1)
        scale = np.stack([length, np.ones_like(length), np.ones_like(length)], axis=1)
        scene.animate(spath, Track("position", times, pos, discrete=True))
        scene.animate(spath, Track("quaternion", times, yaw_quat_xyzw(yaw[:, 0]), discrete=True))
        scene.animate(spath, Track("scale", times, scale, discrete=True))
        track = visibility_track(times, valid)
        if track is not None:
            scene.animate(spath, track)


def sample_indices(sample_times: np.ndarray, fps: float | None) -> np.ndarray:
    """Indices of samples kept when decimating to at most ``fps`` (first and last kept)."""
    n = len(sample_times)
    if n <= 2 or fps is None:
        return np.arange(n)
    t0, t1 = float(sample_times[0]), float(sample_times[-1])
    grid = np.arange(t0, t1, 1.0 / fps)
    idx = np.searchsorted(sample_times, grid)
    idx = np.unique(np.concatenate([np.clip(idx, 0, n - 1), [n - 1]]))
    return idx


def add_robot_body(
    scene: Scene,
    path: str,
    robot: RobotModel | None,
    track: RobotTrack,
    times: np.ndarray,
    fps: float | None,
) -> None:
    """The robot's geoms, animated from MuJoCo states (or rigidly from com/heading)."""
    have_qpos = robot is not None and track.qpos is not None and track.qpos_times is not None
    if robot is None:
        # No model in the record: an upright capsule with a nose box marks the robot.
        scene.set_object(f"{path}/marker/body", ped_cylinder(0.3, ROBOT_MARKER_COLOUR))
        scene.set_transform(f"{path}/marker/body", upright())
        scene.set_object(
            f"{path}/marker/nose", mg.Mesh(mg.Box([0.3, 0.1, 0.1]), material(GOAL_COLOUR))
        )
        scene.set_transform(f"{path}/marker/nose", translation(0.3, 0.0, 1.2))
        animate_planar(scene, f"{path}/marker", times, track.com, track.heading, 0.0)
        return
    for spec in robot.geoms:
        obj, local = robot.geom_object(spec)
        gpath = f"{path}/digit/{spec.body}/{spec.name}"
        scene.set_object(gpath, obj)
        scene.set_transform(gpath, local)
    if have_qpos:
        qtimes = np.asarray(track.qpos_times, dtype=float)
        keep = sample_indices(qtimes, fps)
        poses = robot.body_poses(take_frames(track.qpos, keep))  # a stream's: file reads
        for b in robot.geom_bodies:
            bpath = f"{path}/digit/{robot.body_names[b]}"
            scene.animate(bpath, Track("position", qtimes[keep], poses[:, b, :3]))
            scene.animate(bpath, Track("quaternion", qtimes[keep], wxyz_to_xyzw(poses[:, b, 3:])))
        return
    # LIP backend (no MuJoCo states): the model's reference pose, moved rigidly.
    for b, matrix in robot.rigid_body_transforms().items():
        scene.set_transform(f"{path}/digit/{robot.body_names[b]}", matrix)
    animate_planar(scene, f"{path}/digit", times, track.com, track.heading, 0.0)


def animate_planar(
    scene: Scene, path: str, times: np.ndarray, xy: np.ndarray, heading: np.ndarray, z: float
) -> None:
    filled, valid = fill_nan(np.asarray(xy, dtype=float))
    yaw, _ = fill_nan(np.asarray(heading, dtype=float)[:, None])
    yaw = np.unwrap(yaw[:, 0])  # interpolate the short way round
    scene.animate(path, Track("position", times, np.c_[filled, np.full(len(times), z)]))
    scene.animate(path, Track("quaternion", times, yaw_quat_xyzw(yaw)))
    track = visibility_track(times, valid)
    if track is not None:
        scene.animate(path, track)


def add_robot(
    scene: Scene,
    rid: str,
    track: RobotTrack,
    record: EpisodeRecord,
    robot: RobotModel | None,
    fps: float | None,
) -> None:
    times = record.times
    path = f"{ROOT}/robots/{rid}"
    add_robot_body(scene, path, robot, track, times, fps)
    if np.all(np.isfinite(track.goal)):
        gx, gy = (float(v) for v in track.goal)
        scene.set_object(
            f"{path}/goal/disc", mg.Mesh(mg.Cylinder(0.02, 0.35), material(GOAL_COLOUR, 0.6))
        )
        scene.set_transform(f"{path}/goal/disc", translation(gx, gy, 0.01) @ Y_TO_Z)
        scene.set_object(
            f"{path}/goal/pole", mg.Mesh(mg.Cylinder(1.5, 0.03), material(GOAL_COLOUR))
        )
        scene.set_transform(f"{path}/goal/pole", translation(gx, gy, 0.75) @ Y_TO_Z)
    # sized to be read from the follow camera 5-8 m away (the feet hide smaller marks)
    add_polyline(
        scene, f"{path}/path", times, track.planner_path, PATH_COLOUR, 0.12, mg.Sphere(0.1),
        thickness=0.06,
    )  # fmt: skip
    add_polyline(
        scene, f"{path}/mpc", times, track.mpc_footsteps, MPC_COLOUR, 0.04,
        mg.Box([0.3, 0.16, 0.05]), thickness=0.045,
    )  # fmt: skip
    if track.ground_truth is not None:
        filled, valid = fill_nan(np.asarray(track.ground_truth, dtype=float))
        if valid.any():
            gpath = f"{path}/ghost"
            scene.set_object(f"{gpath}/body", ped_cylinder(PEDESTRIAN_RADIUS, GHOST_COLOUR, 0.45))
            scene.set_transform(f"{gpath}/body", upright())
            scene.animate(gpath, Track("position", times, np.c_[filled, np.zeros(len(times))]))
            vis = visibility_track(times, valid)
            if vis is not None:
                scene.animate(gpath, vis)
    add_footsteps(scene, f"{path}/steps", track, times)
    add_events(scene, path, track, record)


APPEAR_EARLY = 0.1  # s: an event's marker shows a little before its time, so that seeking to
# the time itself (a timeline click; float32 keyframe times) always shows it


def _appear_at(scene: Scene, path: str, t: float, t0: float) -> None:
    t = t - APPEAR_EARLY
    if t > t0:
        scene.animate(path, Track("visible", np.array([t0, t]), np.array([False, True])))


def add_events(scene: Scene, path: str, track: RobotTrack, record: EpisodeRecord) -> None:
    """Contacts (red disc and a red ball above heads) and the fall (black cross), each
    appearing at its time where it happened and staying until the end."""
    times = np.asarray(record.times, float)
    com, _ = fill_nan(np.asarray(track.com, float))
    ids = np.asarray(record.ped_ids).tolist()
    for j, (t, pid, _fault) in enumerate(np.asarray(track.contacts, float).reshape(-1, 3)):
        here = np.array([np.interp(t, times, com[:, 0]), np.interp(t, times, com[:, 1])])
        if int(pid) in ids:  # between the two bodies
            ped, ok = fill_nan(record.ped_positions[:, ids.index(int(pid))])
            if ok.any():
                there = np.array([np.interp(t, times, ped[:, 0]), np.interp(t, times, ped[:, 1])])
                here = 0.5 * (here + there)
        cpath = f"{path}/contacts/c{j}"
        disc = mg.Mesh(mg.Cylinder(0.03, 0.6), material(CONTACT_COLOUR, 0.55))
        scene.set_object(f"{cpath}/disc", disc)
        scene.set_transform(f"{cpath}/disc", translation(0.0, 0.0, 0.02) @ Y_TO_Z)
        scene.set_object(f"{cpath}/ball", mg.Mesh(mg.Sphere(0.16), material(CONTACT_COLOUR)))
        scene.set_transform(f"{cpath}/ball", translation(0.0, 0.0, 2.1))
        scene.set_transform(cpath, translation(float(here[0]), float(here[1]), 0.0))
        _appear_at(scene, cpath, float(t), float(times[0]))
    if track.fell:
        t = track.fall_time if np.isfinite(track.fall_time) else float(times[-1])
        x, y = float(np.interp(t, times, com[:, 0])), float(np.interp(t, times, com[:, 1]))
        fpath = f"{path}/fall"
        for k, yaw in enumerate((np.pi / 4, -np.pi / 4)):
            bar = mg.Mesh(mg.Box([1.0, 0.12, 0.06]), material(FALL_COLOUR))
            scene.set_object(f"{fpath}/bar{k}", bar)
            scene.set_transform(f"{fpath}/bar{k}", yaw_matrix(0.0, 0.0, 0.04, yaw))
        scene.set_transform(fpath, translation(x, y, 0.0))
        _appear_at(scene, fpath, float(t), float(times[0]))


def add_footsteps(scene: Scene, path: str, track: RobotTrack, times: np.ndarray) -> None:
    """Executed touchdowns as footprints that appear at their touchdown time."""
    heading, _ = fill_nan(np.asarray(track.heading, dtype=float)[:, None])
    heading = np.unwrap(heading[:, 0])
    for j, (t, x, y) in enumerate(np.asarray(track.footsteps, dtype=float).reshape(-1, 3)):
        if not np.all(np.isfinite([t, x, y])):
            continue
        fpath = f"{path}/f{j}"
        scene.set_object(fpath, mg.Mesh(mg.Box([0.22, 0.1, 0.01]), material(STEP_COLOUR)))
        scene.set_transform(fpath, yaw_matrix(x, y, 0.005, float(np.interp(t, times, heading))))
        if t > times[0]:
            scene.animate(fpath, Track("visible", np.array([times[0], t]), np.array([False, True])))


def build_scene(record: EpisodeRecord, *, robot_fps: float | None = 60.0) -> Scene:
    """The whole scene of an episode; MuJoCo states decimated to at most ``robot_fps``."""
    scene = Scene()
    scene.duration = float(record.times[-1] - record.times[0]) if record.n_frames else 0.0
    add_ground(scene, scene_bounds(record), focus_bounds(record))
    add_obstacles(scene, record.obstacles)
    add_pedestrians(scene, record)
    robot = RobotModel.from_xml(record.model_xml) if record.model_xml else None
    for rid, track in record.robots.items():
        add_robot(scene, safe_id(rid), track, record, robot, robot_fps)
    return scene


def safe_id(rid: str) -> str:
    return "".join(c if c.isalnum() or c in "_-." else "_" for c in str(rid)) or "robot"


def robot_paths(scene: Scene, rid: str) -> Iterable[str]:
    prefix = f"{ROOT}/robots/{safe_id(rid)}/digit/"
    return [p for p in scene.object_paths() if p.startswith(prefix)]
