"""Rendering: geometry (row 0 = top), disk areas, modes, speed, panel/GIF."""

import os
import subprocess
import sys
import time

import numpy as np

from gritpy.io import read_image
from gritpy.render import (BACKGROUND, GRAIN, PALETTE, TRACER, Camera, animate, panel, rasterise_labels,
                           render_grey, render_layers)
from gritpy.synthetic import packing, write_run

PYDIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_orientation_row0_is_top():
    cam = Camera(100, 200, 0.05, 0.08)
    # one grain near the top-left corner, one near the bottom-right
    pos = np.array([[0.002, 0.078], [0.048, 0.002]])
    lab = rasterise_labels(cam, pos, np.array([5e-4, 5e-4]))
    r0, c0 = np.argwhere(lab == 0).mean(axis=0)
    r1, c1 = np.argwhere(lab == 1).mean(axis=0)
    # expected pixel centres: col = x/sx, row = (H - y)/sy (continuous coords, pixel centre at k + 0.5)
    assert abs(c0 + 0.5 - 0.002 / cam.sx) < 0.5 and abs(r0 + 0.5 - 0.002 / cam.sy) < 0.5
    assert abs(c1 + 0.5 - 0.048 / cam.sx) < 0.5 and abs(r1 + 0.5 - 0.078 / cam.sy) < 0.5


def test_disk_area_matches_pi_r2():
    """Large disks at random sub-pixel positions: pixel count ~ area in
    pixels.  The centre-inside rule misclassifies only pixels cut by the
    rim; their count is ~ perimeter (2 pi r px) and the errors are of both
    signs, so the mean over 200 disks must be within a few sqrt(perimeter)
    / sqrt(200) of the area (we allow 3 x perimeter / sqrt(200))."""
    rng = np.random.default_rng(3)
    cam = Camera(400, 400, 1.0, 1.0)  # square pixels of 1/400
    n = 200
    r_px = 10.3
    pos = np.column_stack([rng.uniform(0.1, 0.9, n), rng.uniform(0.1, 0.9, n)])
    counts = []
    for p in pos:  # one disk at a time so overlaps cannot interfere
        counts.append(np.sum(rasterise_labels(cam, p[None], np.array([r_px / 400])) == 0))
    counts = np.array(counts)
    area = np.pi * r_px ** 2
    tol = 3 * 2 * np.pi * r_px / np.sqrt(n)
    assert abs(counts.mean() - area) < tol
    assert np.all(np.abs(counts - area) < 2 * np.pi * r_px)  # never off by more than the rim


def test_grey_tracer_invert_supersample():
    cam = Camera(64, 64, 1.0, 1.0)
    pos = np.array([[0.25, 0.5], [0.75, 0.5]])
    rad = np.array([0.1, 0.1])
    img = render_grey(cam, pos, rad, tracer=np.array([0, 1]))
    assert img.dtype == np.uint8 and img.shape == (64, 64)
    assert set(np.unique(img)) == {GRAIN, TRACER, BACKGROUND}
    assert img[32, 16] == GRAIN and img[32, 48] == TRACER and img[2, 2] == BACKGROUND
    inv = render_grey(cam, pos, rad, tracer=np.array([0, 1]), invert=True)
    np.testing.assert_array_equal(inv.astype(int), 255 - img.astype(int))
    aa = render_grey(cam, pos, rad, supersample=4)
    levels = np.unique(aa)
    assert levels.size > 3  # anti-aliased rim: intermediate grey levels
    assert abs(float(np.mean(aa)) - float(np.mean(render_grey(cam, pos, rad)))) < 2.0


def test_layers_palette_cycles():
    cam = Camera(40, 40, 1.0, 1.0)
    pos = np.array([[0.2, 0.2], [0.5, 0.5], [0.8, 0.8]])
    rad = np.full(3, 0.05)
    layer = np.array([0, 1, len(PALETTE)])  # third cycles back to colour 0
    img = render_layers(cam, pos, rad, layer)
    assert img.shape == (40, 40, 3)
    at = lambda p: img[int((1 - p[1]) * 40), int(p[0] * 40)]
    np.testing.assert_array_equal(at(pos[0]), PALETTE[0])
    np.testing.assert_array_equal(at(pos[1]), PALETTE[1])
    np.testing.assert_array_equal(at(pos[2]), PALETTE[0])
    np.testing.assert_array_equal(img[0, 39], [255, 255, 255])


def test_render_180k_grains_fast():
    pos, rad, layer, tracer = packing(0.05, 0.08, 140e-6, bottom=0.015)
    assert pos.shape[0] > 170_000
    cam = Camera(512, 1024, 0.05, 0.08)
    t0 = time.perf_counter()
    img = render_grey(cam, pos, rad, tracer)
    dt = time.perf_counter() - t0
    assert img.shape == (1024, 512)
    assert dt < 5.0, f"rendering took {dt:.2f} s"
    # the packing occupies y >= 1.5 cm: the bottom rows stay background
    assert np.all(img[-100:] == BACKGROUND) and np.mean(img[:700] == BACKGROUND) < 0.5


def test_panel_gif_and_cli_render(tmp_path):
    run = tmp_path / "run"
    times = np.linspace(0, 0.02, 4)
    write_run(str(run), lambda p0, tt: p0[None] + tt[:, None, None] * np.array([0.0, -0.2]), times,
              bottom=0.01)
    used = panel(str(run), str(tmp_path / "panel.png"), n=3, width=64, height=128, supersample=1)
    assert len(used) == 3 and os.path.getsize(tmp_path / "panel.png") > 1000
    n = animate(str(run), str(tmp_path / "run.gif"), width=32, height=64, supersample=1)
    assert n == 4
    from PIL import Image
    with Image.open(tmp_path / "run.gif") as im:
        assert getattr(im, "n_frames", 1) == 4
    env = dict(os.environ, PYTHONPATH=PYDIR)
    out = tmp_path / "r.png"
    r = subprocess.run([sys.executable, "-m", "gritpy", "render", str(run / "snap_00000.h5"), "-o", str(out),
                        "--width", "50", "--height", "80", "--mode", "tracers"], capture_output=True, text=True,
                       env=env)
    assert r.returncode == 0, r.stderr
    img = read_image(out)
    assert img.shape == (80, 50)
    r = subprocess.run([sys.executable, "-m", "gritpy", "panel", str(run), "-o", str(tmp_path / "p2.png"),
                        "--n", "2", "--width", "32", "--height", "64"], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
