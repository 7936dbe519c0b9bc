"""Offscreen video of a foraging run (`taiphero render`), drawn with OpenCV.

`Renderer.draw(frame)` turns one `Frame` (the state of a run at one instant) into
a BGR image: the occupancy map (drawn once, as the background), the central
pheromone map as a heat overlay, resources (filled discs shaded by quality) and
home, each robot's footprint and heading coloured by its FSM state with its
estimated pose as an outline where that differs from the truth, optionally laser
rays, AMCL particles and planned paths, and a heads-up line (time, collected
total, robots per state). `render_video` steps a ForagingSim and writes a frame
at each frame time, t = k * speedup / fps; a recorded run is re-simulated and
checked against its trajectory.csv by taiphero.app.replay.

Image rows run top-down while grid rows run bottom-up (taiphero.core.grid), so the
map is flipped once here and world points go through the grid frame, so a map
origin with a yaw is drawn in the grid's own axes.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from taiphero.core import robot
from taiphero.core.config import Scenario
from taiphero.core.errors import InputError
from taiphero.core.laser import beam_kinds
from taiphero.core.maps import OccupancyMap
from taiphero.foraging.controller import State
from taiphero.world import walls

#: container -> fourcc, by the output file's extension
CODECS = {".mp4": "mp4v", ".webm": "VP80"}

#: BGR colour of each FSM state (distinct from the red-yellow pheromone heat)
STATE_COLORS = {
    State.IDLE: (130, 130, 130),
    State.RANDOM_WALK: (230, 110, 20),
    State.FOLLOW: (200, 40, 190),
    State.DRIVE_HOME: (170, 160, 0),
    State.TO_RESOURCE: (30, 90, 150),
}
STATE_LABELS = {State.IDLE: "idle", State.RANDOM_WALK: "walk", State.FOLLOW: "follow",
                State.DRIVE_HOME: "home", State.TO_RESOURCE: "to resource"}

RAY_STEP = 8  # --rays draws every 8th beam as a line (all returns as dots)
HUD_H = 26  # pixels of the heads-up strip above the map
DEFAULT_SCALE = 100.0  # pixels per metre
MAX_DEFAULT_SIDE = 1280  # the default scale shrinks so that no side exceeds this
_SHIFT = 4  # cv2 drawing with 1/16-pixel vertex precision
_FREE, _WALL, _UNKNOWN = (245, 245, 245), (60, 60, 60), (175, 175, 175)


@dataclass
class Frame:
    """What one video frame shows. Poses are (n, 3) world (x, y, theta)."""

    t: float
    poses: np.ndarray
    estimates: np.ndarray
    states: list
    pheromone: np.ndarray | None = None  # (H, W) central map, 0..100, grid rows bottom-up
    collected: float = 0.0
    ranges: np.ndarray | None = None  # (n, beams) metres, REP 117 infinities
    angles: np.ndarray | None = None  # (beams,) beam angles in the robot frame
    particles: np.ndarray | None = None  # (n, N, 3) AMCL particles, world
    paths: list | None = None  # per robot: (k, 2) world points or None


def frame_of(sim, rays: bool = False, particles: bool = False, paths: bool = False) -> Frame:
    """The Frame of a ForagingSim now (read-only: copies of its state)."""
    poses = sim.drive.physics.poses()[0]
    collected = sum(e["quality"] for e in sim.recorders[0].events if e["event"] == "delivered")
    f = Frame(t=sim.t, poses=poses, estimates=sim.drive.estimates(poses),
              states=list(sim.world_states[0]), pheromone=sim.pheromone.central_numpy()[0],
              collected=float(collected))
    if rays:
        f.ranges, f.angles = sim.drive.ranges[0].copy(), sim.drive.angles
    if particles and sim.drive.amcl is not None:
        f.particles = sim.drive.amcl.clouds(0)
    if paths:
        f.paths = [nav.path if nav.goal is not None else None for nav in sim.drive.navs[0]]
    return f


def parse_size(text: str) -> tuple[int, int]:
    """'WxH' -> (W, H), both at least 64 pixels."""
    w, sep, h = text.lower().partition("x")
    try:
        size = (int(w), int(h))
    except ValueError:
        size = None
    if not sep or size is None or min(size) < 64:
        raise InputError("--size", None, f"expected WIDTHxHEIGHT in pixels (each >= 64), "
                         f"not {text!r}")
    return size


class Renderer:
    """Draws Frames of one world. Give `size` (W, H) to fit the map into that canvas,
    or `scale` in pixels per metre (default 100, less for large maps)."""

    def __init__(self, occ_map: OccupancyMap, scenario: Scenario,
                 scale: float | None = None, size: tuple[int, int] | None = None):
        self.map, self.scenario = occ_map, scenario
        f = occ_map.frame
        self.frame = f
        if size is not None:
            canvas = (size[0] - size[0] % 2, size[1] - size[1] % 2)  # codecs want even sides
            ppc = min(canvas[0] / f.width, (canvas[1] - HUD_H) / f.height)
            if ppc <= 0:
                raise InputError("--size", None, f"{size[0]}x{size[1]} leaves no room for "
                                 "the map")
        else:
            if scale is None:
                scale = min(DEFAULT_SCALE, MAX_DEFAULT_SIDE / max(f.size_m))
            ppc = scale * f.resolution
            canvas = (int(math.ceil(f.width * ppc)), int(math.ceil(f.height * ppc)) + HUD_H)
            canvas = (canvas[0] + canvas[0] % 2, canvas[1] + canvas[1] % 2)  # codecs want even
        self.ppc = ppc  # pixels per cell
        self.size = canvas  # (W, H)
        mw, mh = max(1, round(f.width * ppc)), max(1, round(f.height * ppc))
        self.map_size = (mw, mh)
        self.offset = ((canvas[0] - mw) // 2, HUD_H + (canvas[1] - HUD_H - mh) // 2)
        self._background = self._draw_background()
        lut = cv2.applyColorMap(np.arange(256, dtype=np.uint8)[:, None], cv2.COLORMAP_HOT)[:, 0]
        idx = np.clip(np.round(60 + np.arange(256) * 1.5), 0, 230).astype(int)
        idx[0] = 0
        self._heat = lut[idx].astype(np.float32)  # value 0..100 -> BGR (dark red .. yellow)
        self._alpha = np.where(np.arange(256) > 0, 0.45 + 0.45 * np.minimum(np.arange(256), 100)
                               / 100, 0.0).astype(np.float32)
        self._cached_key: bytes | None = None
        self._cached: np.ndarray | None = None

    # --- geometry -----------------------------------------------------------------------

    def to_px(self, xy) -> np.ndarray:
        """World points (..., 2) -> float pixel coordinates (..., 2) on the canvas."""
        xy = np.asarray(xy, dtype=np.float64)
        cx, cy = self.frame.world_to_cell(xy[..., 0], xy[..., 1])
        return np.stack([self.offset[0] + cx * self.ppc,
                         self.offset[1] + (self.frame.height - cy) * self.ppc], axis=-1)

    def _fixed(self, xy) -> np.ndarray:
        """World points -> int32 pixel coordinates with _SHIFT fractional bits."""
        return np.round(self.to_px(xy) * (1 << _SHIFT)).astype(np.int32)

    # --- the static layer ---------------------------------------------------------------

    def _draw_background(self) -> np.ndarray:
        data = self.map.data[::-1]  # image rows top-down
        grid = np.empty((*data.shape, 3), np.uint8)
        grid[:] = _FREE
        grid[data < 0] = _UNKNOWN
        grid[data >= 65] = _WALL
        img = np.full((self.size[1], self.size[0], 3), 30, np.uint8)
        (ox, oy), (mw, mh) = self.offset, self.map_size
        img[oy:oy + mh, ox:ox + mw] = cv2.resize(grid, (mw, mh),
                                                 interpolation=cv2.INTER_NEAREST)
        top = max((r.quality for r in self.scenario.resources), default=100) or 100
        fill = img.copy()
        for r in self.scenario.resources:
            shade = 0.25 + 0.75 * r.quality / top  # greener for better resources
            color = tuple(int(v) for v in np.array(_FREE) * (1 - shade)
                          + np.array((40, 170, 40)) * shade)
            self._circle(fill, (r.x, r.y), r.radius, color, -1)
        return cv2.addWeighted(fill, 0.8, img, 0.2, 0)

    def _circle(self, img, center, radius_m, color, thickness) -> None:
        c = self._fixed(np.array(center))
        r = int(round(radius_m / self.frame.resolution * self.ppc * (1 << _SHIFT)))
        cv2.circle(img, (int(c[0]), int(c[1])), r, color, thickness, cv2.LINE_AA, _SHIFT)

    # --- per frame ----------------------------------------------------------------------

    def _with_pheromone(self, pheromone: np.ndarray | None) -> np.ndarray:
        """The background with the heat overlay; recomputed only when the map changed."""
        if pheromone is None or not pheromone.any():
            return self._background.copy()
        values = np.clip(np.rint(pheromone), 0, 100).astype(np.uint8)
        key = values.tobytes()
        if key != self._cached_key:
            (ox, oy), (mw, mh) = self.offset, self.map_size
            v = cv2.resize(values[::-1], (mw, mh), interpolation=cv2.INTER_NEAREST)
            img = self._background.copy()
            roi = img[oy:oy + mh, ox:ox + mw]
            on = v > 0
            base = roi[on].astype(np.float32)
            a = self._alpha[v[on]][:, None]
            roi[on] = (base + (self._heat[v[on]] - base) * a + 0.5).astype(np.uint8)
            self._cached_key, self._cached = key, img
        return self._cached.copy()

    def draw(self, f: Frame) -> np.ndarray:
        """The BGR image (H, W, 3) of one frame."""
        img = self._with_pheromone(f.pheromone)
        for r in self.scenario.resources:
            self._circle(img, (r.x, r.y), r.radius, (30, 120, 30), 1)
        h = self.scenario.home
        self._circle(img, (h.x, h.y), h.radius, (0, 0, 0), 2)
        if f.particles is not None:
            xy = f.particles[..., :2].reshape(-1, 2)
            px = np.round(self.to_px(xy[~np.isnan(xy[:, 0])])).astype(np.int64)
            ok = (px[:, 0] >= 0) & (px[:, 0] < self.size[0]) & (px[:, 1] >= HUD_H) \
                & (px[:, 1] < self.size[1])
            img[px[ok, 1], px[ok, 0]] = (150, 0, 70)
        if f.ranges is not None:
            self._draw_rays(img, f)
        if f.paths is not None:
            lines = [self._fixed(p) for p in f.paths if p is not None and len(p) > 1]
            if lines:
                cv2.polylines(img, lines, False, (20, 20, 20), 1, cv2.LINE_AA, _SHIFT)
        self._draw_robots(img, f)
        self._draw_hud(img, f)
        return img

    def _draw_rays(self, img, f: Frame) -> None:
        """Every RAY_STEP-th beam as a faint line, and every return as a dot."""
        r = np.asarray(f.ranges, np.float64)
        _, hit = beam_kinds(r, math.inf)  # every return drawn, whatever the range
        th = f.poses[:, 2, None] + np.asarray(f.angles)[None, :]
        start = np.broadcast_to(f.poses[:, None, :2], (*r.shape, 2))
        end = start + np.where(hit, r, 0.0)[..., None] * np.stack([np.cos(th), np.sin(th)], -1)
        sparse = hit & (np.arange(r.shape[1]) % RAY_STEP == 0)[None, :]
        if sparse.any():
            layer = img.copy()
            segs = np.stack([self._fixed(start[sparse]), self._fixed(end[sparse])], axis=1)
            cv2.polylines(layer, list(segs), False, (60, 120, 255), 1, cv2.LINE_AA, _SHIFT)
            cv2.addWeighted(layer, 0.35, img, 0.65, 0, dst=img)
        px = np.round(self.to_px(end[hit])).astype(np.int64)
        ok = (px[:, 0] >= 0) & (px[:, 0] < self.size[0]) & (px[:, 1] >= HUD_H) \
            & (px[:, 1] < self.size[1])
        img[px[ok, 1], px[ok, 0]] = (0, 60, 255)

    def _draw_robots(self, img, f: Frame) -> None:
        true = self._fixed(walls.footprint_polygons(f.poses))
        est = self._fixed(walls.footprint_polygons(f.estimates))
        moved = np.hypot(*(self.to_px(f.poses[:, :2]) - self.to_px(f.estimates[:, :2])).T)
        turned = np.abs(np.angle(np.exp(1j * (f.poses[:, 2] - f.estimates[:, 2]))))
        back, front = robot.FOOTPRINT[:, 0].min(), robot.FOOTPRINT[:, 0].max()
        mid = 0.5 * (back + front)  # the footprint's centre, behind the wheel axle
        for i, state in enumerate(f.states):
            color = STATE_COLORS.get(state, (0, 0, 0))
            if moved[i] >= 1.0 or turned[i] > math.radians(3):
                cv2.polylines(img, [est[i]], True, color, 1, cv2.LINE_AA, _SHIFT)
            cv2.fillPoly(img, [true[i]], color, cv2.LINE_AA, _SHIFT)
            x, y, th = f.poses[i]
            c, s = math.cos(th), math.sin(th)
            a, b = self._fixed(np.array([[x + mid * c, y + mid * s],
                                         [x + (front + 0.03) * c, y + (front + 0.03) * s]]))
            cv2.line(img, (int(a[0]), int(a[1])), (int(b[0]), int(b[1])), (255, 255, 255),
                     2, cv2.LINE_AA, _SHIFT)

    def _draw_hud(self, img, f: Frame) -> None:
        img[:HUD_H] = 30
        font, fs = cv2.FONT_HERSHEY_SIMPLEX, 0.45
        x = 6
        text = f"t {f.t:7.1f} s   collected {f.collected:g}   "
        cv2.putText(img, text, (x, 18), font, fs, (240, 240, 240), 1, cv2.LINE_AA)
        x += cv2.getTextSize(text, font, fs, 1)[0][0]
        counts = {s: 0 for s in STATE_LABELS}
        for s in f.states:
            counts[s] = counts.get(s, 0) + 1
        for s, k in counts.items():
            if k == 0 and s in (State.IDLE, State.TO_RESOURCE):
                continue  # only shown when they occur
            text = f"{STATE_LABELS[s]} {k}  "
            color = tuple(min(255, c + 60) for c in STATE_COLORS[s])
            cv2.putText(img, text, (x, 18), font, fs, color, 1, cv2.LINE_AA)
            x += cv2.getTextSize(text, font, fs, 1)[0][0]


# --- writing a video ------------------------------------------------------------------------


def check_output(path) -> Path:
    """The video path, if its extension names a container we write and its folder exists."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in CODECS:
        raise InputError("--out", None, f"{path.name}: the video must be .mp4 or .webm, not "
                         f"{suffix or 'a name without an extension'}")
    if not path.parent.is_dir():
        raise InputError("--out", None, f"no such folder: {path.parent}")
    return path


