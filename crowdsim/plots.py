"""Matplotlib figures of an episode, after the seed paper's Fig. 5b-d, each mark in a legend.

- :func:`plot_trajectories`: each robot's CoM path in the plane with its start, goal, time
  ticks along the path, contacts and fall, against the substituted pedestrian's ground truth
  (magenta, as in the paper), the other pedestrians' tracks and the walls (Fig. 5b/5c).
- :func:`plot_commands`: the commanded forward speed and heading change per step over time,
  against Digit's envelope from robot/limits.py, contacts and falls marked (Fig. 5d).
- :func:`plot_summary`: one page per episode (``summary.png``): the top view with time ticks,
  the speed over time against the envelope, and the distance to the nearest person over time
  against Hall's intimate and personal zones.
- :func:`plot_comparison`: several episodes of the same scenario (one per planner) overlaid,
  trajectories and commands side by side (Fig. 5c-d, with vs without STL).

Every artist carries a ``gid`` naming its kind of mark and the first of each kind carries the
legend label, so a test can check that every kind drawn is explained. All functions take
:class:`~crowdsim.recording.EpisodeRecord` objects and write PNG files with the Agg backend.

Example:
    >>> import tempfile, pathlib
    >>> import numpy as np
    >>> from crowdsim.recording import EpisodeRecord
    >>> rec = EpisodeRecord.empty(dt=0.4, n_steps=5, ped_ids=[], robot_ids=["digit_0"])
    >>> rec.robots["digit_0"].com[:] = np.stack([np.arange(6) * 0.3, np.zeros(6)], 1)
    >>> rec.robots["digit_0"].commands[:] = [0.75, 0.0]
    >>> out = pathlib.Path(tempfile.mkdtemp())
    >>> [p.name for p in write_episode_plots(rec, out)]
    ['trajectory.png', 'commands.png', 'summary.png']
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; never a window (also safe on headless CI)

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from crowdsim.metrics import INTIMATE, PERSONAL  # noqa: E402
from crowdsim.outcome import outcome_line, title_fields  # noqa: E402
from crowdsim.recording import EpisodeRecord, RobotTrack, frames, take_frames  # noqa: E402
from robot.limits import DEFAULT_LIMITS, LocomotionLimits  # noqa: E402

GT_COLOUR = "magenta"  # the paper's colour of the substituted pedestrian's ground truth
ROBOT_COLOURS = ("tab:orange", "tab:blue", "tab:purple", "tab:brown")
COMPARE_COLOURS = ("tab:green", "tab:red", "tab:blue", "tab:orange", "tab:purple")
CONTACT_COLOUR = "red"
ENVELOPE_LABEL = "Digit's envelope (robot/limits.py)"
MAX_TRACK_POINTS = 1000  # points per pedestrian track drawn (a longer run's are thinned)
MAX_CURVE_POINTS = 4000  # a longer distance curve is drawn as its minimum over bins
CLEARANCE_FRAMES = 50  # frames resampled at a time for the nearest-person distance
TICK_EVERY = 5.0  # s between time ticks along a path of 20 s or more (2 s, 1 s if shorter)
MAX_TICKS = 60  # at most; a longer path's are 10, 20, 50, 100... s apart (9000 s: 1800 labels)


class Marks:
    """Labels each kind of mark once per axes (the first artist of a ``gid`` gets the label)."""

    def __init__(self, ax: plt.Axes) -> None:
        self.ax = ax
        self.seen: set[str] = set()

    def label(self, gid: str, text: str) -> str:
        if gid in self.seen:
            return "_nolegend_"
        self.seen.add(gid)
        return text


def _marks(ax: plt.Axes) -> Marks:
    if not hasattr(ax, "_crowdsim_marks"):
        ax._crowdsim_marks = Marks(ax)  # type: ignore[attr-defined]
    return ax._crowdsim_marks  # type: ignore[attr-defined]


def _plot(ax: plt.Axes, *args: object, gid: str, label: str, **kw: object) -> None:
    (line,) = ax.plot(*args, label=_marks(ax).label(gid, label), **kw)
    line.set_gid(gid)


def _step(ax: plt.Axes, x: np.ndarray, y: np.ndarray, *, gid: str, label: str,
          **kw: object) -> None:  # fmt: skip
    (line,) = ax.step(x, y, where="post", label=_marks(ax).label(gid, label), **kw)
    line.set_gid(gid)


def _vline(ax: plt.Axes, x: float, *, gid: str, label: str, **kw: object) -> None:
    line = ax.axvline(x, label=_marks(ax).label(gid, label), **kw)
    line.set_gid(gid)


def _hline(ax: plt.Axes, y: float, *, gid: str, label: str, **kw: object) -> None:
    line = ax.axhline(y, label=_marks(ax).label(gid, label), **kw)
    line.set_gid(gid)


def _interp_xy(times: np.ndarray, xy: np.ndarray, t: float) -> np.ndarray:
    ok = np.isfinite(xy[:, 0])
    if not ok.any():
        return np.array([np.nan, np.nan])
    return np.array([np.interp(t, times[ok], xy[ok, 0]), np.interp(t, times[ok], xy[ok, 1])])


def fall_time(track: RobotTrack, times: np.ndarray) -> float | None:
    """When the robot fell (s), the last frame if the time is unknown; None if it did not."""
    if not track.fell:
        return None
    return float(track.fall_time) if math.isfinite(track.fall_time) else float(times[-1])


# ------------------------------------------------------------------------------ top view


def _draw_scene(ax: plt.Axes, rec: EpisodeRecord, peds: bool = True) -> None:
    if peds and rec.ped_positions.shape[1]:
        positions = rec.ped_positions
        if rec.n_frames > MAX_TRACK_POINTS:  # a long run: the tracks thinned for drawing
            every = -(-rec.n_frames // MAX_TRACK_POINTS)
            keep = np.r_[np.arange(0, rec.n_frames, every), rec.n_frames - 1]
            positions = take_frames(positions, keep)
        positions = np.asarray(positions, float)
        seen = np.isfinite(positions[:, :, 0]).any(axis=0)
        if seen.any():  # one line, NaN between tracks: one artist, not one per person
            tracks = positions[:, seen].transpose(1, 0, 2)
            gap = np.full((tracks.shape[0], 1, 2), np.nan)
            xy = np.concatenate([tracks, gap], axis=1).reshape(-1, 2)
            _plot(ax, xy[:, 0], xy[:, 1], color="0.75", lw=0.6, zorder=1,
                  gid="pedestrians", label="pedestrian tracks")  # fmt: skip
    for seg in np.asarray(rec.obstacles).reshape(-1, 2, 2):
        _plot(ax, seg[:, 0], seg[:, 1], color="k", lw=2.0, zorder=2, gid="walls", label="walls")


def _time_ticks(ax: plt.Axes, times: np.ndarray, com: np.ndarray, colour: str, end: float) -> None:
    """Small dots every TICK_EVERY s along the path, each labelled with its time."""
    span = end - times[0]
    step = TICK_EVERY if span >= 4 * TICK_EVERY else 2.0 if span >= 4.0 else 1.0
    for factor in (2.0, 4.0, 10.0, 20.0, 40.0, 100.0, 200.0, 400.0, 1000.0, 2000.0, 4000.0):
        if span <= MAX_TICKS * step:
            break
        step = TICK_EVERY * factor
    ticks = np.arange(times[0] + step, end + 1e-9, step)
    for t in ticks:
        p = _interp_xy(times, com, t)
        if not np.all(np.isfinite(p)):
            continue
        _plot(ax, *p, "o", ms=3.5, mfc="white", mec=colour, zorder=4,
              gid="time ticks", label=f"time along the path (every {step:g} s)")  # fmt: skip
        ax.annotate(f"{t:g} s", p, xytext=(4, 3), textcoords="offset points", fontsize=6,
                    color="0.25", zorder=5)  # fmt: skip


def _draw_robot(
    ax: plt.Axes,
    rec: EpisodeRecord,
    rid: str,
    colour: str,
    label: str,
    ground_truth: bool = True,
    ticks: bool = True,
) -> None:
    track = rec.robots[rid]
    times = np.asarray(rec.times, float)
    com = np.asarray(track.com, float)
    if ground_truth and track.ground_truth is not None and np.isfinite(track.ground_truth).any():
        gt = np.asarray(track.ground_truth)
        _plot(ax, gt[:, 0], gt[:, 1], color=GT_COLOUR, lw=2.0, ls="--",
              gid=f"gt:{rid}", label=f"{rid}: replaced pedestrian's recorded path")  # fmt: skip
    _plot(ax, com[:, 0], com[:, 1], color=colour, lw=2.0, zorder=3, gid=f"path:{label}",
          label=f"{label}: CoM path")  # fmt: skip
    ok = np.flatnonzero(np.isfinite(com[:, 0]))
    if ok.size:
        _plot(ax, *com[ok[0]], "o", color=colour, ms=6, mec="k", zorder=4, gid="start",
              label="start")  # fmt: skip
        if ticks:
            _time_ticks(ax, times, com, colour, float(times[ok[-1]]))
    if np.isfinite(track.goal).all():
        _plot(ax, *track.goal, "*", color=colour, ms=14, mec="k", zorder=4, gid="goal",
              label=f"goal (reached within {track.goal_tolerance:g} m)")  # fmt: skip
    for t, _pid, _fault in np.asarray(track.contacts, float).reshape(-1, 3):
        p = _interp_xy(times, com, t)
        _plot(ax, *p, "o", ms=11, mfc="none", mec=CONTACT_COLOUR, mew=2.0, zorder=6,
              gid="contact", label="contact with a person")  # fmt: skip
        ax.annotate(f"{t:.1f} s", p, xytext=(6, -9), textcoords="offset points", fontsize=7,
                    color=CONTACT_COLOUR, zorder=6)  # fmt: skip
    t_fall = fall_time(track, times)
    if t_fall is not None:
        p = _interp_xy(times, com, t_fall)
        _plot(ax, *p, "X", color=colour, ms=12, mec="k", zorder=6, gid="fall", label="fall")


def _top_view_axes(ax: plt.Axes) -> None:
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x position [m]")
    ax.set_ylabel("y position [m]")
    ax.grid(alpha=0.3)


def trajectory_figure(rec: EpisodeRecord, title: str = "") -> Figure:
    """The figure of :func:`plot_trajectories` (not saved)."""
    fig, ax = plt.subplots(figsize=(6.8, 5.6), dpi=110)
    _draw_scene(ax, rec)
    for i, rid in enumerate(rec.robots):
        _draw_robot(ax, rec, rid, ROBOT_COLOURS[i % len(ROBOT_COLOURS)], rid)
    _top_view_axes(ax)
    ax.set_title(title or rec.meta.get("scenario", "trajectories"))
    ax.legend(loc="best", fontsize=7, framealpha=0.85)
    fig.tight_layout()
    return fig


def _save(fig: Figure, path: str | Path) -> Path:
    fig.savefig(path)
    plt.close(fig)
    return Path(path)


def plot_trajectories(rec: EpisodeRecord, path: str | Path, title: str = "") -> Path:
    """CoM paths of every robot against the substituted pedestrian's ground truth."""
    return _save(trajectory_figure(rec, title), path)


