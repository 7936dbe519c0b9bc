"""Taichi kernels: stateless functions over fields with a leading world axis.

pheromone: deposit, merge, evaporation-diffusion; sectors: the pheromone sensor;
lidar: LDS raycasting; rng: counter-based random numbers; reference: plain numpy
versions of every kernel, for tests and benchmarks. Call taiphero.backend.init()
before the first kernel.
"""

from .lidar import scan
from .pheromone import deposit, evaporate_diffuse, gaussian_blob, merge
from .sectors import sector_sums

__all__ = ["deposit", "evaporate_diffuse", "gaussian_blob", "merge", "scan", "sector_sums"]
