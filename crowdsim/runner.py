"""One episode end to end: scenario -> PettingZoo env + robot stacks -> record -> metrics.

:func:`run_episode` gives every robot of a :class:`~crowdsim.scenario.Scenario` its stack
(planner path -> MPC -> LIP step map or Digit in MuJoCo, :mod:`crowdsim.robot_backends`),
builds the scene with them in its robot slots (:class:`~crowdsim.scene.Scene`), runs it in
:class:`crowdsim.env.CrowdEnv` and steps it: each 0.4 s the
robots' social planners (batched per planner) turn the env observations into 8-waypoint paths,
the env walks them in lock-step with the Pymunk substeps, and the recorder keeps every frame.
At the end the :class:`~crowdsim.recording.EpisodeRecord` and the metrics
(:mod:`crowdsim.metrics`) are returned, and with ``out_dir`` written out (``metrics.json``,
``episode.npz``, ``scenario.yaml``, the figures, ``playback.html``).

This is the contract the sweep runner (issue 8) relies on:

    >>> from crowdsim.scenario import builtin_scenario_path, load_scenario
    >>> sc = load_scenario(builtin_scenario_path("demo"),
    ...                    ["robots.0.planner={name: straight}", "duration=2"])
    >>> result = run_episode(sc, seed=0, backend="lip")
    >>> result.record.n_frames, sorted(result.metrics["robots"])
    (6, ['digit_0'])
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from crowdsim import robot_backends as rb
from crowdsim.episode_outputs import write_outputs
from crowdsim.errors import UserError
from crowdsim.obs_spec import PLANNER_KEYS
from crowdsim.recording import EpisodeRecord
from crowdsim.run_record import STREAM_DIR, RunRecord, stop_reason
from crowdsim.scenario import (
    BACKENDS,
    MAX_DURATION,
    RobotSpec,
    Scenario,
    checkpoint_path,
)
from crowdsim.scenario_scene import scenario_env_config, scenario_scene
from robot.limits import DEFAULT_LIMITS, envelope

log = logging.getLogger(__name__)

STEP_TIME = DEFAULT_LIMITS.step_time
OBS_KEYS = PLANNER_KEYS  # the planner input part of the env observation


@dataclass
class EpisodeResult:
    """What :func:`run_episode` returns."""

    metrics: dict[str, Any]  # metrics.json (robot-level metrics under metrics["robots"][id])
    record: EpisodeRecord
    seed: int
    scenario: Scenario
    out_dir: Path | None = None
    notes: list[str] = field(default_factory=list)


# ------------------------------------------------------------------------------ planners


def make_planner(spec: Any, base_dir: Path | None = None, limits: Any = None) -> Any:
    """The planner a robot spec names (``plan(obs, samples, seed) -> (B, K, 8, 2)``); a
    planner with an envelope (a ``limits`` attribute: the CVAE's STL ranking, the baselines'
    projection) gets ``limits`` (a LocomotionLimits; None: its default)."""
    import planners

    if spec.name == "cvae":
        planner = planners.make_planner("cvae", checkpoint=checkpoint_path(spec, base_dir))
    else:
        planner = planners.make_planner(spec.name, **spec.params)
    if limits is not None and hasattr(planner, "limits"):
        planner.limits = limits
    return planner


def _planner_key(robot: RobotSpec) -> str:
    """One planner per planner spec and envelope (robots sharing both share it)."""
    return json.dumps([robot.planner.model_dump(), robot.mpc.limits.model_dump()], sort_keys=True)


# ------------------------------------------------------------------------------ the env


def _limits_for(robot: RobotSpec):  # noqa: ANN202 - LocomotionLimits
    """The robot's envelope: ``mpc.limits.envelope`` (robot.limits.envelope; default
    DEFAULT_LIMITS) with the other ``mpc.limits`` keys over it."""
    spec = robot.mpc.limits.model_dump()
    base = envelope(spec.pop("envelope"))
    rates = spec.pop("change_bounds")
    changes = {k: v for k, v in spec.items() if v is not None}
    if rates is not None:  # another envelope's change bounds over this one
        other = envelope(rates)
        changes.update(dth_change_bound=other.dth_change_bound,
                       v_lat_change_bound=other.v_lat_change_bound)  # fmt: skip
    return base.with_updates(**changes) if changes else base


def _mpc_config(robot: RobotSpec):  # noqa: ANN202 - MpcConfig
    from robot.mpc import MpcConfig

    settings: dict[str, Any] = {
        "rti": robot.mpc.name == "rti",
        "horizon": robot.mpc.horizon,
        "gamma": robot.mpc.gamma,
        "n_pedestrians": rb.CBF_ROWS if robot.mpc.neighbours is None else robot.mpc.neighbours,
        "cbf_range": rb.CBF_RANGE if robot.mpc.cbf_range is None else robot.mpc.cbf_range,
        **robot.mpc.params,
    }
    try:
        return MpcConfig.from_settings(settings)
    except (TypeError, ValueError) as exc:
        raise UserError(f"mpc.params: {exc}") from None


def _make_stack(robot: RobotSpec, rid: str, backend: str, seed: int, sc: Scenario) -> rb.RobotStack:
    limits = _limits_for(robot)
    cfg = _mpc_config(robot)
    if backend == "mujoco":
        return rb.mujoco_backend(
            limits=limits,
            mpc=cfg,
            robot_id=rid,
            ped_radius=sc.crowd.radius,
            seed=seed,
            qpos_rate=sc.render.qpos_rate,
            yielding=robot.mpc.yield_rule,
            prediction=robot.mpc.prediction,
            lateral_check=robot.mpc.lateral_check,
            walker=robot.walker,
        )
    return rb.mpc_lip_backend(limits=limits, mpc=cfg, robot_id=rid, ped_radius=sc.crowd.radius,
                              yielding=robot.mpc.yield_rule, prediction=robot.mpc.prediction,
                              lateral_check=robot.mpc.lateral_check)  # fmt: skip


# ------------------------------------------------------------------------------ the episode


def run_episode(
    scenario: Scenario,
    *,
    seed: int | None = None,
    backend: str | None = None,
    duration: float | None = None,
    out_dir: Path | None = None,
    progress: bool = False,
    time_limit: float | None = None,
) -> EpisodeResult:
    """Run one episode of ``scenario``; see the module docstring.

    ``seed`` (default: the scenario's), ``backend`` ("mujoco" or "lip": every robot),
    ``duration`` (s) override the scenario. With ``out_dir`` (an existing folder) the record
    is streamed into it as the run goes and the outputs are written at the end. ``progress``
    shows a progress bar on stderr. ``time_limit`` (s of wall-clock) ends the run early.

    A run stopped early (the time limit, Ctrl-C / SIGTERM, an exception) still gets its
    metrics and outputs for the steps it reached, with ``complete: false`` and
    ``incomplete_reason`` in metrics.json; an interruption or exception is raised again
    after that (``UserError``: nothing is written).
    """
    from crowdsim.env import CrowdEnv

    seed, n_steps = _checked_overrides(scenario, seed, backend, duration)
    rids = scenario.robot_ids
    backends = [backend or r.backend for r in scenario.robots]
    planners, groups = _planners_of(scenario)
    stacks = [
        _make_stack(r, rids[i], backends[i], seed, scenario) for i, r in enumerate(scenario.robots)
    ]
    scene = scenario_scene(scenario, seed, n_steps).with_backends(stacks)
    env = CrowdEnv(scenario_env_config(scenario, seed, n_steps), scene=scene)
    obs, _ = env.reset(seed=seed)
    world = env.world
    for s in stacks:
        s.ids_provider = lambda w=world: w.active_ids

    folder = Path(out_dir) / STREAM_DIR if out_dir is not None else None
    run = RunRecord(scenario, world, stacks, rids, env.robot_goals, STEP_TIME, folder)
    subs = env.substitutions
    _describe_run(run, scenario, seed, backends, subs, n_steps)
    viewer = _live_viewer(scenario, run, n_steps)
    run.frame()
    bar = _progress(progress, n_steps, scenario.name)
    t_start = time.perf_counter()
    k = 0
    stopped: str | None = None
    error: BaseException | None = None
    try:
        while env.agents and k < n_steps:
            if time_limit is not None and time.perf_counter() - t_start > time_limit:
                stopped = (
                    f"time limit of {time_limit:g} s (wall-clock) reached at "
                    f"{k * STEP_TIME:g} s of {n_steps * STEP_TIME:g} s"
                )
                break
            alive = [i for i, rid in enumerate(rids) if rid in env.agents]
            actions = _plan_actions(planners, groups, scenario, obs, alive, seed + k, run)
            obs, _, _, _, infos = env.step(actions)
            run.stepped(alive)
            k += 1
            run.frame()
            if viewer is not None:
                viewer.update(k, run.step_states)
            if bar is not None:
                bar.update(1)
    except UserError:
        run.writer.discard()
        raise
    except BaseException as exc:  # noqa: BLE001 - the steps reached are kept, then re-raised
        error = exc
        stopped = stop_reason(exc, run.writer.committed * STEP_TIME, n_steps * STEP_TIME)
    finally:
        if bar is not None:
            bar.close()
        if viewer is not None:
            viewer.close()
    wall_time = time.perf_counter() - t_start
    if error is not None and out_dir is None:
        run.writer.discard()
        raise error
    rec, metrics, notes = run.finish(wall_time, stopped)
    _label_metrics(metrics, rec, scenario, seed, backends, subs, stopped, notes)
    result = EpisodeResult(metrics, rec, seed, scenario, out_dir, notes)
    if out_dir is not None:
        try:
            write_outputs(result, Path(out_dir))
        finally:
            run.writer.discard()
    if error is not None:
        raise error
    return result


def _checked_overrides(
    scenario: Scenario, seed: int | None, backend: str | None, duration: float | None
) -> tuple[int, int]:
    """The episode's seed and step count after run_episode's overrides, checked."""
    seed = scenario.seed if seed is None else int(seed)
    if seed < 0:
        raise UserError(f"seed {seed}: must be an integer >= 0")
    if backend is not None and backend not in BACKENDS:
        raise UserError(f"--backend {backend!r}: allowed: {', '.join(BACKENDS)}")
    duration = scenario.duration if duration is None else float(duration)
    if not (0 < duration <= MAX_DURATION):  # also refuses NaN
        raise UserError(
            f"duration {duration:g}: must be in (0, {MAX_DURATION:g}] seconds (the schema's cap)"
        )
    return seed, max(1, int(math.ceil(duration / STEP_TIME - 1e-9)))


def _planners_of(scenario: Scenario) -> tuple[dict[str, Any], dict[str, list[int]]]:
    """One planner per planner key, and the robots (indices) each plans for."""
    planners: dict[str, Any] = {}
    groups: dict[str, list[int]] = {}
    for i, r in enumerate(scenario.robots):
        key = _planner_key(r)
        if key not in planners:
            planners[key] = make_planner(r.planner, scenario.base_dir, _limits_for(r))
        groups.setdefault(key, []).append(i)
    return planners, groups


def _plan_actions(
    planners: dict[str, Any], groups: dict[str, list[int]], scenario: Scenario,
    obs: dict[str, dict], alive: list[int], seed: int, run: RunRecord,
) -> dict[str, np.ndarray]:  # fmt: skip
    """Each live robot's path: one batched call per planner, the first sample of each (or
    the best of K, for a planner that offers the ``best_of_k`` selection)."""
    rids = scenario.robot_ids
    actions = {}
    for key, members in groups.items():
        members = [i for i in members if i in alive]
        if not members:
            continue
        batch = {
            name: np.stack([np.asarray(obs[rids[i]][name]) for i in members]) for name in OBS_KEYS
        }
        spec = scenario.robots[members[0]].planner
        planner = planners[key]
        select = {}
        if spec.samples > 1 and spec.select in getattr(planner, "selections", ()):
            select = {"select": spec.select}  # same seed: the same K samples, then ranked
        t0 = time.perf_counter()
        paths = planner.plan(batch, samples=spec.samples, seed=seed, **select)
        ms = (time.perf_counter() - t0) * 1e3
        for j, i in enumerate(members):
            path = np.asarray(paths[j, 0], np.float32)
            actions[rids[i]] = path
            run.planned(rids[i], path, ms)
    return actions


def _describe_run(
    run: RunRecord, scenario: Scenario, seed: int, backends: list[str], subs: list,
    n_steps: int,
) -> None:  # fmt: skip
    """The record's metadata, the MuJoCo model, and each substituted pedestrian's recorded
    track (what the robot replaced), frame by frame."""
    if any(b == "mujoco" for b in backends):
        from robot.sim import default_model_path

        run.model_xml = default_model_path().read_text()
    run.meta = {
        "scenario": scenario.name,
        "seed": str(seed),
        "backends": ",".join(backends),
        "planners": ",".join((r.planner.checkpoint or r.planner.name) for r in scenario.robots),
        "substituted_id": ",".join("" if s is None else str(s.ped_id) for s in subs),
    }
    for rid, sub in zip(scenario.robot_ids, subs, strict=True):
        if sub is not None:
            gt = np.full((n_steps + 1, 2), np.nan)
            for k in range(n_steps + 1):
                p = sub.ground_truth_at(k)
                if p is not None:
                    gt[k] = p
            run.ground_truth[rid] = gt


def _label_metrics(
    metrics: dict, rec: EpisodeRecord, scenario: Scenario, seed: int, backends: list[str],
    subs: list, stopped: str | None, notes: list[str],
) -> None:  # fmt: skip
    """What ran (scenario, seed, backends, planners, substitutions) and whether it ran to
    the end, into metrics.json."""
    rids = scenario.robot_ids
    metrics.update(
        scenario=scenario.name,
        seed=seed,
        backends={rid: backends[i] for i, rid in enumerate(rids)},
        planners={rid: rec.meta["planners"].split(",")[i] for i, rid in enumerate(rids)},
        substituted_id=next((s.ped_id for s in subs if s is not None), None),
    )
    for i, rid in enumerate(rids):
        metrics["robots"][rid]["substituted_id"] = subs[i].ped_id if subs[i] else None
    metrics["complete"] = stopped is None
    metrics["incomplete_reason"] = stopped
    metrics["notes"] = list(notes)


def _progress(enabled: bool, total: int, name: str):  # noqa: ANN202 - tqdm or None
    if not enabled:
        return None
    import sys

    from tqdm import tqdm

    return tqdm(total=total, desc=name, unit="step", file=sys.stderr, leave=False)


def _live_viewer(sc: Scenario, run: RunRecord, n_steps: int):  # noqa: ANN202 - LiveViewer|None
    if sc.render.mode != "live":
        return None
    try:
        from crowdsim.render.live import LiveViewer
    except ImportError as exc:
        raise UserError(f"--render live is not available: {exc}") from None
    viewer = LiveViewer(run.live_record(n_steps))
    log.warning("live view: %s", viewer.url)  # the CLI shows crowdsim's log on stderr
    return viewer