# ------------------------------------------------------------------------------ over time

SPEED_LABEL = "forward speed [m/s]"
TURN_LABEL = "heading change per step [rad]"


def _draw_commands(axes: Sequence[plt.Axes], rec: EpisodeRecord, rid: str, colour: str,
                   label: str) -> None:  # fmt: skip
    cmd = np.asarray(rec.robots[rid].commands)
    t = rec.times[: cmd.shape[0]]
    for ax, column, what in ((axes[0], 0, "forward speed"), (axes[1], 1, "heading change")):
        _step(ax, t, cmd[:, column], color=colour, lw=1.6, gid=f"cmd:{label}",
              label=f"{label}: commanded {what}")  # fmt: skip


def _draw_events(ax: plt.Axes, rec: EpisodeRecord, rid: str, colour: str | None = None) -> None:
    """Contacts (red dotted) and the fall (black dashed) as vertical lines."""
    track = rec.robots[rid]
    text = "contact (dotted, the planner's colour)" if colour else "contact with a person"
    for t in np.asarray(track.contacts, float).reshape(-1, 3)[:, 0]:
        _vline(ax, t, color=colour or CONTACT_COLOUR, ls=":", lw=1.5, gid="contact", label=text)
    t_fall = fall_time(track, np.asarray(rec.times))
    if t_fall is not None:
        _vline(ax, t_fall, color="k", ls="--", lw=1.5, gid="fall", label="fall")


