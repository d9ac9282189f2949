"""Readers: grit snapshot layout, variants the C side may write, bad input."""

import os
import subprocess
import sys

import h5py
import numpy as np
import pytest

from gritpy.io import (GritFormatError, petsc_available, read_field_petsc, read_fields, read_image,
                       read_image_sequence, read_series, read_snapshot, scan_snapshots, write_image,
                       write_snapshot)

PYDIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
GEOM = dict(cell_width=0.05, cell_height=0.08, grain_diameter=140e-6)


def _grains(n, seed=0):
    rng = np.random.default_rng(seed)
    pos = np.column_stack([rng.uniform(0, 0.05, n), rng.uniform(0, 0.08, n)])
    vel = rng.normal(size=(n, 2))
    rad = rng.uniform(63e-6, 77e-6, n)
    return pos, vel, rad


def test_roundtrip_sorted_by_id(tmp_path):
    n = 50
    pos, vel, rad = _grains(n)
    perm = np.random.default_rng(1).permutation(n)  # rows written out of id order
    layer = np.arange(n) // 10
    tracer = (np.arange(n) % 10 == 0).astype(int)
    p = tmp_path / "snap_00003.h5"
    write_snapshot(p, pos[perm], vel[perm], rad[perm], ids=perm, layer=layer[perm], tracer=tracer[perm],
                   time=0.25, step=1234, nranks=2, options="-mu 1.82e-5", **GEOM)
    s = read_snapshot(p)
    assert np.array_equal(s.id, np.arange(n))
    np.testing.assert_array_equal(s.position, pos)
    np.testing.assert_array_equal(s.velocity, vel)
    np.testing.assert_array_equal(s.radius, rad)
    np.testing.assert_array_equal(s.layer, layer)
    np.testing.assert_array_equal(s.tracer, tracer)
    assert s.time == 0.25 and s.step == 1234 and s.nranks == 2 and s.n_grains == n
    assert s.options == "-mu 1.82e-5" and s.grit_version == "gritpy-synthetic"
    assert s.fields is None and read_fields(p) is None


def test_int32_and_column_datasets_accepted(tmp_path):
    n = 20
    pos, vel, rad = _grains(n)
    p = tmp_path / "snap_00000.h5"
    write_snapshot(p, pos, vel, rad, time=0.0, step=0, int_dtype=np.int32, column_scalars=True, **GEOM)
    with h5py.File(p) as h5:
        assert h5["grains/id"].dtype == np.int32 and h5["grains/radius"].shape == (n, 1)
    s = read_snapshot(p)
    assert s.id.dtype == np.int64 and s.radius.shape == (n,)
    np.testing.assert_array_equal(s.radius, rad)


def test_fields_group(tmp_path):
    n, mx, my = 10, 5, 4
    pos, vel, rad = _grains(n)
    phi = np.arange(my * mx, dtype=float).reshape(my, mx)
    gv = np.stack([phi, -phi], axis=-1)
    p = tmp_path / "snap_00000.h5"
    write_snapshot(p, pos, vel, rad, time=0.0, step=0, fields=dict(solid_fraction=phi, grain_velocity=gv),
                   spacing=(0.0125, 0.0267), origin=(0.0, 0.0), **GEOM)
    f = read_snapshot(p, fields=True).fields
    assert f.shape == (my, mx)
    np.testing.assert_array_equal(f.data["solid_fraction"], phi)
    np.testing.assert_array_equal(f.data["grain_velocity"], gv)
    np.testing.assert_allclose(f.spacing, [0.0125, 0.0267])
    x, y = f.node_coordinates()
    assert x.size == mx and y.size == my and x[-1] == pytest.approx(4 * 0.0125)


def test_field_names_attribute(tmp_path):
    """grit lists its fields in /fields/field_names (one table in the C code): the reader takes
    exactly those, and refuses a list that names a dataset the file does not have"""
    n, mx, my = 10, 5, 4
    pos, vel, rad = _grains(n)
    phi = np.ones((my, mx))
    p = tmp_path / "snap_00000.h5"
    write_snapshot(p, pos, vel, rad, time=0.0, step=0, fields=dict(solid_fraction=phi, pressure=2 * phi),
                   spacing=(0.0125, 0.0267), origin=(0.0, 0.0), **GEOM)
    with h5py.File(p, "a") as h5:
        h5["fields"].attrs["field_names"] = np.bytes_("pressure")
    assert sorted(read_snapshot(p, fields=True).fields.data) == ["pressure"]
    with h5py.File(p, "a") as h5:
        h5["fields"].attrs["field_names"] = np.bytes_("pressure,permeability_over_mu")
    with pytest.raises(GritFormatError, match="permeability_over_mu"):
        read_snapshot(p, fields=True)


