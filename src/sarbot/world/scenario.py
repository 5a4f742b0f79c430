"""The scenario format (DESIGN.md section 3) as validated pydantic models, and its loader.

Every error names the file and the field (``office.yaml: obstacles.1.center: ...``); unknown keys are rejected.
Beyond the types, :func:`check_geometry` rejects objects outside the outer walls and a robot start that
collides with something.
"""

from __future__ import annotations

import math
import os
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from sarbot.core.documents import DocumentError, field_path, one_line, parse_yaml, read_yaml, validate_strict

Vec2 = tuple[float, float]
PositiveFloat = Annotated[float, Field(gt=0)]


class ScenarioError(ValueError):
    """A scenario that cannot be used; the message names the file and the field."""


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Wall(_Model):
    """A straight interior wall segment between its centre-line end points."""

    start: Vec2
    end: Vec2
    thickness: PositiveFloat = 0.1
    height: PositiveFloat | None = None  # default: the scenario's wall_height

    @model_validator(mode="after")
    def _has_length(self) -> Wall:
        if math.hypot(self.end[0] - self.start[0], self.end[1] - self.start[1]) < 1e-3:
            raise ValueError("start and end are the same point (a wall needs a length)")
        return self


class BoxObstacle(_Model):
    shape: Literal["box"]
    center: Vec2
    size: tuple[PositiveFloat, PositiveFloat]
    height: PositiveFloat = 1.0
    yaw: float = 0.0


class CylinderObstacle(_Model):
    shape: Literal["cylinder"]
    center: Vec2
    radius: PositiveFloat
    height: PositiveFloat = 1.0


Obstacle = Annotated[BoxObstacle | CylinderObstacle, Field(discriminator="shape")]


class Fire(_Model):
    """An emissive fire source, a box of footprint ``size`` standing on the floor."""

    center: Vec2
    size: tuple[PositiveFloat, PositiveFloat] = (0.8, 0.8)
    height: PositiveFloat = 1.0


class Smoke(_Model):
    """A semi-transparent smoke volume (camera only; LiDAR sees through it). density in [0, 1] is its opacity."""

    center: Vec2
    radius: PositiveFloat
    height: PositiveFloat = 2.0
    density: Annotated[float, Field(ge=0.0, le=1.0)] = 0.5


class Victim(_Model):
    """A person: blue cylinder with a head sphere on top."""

    center: Vec2
    radius: PositiveFloat = 0.3
    height: PositiveFloat = 1.2


class RobotSpec(_Model):
    start: tuple[float, float, float] = (0.0, 0.0, 0.0)  # x (m), y (m), yaw (rad)


MAX_SIDE_M = 150.0  # the top-down camera's orthographic view must stay below MuJoCo's 180 (length units)
MAX_OBJECTS = 2000  # walls, obstacles, fires, smoke and victims together: beyond, a simulator of its own
MAX_HEIGHT_M = 20.0
MAX_ROBOTS = 16


class Scenario(_Model):
    name: str
    size: tuple[Annotated[float, Field(gt=0, le=MAX_SIDE_M)], Annotated[float, Field(gt=0, le=MAX_SIDE_M)]]
    wall_thickness: PositiveFloat = 0.2
    wall_height: PositiveFloat = 1.0
    walls: list[Wall] = Field(default_factory=list)
    obstacles: list[Obstacle] = Field(default_factory=list)
    fires: list[Fire] = Field(default_factory=list)
    smoke: list[Smoke] = Field(default_factory=list)
    victims: list[Victim] = Field(default_factory=list)
    robot: RobotSpec = Field(default_factory=RobotSpec)
    # a team's starts (robot 0 first); ``robot`` is robot 0 when only ``robots`` is given
    robots: list[RobotSpec] = Field(default_factory=list, max_length=MAX_ROBOTS)

    @model_validator(mode="after")
    def _consistent(self) -> Scenario:
        """Rules across fields: walls that fit the building, a building the robot fits in, a bounded size."""
        if self.wall_thickness * 2 + 0.5 > min(self.size):
            raise ValueError(f"wall_thickness ({self.wall_thickness:g} m) leaves no room inside size {self.size}")
        n = len(self.walls) + len(self.obstacles) + len(self.fires) + len(self.smoke) + len(self.victims)
        if n > MAX_OBJECTS:
            raise ValueError(f"{n} objects: at most {MAX_OBJECTS} (walls, obstacles, fires, smoke, victims)")
        heights = [self.wall_height, *(w.height or 0.0 for w in self.walls), *(o.height for o in self.obstacles)]
        if max(heights) > MAX_HEIGHT_M:
            raise ValueError(f"heights up to {MAX_HEIGHT_M:g} m (a building's storey), got {max(heights):g}")
        if self.robots and "robot" not in self.model_fields_set:
            object.__setattr__(self, "robot", self.robots[0])  # frozen: set once, while validating
        if self.robots and self.robots[0] != self.robot:
            raise ValueError("robot and robots.0 give different starts: give robots alone (robot 0 is its first)")
        return self

    @property
    def inner_half_extent(self) -> Vec2:
        """Half size of the free interior (to the inner faces of the outer walls)."""
        return (self.size[0] / 2 - self.wall_thickness / 2, self.size[1] / 2 - self.wall_thickness / 2)


BUILTIN_DIR = "scenarios"