class VideoFile:
    """A cv2.VideoWriter for FILE.mp4 (mp4v) or FILE.webm (VP8), written under a
    temporary sibling name and renamed on `close(ok=True)`, so a failed render
    leaves no half video behind."""

    def __init__(self, path, fps: float, size: tuple[int, int]):
        self.path = check_output(path)
        suffix = self.path.suffix.lower()
        self.tmp = self.path.with_name(f".{self.path.stem}.partial{suffix}")
        self.size = size
        with _quiet_ffmpeg_tag_notice():
            self.writer = cv2.VideoWriter(str(self.tmp), cv2.VideoWriter_fourcc(*CODECS[suffix]),
                                          float(fps), size)
        if not self.writer.isOpened():
            self.tmp.unlink(missing_ok=True)
            raise InputError("--out", None, f"{self.path}: OpenCV could not open a "
                             f"{CODECS[suffix]} video writer (is its FFmpeg built with that "
                             "codec?)")
        self.frames = 0

    def write(self, img: np.ndarray) -> None:
        self.writer.write(img)
        self.frames += 1

    def close(self, ok: bool) -> None:
        self.writer.release()
        if ok:
            os.replace(self.tmp, self.path)
        else:
            self.tmp.unlink(missing_ok=True)


@contextlib.contextmanager
def _quiet_ffmpeg_tag_notice():
    """Drop OpenCV's "tag 'VP80' is not supported with codec id ..." line, which it
    prints (from C, to fd 2) for every WebM even though it then writes VP8 fine;
    anything else written to stderr meanwhile is passed on."""
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            text = tmp.read().decode(errors="replace")
    rest = [line for line in text.splitlines() if "is not supported with codec id" not in line]
    if rest:
        print("\n".join(rest), file=sys.stderr)