def _corrupt(tmp_path, edit):
    pos, vel, rad = _grains(10)
    p = tmp_path / "snap_00000.h5"
    write_snapshot(p, pos, vel, rad, time=0.0, step=0, **GEOM)
    with h5py.File(p, "a") as h5:
        edit(h5)
    return p


@pytest.mark.parametrize("edit, message", [
    (lambda h5: h5.attrs.__delitem__("cell_width"), "cell_width"),
    (lambda h5: h5.__delitem__("grains"), "/grains"),
    (lambda h5: h5["grains"].__delitem__("radius"), "radius"),
    (lambda h5: (h5["grains"].__delitem__("position"),
                 h5["grains"].create_dataset("position", data=np.zeros((10, 3)))), "shape"),
    (lambda h5: (h5["grains"].__delitem__("velocity"),
                 h5["grains"].create_dataset("velocity", data=np.zeros((9, 2)))), "velocity"),
    (lambda h5: (h5["grains"].__delitem__("id"),
                 h5["grains"].create_dataset("id", data=np.zeros(10, dtype=int))), "duplicate"),
    (lambda h5: (h5["grains"].__delitem__("layer"),
                 h5["grains"].create_dataset("layer", data=np.full(10, 0.5))), "integer"),
    (lambda h5: h5.attrs.__setitem__("n_grains", 11), "n_grains"),
])
def test_bad_layout_raises(tmp_path, edit, message):
    p = _corrupt(tmp_path, edit)
    with pytest.raises(GritFormatError, match=message):
        read_snapshot(p)


def test_missing_and_not_hdf5(tmp_path):
    with pytest.raises(GritFormatError, match="no such file"):
        read_snapshot(tmp_path / "nope.h5")
    bad = tmp_path / "bad.h5"
    bad.write_text("this is not HDF5\n")
    with pytest.raises(GritFormatError, match="not an HDF5 file"):
        read_snapshot(bad)
    empty = tmp_path / "empty.h5"
    with h5py.File(empty, "w") as h5:
        h5.create_dataset("x", data=[1, 2])
    with pytest.raises(GritFormatError, match="not a grit snapshot"):
        read_snapshot(empty)
    bad_fields = tmp_path / "badfields.h5"
    pos, vel, rad = _grains(4)
    write_snapshot(bad_fields, pos, vel, rad, time=0.0, step=0,
                   fields=dict(pressure=np.zeros((3, 4)), solid_fraction=np.zeros((4, 4))), **GEOM)
    with pytest.raises(GritFormatError, match="differs"):
        read_fields(bad_fields)


def test_series_sorted_by_step(tmp_path):
    n = 30
    pos, vel, rad = _grains(n)
    # file names in one order, steps in another: the step attribute decides
    for name, step, t in (("snap_00000.h5", 20, 0.2), ("snap_00001.h5", 0, 0.0), ("snap_00002.h5", 10, 0.1)):
        write_snapshot(tmp_path / name, pos + step, vel, rad, time=t, step=step, **GEOM)
    ser = read_series(tmp_path)
    np.testing.assert_array_equal(ser.steps, [0, 10, 20])
    np.testing.assert_array_equal(ser.times, [0.0, 0.1, 0.2])
    assert ser.position.shape == (3, n, 2) and ser.velocity.shape == (3, n, 2)
    np.testing.assert_array_equal(ser.position[2], pos + 20)
    assert [e[0] for e in scan_snapshots(tmp_path)] == [0, 10, 20]
    sub = read_series(tmp_path, grains=np.array([3, 1]), velocity=False)
    np.testing.assert_array_equal(sub.id, [3, 1])
    np.testing.assert_array_equal(sub.position[1], pos[[3, 1]] + 10)
    assert sub.velocity is None


