#!/usr/bin/env python3
"""Integration tests that drive the grit executable (called by ctest).

  grit_cases.py CASE --grit PATH --mpiexec PATH --workdir DIR

Cases
  parallel   same settle + run on 1 rank and on 2 (2x1, 1x2) and 3 (3x1) ranks:
             grain-by-grain (by id) bit-identical snapshots (grit sums contact
             forces in a rank-independent order, so the tolerance is zero)
  migration  a fast gas without gravity crossing rank borders many times:
             count conserved (grit aborts on any loss), bit-identical to 1 rank
  roundtrip  snapshot -> -init_type file -> snapshot: identical content
  packing    settled packing fraction inside its derived range
  fluid_parallel / compressible  Darcy coupling (Poisson / TS) on 1 and 2 ranks
  badoptions bad input fails with a message naming the option, exit != 0,
             and leaves an existing output directory untouched
"""
import argparse
import glob
import hashlib
import os
import shutil
import subprocess
import sys

import h5py
import numpy as np

ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
           OMPI_MCA_rmaps_base_oversubscribe="1")


def run(args, n, opts, expect_ok=True):
    cmd = ([args.mpiexec, "--oversubscribe", "-n", str(n)] if n > 1 else []) + [args.grit] + opts
    p = subprocess.run(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=600)
    if expect_ok and p.returncode != 0:
        print(p.stdout)
        raise SystemExit(f"FAILED: {' '.join(cmd)} exited with {p.returncode}")
    return p


def snaps(d):
    return sorted(glob.glob(os.path.join(d, "snap_*.h5")))


def load(path):
    with h5py.File(path, "r") as f:
        g = f["grains"]
        return {k: np.asarray(g[k][()]).reshape(g[k].shape[0], -1) for k in ("position", "velocity", "radius", "id", "layer", "tracer")}, dict(f.attrs)


def compare_runs(ref, other, label):
    a, b = snaps(ref), snaps(other)
    assert len(a) == len(b) and len(a) > 1, f"{label}: {len(a)} vs {len(b)} snapshots"
    worst = 0.0
    for fa, fb in zip(a, b):
        da, _ = load(fa)
        db, _ = load(fb)
        for k in da:
            assert da[k].shape == db[k].shape, f"{label}: {k} shape {da[k].shape} vs {db[k].shape}"
            diff = float(np.max(np.abs(da[k].astype(float) - db[k].astype(float))))
            worst = max(worst, diff)
            if diff != 0.0:
                raise SystemExit(f"FAILED {label}: {os.path.basename(fa)} {k} differs by {diff:g}")
    print(f"{label}: {len(a)} snapshots bit-identical to the 1-rank run (max difference {worst:g})")


SCENE = ["-cell_width", "0.005", "-cell_height", "0.008", "-grain_count", "1500", "-grain_impact_velocity", "0.3",
         "-init_cache", "0", "-init_settle_time", "0.02", "-dem_t_final", "0.01", "-out_every", "2000"]


def case_parallel(args):
    base = os.path.join(args.workdir, "parallel")
    shutil.rmtree(base, ignore_errors=True)
    run(args, 1, SCENE + ["-out_dir", f"{base}/r1"])
    for n, px, py in ((2, 2, 1), (2, 1, 2), (3, 3, 1)):
        d = f"{base}/r{n}_{px}x{py}"
        run(args, n, SCENE + ["-out_dir", d, "-da_processors_x", str(px), "-da_processors_y", str(py)])
        compare_runs(f"{base}/r1", d, f"{n} ranks {px}x{py}")


