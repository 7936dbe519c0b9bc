"""The world the robots live in, as Gazebo simulates it: the arena's true map
(arena), rigid-body robots and walls (physics, walls), start poses (starts) and
wheel odometry (odometry)."""
