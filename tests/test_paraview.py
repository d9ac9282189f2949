"""ParaView, headless: scripts/paraview_snapshot.py on a small grit run, and the XDMF layout
that gives ParaView block names that stay the same from one time step to the next.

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

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, "scripts", "paraview_snapshot.py")
PROBE = os.path.join(ROOT, "tests", "paraview_blocks.py")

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
    # the last of the 5 steps; grit writes one temporal collection per block, so the reader's
    # block names are grains and fields at every step
    assert "5 time steps" in r.stdout
    assert "grains coloured by layer [0, 7]" in r.stdout, r.stdout
    assert "fields coloured by solid_fraction [0, " in r.stdout, r.stdout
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


def test_grit_run_has_stable_block_names(grit_run, display):
    """grit's own XDMF: the XDMF reader calls the blocks grains and fields at every step, and a
    fixed block selection (what a saved ParaView state holds) finds the 500 grains at every step"""
    r = subprocess.run(["pvbatch", PROBE, str(grit_run / "snapshots.xmf")], capture_output=True, text=True,
                       timeout=120, env=dict(os.environ, DISPLAY=display))
    assert r.returncode == 0, r.stdout + r.stderr
    res = [json.loads(line) for line in r.stdout.splitlines() if line.startswith("{")][0]["XDMFReader"]
    assert res["names"] == [["grains", "fields"]] * 5, res["names"]
    assert res["fixed_selector_points"] == [500] * 5, res


def test_unknown_array_is_an_error_naming_the_arrays(grit_run, pvbatch, tmp_path):
    r = pvbatch(SCRIPT, grit_run / "snapshots.xmf", tmp_path / "x.png", "--field-array", "nope")
    assert r.returncode == 2
    assert ("paraview_snapshot.py: error: no field array 'nope'; field arrays: grain_velocity_x, "
            "grain_velocity_y, permeability_over_mu, pressure, solid_fraction, solid_fraction_2d") in r.stderr


# ------------------------------------------------------- XDMF layouts and block names
#
# Two ways to nest the same data: grit's today (and the one planned) has one spatial
# collection per time step holding grids "grains" and "fields"; the other has one temporal
# collection per block, named "grains" and "fields", each holding one uniform grid per step.

FIELD_ATTRS = ("solid_fraction", "solid_fraction_2d", "pressure", "permeability_over_mu",
               "grain_velocity_x", "grain_velocity_y")


def _item(values, dims, kind="Float"):
    prec = 8 if kind == "Float" else 4
    text = " ".join(repr(float(v)) if kind == "Float" else str(int(v)) for v in np.ravel(values))
    return (f'<DataItem Dimensions="{dims}" NumberType="{kind}" Precision="{prec}" Format="XML">'
            f'{text}</DataItem>')


def _grains_grid(name, k, t, n=60, time=False):
    """A grit-like Polyvertex grid: n grains on 6 rows (one layer per row), falling."""
    rows, cols = 6, n // 6
    i = np.arange(rows * cols)
    x = (i % cols + 0.5) / cols * 0.005
    y = 0.001 + (i // cols) * 2e-4 - 0.01 * t
    attrs = {"velocity": (np.column_stack([0 * x, 0 * x - 0.01]), f"{x.size} 2", "Float", "Vector"),
             "radius": (np.full(x.size, 7e-5), f"{x.size}", "Float", "Scalar"),
             "id": (i, f"{x.size} 1", "Int", "Scalar"),
             "layer": (i // cols, f"{x.size} 1", "Int", "Scalar"),
             "tracer": (i % 7 == 0, f"{x.size} 1", "Int", "Scalar")}
    body = "".join(f'<Attribute Name="{a}" AttributeType="{at}" Center="Node">{_item(v, d, kind)}</Attribute>'
                   for a, (v, d, kind, at) in attrs.items())
    return (f'<Grid Name="{name}" GridType="Uniform">' + (f'<Time Value="{t!r}"/>' if time else "")
            + f'<Topology TopologyType="Polyvertex" NumberOfElements="{x.size}" NodesPerElement="1"/>'
            f'<Geometry GeometryType="XY">{_item(np.column_stack([x, y]), f"{x.size} 2")}</Geometry>'
            f'{body}</Grid>')


def _fields_grid(name, k, t, mx=6, my=9, time=False):
    """A grit-like field grid: 3DCoRectMesh one node thick, (z, y, x) order."""
    dims = f"1 {my} {mx}"
    yy, xx = np.mgrid[0:my, 0:mx]
    body = "".join(f'<Attribute Name="{a}" AttributeType="Scalar" Center="Node">'
                   f'{_item((yy * (j + 1) + xx + k) / (my * (j + 2)), dims)}</Attribute>'
                   for j, a in enumerate(FIELD_ATTRS))
    return (f'<Grid Name="{name}" GridType="Uniform">' + (f'<Time Value="{t!r}"/>' if time else "")
            + f'<Topology TopologyType="3DCoRectMesh" Dimensions="{dims}"/>'
            f'<Geometry GeometryType="ORIGIN_DXDYDZ">{_item([0, 0, 0], "3")}'
            f'{_item([1, 0.008 / (my - 1), 0.005 / (mx - 1)], "3")}</Geometry>{body}</Grid>')


LAYOUTS = ("per_step", "per_block", "per_block_in_spatial")


def write_xdmf(path, layout, times=(0.0, 0.001, 0.002)):
    """Write a grit-like XDMF file with inline data in one of these layouts:
    'per_step'  : Temporal collection > per step: Spatial collection 'snap_NNNNN' > grids 'grains', 'fields'
    'per_block' : Temporal collection 'grains' > per step: grid 'grains_NNNNN' (with its <Time>),
                  and the same for 'fields' (both directly in the Domain)
    'per_block_in_spatial': the two temporal collections of 'per_block' in one Spatial collection."""
    if layout == "per_step":
        steps = "".join(f'<Grid Name="snap_{k:05d}" GridType="Collection" CollectionType="Spatial">'
                        f'<Time Value="{t!r}"/>{_grains_grid("grains", k, t)}{_fields_grid("fields", k, t)}</Grid>'
                        for k, t in enumerate(times))
        body = f'<Grid Name="grit" GridType="Collection" CollectionType="Temporal">{steps}</Grid>'
    elif layout in ("per_block", "per_block_in_spatial"):
        body = "".join(f'<Grid Name="{b}" GridType="Collection" CollectionType="Temporal">'
                       + "".join(make(f"{b}_{k:05d}", k, t, time=True) for k, t in enumerate(times)) + "</Grid>"
                       for b, make in (("grains", _grains_grid), ("fields", _fields_grid)))
        if layout == "per_block_in_spatial":
            body = f'<Grid Name="grit" GridType="Collection" CollectionType="Spatial">{body}</Grid>'
    else:
        raise ValueError(layout)
    with open(path, "w") as fh:
        fh.write(f'<?xml version="1.0" ?>\n<Xdmf Version="3.0">\n<Domain>\n{body}\n</Domain>\n</Xdmf>\n')


@pytest.fixture(scope="module")
def layouts(tmp_path_factory, display):
    d = tmp_path_factory.mktemp("xdmf")
    files = {name: d / f"{name}.xmf" for name in LAYOUTS}
    for name, path in files.items():
        write_xdmf(path, name)
    r = subprocess.run(["pvbatch", PROBE, *map(str, files.values())], capture_output=True, text=True,
                       timeout=120, env=dict(os.environ, DISPLAY=display))
    assert r.returncode == 0, r.stdout + r.stderr
    found = [json.loads(line) for line in r.stdout.splitlines() if line.startswith("{")]
    return files, {name: res for name, res in zip(files, found)}


def test_per_step_collections_give_names_that_change_every_step(layouts):
    _, res = layouts
    x = res["per_step"]["XDMFReader"]
    assert x["names"] == [["grains", "fields"], ["grains[1]", "fields[1]"], ["grains[2]", "fields[2]"]]
    # what a saved state's block selection holds: found at the first step only
    assert x["fixed_selector_points"] == [60, 0, 0]
    assert res["per_step"]["Xdmf3ReaderT"]["names"] == x["names"]


@pytest.mark.parametrize("layout", ["per_block", "per_block_in_spatial"])
def test_per_block_temporal_collections_give_stable_names(layouts, layout):
    _, res = layouts
    x = res[layout]["XDMFReader"]
    assert x["times"] == [0.0, 0.001, 0.002]
    assert x["names"] == [["grains", "fields"]] * 3
    assert x["fixed_selector_points"] == [60, 60, 60]
    assert x["grid_selection"] == [f"{b}_{k:05d}" for b in ("fields", "grains") for k in range(3)]
    # the Xdmf3 reader names no block of this layout (it never names a collection)
    assert res[layout]["Xdmf3ReaderT"]["names"] == [[None, None]] * 3


def test_snapshot_of_per_block_layout(layouts, pvbatch, tmp_path):
    files, _ = layouts
    png = tmp_path / "b.png"
    r = pvbatch(SCRIPT, files["per_block"], png, "--grain-array", "velocity", "--field-array", "pressure",
                "--time", 0.001, "--size", 300, 450)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "showing t = 0.001 s; blocks grains, fields" in r.stdout
    assert "grains coloured by velocity" in r.stdout and "fields coloured by pressure" in r.stdout
    assert grey_levels(hsv(png)) >= 2


if __name__ == "__main__":  # write the example layouts: python3 tests/test_paraview.py DIR
    os.makedirs(sys.argv[1], exist_ok=True)
    for name in LAYOUTS:
        write_xdmf(os.path.join(sys.argv[1], f"{name}.xmf"), name)
