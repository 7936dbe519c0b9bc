"""move_base's and DWA's settings for one robot, from a scenario's [navigation] section."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from taiphero.core import robot
from taiphero.robot.costmap import COST_SCALING_FACTOR, INFLATION_RADIUS, INSCRIBED_RADIUS

# DWA's distances are in cells of the Burger's 0.05 m costmaps
DWA_CELL_M = 0.05
BURGER_GOAL_DISTANCE_BIAS = 20.0  # dwa_local_planner_params_burger: the score's unit

@dataclass(frozen=True)
class NavParams:
    """move_base / DWA settings (turtlebot3_navigation values where it has them)."""

    xy_goal_tolerance: float = 0.05  # m (dwa_local_planner_params_burger)
    timeout_s: float = 120.0  # default goal timeout; callers usually set their own
    dt: float = 0.1  # controller period, s (controller_frequency 10 Hz)
    planner_period_s: float = 0.0  # periodic global replanning, s (0: only when needed)
    planner_patience_s: float = 5.0  # move_base planner_patience: retry a failed plan this long
    retry_period_s: float = 0.2  # ... at move_base's planner_frequency (5 Hz, turtlebot3)
    stray_distance_m: float = 0.5  # replan at once when this far from the path
    lookahead_m: float = 0.325  # carrot distance along the path (DWA forward_point_distance)
    sim_time_s: float = 1.5  # DWA sim_time
    rollout_points: int = 10
    obstacle_range_m: float = 3.0  # costmap_common_params_burger obstacle_range
    raytrace_range_m: float = 3.5  # ... raytrace_range
    v_samples: int = 8
    w_samples: int = 15
    max_v: float = robot.MAX_V
    min_v: float = -0.22  # DWA min_vel_x: below 0 the window reaches into reversing
    max_w: float = 2.75  # DWA max_vel_theta
    # DWA min_vel_trans, min_vel_theta: a sample slower than both is refused
    min_vel_trans: float = 0.11
    min_vel_theta: float = 1.37
    align_off_near_goal: bool = True
    path_smoothing: str = "none"  # "line_of_sight": any-angle paths (path_smoothing.py)
    path_ties: str = "first"  # "straight": of the cheapest paths, the straightest
    acc_v: float = robot.ACC_V
    acc_w: float = robot.ACC_W
    slow_distance_m: float = 0.0  # free distance ahead below which the top speed shrinks
    stop_distance_m: float = 0.0  # ... and reaches its minimum (0, 0: no cap)
    oscillation_timeout_s: float = 10.0  # move_base oscillation_timeout
    oscillation_distance_m: float = 0.2  # move_base oscillation_distance
    patience_s: float = 3.0  # no valid arc for this long counts as stuck
    max_recoveries: int = 3
    rotate_speed: float = 1.0  # rad/s, in-place rotation recovery
    backoff_speed: float = 0.1  # m/s
    backoff_s: float = 1.5
    # score weights of a rolled-out arc: distance from the path ahead (per m), distance
    # to the carrot (per m), heading error (per rad), the arc's highest cost (per 252,
    # the inscribed cost less one) and the speed deficit (per max_v); see from_config
    w_path: float = 1.6
    w_dist: float = 1.0
    w_heading: float = 0.25
    w_cost: float = 0.0126
    w_speed: float = 0.15
    # the costmap's inflation (costmap_common_params_burger; inscribed from the footprint)
    inscribed_radius: float = INSCRIBED_RADIUS
    inflation_radius: float = INFLATION_RADIUS
    cost_scaling: float = COST_SCALING_FACTOR

    @property
    def weights(self) -> np.ndarray:
        return np.array([self.w_dist, self.w_heading, self.w_cost, self.w_speed, self.w_path])

    @classmethod
    def from_config(cls, c, dt: float = 0.1) -> NavParams:
        """move_base's settings from a scenario's [navigation] section
        (taiphero.core.config.NavigationConfig). DWA scores distances in cells (0.05 m) and
        the cost in 0..252: its path_distance_bias x cells + goal_distance_bias x cells
        + occdist_scale x cost, divided by the Burger's goal_distance_bias (20) / 0.05,
        gives this controller's score in metres: w_path = 32 / 20 = 1.6 and w_dist = 1
        for the Burger's biases, w_cost = occdist_scale x 252 x 0.05 / 20 (0.0126 for its
        0.02)."""
        scale = DWA_CELL_M / BURGER_GOAL_DISTANCE_BIAS  # score units per DWA unit
        return cls(
            xy_goal_tolerance=c.xy_goal_tolerance, dt=dt,
            planner_patience_s=c.planner_patience_s, lookahead_m=c.forward_point_distance,
            sim_time_s=c.sim_time_s, obstacle_range_m=c.obstacle_range,
            raytrace_range_m=c.raytrace_range, v_samples=c.vx_samples,
            w_samples=c.vth_samples, max_v=c.max_vel_x, min_v=c.min_vel_x, max_w=c.max_vel_theta,
            min_vel_trans=c.min_vel_trans, min_vel_theta=c.min_vel_theta,
            align_off_near_goal=c.align_off_near_goal, path_smoothing=c.path_smoothing,
            path_ties=c.path_ties,
            acc_v=c.acc_lim_x, acc_w=c.acc_lim_theta, slow_distance_m=c.slow_distance_m,
            stop_distance_m=c.stop_distance_m, oscillation_timeout_s=c.oscillation_timeout_s,
            oscillation_distance_m=c.oscillation_distance_m, patience_s=c.no_arc_patience_s,
            max_recoveries=c.max_recoveries,
            w_path=c.path_distance_bias / DWA_CELL_M * scale,
            w_dist=c.goal_distance_bias / DWA_CELL_M * scale,
            w_heading=c.heading_bias, w_cost=c.occdist_scale * 252.0 * scale,
            w_speed=c.speed_bias, inscribed_radius=c.inscribed_radius,
            inflation_radius=c.inflation_radius, cost_scaling=c.cost_scaling_factor)