def builtin_names() -> list[str]:
    root = resources.files("sarbot.world") / BUILTIN_DIR
    return sorted(p.name.removesuffix(".yaml") for p in root.iterdir() if p.name.endswith(".yaml"))


def _format_validation(source: str, exc: ValidationError) -> str:
    lines = []
    for err in exc.errors():
        loc = field_path(tuple(p for p in err["loc"] if p not in ("box", "cylinder")))
        if err["type"] == "extra_forbidden":
            lines.append(f"{source}: {loc}: unknown key")
        else:
            lines.append(f"{source}: {loc or '<root>'}: {one_line(err['msg'])}")
    return "; ".join(lines)


def parse_scenario(data: object, source: str = "<scenario>") -> Scenario:
    """Validate a decoded YAML document; raise :class:`ScenarioError` naming ``source`` and the field."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: a scenario must be a YAML mapping, got {type(data).__name__}")
    try:
        scenario = validate_strict(Scenario, data)
    except ValidationError as exc:
        raise ScenarioError(_format_validation(source, exc)) from None
    except DocumentError as exc:
        raise ScenarioError(f"{source}: {exc}") from None
    problems = check_geometry(scenario)
    if problems:
        raise ScenarioError("; ".join(f"{source}: {p}" for p in problems))
    return scenario


def scenario_yaml(scenario: Scenario, header: str = "") -> str:
    """The scenario as YAML in the format :func:`load_scenario` reads (``header``: comment lines put first)."""
    head = "".join(f"# {line}\n" for line in header.splitlines())
    return head + yaml.safe_dump(scenario.model_dump(mode="json"), sort_keys=False, default_flow_style=None)


def load_scenario(name_or_path: str | os.PathLike[str]) -> Scenario:
    """Load a built-in scenario by name (``warehouse``) or a YAML file by path."""
    text_name = str(name_or_path)
    path = Path(text_name)
    if path.suffix in (".yaml", ".yml") or path.exists() or os.sep in text_name:
        if not path.is_file():
            raise ScenarioError(f"{path}: scenario file not found")
        try:
            data = read_yaml(path)
        except DocumentError as exc:
            raise ScenarioError(str(exc)) from None
        return parse_scenario(data, path.name)
    names = builtin_names()
    if text_name not in names:
        raise ScenarioError(f"unknown scenario '{text_name}': built-in ones are {', '.join(names)}, or give a path")
    res = resources.files("sarbot.world") / BUILTIN_DIR / f"{text_name}.yaml"
    return parse_scenario(parse_yaml(res.read_text(), f"{text_name}.yaml"), f"{text_name}.yaml")


def check_geometry(scenario: Scenario) -> list[str]:
    """Field-named problems: objects outside the outer walls, a robot start that collides with something."""
    from sarbot.world.geometry import ROBOT_CLEARANCE_RADIUS_M, scenario_shapes

    hx, hy = scenario.inner_half_extent
    problems = []
    shapes = scenario_shapes(scenario, include_outer_walls=False)
    for shape in shapes:
        x0, y0, x1, y1 = shape.bounds()
        if shape.kind == "wall":
            # interior walls may run into the outer walls, not past their outer faces
            ox, oy = (
                scenario.size[0] / 2 + scenario.wall_thickness / 2,
                scenario.size[1] / 2 + scenario.wall_thickness / 2,
            )
            if x0 < -ox - 1e-6 or x1 > ox + 1e-6 or y0 < -oy - 1e-6 or y1 > oy + 1e-6:
                problems.append(
                    f"{shape.field}: runs outside the building (its outer walls end at +-{ox:g} x +-{oy:g} m)"
                )
            continue
        if x0 < -hx - 1e-9 or x1 > hx + 1e-9 or y0 < -hy - 1e-9 or y1 > hy + 1e-9:
            problems.append(f"{shape.field}: lies outside the walls (interior is +-{hx:g} x +-{hy:g} m)")
    starts = [(f"robots.{k}.start", rs.start) for k, rs in enumerate(scenario.robots)] or [
        ("robot.start", scenario.robot.start)
    ]
    for field, start in starts:
        problems += start_problems(field, start, scenario)
    r = ROBOT_CLEARANCE_RADIUS_M
    for k, (field, (x, y, _)) in enumerate(starts):
        for other, (ox, oy, _) in starts[:k]:
            if math.hypot(x - ox, y - oy) < 2 * r:
                problems.append(f"{field}: ({x:g}, {y:g}) collides with the robot at {other}")
    return problems


def start_problems(field: str, start: tuple[float, float, float], scenario: Scenario) -> list[str]:
    """Why a robot cannot start at ``start`` (x, y, yaw): outside the walls, touching something, not finite."""
    from sarbot.world.geometry import ROBOT_CLEARANCE_RADIUS_M, scenario_shapes

    hx, hy = scenario.inner_half_extent
    sx, sy, yaw = start
    r = ROBOT_CLEARANCE_RADIUS_M
    problems = []
    if abs(sx) > hx - r or abs(sy) > hy - r:
        problems.append(f"{field}: ({sx:g}, {sy:g}) is outside the walls or touching them")
    for shape in scenario_shapes(scenario, include_outer_walls=False):
        if shape.kind == "smoke":
            continue
        if shape.distance(sx, sy) < r:
            problems.append(f"{field}: ({sx:g}, {sy:g}) collides with {shape.field}")
    if not math.isfinite(sx + sy + yaw):
        problems.append(f"{field}: must be finite")
    return problems
