"""Live view of a running episode in the browser, through a Meshcat server on localhost.

The runner fills an :class:`~crowdsim.recording.EpisodeRecord` frame by frame; after filling
frame ``k`` it calls ``viewer.update(k, mujoco_states)``. The viewer draws the same scene as the
playback (crowdsim.render.scene): pedestrians by kind, the robot's MuJoCo geoms, goal, planner
path, MPC footsteps, ghost, footprints, obstacles and grid. Between env frames it moves the
scene smoothly: the robot from the MuJoCo states of that step (``(times, qpos)`` per robot, any
rate; decimated to ``fps``), pedestrians and the LIP robot by linear interpolation. A worker
thread sends the frames at real time (``realtime=True``): when the simulation is faster,
``update`` blocks (at most one step ahead); when slower, each step plays at real speed as soon
as it arrives. ``realtime=False`` sends only each env frame, as fast as possible.

Example (starts a server process, hence skipped as a doctest):
    >>> rec = EpisodeRecord.empty(dt=0.4, n_steps=10, ped_ids=[1], robot_ids=["digit_0"])
    >>> with LiveViewer(rec) as viewer:  # doctest: +SKIP
    ...     print(viewer.url)            # http://127.0.0.1:7000/static/
    ...     for k in range(rec.n_frames):
    ...         rec.ped_positions[k, 0] = [0.1 * k, 0.0]   # (the runner fills frame k)
    ...         viewer.update(k, {"digit_0": (qpos_times_of_step, qpos_of_step)})
"""

from __future__ import annotations

import queue
import re
import subprocess
import sys
import threading
import time
from collections.abc import Mapping

import numpy as np
import umsgpack
import zmq

from crowdsim.recording import EpisodeRecord
from crowdsim.render import scene as sc
from crowdsim.render.mjcf_geoms import Y_TO_Z, RobotModel, pose_matrix
from robot.limits import PEDESTRIAN_RADIUS
from robot.lip import wrap_angle

ROOT = sc.ROOT
MujocoStates = Mapping[str, tuple[np.ndarray, np.ndarray]]  # robot id -> (times (n,), qpos (n, nq))


class MeshcatServer:
    """A ``meshcat-server`` subprocess on 127.0.0.1 and a ZMQ client to it (nothing printed)."""

    def __init__(self, zmq_url: str | None = None, start_timeout: float = 20.0) -> None:
        self.process: subprocess.Popen | None = None
        if zmq_url is None:
            self.process = subprocess.Popen(
                [sys.executable, "-u", "-m", "meshcat.servers.zmqserver"],
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                stdin=subprocess.DEVNULL,
            )
            zmq_url = self._read_line("zmq_url", start_timeout)
            self.web_url = self._read_line("web_url", start_timeout)
            # keep draining the server's stdout so it can never block on a full pipe
            threading.Thread(target=self._drain, daemon=True).start()
        self.zmq_url = zmq_url
        self._context = zmq.Context.instance()
        self._socket = self._context.socket(zmq.REQ)
        self._socket.setsockopt(zmq.LINGER, 0)
        self._socket.connect(zmq_url)
        if self.process is None:
            self._socket.send(b"url")
            self.web_url = self._socket.recv().decode()
        self._lock = threading.Lock()

    def _read_line(self, key: str, timeout: float) -> str:
        deadline = time.monotonic() + timeout
        assert self.process is not None and self.process.stdout is not None
        while time.monotonic() < deadline:
            line = self.process.stdout.readline().decode().strip()
            if not line and self.process.poll() is not None:
                raise RuntimeError(f"meshcat server exited with code {self.process.returncode}")
            match = re.match(rf"^{key}=(.*)$", line)
            if match:
                return match.group(1)
        raise RuntimeError(f"meshcat server did not report {key} within {timeout} s")

    def _drain(self) -> None:
        stream = self.process.stdout if self.process else None
        while stream is not None and stream.readline():
            pass

    def send(self, command: dict) -> None:
        with self._lock:
            self._socket.send_multipart(
                [command["type"].encode(), command["path"].encode(), umsgpack.packb(command)]
            )
            self._socket.recv()

    def request(self, what: bytes) -> bytes:
        """A raw request to the server (``b"url"``, ``b"get_scene"``, ``b"wait"``)."""
        with self._lock:
            self._socket.send(what)
            return self._socket.recv()

    def close(self) -> None:
        self._socket.close()
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()


def _transform(path: str, matrix: np.ndarray) -> dict:
    return {"type": "set_transform", "path": path, "matrix": sc.matrix_list(matrix)}


