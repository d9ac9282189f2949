"""ParaView, headless: scripts/paraview_snapshot.py on a small grit run.

  GRIT_EXE=build/grit /usr/bin/python3 -m pytest -q -rs tests/test_paraview.py   (ctest: paraview_snapshot)

Needs pvbatch and Xvfb (Debian packages paraview, python3-paraview, xvfb: scripts/setup.sh
--paraview); without them every test is skipped ("pvbatch/Xvfb not found"). The grit run
needs the grit executable: $GRIT_EXE, else build/grit; without it those tests are skipped.
About 20 s with ParaView 5.11 on the 2-core machine.

The tests start one Xvfb for all their pvbatch runs, with -noreset. An X server resets
when its last client disconnects, and pvbatch connects twice (strace; a probe of the
OpenGL capabilities, then the view): a connection that arrives during a reset aborts
pvbatch ("bad X server connection"). On the loaded 2-core machine (load 7-8) 3 of 42
pvbatch runs on one Xvfb without -noreset aborted so, 0 of 60 with it."""

import os
import shutil
import subprocess

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, "scripts", "paraview_snapshot.py")

if not (shutil.which("pvbatch") and shutil.which("Xvfb")):
    pytest.skip("pvbatch/Xvfb not found (scripts/setup.sh --paraview)", allow_module_level=True)


@pytest.fixture(scope="module")
def display():
    """DISPLAY of an Xvfb started for this module (it picks a free display number itself)."""
    r, w = os.pipe()
    server = subprocess.Popen(["Xvfb", "-displayfd", str(w), "-noreset", "-nolisten", "tcp",
                               "-screen", "0", "1280x1024x24"],
                              pass_fds=(w,), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(w)
    with os.fdopen(r, "rb") as fh:
        number = fh.readline().strip()  # written once the server accepts connections
    if not number:
        server.kill()
        server.wait()
        pytest.fail("Xvfb did not start")
    yield ":" + number.decode()
    server.terminate()
    server.wait(timeout=30)


@pytest.fixture
def pvbatch(display):
    def run(*args, timeout=120):
        return subprocess.run(["pvbatch", *map(str, args)], capture_output=True, text=True, timeout=timeout,
                              env=dict(os.environ, DISPLAY=display))
    return run


def grit_exe():
    exe = os.environ.get("GRIT_EXE") or os.path.join(ROOT, "build", "grit")
    return exe if os.access(exe, os.X_OK) else None


# ---------------------------------------------------------------- pictures


def hsv(png):
    from PIL import Image

    with Image.open(png) as im:
        return np.asarray(im.convert("RGB").convert("HSV"), dtype=np.int32)


def coloured_hues(hsv, mask=None, min_pixels=30):
    """Hue bins (12 of 30 degrees) with at least min_pixels strongly coloured pixels."""
    sat = (hsv[..., 1] > 128) & (hsv[..., 2] > 64)
    if mask is not None:
        sat &= mask
    counts = np.bincount(hsv[..., 0][sat] * 12 // 256, minlength=12)
    return int((counts >= min_pixels).sum())


def grey_levels(hsv, min_pixels=30):
    """Distinct grey levels (16 bins) with at least min_pixels pixels."""
    grey = hsv[..., 1] < 12
    counts = np.bincount(hsv[..., 2][grey] // 16, minlength=16)
    return int((counts >= min_pixels).sum())


@pytest.fixture(scope="module")
def grit_run(tmp_path_factory):
    exe = grit_exe()
    if exe is None:
        pytest.skip("no grit executable ($GRIT_EXE or build/grit)")
    out = tmp_path_factory.mktemp("pv")
    r = subprocess.run([exe, "-cell_width", "0.005", "-cell_height", "0.008", "-grain_count", "500",
                        "-grain_impact_velocity", "0.3", "-init_type", "hex", "-init_hex_spacing", "1.05",
                        "-init_cache", "0", "-fluid_model", "darcy", "-out_every", "50",
                        "-dem_max_steps", "200", "-out_dir", str(out)],
                       capture_output=True, text=True, timeout=120, cwd=str(out))
    assert r.returncode == 0, r.stdout + r.stderr
    assert os.path.exists(out / "snapshots.xmf")
    return out


def test_snapshot_of_grit_run_colours_grains_and_fields(grit_run, pvbatch, tmp_path):
    xmf = grit_run / "snapshots.xmf"
    full, bare = tmp_path / "full.png", tmp_path / "no_grains.png"
    r = pvbatch(SCRIPT, xmf, full, "--size", 300, 450)
    assert r.returncode == 0, r.stdout + r.stderr
    # the last of the 5 steps; grit's XDMF today: the reader calls its blocks grains[4], fields[4]
    assert "5 time steps" in r.stdout
    assert "grains[4] coloured by layer [0, 7]" in r.stdout, r.stdout
    assert "fields[4] coloured by solid_fraction [0, " in r.stdout, r.stdout
    r = pvbatch(SCRIPT, xmf, bare, "--size", 300, 450, "--hide", "grains")
    assert r.returncode == 0, r.stdout + r.stderr
    a, b = hsv(full), hsv(bare)
    # the fields alone: grey shades (default --field-cmap Grayscale), nothing strongly coloured
    assert grey_levels(b) >= 2
    assert coloured_hues(b, min_pixels=1) == 0
    # the grains are the pixels that differ between the two pictures: they carry the layer
    # colours (8 layers, 'Rainbow Uniform'), not one plain colour
    grains = (a != b).any(axis=-1)
    assert grains.sum() > 2000
    assert coloured_hues(a, grains) >= 4


def test_unknown_array_is_an_error_naming_the_arrays(grit_run, pvbatch, tmp_path):
    r = pvbatch(SCRIPT, grit_run / "snapshots.xmf", tmp_path / "x.png", "--field-array", "nope")
    assert r.returncode == 2
    assert ("paraview_snapshot.py: error: no field array 'nope'; field arrays: grain_velocity_x, "
            "grain_velocity_y, permeability_over_mu, pressure, solid_fraction, solid_fraction_2d") in r.stderr
