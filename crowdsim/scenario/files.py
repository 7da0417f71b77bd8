"""Files a scenario names: the dataset recordings and the planner checkpoints, checked to exist.

Example:
    >>> from crowdsim.scenario.robots import PlannerSpec
    >>> checkpoint_path(PlannerSpec(checkpoint="zara1_stl")).name
    'zara1_stl.pt'
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from importlib import resources
from pathlib import Path

import yaml

from crowdsim.errors import UserError
from crowdsim.scenario.keys import format_loc, key_place
from crowdsim.scenario.robots import PlannerSpec
from crowdsim.scenario.schema import Scenario


def dataset_files(sc: Scenario) -> list[Path]:
    """The ETH/UCY-format files of the scenario's replayed crowd (resolved, may not exist)."""
    ds = sc.crowd.dataset
    if ds is None:
        return []
    if ds.scene is not None:
        from crowdsim.data.location import resolve_data_dir
        from crowdsim.data.scenes import SCENES

        scene = SCENES[ds.scene.lower()]
        rec = ds.recording or scene.recordings[0].value
        root = resolve_data_dir()
        suffix = "" if ds.split == "all_data" else f"_{ds.split}"
        return [root / ds.split / f"{rec}{suffix}.txt"]
    base = sc.base_dir or Path.cwd()
    out = []
    for f in ds.files or []:
        p = Path(f).expanduser()
        out.append(p if p.is_absolute() else base / p)
    return out


def checkpoint_path(spec: PlannerSpec, base_dir: Path | None = None) -> Path | None:
    """Resolve a planner checkpoint: a shipped name (planners/weights/NAME.pt) or a path."""
    if spec.checkpoint is None:
        return None
    ck = spec.checkpoint
    if re.fullmatch(r"[A-Za-z0-9_.-]+", ck) and not ck.endswith(".pt"):
        return Path(str(resources.files("planners") / "weights" / f"{ck}.pt"))
    p = Path(ck).expanduser()
    if not p.is_absolute() and base_dir is not None:
        p = base_dir / p
    return p


def resolve_files(
    sc: Scenario,
    *,
    where: str = "<scenario>",
    root: yaml.Node | None = None,
    overrides: Sequence[str] = (),
) -> None:
    """Check that every referenced file exists (one-line UserError naming the key)."""
    ds = sc.crowd.dataset
    if ds is not None:
        key = ["crowd", "dataset", "scene" if ds.scene is not None else "files"]
        for i, f in enumerate(dataset_files(sc)):
            if not f.is_file():
                loc = key if ds.scene is not None else [*key, i]
                place = key_place(where, root, loc, overrides)
                raise UserError(
                    f"{place}: {format_loc(loc)}: dataset file {f} not found; allowed: an "
                    "existing ETH/UCY-format file (set CROWDSIM_DATA for registered scenes)"
                )
    for i, robot in enumerate(sc.robots):
        ck = checkpoint_path(robot.planner, sc.base_dir)
        if ck is not None and not ck.is_file():
            loc = ["robots", i, "planner", "checkpoint"]
            place = key_place(where, root, loc, overrides)
            shipped = sorted(
                p.stem for p in Path(str(resources.files("planners") / "weights")).glob("*.pt")
            )
            raise UserError(
                f"{place}: {format_loc(loc)}: got {robot.planner.checkpoint!r}: no file {ck}; "
                f"allowed: a .pt file or a shipped name ({', '.join(shipped) or 'none shipped'})"
            )