def _visible(path: str, value: bool) -> dict:
    return {"type": "set_property", "path": path, "property": "visible", "value": bool(value)}


class LiveViewer:
    """Streams an episode being recorded to the browser (see the module docstring).

    Args:
        record: the runner's record, filled frame by frame (static parts are read at the
            first ``update``: obstacles, model_xml, ped radii; goals whenever they are set).
        realtime: pace the browser at simulated time (else send env frames only, at once).
        fps: at most this many intermediate frames per simulated second.
        zmq_url: connect to a running ``meshcat-server`` instead of starting one.
    """

    def __init__(
        self,
        record: EpisodeRecord,
        *,
        realtime: bool = True,
        fps: float = 30.0,
        zmq_url: str | None = None,
    ) -> None:
        self.record = record
        self.realtime = realtime
        self.fps = fps
        self.server = MeshcatServer(zmq_url)
        self.robot = RobotModel.from_xml(record.model_xml) if record.model_xml else None
        self._started = False
        self._peds: dict[int, set[str]] = {}  # column -> kind children created
        self._ped_state: dict[str, bool] = {}  # path -> last visibility sent
        self._goals: set[str] = set()
        self._steps: dict[str, int] = {}
        self._last: dict[str, tuple[float, np.ndarray, np.ndarray]] = {}  # rid -> (t, xy, yaw)
        self._ped_last: tuple[float, np.ndarray] | None = None
        self._queue: queue.Queue = queue.Queue(maxsize=1 if realtime else 0)
        self._error: BaseException | None = None
        self._worker = threading.Thread(target=self._run, daemon=True)
        self._worker.start()

    # -- public --------------------------------------------------------------------------
    @property
    def url(self) -> str:
        """The viewer's address on this machine (open it in a browser)."""
        return self.server.web_url

    def update(self, k: int, mujoco_states: MujocoStates | None = None) -> None:
        """Show env frame ``k`` of the record, reached through the step's MuJoCo states."""
        if self._error is not None:
            raise RuntimeError("live viewer failed") from self._error
        rec = self.record
        t_k = float(rec.times[k])
        statics: list[dict] = []
        if not self._started:
            statics += self._static_commands()
            self._started = True
        statics += self._event_commands(k)
        frames = self._dense_frames(k, t_k, mujoco_states or {})
        self._queue.put((statics, frames))

    def flush(self, timeout: float = 30.0) -> None:
        """Wait until everything given to ``update`` has reached the server."""
        deadline = time.monotonic() + timeout
        while self._queue.unfinished_tasks and time.monotonic() < deadline:
            time.sleep(0.01)
        if self._error is not None:
            raise RuntimeError("live viewer failed") from self._error

    def close(self) -> None:
        """Send what is pending, stop the worker and the server."""
        try:
            self.flush()
        finally:
            self._queue.put(None)
            self._worker.join(timeout=10)
            self.server.close()

    def __enter__(self) -> LiveViewer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- building commands ---------------------------------------------------------------
    def _static_commands(self) -> list[dict]:
        scene = sc.Scene()
        sc.add_ground(scene, sc.scene_bounds(self.record), sc.focus_bounds(self.record))
        sc.add_obstacles(scene, self.record.obstacles)
        for rid in self.record.robots:
            base = f"{ROOT}/robots/{sc.safe_id(rid)}"
            if self.robot is None:
                scene.set_object(
                    f"{base}/marker/body", sc.ped_cylinder(0.3, sc.ROBOT_MARKER_COLOUR)
                )
                scene.set_transform(f"{base}/marker/body", sc.upright())
                continue
            for spec in self.robot.geoms:
                obj, local = self.robot.geom_object(spec)
                path = f"{base}/digit/{spec.body}/{spec.name}"
                scene.set_object(path, obj)
                scene.set_transform(path, local)
            # the standing pose until MuJoCo states arrive (and for the LIP backend)
            for b, matrix in self.robot.rigid_body_transforms().items():
                scene.set_transform(f"{base}/digit/{self.robot.body_names[b]}", matrix)
        return scene.commands

    def _event_commands(self, k: int) -> list[dict]:
        """Objects that appear at frame k: pedestrians, goals, footprints, plans, ghost."""
        rec, cmds = self.record, []
        pos = rec.ped_positions[k]
        for j, pid in enumerate(rec.ped_ids.tolist()):
            path = f"{ROOT}/peds/p{pid}"
            present = bool(np.all(np.isfinite(pos[j])))
            if present:
                kinds = self._peds.setdefault(j, set())
                name = sc.kind_name(int(rec.ped_kind[k, j]))
                if name not in kinds:
                    kinds.add(name)
                    colour = sc.KIND_COLOURS[name]
                    cmds.append(
                        sc.lower_object(
                            f"{path}/{name}", sc.ped_cylinder(rec.ped_radius[j], colour)
                        )
                    )
                    cmds.append(_transform(f"{path}/{name}", sc.upright()))
                for other in kinds:
                    cmds += self._set_visible(f"{path}/{other}", other == name)
            if j in self._peds:
                cmds += self._set_visible(path, present)
        for rid, track in rec.robots.items():
            base = f"{ROOT}/robots/{sc.safe_id(rid)}"
            if base not in self._goals and np.all(np.isfinite(track.goal)):
                self._goals.add(base)
                scene = sc.Scene()
                gx, gy = (float(v) for v in track.goal)
                scene.set_object(
                    f"{base}/goal/disc",
                    sc.mg.Mesh(sc.mg.Cylinder(0.02, 0.35), sc.material(sc.GOAL_COLOUR, 0.6)),
                )
                scene.set_transform(f"{base}/goal/disc", sc.translation(gx, gy, 0.01) @ Y_TO_Z)
                scene.set_object(
                    f"{base}/goal/pole",
                    sc.mg.Mesh(sc.mg.Cylinder(1.5, 0.03), sc.material(sc.GOAL_COLOUR)),
                )
                scene.set_transform(f"{base}/goal/pole", sc.translation(gx, gy, 0.75) @ Y_TO_Z)
                cmds += scene.commands
            cmds += self._polyline(
                f"{base}/path", track.planner_path[k], sc.PATH_COLOUR, 0.05, sc.mg.Sphere(0.06)
            )
            cmds += self._polyline(
                f"{base}/mpc",
                track.mpc_footsteps[k],
                sc.MPC_COLOUR,
                0.03,
                sc.mg.Box([0.24, 0.12, 0.02]),
            )
            if track.ground_truth is not None:
                gt = np.asarray(track.ground_truth[k], dtype=float)
                ok = bool(np.all(np.isfinite(gt)))
                if ok and f"{base}/ghost" not in self._ped_state:
                    cmds.append(
                        sc.lower_object(
                            f"{base}/ghost/body",
                            sc.ped_cylinder(PEDESTRIAN_RADIUS, sc.GHOST_COLOUR, 0.45),
                        )
                    )
                    cmds.append(_transform(f"{base}/ghost/body", sc.upright()))
                if ok:
                    cmds.append(_transform(f"{base}/ghost", sc.translation(gt[0], gt[1], 0.0)))
                if ok or f"{base}/ghost" in self._ped_state:
                    cmds += self._set_visible(f"{base}/ghost", ok)
            steps = np.asarray(track.footsteps, dtype=float).reshape(-1, 3)
            for j in range(self._steps.get(rid, 0), len(steps)):
                t, x, y = steps[j]
                heading = track.heading[k] if np.isfinite(track.heading[k]) else 0.0
                path = f"{base}/steps/f{j}"
                cmds.append(
                    sc.lower_object(
                        path, sc.mg.Mesh(sc.mg.Box([0.22, 0.1, 0.01]), sc.material(sc.STEP_COLOUR))
                    )
                )
                cmds.append(_transform(path, sc.yaw_matrix(x, y, 0.005, float(heading))))
            self._steps[rid] = len(steps)
        return cmds

    def _set_visible(self, path: str, value: bool) -> list[dict]:
        if self._ped_state.get(path) == value:
            return []
        self._ped_state[path] = value
        return [_visible(path, value)]

    def _polyline(self, path: str, pts: np.ndarray, colour: int, z: float, marker) -> list[dict]:  # noqa: ANN001
        cmds = []
        pts = np.asarray(pts, dtype=float)
        for j in range(len(pts)):
            mpath = f"{path}/m{j}"
            ok = bool(np.all(np.isfinite(pts[j])))
            if ok and mpath not in self._ped_state:
                cmds.append(sc.lower_object(mpath, sc.mg.Mesh(marker, sc.material(colour))))
            if ok:
                cmds.append(_transform(mpath, sc.translation(pts[j, 0], pts[j, 1], z)))
            if mpath in self._ped_state or ok:
                cmds += self._set_visible(mpath, ok)
        for j in range(len(pts) - 1):
            spath = f"{path}/s{j}"
            ok = bool(np.all(np.isfinite(pts[j : j + 2])))
            if ok and spath not in self._ped_state:
                box = sc.mg.Box([1.0, 0.03, 0.03])
                cmds.append(sc.lower_object(spath, sc.mg.Mesh(box, sc.material(colour))))
            if ok:
                d = pts[j + 1] - pts[j]
                mid = 0.5 * (pts[j] + pts[j + 1])
                m = sc.yaw_matrix(mid[0], mid[1], z, float(np.arctan2(d[1], d[0])))
                m[:3, 0] *= max(float(np.hypot(*d)), 1e-4)
                cmds.append(_transform(spath, m))
            if spath in self._ped_state or ok:
                cmds += self._set_visible(spath, ok)
        return cmds

    def _dense_frames(
        self, k: int, t_k: float, states: MujocoStates
    ) -> list[tuple[float, list[dict]]]:
        """(sim time, transforms) from the previous env frame to frame k, at most ``fps``."""
        rec = self.record
        t_prev = float(rec.times[k - 1]) if k > 0 else t_k
        n = max(1, int(np.ceil((t_k - t_prev) * self.fps))) if self.realtime else 1
        sample_t = np.linspace(t_prev, t_k, n + 1)[1:] if t_k > t_prev else np.array([t_k])
        frames: list[tuple[float, list[dict]]] = [(float(t), []) for t in sample_t]
        # pedestrians: linear between frame k-1 and k (held where one end is missing)
        cur = rec.ped_positions[k]
        prev = rec.ped_positions[k - 1] if k > 0 else cur
        for j, pid in enumerate(rec.ped_ids.tolist()):
            if j not in self._peds or not np.all(np.isfinite(cur[j])):
                continue
            p0 = prev[j] if np.all(np.isfinite(prev[j])) else cur[j]
            for t, cmds in frames:
                w = (t - t_prev) / (t_k - t_prev) if t_k > t_prev else 1.0
                x, y = (1 - w) * p0 + w * cur[j]
                cmds.append(_transform(f"{ROOT}/peds/p{pid}", sc.translation(x, y, 0.0)))
        for rid, track in rec.robots.items():
            base = f"{ROOT}/robots/{sc.safe_id(rid)}"
            state = states.get(rid)
            if self.robot is not None and state is not None and len(state[0]):
                qt, qpos = np.asarray(state[0], dtype=float), np.atleast_2d(state[1])
                idx = np.clip(np.searchsorted(qt, sample_t), 0, len(qt) - 1)
                poses = self.robot.body_poses(qpos[idx])
                for (_, cmds), pose in zip(frames, poses, strict=True):
                    for b in self.robot.geom_bodies:
                        path = f"{base}/digit/{self.robot.body_names[b]}"
                        cmds.append(_transform(path, pose_matrix(pose[b, :3], pose[b, 3:])))
                continue
            xy, yaw = np.asarray(track.com[k], dtype=float), float(track.heading[k])
            if not np.all(np.isfinite(xy)):
                continue
            yaw = yaw if np.isfinite(yaw) else 0.0
            t0, xy0, yaw0 = self._last.get(rid, (t_prev, xy, yaw))
            self._last[rid] = (t_k, xy, yaw)
            dyaw = wrap_angle(np.asarray(yaw - yaw0))  # numpy's sin/cos, as before
            body = f"{base}/digit" if self.robot is not None else f"{base}/marker"
            for t, cmds in frames:
                w = (t - t0) / (t_k - t0) if t_k > t0 else 1.0
                p = (1 - w) * xy0 + w * xy
                cmds.append(_transform(body, sc.yaw_matrix(p[0], p[1], 0.0, yaw0 + w * dyaw)))
        return frames

    # -- worker --------------------------------------------------------------------------
    def _run(self) -> None:
        anchor: tuple[float, float] | None = None  # (wall, sim) of the playback clock
        while True:
            item = self._queue.get()
            try:
                if item is None:
                    return
                statics, frames = item
                for cmd in statics:
                    self.server.send(cmd)
                for i, (t, cmds) in enumerate(frames):
                    if self.realtime:
                        now = time.monotonic()
                        if anchor is None or (i == 0 and now > anchor[0] + (t - anchor[1])):
                            anchor = (now, t)  # late (or first): play this step from now
                        wait = anchor[0] + (t - anchor[1]) - now
                        if wait > 0:
                            time.sleep(wait)
                    for cmd in cmds:
                        self.server.send(cmd)
            except BaseException as exc:  # surfaced by the next update()/flush()
                self._error = exc
            finally:
                self._queue.task_done()
