"""Data flows one way: no module imports from a layer above its own (README, "Layout"). Every import counts,
function-level ones too: a lazy import is still a dependency."""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[2] / "spot_vapor"

# Bottom to top. A module may import its own layer and the layers below it.
LAYERS = (
    ("core", "config"),       # plain types, configuration, atomic writes, geometry, validation, engines
    ("sim",),                 # physics: worlds, vegetation, LiDAR, locomotion
    ("driver",),              # the backends behind one protocol: simulator, Spot SDK, VLP-16
    ("emulator",),            # the Spot API served from the simulator backend
    ("perception",),          # cost maps, terrain memory, stability features, observation
    ("models",),              # networks and model files
    ("control",),             # planner, context switch, scorers, safety, the loop
    ("datasets",),            # raw logs, bags, rewards, goal-conditioned datasets
    ("collection",),          # the wanderer, the operator, collect
    ("training",),            # CQL-SAC, IQL, BC, the trainer
    ("evaluation",),          # trials, Tables I and II, the exam
    ("gym",),                 # the Gymnasium environment and its Minari datasets
    ("bench",),               # measurement only
    ("commands",),            # the CLI's subcommands
    ("cli", "__main__", "__init__"),
)
RANK = {name: rank for rank, names in enumerate(LAYERS) for name in names}


def _layer(parts: tuple[str, ...]) -> str:
    """The layer of a module path inside the package: its top-level package or module name."""
    return parts[0][:-3] if len(parts) == 1 else parts[0]


def _imported(tree: ast.AST):
    """(line, module) of every spot_vapor import in a module."""
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "spot_vapor":
            if node.module == "spot_vapor":
                yield from ((node.lineno, f"spot_vapor.{alias.name}") for alias in node.names)
            else:
                yield node.lineno, node.module
        elif isinstance(node, ast.Import):
            yield from ((node.lineno, a.name) for a in node.names if a.name.split(".")[0] == "spot_vapor")


def upward_imports(package: Path = PACKAGE) -> list[str]:
    found = []
    for path in sorted(package.rglob("*.py")):
        source = _layer(path.relative_to(package).parts)
        for line, module in _imported(ast.parse(path.read_text(), str(path))):
            parts = module.split(".")[1:]
            target = parts[0] if parts else "__init__"
            if target not in RANK:
                found.append(f"{path.relative_to(package.parent)}:{line}: {module} is in no layer")
            elif RANK[target] > RANK[source]:
                found.append(f"{path.relative_to(package.parent)}:{line}: {source} imports {module}, a layer above")
    return found


def test_every_package_has_a_layer():
    packages = {_layer(p.relative_to(PACKAGE).parts) for p in PACKAGE.rglob("*.py")}
    assert packages <= set(RANK), f"place these in LAYERS: {sorted(packages - set(RANK))}"


def test_no_module_imports_from_a_layer_above_its_own():
    assert upward_imports() == []


def test_the_check_finds_an_upward_import(tmp_path):
    package = tmp_path / "spot_vapor"
    (package / "sim").mkdir(parents=True)
    (package / "sim" / "world.py").write_text("def load():\n    from spot_vapor.control.loop import run_trial\n")
    assert upward_imports(package) == ["spot_vapor/sim/world.py:2: sim imports spot_vapor.control.loop, a layer above"]