def _draw_bounds(axes: Sequence[plt.Axes], limits: LocomotionLimits) -> None:
    for y in (limits.v_sag_min, limits.v_sag_max):
        _hline(axes[0], y, color="k", ls=":", lw=1, gid="envelope", label=ENVELOPE_LABEL)
    for y in (-limits.dth_max, limits.dth_max):
        _hline(axes[1], y, color="k", ls=":", lw=1, gid="envelope", label=ENVELOPE_LABEL)
    axes[0].set_ylabel("commanded forward\nspeed (v_sag) [m/s]")
    axes[1].set_ylabel("commanded heading change\nper step (dth) [rad]")
    axes[1].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)


def commands_figure(rec: EpisodeRecord, limits: LocomotionLimits = DEFAULT_LIMITS) -> Figure:
    """The figure of :func:`plot_commands` (not saved)."""
    fig, axes = plt.subplots(2, 1, figsize=(6.8, 5.0), dpi=110, sharex=True)
    for i, rid in enumerate(rec.robots):
        _draw_commands(axes, rec, rid, ROBOT_COLOURS[i % len(ROBOT_COLOURS)], rid)
        for ax in axes:
            _draw_events(ax, rec, rid)
    _draw_bounds(axes, limits)
    for ax in axes:
        ax.legend(loc="best", fontsize=7, framealpha=0.85)
    axes[0].set_title("commands to the low level")
    fig.tight_layout()
    return fig


