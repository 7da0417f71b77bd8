"""Violin plots like the seed paper's Fig. 5a: ADE, FDE, heading and velocity violation.

Each `crowdsim eval-planner --plots DIR` run stores its per-window metrics as
``DIR/<scene>_<stl|nostl>.npz`` and redraws ``DIR/fig5a.png`` from every such file in DIR, so
evaluating the four models (UNIV, ZARA1 x with / without STL) into one DIR gives the figure.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planners.evaluate import PathMetrics

PANELS = (
    ("min_ade", "minADE$_{20}$ (m)"),
    ("min_fde", "minFDE$_{20}$ (m)"),
    ("heading_violation", "heading violation (rad)"),
    ("velocity_violation", "velocity violation (m/s)"),
)


def save_metrics(directory: str | Path, label: str, metrics: PathMetrics) -> Path:
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{label}.npz"
    np.savez_compressed(path, **{key: getattr(metrics, key) for key, _ in PANELS})
    return path


def draw_violins(directory: str | Path) -> Path:
    """Redraw ``fig5a.png`` from the ``*_stl.npz`` / ``*_nostl.npz`` files in ``directory``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directory = Path(directory)
    runs: dict[str, dict[str, dict[str, np.ndarray]]] = {}
    for f in sorted(directory.glob("*.npz")):
        scene, _, kind = f.stem.rpartition("_")
        if kind in ("stl", "nostl") and scene:
            with np.load(f) as data:
                runs.setdefault(scene, {})[kind] = {k: data[k] for k in data.files}
    scenes = sorted(runs)
    fig, axes = plt.subplots(1, len(PANELS), figsize=(4 * len(PANELS), 3.6))
    colours = {"nostl": "#d62728", "stl": "#2ca02c"}
    for ax, (key, title) in zip(axes, PANELS, strict=True):
        positions, data, cols = [], [], []
        for i, scene in enumerate(scenes):
            for j, kind in enumerate(("nostl", "stl")):
                if kind in runs[scene]:
                    positions.append(3 * i + j)
                    data.append(runs[scene][kind][key])
                    cols.append(colours[kind])
        if data:
            parts = ax.violinplot(data, positions=positions, showmedians=True, widths=0.9)
            for body, c in zip(parts["bodies"], cols, strict=True):
                body.set_facecolor(c)
                body.set_alpha(0.6)
        ax.set_xticks([3 * i + 0.5 for i in range(len(scenes))], [s.upper() for s in scenes])
        ax.set_title(title)
    handles = [plt.Rectangle((0, 0), 1, 1, color=colours[k], alpha=0.6) for k in colours]
    fig.legend(handles, ["without STL", "with STL"], loc="upper right", ncol=2)
    fig.tight_layout(rect=(0, 0, 1, 0.92))
    out = directory / "fig5a.png"
    fig.savefig(out, dpi=120)
    plt.close(fig)
    return out