def case_migration(args):
    base = os.path.join(args.workdir, "migration")
    shutil.rmtree(base, ignore_errors=True)
    gas = ["-cell_width", "0.006", "-cell_height", "0.006", "-grain_count", "400", "-grain_gravity", "0",
           "-grain_restitution", "1", "-grain_stiffness", "50", "-init_type", "hex", "-init_hex_spacing", "2",
           "-init_jitter_velocity", "1.0", "-dem_steps_per_contact", "10", "-dem_max_steps", "6000",
           "-dem_t_final", "1", "-out_every", "200"]
    run(args, 1, gas + ["-out_dir", f"{base}/r1"])
    # crossings of the rank borders (x = W/2 for 2x1, y = H/2 for 1x2) between snapshots
    pos = [load(s)[0]["position"] for s in snaps(f"{base}/r1")]
    cx = sum(int(np.sum((p0[:, 0] < 0.003) != (p1[:, 0] < 0.003))) for p0, p1 in zip(pos, pos[1:]))
    cy = sum(int(np.sum((p0[:, 1] < 0.003) != (p1[:, 1] < 0.003))) for p0, p1 in zip(pos, pos[1:]))
    print(f"migration: {len(pos)} snapshots, at least {cx} crossings of x = W/2 and {cy} of y = H/2")
    assert cx > 400 and cy > 400, "the stress case must cross the borders many times"
    for n, px, py in ((2, 2, 1), (2, 1, 2), (3, 3, 1)):
        d = f"{base}/r{n}_{px}x{py}"
        run(args, n, gas + ["-out_dir", d, "-da_processors_x", str(px), "-da_processors_y", str(py)])
        compare_runs(f"{base}/r1", d, f"migration {n} ranks {px}x{py}")


def fluid_parallel(args, name, extra, bounds):
    """Run the Darcy-coupled SCENE on 1 and 2 (2x1, 1x2) ranks; return the 1-rank log."""
    base = os.path.join(args.workdir, name)
    shutil.rmtree(base, ignore_errors=True)
    opts = SCENE + ["-fluid_model", "darcy", "-fluid_viscosity", "1.82e-5", "-grain_density", "1050",
                    "-dem_t_final", "1", "-dem_max_steps", "400", "-out_every", "100"] + extra
    p1 = run(args, 1, opts + ["-out_dir", f"{base}/r1", "-grit_monitor", "-grit_monitor_every", "100"])
    for n, px, py in ((2, 2, 1), (2, 1, 2)):
        d = f"{base}/r{n}_{px}x{py}"
        run(args, n, opts + ["-out_dir", d, "-da_processors_x", str(px), "-da_processors_y", str(py)])
        worst = {}
        for fa, fb in zip(snaps(f"{base}/r1"), snaps(d)):
            with h5py.File(fa, "r") as A, h5py.File(fb, "r") as B:
                dm = A.attrs["grain_diameter"]
                pa, pb = A["grains/position"][()], B["grains/position"][()]
                worst["position/d"] = max(worst.get("position/d", 0), float(np.max(np.abs(pa - pb))) / dm)
                Pa, Pb = A["fields/pressure"][()], B["fields/pressure"][()]
                rng = float(np.ptp(Pa)) or 1.0
                worst["pressure/range"] = max(worst.get("pressure/range", 0), float(np.max(np.abs(Pa - Pb))) / rng)
                Sa, Sb = A["fields/solid_fraction"][()], B["fields/solid_fraction"][()]
                worst["solid_fraction"] = max(worst.get("solid_fraction", 0), float(np.max(np.abs(Sa - Sb))))
        print(f"{name} {n} ranks {px}x{py}: max differences to 1 rank: " + ", ".join(f"{k} {v:.2e}" for k, v in worst.items()))
        assert all(worst[k] < bounds[k] for k in bounds), (worst, bounds)
    return p1.stdout


def case_fluid_parallel(args):
    """Darcy coupling on 1, 2 (2x1, 1x2) ranks: the deposition sums over ranks in a
    different order and the solver iterates differently, so results agree to the
    solver tolerance, not bit for bit. With rtol 1e-10 each solve's error is
    ~1e-10 of the pressure range (the bound: 1e-8, leaving 100x for the
    conditioning); the solid fraction differs only by round-off of the sums (4 terms
    of O(1): 1e-12); positions move by the force error over 400 steps, far below
    1e-9 d."""
    fluid_parallel(args, "fluid_parallel", ["-pressure_ksp_rtol", "1e-10"],
                   {"position/d": 1e-9, "pressure/range": 1e-8, "solid_fraction": 1e-12})


