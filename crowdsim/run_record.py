"""What :func:`crowdsim.runner.run_episode` keeps while it steps, written as the run goes.

:class:`RunRecord` streams the episode record (:class:`~crowdsim.episode_stream.EpisodeWriter`,
into ``out_dir/episode.stream/`` when there is an output folder), feeds the distance metrics
frame by frame (:class:`~crowdsim.proximity.ProximityMetrics`) and keeps the metrics' log
(timings, MPC statuses). Memory stays bounded by the crowd's size whatever the duration; what
grows with it goes to the files. :meth:`RunRecord.finish` turns whatever frames were reached,
the whole episode or an interrupted part of it, into the record and ``metrics.json``'s dict,
marked ``complete`` or not and why.
"""

from __future__ import annotations

import math
from array import array
from pathlib import Path
from typing import Any

import numpy as np

from crowdsim import robot_backends as rb
from crowdsim.episode_stream import PLAN_LEN, EpisodeWriter
from crowdsim.errors import Terminated
from crowdsim.low_levels import MujocoLowLevel
from crowdsim.metrics import AT_FAULT, EpisodeLog, episode_metrics
from crowdsim.proximity import ProximityMetrics
from crowdsim.recording import EpisodeRecord, ped_kinds

STREAM_DIR = "episode.stream"  # the stream's folder inside out_dir while the run goes


def _segments(world: Any) -> np.ndarray:
    return np.asarray(world.obstacles.all_segments(), float).reshape(-1, 2, 2)


def _fit8(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, float).reshape(-1, 2)
    if a.shape[0] >= PLAN_LEN:
        return a[:PLAN_LEN]
    pad = np.full((PLAN_LEN - a.shape[0], 2), np.nan)
    return np.concatenate([a, pad])


def stop_reason(exc: BaseException, time: float, duration: float) -> str:
    """metrics.json's ``incomplete_reason`` for a run that ``exc`` stopped at ``time`` s."""
    where = f"at {time:g} s of {duration:g} s"
    if isinstance(exc, Terminated):
        return f"terminated (SIGTERM) {where}"
    if isinstance(exc, KeyboardInterrupt):
        return f"interrupted (SIGINT) {where}"
    text = str(exc).splitlines()[0] if str(exc) else ""
    return f"{type(exc).__name__}{': ' + text if text else ''} {where}"


