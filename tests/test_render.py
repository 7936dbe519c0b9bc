"""`taiphero render`: videos decoded back with OpenCV, and recorded runs re-simulated."""

import math
import shutil

import cv2
import numpy as np
import pandas as pd
import pytest

from taiphero.app import render
from taiphero.app.cli import main
from taiphero.core.config import load_scenario
from taiphero.core.errors import InputError
from taiphero.foraging.controller import State
from taiphero.foraging.sim import ForagingSim

from .test_sim import SMALL

MOVING = [State.RANDOM_WALK, State.FOLLOW, State.DRIVE_HOME, State.TO_RESOURCE]


@pytest.fixture(scope="module")
def small(tmp_path_factory):
    path = tmp_path_factory.mktemp("sc") / "small.toml"
    path.write_text(SMALL)
    return str(path)


def decode(path) -> list[np.ndarray]:
    cap = cv2.VideoCapture(str(path))
    assert cap.isOpened(), path
    frames = []
    while True:
        ok, img = cap.read()
        if not ok:
            break
        frames.append(img)
    cap.release()
    return frames


def robot_mask(img: np.ndarray) -> np.ndarray:
    """Pixels near a moving state's colour, below the heads-up strip."""
    body = img[render.HUD_H:].astype(np.int16)
    mask = np.zeros(body.shape[:2], bool)
    for state in MOVING:
        mask |= (np.abs(body - np.array(render.STATE_COLORS[state])).max(axis=2) < 40)
    return mask


def heat_mask(img: np.ndarray) -> np.ndarray:
    """Pixels of the red-yellow pheromone overlay (no state colour is this red)."""
    b, g, r = (img[render.HUD_H:, :, c].astype(int) for c in range(3))
    return (r > 170) & (b < 110) & (r - b > 100)


def expected_size(scenario_path) -> tuple[int, int]:
    from taiphero.world.arena import scenario_map

    sc = load_scenario(scenario_path)
    return render.Renderer(scenario_map(sc), sc).size


@pytest.mark.slow
@pytest.mark.parametrize("ext", [".mp4", ".webm"])
def test_video_has_the_frames_and_the_robots_move(small, tmp_path, ext, capsys):
    out = tmp_path / f"run{ext}"
    duration, fps, speedup = 40, 8, 10
    rc = main(["render", small, "--seed", "1", "--duration", str(duration), "--fps", str(fps),
               "--speedup", str(speedup), "--out", str(out), "--no-progress"])
    assert rc == 0, capsys.readouterr().err
    assert out.is_file() and not list(tmp_path.glob(".*partial*"))
    frames = decode(out)
    assert abs(len(frames) - duration * fps / speedup) <= 1
    w, h = expected_size(small)
    assert frames[0].shape == (h, w, 3)
    # robots are drawn in their state colours and move: the masks at 10 s and at 38 s
    # (frames 8 and 30) are both there and mostly elsewhere
    a, b = robot_mask(frames[8]), robot_mask(frames[30])
    assert a.sum() > 100 and b.sum() > 100
    assert (a ^ b).sum() > 0.5 * (a.sum() + b.sum()) / 2
    ya, xa = np.nonzero(a)
    yb, xb = np.nonzero(b)
    assert math.hypot(xa.mean() - xb.mean(), ya.mean() - yb.mean()) > 5


@pytest.mark.slow
def test_pheromone_overlay_appears_with_a_trail(small, tmp_path):
    sc = load_scenario(small)
    sim = ForagingSim(sc, seed=0)
    r = render.Renderer(sim.map, sc)
    out = tmp_path / "trail.mp4"
    # 4 s without pheromone, then a trail of deposits (as robots driving home lay)
    # that the next broadcast makes central
    render.render_video(sim, 4.0, out, r, fps=5, speedup=2)
    trail = np.array([[1.0 + 0.15 * k, 1.5, 0.0] for k in range(8)])
    cells = sim.drive.pose_cells(trail)
    for k in range(len(trail)):
        amounts = np.zeros((1, sim.n), np.float32)
        amounts[0, 0] = 100
        pose = np.repeat(cells[:, k:k + 1], sim.n, axis=1)
        sim.pheromone.deposit(pose, amounts)
    sim.pheromone.broadcast()
    assert sim.pheromone.central_numpy()[0].max() > 0
    render.render_video(sim, 8.0, tmp_path / "trail2.mp4", r, fps=5, speedup=2)
    before, after = decode(out)[-1], decode(tmp_path / "trail2.mp4")[-1]
    assert heat_mask(before).sum() == 0
    heat = heat_mask(after)
    assert heat.sum() > 50
    ys, xs = np.nonzero(heat)
    px = r.to_px(trail[:, :2])
    assert px[:, 0].min() - 10 <= xs.mean() <= px[:, 0].max() + 10
    assert abs(ys.mean() + render.HUD_H - px[:, 1].mean()) < 10


def test_options_draw_rays_particles_and_paths(small):
    sc = load_scenario(small)
    sim = ForagingSim(sc, seed=2)
    for _ in range(40):
        sim.step()
    r = render.Renderer(sim.map, sc, size=(401, 301))  # odd sides: rounded down to even
    plain = r.draw(render.frame_of(sim))
    assert plain.shape == (300, 400, 3)
    f = render.frame_of(sim, rays=True, particles=True, paths=True)
    assert f.ranges.shape == (sim.n, len(sim.drive.angles)) and f.particles.shape[0] == sim.n
    assert any(p is not None for p in f.paths)
    full = r.draw(f)
    assert (full != plain).any(axis=2).sum() > 200
    # each option alone changes the picture
    for opt in ("rays", "particles", "paths"):
        one = r.draw(render.frame_of(sim, **{opt: True}))
        assert (one != plain).any(axis=2).sum() > 10, opt


def test_bad_extension_is_one_line(small, tmp_path, capsys):
    rc = main(["render", small, "--out", str(tmp_path / "run.avi"), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and "taiphero: error: --out" in err and ".mp4 or .webm" in err
    with pytest.raises(InputError, match="WIDTHxHEIGHT"):
        render.parse_size("640by480")


@pytest.mark.slow
def test_run_folder_is_re_simulated_and_checked(small, tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["run", small, "--seed", "3", "--duration", "20", "--out", str(run),
                 "--no-progress"]) == 0
    out = tmp_path / "run.webm"
    rc = main(["render", str(run), "--fps", "5", "--speedup", "10", "--out", str(out),
               "--no-progress"])
    text = capsys.readouterr()
    assert rc == 0, text.err
    assert "matches its trajectory.csv" in text.out
    assert abs(len(decode(out)) - 10) <= 1

    # a run folder fixes the seed
    assert main(["render", str(run), "--seed", "4", "--out", str(out), "--no-progress"]) == 2
    assert "fixes its scenario, seed" in capsys.readouterr().err

    # one changed sample: the re-simulation no longer matches and no video is left
    bad = tmp_path / "bad"
    shutil.copytree(run, bad)
    traj = pd.read_csv(bad / "trajectory.csv")
    k = traj.index[(traj.t == 10) & (traj.robot == 1)][0]
    traj.loc[k, "x"] += 0.001
    traj.to_csv(bad / "trajectory.csv", index=False, float_format="%.4f")
    out2 = tmp_path / "bad.mp4"
    rc = main(["render", str(bad), "--fps", "5", "--speedup", "10", "--out", str(out2),
               "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2
    assert "t=10.0000 robot 1" in err and "differs from the recording" in err
    assert err.strip().count("\n") == 0
    assert not out2.exists() and not list(tmp_path.glob(".*partial*"))
