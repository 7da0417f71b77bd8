"""Figures of Digit's walks and of its measured envelope (matplotlib, no display needed).

``plot_walk`` draws a filmstrip (side view of the robot's links at step ends), the top view of
the CoM path and footsteps, and per-step speed against the command; ``plot_envelope`` draws
the fall fraction over the commanded speed x heading change grid, one panel per lateral speed
and mode. Both are produced by the CLI (`crowdsim walk --plot`, `crowdsim envelope --plot`).
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from robot.limits import LocomotionLimits  # noqa: E402
from robot.sim import default_model_path  # noqa: E402
from robot.trials import STEP, TrialResult  # noqa: E402


def _segments(model_path: Path | None = None) -> list[tuple[int, int]]:
    m = mujoco.MjModel.from_xml_path(str(model_path or default_model_path()))
    pelvis = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "pelvis")
    bodies = [b for b in range(m.nbody) if m.body_rootid[b] == pelvis]
    index = {b: i for i, b in enumerate(bodies)}
    return [(index[m.body_parentid[b]], index[b]) for b in bodies if m.body_parentid[b] in index]


def plot_walk(result: TrialResult, path: Path, frames: int = 8) -> None:
    """Filmstrip + top view + speed tracking of one trial, written to ``path``."""
    fig = plt.figure(figsize=(12, 8))
    grid = fig.add_gridspec(2, 2, height_ratios=[1.0, 1.0])
    ax_film = fig.add_subplot(grid[0, :])
    ax_top = fig.add_subplot(grid[1, 0])
    ax_v = fig.add_subplot(grid[1, 1])

    heading0 = result.yaw[0] if result.yaw else 0.0
    e = np.array([math.cos(heading0), math.sin(heading0)])
    if result.bodies:
        segs = _segments()
        picks = np.linspace(0, len(result.bodies) - 1, 3 * frames).astype(int)
        # Keep frames at least 0.4 m apart along the heading so that the figures do not overlap.
        kept: list[int] = []
        for k in picks:
            s0 = float(np.asarray(result.bodies[k])[0, :2] @ e)
            if all(abs(s0 - float(np.asarray(result.bodies[q])[0, :2] @ e)) > 0.4 for q in kept):
                kept.append(int(k))
        picks = kept[:frames]
        for j, k in enumerate(picks):
            pts = np.asarray(result.bodies[k])
            s = pts[:, :2] @ e
            colour = plt.cm.viridis(j / max(len(picks) - 1, 1))
            for a, b in segs:
                ax_film.plot([s[a], s[b]], [pts[a, 2], pts[b, 2]], color=colour, lw=2)
            # time labels under the ground line, inside the axes (not over the title)
            ax_film.text(s[0], -0.08, f"{(k + 1) * STEP:.1f} s", ha="center", va="top",
                         fontsize=8, color=colour)  # fmt: skip
        ax_film.axhline(0.0, color="k", lw=0.8)
        ax_film.set_ylim(bottom=-0.3)
        ax_film.set_aspect("equal")
        ax_film.set_xlabel("distance along the initial heading (m)")
        ax_film.set_ylabel("height (m)")
        ax_film.set_title("filmstrip: the robot's links at step ends (side view)")
    com = np.asarray(result.com_xy).reshape(-1, 2)
    ax_top.plot(com[:, 0], com[:, 1], "k-", lw=1, label="CoM path")
    if result.footsteps:
        fs = np.asarray(result.footsteps)
        # feet alternate; the first touchdown's side of the initial heading names them
        side = fs[0, 1:3] - com[0] if len(com) else np.zeros(2)
        lateral = float(e[0] * side[1] - e[1] * side[0])  # 2D cross product (np.cross: deprecated)
        first, second = ("left", "right") if lateral > 0 else ("right", "left")
        ax_top.plot(fs[::2, 1], fs[::2, 2], "s", ms=3, color="tab:blue",
                    label=f"{first} foot touchdowns")  # fmt: skip
        ax_top.plot(fs[1::2, 1], fs[1::2, 2], "s", ms=3, color="tab:orange",
                    label=f"{second} foot touchdowns")  # fmt: skip
    ax_top.set_aspect("equal", adjustable="datalim")
    ax_top.set_xlabel("x position [m]")
    ax_top.set_ylabel("y position [m]")
    ax_top.legend(loc="best", fontsize=8)
    ax_top.set_title("top view")
    t = STEP * (np.arange(len(result.step_speed)) + 1)
    cmd = np.asarray(result.commands)[: len(t)]
    ax_v.step(t, cmd[:, 0], where="post", color="tab:gray", label="commanded forward speed [m/s]")
    ax_v.plot(t, result.step_speed, "k.-", lw=1, ms=3, label="measured step speed [m/s]")
    ax_v.plot(t, cmd[:, 1], color="tab:red", lw=1, label="commanded heading change [rad/step]")
    ax_v.set_xlabel("time since walking started [s]")
    ax_v.legend(loc="best", fontsize=8)
    title = f"fell at {result.fall_time:.1f} s" if result.fell else "no fall"
    ax_v.set_title(f"speed tracking ({title}, mean error {result.speed_error:.3f} m/s)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_envelope(
    rows: list[dict], path: Path, limits: dict | None = None, margin: float = 0.9
) -> None:
    """Fall fraction per (speed, heading change) cell; one panel per (lateral speed, mode).

    The safe box (``limits``) is drawn dashed in the panels whose lateral speed it covers
    (limits / ``margin`` is the grid box it was derived from).
    """
    laterals = sorted({r["v_lat"] for r in rows})
    modes = sorted({r["mode"] for r in rows})
    speeds = sorted({r["v_sag"] for r in rows})
    turns = sorted({r["dth"] for r in rows})
    fig, axes = plt.subplots(
        len(modes), len(laterals), figsize=(4.6 * len(laterals), 3.8 * len(modes)),
        squeeze=False, constrained_layout=True,
    )  # fmt: skip
    for i, mode in enumerate(modes):
        for j, vl in enumerate(laterals):
            ax = axes[i, j]
            frac = np.full((len(turns), len(speeds)), np.nan)
            for r in rows:
                if r["mode"] == mode and r["v_lat"] == vl:
                    frac[turns.index(r["dth"]), speeds.index(r["v_sag"])] = r["fall_fraction"]
            im = ax.imshow(
                frac, origin="lower", cmap="RdYlGn_r", vmin=0, vmax=1, aspect="auto",
                extent=(-0.5, len(speeds) - 0.5, -0.5, len(turns) - 0.5),
            )  # fmt: skip
            ax.set_xticks(range(len(speeds)), [f"{v:g}" for v in speeds], fontsize=7, rotation=60)
            ax.set_yticks(range(len(turns)), [f"{d:g}" for d in turns], fontsize=7)
            if i == len(modes) - 1:
                ax.set_xlabel("commanded speed (m/s)")
            if j == 0:
                ax.set_ylabel("heading change (rad/step)")
            ax.set_title(f"{mode}, lateral {vl:g} m/s", fontsize=9)
            if limits and vl <= limits["v_lat_max"] / margin + 1e-9:
                lo = np.interp(limits["v_sag_min"], speeds, range(len(speeds)))
                hi = np.interp(limits["v_sag_max"], speeds, range(len(speeds)))
                top = np.interp(limits["dth_max"], turns, range(len(turns)))
                ax.plot([lo, hi, hi, lo, lo], [-0.5, -0.5, top, top, -0.5], "k--", lw=1)
    fig.colorbar(im, ax=axes, shrink=0.8, label="fraction of trials that fell")
    fig.suptitle(
        "Digit's measured envelope: falls per cell (dashed: the safe limits in robot/limits.py)"
    )
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_region(rows: list[dict], path: Path, limits: LocomotionLimits | None = None) -> None:
    """The measured corners (safe: green circle, fell in a mode: red cross) over speed, with
    the region's bounds f(v) on the heading change (left) and g(v) on the lateral speed."""
    safe: dict[tuple[float, float, float], bool] = {}
    for r in rows:
        key = (r["v_sag"], r["dth"], r["v_lat"])
        safe[key] = safe.get(key, True) and r["falls"] == 0
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
    for ax, axis, label in ((axes[0], 1, "heading change (rad/step)"),
                            (axes[1], 2, "lateral speed (m/s)")):  # fmt: skip
        for key, ok in safe.items():
            other = key[3 - axis]
            ax.plot(key[0], key[axis], "o" if ok else "x", color="tab:green" if ok else "tab:red",
                    ms=5 + 14 * other, mfc="none")  # fmt: skip
        if limits is not None:
            v = np.linspace(limits.v_sag_min, limits.v_sag_max, 200)
            b = limits.dth_limit(v) if axis == 1 else limits.v_lat_limit(v)
            ax.fill_between(v, 0, b, color="tab:blue", alpha=0.15, label="written region")
            ax.legend(loc="upper right", fontsize=8)
        ax.set_xlabel("commanded mean speed (m/s)")
        ax.set_ylabel(label)
    axes[0].set_title("marker size: the corner's lateral speed", fontsize=9)
    axes[1].set_title("marker size: the corner's heading change", fontsize=9)
    fig.suptitle("Digit's measured region: corners held and stepped (x: a fall)")
    fig.savefig(path, dpi=110)
    plt.close(fig)
