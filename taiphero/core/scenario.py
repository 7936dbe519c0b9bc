"""The scenario's sections as frozen dataclasses: every key, its default, its limits.

SI units throughout (m, s, rad), except where a key's name says otherwise (`_deg`).
Per-field limits live in the field metadata (see `_f`) and are checked by the loader
(taiphero.core.config); checks across fields live in each class's `_problems` method.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import MISSING, dataclass, field
from typing import Any, Literal

from taiphero.core import robot


def _f(default: Any = MISSING, **limits: Any) -> Any:
    """A dataclass field with limits checked by the loader.

    gt / ge / le: numeric bounds; odd: an odd integer; nonempty: a non-empty string
    or array; internal: not a TOML key (set by the loader, kept by to_dict/from_dict).
    """
    return field(default=default, metadata=limits)


def _must_exceed(obj, key: str, other: str) -> Iterator[tuple[str, str]]:
    """The check that obj.key > obj.other, as a _problems entry for key."""
    value, bound = getattr(obj, key), getattr(obj, other)
    if value <= bound:
        yield key, f"must be greater than {other} ({bound:g}), got {value:g}"


@dataclass(frozen=True)
class Circle:
    """A disc in world coordinates: centre (x, y) in m, radius in m."""

    x: float
    y: float
    radius: float = _f(gt=0)


@dataclass(frozen=True)
class Resource:
    """A resource patch: centre (x, y) and radius in m, quality in 0..100."""

    name: str = _f(nonempty=True)
    x: float
    y: float
    radius: float = _f(gt=0)
    quality: float = _f(ge=0, le=100)


@dataclass(frozen=True)
class MapConfig:
    """The arena: a ROS map YAML, or wall segments [x0, y0, x1, y1] in m (exactly one).

    yaml is resolved against the scenario file's folder at load time, so a loaded
    Scenario holds an absolute path. resolution (m per cell) and wall_thickness (m)
    apply when rasterising walls.
    """

    yaml: str | None = _f(None, nonempty=True)
    walls: tuple[tuple[float, float, float, float], ...] = ()
    resolution: float = _f(0.05, gt=0)
    wall_thickness: float = _f(0.05, gt=0)

    def _problems(self) -> Iterator[tuple[str | None, str]]:
        if self.yaml is not None and self.walls:
            yield None, "give either yaml (a ROS map) or walls (segments), not both"
        if self.yaml is None and not self.walls:
            yield None, "needs yaml (a ROS map YAML file) or walls (a list of [x0, y0, x1, y1])"


@dataclass(frozen=True)
class RobotsConfig:
    """The swarm: number of robots, and the delay in s between robot starts."""

    count: int = _f(3, ge=1)
    start_delay_s: float = _f(2.0, ge=0)


@dataclass(frozen=True)
class PheromoneConfig:
    """The pheromone grid and its deposits.

    evaporation: epsilon in 1/s; diffusion: gamma in 1/s per neighbour; the grid is
    updated every update_period_s s, with P' = (1 - eps*dt) (P + gamma*dt Laplacian(P)).
    integer: floor to integers 0..100 after each update (as the thesis) or keep floats.
    A deposit is a blob_size x blob_size Gaussian of blob_sigma_cells cells, normalised
    to unit peak or unit sum, times the quality. Robots send their local map every
    broadcast_period_s s. merge "accumulate" (the thesis): the central node adds each
    received map (what the robot laid since its last message) clamped, and its own map
    evaporates; "latest": the central map is the clamped sum of the latest local maps,
    which evaporate (taiphero.foraging.pheromone).
    """

    evaporation: float = _f(0.002, ge=0)
    diffusion: float = _f(0.01, ge=0)
    update_period_s: float = _f(15.0, gt=0)
    integer: bool = True
    blob_size: int = _f(11, ge=1, odd=True)
    blob_sigma_cells: float = _f(1.2, gt=0)
    blob_normalization: Literal["peak", "sum"] = "peak"
    broadcast_period_s: float = _f(1.0, gt=0)
    merge: Literal["accumulate", "latest"] = "accumulate"

    def _problems(self) -> Iterator[tuple[str | None, str]]:
        gamma_dt = self.diffusion * self.update_period_s
        if gamma_dt > 0.25:
            yield "diffusion", (
                f"diffusion * update_period_s = {gamma_dt:g} exceeds 0.25, where the "
                "diffusion stencil becomes unstable; lower diffusion or update_period_s"
            )
        eps_dt = self.evaporation * self.update_period_s
        if eps_dt > 1:
            yield "evaporation", (
                f"evaporation * update_period_s = {eps_dt:g} exceeds 1, which would make "
                "pheromone negative; lower evaporation or update_period_s"
            )


@dataclass(frozen=True)
class SensorConfig:
    """The pheromone sensor: `sectors` sectors over angle_deg degrees, radius_m in m."""

    sectors: int = _f(5, ge=1)
    angle_deg: float = _f(180.0, gt=0, le=360)
    radius_m: float = _f(0.5, gt=0)


@dataclass(frozen=True)
class LidarConfig:
    """The laser scanner (LDS-01): beams, range limits in m, noise sigma in m, rate in Hz."""

    beams: int = _f(360, ge=1)
    range_min: float = _f(0.12, gt=0)
    range_max: float = _f(3.5, gt=0)
    noise_sigma: float = _f(0.01, ge=0)
    rate_hz: float = _f(5.0, gt=0)

    def _problems(self) -> Iterator[tuple[str | None, str]]:
        yield from _must_exceed(self, "range_max", "range_min")


@dataclass(frozen=True)
class BehaviourConfig:
    """The foraging behaviour's parameters the thesis does not give (see the README).

    Levy walk (random_walk): uniform direction, step length Pareto with exponent
    levy_mu from levy_min_step_m, truncated at levy_max_step_m; each goal gets
    walk_timeout_s; a goal keeps walk_wall_margin_m from obstacles (a step that ends
    nearer is cut back along its ray, or drawn again with walk_blocked_end "redraw").
    Pheromone follower (p_follower): follower_mode
    "nav_goal" sends a goal follower_distance_m toward the strongest sector with
    follower_timeout_s;
    "reactive" sets wheel speeds from the strongest sector. A sector sum of at least
    detection_threshold counts as pheromone seen. A following robot that no longer
    sees pheromone goes back to the walk at once (follow_lost_check "every_step"), or,
    with nav goals, when its follower goal has ended ("goal_end": the follower action
    reads its sensor between goals). Driving home, a robot deposits every
    deposit_spacing_m travelled (deposit_trigger "distance"), or at each pose its
    localization publishes ("pose_update": each amcl filter update, after amcl's
    update_min_d or update_min_a of motion; without amcl, the same motion since the
    last deposit). Home is reached when move_base reports the drive-home
    goal, the home's centre, reached within its xy_goal_tolerance (home_reached
    "goal": the thesis's robots have no home sensor), or on entering the home disc
    ("disc").
    """

    levy_mu: float = _f(1.5, gt=1)
    levy_min_step_m: float = _f(0.08, gt=0)
    levy_max_step_m: float = _f(5.0, gt=0)
    walk_timeout_s: float = _f(40.0, gt=0)
    walk_wall_margin_m: float = _f(0.3, ge=0)
    walk_blocked_end: Literal["pull_back", "redraw"] = "redraw"
    follower_mode: Literal["nav_goal", "reactive"] = "nav_goal"
    follower_distance_m: float = _f(0.5, gt=0)
    follower_timeout_s: float = _f(10.0, gt=0)
    follow_lost_check: Literal["every_step", "goal_end"] = "every_step"
    detection_threshold: float = _f(100.0, gt=0)
    deposit_spacing_m: float = _f(0.1, gt=0)
    deposit_trigger: Literal["distance", "pose_update"] = "pose_update"
    home_timeout_s: float = _f(120.0, gt=0)
    home_reached: Literal["goal", "disc"] = "goal"

    def _problems(self) -> Iterator[tuple[str | None, str]]:
        yield from _must_exceed(self, "levy_max_step_m", "levy_min_step_m")


@dataclass(frozen=True)
class LocalizationConfig:
    """How robots know where they are (every virtual act happens at this estimate).

    mode: "amcl" (particle filter on odometry and laser, as the thesis), "odometry"
    (noisy wheel odometry alone, which drifts) or "ground_truth". The other keys are
    amcl's, with turtlebot3_navigation's values: KLD sampling between min_particles
    and max_particles (kld_err, kld_z: amcl's bound on the sampling error and its
    z value, which amcl uses as given, not as a quantile), the likelihood-field model
    (z_hit, z_rand, sigma_hit in m, likelihood_max_dist in m, max_beams), the
    odometry noise alphas (odom_alpha1..4), the motion that triggers an update
    (update_min_d in m, update_min_a in rad) and the initial pose's spread
    (init_sigma_xy in m, init_sigma_theta in rad). recorded_map: the robots localize
    and plan on a map recorded by a simulated mapping tour (slightly wrong, as the
    thesis's gmapping map), while physics keeps the true walls; every run of an arena
    uses the one map its tour with seed map_seed records, as the thesis recorded one
    (the built-in arenas set it; a ROS map of your own is a recorded map already).
    odometry_source: what amcl is given as odometry, as gazebo_ros_diff_drive's
    odometrySource: "world" (its default, which turtlebot3's Gazebo model keeps: the
    true motion, exactly) or "encoder" (wheel odometry with the diff model's noise,
    alphas 0.1 per control step, which drifts). The "odometry" mode always drifts.
    """

    mode: Literal["amcl", "odometry", "ground_truth"] = "amcl"
    min_particles: int = _f(500, ge=1)
    max_particles: int = _f(3000, ge=1)
    kld_err: float = _f(0.02, gt=0)
    kld_z: float = _f(0.99, gt=0)
    max_beams: int = _f(180, ge=1)
    z_hit: float = _f(0.5, ge=0, le=1)
    z_rand: float = _f(0.5, ge=0, le=1)
    sigma_hit: float = _f(0.2, gt=0)
    likelihood_max_dist: float = _f(2.0, gt=0)
    odom_alpha1: float = _f(0.1, ge=0)
    odom_alpha2: float = _f(0.1, ge=0)
    odom_alpha3: float = _f(0.1, ge=0)
    odom_alpha4: float = _f(0.1, ge=0)
    update_min_d: float = _f(0.2, ge=0)
    update_min_a: float = _f(0.2, ge=0)
    init_sigma_xy: float = _f(0.5, ge=0)
    init_sigma_theta: float = _f(0.2618, ge=0)
    recorded_map: bool = False
    map_seed: int = _f(0, ge=0)
    odometry_source: Literal["world", "encoder"] = "world"

    def _problems(self) -> Iterator[tuple[str | None, str]]:
        if self.min_particles > self.max_particles:
            yield "min_particles", (f"min_particles = {self.min_particles} exceeds "
                                    f"max_particles = {self.max_particles}")

    @property
    def alphas(self) -> tuple[float, float, float, float]:
        return (self.odom_alpha1, self.odom_alpha2, self.odom_alpha3, self.odom_alpha4)

    @property
    def init_sigma(self) -> tuple[float, float, float]:
        return (self.init_sigma_xy, self.init_sigma_xy, self.init_sigma_theta)


@dataclass(frozen=True)
class NavigationConfig:
    """move_base as turtlebot3_navigation configures it for the Burger (2018-2020 ROS1
    releases), in SI units; the robot's footprint is taiphero.core.robot.FOOTPRINT.

    Costmap (costmap_common_params_burger): inscribed_radius (costmap_2d derives it
    from the footprint: the centre's distance to the nearest edge), inflation_radius,
    cost_scaling_factor, obstacle_range, raytrace_range. DWA
    (dwa_local_planner_params_burger): sim_time_s, vx_samples x vth_samples velocity
    samples, max_vel_x, min_vel_x (negative: DWA may reverse), max_vel_theta,
    min_vel_trans and min_vel_theta (a sample slower than both is refused; 0: none is),
    acc_lim_x, acc_lim_theta, xy_goal_tolerance;
    the arc score is path_distance_bias x (distance from the path) +
    goal_distance_bias x (distance to the carrot) + occdist_scale x (the arc's
    highest cost), distances per 0.05 m cell as DWA scores them, plus
    heading_bias (rad) and speed_bias (the speed deficit as a share of max_vel_x),
    which stand for DWA's forward point and its preference for speed (with
    align_off_near_goal, no heading term within forward_point_distance of the goal,
    as DWAPlanner drops its alignment costs there);
    forward_point_distance is the carrot's distance along the path. Where
    slow_distance_m > 0, the top speed shrinks linearly from slow_distance_m to
    stop_distance_m of free laser range ahead (not DWA's: off by default). move_base
    (move_base_params): planner_patience_s, oscillation_timeout_s,
    oscillation_distance_m; no_arc_patience_s of no valid arc count as stuck; after
    max_recoveries recoveries without progress the goal aborts. The global plan:
    path_smoothing ("line_of_sight": any-angle lines over the grid path), path_ties
    ("straight": of the paths of least cost, the one nearest the straight line from
    start to goal, as navfn's; "first": the first in the neighbour order).
    """

    inscribed_radius: float = _f(robot.INSCRIBED_RADIUS, gt=0)
    inflation_radius: float = _f(1.0, gt=0)
    cost_scaling_factor: float = _f(3.0, gt=0)
    obstacle_range: float = _f(3.0, gt=0)
    raytrace_range: float = _f(3.5, gt=0)
    sim_time_s: float = _f(1.5, gt=0)
    vx_samples: int = _f(8, ge=2)
    vth_samples: int = _f(15, ge=2)
    max_vel_x: float = _f(0.22, gt=0, le=0.22)
    min_vel_x: float = _f(-0.22, ge=-0.22, le=0)
    max_vel_theta: float = _f(2.75, gt=0, le=2.84)
    min_vel_trans: float = _f(0.11, ge=0, le=0.22)
    min_vel_theta: float = _f(1.37, ge=0, le=2.84)
    align_off_near_goal: bool = True
    path_smoothing: Literal["none", "line_of_sight"] = "none"
    path_ties: Literal["first", "straight"] = "first"
    acc_lim_x: float = _f(2.5, gt=0)
    acc_lim_theta: float = _f(3.2, gt=0)
    xy_goal_tolerance: float = _f(0.05, gt=0)
    path_distance_bias: float = _f(32.0, ge=0)
    goal_distance_bias: float = _f(20.0, ge=0)
    occdist_scale: float = _f(0.02, ge=0)
    heading_bias: float = _f(0.25, ge=0)
    speed_bias: float = _f(0.15, ge=0)
    forward_point_distance: float = _f(0.325, gt=0)
    slow_distance_m: float = _f(0.0, ge=0)
    stop_distance_m: float = _f(0.0, ge=0)
    planner_patience_s: float = _f(5.0, gt=0)
    oscillation_timeout_s: float = _f(10.0, gt=0)
    oscillation_distance_m: float = _f(0.2, gt=0)
    no_arc_patience_s: float = _f(3.0, gt=0)
    max_recoveries: int = _f(3, ge=0)

    def _problems(self) -> Iterator[tuple[str | None, str]]:
        yield from _must_exceed(self, "inflation_radius", "inscribed_radius")
        if self.raytrace_range < self.obstacle_range:
            yield "raytrace_range", (
                f"must be at least obstacle_range ({self.obstacle_range:g}), "
                f"got {self.raytrace_range:g}")
        if self.slow_distance_m > 0 and self.stop_distance_m >= self.slow_distance_m:
            yield "stop_distance_m", (
                f"must be less than slow_distance_m ({self.slow_distance_m:g}), "
                f"got {self.stop_distance_m:g}")
        if self.goal_distance_bias == 0 and self.heading_bias == 0:
            yield "goal_distance_bias", "goal_distance_bias and heading_bias are both 0: " \
                "nothing would steer a robot toward its goal"


@dataclass(frozen=True)
class Scenario:
    """A whole scenario; duration_s in s of simulated time.

    source is the file it came from and base_dir the folder that relative paths in it
    are resolved against; both are set by the loader, not written in the TOML.
    """

    name: str = _f(nonempty=True)
    duration_s: float = _f(gt=0)
    map: MapConfig
    home: Circle
    robots: RobotsConfig
    resources: tuple[Resource, ...] = _f(nonempty=True)
    pheromone: PheromoneConfig
    sensor: SensorConfig
    lidar: LidarConfig
    localization: LocalizationConfig
    behaviour: BehaviourConfig
    navigation: NavigationConfig
    description: str = ""
    source: str | None = _f(None, internal=True)
    base_dir: str | None = _f(None, internal=True)

    def _problems(self) -> Iterator[tuple[str | None, str]]:
        first: dict[str, int] = {}
        for i, resource in enumerate(self.resources):
            if resource.name in first:
                yield f"resources.{i}.name", (
                    f'duplicate resource name "{resource.name}" '
                    f"(also resources.{first[resource.name]})"
                )
            first.setdefault(resource.name, i)
