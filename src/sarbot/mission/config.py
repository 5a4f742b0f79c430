"""One validated configuration tree for a mission (every tunable: rates, robot, SLAM, navigation, exploration).

``sarbot config`` prints the defaults as YAML; ``sarbot run --config FILE.yaml`` overrides any part of it (unknown
keys are errors naming the field). Stage factories unpack it into the plain parameter objects of each layer, so
the algorithms never see this tree.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, ValidationInfo, field_validator

from sarbot.core.documents import DocumentError, format_errors, read_yaml, validate_strict
from sarbot.core.plugins import PluginError, is_path, load_plugins
from sarbot.explore.explorer import ExplorerParams
from sarbot.nav.dwa import DwaParams
from sarbot.nav.navigator import NavParams
from sarbot.perception.node import PerceptionParams
from sarbot.sim.config import SimConfig
from sarbot.slam.config import SlamConfig
from sarbot.slam.scan_filter import SpeckleParams

Pos = Annotated[float, Field(gt=0)]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class DwaConfig(_Model):
    horizon_s: Pos = 1.5
    linear_samples: Annotated[int, Field(ge=3)] = 9
    angular_samples: Annotated[int, Field(ge=3)] = 21
    lookahead_m: Pos = 0.7
    w_goal: float = 2.0
    w_path: float = 1.5
    w_heading: float = 0.4
    w_obstacle: float = 0.6
    w_speed: float = 0.5
    # roll out the twist the wheels' top speed leaves (|v| + |omega| b/2 <= sim.robot.max_linear_mps), not the
    # command: a turn at full speed slows the robot (docs/navigation.md)
    wheel_limit: bool = True


class NavConfig(_Model):
    planner: str = "dijkstra"
    controller: str = "dwa"
    unknown_is_lethal: bool = False  # plan through unknown space (optimistic, for exploration) or not
    replan_period_s: Pos = 1.0  # the costmap's refresh and the path's check
    # a path that still holds is searched again once this old per metre of its length (0: every period), at most
    path_age_per_m_s: Annotated[float, Field(ge=0)] = 0.0
    path_max_age_s: Pos = 10.0
    path_deviation_m: Pos = 0.5  # a robot this far from its path plans again
    path_cost_rise: Annotated[float, Field(ge=0)] = 0.1  # ... and one whose path's cost ahead rose by this share
    goal_tolerance_m: Pos = 0.15
    stalled_goal_tolerance_m: Pos = 0.3  # stalled this close to its goal, the robot has reached it
    inflation_radius_m: Pos = 0.8
    cost_scaling: Pos = 4.0
    progress_m: Pos = 0.5
    progress_window_s: Pos = 10.0
    max_recoveries: Annotated[int, Field(ge=0)] = 4
    goal_timeout_s: Pos = 180.0
    # after a stall the next stretch of its path is closed to the planner for a while, so that the robot looks for
    # another way instead of driving back into the spot it could not get through (length 0: off)
    stall_keep_out_m: Annotated[float, Field(ge=0)] = 0.5
    stall_keep_out_s: Pos = 300.0
    dwa: DwaConfig = Field(default_factory=DwaConfig)

    @field_validator("planner", "controller")
    @classmethod
    def _registered(cls, v: str, info: ValidationInfo) -> str:
        from sarbot.nav.controllers import controller_names
        from sarbot.nav.planner import planner_names

        names = planner_names() if info.field_name == "planner" else controller_names()
        if v not in names:
            raise ValueError(f"unknown {info.field_name} {v!r}; choose one of {', '.join(names)}")
        return v


class ExploreConfig(_Model):
    period_s: Pos = 1.0
    empty_searches_to_stop: Annotated[int, Field(ge=1)] = 3
    blacklist_s: Pos = 60.0
    # a goal reached within this of where the robot stood when it was sent is blacklisted (0: off; docs/exploration.md)
    reached_in_place_m: Annotated[float, Field(ge=0)] = 0.1
    return_to_start: bool = False
    # a frontier goal the robot stalls this close to counts as reached (its unknown area is then in LiDAR range);
    # the hall's tight spots beside shelves and a fire stalled the robot 0.3-0.7 m short, and each such goal cost
    # a minute of recoveries before it failed
    goal_stalled_tolerance_m: Pos = 0.75
    # the gain strategy (explore/strategies.py): a radian of turning counts as this much path; a new goal must be
    # this much better than the running one; the gain disc's radius as a share of the LiDAR range
    gain_turn_cost_m_per_rad: Annotated[float, Field(ge=0)] = 0.8
    gain_hysteresis: Annotated[float, Field(ge=1)] = 1.5
    gain_range_fraction: Annotated[float, Field(gt=0, le=2)] = 0.8
    gain_min_m2: Annotated[float, Field(ge=0)] = 1.0  # frontiers with less unknown area in range are left
    gain_ray_cast: bool = False  # score the unknown area rays could see from a goal, not all of it within range
    gain_ray_cast_disc_weight: Annotated[float, Field(ge=0)] = 0.05  # ray-cast gain + this share of the disc count
    # unknown cells behind the walls seen so far (nearer to a wall than to free space, not in a pocket) count this
    # much of the gain (1: as any other unknown cell; 0: not at all)
    gain_behind_walls_weight: Annotated[float, Field(ge=0, le=1)] = 1.0
    # while a goal runs, the map beyond the first path-cost window (twice the LiDAR range) is searched only this
    # often; between, a goal within that window replaces the running one only when it beats it by the hysteresis
    gain_far_period_s: Pos = 5.0
    gain_far_stride: Annotated[int, Field(ge=1)] = 2  # those windows' lattice, in map cells (0.05 m each)
    # the tour strategy (explore/strategies.py): frontier pieces at most this many metres on a side; the running
    # goal is kept while a tour starting there is at most this much longer; straight lines between viewpoints
    # times this stand for their path lengths
    tour_piece_m: Annotated[float, Field(gt=0)] = 2.0
    tour_hysteresis_m: Annotated[float, Field(ge=0)] = 1.0
    tour_detour_factor: Annotated[float, Field(ge=1)] = 1.0
    # the tour's own weight of the unknown space behind the walls seen so far (as gain_behind_walls_weight)
    tour_behind_walls_weight: Annotated[float, Field(ge=0, le=1)] = 0.25
    # a team: the tour after the goal, up to this many sensor ranges along it, is claimed with the goal (0: the goal
    # alone; docs/team.md)
    tour_route_ranges: Annotated[float, Field(ge=0)] = 0.0
    # a team: the frontier's viewpoints split among the robots still exploring, each touring its own share
    tour_team_split: bool = False
    # settings of the chosen strategy by its attribute names, over the ones above (a plugin strategy's own, too)
    strategy_options: dict[str, float | bool] = Field(default_factory=dict)


class YoloConfig(_Model):
    model: str | None = None  # path to a YOLOv8 ONNX model; None: the one shipped in the package
    conf_threshold: Annotated[float, Field(gt=0, lt=1)] = 0.35
    # smoke's own operating point: the simulator's false smoke (thin interior walls seen edge-on) scores low; over
    # the office and hall pose grid the shipped model keeps 251 of the 294 true smoke boxes it has at 0.35, and none
    # of its 3 false ones (docs/perception.md)
    smoke_conf_threshold: Annotated[float, Field(gt=0, lt=1)] | None = 0.6
    threads: Annotated[int, Field(ge=1, le=64)] = 1


class PerceptionConfig(_Model):
    enabled: bool = True
    camera_hz: Pos = 2.0
    range_source: Literal["depth", "lidar", "constant"] = "depth"
    constant_range_m: Pos = 2.0
    victim_radius_m: Annotated[float, Field(ge=0)] = 0.3
    victim_circle_fit: bool = True  # with depth: the centre of the circle of that radius through the visible arc
    fire_half_size_m: Annotated[float, Field(ge=0)] = 0.4  # assumed by the colour rule; YOLO boxes measure it
    fire_max_box_fraction: Annotated[float, Field(gt=0, le=1)] = 0.6  # wider fire boxes: close-ups, leads only
    fire_box_fit: bool = True  # with depth and YOLO: the fire's centre from a square fitted to its visible faces
    # a learned fire box with fewer flame-coloured pixels (the HSV rule's mask) than this is dropped: the detector
    # takes thin wall ends for fire (scores to 0.40) in boxes with none (0: no test)
    fire_min_colour_px: Annotated[int, Field(ge=0)] = 10
    min_area_px: Annotated[int, Field(ge=1)] = 400
    max_range_m: Pos = 4.0
    min_views: Annotated[int, Field(ge=1)] = 2
    gate_m: Pos = 0.8
    # smoke columns are wider than other hazards: rays through a 2.4 m column's box centres meet up to its radius
    # from the axis, on either side (1.5 m split the hall's columns into two tracks: false reports)
    smoke_gate_m: Pos = 2.5
    # smoke rises from its source: a smoke track whose rays pass (median) this close to a reported fire is placed
    # at that fire, one report per fire (0: off, smoke placed where its rays cross)
    smoke_source_gate_m: Annotated[float, Field(ge=0)] = 1.0
    # smoke that is no reported fire's needs this many views: a column is in view for many frames (15-95 views in
    # the missions measured), the detector's smoke false alarms (thin walls seen edge-on) for a few (4-8)
    smoke_alone_min_views: Annotated[int, Field(ge=1)] = 10
    # a fire or victim box bordered by a surface this much nearer than the object's front is partly hidden by it
    # (a partial view, which gives way to whole ones; 0: no test)
    occlusion_gap_m: Annotated[float, Field(ge=0)] = 0.2
    fire_near_view_m: Pos = 3.0  # the inspector looks again at a fire seen whole only from farther than this
    inspect_partial: bool = True  # after exploration, look again at hazards seen only in part
    visual_sweep: bool = True  # then visit the object surfaces the camera never saw, nearest first
    max_inspections: Annotated[int, Field(ge=0)] = 12
    gate_frames: bool = True  # take a frame only when the view holds something new (mission/camera_gate.py)
    gate_new_cells: Annotated[int, Field(ge=0)] = 4
    gate_max_gap_s: Pos = 4.0
    async_detection: bool = True  # detect on a worker thread; results applied at the next camera tick
    fire_detector: str = "yolo"  # "yolo" (the shipped YOLOv8n ONNX model) or "hsv" (paper-mode colour rule)
    yolo: YoloConfig = Field(default_factory=YoloConfig)

    @field_validator("fire_detector")
    @classmethod
    def _known_detector(cls, v: str) -> str:
        from sarbot.perception.fire import fire_detector_names

        if v not in fire_detector_names():
            raise ValueError(f"unknown fire detector {v!r}; choose one of {', '.join(fire_detector_names())}")
        return v


class RatesConfig(_Model):
    control_hz: Pos = 10.0
    coverage_sample_s: Pos = 1.0
    map_refresh_s: Pos = 0.5


class ScanFilterConfig(_Model):
    """The speckle filter between the LiDAR and the stack (slam/scan_filter.py; ROS laser_filters' speckle filter):
    a return stays when ``min_neighbours`` of the ``window`` beams on either side lie within
    ``max_range_difference_m + range_difference_frac * range`` of it."""

    speckle: bool = False
    window: Annotated[int, Field(ge=1, le=10)] = 2
    min_neighbours: Annotated[int, Field(ge=1, le=20)] = 1
    max_range_difference_m: Annotated[float, Field(ge=0)] = 0.05
    range_difference_frac: Annotated[float, Field(ge=0)] = 0.05


class CommsConfig(_Model):
    """The team's radio (mission/comms.py): a message reaches a teammate within ``range_m`` of the sender when it
    was sent (None: any distance), ``latency_s`` later, unless it is dropped (probability ``drop_prob``); each robot
    broadcasts its pose, goal, map and hazards every ``period_s``."""

    range_m: Pos | None = None
    latency_s: Annotated[float, Field(ge=0)] = 0.0
    drop_prob: Annotated[float, Field(ge=0, lt=1)] = 0.0
    period_s: Pos = 0.5


class TeamConfig(_Model):
    """Several robots in one building (mission/team.py). ``claim_weight``: how much of a frontier goal's value a
    teammate headed there takes (Burgard et al. 2005); a robot gives way to a teammate of lower index that comes
    within ``yield_distance_m`` ahead of it (within ``yield_cone_deg`` of its heading), for at most ``yield_max_s``
    per encounter; hazards reported by several
    robots within ``fuse_radius_m`` of each other are one hazard."""

    # robots in the team (None: as many as the scenario's robots list names, else 1; sarbot run --robots wins)
    robots: Annotated[int, Field(ge=1, le=16)] | None = None
    # false: the robots do not know where the others started; robot 0 finds their maps' frames by matching maps
    known_starts: bool = True
    comms: CommsConfig = Field(default_factory=CommsConfig)
    claim_weight: Annotated[float, Field(ge=0, le=1)] = 0.9
    # a frontier goal nearer a teammate than the robot keeps this much of its value (1: no split)
    nearer_weight: Annotated[float, Field(ge=0, le=1)] = 1.0
    yield_distance_m: Annotated[float, Field(ge=0)] = 1.0
    yield_cone_deg: Annotated[float, Field(ge=0, le=180)] = 45.0  # "ahead": within this of the heading, either side
    yield_max_s: Annotated[float, Field(ge=0)] = 5.0
    teammate_radius_m: Pos = 0.25  # a teammate's footprint: LiDAR returns within it are dropped before SLAM
    fuse_radius_m: Pos = 0.5


class MissionConfig(_Model):
    # plugin modules (Python files or module names) that register strategies, planners, controllers or fire
    # detectors (core/plugins.py); a relative file path is relative to the config file
    plugins: list[str] = Field(default_factory=list)
    rates: RatesConfig = Field(default_factory=RatesConfig)
    sim: SimConfig = Field(default_factory=SimConfig)
    scan_filter: ScanFilterConfig = Field(default_factory=ScanFilterConfig)
    slam: SlamConfig = Field(default_factory=SlamConfig)
    nav: NavConfig = Field(default_factory=NavConfig)
    explore: ExploreConfig = Field(default_factory=ExploreConfig)
    perception: PerceptionConfig = Field(default_factory=PerceptionConfig)
    team: TeamConfig = Field(default_factory=TeamConfig)


class ConfigError(ValueError):
    """A configuration file that cannot be used; the message names the file and field."""


def load_config(path: str | os.PathLike[str] | None) -> MissionConfig:
    """The mission configuration: the defaults, overridden by the YAML file at ``path`` (strictly validated:
    core.documents). Errors name the file and the field."""
    if path is None:
        return MissionConfig()
    p = Path(path)
    try:
        data = read_yaml(p)
    except DocumentError as exc:
        raise ConfigError(str(exc)) from None
    data = {} if data is None else data
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: a configuration must be a YAML mapping")
    if set(data) == {"mission"} and isinstance(data["mission"], dict):
        data = data["mission"]  # a run folder's config.yaml: the resolved config under "mission"
    # the plugins first: the rest of the file may name what they register
    plugins = data.get("plugins", [])
    if not isinstance(plugins, list) or not all(isinstance(x, str) for x in plugins):
        raise ConfigError(f"{p}: plugins: a list of Python files or module names")
    data = {**data, "plugins": [_absolute(x, p.parent) for x in plugins]}
    try:
        load_plugins(data["plugins"])
    except PluginError as exc:
        raise ConfigError(f"{p}: plugins: {exc}") from None
    try:
        return validate_strict(MissionConfig, data)
    except ValidationError as exc:
        raise ConfigError("; ".join(format_errors(str(p), exc))) from None
    except DocumentError as exc:
        raise ConfigError(f"{p}: {exc}") from None


def _absolute(spec: str, base: Path) -> str:
    """A plugin file named relative to ``base`` (its config file's folder, or the working folder), made absolute
    so that a saved config works anywhere; a module name as it is."""
    if not is_path(spec):
        return spec
    q = Path(spec).expanduser()
    return str(q if q.is_absolute() else (base / q).resolve())


def load_plugin_specs(specs: list[str]) -> list[str]:
    """Load plugins named on the command line (file paths made absolute, as they are recorded); load them before
    the config file, which may name what they register."""
    specs = [_absolute(s, Path.cwd()) for s in specs]
    load_plugins(specs)
    return specs


def with_plugins(cfg: MissionConfig, specs: list[str]) -> MissionConfig:
    """``cfg`` with more plugins (``sarbot run --plugin``), loaded now and recorded in the config."""
    specs = load_plugin_specs(specs)
    return cfg.model_copy(update={"plugins": [*cfg.plugins, *(s for s in specs if s not in cfg.plugins)]})


def check_strategy_options(cfg: MissionConfig, strategy: str) -> None:
    """Every name in ``explore.strategy_options`` must be a setting of ``strategy`` (a typo would do nothing)."""
    from sarbot.explore.strategies import strategy_class

    cls = strategy_class(strategy)
    unknown = [k for k in cfg.explore.strategy_options if not hasattr(cls, k)]
    if unknown:
        raise ConfigError(f"explore.strategy_options: {', '.join(unknown)}: not a setting of strategy {strategy!r}")


def defaults_yaml() -> str:
    return yaml.safe_dump(MissionConfig().model_dump(mode="json"), sort_keys=False)


def speckle_params(cfg: MissionConfig) -> SpeckleParams | None:
    """The speckle filter's parameters, or None when it is off."""
    f = cfg.scan_filter
    if not f.speckle:
        return None
    return SpeckleParams(f.window, f.min_neighbours, f.max_range_difference_m, f.range_difference_frac)


def slam_config(cfg: MissionConfig) -> SlamConfig:
    """The SLAM settings, with the odometry heading model of the robot's odometry: a robot whose heading comes from
    its wheels (``sim.odometry.heading_source: wheels``) gets the wheel model unless the config sets
    ``slam.gyro_bias_memory_s`` itself."""
    if cfg.sim.odometry.heading_source == "wheels" and "gyro_bias_memory_s" not in cfg.slam.model_fields_set:
        return cfg.slam.model_copy(update={"gyro_bias_memory_s": 0.0})
    return cfg.slam


def nav_params(cfg: MissionConfig) -> NavParams:
    n, d, r = cfg.nav, cfg.nav.dwa, cfg.sim.robot
    dwa = DwaParams(
        max_linear_mps=r.max_linear_mps,
        max_angular_radps=r.max_angular_radps,
        wheel_rim_speed_mps=r.max_linear_mps if d.wheel_limit else 0.0,
        half_track_m=r.wheel_separation_m / 2.0,
        linear_accel_mps2=r.max_linear_accel_mps2,
        angular_accel_radps2=r.max_angular_accel_radps2,
        control_period_s=1.0 / cfg.rates.control_hz,
        horizon_s=d.horizon_s,
        linear_samples=d.linear_samples,
        angular_samples=d.angular_samples,
        lookahead_m=d.lookahead_m,
        w_goal=d.w_goal,
        w_path=d.w_path,
        w_heading=d.w_heading,
        w_obstacle=d.w_obstacle,
        w_speed=d.w_speed,
    )
    return NavParams(
        planner=n.planner,
        controller=n.controller,
        unknown_is_lethal=n.unknown_is_lethal,
        replan_period_s=n.replan_period_s,
        path_age_per_m_s=n.path_age_per_m_s,
        path_max_age_s=n.path_max_age_s,
        path_deviation_m=n.path_deviation_m,
        path_cost_rise=n.path_cost_rise,
        goal_tolerance_m=n.goal_tolerance_m,
        stalled_goal_tolerance_m=n.stalled_goal_tolerance_m,
        inflation_radius_m=n.inflation_radius_m,
        cost_scaling=n.cost_scaling,
        progress_m=n.progress_m,
        progress_window_s=n.progress_window_s,
        max_recoveries=n.max_recoveries,
        goal_timeout_s=n.goal_timeout_s,
        stall_keep_out_m=n.stall_keep_out_m,
        stall_keep_out_s=n.stall_keep_out_s,
        dwa=dwa,
    )


def explorer_params(cfg: MissionConfig, strategy: str) -> ExplorerParams:
    e = cfg.explore
    return ExplorerParams(
        strategy=strategy,
        period_s=e.period_s,
        empty_searches_to_stop=e.empty_searches_to_stop,
        blacklist_s=e.blacklist_s,
        reached_in_place_m=e.reached_in_place_m,
        sensor_range_m=cfg.sim.lidar.range_max_m,
        return_to_start=e.return_to_start,
        strategy_options={
            "turn_cost_m_per_rad": e.gain_turn_cost_m_per_rad,
            "hysteresis": e.gain_hysteresis,
            "range_fraction": e.gain_range_fraction,
            "min_gain_m2": e.gain_min_m2,
            "ray_cast_gain": e.gain_ray_cast,
            "ray_cast_disc_weight": e.gain_ray_cast_disc_weight,
            "behind_walls_weight": e.tour_behind_walls_weight if strategy == "tour" else e.gain_behind_walls_weight,
            "far_period_s": e.gain_far_period_s,
            "far_stride": e.gain_far_stride,
            "piece_m": e.tour_piece_m,
            "hysteresis_m": e.tour_hysteresis_m,
            "detour_factor": e.tour_detour_factor,
            "route_ranges": e.tour_route_ranges,
            "team_split": e.tour_team_split,
            **e.strategy_options,
        },
        claim_weight=cfg.team.claim_weight,
        nearer_weight=cfg.team.nearer_weight,
    )


def perception_params(cfg: MissionConfig) -> PerceptionParams:
    p = cfg.perception
    return PerceptionParams(
        range_source=p.range_source,
        constant_range_m=p.constant_range_m,
        victim_radius_m=p.victim_radius_m,
        victim_circle_fit=p.victim_circle_fit,
        fire_half_size_m=p.fire_half_size_m,
        fire_max_box_fraction=p.fire_max_box_fraction,
        fire_box_fit=p.fire_box_fit,
        fire_min_colour_px=p.fire_min_colour_px,
        min_area_px=p.min_area_px,
        max_range_m=p.max_range_m,
        gate_m=p.gate_m,
        smoke_gate_m=p.smoke_gate_m,
        smoke_source_gate_m=p.smoke_source_gate_m,
        smoke_alone_min_views=p.smoke_alone_min_views,
        occlusion_gap_m=p.occlusion_gap_m,
        min_views=p.min_views,
        fire_detector=p.fire_detector,
        yolo_model=p.yolo.model,
        yolo_conf=p.yolo.conf_threshold,
        yolo_smoke_conf=p.yolo.smoke_conf_threshold,
        yolo_threads=p.yolo.threads,
    )


def dump(cfg: MissionConfig) -> dict[str, Any]:
    return cfg.model_dump(mode="json")
