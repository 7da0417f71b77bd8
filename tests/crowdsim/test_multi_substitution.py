"""Several robots in one dataset replay: each takes over its own pedestrian (issue 22)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from crowdsim.errors import UserError
from crowdsim.runner import run_episode
from crowdsim.scenario import load_scenario

ROBOT = "{substitute: %s, backend: lip, planner: {name: straight}}"


def _walk(tmp_path: Path) -> Path:
    """Four pedestrians walking east 3 m apart at 1 m/s; 4 enters at frame 100."""
    lines = []
    for k in range(40):
        for pid, y in ((1, 0.0), (2, 3.0), (3, 6.0), (4, -3.0)):
            if pid == 4 and k < 10:
                continue
            lines.append(f"{10 * k}\t{pid}.0\t{0.4 * k:.2f}\t{y:.2f}")
    path = tmp_path / "walk.txt"
    path.write_text("\n".join(lines) + "\n")
    return path


def _scenario(tmp_path: Path, substitute: str, robots: list[str], extra: str = "") -> Path:
    _walk(tmp_path)
    text = (
        "version: 1\nname: walk\nduration: 2.0\n"
        f"crowd:\n  dataset:\n    files: [walk.txt]\n    substitute: {substitute}\n{extra}"
        "robots:\n" + "".join(f"  - {r}\n" for r in robots)
    )
    (tmp_path / "s.yaml").write_text(text)
    return tmp_path / "s.yaml"


def test_two_robots_take_over_the_pedestrians_they_name(tmp_path: Path) -> None:
    sc = load_scenario(_scenario(tmp_path, "[1, 3]", [ROBOT % 3, ROBOT % "true"]))
    res = run_episode(sc)
    robots = res.metrics["robots"]
    assert robots["digit_0"]["substituted_id"] == 3
    assert robots["digit_1"]["substituted_id"] == 1
    assert set(res.record.ped_ids.tolist()) == {2, 4}  # both taken out of the replay
    # both take over after their pedestrian's first 8 frames (frame 70), together
    assert res.record.robots["digit_0"].com[0] == pytest.approx([2.8, 6.0])
    assert res.record.robots["digit_1"].com[0] == pytest.approx([2.8, 0.0])
    for rid, y in (("digit_0", 6.0), ("digit_1", 0.0)):
        gt = res.record.robots[rid].ground_truth
        assert gt[1] == pytest.approx([3.2, y])  # its own pedestrian's track
        assert robots[rid]["ade"] is not None and robots[rid]["fde"] is not None


def test_robots_start_together_at_the_latest_observed_start(tmp_path: Path) -> None:
    """Pedestrian 4 enters at frame 100: its 8 observed frames end at 170, where pedestrian
    1 (recorded since frame 0) is taken over too, with the 7 frames before as its past."""
    from dataclasses import replace

    from crowdsim.env import CrowdEnv
    from crowdsim.scenario_scene import scenario_env_config, scenario_scene

    sc = load_scenario(_scenario(tmp_path, "[1, 4]", [ROBOT % "true", ROBOT % "true"]))
    res = run_episode(sc)
    assert res.record.robots["digit_0"].com[0] == pytest.approx([6.8, 0.0])
    assert res.record.robots["digit_1"].com[0] == pytest.approx([6.8, -3.0])
    # the observation of each robot holds its pedestrian's past
    cfg = replace(scenario_env_config(sc, 0, 5), backend="lip_direct")
    obs, _ = CrowdEnv(cfg, scene=scenario_scene(sc, 0, 5)).reset(seed=0)
    walked = np.arange(-7, 1)[:, None] * np.array([0.4, 0.0])
    for rid in ("digit_0", "digit_1"):
        assert obs[rid]["ego_past"] == pytest.approx(walked, abs=1e-6)
    # each sees the other robot among its neighbours, with its past
    rel = np.array([0.0, -3.0])
    neigh, mask = obs["digit_0"]["neighbours"], obs["digit_0"]["neighbour_mask"]
    assert np.isclose(neigh[mask[:, -1] > 0, -1], rel, atol=1e-5).all(axis=1).any()


def test_a_robot_substituting_nobody_removes_nobody(tmp_path: Path) -> None:
    walker = "{start: [0, 12], goal: [5, 12], backend: lip, planner: {name: straight}}"
    robots = [ROBOT % "true", walker]
    sc = load_scenario(_scenario(tmp_path, "2", robots))
    res = run_episode(sc)
    assert set(res.record.ped_ids.tolist()) == {1, 3, 4}
    assert res.metrics["robots"]["digit_1"]["substituted_id"] is None
    assert res.metrics["robots"]["digit_1"]["ade"] is None
    assert res.record.robots["digit_1"].com[0] == pytest.approx([0.0, 12.0])
    # with no substitution at all the replay starts at the recording's first frame
    sc = load_scenario(_scenario(tmp_path, "null", [robots[1]]))
    res = run_episode(sc)
    assert set(res.record.ped_ids.tolist()) == {1, 2, 3, 4}
    assert res.record.ped_positions[0, 0] == pytest.approx([0.0, 0.0])


def test_random_n_draws_co_recorded_pedestrians_with_the_seed(tmp_path: Path) -> None:
    from crowdsim.data.reader import read_tracks
    from crowdsim.scenario_tracks import random_substitutes

    # long walks: 30 frames, 12 m (the draw keeps tracks of 8 s and 6 m)
    lines = [f"{10 * k}\t{pid}.0\t{0.4 * k:.2f}\t{3.0 * pid:.2f}"
             for k in range(30) for pid in range(1, 6)]  # fmt: skip
    (tmp_path / "long.txt").write_text("\n".join(lines) + "\n")
    tracks = read_tracks(tmp_path / "long.txt")
    draws = [random_substitutes(tracks, seed, 3) for seed in range(6)]
    assert draws == [random_substitutes(tracks, seed, 3) for seed in range(6)]
    assert all(len(set(d)) == 3 and set(d) <= {1, 2, 3, 4, 5} for d in draws)
    assert len({tuple(d) for d in draws}) > 1
    with pytest.raises(UserError, match="no 6 tracks"):
        random_substitutes(tracks, 0, 6)


@pytest.mark.parametrize(
    ("substitute", "robots", "message"),
    [
        ("[1, 3]", [ROBOT % "true"], "names 2 pedestrian"),
        ("[1, 3]", [ROBOT % 2, ROBOT % "true"], "robots\\[0\\].substitute 2 is not in"),
        ("[1, 3]", [ROBOT % 1, ROBOT % 1], "same pedestrian"),
        ("[1, 1]", [ROBOT % "true", ROBOT % "true"], "twice"),
        ("{random: 2}", [ROBOT % 1, ROBOT % "true"], "pedestrians are drawn"),
        ("all", [ROBOT % "true", ROBOT % "true"], "exactly one robot"),
    ],
)
def test_bad_substitutions_are_one_line(tmp_path: Path, substitute, robots, message) -> None:
    with pytest.raises(UserError, match=message):
        load_scenario(_scenario(tmp_path, substitute, robots))


def test_substitute_all_is_a_sweep_not_a_run(tmp_path: Path) -> None:
    sc = load_scenario(_scenario(tmp_path, "all", [ROBOT % "true"]))
    with pytest.raises(UserError, match="crowdsim sweep"):
        run_episode(sc)


def test_substitute_all_expands_into_one_task_per_pedestrian(tmp_path: Path) -> None:
    from crowdsim.sweep.tasks import expand_tasks

    path = _scenario(tmp_path, "all", [ROBOT % "true"])
    tasks = expand_tasks([path], seeds=[0, 1])
    subs = sorted({t.spec.crowd.dataset.substitute for t in tasks})
    assert subs == [1, 2, 3, 4] and len(tasks) == 8  # every track fits, each with 2 seeds
    assert len({t.task_id for t in tasks}) == 8 and len({t.group for t in tasks}) == 1
    res = run_episode(tasks[0].spec, seed=tasks[0].seed)
    assert res.metrics["robots"]["digit_0"]["substituted_id"] == subs[0]
