"""The thesis's own nodes (2.2-2.3): the robot's state machine (controller), the Levy
walk (levy), the pheromone follower (follower), the pheromone maps and their central
merge (pheromone), the resources (resources), the foraging simulation that steps it
all (sim) and the record of a run (recorder)."""