def case_compressible(args):
    """Compressible pressure (K_T = 1 atm, BDF2) in the coupled run on 1, 2 (2x1, 1x2) ranks:
    agreement to the solver tolerance as in fluid_parallel (Newton and GMRES to 1e-12 here,
    the same bounds), and the fluid mass conserved over the run: each fluid step may change
    it by at most the Newton stopping bound -compress_mass_rtol (1e-14) plus the round-off
    of the mass sum (~N eps = 3e-13 on 31 x 47 nodes); 40 fluid steps: 2e-11."""
    log = fluid_parallel(args, "compressible", ["-fluid_bulk_modulus", "101325", "-compress_ts_type", "bdf",
                                                "-compress_mass_rtol", "1e-14", "-compress_snes_rtol", "1e-12",
                                                "-compress_ksp_rtol", "1e-12"],
                         {"position/d": 1e-9, "pressure/range": 1e-8, "solid_fraction": 1e-12})
    drifts = [float(l.split("fluid mass drift")[1].split()[0]) for l in log.splitlines() if "fluid mass drift" in l]
    assert len(drifts) >= 4, log
    print(f"compressible: fluid mass drift over the run (monitor, every 100 steps): {', '.join(f'{d:.1e}' for d in drifts)}")
    assert max(abs(d) for d in drifts) < 2e-11, drifts
    assert "compressible Darcy" in log and "TS bdf" in log, log


def case_scenes(args):
    """Every scene in runs/ is valid: all options used, all values in range (-grit_check)."""
    top = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    scenes = sorted(glob.glob(os.path.join(top, "runs", "*.opts")) + glob.glob(os.path.join(top, "runs", "*", "*.opts")))
    assert len(scenes) >= 8, scenes
    for sc in scenes:
        p = run(args, 1, ["-options_file", sc, "-grit_check"])
        assert "the scene is valid" in p.stdout, p.stdout
    print(f"scenes: {len(scenes)} options files valid")


def case_cache(args):
    """The settled packing is cached, reused when every parameter it depends on matches,
    and settled again when one differs (or the cached file's key does not match)."""
    base = os.path.join(args.workdir, "cache")
    shutil.rmtree(base, ignore_errors=True)
    opts = [o for o in SCENE if o not in ("-init_cache", "0")]
    opts = opts[:opts.index("-init_settle_time")] + opts[opts.index("-init_settle_time") + 2:]
    common = opts + ["-init_cache_dir", f"{base}/c", "-dem_t_final", "0", "-out_every", "1"]
    p1 = run(args, 2, common + ["-out_dir", f"{base}/a"])
    assert "cached the settled packing" in p1.stdout, p1.stdout
    p2 = run(args, 1, common + ["-out_dir", f"{base}/b"])
    assert "reusing the settled packing" in p2.stdout, p2.stdout
    da, _ = load(snaps(f"{base}/a")[0])
    db, _ = load(snaps(f"{base}/b")[0])
    for k in da:
        assert np.array_equal(da[k], db[k]), f"reused packing differs in {k}"
    p3 = run(args, 1, common + ["-out_dir", f"{base}/c3", "-init_seed", "7"])
    assert "reusing" not in p3.stdout and "cached the settled packing" in p3.stdout, p3.stdout
    files = sorted(glob.glob(f"{base}/c/packing-*.h5"))
    assert len(files) == 2, files
    # a cache file whose stored key does not match its name is not trusted
    with h5py.File(files[0], "r+") as f:
        f.attrs["cache_key"] = "something else"
    p4 = run(args, 1, common + ["-out_dir", f"{base}/d"])
    p5 = run(args, 1, common + ["-out_dir", f"{base}/e", "-init_seed", "7"])
    assert ("does not match" in p4.stdout) != ("does not match" in p5.stdout), (p4.stdout, p5.stdout)
    print("cache: packing cached (2 ranks), reused bit-identically (1 rank), a new seed settles anew, a mismatching key is refused")


def case_roundtrip(args):
    base = os.path.join(args.workdir, "roundtrip")
    shutil.rmtree(base, ignore_errors=True)
    run(args, 2, SCENE + ["-out_dir", f"{base}/a"])
    src = snaps(f"{base}/a")[-1]
    run(args, 2, SCENE + ["-init_type", "file", "-init_file", src, "-dem_t_final", "0", "-out_dir", f"{base}/b"])
    da, aa = load(src)
    db, ab = load(snaps(f"{base}/b")[0])
    for k in da:
        assert np.array_equal(da[k], db[k]), f"roundtrip: {k} differs"
    assert np.array_equal(da["id"].ravel(), np.arange(len(da["id"]))), "rows must be sorted by id"
    assert ab["nranks"] == 2 and "options" in ab and "grit_version" in ab
    print(f"roundtrip: {len(da['id'])} grains, all fields identical after write -> read -> write")


