"""p_map_publisher, central_p_map and pheromone_sensor (thesis 2.3.1): the pheromone state.

`PheromoneMaps` owns the Taichi fields of B worlds with R robots each: the robots'
local maps (deposits of one robot only), the central map that is broadcast to the
robots, and the wall mask. The grid is the occupancy map's (same size, resolution,
origin: thesis 2.2). Every `broadcast_period_s` the robots send their maps and the
central map takes them; robots sense the central map. `merge` says how:

- "accumulate" (the thesis, 2.3.1): a robot's map holds what it laid since its last
  message; the central node adds each received map, clamp_i, and its map evaporates
  and diffuses every `update_period_s` (2.2: the node that builds a map evaporates it);
- "latest": the central map is the clamped sum of the robots' latest local maps,
  and the local maps evaporate and diffuse (idempotent under lost or repeated
  messages, but each robot's map is floored on its own, so where several robots laid
  a trail it loses a unit per robot at every update).
"""

from __future__ import annotations

import numpy as np
import taichi as ti

from taiphero import kernels as K
from taiphero.core import backend
from taiphero.core.config import PheromoneConfig, SensorConfig
from taiphero.core.maps import OccupancyMap
from taiphero.kernels import fields
from taiphero.kernels.costmap import empty_boxes, marked_boxes


class PheromoneMaps:
    def __init__(self, occ_maps: list[OccupancyMap], n_robots: int, cfg: PheromoneConfig,
                 sensor: SensorConfig):
        backend.init()
        self.cfg, self.sensor = cfg, sensor
        self.frame = occ_maps[0].frame
        B, (H, W) = len(occ_maps), self.frame.shape
        self.local = fields.field(self, ti.f32, (B, n_robots, H, W))
        self.central = fields.field(self, ti.f32, (B, 1, H, W))
        # the maps that evaporate (see merge), and the buffer their update writes
        self._evaporating = "central" if cfg.merge == "accumulate" else "local"
        self._spare = fields.field(self, ti.f32, getattr(self, self._evaporating).shape)
        self.free = fields.field(self, ti.u8, (B, H, W))
        self.free.from_numpy(np.stack([m.free_mask().astype(np.uint8) for m in occ_maps]))
        self.blob = fields.field(self, ti.f32, (cfg.blob_size, cfg.blob_size))
        self.blob.from_numpy(K.gaussian_blob(cfg.blob_size, cfg.blob_sigma_cells,
                                             cfg.blob_normalization))
        self.sums = np.zeros((B, n_robots, sensor.sectors), np.float32)
        # the cells each robot laid since its last message (see broadcast)
        self._laid = empty_boxes(B, n_robots, (H, W))

    def deposit(self, pose_cells: np.ndarray, amount: np.ndarray) -> None:
        """Blobs of amount[b, r] (the resource quality; 0: none) at each robot's cell."""
        amount = np.asarray(amount, np.float32)
        K.deposit(self.local, self.blob, pose_cells, amount, self.cfg.integer)
        K.deposit_boxes(self._laid, pose_cells, amount, self.cfg.blob_size, self.frame.shape)

    def evaporate(self) -> None:
        """One evaporation-diffusion update of the maps that evaporate (see merge)."""
        c = self.cfg
        maps = getattr(self, self._evaporating)
        K.evaporate_diffuse(maps, self._spare, self.free, c.evaporation, c.diffusion,
                            c.update_period_s, c.integer)
        # copied back rather than swapped: every kernel then reads one field, and is
        # compiled once for it (a swap made a second instance of each, seconds apiece)
        maps.copy_from(self._spare)

    def broadcast(self) -> None:
        """central_p_map takes the robots' maps; the robots now sense the result."""
        if self.cfg.merge == "accumulate":  # only where the robots laid something
            K.accumulate(self.local, self.central, self.cfg.integer, boxes=self._laid)
            self._laid = empty_boxes(*self.local.shape[:2], self.frame.shape)
        else:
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

    def set_local(self, maps: np.ndarray) -> None:
        """Replace the robots' local maps (B, R, H, W), e.g. to start from a state;
        the boxes of what each robot laid since its last message follow them."""
        maps = np.asarray(maps, np.float32)
        self.local.from_numpy(maps)
        self._laid = marked_boxes(maps)  # each map's nonzero cells