def render_video(sim, duration_s: float, out, renderer: Renderer, fps: float = 30.0,
                 speedup: float = 30.0, rays: bool = False, particles: bool = False,
                 paths: bool = False, progress=None, after_step=None,
                 still=None) -> dict:
    """Step `sim` to duration_s, writing a frame at each t = k * speedup / fps before
    it (k = 0, 1, ...: ceil(duration_s * fps / speedup) frames, the first at t = 0;
    for a sim already under way, from its time on).

    progress(n) is told the simulated seconds done; after_step(sim) runs after each
    step (it may raise to stop); still: a .png path for the last frame, uncompressed.
    Returns {"frames", "sim_time_s", "render_wall_s"}.
    """
    import time

    period = speedup / fps
    if still is not None and Path(still).suffix.lower() != ".png":
        raise InputError("--still", None, f"{Path(still).name}: expected a .png file")
    video = VideoFile(out, fps, renderer.size)
    img = None
    ok = False
    render_s, last = 0.0, int(sim.t)
    k = math.ceil(sim.t / period - 1e-9)  # a sim already under way: frames from now on
    try:
        while True:
            while k * period <= sim.t + 1e-9 and k * period < duration_s - 1e-9:
                t0 = time.perf_counter()
                img = renderer.draw(frame_of(sim, rays, particles, paths))
                video.write(img)
                render_s += time.perf_counter() - t0
                k += 1
            if sim.t >= duration_s - 1e-9:
                break
            sim.step()
            if after_step is not None:
                after_step(sim)
            if progress is not None and int(sim.t) > last:
                progress(int(sim.t) - last)
                last = int(sim.t)
        if still is not None and (img is None or not cv2.imwrite(str(still), img)):
            raise InputError("--still", None, f"could not write {still}")
        ok = True
    finally:
        t0 = time.perf_counter()
        video.close(ok)
        render_s += time.perf_counter() - t0
    return {"frames": video.frames, "sim_time_s": round(sim.t, 3),
            "render_wall_s": round(render_s, 3)}