def case_packing(args):
    base = os.path.join(args.workdir, "packing")
    shutil.rmtree(base, ignore_errors=True)
    opts = ["-cell_width", "0.008", "-cell_height", "0.008", "-grain_count", "2500", "-grain_impact_velocity", "0.3",
            "-init_cache", "0", "-init_flip", "0", "-dem_t_final", "0", "-out_every", "1"]
    run(args, 2, opts + ["-out_dir", base])
    d, attrs = load(snaps(base)[0])
    p, r = d["position"], d["radius"].ravel()
    dm = attrs["grain_diameter"]
    W = attrs["cell_width"]
    top = np.max(p[:, 1] + r)
    # bulk window: 3 diameters away from the walls and the free surface
    x0, x1, y0, y1 = 3 * dm, W - 3 * dm, 3 * dm, top - 3 * dm
    # area fraction by sampling the window on a fine raster (union of disks)
    nx = 1200
    ny = int(nx * (y1 - y0) / (x1 - x0))
    X, Y = np.meshgrid(np.linspace(x0, x1, nx), np.linspace(y0, y1, ny))
    cov = np.zeros(X.shape, bool)
    hx = (x1 - x0) / (nx - 1)
    for (cx, cy), a in zip(p, r):
        i0, i1 = max(int((cx - a - x0) / hx), 0), min(int((cx + a - x0) / hx) + 2, nx)
        j0, j1 = max(int((cy - a - y0) / hx), 0), min(int((cy + a - y0) / hx) + 2, ny)
        if i0 >= i1 or j0 >= j1:
            continue
        sub = (X[j0:j1, i0:i1] - cx) ** 2 + (Y[j0:j1, i0:i1] - cy) ** 2 < a * a
        cov[j0:j1, i0:i1] |= sub
    phi = cov.mean()
    # derived range: random close packing of frictionless polydisperse disks (0.84)
    # down to random loose packing of disks (~0.80); at most the hexagonal 0.9069
    lo, hi = 0.80, 0.9069
    print(f"packing: bulk 2-D solid fraction {phi:.4f} (range [{lo}, {hi}])")
    assert lo <= phi <= hi, f"packing fraction {phi} outside [{lo}, {hi}]"


def case_badoptions(args):
    base = os.path.join(args.workdir, "badoptions")
    shutil.rmtree(base, ignore_errors=True)
    os.makedirs(base)
    # an earlier run's output must stay untouched
    out = os.path.join(base, "out")
    os.makedirs(out)
    sentinel = os.path.join(out, "snap_00000.h5")
    with open(sentinel, "wb") as f:
        f.write(b"earlier output\n")
    before = {p: hashlib.sha256(open(p, "rb").read()).hexdigest() for p in glob.glob(out + "/*")}
    scene = os.path.join(base, "typo.opts")
    with open(scene, "w") as f:
        f.write("-grain_count 100\n-grain_diamter 1e-4\n-options_left\n")
    cases = [
        (["-grain_diameter", "-1"], "-grain_diameter"),
        (["-grain_max_overlap", "1"], "-grain_max_overlap"),
        (["-grain_restitution", "1.5"], "-grain_restitution"),
        (["-options_file", scene], "grain_diamter"),
        (["-init_tracer_fraction", "2"], "-init_tracer_fraction"),
    ]
    for extra, name in cases:
        for n in (1, 2):
            p = run(args, n, ["-out_dir", out, "-out_every", "1", "-init_cache", "0"] + extra, expect_ok=False)
            assert p.returncode != 0, f"{extra} must fail"
            assert name in p.stdout, f"{extra}: message does not name {name}:\n{p.stdout}"
            after = {q: hashlib.sha256(open(q, "rb").read()).hexdigest() for q in glob.glob(out + "/*")}
            assert after == before, f"{extra}: output directory changed: {sorted(after)}"
        print(f"badoptions: {' '.join(extra)} -> exit {p.returncode}, names {name}, output untouched")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("case", choices=["parallel", "migration", "roundtrip", "packing", "badoptions", "fluid_parallel", "compressible", "scenes", "cache"])
    ap.add_argument("--grit", required=True)
    ap.add_argument("--mpiexec", default="mpiexec")
    ap.add_argument("--workdir", default="test-work")
    args = ap.parse_args()
    os.makedirs(args.workdir, exist_ok=True)
    globals()["case_" + args.case](args)
    print("PASSED")


if __name__ == "__main__":
    sys.exit(main())