def test_series_errors(tmp_path):
    with pytest.raises(GritFormatError, match="no snap_"):
        read_series(tmp_path)
    pos, vel, rad = _grains(5)
    write_snapshot(tmp_path / "snap_00000.h5", pos, vel, rad, time=0.0, step=0, **GEOM)
    pos6, vel6, rad6 = _grains(6)
    write_snapshot(tmp_path / "snap_00001.h5", pos6, vel6, rad6, time=0.1, step=1, **GEOM)
    with pytest.raises(GritFormatError, match="ids differ"):
        read_series(tmp_path)


def test_images(tmp_path):
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, (3, 16, 8), dtype=np.uint8)
    for k, f in enumerate(frames):
        write_image(tmp_path / f"f{k}.png", f)
    write_image(tmp_path / "f.tif", frames[0])
    np.testing.assert_array_equal(read_image(tmp_path / "f.tif"), frames[0])
    seq = read_image_sequence(str(tmp_path), "f?.png")
    assert seq.dtype == np.uint8
    np.testing.assert_array_equal(seq, frames)
    (tmp_path / "junk.png").write_text("no picture")
    with pytest.raises(GritFormatError, match="not an image"):
        read_image(tmp_path / "junk.png")
    from PIL import Image
    Image.fromarray(np.zeros((4, 4), dtype=np.uint16) + 1000).save(tmp_path / "deep.png")
    with pytest.raises(GritFormatError, match="not 8-bit"):
        read_image(tmp_path / "deep.png")


@pytest.mark.skipif(not petsc_available(), reason="petsc4py (with PetscViewerHDF5PushGroup) not available")
def test_read_field_petsc_matches_h5py(tmp_path):
    """Write a DMDA vector with PETSc's HDF5 viewer into /fields, read it back
    with read_field_petsc and with h5py."""
    from petsc4py import PETSc

    from gritpy.io import _petsc_hdf5_group_calls

    push, pop = _petsc_hdf5_group_calls()
    mx, my = 6, 4
    p = str(tmp_path / "snap_00000.h5")
    pos, vel, rad = _grains(3)
    write_snapshot(p, pos, vel, rad, time=0.0, step=0, **GEOM)
    for name, dof in (("pressure", 1), ("grain_velocity", 2)):
        da = PETSc.DMDA().create(dim=2, sizes=(mx, my), dof=dof, stencil_width=0, comm=PETSc.COMM_SELF)
        v = da.createGlobalVec()
        v.setName(name)
        v.setArray(np.arange(mx * my * dof, dtype=float) * 0.5 + dof)
        vw = PETSc.Viewer().createHDF5(p, "a", comm=PETSc.COMM_SELF)
        assert push(vw.handle, b"/fields") == 0
        v.view(vw)
        pop(vw.handle)
        vw.destroy()
        v.destroy()
        da.destroy()
    h = read_fields(p)
    for name, dof in (("pressure", 1), ("grain_velocity", 2)):
        arr = read_field_petsc(p, name)
        expect = (np.arange(mx * my * dof) * 0.5 + dof).reshape((my, mx) if dof == 1 else (my, mx, dof))
        np.testing.assert_array_equal(arr, expect)
        np.testing.assert_array_equal(h.data[name], expect)
    with pytest.raises(GritFormatError, match="missing"):
        read_field_petsc(p, "solid_fraction")


def _run_cli(*args):
    env = dict(os.environ, PYTHONPATH=PYDIR)
    return subprocess.run([sys.executable, "-m", "gritpy", *map(str, args)], capture_output=True, text=True,
                          env=env, cwd=PYDIR)


def test_cli_errors_exit_2_without_traceback(tmp_path):
    bad = tmp_path / "bad.h5"
    bad.write_text("garbage")
    for args in (("render", tmp_path / "missing.h5", "-o", tmp_path / "x.png"),
                 ("render", bad, "-o", tmp_path / "x.png"),
                 ("info", tmp_path),
                 ("civ", tmp_path / "a.png", tmp_path / "b.png", "-o", tmp_path / "f.npz")):
        r = _run_cli(*args)
        assert r.returncode == 2, (args, r.stderr)
        assert r.stderr.startswith("gritpy: error: "), r.stderr
        assert "Traceback" not in r.stderr


def test_cli_help_lists_every_subcommand():
    from gritpy.cli import COMMANDS

    r = _run_cli("--help")
    assert r.returncode == 0
    for name in COMMANDS:
        assert f"  {name} " in r.stdout, name
        sub = _run_cli(name, "--help")
        assert sub.returncode == 0 and "usage: gritpy " + name in sub.stdout
