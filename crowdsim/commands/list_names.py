"""`crowdsim list scenarios|scenes|planners|models|backends`: what can be named where.

Each list is read from the place the simulator itself looks names up (the scenario folders,
the dataset scene table, the registries of crowdsim.registry: planners (plus the shipped
weights), pedestrian models, flows and backends, entry-point plugins included), so it cannot
drift from what a scenario or flag accepts.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

import yaml

KINDS = ("scenarios", "scenes", "planners", "models", "flows", "backends")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "kind",
        choices=KINDS,
        help="what to list: scenario files, dataset scenes, social planners, pedestrian "
        "models, synthetic crowd flows, robot backends",
    )


def _description(path: Path) -> str:
    """The scenario's ``description``, else its leading comment block."""
    try:
        text = path.read_text()
        data = yaml.safe_load(text)
    except (OSError, yaml.YAMLError):
        return "(unreadable)"
    found = str(data.get("description", "")).strip() if isinstance(data, dict) else ""
    if not found:
        lines = []
        for line in text.splitlines():
            if not line.startswith("#"):
                break
            lines.append(line.lstrip("# "))
        found = " ".join(lines)
    return " ".join(found.split())


def _shown(path: Path) -> str:
    try:
        return str(path.relative_to(Path.cwd()))
    except ValueError:
        return str(path)


def source_scenarios_dir() -> Path | None:
    """The scenarios/ folder of a source checkout (beside the crowdsim package), if any."""
    import crowdsim

    folder = Path(crowdsim.__file__).resolve().parents[1] / "scenarios"
    return folder if folder.is_dir() else None


def scenario_rows() -> list[tuple[str, str]]:
    from importlib import resources

    rows = []
    builtin = Path(str(resources.files("crowdsim") / "scenarios"))
    for path in sorted(builtin.glob("*.yaml")):
        rows.append((f"{path.stem} (built in: crowdsim run)", _description(path)))
    folder = source_scenarios_dir()
    for path in sorted(folder.glob("*.yaml")) if folder else []:
        rows.append((_shown(path), _description(path)))
    return rows


def scene_rows() -> list[tuple[str, str]]:
    from crowdsim.data.scenes import SCENES

    return [
        (name, f"recordings {', '.join(r.value for r in s.recordings)}"
         f"{'; held out for testing' if s.held_out else ''}; {s.citation}")  # fmt: skip
        for name, s in SCENES.items()
    ]


def planner_rows() -> list[tuple[str, str]]:
    import planners

    rows = [(n, f"planner: {{name: {n}}}") for n in planners.PLANNERS.names() if n != "cvae"]
    for path in sorted(planners.WEIGHTS_DIR.glob("*.pt")):
        spec = f"{{name: cvae, checkpoint: {path.stem}}}"
        rows.append((path.stem, f"CVAE weights: planner: {spec}"))
    return rows


def model_rows() -> list[tuple[str, str]]:
    from crowdsim.pedestrians import MODEL_NAMES, REACTIVE_MODELS

    notes = {"replay": "the dataset's recorded tracks", "mixed": "replay, reactive near a robot"}
    return [(n, "reactive" if n in REACTIVE_MODELS else notes.get(n, "")) for n in MODEL_NAMES]


def flow_rows() -> list[tuple[str, str]]:
    from crowdsim.flows import FLOWS

    return [(n, f"crowd.reactive.flows: - {{kind: {n}, count: N}}") for n in FLOWS.names()]


def backend_rows() -> list[tuple[str, str]]:
    from crowdsim.backend import backend_names

    notes = {
        "mujoco": "Digit in MuJoCo (MPC -> ALIP walking controller)",
        "lip": "MPC -> LIP step map (no MuJoCo)",
        "lip_direct": "the env's own LIP step map, no MPC (env level only)",
    }
    return [(name, notes.get(name, "")) for name in backend_names()]


ROWS: dict[str, Callable[[], list[tuple[str, str]]]] = {
    "scenarios": scenario_rows,
    "scenes": scene_rows,
    "planners": planner_rows,
    "models": model_rows,
    "flows": flow_rows,
    "backends": backend_rows,
}


def run(args: argparse.Namespace) -> int:
    rows = ROWS[args.kind]()
    width = max((len(name) for name, _ in rows), default=0)
    for name, note in rows:
        print(f"{name:<{width}}  {note}".rstrip())
    return 0
