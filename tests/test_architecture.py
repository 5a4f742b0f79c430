"""The layers' boundaries (docs/architecture.md): algorithms never import the simulator, the ground-truth
geometry, the mission, the runners, ROS I/O or the figures; core imports nothing else of sarbot; figures and ROS
I/O take data, never the orchestrator; the mission package holds the orchestrator alone; the CLI is a package."""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "sarbot"
ALGORITHMS = ("core", "slam", "nav", "explore", "perception")
FORBIDDEN = {"sim", "world", "mission", "runners", "io", "viz", "cli"}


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


@pytest.mark.parametrize("package", ["viz", "io"])
def test_figures_and_ros_io_take_data_not_the_orchestrator(package: str) -> None:
    """viz/ and io/ draw and convert snapshots and messages: they import no mission, runner or command."""
    bad = {
        str(m.relative_to(SRC)): sorted(sarbot_imports(m) & {"mission", "runners", "cli", "sim", "world"})
        for m in sorted((SRC / package).rglob("*.py"))
        if sarbot_imports(m) & {"mission", "runners", "cli", "sim", "world"}
    }
    assert not bad, f"{package} reaches up: {bad}"


def test_the_mission_package_holds_the_orchestrator_alone() -> None:
    """mission/ imports no runner of another command and no command line; runners import no command line."""
    for package, banned in (("mission", {"runners", "cli"}), ("runners", {"cli"})):
        bad = {
            str(m.relative_to(SRC)): sorted(sarbot_imports(m) & banned)
            for m in sorted((SRC / package).rglob("*.py"))
            if sarbot_imports(m) & banned
        }
        assert not bad, f"{package} imports {bad}"


def test_the_command_line_is_a_package_of_command_groups() -> None:
    cli = SRC / "cli"
    assert (cli / "__init__.py").is_file() and not (SRC / "cli.py").exists()
    assert not list(SRC.glob("cli_*.py")), "command modules live in sarbot/cli/"
    groups = {p.stem for p in cli.glob("*.py")} - {"__init__", "__main__", "common"}
    assert {"mission", "detector", "plugins"} <= groups
    # nothing below the command line imports it
    users = {
        str(m.relative_to(SRC))
        for m in SRC.rglob("*.py")
        if "cli" in sarbot_imports(m) and m.relative_to(SRC).parts[0] != "cli"
    }
    assert not users, f"modules importing the CLI: {users}"


def test_every_module_is_under_500_lines() -> None:
    long = {str(m.relative_to(SRC)): n for m in SRC.rglob("*.py") if (n := len(m.read_text().splitlines())) > 500}
    assert not long, f"split these modules: {long}"
