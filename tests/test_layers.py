"""The package's import rules (docs/architecture.md): layers only import downwards, no module
imports another module's private name (a private module only from inside its package), only
the CLI prints, and no module is over 600 lines.

Every module of robot/, crowdsim/ and planners/ belongs to one layer (the longest prefix in
LAYERS); an import, at module level or inside a function, may name only its own layer or a
layer below.  A new module outside every prefix fails here: place it in docs/architecture.md
and in LAYERS.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("robot", "crowdsim", "planners")

# bottom up; each entry: (layer, module prefixes)
LAYERS: list[tuple[str, tuple[str, ...]]] = [
    ("robot", ("robot",)),
    ("base", ("crowdsim.errors", "crowdsim.registry", "crowdsim.data", "crowdsim.stats")),
    ("crowd", ("crowdsim.pedestrians", "crowdsim.world", "crowdsim.world_contacts",
               "crowdsim._world_step",
               "crowdsim._chipmunk_native", "crowdsim.routing", "crowdsim.obstacle_outline",
               "crowdsim.obstacles", "crowdsim.obstacle_gap", "crowdsim.wall_rows")),
    ("planners", ("planners",)),
    ("sim", ("crowdsim.flows", "crowdsim.backend", "crowdsim.robot_backends",
             "crowdsim.low_levels", "crowdsim.aggregate", "crowdsim.env", "crowdsim.yield_rule",
             "crowdsim.final_approach", "crowdsim.prediction", "crowdsim.prediction_models",
             "crowdsim.env_config", "crowdsim.env_scene", "crowdsim.env_infos",
             "crowdsim.lateral_check", "crowdsim.tracked_velocity", "crowdsim.dwell",
             "crowdsim.wall_motion",
             "crowdsim.substitution", "crowdsim.scene", "crowdsim.scene_builders",
             "crowdsim.env_history",
             "crowdsim.metrics", "crowdsim.recording", "crowdsim.recorder", "crowdsim.rewards",
             "crowdsim.proximity", "crowdsim.episode_stream",
             "crowdsim.actions", "crowdsim.lockstep", "crowdsim.obs_spec", "crowdsim.outcome",
             "crowdsim.gymnasium_env", "crowdsim.crowdsim_v0", "crowdsim.vector_env",
             "crowdsim.vector_groups", "crowdsim.async_vector_env",
             # the env renders (Gymnasium's render_mode) and the recorder writes playback
             "crowdsim.render")),
    ("app", ("crowdsim.scenario",
             "crowdsim.runner", "crowdsim.run_record",
             "crowdsim.scenario_tracks", "crowdsim.scenario_scene", "crowdsim.episode_outputs",
             "crowdsim.sweep",
             "crowdsim.plots", "crowdsim.bench")),
    ("cli", ("crowdsim.commands", "crowdsim.cli")),
]  # fmt: skip
# the package roots hold lazy fronts (crowdsim.parallel_env) and count as the top
TOP_LEVEL = {"crowdsim": "cli", "planners": "planners", "robot": "robot"}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def _layer(module: str) -> int:
    if module in TOP_LEVEL:
        return [name for name, _ in LAYERS].index(TOP_LEVEL[module])
    best, index = -1, None
    for i, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best:
                best, index = len(prefix), i
    if index is None:
        raise KeyError(module)
    return index


def _imports(path: Path) -> list[tuple[str, str | None, int]]:
    """(module, imported name or None, line) of every absolute import of the packages."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out += [(node.module, a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.Import):
            out += [(a.name, None, node.lineno) for a in node.names]
    return [x for x in out if x[0].split(".")[0] in PACKAGES]


MODULES = _modules()


def test_every_module_has_a_layer() -> None:
    missing = []
    for module in MODULES:
        try:
            _layer(module)
        except KeyError:
            missing.append(module)
    assert not missing, f"modules outside every layer (add them to LAYERS): {missing}"


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_run_down_the_layers(module: str) -> None:
    mine = _layer(module)
    up = [
        f"{MODULES[module].relative_to(ROOT)}:{line} imports {target} "
        f"({LAYERS[_layer(target)][0]} above {LAYERS[mine][0]})"
        for target, _, line in _imports(MODULES[module])
        if target not in TOP_LEVEL and _layer(target) > mine
    ]
    assert not up, "; ".join(up)


def _private_part(target: str, name: str | None) -> tuple[str, bool] | None:
    """(holder, is_module) of the first private part of ``target[.name]``: the module or
    package that holds it, and whether that part is a module (``_x.py``) or a name in one."""
    parts = target.split(".") + ([name] if name else [])
    for i, part in enumerate(parts):
        if part.startswith("_") and not part.startswith("__"):
            is_module = i < len(target.split(".")) or name is None
            if not is_module:  # `from a.b import _c`: _c may still be a submodule of a.b
                is_module = (ROOT / Path(*parts[: i + 1])).with_suffix(".py").exists() or (
                    ROOT / Path(*parts[: i + 1]) / "__init__.py"
                ).exists()
            return ".".join(parts[:i]), is_module
    return None


@pytest.mark.parametrize("module", sorted(MODULES))
def test_no_private_name_crosses_a_module(module: str) -> None:
    """A private name (``_x`` function, class or constant) is never imported from another
    module; a private module (``_x.py``) is imported only inside the package that holds it."""
    path = MODULES[module]
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    bad = []
    for target, name, line in _imports(path):
        private = _private_part(target, name)
        if private is None:
            continue
        holder, is_module = private
        allowed = (module, package) if is_module else (module,)
        if holder not in allowed:
            bad.append(f"{path.relative_to(ROOT)}:{line} imports {target}"
                       f"{'.' + name if name else ''}")  # fmt: skip
    assert not bad, "; ".join(bad)


def _prints_outside_main(tree: ast.AST) -> list[int]:
    """Lines of print() calls that are not inside a function called ``main``."""
    lines: list[int] = []

    def visit(node: ast.AST, in_main: bool) -> None:
        for child in ast.iter_child_nodes(node):
            inside = in_main or (isinstance(child, ast.FunctionDef) and child.name == "main")
            if (isinstance(child, ast.Call) and isinstance(child.func, ast.Name)
                    and child.func.id == "print" and not inside):  # fmt: skip
                lines.append(child.lineno)
            visit(child, inside)

    visit(tree, False)
    return lines


@pytest.mark.parametrize("module", sorted(MODULES))
def test_library_code_does_not_print(module: str) -> None:
    """Only the CLI (crowdsim.commands, crowdsim.cli) and script ``main()``s print; the
    library reports through ``logging`` (shown on stderr by the CLI) or return values."""
    if _layer(module) == [name for name, _ in LAYERS].index("cli"):
        return
    path = MODULES[module]
    lines = _prints_outside_main(ast.parse(path.read_text()))
    assert not lines, f"{path.relative_to(ROOT)} prints at lines {lines}"


MAX_MODULE_LINES = 600


def test_no_module_is_over_600_lines() -> None:
    """Small modules, one concern each (issue 18): a module that grows past 600 lines is split
    by concern (as robot/walker.py into gait, walker and single_support)."""
    long = {
        str(path.relative_to(ROOT)): n
        for path in MODULES.values()
        if (n := len(path.read_text().splitlines())) > MAX_MODULE_LINES
    }
    assert not long, f"modules over {MAX_MODULE_LINES} lines: {long}"
