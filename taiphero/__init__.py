"""taiphero: a virtual-pheromone swarm robotics simulator.

Reproduces the system of "Virtual Pheromone for Swarm Robotic Navigation" (2019):
TurtleBot3 Burgers that forage with a purely virtual pheromone, simulated with
Taichi grid kernels (taiphero.kernels), pymunk rigid bodies and a Python controller.
"""

__version__ = "0.1.0"
