"""Render-test fixtures: a small MJCF with a geom of every primitive type, synthetic episodes."""

from __future__ import annotations

import numpy as np
import pytest

from crowdsim.recording import PED_AGENT, PED_REACTIVE, EpisodeRecord

TOY_MJCF = """
<mujoco model="toy_biped">
  <asset><material name="blue" rgba="0.1 0.2 0.8 1"/></asset>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="pelvis" pos="0 0 1">
      <freejoint/>
      <geom name="torso" type="box" size="0.12 0.18 0.25" pos="0 0 0.25" rgba="0.3 0.3 0.35 1"/>
      <geom name="head" type="sphere" size="0.1" pos="0 0 0.6" material="blue"/>
      <geom name="hidden_collision" type="box" size="0.2 0.2 0.2" group="3"/>
      <body name="left_thigh" pos="0 0.1 0">
        <joint name="left_hip" type="hinge" axis="0 1 0"/>
        <geom name="left_thigh" type="capsule" fromto="0 0 0 0 0 -0.45" size="0.05"
              rgba="0.8 0.4 0.1 1"/>
        <body name="left_shin" pos="0 0 -0.45">
          <joint name="left_knee" type="hinge" axis="0 1 0"/>
          <geom name="left_shin" type="cylinder" fromto="0 0 0 0 0 -0.45" size="0.04"
                rgba="0.9 0.9 0.1 1"/>
          <geom name="left_foot" type="ellipsoid" size="0.12 0.05 0.03" pos="0.03 0 -0.47"/>
        </body>
      </body>
      <body name="right_thigh" pos="0 -0.1 0">
        <joint name="right_hip" type="hinge" axis="0 1 0"/>
        <geom name="right_thigh" type="capsule" fromto="0 0 0 0 0 -0.45" size="0.05"
              rgba="0.8 0.4 0.1 1"/>
        <body name="right_shin" pos="0 0 -0.45">
          <joint name="right_knee" type="hinge" axis="0 1 0"/>
          <geom name="right_shin" type="cylinder" fromto="0 0 0 0 0 -0.45" size="0.04"
                rgba="0.9 0.9 0.1 1"/>
        </body>
      </body>
    </body>
    <body name="ped_proxy_0" mocap="true" pos="3 3 0.9">
      <geom type="capsule" size="0.25 0.6" rgba="0 1 0 1"/>
    </body>
  </worldbody>
</mujoco>
"""

VISIBLE_TOY_GEOMS = {
    "torso",
    "head",
    "left_thigh",
    "left_shin",
    "left_foot",
    "right_thigh",
    "right_shin",
}


def walking_qpos(times: np.ndarray, speed: float = 0.8) -> np.ndarray:
    """A toy gait in the toy model's coordinates (nq = 7 + 4): base forward, legs swinging."""
    q = np.zeros((len(times), 11))
    q[:, 0] = speed * times
    q[:, 2] = 1.0
    q[:, 3] = 1.0  # identity quaternion
    phase = 2 * np.pi * times / 0.8
    q[:, 7] = 0.4 * np.sin(phase)
    q[:, 8] = 0.3 * (1 - np.cos(phase))
    q[:, 9] = -0.4 * np.sin(phase)
    q[:, 10] = 0.3 * (1 + np.cos(phase))
    return q


def synthetic_episode(
    duration: float = 4.0, n_peds: int = 5, mujoco_rate: float = 200.0, seed: int = 0
) -> EpisodeRecord:
    """Pedestrians crossing, some entering late and leaving early, one robot with MuJoCo states."""
    rng = np.random.default_rng(seed)
    dt = 0.4
    n_steps = int(round(duration / dt))
    rec = EpisodeRecord.empty(
        dt=dt, n_steps=n_steps, ped_ids=list(range(10, 10 + n_peds)), robot_ids=["digit_0"]
    )
    t = rec.times
    for j in range(n_peds):
        start = rng.uniform(-4, 4, size=2)
        vel = rng.uniform(-1, 1, size=2)
        rec.ped_positions[:, j] = start + np.outer(t, vel)
    rec.ped_positions[: n_steps // 3, 0] = np.nan  # enters late
    rec.ped_positions[-n_steps // 4 :, 1] = np.nan  # leaves early
    rec.ped_kind[:, 2] = PED_REACTIVE
    rec.ped_kind[n_steps // 2 :, 3] = PED_REACTIVE  # mixed model switches kind
    if n_peds > 4:
        rec.ped_kind[:, 4] = PED_AGENT
    rec.obstacles = np.array([[[-5.0, 5.0], [5.0, 5.0]], [[-5.0, -5.0], [-5.0, 5.0]]])
    track = rec.robots["digit_0"]
    track.com[:] = np.c_[0.8 * t, np.zeros_like(t)]
    track.heading[:] = 0.0
    track.goal[:] = [0.8 * t[-1] + 1.0, 0.0]
    for k in range(len(t)):
        track.planner_path[k] = track.com[k] + np.c_[0.3 * np.arange(1, 9), 0.05 * k * np.ones(8)]
        track.mpc_footsteps[k] = (
            track.com[k] + np.c_[0.3 * np.arange(1, 9), 0.1 * (-1) ** np.arange(8)]
        )
    track.mpc_footsteps[0] = np.nan
    track.footsteps = np.c_[t[1:], 0.8 * t[1:], 0.1 * (-1) ** np.arange(len(t) - 1)]
    track.ground_truth = np.c_[0.8 * t + 0.2, 0.3 * np.ones_like(t)]
    track.qpos_times = np.arange(0.0, t[-1] + 1e-9, 1.0 / mujoco_rate)
    track.qpos = walking_qpos(track.qpos_times)
    rec.model_xml = TOY_MJCF
    rec.meta = {"scenario": "synthetic", "planner": "none", "seed": str(seed)}
    return rec


def make_chain_mjcf(n_bodies: int = 30) -> str:
    """A Digit-sized model (30 bodies, 2 geoms each) to bound the playback size honestly."""
    parts = ['<mujoco><worldbody><body name="base" pos="0 0 1"><freejoint/>']
    parts.append('<geom type="box" size="0.1 0.1 0.1"/>')
    for i in range(n_bodies - 1):
        parts.append(f'<body name="b{i}" pos="0 0 -0.02"><joint type="hinge" axis="0 1 0"/>')
        parts.append('<geom type="capsule" size="0.02 0.01"/><geom type="sphere" size="0.02"/>')
    parts.append("</body>" * (n_bodies - 1))
    parts.append("</body></worldbody></mujoco>")
    return "".join(parts)


@pytest.fixture(scope="session")
def episode():
    """Factory of synthetic episodes (see :func:`synthetic_episode`)."""
    return synthetic_episode


@pytest.fixture
def toy_mjcf() -> str:
    return TOY_MJCF


@pytest.fixture
def toy_visible_geoms() -> set[str]:
    return set(VISIBLE_TOY_GEOMS)


@pytest.fixture
def chain_mjcf() -> str:
    return make_chain_mjcf()