def plot_commands(
    rec: EpisodeRecord, path: str | Path, limits: LocomotionLimits = DEFAULT_LIMITS
) -> Path:
    """Commanded forward speed and heading change per step, envelope dotted."""
    return _save(commands_figure(rec, limits), path)


def _speed(com: np.ndarray, dt: float) -> np.ndarray:
    """Ground speed over each step k -> k+1 (m/s), at the step's middle."""
    return np.linalg.norm(np.diff(np.asarray(com, float), axis=0), axis=1) / dt


def nearest_clearance(
    rec: EpisodeRecord, rid: str, dense: int = 10
) -> tuple[np.ndarray, np.ndarray]:
    """(times, surface-to-surface distance to the nearest person) on ``dense`` samples per
    step, positions linearly interpolated between frames (as metrics.py measures the zones)."""
    track = rec.robots[rid]
    times = np.asarray(rec.times, float)
    if len(times) < 2 or not rec.ped_positions.shape[1]:
        return times, np.full(len(times), np.inf)
    fine = np.linspace(times[0], times[-1], (len(times) - 1) * dense + 1)
    s = np.interp(fine, times, np.arange(len(times), dtype=float))
    i0 = np.minimum(np.floor(s).astype(int), len(times) - 2)
    w = (s - i0)[:, None]
    com = np.asarray(track.com, float)
    c = com[i0] * (1 - w) + com[i0 + 1] * w
    nearest = np.empty(fine.shape[0])
    block = CLEARANCE_FRAMES
    for a in range(0, len(times) - 1, block):  # bounded memory: a block of frames at a time
        peds = frames(rec.ped_positions, a, a + block + 1)
        sel = slice(*np.searchsorted(i0, [a, a + block]))  # i0 is sorted
        j, ws = i0[sel] - a, w[sel]
        p = peds[j] * (1 - ws[..., None]) + peds[j + 1] * ws[..., None]
        d = np.linalg.norm(p - c[sel][:, None, :], axis=-1) - np.asarray(rec.ped_radius)[None, :]
        nearest[sel] = np.where(np.isnan(d), np.inf, d - track.radius).min(axis=1)
    return fine, nearest


