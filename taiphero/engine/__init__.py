"""The engine: the drive simulation (drive: physics, laser, amcl and move_base for a
batch of worlds), the goals of a drive check (goals) and the mapping tour that
records each arena's map (tour)."""
