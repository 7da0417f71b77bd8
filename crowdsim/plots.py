"""Matplotlib figures of an episode, after the seed paper's Fig. 5b-d.

- :func:`plot_trajectories`: each robot's CoM path in the plane against the substituted
  pedestrian's ground truth (magenta, as in the paper), the other pedestrians' tracks, the
  obstacles, goals and falls (Fig. 5b with the ``lip`` backend, Fig. 5c with ``mujoco``).
- :func:`plot_commands`: the commanded sagittal CoM velocity and heading change per step over
  time, with Digit's envelope bounds from robot/limits.py dashed (Fig. 5d).
- :func:`plot_comparison`: several episodes of the same scenario (one per planner) overlaid,
  trajectories and commands side by side (Fig. 5c-d, with vs without STL).

All functions take :class:`~crowdsim.recording.EpisodeRecord` objects and write PNG files;
they use the non-interactive Agg backend and never open windows.

Example:
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> from crowdsim.recording import EpisodeRecord
    >>> rec = EpisodeRecord.empty(dt=0.4, n_steps=5, ped_ids=[], robot_ids=["digit_0"])
    >>> rec.robots["digit_0"].com[:] = np.stack([np.arange(6) * 0.3, np.zeros(6)], 1)
    >>> rec.robots["digit_0"].commands[:] = [0.75, 0.0]
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> [p.name for p in write_episode_plots(rec, out)]
    ['trajectory.png', 'commands.png']
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; never a window (also safe on headless CI)

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from crowdsim.recording import EpisodeRecord  # noqa: E402
from robot.limits import DEFAULT_LIMITS, LocomotionLimits  # noqa: E402

GT_COLOUR = "magenta"  # the paper's colour of the substituted pedestrian's ground truth
ROBOT_COLOURS = ("tab:orange", "tab:blue", "tab:purple", "tab:brown")
COMPARE_COLOURS = ("tab:green", "tab:red", "tab:blue", "tab:orange", "tab:purple")


def _draw_scene(ax: plt.Axes, rec: EpisodeRecord, peds: bool = True) -> None:
    if peds and rec.ped_positions.shape[1]:
        for j in range(rec.ped_positions.shape[1]):
            p = rec.ped_positions[:, j]
            ax.plot(p[:, 0], p[:, 1], color="0.75", lw=0.6, zorder=1)
    for seg in np.asarray(rec.obstacles).reshape(-1, 2, 2):
        ax.plot(seg[:, 0], seg[:, 1], color="k", lw=2.0, zorder=2)


def _draw_robot(ax: plt.Axes, rec: EpisodeRecord, rid: str, colour: str, label: str) -> None:
    track = rec.robots[rid]
    com = np.asarray(track.com)
    if track.ground_truth is not None and np.isfinite(track.ground_truth).any():
        gt = np.asarray(track.ground_truth)
        ax.plot(gt[:, 0], gt[:, 1], color=GT_COLOUR, lw=2.0, ls="--", label=f"{rid} ground truth")
    ax.plot(com[:, 0], com[:, 1], color=colour, lw=2.0, label=label, zorder=3)
    ok = np.flatnonzero(np.isfinite(com[:, 0]))
    if ok.size:
        ax.plot(*com[ok[0]], "o", color=colour, ms=5)
        if track.fell:
            ax.plot(*com[ok[-1]], "X", color=colour, ms=11, mec="k", label=f"{label}: fell")
    if np.isfinite(track.goal).all():
        ax.plot(*track.goal, "*", color=colour, ms=13, mec="k")


def plot_trajectories(rec: EpisodeRecord, path: str | Path, title: str = "") -> Path:
    """CoM paths of every robot against the substituted pedestrian's ground truth."""
    fig, ax = plt.subplots(figsize=(6.4, 5.2), dpi=110)
    _draw_scene(ax, rec)
    for i, rid in enumerate(rec.robots):
        _draw_robot(ax, rec, rid, ROBOT_COLOURS[i % len(ROBOT_COLOURS)], f"{rid} CoM")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or rec.meta.get("scenario", "trajectories"))
    ax.legend(loc="best", fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def _draw_commands(
    axes: Sequence[plt.Axes],
    rec: EpisodeRecord,
    rid: str,
    colour: str,
    label: str,
) -> None:
    cmd = np.asarray(rec.robots[rid].commands)
    t = rec.times[: cmd.shape[0]]
    axes[0].step(t, cmd[:, 0], where="post", color=colour, lw=1.6, label=label)
    axes[1].step(t, cmd[:, 1], where="post", color=colour, lw=1.6, label=label)


def _draw_bounds(axes: Sequence[plt.Axes], limits: LocomotionLimits) -> None:
    for y in (limits.v_sag_min, limits.v_sag_max):
        axes[0].axhline(y, color="k", ls=":", lw=1)
    for y in (-limits.dth_max, limits.dth_max):
        axes[1].axhline(y, color="k", ls=":", lw=1)
    axes[0].set_ylabel("commanded v_sag (m/s)")
    axes[1].set_ylabel("commanded heading change (rad)")
    axes[1].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(alpha=0.3)


def plot_commands(
    rec: EpisodeRecord, path: str | Path, limits: LocomotionLimits = DEFAULT_LIMITS
) -> Path:
    """Commanded sagittal velocity and heading change per step, envelope dotted."""
    fig, axes = plt.subplots(2, 1, figsize=(6.4, 4.8), dpi=110, sharex=True)
    for i, rid in enumerate(rec.robots):
        _draw_commands(axes, rec, rid, ROBOT_COLOURS[i % len(ROBOT_COLOURS)], rid)
    _draw_bounds(axes, limits)
    axes[0].legend(loc="best", fontsize=7)
    axes[0].set_title("commands to the low level (dotted: Digit's envelope)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def write_episode_plots(rec: EpisodeRecord, out_dir: str | Path) -> list[Path]:
    """The episode's figures into ``out_dir``: trajectory.png and commands.png."""
    out = Path(out_dir)
    return [
        plot_trajectories(rec, out / "trajectory.png"),
        plot_commands(rec, out / "commands.png"),
    ]


def plot_comparison(
    records: Sequence[tuple[str, EpisodeRecord]],
    path: str | Path,
    robot: str | None = None,
    limits: LocomotionLimits = DEFAULT_LIMITS,
    title: str = "",
) -> Path:
    """Episodes of one scenario under different planners: paths (left), commands (right)."""
    fig = plt.figure(figsize=(11.5, 4.8), dpi=110)
    grid = fig.add_gridspec(2, 2, width_ratios=(1.1, 1.0))
    ax_xy = fig.add_subplot(grid[:, 0])
    ax_v = fig.add_subplot(grid[0, 1])
    ax_h = fig.add_subplot(grid[1, 1], sharex=ax_v)
    for i, (label, rec) in enumerate(records):
        rid = robot or next(iter(rec.robots))
        colour = COMPARE_COLOURS[i % len(COMPARE_COLOURS)]
        if i == 0:
            _draw_scene(ax_xy, rec)
        track = rec.robots[rid]
        if i > 0:
            track_gt, track.ground_truth = track.ground_truth, None  # draw the GT once
        _draw_robot(ax_xy, rec, rid, colour, label)
        if i > 0:
            track.ground_truth = track_gt
        _draw_commands((ax_v, ax_h), rec, rid, colour, label)
    _draw_bounds((ax_v, ax_h), limits)
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.set_xlabel("x (m)")
    ax_xy.set_ylabel("y (m)")
    ax_xy.grid(alpha=0.3)
    ax_xy.legend(loc="best", fontsize=7)
    ax_v.legend(loc="best", fontsize=7)
    fig.suptitle(title or "CoM trajectories and commands per planner")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return Path(path)
