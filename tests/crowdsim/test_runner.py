"""The coupled runner and `crowdsim run`: reproducibility, outputs, errors, atomic output."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from crowdsim.cli import main
from crowdsim.recording import EpisodeRecord
from crowdsim.runner import run_episode
from crowdsim.scenario import builtin_scenario_path, load_scenario

STRAIGHT = "robots.0.planner={name: straight}"
TIMING = {"wall_time", "real_time_factor", "planner_ms", "mpc_ms"}


def demo(*overrides: str):
    return load_scenario(builtin_scenario_path("demo"), [STRAIGHT, *overrides])


def strip_timing(value):
    if isinstance(value, dict):
        return {k: strip_timing(v) for k, v in value.items() if k not in TIMING}
    return value


def test_seeded_runs_are_reproducible_bitwise() -> None:
    sc = demo("duration=3")
    a = run_episode(sc, seed=4, backend="lip")
    b = run_episode(sc, seed=4, backend="lip")
    c = run_episode(sc, seed=5, backend="lip")
    assert strip_timing(a.metrics) == strip_timing(b.metrics)
    assert np.array_equal(a.record.ped_positions, b.record.ped_positions, equal_nan=True)
    ta, tb = a.record.robots["digit_0"], b.record.robots["digit_0"]
    for name in ("com", "heading", "planner_path", "mpc_footsteps", "commands"):
        assert np.array_equal(getattr(ta, name), getattr(tb, name), equal_nan=True), name
    assert not np.array_equal(a.record.ped_positions, c.record.ped_positions, equal_nan=True)


def test_record_and_metrics_are_complete(tmp_path: Path) -> None:
    res = run_episode(demo(), seed=0, backend="lip", duration=2.0, out_dir=tmp_path)
    rec = res.record
    assert rec.n_frames == 6 and rec.ped_positions.shape == (6, 16, 2)
    track = rec.robots["digit_0"]
    assert np.isfinite(track.com).all() and np.isfinite(track.commands[:-1]).all()
    assert np.isfinite(track.planner_path[:-1]).all() and np.isfinite(track.mpc_footsteps[0]).all()
    assert track.footsteps.shape[1] == 3 and len(track.footsteps) == 5
    assert rec.obstacles.shape[1:] == (2, 2) and len(rec.obstacles) == 4  # the flow's walls
    m = res.metrics["robots"]["digit_0"]
    for key in (
        "success", "time_to_goal", "path_length", "collisions", "min_distance",
        "personal_space_intrusions", "falls", "stl_robustness_velocity",
        "stl_robustness_heading", "ade", "fde", "jerk", "planner_ms", "mpc_ms",
    ):  # fmt: skip
        assert key in m, key
    assert res.metrics["real_time_factor"] > 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert {
        "metrics.json",
        "episode.npz",
        "scenario.yaml",
        "trajectory.png",
        "commands.png",
    } <= set(names)
    assert "playback.html" in names
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["robots"]["digit_0"]["path_length"] == pytest.approx(m["path_length"])
    back = EpisodeRecord.load(tmp_path / "episode.npz")
    assert np.array_equal(back.robots["digit_0"].com, track.com)
    again = load_scenario(tmp_path / "scenario.yaml")
    assert again.robots[0].planner.name == "straight"


def test_mujoco_backend_short_run() -> None:
    res = run_episode(demo(), seed=0, backend="mujoco", duration=2.0)
    track = res.record.robots["digit_0"]
    assert track.qpos is not None and track.qpos.shape[0] == track.qpos_times.shape[0]
    assert track.qpos_times[-1] == pytest.approx(2.0)
    assert res.record.model_xml.startswith("<")
    assert not track.fell and track.com[-1, 0] > track.com[0, 0]
    assert res.metrics["robots"]["digit_0"]["falls"] == 0


def test_two_robots_each_get_a_stack() -> None:
    sc = load_scenario(
        Path(__file__).parents[2] / "scenarios" / "two_robots.yaml",
        [STRAIGHT, "robots.1.planner={name: straight}", "robots.1.backend=mujoco"],
    )
    res = run_episode(sc, duration=1.6)
    assert sorted(res.metrics["robots"]) == ["digit_0", "digit_1"]
    assert res.metrics["backends"] == {"digit_0": "lip", "digit_1": "mujoco"}
    assert res.record.robots["digit_1"].qpos is not None
    assert res.record.robots["digit_0"].qpos is None
    a, b = (res.record.robots[r].com for r in ("digit_0", "digit_1"))
    assert np.linalg.norm(a[-1] - b[-1]) > 0.5


# --- the CLI ----------------------------------------------------------------------------

BAD = {
    "unknown key": ("robots.0.speed=2", "robots[0].speed: unknown key"),
    "wrong type": ("duration=soon", "duration: got 'soon'"),
    "bad mpc setting": ("", "mpc.params: MpcConfig.max_iter 2.5: must be an integer >= 1"),
    "goal inside an obstacle": (
        "obstacles=[{kind: box, center: [10.5, 10.5], size: [2, 2]}]",
        "robots[0].goal",
    ),
}


def write_bad(tmp_path: Path, case: str) -> Path:
    text = builtin_scenario_path("demo").read_text()
    text = text.replace(
        "    planner: {name: cvae, checkpoint: zara1_stl}", "    planner: {name: straight}"
    )
    text = text.replace("      - {kind: crossing, count: 16}", "      - {kind: crossing, count: 4}")
    if case == "unknown key":
        text = text.replace("    backend: mujoco", "    backend: mujoco\n    speed: 2")
    elif case == "wrong type":
        text = re.sub(r"^duration: .*$", "duration: soon", text, flags=re.MULTILINE)
    elif case == "bad mpc setting":
        text = text.replace(
            "    backend: mujoco", "    backend: mujoco\n    mpc: {params: {max_iter: 2.5}}"
        )
    elif case == "goal inside an obstacle":
        text += "obstacles:\n  - {kind: box, center: [10.5, 10.5], size: [2.0, 2.0]}\n"
        text = text.replace("    backend: mujoco", "    backend: mujoco\n    start: [1.5, 1.5]\n"
                            "    goal: [10.5, 10.5]")  # fmt: skip
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("case", [*BAD, "missing file"])
def test_bad_scenario_one_line_exit_2_no_output(tmp_path: Path, case: str, capsys) -> None:
    path = tmp_path / "nope.yaml" if case == "missing file" else write_bad(tmp_path, case)
    out = tmp_path / "out"
    code = main(["run", str(path), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert err.count("\n") == 0 and "Traceback" not in err
    assert err.startswith("crowdsim run: error: ")
    expected = "scenario file not found" if case == "missing file" else BAD[case][1]
    assert expected in err
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [] if case == "missing file" else ["bad.yaml"]
    )


def test_cli_run_never_overwrites_and_leaves_no_partial_dir(tmp_path: Path, capsys, monkeypatch):
    out = tmp_path / "run"
    out.mkdir()
    (out / "mine.txt").write_text("keep me")
    args = ["run", "--set", STRAIGHT, "--backend", "lip", "--duration", "1.2", "--out", str(out)]
    assert main([*args, "--quiet"]) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert (out / "mine.txt").read_text() == "keep me"

    import crowdsim.runner as runner

    def broken(*a, **k):
        raise RuntimeError("simulated crash")

    monkeypatch.setattr(runner, "run_episode", broken)
    with pytest.raises(RuntimeError):
        main([*args, "--force", "--quiet"])
    assert (out / "mine.txt").read_text() == "keep me"  # the old output survives a failure
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no partial folder left
    monkeypatch.undo()

    assert main([*args, "--force", "--quiet"]) == 0
    names = {p.name for p in out.iterdir()}
    assert "mine.txt" not in names and "metrics.json" in names and "episode.npz" in names
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_replay_of_a_user_file_from_a_start_frame(tmp_path: Path) -> None:
    lines = []
    for k in range(40):  # three pedestrians walking east, 2 m apart, 1 m/s
        for pid, y in ((1, 0.0), (2, 2.0), (3, 4.0)):
            if pid == 3 and k < 10:
                continue  # pedestrian 3 enters at frame 100
            lines.append(f"{10 * k}\t{pid}.0\t{0.4 * k:.2f}\t{y:.2f}")
    (tmp_path / "walk.txt").write_text("\n".join(lines) + "\n")
    (tmp_path / "s.yaml").write_text(
        "version: 1\nname: walk\nduration: 2.0\n"
        "crowd:\n  dataset:\n    files: [walk.txt]\n    start_frame: 100\n    substitute: 2\n"
        "robots:\n  - {substitute: true, backend: lip, planner: {name: straight}}\n"
    )
    res = run_episode(load_scenario(tmp_path / "s.yaml", ["crowd.dataset.observed=false"]))
    assert res.metrics["substituted_id"] == 2
    track = res.record.robots["digit_0"]
    assert track.com[0] == pytest.approx([4.0, 2.0])  # pedestrian 2 at frame 100
    assert track.ground_truth[1] == pytest.approx([4.4, 2.0])
    assert set(res.record.ped_ids.tolist()) == {1, 3}
    assert res.metrics["robots"]["digit_0"]["ade"] is not None
    # observed (default): the robot takes over after the pedestrian's first 8 frames
    res = run_episode(load_scenario(tmp_path / "s.yaml"))
    track = res.record.robots["digit_0"]
    assert track.com[0] == pytest.approx([6.8, 2.0])  # frame 170 = 100 + 7 frames
    assert track.ground_truth[1] == pytest.approx([7.2, 2.0])


def test_dataset_scene_rejects_what_the_env_cannot_replay(tmp_path: Path) -> None:
    from crowdsim.errors import UserError

    (tmp_path / "walk.txt").write_text("0 1 0 0\n10 1 0.4 0\n")
    (tmp_path / "s.yaml").write_text(
        "version: 1\nname: walk\ncrowd:\n  dataset: {files: [walk.txt], substitute: auto}\n"
        "  reactive: {flows: [{kind: crossing, count: 4}]}\n"
        "robots:\n  - {substitute: true, planner: {name: straight}}\n"
        "  - {planner: {name: straight}}\n"
    )
    # a robot of a replay takes its start from a pedestrian or from the file, never a flow's
    with pytest.raises(UserError, match="robots\\[1\\] in a crowd.dataset scene needs"):
        load_scenario(tmp_path / "s.yaml")


def test_random_substitute_is_seeded_and_keeps_clear_starts(tmp_path: Path) -> None:
    from crowdsim.scenario_tracks import random_substitute

    lines = []
    for k in range(30):
        for pid, y in ((1, 0.0), (2, 2.0), (3, 4.0), (4, 4.3)):  # 4 walks beside 3
            lines.append(f"{10 * k} {pid} {0.4 * k:.2f} {y:.2f}")
    lines += [f"{10 * k} 5 0.0 {8 + 0.01 * k:.2f}" for k in range(30)]  # 5 stands still
    path = tmp_path / "t.txt"
    path.write_text("\n".join(lines) + "\n")
    drawn = [random_substitute(path, s) for s in range(20)]
    assert set(drawn) == {1, 2}  # 3 and 4 start 0.3 m apart; 5 does not travel
    assert drawn == [random_substitute(path, s) for s in range(20)]


def test_mpc_and_limits_by_name_from_the_scenario() -> None:
    from crowdsim.runner import _limits_for, _mpc_config

    sc = demo(
        "robots.0.mpc={name: rti, horizon: 6, limits: {v_sag_max: 1.5}, params: {gamma: 0.5}}"
    )
    cfg = _mpc_config(sc.robots[0])
    assert cfg.rti and cfg.horizon == 6 and cfg.gamma == 0.5
    assert _limits_for(sc.robots[0]).v_sag_max == 1.5
    from robot.limits import DEFAULT_LIMITS

    assert _limits_for(demo().robots[0]) == DEFAULT_LIMITS  # robot/limits.py otherwise


@pytest.mark.parametrize("name", ["published", "measured", "region"])
def test_an_envelope_by_name_reaches_the_mpc_planner_env_and_metrics(name: str) -> None:
    """robots.N.mpc.limits.envelope names robot/limits.py's envelope: the MPC, the planner's
    envelope, the env's STL terms and the robot's STL metrics all take it (the other
    mpc.limits keys go over it)."""
    from crowdsim.env import CrowdEnv
    from crowdsim.metrics import _stl
    from crowdsim.runner import _limits_for, make_planner
    from crowdsim.scenario_scene import scenario_env_config
    from robot.limits import envelope

    sc = demo(f"robots.0.mpc.limits={{envelope: {name}}}")
    lim = envelope(name)
    assert _limits_for(sc.robots[0]) is lim
    over = _limits_for(demo(f"robots.0.mpc.limits={{envelope: {name}, v_sag_max: 0.5}}").robots[0])
    assert over.v_sag_max == 0.5 and over.dth_bound == lim.dth_bound
    assert make_planner(sc.robots[0].planner, limits=lim).limits is lim
    cfg = scenario_env_config(sc, 0, 4)
    assert cfg.envelope == name
    assert CrowdEnv(cfg).limits is lim
    # a straight walk at 1.1 m/s breaks both boxes (0.675, 1.0) and keeps the region (1.3)
    t = np.arange(12) * 0.4
    com = np.column_stack([1.1 * t, np.zeros_like(t)])
    rho_vel, _ = _stl(com, np.zeros_like(t), lim)
    assert (rho_vel > 0) == (lim.v_sag_max > 1.1)


def test_change_bounds_of_another_envelope_go_over_the_box() -> None:
    """robots.N.mpc.limits.change_bounds: region gives the envelope the region's bounds on the
    change of turn and lateral commands per step (the box's other bounds stay), which the
    MPC keeps as rows; mpc.params.change_rows: slack holds them only in CBF slack."""
    from crowdsim.runner import _limits_for, _make_stack, _mpc_config
    from robot.limits import MEASURED, REGION

    sc = demo(
        "robots.0.mpc.limits={envelope: measured, change_bounds: region}",
        "robots.0.mpc.params={change_rows: slack}",
    )
    lim = _limits_for(sc.robots[0])
    assert lim.dth_change_bound == REGION.dth_change_bound
    assert lim.v_lat_change_bound == REGION.v_lat_change_bound
    assert lim.v_sag_max == MEASURED.v_sag_max and lim.dth_bound is None
    assert _mpc_config(sc.robots[0]).change_rows == "slack"
    stack = _make_stack(sc.robots[0], "digit_0", "lip", 0, sc)
    assert stack.mpc.limits.dth_change_bound == REGION.dth_change_bound


def test_an_unknown_envelope_is_one_line_naming_the_choices() -> None:
    from crowdsim.errors import UserError

    with pytest.raises(UserError, match="published.*measured.*region") as err:
        demo("robots.0.mpc.limits={envelope: fast}")
    assert "\n" not in str(err.value).strip()


def test_mpc_params_of_every_kind_reach_the_planner() -> None:
    """Whole numbers, flags, names and weight lists from the YAML arrive with their types
    (OSQP and the SQP loop take C ints: a 300 read as 300.0 used to end in a TypeError)."""
    from crowdsim.runner import _mpc_config

    sc = demo(
        "robots.0.mpc={params: {max_iter: 5, osqp_max_iter: 200.0, osqp_polish: false, "
        "restarts: never, running_weights: [10, 10, 2, 1]}}"
    )
    cfg = _mpc_config(sc.robots[0])
    assert cfg.max_iter == 5 and isinstance(cfg.osqp_max_iter, int) and cfg.osqp_max_iter == 200
    assert cfg.osqp_polish is False and cfg.restarts == "never"
    assert cfg.running_weights == (10.0, 10.0, 2.0, 1.0)
    from robot.mpc import StepPlanner

    StepPlanner(cfg)  # sets OSQP up with them


RANKING_PLANNER = """
import numpy as np

CALLS = []


class Ranking:
    selections = ("all", "best_of_k")

    def plan(self, observation, samples=1, seed=0, select="all"):
        CALLS.append((samples, select))
        k = 1 if select == "best_of_k" else samples
        path = 0.1 * np.arange(1, 9)[:, None] * np.array([1.0, 0.0])
        return np.broadcast_to(path, (len(observation["goal"]), k, 8, 2)).astype(np.float32)
"""


def test_best_of_k_is_one_ranked_call_per_step(tmp_path: Path, monkeypatch) -> None:
    import importlib

    (tmp_path / "ranking_planner_mod.py").write_text(RANKING_PLANNER)
    monkeypatch.syspath_prepend(str(tmp_path))
    spec = "robots.0.planner={name: 'ranking_planner_mod:Ranking', samples: 4, select: best_of_k}"
    run_episode(load_scenario(builtin_scenario_path("demo"), [spec]), duration=0.8, backend="lip")
    assert importlib.import_module("ranking_planner_mod").CALLS == [(4, "best_of_k")] * 2


def test_walker_settings_reach_the_mujoco_controller() -> None:
    """robots.N.walker: WalkerParams' settings over the defaults (robot.gait.walker_params);
    the mujoco backend's DigitSim walks with them; an unknown name or a bad value is one line
    naming the allowed settings."""
    from crowdsim.errors import UserError
    from crowdsim.runner import _make_stack

    sc = demo("robots.0.walker={stance_yaw_moment_cost: 0.1, yaw_relief_weight: null}")
    stack = _make_stack(sc.robots[0], "digit_0", "mujoco", 0, sc)
    params = stack.low.sim.controller.params
    assert params.stance_yaw_moment_cost == 0.1 and params.yaw_relief_weight is None
    assert stack.low.sim.controller.wbc.stance_wrench_cost[5] == 0.1
    default = _make_stack(demo().robots[0], "digit_0", "mujoco", 0, demo())
    assert default.low.sim.controller.params.stance_yaw_moment_cost is None
    for bad in ("{nope: 1}", "{step_time: 0.5}", "{kp_arm: -1}", "{kp_arm: null}"):
        with pytest.raises(UserError, match="walker") as err:
            demo(f"robots.0.walker={bad}")
        assert "\n" not in str(err.value).strip()
