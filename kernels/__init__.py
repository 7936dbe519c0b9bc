"""Taichi kernels: stateless functions over fields with a leading world axis.

pheromone: deposit, merge, evaporation-diffusion; sectors: the pheromone sensor;
lidar: LDS raycasting; rng: counter-based random numbers; reference: plain numpy
versions of every kernel, for tests and benchmarks. Call taiphero.core.backend.init()
before the first kernel.
"""

from taiphero.kernels.lidar import RobotLayer, scan
from taiphero.kernels.pheromone import (
    accumulate,
    deposit,
    deposit_boxes,
    evaporate_diffuse,
    gaussian_blob,
    merge,
)
from taiphero.kernels.sectors import sector_sums

__all__ = ["RobotLayer", "accumulate", "deposit", "deposit_boxes",
           "evaporate_diffuse", "gaussian_blob", "merge", "scan",
           "sector_sums"]
