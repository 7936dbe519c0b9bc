"""p_map_publisher, central_p_map and pheromone_sensor (thesis 2.3.1): the pheromone state.

`PheromoneMaps` owns the Taichi fields of B worlds with R robots each: the robots'
local maps (deposits of one robot only), the central map (the clamped sum of the
latest local maps) that is broadcast to the robots, and the wall mask. The grid is
the occupancy map's (same size, resolution, origin: thesis 2.2). Local maps
evaporate and diffuse every `update_period_s`; the central map is rebuilt and
broadcast every `broadcast_period_s`; robots sense the map last broadcast.
"""

from __future__ import annotations

import numpy as np
import taichi as ti

from taiphero import backend
from taiphero import kernels as K
from taiphero.config import PheromoneConfig, SensorConfig
from taiphero.maps import OccupancyMap


class PheromoneMaps:
    def __init__(self, occ_maps: list[OccupancyMap], n_robots: int, cfg: PheromoneConfig,
                 sensor: SensorConfig):
        backend.init()
        self.cfg, self.sensor = cfg, sensor
        self.frame = occ_maps[0].frame
        B, (H, W) = len(occ_maps), self.frame.shape
        self.local = ti.field(ti.f32, (B, n_robots, H, W))
        self._spare = ti.field(ti.f32, (B, n_robots, H, W))
        self.central = ti.field(ti.f32, (B, 1, H, W))
        self.free = ti.field(ti.u8, (B, H, W))
        self.free.from_numpy(np.stack([m.free_mask().astype(np.uint8) for m in occ_maps]))
        self.blob = ti.field(ti.f32, (cfg.blob_size, cfg.blob_size))
        self.blob.from_numpy(K.gaussian_blob(cfg.blob_size, cfg.blob_sigma_cells,
                                             cfg.blob_normalization))
        self.sums = np.zeros((B, n_robots, sensor.sectors), np.float32)

    def deposit(self, pose_cells: np.ndarray, amount: np.ndarray) -> None:
        """Blobs of amount[b, r] (the resource quality; 0: none) at each robot's cell."""
        K.deposit(self.local, self.blob, pose_cells, np.asarray(amount, np.float32),
                  self.cfg.integer)

    def evaporate(self) -> None:
        """One evaporation-diffusion update of every local map."""
        c = self.cfg
        K.evaporate_diffuse(self.local, self._spare, self.free, c.evaporation, c.diffusion,
                            c.update_period_s, c.integer)
        self.local, self._spare = self._spare, self.local

    def broadcast(self) -> None:
        """central_p_map: merge the latest local maps; the robots now sense this map."""
        K.merge(self.local, self.central)

    def sense(self, pose_cells: np.ndarray) -> np.ndarray:
        """(B, R, sectors) pheromone per sensor sector ahead of each robot."""
        s = self.sensor
        K.sector_sums(self.central, pose_cells, self.sums, s.radius_m, self.frame.resolution,
                      s.angle_deg)
        return self.sums

    def central_numpy(self) -> np.ndarray:
        """(B, H, W) copy of the central maps (for snapshots, not every step)."""
        return self.central.to_numpy()[:, 0]

    def local_numpy(self) -> np.ndarray:
        return self.local.to_numpy()
