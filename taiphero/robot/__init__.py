"""Each robot's ROS stack (thesis 2.3), one module per node or plugin:

- amcl: the amcl node (particle filter on the recorded map);
- gmapping: the mapper behind the recorded map (log-odds occupancy grid);
- costmap: costmap_2d (static, obstacle and inflation layers);
- move_base: move_base (goal lifecycle, recoveries), with nav_state (every robot's
  goal lifecycle as arrays, a navigator's row of them), planner (navfn's graph),
  planner_pool (the compiled D* Lite global planner), dstar_lite (its plain-Python
  reference), dwa (the DWA local planner) and nav_params (their settings);
- reference: one-robot numpy versions of the batched paths, for the tests.
"""
