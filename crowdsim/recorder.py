"""Record any rollout of the env, whoever drives it, as a ``crowdsim run`` would write it.

:class:`EpisodeRecorder` fills an :class:`~crowdsim.recording.EpisodeRecord` (pedestrians,
robots' CoM, heading, commanded path, MPC plan, commands, footsteps) frame by frame from a
:class:`~crowdsim.env.CrowdEnv`, and :meth:`EpisodeRecorder.write` writes ``episode.npz``,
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

from crowdsim.metrics import EpisodeLog, episode_metrics
from crowdsim.recording import PED_AGENT, PED_REACTIVE, PED_REPLAY, EpisodeRecord

PLAN_LEN = 8  # MPC plan points kept per frame (the record's layout)


class EpisodeRecorder:
    """The record of the episode ``env`` is in (call :meth:`start` after each reset and
    :meth:`capture` after each step)."""

    def __init__(self, env: Any) -> None:
        self.env = env
        self.record: EpisodeRecord | None = None
        self.frames = 0

    def start(self) -> None:
        env = self.env
        world = env.world
        rids = [a for a in env.possible_agents if a.startswith("digit_")]
        rec = EpisodeRecord.empty(env.config.step_time, env.max_steps, world.crowd.ids, rids)
        rec.ped_radius = np.asarray(world.crowd.radius, float).copy()
        rec.obstacles = np.asarray(world.obstacles.all_segments(), float).reshape(-1, 2, 2)
        goals = env.robot_goals
        for i, rid in enumerate(rids):
            rec.robots[rid].goal = goals[i].copy()
        rec.meta = {"source": "crowdsim.recorder", "backends": env.config.backend,
                    "scene": env.config.scene}  # fmt: skip
        self.record, self.frames = rec, 0
        self._log = EpisodeLog()
        for rid in rids:
            self._log.robot_radius[rid] = env.config.robot_radius
            self._log.goal_tolerance[rid] = env.config.goal_radius
            self._log.mpc_status[rid] = {}
        self._t0 = time.perf_counter()
        self._frame(0)

    def capture(self) -> None:
        """Record the frame the env's last step reached."""
        if self.record is None:
            raise RuntimeError("EpisodeRecorder.capture before start")
        k = self.env.steps
        if k >= self.record.n_frames:
            return
        rec = self.record
        for i, rid in enumerate(rec.robots):
            track = rec.robots[rid]
            track.planner_path[k - 1] = self.env.commanded_paths[i]
            report = self.env.details(rid).get("backend", {})
            if "v_sag_cmd" in report:
                track.commands[k - 1] = (report["v_sag_cmd"], report["dth_cmd"])
                status = self._log.mpc_status[rid]
                status[report["mpc_status"]] = status.get(report["mpc_status"], 0) + 1
            elif "v_sag_end" in report:
                track.commands[k - 1] = (report["v_sag_end"], report["dtheta"])
            last = getattr(self.env.backends[i], "last", None)
            if last is not None and report:
                plan = np.asarray(last.mpc_footsteps, float).reshape(-1, 2)[:PLAN_LEN]
                track.mpc_footsteps[k - 1, : plan.shape[0]] = plan
        self._frame(k)

    def _frame(self, k: int) -> None:
        env, rec = self.env, self.record
        world = env.world
        active = world.crowd.active
        rec.ped_positions[k] = np.where(active[:, None], world.crowd.position, np.nan)
        kinds = np.full(world.crowd.n, PED_REACTIVE, np.int8)
        reactive = getattr(world.model, "is_reactive", None)
        if env.config.is_dataset and reactive is not None:
            kinds = np.where(np.asarray(reactive, bool), PED_REACTIVE, PED_REPLAY).astype(np.int8)
        kinds[env.scene.ped_agents] = PED_AGENT
        rec.ped_kind[k] = kinds
        states = env.robot_states
        for i, rid in enumerate(rec.robots):
            com = getattr(env.backends[i], "com", None)
            rec.robots[rid].com[k] = com() if callable(com) else states[i, :2]
            rec.robots[rid].heading[k] = states[i, 2]
        self.frames = k + 1

    def finish(self) -> tuple[EpisodeRecord, dict[str, Any]]:
        """The record trimmed to the frames reached, and its metrics."""
        rec = self.record
        n = self.frames
        for track in rec.robots.values():
            for name in ("com", "heading", "planner_path", "mpc_footsteps", "commands"):
                setattr(track, name, getattr(track, name)[:n])
        rec.times, rec.ped_kind = rec.times[:n], rec.ped_kind[:n]
        rec.ped_positions = rec.ped_positions[:n]
        log = self._log
        log.wall_time = time.perf_counter() - self._t0
        t_end = (n - 1) * rec.dt
        for i, rid in enumerate(rec.robots):
            backend = self.env.backends[i]
            low = getattr(backend, "low", None)
            track = rec.robots[rid]
            track.fell = bool(self.env.robot_states[i, 5] > 0.5)
            if low is not None:
                fs = np.asarray(low.footsteps, float).reshape(-1, 3)
                track.footsteps = fs[fs[:, 0] <= t_end + 1e-9]
                if low.fall_time is not None:
                    log.fall_time[rid] = float(low.fall_time)
                if hasattr(low, "qpos_times"):
                    track.qpos_times = np.asarray(low.qpos_times, float)
                    track.qpos = np.asarray(low.qpos, float)
            log.contacts += list(getattr(backend, "contacts", []))
        log.contacts.sort(key=lambda e: (e.time, e.robot, e.ped_id))
        if any(t.qpos is not None for t in rec.robots.values()):
            from robot.sim import default_model_path

            rec.model_xml = default_model_path().read_text()
        return rec, episode_metrics(rec, log)

    def write(self, out_dir: str | Path, playback: bool = True) -> list[Path]:
        """episode.npz, metrics.json and (``playback``) playback.html into ``out_dir``."""
        rec, metrics = self.finish()
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        rec.save(out / "episode.npz")
        text = json.dumps(metrics, indent=2, default=_json_default)
        (out / "metrics.json").write_text(text + "\n")
        written = [out / "episode.npz", out / "metrics.json"]
        if playback:
            from crowdsim.render import write_playback

            written.append(write_playback(rec, out / "playback.html"))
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
        self._recorder.start()
        return out

    def step(self, actions: dict) -> tuple:
        out = self.env.step(actions)
        self._recorder.capture()
        if not self.env.agents:
            self._flush()
        return out

    def _flush(self) -> None:
        if self._recorder.record is not None:
            self._recorder.write(self.out_dir / f"episode_{self.episodes}", self.playback)
            self.episodes += 1

    def close(self) -> None:
        self._flush()
        super().close()
