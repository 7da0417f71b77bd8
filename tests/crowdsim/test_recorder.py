"""Any rollout of the env is written as a `crowdsim run` writes its episode."""

from __future__ import annotations

import json

import numpy as np

import crowdsim
from crowdsim.recorder import RecordEpisodes
from crowdsim.recording import EpisodeRecord


def test_record_episodes_writes_the_run_outputs(tmp_path) -> None:
    env = RecordEpisodes(crowdsim.parallel_env(n_pedestrians=6, max_steps=5), tmp_path)
    for seed in (0, 1):
        obs, _ = env.reset(seed=seed)
        while env.agents:
            goal = obs["digit_0"]["goal"]
            path = np.linspace(0.3, 2.4, 8)[:, None] * goal / np.linalg.norm(goal)
            obs, *_ = env.step({"digit_0": path.astype(np.float32)})
    env.close()
    for k in (0, 1):
        out = tmp_path / f"episode_{k}"
        assert {p.name for p in out.iterdir()} == {"episode.npz", "metrics.json", "playback.html"}
        rec = EpisodeRecord.load(out / "episode.npz")
        metrics = json.loads((out / "metrics.json").read_text())
        assert rec.n_frames == 6 and metrics["steps"] == 5
        track = rec.robots["digit_0"]
        assert np.isfinite(track.com).all() and np.isfinite(track.planner_path[:5]).all()
        assert np.isfinite(track.commands[:5]).all() and track.footsteps.shape[0] >= 4
        assert "path_length" in metrics["robots"]["digit_0"]


def test_a_hand_built_replay_scene_is_recorded_as_a_replay(tmp_path) -> None:
    """The recording's pedestrian kinds and scene name come from the Scene the env runs, not
    from the config's default scene."""
    from crowdsim.data.reader import tracks_from_rows
    from crowdsim.env import CrowdEnv
    from crowdsim.env_config import EnvConfig
    from crowdsim.recording import PED_REPLAY
    from crowdsim.scene_builders import replay_scene

    rows = np.array([(10 * k, pid, 0.4 * k, 3.0 * pid) for k in range(12) for pid in (1, 2, 3)])
    scene = replay_scene(tracks_from_rows(rows), substitutes=[1], max_steps=3, name="walk")
    env = RecordEpisodes(CrowdEnv(EnvConfig(backend="lip_direct"), scene=scene), tmp_path,
                         playback=False)  # fmt: skip
    env.reset(seed=0)
    while env.agents:
        env.step({"digit_0": np.zeros((8, 2), np.float32)})
    env.close()
    rec = EpisodeRecord.load(tmp_path / "episode_0" / "episode.npz")
    assert rec.meta["scene"] == "walk" and rec.n_frames == 4
    assert (rec.ped_kind == PED_REPLAY).all()
