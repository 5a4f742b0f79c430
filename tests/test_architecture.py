"""The layers' boundaries (docs/architecture.md): algorithms never import the simulator, the ground-truth
geometry, the mission, ROS I/O or the figures; core imports nothing else of sarbot."""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "sarbot"
ALGORITHMS = ("core", "slam", "nav", "explore", "perception")
FORBIDDEN = {"sim", "world", "mission", "io", "viz", "cli", "cli_detector", "cli_plugins"}


def sarbot_imports(path: Path) -> set[str]:
    """The sarbot packages a module imports (at any depth of the file: also imports inside functions)."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        names = []
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        out |= {n.split(".")[1] for n in names if n.startswith("sarbot.")}
    return out


@pytest.mark.parametrize("package", ALGORITHMS)
def test_algorithms_stay_off_the_simulator_and_ground_truth(package: str) -> None:
    modules = sorted((SRC / package).rglob("*.py"))
    assert modules
    allowed = {"core"} if package == "core" else set(ALGORITHMS)
    bad = {
        str(m.relative_to(SRC)): sorted(sarbot_imports(m) - allowed)
        for m in modules
        if sarbot_imports(m) - allowed or sarbot_imports(m) & FORBIDDEN
    }
    assert not bad, f"imports across the layers: {bad}"


def test_the_check_sees_an_import_inside_a_function(tmp_path: Path) -> None:
    f = tmp_path / "m.py"
    f.write_text("def f():\n    from sarbot.sim.backend import MujocoRobot\n    import sarbot.viz.maps\n")
    assert sarbot_imports(f) == {"sim", "viz"}
