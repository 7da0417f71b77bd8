"""walk.png: the top view names the CoM path and each foot; time labels stay inside the axes."""

from __future__ import annotations

import numpy as np

from robot.plots import plot_walk
from robot.trials import STEP, TrialResult


def straight_walk(n: int = 10) -> TrialResult:
    t = STEP * np.arange(n + 1)
    com = np.c_[0.5 * t, np.zeros_like(t)]
    feet = [[STEP * (k + 1), 0.5 * STEP * (k + 1), 0.1 if k % 2 == 0 else -0.1, 0.0]
            for k in range(n)]  # fmt: skip
    return TrialResult(
        fell=False, fall_time=None, fall_reason=None, mean_speed=0.5, speed_error=0.0,
        heading_error=0.0, real_time_factor=1.0, duration=n * STEP,
        step_speed=[0.5] * n, commands=[[0.5, 0.0, 0.0]] * n, com_xy=com.tolist(),
        yaw=[0.0] * (n + 1), footsteps=feet,
    )  # fmt: skip


def test_walk_top_view_legend_names_each_foot(tmp_path, monkeypatch):
    import matplotlib.figure

    saved = {}
    real_savefig = matplotlib.figure.Figure.savefig

    def keep(fig, path, **kw):  # noqa: ANN001, ANN003
        saved["fig"] = fig
        return real_savefig(fig, path, **kw)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    plot_walk(straight_walk(), tmp_path / "walk.png")
    assert (tmp_path / "walk.png").stat().st_size > 0
    top = next(ax for ax in saved["fig"].axes if ax.get_title() == "top view")
    texts = [t.get_text() for t in top.get_legend().get_texts()]
    # the first touchdown is at y = +0.1, left of the +x heading
    assert texts == ["CoM path", "left foot touchdowns", "right foot touchdowns"]
    speed = saved["fig"].axes[-1]
    assert {t.get_text() for t in speed.get_legend().get_texts()} == {
        "commanded forward speed [m/s]", "measured step speed [m/s]",
        "commanded heading change [rad/step]",
    }  # fmt: skip
