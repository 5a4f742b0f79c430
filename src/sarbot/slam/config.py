"""SLAM parameters (validated, unknown keys rejected): one set of defaults for every robot, world and log.

What depends on the LiDAR is resolved from the scans themselves at the first scan (:meth:`SlamConfig.for_sensor`):
the mapping, free-space and matching ranges are the configured values capped at the sensor's maximum (an LDS-01's
3.5 m gives 3.5 m for all three; a SICK's 50-80 m gives the configured 20 / 5 / 8 m), and the least number of
returns a match needs is a third of the beams at most. What depends on the odometry is a description of it, not a
tuning: :data:`WHEEL_ODOMETRY` for odometry without a gyro (the recorded logs), the defaults for a gyro's heading
(the Waffle); and the scans measure how much noisier the odometry really is (``odometry_noise_adaptation``)."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

Pos = Annotated[float, Field(gt=0)]


class SlamConfig(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    resolution_m: Annotated[float, Field(ge=0.01, le=0.5)] = 0.05
    # keyframes: a new node once the robot moved this far or turned this much since the last one
    keyframe_distance_m: Pos = 0.2
    keyframe_angle_rad: Pos = 0.2
    # mapping
    max_range_m: Pos = 20.0  # returns beyond are treated as misses (capped at the sensor's maximum)
    free_range_m: Pos = 5.0  # how far a beam with no return clears space (capped at the sensor's maximum)
    # what a beam without a return does to the map: "clear" (sarbot: clears up to free_range_m) or "ignore"
    # (SLAM Toolbox / Karto: skipped; finite readings past max_range_m traced free to it, no end point)
    no_return: Literal["clear", "ignore"] = "clear"
    # heading-rate bias of the odometry (a gyro's residual bias): estimated from the matched keyframes' headings
    # (slam/heading_bias.py) and taken off each odometry increment; prior SD of the bias, SD of one residual
    heading_bias_estimation: bool = True
    heading_bias_prior_sd_dps: Pos = 0.01
    heading_bias_noise_rad: Pos = 0.005
    # > 0: the odometry's heading is a gyro's, trusted as far as its bias is known: the SD of a keyframe step's
    # heading is odom_rot_frac |dtheta| + gyro_sigma_floor_rad + (SD of the bias estimate) x this memory, in place
    # of the wheel model below (per metre); the matcher's own heading error then no longer walks freely along
    # bare walls once the bias is known (0: the wheel model)
    gyro_bias_memory_s: Annotated[float, Field(ge=0)] = 30.0
    gyro_sigma_floor_rad: Pos = 0.0005
    # walls at right angles (slam/manhattan.py): once a scan shows the building's wall axes, each keyframe whose scan
    # lines up with them within the window (a long straight wall: this many points on one line, a peak this
    # much sharper than at the window's edges) adds a heading measurement of this SD (Cauchy kernel); buildings
    # whose walls are not at right angles simply add none
    manhattan_heading: bool = True
    manhattan_window_deg: Pos = 3.0
    manhattan_sigma_deg: Pos = 0.15
    manhattan_min_wall_points: Annotated[int, Field(ge=3)] = 60
    manhattan_min_contrast: Annotated[float, Field(ge=1)] = 1.5
    manhattan_bin_m: Pos = 0.02
    # the axes are set from a pose whose heading has drifted by the (not yet known) gyro bias since the start: once
    # the bias estimate makes that drift known to this SD, the axes are corrected by it
    manhattan_axis_sd_deg: Pos = 0.05
    # scan-to-local-map matching
    local_map_keyframes: Annotated[int, Field(ge=1)] = 15
    nearby_keyframes: Annotated[int, Field(ge=0)] = 20  # older keyframes within match range added to the local map
    match_range_m: Pos = 8.0  # points farther are not matched (capped at the sensor's maximum)
    match_points: Annotated[int, Field(ge=10)] = 360  # at most this many points per scan (even stride)
    min_match_points: Annotated[int, Field(ge=3)] = 120  # fewer returns (open space, one small object): odometry only
    field_sigma_m: Pos = 0.05
    window_xy_m: Pos = 0.25
    window_theta_rad: Pos = 0.17
    # the window grows to three SDs of the odometry's step (as the scans measured it), up to these: an odometry
    # whose heading errs by more than the window (a worn robot's 10-20 degrees on a turn) is still matched
    window_max_xy_m: Pos = 0.5
    window_max_theta_rad: Pos = 0.45
    min_match_score: Annotated[float, Field(ge=0, le=1)] = 0.35
    point_sigma_m: Pos = 0.05  # SD of a point's distance to the reference surface (refinement weights)
    point_correlation: Annotated[float, Field(ge=1)] = 4.0  # beams per independent observation
    match_sigma_floor_xy_m: Pos = 0.01
    match_sigma_floor_theta_rad: Pos = 0.005
    # odometry edge noise: sigma_xy = a_t d + floor, sigma_theta = a_r |dtheta| + a_rt d + floor (the wheel model;
    # the gyro model above replaces the heading's). 2 % of the distance: a TurtleBot's wheel odometry on a firm
    # floor (5 % made the matcher's slide along bare walls the warehouse's largest SLAM error)
    odom_trans_frac: Pos = 0.02
    odom_rot_frac: Pos = 0.01  # with the gyro model: the gyro's scale error
    odom_rot_per_m: Pos = 0.01
    # translation SD per radian turned (Thrun et al.'s alpha_4 term): a turn on the spot moves the sensor too (a
    # LiDAR off the turning axis, wheel slip), which a model of distance alone calls a fix to the millimetre
    odom_trans_per_rad: Annotated[float, Field(ge=0)] = 0.03
    odom_sigma_floor_xy_m: Pos = 0.002
    odom_sigma_floor_theta_rad: Pos = 0.002
    # widen the odometry model where the scans show it noisier than modelled (slam/odometry_scale.py)
    odometry_noise_adaptation: bool = True
    # estimate the odometry's distance scale from the matched steps and take it off each step
    # (slam/odometry_scale.py: OdometryDistanceScale); prior SD of the scale. Off by default: on Intel's real wheel
    # odometry (3.8 % too far) it halves the error (ATE 0.120 -> 0.065 m), but where the wheels are true its own
    # noise of about 1 % costs more than it gains (warehouse, 20 seeds: SLAM 0.5-3.1 cm against 0.3-2.2 cm)
    odometry_distance_estimation: bool = False
    odometry_distance_prior_sd: Pos = 0.05
    # after a loop closure the map is rebuilt from the optimised keyframes: at the next map() (0), or once this
    # many keyframes have come since the last rebuild (new scans go into the old map meanwhile; saves rebuilds
    # when closures come in bursts)
    map_rebuild_min_keyframes: Annotated[int, Field(ge=0)] = 10
    # rebuild on a second thread, from a snapshot of the keyframes: the rebuilt map replaces the old one at the
    # next map() call (a fixed point in sim time, so the mission stays deterministic), with the keyframes that
    # came meanwhile added on top
    map_rebuild_async: bool = True
    # rebuild only the tiles the moved keyframes reach (slam/map_patch.py); a keyframe has moved when its beams'
    # far ends shift by more than this many cells. Off by default: the map it gives is within a quarter cell of
    # the whole rebuild's, which changes the robot's routes, and on two of 20 warehouse seeds the new routes met
    # a look-alike place whose wrong closure the gates let in (SLAM 18 and 21 cm)
    map_rebuild_local: bool = True
    map_rebuild_tolerance_cells: Pos = 0.25
    # loop closure
    loop_search_radius_m: Pos = 2.0
    loop_min_travel_m: Pos = 6.0  # a candidate must lie this much path length back
    loop_window_xy_m: Pos = 1.0
    loop_window_theta_rad: Pos = 0.35
    # a long loop's window grows to three SDs of the drift its path can have built up (loop_drift_*), up to these
    loop_window_max_xy_m: Pos = 4.0
    loop_window_max_theta_rad: Pos = 0.6
    loop_min_score: Annotated[float, Field(ge=0, le=1)] = 0.65
    loop_min_points: Annotated[int, Field(ge=3)] = 120  # a closure needs a scan with this many returns
    # a closure that leaves a translation this uncertain carries no fix, only risk (0.04 let through, in a random
    # office's corridor closure, 3.6 cm SD along the corridor, moved the map 4.5 cm the wrong way)
    loop_max_sigma_xy_m: Pos = 0.03
    loop_neighbours: Annotated[int, Field(ge=0)] = 6  # keyframes either side of the candidate in its local map
    loop_every_keyframes: Annotated[int, Field(ge=1)] = 3  # try a closure at most once per this many keyframes
    loop_kernel_scale: Pos = 3.0  # Cauchy kernel scale (whitened units)
    loop_chi2_gate: Pos = 7.81  # chi-square, 3 degrees of freedom, 95 %
    loop_drift_frac: Pos = 0.005  # expected drift between the ends of a loop, per metre of path
    loop_drift_rad_per_m: Pos = 0.003
    # the drift a closure is gated against grows with the shortest chain of the graph between its two keyframes
    # (through the loops closed so far), not with the path the robot drove between them
    loop_drift_over_graph: bool = True
    # a closure whose match has a clearly different rival pose scoring this close to it is ambiguous (a look-alike
    # place): rejected (1: off)
    loop_max_ambiguity: Annotated[float, Field(ge=0, le=1)] = 0.95
    # a closure that would move the robot more than the direct limits is added only when the next closure attempt
    # (within a few keyframes) implies the same correction: a look-alike match along a bare wall slides from one
    # attempt to the next (1: off)
    loop_confirmations: Annotated[int, Field(ge=1, le=2)] = 2
    loop_direct_xy_m: Pos = 0.15
    loop_direct_theta_rad: Pos = 0.026
    loop_confirm_xy_m: Pos = 0.08
    # confirming attempts must match the old place from distinct viewpoints (old keyframes a keyframe spacing of
    # path apart)
    loop_confirm_other_views: bool = True
    loop_confirm_theta_rad: Pos = 0.026

    def for_sensor(self, range_max_m: float, beams: int) -> SlamConfig:
        """This configuration for a LiDAR with that maximum range and beam count (see the module's docstring)."""
        cap = float(range_max_m) if range_max_m > 0 and range_max_m == range_max_m else self.max_range_m
        third = max(3, beams // 3)
        return self.model_copy(
            update={
                "max_range_m": min(self.max_range_m, cap),
                "free_range_m": min(self.free_range_m, cap),
                "match_range_m": min(self.match_range_m, cap),
                "min_match_points": min(self.min_match_points, third),
                "loop_min_points": min(self.loop_min_points, third),
            }
        )


# odometry whose heading comes from the wheels (no gyro): no gyro bias to estimate, the wheel model's heading SD
WHEEL_ODOMETRY: dict[str, object] = {"heading_bias_estimation": False, "gyro_bias_memory_s": 0.0}
