"""Record any rollout of the env, whoever drives it, as a ``crowdsim run`` would write it.

:class:`EpisodeRecorder` streams an episode's record (pedestrians, robots' CoM, heading,
commanded path, MPC plan, commands, MuJoCo states) frame by frame from a
:class:`~crowdsim.env.CrowdEnv` (:mod:`crowdsim.episode_stream`: to disk when it has a folder),
and :meth:`EpisodeRecorder.write` writes ``episode.npz``,
``metrics.json`` (:func:`crowdsim.metrics.episode_metrics`) and ``playback.html``.
:class:`RecordEpisodes` is the same as a PettingZoo wrapper: every episode stepped through it
goes to ``out_dir/episode_<n>/`` when it ends (or at ``close``).

Example:
    >>> import tempfile, pathlib
    >>> import crowdsim
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> env = RecordEpisodes(crowdsim.parallel_env(max_steps=3), out, playback=False)
    >>> obs, _ = env.reset(seed=0)
    >>> while env.agents:
    ...     obs, *_ = env.step({a: env.action_space(a).sample() for a in env.agents})
    >>> sorted(p.name for p in (out / "episode_0").iterdir())
    ['episode.npz', 'metrics.json']
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
from pettingzoo.utils import BaseParallelWrapper

from crowdsim.episode_stream import PLAN_LEN, EpisodeWriter
from crowdsim.metrics import EpisodeLog, episode_metrics
from crowdsim.recording import PED_AGENT, EpisodeRecord, ped_kinds

STREAM_DIR = "episode.stream"  # an episode's stream, inside its folder until it is written


class EpisodeRecorder:
    """The record of the episode ``env`` is in (call :meth:`start` after each reset and
    :meth:`capture` after each step).

    Frames are streamed (:class:`~crowdsim.episode_stream.EpisodeWriter`): to ``folder`` when
    :meth:`start` gets one (memory then does not grow with the episode), else to memory, one
    frame at a time. ``live=True`` also fills :attr:`record`, a whole-episode record that a live
    viewer reads while it fills (allocated for ``max_steps`` frames at each start).
    """

    def __init__(self, env: Any, live: bool = False) -> None:
        self.env = env
        self.live = live
        self.record: EpisodeRecord | None = None  # the live view's (live=True only)
        self.writer: EpisodeWriter | None = None
        self.frames = 0

    @property
    def active(self) -> bool:
        """Whether an episode is being recorded (started, not yet finished)."""
        return self.writer is not None

    def start(self, folder: Path | None = None) -> None:
        """Start recording the episode the env was just reset into (``folder``: stream it
        there; it is removed when the episode is finished)."""
        if self.writer is not None:
            self.writer.discard()
        env = self.env
        world = env.world
        rids = [a for a in env.possible_agents if a.startswith("digit_")]
        self._rids = rids
        self._dense = {}
        for i, rid in enumerate(rids):
            low = getattr(env.backends[i], "low", None)
            if callable(getattr(low, "take_qpos", None)):
                self._dense[rid] = low
        series = {}
        for rid, low in self._dense.items():
            series[f"robot/{rid}/qpos_times"] = ()
            series[f"robot/{rid}/qpos"] = (int(np.shape(low.sim.qpos)[0]),)
        dt = env.config.step_time
        self.writer = EpisodeWriter(dt, world.crowd.ids.tolist(), rids, folder, series)
        self._ped_radius = np.asarray(world.crowd.radius, float).copy()
        self._obstacles = np.asarray(world.obstacles.all_segments(), float).reshape(-1, 2, 2)
        self._goals = {rid: env.robot_goals[i].copy() for i, rid in enumerate(rids)}
        self._meta = {"source": "crowdsim.recorder", "backends": env.config.backend,
                      "scene": env.scene.name or env.config.scene}  # fmt: skip
        self.record = None
        if self.live:
            rec = EpisodeRecord.empty(dt, env.max_steps, world.crowd.ids, rids)
            rec.ped_radius, rec.obstacles, rec.meta = self._ped_radius, self._obstacles, self._meta
            for rid in rids:
                rec.robots[rid].goal = self._goals[rid]
            self.record = rec
        self.frames = 0
        self._log = EpisodeLog()
        for rid in rids:
            self._log.robot_radius[rid] = env.config.robot_radius
            self._log.goal_tolerance[rid] = env.config.goal_radius
            self._log.mpc_status[rid] = {}
        self._t0 = time.perf_counter()
        self._drain_states()
        self._frame()

    def capture(self) -> None:
        """Record the frame the env's last step reached."""
        if self.writer is None:
            raise RuntimeError("EpisodeRecorder.capture before start")
        if self.env.steps != self.frames or self.frames > self.env.max_steps:
            return  # no new step (or past the episode's frames)
        w = self.writer
        for i, rid in enumerate(self._rids):
            part = w.robot(rid)
            part.planner_path[:] = self.env.commanded_paths[i]
            report = self.env.details(rid).get("backend", {})
            if "v_sag_cmd" in report:
                part.commands[:] = (report["v_sag_cmd"], report["dth_cmd"])
                status = self._log.mpc_status[rid]
                status[report["mpc_status"]] = status.get(report["mpc_status"], 0) + 1
            elif "v_sag_end" in report:
                part.commands[:] = (report["v_sag_end"], report["dtheta"])
            last = getattr(self.env.backends[i], "last", None)
            if last is not None and report:
                plan = np.asarray(last.mpc_footsteps, float).reshape(-1, 2)[:PLAN_LEN]
                part.mpc_footsteps[: plan.shape[0]] = plan
        w.copy_step_to(self.record, self.frames - 1)
        w.commit()
        self._drain_states()
        self._frame()

    def _drain_states(self) -> None:
        for rid, low in self._dense.items():
            times, states = low.take_qpos()
            self.writer.append(f"robot/{rid}/qpos_times", times)
            self.writer.append(f"robot/{rid}/qpos", states)

    def _frame(self) -> None:
        """The positions of the frame the env is at (after reset or a step)."""
        env, w = self.env, self.writer
        world = env.world
        active = world.crowd.active
        w.frame.ped_positions[:] = np.where(active[:, None], world.crowd.position, np.nan)
        kinds = ped_kinds(world, env.scene.replay is not None)
        kinds[env.scene.ped_agents] = PED_AGENT
        w.frame.ped_kind[:] = kinds
        robots = env.robots
        for i, rid in enumerate(self._rids):
            com = getattr(env.backends[i], "com", None)
            w.robot(rid).com[:] = com() if callable(com) else robots.position[i]
            w.robot(rid).heading[()] = robots.heading[i]
        w.copy_positions_to(self.record, self.frames)
        self.frames += 1

    def finish(self) -> tuple[EpisodeRecord, dict[str, Any]]:
        """The record of the frames reached (its per-frame arrays read from the stream), and
        its metrics; the recording stops (the stream's folder is removed by :meth:`write`)."""
        w = self.writer
        if w is None:
            raise RuntimeError("EpisodeRecorder.finish before start")
        w.commit()  # the last frame: its positions (no step taken from it)
        self._drain_states()
        rec = w.record()
        rec.ped_radius, rec.obstacles, rec.meta = self._ped_radius, self._obstacles, self._meta
        n = rec.n_frames
        log = self._log
        log.wall_time = time.perf_counter() - self._t0
        t_end = (n - 1) * rec.dt
        for i, rid in enumerate(rec.robots):
            backend = self.env.backends[i]
            low = getattr(backend, "low", None)
            track = rec.robots[rid]
            track.goal = self._goals[rid]
            track.fell = bool(self.env.robots.fell[i])
            if low is not None:
                fs = np.asarray(low.footsteps, float).reshape(-1, 3)
                track.footsteps = fs[fs[:, 0] <= t_end + 1e-9]
                if low.fall_time is not None:
                    log.fall_time[rid] = float(low.fall_time)
            log.contacts += list(getattr(backend, "contacts", []))
        log.contacts.sort(key=lambda e: (e.time, e.robot, e.ped_id))
        if self._dense:
            from robot.sim import default_model_path

            rec.model_xml = default_model_path().read_text()
        self.writer, self._finished = None, w
        return rec, episode_metrics(rec, log)

    def write(self, out_dir: str | Path, playback: bool = True) -> list[Path]:
        """episode.npz, metrics.json and (``playback``) playback.html into ``out_dir``."""
        rec, metrics = self.finish()
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        try:
            rec.save(out / "episode.npz")
            text = json.dumps(metrics, indent=2, default=_json_default)
            (out / "metrics.json").write_text(text + "\n")
            written = [out / "episode.npz", out / "metrics.json"]
            if playback:
                from crowdsim.render import write_playback

                written.append(write_playback(rec, out / "playback.html"))
        finally:
            self._finished.discard()
        self.record = None
        return written


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return str(value)


class RecordEpisodes(BaseParallelWrapper):
    """Write every episode of the wrapped env to ``out_dir/episode_<n>/`` (see the module)."""

    def __init__(self, env: Any, out_dir: str | Path, playback: bool = True) -> None:
        super().__init__(env)
        self.out_dir = Path(out_dir)
        self.playback = playback
        self.episodes = 0
        self._recorder = EpisodeRecorder(env.unwrapped)

    def reset(self, seed: int | None = None, options: dict | None = None) -> tuple:
        self._flush()
        out = self.env.reset(seed=seed, options=options)
        self._recorder.start(self._folder())
        return out

    def step(self, actions: dict) -> tuple:
        out = self.env.step(actions)
        self._recorder.capture()
        if not self.env.agents:
            self._flush()
        return out

    def _folder(self) -> Path:
        """Where the episode being recorded streams (inside its output folder)."""
        return self.out_dir / f"episode_{self.episodes}" / STREAM_DIR

    def _flush(self) -> None:
        if self._recorder.active:
            self._recorder.write(self.out_dir / f"episode_{self.episodes}", self.playback)
            self.episodes += 1

    def close(self) -> None:
        self._flush()
        super().close()