def _lower_envelope(t: np.ndarray, d: np.ndarray, points: int = MAX_CURVE_POINTS) -> tuple:
    """A long curve drawn as its minimum over bins of consecutive samples (at most about
    ``points`` of them): every close pass stays visible, the line no longer holds 225,000
    points for a 9000 s run. A shorter curve is returned as it is."""
    every = -(-d.shape[0] // points)
    if every <= 1:
        return t, d
    n = d.shape[0] // every * every
    bins = d[:n].reshape(-1, every)
    pick = np.arange(0, n, every) + np.argmin(bins, axis=1)
    pick = np.r_[pick, np.arange(n, d.shape[0])[np.argmin(d[n:])] if n < d.shape[0] else []]
    pick = pick.astype(np.int64)
    return t[pick], d[pick]


def summary_figure(rec: EpisodeRecord, limits: LocomotionLimits = DEFAULT_LIMITS) -> Figure:
    """The figure of :func:`plot_summary` (not saved)."""
    fig = plt.figure(figsize=(13.0, 6.2), dpi=100)
    grid = fig.add_gridspec(2, 2, width_ratios=(1.0, 1.25))
    ax_xy = fig.add_subplot(grid[:, 0])
    ax_v = fig.add_subplot(grid[0, 1])
    ax_d = fig.add_subplot(grid[1, 1], sharex=ax_v)
    _draw_scene(ax_xy, rec)
    times = np.asarray(rec.times, float)
    for i, rid in enumerate(rec.robots):
        colour = ROBOT_COLOURS[i % len(ROBOT_COLOURS)]
        track = rec.robots[rid]
        _draw_robot(ax_xy, rec, rid, colour, rid)
        if len(times) > 1:
            mid = 0.5 * (times[1:] + times[:-1])
            _plot(ax_v, mid, _speed(track.com, rec.dt), color=colour, lw=1.8,
                  gid=f"speed:{rid}", label=f"{rid}: measured speed")  # fmt: skip
            cmd = np.asarray(track.commands)[:, 0]
            _step(ax_v, times, cmd, color=colour, lw=1.0, alpha=0.6, gid=f"cmd:{rid}",
                  label=f"{rid}: commanded speed")  # fmt: skip
        t, clearance = _lower_envelope(*nearest_clearance(rec, rid))
        _plot(ax_d, t, np.where(np.isfinite(clearance), clearance, np.nan), color=colour,
              lw=1.6, gid=f"dist:{rid}", label=f"{rid}: to the nearest person")  # fmt: skip
        for ax in (ax_v, ax_d):
            _draw_events(ax, rec, rid)
    for y in (limits.v_sag_min, limits.v_sag_max):
        _hline(ax_v, y, color="k", ls=":", lw=1, gid="envelope", label=ENVELOPE_LABEL)
    _hline(ax_d, INTIMATE, color="tab:red", ls="--", lw=1, gid="intimate",
           label=f"intimate zone (< {INTIMATE} m)")  # fmt: skip
    _hline(ax_d, PERSONAL, color="tab:olive", ls="--", lw=1, gid="personal",
           label=f"personal zone (< {PERSONAL} m)")  # fmt: skip
    _top_view_axes(ax_xy)
    ax_xy.set_title("top view (dots: time along the path)")
    ax_v.set_ylabel(SPEED_LABEL)
    ax_v.set_title("speed against the envelope")
    ax_d.set_ylabel("distance, surface to surface [m]")
    ax_d.set_xlabel("time [s]")
    ax_d.set_title("distance to the nearest person")
    ax_d.set_ylim(bottom=min(-0.05, ax_d.get_ylim()[0]), top=max(3.0, 1.1 * PERSONAL))
    for ax in (ax_xy, ax_v, ax_d):
        ax.legend(loc="best", fontsize=7, framealpha=0.85)
        ax.grid(alpha=0.3)
    fields = ", ".join(f"{k} {v}" for k, v in title_fields(rec))
    outcomes = "; ".join(outcome_line(rid, tr, times) for rid, tr in rec.robots.items())
    fig.suptitle(f"{fields}\n{outcomes}" if fields else outcomes, fontsize=11)
    fig.tight_layout()
    return fig


def plot_summary(
    rec: EpisodeRecord, path: str | Path, limits: LocomotionLimits = DEFAULT_LIMITS
) -> Path:
    """One page: top view with time ticks, speed against the envelope, nearest distance."""
    return _save(summary_figure(rec, limits), path)


def write_episode_plots(rec: EpisodeRecord, out_dir: str | Path) -> list[Path]:
    """The episode's figures into ``out_dir``: trajectory.png, commands.png, summary.png."""
    out = Path(out_dir)
    return [
        plot_trajectories(rec, out / "trajectory.png"),
        plot_commands(rec, out / "commands.png"),
        plot_summary(rec, out / "summary.png"),
    ]


# ------------------------------------------------------------------------------ comparison


def comparison_figure(
    records: Sequence[tuple[str, EpisodeRecord]],
    robot: str | None = None,
    limits: LocomotionLimits = DEFAULT_LIMITS,
    title: str = "",
) -> Figure:
    """The figure of :func:`plot_comparison` (not saved)."""
    fig = plt.figure(figsize=(12.0, 5.0), dpi=110)
    grid = fig.add_gridspec(2, 2, width_ratios=(1.1, 1.0))
    ax_xy = fig.add_subplot(grid[:, 0])
    ax_v = fig.add_subplot(grid[0, 1])
    ax_h = fig.add_subplot(grid[1, 1], sharex=ax_v)
    for i, (label, rec) in enumerate(records):
        rid = robot or next(iter(rec.robots))
        colour = COMPARE_COLOURS[i % len(COMPARE_COLOURS)]
        if i == 0:
            _draw_scene(ax_xy, rec)
        _draw_robot(ax_xy, rec, rid, colour, label, ground_truth=i == 0, ticks=False)
        _draw_commands((ax_v, ax_h), rec, rid, colour, label)
        for ax in (ax_v, ax_h):
            _draw_events(ax, rec, rid, colour=colour)
    _draw_bounds((ax_v, ax_h), limits)
    _top_view_axes(ax_xy)
    for ax in (ax_xy, ax_v, ax_h):
        ax.legend(loc="best", fontsize=7, framealpha=0.85)
    fig.suptitle(title or "CoM trajectories and commands per planner")
    fig.tight_layout()
    return fig


def plot_comparison(
    records: Sequence[tuple[str, EpisodeRecord]],
    path: str | Path,
    robot: str | None = None,
    limits: LocomotionLimits = DEFAULT_LIMITS,
    title: str = "",
) -> Path:
    """Episodes of one scenario under different planners: paths (left), commands (right)."""
    return _save(comparison_figure(records, robot, limits, title), path)
