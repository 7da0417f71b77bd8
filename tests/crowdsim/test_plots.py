"""Every figure explains every kind of mark it draws in a legend, and marks contacts/falls."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pytest

from crowdsim import plots
from crowdsim.recording import EpisodeRecord


def full_episode() -> EpisodeRecord:
    """Pedestrians, a wall, a substituted pedestrian, a goal, a contact and a fall."""
    rec = EpisodeRecord.empty(dt=0.4, n_steps=30, ped_ids=[3, 4], robot_ids=["digit_0"])
    t = rec.times
    rec.ped_positions[:, 0] = np.c_[6.0 - 0.5 * t, np.full_like(t, 0.2)]
    rec.ped_positions[:, 1] = np.c_[np.full_like(t, 2.0), 4.0 - 0.4 * t]
    rec.obstacles = np.array([[[0.0, -2.0], [10.0, -2.0]]])
    track = rec.robots["digit_0"]
    track.com[:] = np.c_[0.5 * t, np.zeros_like(t)]
    track.heading[:] = 0.0
    track.goal[:] = [12.0, 0.0]
    track.commands[:] = [0.5, 0.02]
    track.ground_truth = np.c_[0.5 * t, np.full_like(t, 0.3)]
    track.contacts = np.array([[6.0, 3, 0.0]])
    track.fell, track.fall_time = True, 10.0
    rec.meta = {"scenario": "synthetic", "planners": "straight", "backends": "lip", "seed": "0"}
    return rec


def drawn_and_explained(fig: plt.Figure) -> list[tuple[set, set, set]]:
    """Per axes: gids drawn, gids whose artist is in that axes' legend, legend texts."""
    out = []
    for ax in fig.axes:
        artists = [a for a in [*ax.lines, *ax.collections, *ax.patches] if a.get_visible()]
        drawn = {a.get_gid() for a in artists}
        legend = ax.get_legend()
        handles, labels = ax.get_legend_handles_labels()
        explained = {h.get_gid() for h in handles} if legend is not None else set()
        texts = {t.get_text() for t in legend.get_texts()} if legend is not None else set()
        out.append((drawn, explained, texts))
    return out


def check_every_mark_explained(fig: plt.Figure) -> set[str]:
    all_texts: set[str] = set()
    for drawn, explained, texts in drawn_and_explained(fig):
        assert None not in drawn, "an artist without a kind (gid)"
        assert drawn <= explained, f"drawn but not in the legend: {drawn - explained}"
        all_texts |= texts
    plt.close(fig)
    return all_texts


def test_trajectory_legend_lists_each_mark():
    texts = check_every_mark_explained(plots.trajectory_figure(full_episode()))
    for expected in ("pedestrian tracks", "walls", "digit_0: CoM path", "start",
                     "goal (reached within 0.5 m)", "contact with a person", "fall",
                     "digit_0: replaced pedestrian's recorded path",
                     "time along the path (every 2 s)"):  # fmt: skip
        assert expected in texts, expected


def test_commands_legend_names_the_envelope_and_events():
    fig = plots.commands_figure(full_episode())
    labels = [ax.get_ylabel() for ax in fig.axes]
    texts = check_every_mark_explained(fig)
    assert {"Digit's envelope (robot/limits.py)", "contact with a person", "fall"} <= texts
    assert labels == ["commanded forward\nspeed (v_sag) [m/s]",
                      "commanded heading change\nper step (dth) [rad]"]  # fmt: skip


def test_summary_has_top_view_speed_and_distance_panels():
    rec = full_episode()
    fig = plots.summary_figure(rec)
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == ["top view (dots: time along the path)", "speed against the envelope",
                      "distance to the nearest person"]  # fmt: skip
    suptitle = fig._suptitle.get_text()
    assert "scenario synthetic, planner straight, backend lip, seed 0" in suptitle
    assert "did not reach its goal, 1 contact (6.0 s), fell at 10.0 s" in suptitle
    texts = check_every_mark_explained(fig)
    assert {"intimate zone (< 0.45 m)", "personal zone (< 1.2 m)",
            "Digit's envelope (robot/limits.py)", "digit_0: measured speed"} <= texts  # fmt: skip


def test_nearest_clearance_is_surface_to_surface():
    rec = full_episode()
    t, d = plots.nearest_clearance(rec, "digit_0")
    # person 3 walks at -0.5 m/s along y=0.2 towards the robot at +0.5 m/s: they meet at 6 s
    k = int(np.argmin(d))
    assert t[k] == pytest.approx(6.0, abs=0.05)
    assert d[k] == pytest.approx(0.2 - 0.25 - 0.3, abs=1e-6)


def test_comparison_legend_lists_each_mark():
    a, b = full_episode(), full_episode()
    b.robots["digit_0"].contacts = np.zeros((0, 3))
    b.robots["digit_0"].fell = False
    texts = check_every_mark_explained(plots.comparison_figure([("A", a), ("B", b)]))
    assert {"A: CoM path", "B: CoM path", "contact with a person", "fall",
            "contact (dotted, the planner's colour)",
            "Digit's envelope (robot/limits.py)"} <= texts  # fmt: skip


def test_no_contact_no_fall_no_entry():
    rec = full_episode()
    rec.robots["digit_0"].contacts = np.zeros((0, 3))
    rec.robots["digit_0"].fell = False
    texts = check_every_mark_explained(plots.trajectory_figure(rec))
    assert "fall" not in texts and "contact with a person" not in texts


def test_a_long_distance_curve_keeps_every_close_pass():
    """A 9000 s run's 225,000 distance samples are drawn as their minimum over bins."""
    t = np.arange(225_001) * 0.04
    d = 2.0 + np.sin(t / 7.0)
    d[[5, 123_456, 225_000]] = [-0.1, 0.05, 0.2]  # contacts and close passes, one at the end
    tt, dd = plots._lower_envelope(t, d)
    assert dd.shape[0] <= plots.MAX_CURVE_POINTS + 1
    for i in (5, 123_456, 225_000):
        assert t[i] in tt and dd[tt == t[i]][0] == d[i]
    short = np.arange(100.0)
    assert plots._lower_envelope(short, short)[1] is short


def test_a_long_path_gets_fewer_time_ticks():
    rec = EpisodeRecord.empty(dt=0.4, n_steps=22_500, ped_ids=[], robot_ids=["digit_0"])
    rec.robots["digit_0"].com[:] = np.c_[0.1 * rec.times, np.zeros(rec.n_frames)]
    fig, ax = plt.subplots()
    plots._time_ticks(ax, rec.times, rec.robots["digit_0"].com, "k", float(rec.times[-1]))
    labels = [t.get_text() for t in ax.texts]
    plt.close(fig)
    assert len(labels) <= plots.MAX_TICKS and labels[0] == "200 s"