class RunRecord:
    """The record, log and distance metrics of one episode of ``run_episode``.

    ``stacks`` are the robots' stacks in ``rids`` order; ``goals`` (R, 2) their goals;
    ``folder`` where the stream goes (None: memory).
    """

    def __init__(
        self,
        scenario: Any,
        world: Any,
        stacks: list[rb.RobotStack],
        rids: list[str],
        goals: np.ndarray,
        step_time: float,
        folder: Path | None,
    ) -> None:
        self.world = world
        self.stacks = stacks
        self.rids = rids
        self.dataset = scenario.crowd.dataset is not None
        # MuJoCo robots' playback states (50 Hz) go to the stream as they come
        self._dense = {rid: stacks[i].low for i, rid in enumerate(rids)
                       if isinstance(stacks[i].low, MujocoLowLevel)}  # fmt: skip
        series = {}
        for rid, low in self._dense.items():
            series[f"robot/{rid}/qpos_times"] = ()
            series[f"robot/{rid}/qpos"] = (int(np.shape(low.sim.qpos)[0]),)
        self.writer = EpisodeWriter(step_time, world.crowd.ids.tolist(), rids, folder, series)
        self.step_states: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._drain_states()
        self.ped_radius = np.asarray(world.crowd.radius, float).copy()
        self.obstacles = _segments(world)
        self.goals = {rid: np.asarray(goals[i], float).copy() for i, rid in enumerate(rids)}
        self.ground_truth: dict[str, np.ndarray] = {}
        self.model_xml = ""
        self.meta: dict[str, str] = {}
        log = EpisodeLog()
        for i, rid in enumerate(rids):
            log.goal_tolerance[rid] = scenario.robots[i].goal_tolerance
            log.robot_radius[rid] = stacks[i].radius
            log.limits[rid] = stacks[i].limits  # its STL robustness: the envelope it walked
            log.planner_ms[rid] = array("d")  # 8 bytes a step: medians need every value
            log.mpc_ms[rid] = array("d")
            log.mpc_status[rid] = {}
        self.log = log
        self.proximity = ProximityMetrics(
            {rid: (self.goals[rid], log.goal_tolerance[rid], log.robot_radius[rid])
             for rid in rids},
            self.ped_radius,
            step_time,
        )  # fmt: skip
        self.frames = 0  # frames whose positions are complete
        self.live: EpisodeRecord | None = None

    def live_record(self, n_steps: int) -> EpisodeRecord:
        """A whole-episode record the live viewer reads while the run fills it (live view
        only: it holds every frame in memory, as records did before they were streamed)."""
        w = self.writer
        rec = EpisodeRecord.empty(w.dt, n_steps, w.ped_ids.tolist(), self.rids)
        rec.ped_radius, rec.obstacles = self.ped_radius, self.obstacles
        rec.model_xml = self.model_xml
        for rid, track in rec.robots.items():
            track.goal = self.goals[rid]
            track.ground_truth = self.ground_truth.get(rid)
        self.live = rec
        return rec

    # ------------------------------------------------------------------ while stepping

    def _drain_states(self) -> None:
        """Stream the MuJoCo states recorded since the last call; ``step_states`` keeps them
        (with the one before, where the step started) for the live viewer."""
        for rid, low in self._dense.items():
            times, states = low.take_qpos()
            self.writer.append(f"robot/{rid}/qpos_times", times)
            self.writer.append(f"robot/{rid}/qpos", states)
            last = self.step_states.get(rid)
            if last is not None and last[0].shape[0]:
                times = np.r_[last[0][-1:], times]
                states = np.concatenate([last[1][-1:], states])
            self.step_states[rid] = (times, states)

    def frame(self) -> None:
        """The positions of the frame the env is at (after reset or a step)."""
        world, w = self.world, self.writer
        active = world.crowd.active
        w.frame.ped_positions[:] = np.where(active[:, None], world.crowd.position, np.nan)
        w.frame.ped_kind[:] = ped_kinds(world, self.dataset)
        for i, rid in enumerate(self.rids):
            part = w.robot(rid)
            part.com[:] = self.stacks[i].com()
            part.heading[()] = self.stacks[i].state().heading
        self.proximity.add_frame(
            w.frame.ped_positions, {rid: w.robot(rid).com for rid in self.rids}
        )
        w.copy_positions_to(self.live, self.frames)
        self.frames += 1

    def com(self, rid: str) -> np.ndarray:
        """Robot ``rid``'s position in the current frame."""
        return self.writer.robot(rid).com

    def planned(self, rid: str, path: np.ndarray, ms: float) -> None:
        """The planner's path (relative to the robot) in the current frame, and its time."""
        part = self.writer.robot(rid)
        part.planner_path[:] = part.com + path
        self.log.planner_ms[rid].append(ms)

    def stepped(self, alive: list[int]) -> None:
        """After an env step: the commands and MPC plans of the robots that were stepping;
        the current frame is complete (the next one starts)."""
        for i in alive:
            rid = self.rids[i]
            last = self.stacks[i].last
            if last is not None:
                part = self.writer.robot(rid)
                part.commands[:] = (last.v_sag_cmd, last.dth_cmd)
                part.mpc_footsteps[:] = _fit8(last.mpc_footsteps)
                self.log.mpc_ms[rid].append(last.mpc_ms)
                status = self.log.mpc_status[rid]
                status[last.status] = status.get(last.status, 0) + 1
        for i, rid in enumerate(self.rids):
            self.proximity.note_fall(rid, self.stacks[i].low.fall_time)
        self._drain_states()
        self.writer.copy_step_to(self.live, self.writer.committed)
        self.writer.commit()

    # ------------------------------------------------------------------ at the end

    def finish(
        self, wall_time: float, stopped: str | None
    ) -> tuple[EpisodeRecord, dict[str, Any], list[str]]:
        """(record, metrics, notes) of the steps done; ``stopped``: why the run ended before
        its end (None: it is complete)."""
        w = self.writer
        if w.committed < self.frames:  # the last frame's positions are in: it counts
            w.commit()
        self._drain_states()
        rec = w.record()  # with the MuJoCo states (qpos_times, qpos) of the stream
        n = rec.n_frames
        k = n - 1
        log = self.log
        log.wall_time = wall_time
        rec.ped_radius = self.ped_radius
        rec.obstacles = self.obstacles
        rec.model_xml = self.model_xml
        rec.meta = dict(self.meta)
        notes: list[str] = []
        step_time = rec.dt
        for i, rid in enumerate(self.rids):
            stack = self.stacks[i]
            low = stack.low
            track = rec.robots[rid]
            track.goal = self.goals[rid]
            if rid in self.ground_truth:
                track.ground_truth = self.ground_truth[rid][:n]
            track.fell = bool(low.fell)
            fs = np.asarray(low.footsteps, float).reshape(-1, 3)
            track.footsteps = fs[fs[:, 0] <= k * step_time + 1e-9]
            if low.fall_time is not None:
                log.fall_time[rid] = float(low.fall_time)
            log.contacts += stack.contacts
            if stack.errors:
                notes.append(
                    f"{rid}: the MPC raised {len(stack.errors)} time(s) (safe stop each time); "
                    f"first: {stack.errors[0]}"
                )
        log.contacts.sort(key=lambda e: (e.time, e.robot, e.ped_id))
        for i, rid in enumerate(self.rids):  # the playback and the figures mark these
            track = rec.robots[rid]
            track.goal_tolerance = float(log.goal_tolerance[rid])
            track.radius = float(self.stacks[i].radius)
            track.fall_time = float(log.fall_time.get(rid, math.nan))
            track.contacts = np.array(
                [
                    [e.time, e.ped_id, float(e.attribution in AT_FAULT)]
                    for e in log.contacts
                    if e.robot == rid
                ],
                dtype=float,
            ).reshape(-1, 3)
            self.proximity.note_fall(rid, log.fall_time.get(rid))
        metrics = episode_metrics(rec, log, self.proximity)
        if stopped is not None:
            notes.append(f"incomplete: {stopped}; the record and metrics cover {k} steps")
        return rec, metrics, notes
