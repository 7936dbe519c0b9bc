"""taiphero: a virtual-pheromone swarm robotics simulator.

Reproduces the system of "Virtual Pheromone for Swarm Robotic Navigation" (2019):
TurtleBot3 Burgers that forage with a purely virtual pheromone, simulated with
Taichi grid kernels (taiphero.kernels), pymunk rigid bodies and a Python controller.
"""

import os

# Taichi prints a banner on import; a library must not print. Set before any
# submodule imports taichi.
os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "False")

__version__ = "0.1.0"
