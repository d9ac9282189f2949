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
  pack       -init_pack relax against settle on the same cell: settled (KE, unbalanced force,
             overlaps), packing fraction, its profile and the height within one grain row,
             bit-identical on 1 and 2 ranks
  fluid_parallel / compressible  Darcy coupling (Poisson / TS) on 1 and 2 ranks
  badoptions bad input fails with a message naming the option, exit != 0,
             and leaves an existing output directory untouched
"""
import argparse
import glob
import hashlib
import os
import re
import shutil
import subprocess
import sys

import h5py
import numpy as np

TOP = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ENV = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
           OMPI_MCA_rmaps_base_oversubscribe="1")


def run(args, n, opts, expect_ok=True, timeout=600):
    cmd = ([args.mpiexec, "--oversubscribe", "-n", str(n)] if n > 1 else []) + [args.grit] + opts
    p = subprocess.run(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, timeout=timeout)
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


# the small cell every case starts from: 1500 grains settled for 20 ms
BASE = ["-cell_width", "0.005", "-cell_height", "0.008", "-grain_count", "1500", "-grain_impact_velocity", "0.3",
        "-init_settle_time", "0.02"]
SCENE = BASE + ["-init_cache", "0", "-dem_t_final", "0.01", "-out_every", "2000"]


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
           "-dem_t_final", "1", "-out_every", "200",
           "-guard_max_overlap", "1"]  # a deliberately soft gas: overlaps reach 0.64 d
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
    log = fluid_parallel(args, "compressible", ["-fluid_bulk_modulus", "101325", "-compress_ts_type", "bdf2",
                                                "-compress_mass_rtol", "1e-14", "-compress_snes_rtol", "1e-12",
                                                "-compress_ksp_rtol", "1e-12"],
                         {"position/d": 1e-9, "pressure/range": 1e-8, "solid_fraction": 1e-12})
    drifts = [float(l.split("fluid mass drift")[1].split()[0]) for l in log.splitlines() if "fluid mass drift" in l]
    assert len(drifts) >= 4, log
    print(f"compressible: fluid mass drift over the run (monitor, every 100 steps): {', '.join(f'{d:.1e}' for d in drifts)}")
    assert max(abs(d) for d in drifts) < 2e-11, drifts
    assert "compressible Darcy" in log and "TS bdf2" in log, log


def case_scenes(args):
    """Every scene in runs/ is valid: all options used, all values in range (-grit_check)."""
    top = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    scenes = sorted(glob.glob(os.path.join(top, "runs", "*.opts")) + glob.glob(os.path.join(top, "runs", "*", "*.opts")))
    assert len(scenes) >= 8, scenes
    for sc in scenes:
        p = run(args, 1, ["-options_file", sc, "-grit_check"])
        assert "the scene is valid" in p.stdout, p.stdout
    print(f"scenes: {len(scenes)} options files valid")
    # an override placed before -options_file is the file's value, and said so; after it, it wins quietly
    small = os.path.join(top, "runs", "small.opts")
    p = run(args, 1, ["-cell_width", "0.004", "-options_file", small, "-grit_check"])
    assert "-cell_width 0.004 comes before -options_file" in p.stdout and "sets -cell_width 0.01" in p.stdout and "W 0.01 m" in p.stdout, p.stdout[-2000:]
    q = run(args, 1, ["-options_file", small, "-cell_width", "0.012", "-grit_check"])
    assert "comes before -options_file" not in q.stdout and "W 0.012 m" in q.stdout, q.stdout[-2000:]
    print("scenes: an option before -options_file that the file also sets is warned about, naming both values")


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


SETTLED = re.compile(r"grit: settled \d+ grains \((\w+)\) in \S+ s of simulated time \((\d+) steps, \S+ s wall\), kinetic energy \S+ J "
                     r"\(threshold \S+ J, ratio (\S+)\), unbalanced force / weight (\S+), overlap max (\S+) % d, mean (\S+) % d")


def case_pack(args):
    """-init_pack relax makes the packing settle makes, settled to the same criteria, in fewer steps.

    One 5 mm x 8 mm cell, 1500 grains, both methods on 2 ranks, relax also on 1 rank. Asserted:
    * settled: kinetic energy below the threshold at the end (both), relax's check phase with
      the settle dynamics stays below it; relax's unbalanced force below -init_pack_force
      and below settle's; largest overlap within the target -grain_max_overlap (1 % of d);
    * the same packing: the heights within one grain row (sqrt(3)/2 d), hence the bulk packing
      fractions within phi sqrt(3) d / (2 H) (the fraction that moves the height by a row), each
      of 3 slabs of the profile within twice that (a third of the grains: sqrt(3) x the noise);
      the mean overlap (set by the weight the contacts carry) within 25 %;
    * relax on 1 rank bit-identical to 2 ranks; relax takes fewer steps than settle;
    * cached: a second relax run reuses the packing (identical grains), settle gets its own file."""
    sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "runs", "bench", "pack"))
    from packstats import stats
    base = os.path.join(args.workdir, "pack")
    shutil.rmtree(base, ignore_errors=True)
    cell = BASE[:BASE.index("-init_settle_time")] + ["-init_cache", "0", "-init_flip", "0", "-dem_t_final", "0", "-out_every", "1", "-init_settle_time", "0.1"]
    res = {}
    for name, n, extra in (("settle", 2, ["-init_pack", "settle"]), ("relax", 2, ["-init_pack", "relax"]), ("relax1", 1, ["-init_pack", "relax"])):
        p = run(args, n, cell + extra + ["-out_dir", f"{base}/{name}"])
        m = SETTLED.search(p.stdout)
        assert m, p.stdout[-2000:]
        res[name] = dict(zip(("method", "steps", "ke", "fr", "ovmax", "ovmean"), m.groups()), stats=stats(snaps(f"{base}/{name}")[0], bins=3), out=p.stdout)
    s, r = res["settle"], res["relax"]
    d = float(h5py.File(snaps(f"{base}/relax")[0], "r").attrs["grain_diameter"])
    for x in (s, r):
        st = x["stats"]
        print(f"pack: {x['method']:6s} {int(x['steps']):6d} steps, KE/threshold {float(x['ke']):.3g}, unbalanced force/weight {float(x['fr']):.3g}, overlap max {st['overlap_max_pct_d']:.3f} % d, "
              f"mean {st['overlap_mean_pct_d']:.4f} % d, phi {st['phi_bulk']:.4f}, profile {' '.join(f'{v:.3f}' for v in st['phi_profile'])}, height {1e3 * st['height_m']:.3f} mm")
    for x in (s, r):
        assert float(x["ke"]) < 1, f"{x['method']}: kinetic energy / threshold {x['ke']} at the end"
        assert x["stats"]["overlap_max_pct_d"] <= 1.0, f"{x['method']}: largest overlap {x['stats']['overlap_max_pct_d']} % d above the 1 % target"
    chk = re.search(r"check with the settle dynamics\): \d+ steps, largest kinetic energy / threshold (\S+)", r["out"])
    assert chk and float(chk.group(1)) < 1, r["out"][-2000:]
    assert float(r["fr"]) < 0.1 and float(r["fr"]) < float(s["fr"]), (r["fr"], s["fr"])
    row = np.sqrt(3) / 2 * d
    dh = abs(r["stats"]["height_m"] - s["stats"]["height_m"])
    tol = s["stats"]["phi_bulk"] * row / s["stats"]["height_m"]
    dphi = abs(r["stats"]["phi_bulk"] - s["stats"]["phi_bulk"])
    print(f"pack: height difference {1e6 * dh:.1f} um (one row {1e6 * row:.1f} um), packing fraction difference {dphi:.4f} (tolerance {tol:.4f}), "
          f"profile differences {' '.join(f'{abs(a - b):.4f}' for a, b in zip(r['stats']['phi_profile'], s['stats']['phi_profile']))} (tolerance {2 * tol:.4f})")
    assert dh <= row, f"heights differ by {dh} m, more than a row {row} m"
    assert dphi <= tol, f"bulk packing fractions differ by {dphi}, more than {tol}"
    for a, b in zip(r["stats"]["phi_profile"], s["stats"]["phi_profile"]):
        assert abs(a - b) <= 2 * tol, (r["stats"]["phi_profile"], s["stats"]["phi_profile"])
    q = r["stats"]["overlap_mean_pct_d"] / s["stats"]["overlap_mean_pct_d"]
    assert abs(q - 1) <= 0.25, f"mean overlaps differ: ratio {q}"
    assert int(r["steps"]) < int(s["steps"]), (r["steps"], s["steps"])
    da, _ = load(snaps(f"{base}/relax")[0])
    db, _ = load(snaps(f"{base}/relax1")[0])
    for k in da:
        assert np.array_equal(da[k], db[k]), f"relax on 1 rank differs from 2 ranks in {k}"
    # cached as settle's: keyed by the method, reused, the same grains as made
    i = cell.index("-init_cache")
    cache = cell[:i] + cell[i + 2:] + ["-init_cache", "1", "-init_cache_dir", f"{base}/cache"]
    p1 = run(args, 1, cache + ["-init_pack", "relax", "-out_dir", f"{base}/c1"])
    p2 = run(args, 1, cache + ["-init_pack", "relax", "-out_dir", f"{base}/c2"])
    p3 = run(args, 1, cache + ["-init_pack", "settle", "-init_settle_time", "0.001", "-out_dir", f"{base}/c3"])
    assert "cached the settled packing" in p1.stdout and "reusing the settled packing" in p2.stdout, (p1.stdout[-1500:], p2.stdout[-1500:])
    assert "reusing" not in p3.stdout and len(glob.glob(f"{base}/cache/packing-*.h5")) == 2, p3.stdout[-1500:]
    dc, _ = load(snaps(f"{base}/c2")[0])
    for k in da:
        assert np.array_equal(da[k], dc[k]), f"the reused relax packing differs in {k}"
    print(f"pack: relax {int(r['steps'])} steps against settle {int(s['steps'])}; relax bit-identical on 1 and 2 ranks; cached under its own key and reused")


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
        (["-checkpoint_keep", "0"], "-checkpoint_keep"),
        (["-guard_max_overlap", "2"], "-guard_max_overlap"),
        (["-grit_timing_warmup", "-1"], "-grit_timing_warmup"),
        (["-grain_pack_height", "1"], "-grain_pack_height"),
    ]
    for extra, name in cases:
        for n in (1, 2):
            p = run(args, n, ["-out_dir", out, "-out_every", "1", "-init_cache", "0"] + extra, expect_ok=False)
            assert p.returncode != 0, f"{extra} must fail"
            assert name in p.stdout, f"{extra}: message does not name {name}:\n{p.stdout}"
            after = {q: hashlib.sha256(open(q, "rb").read()).hexdigest() for q in glob.glob(out + "/*")}
            assert after == before, f"{extra}: output directory changed: {sorted(after)}"
        print(f"badoptions: {' '.join(extra)} -> exit {p.returncode}, names {name}, output untouched")


# ---------------------------------------------------------------- reliability (docs/reliability.md)
# A water/glycerol-like coupled scene that exercises every piece of state: fluid
# (pressure, node fields, solve interval), plate friction (friction cap), added mass
# (inverse inertial mass), PC reuse (solver history).
REL = BASE + ["-fluid_model", "darcy", "-fluid_viscosity", "2.26e-3",
       "-fluid_density", "1065", "-grain_density", "2500", "-fluid_added_mass", "-fluid_plate_drag", "-plate_friction", "0.3",
       "-fluid_solve_every", "10", "-pressure_reuse_pc", "5", "-pressure_ksp_rtol", "1e-10", "-dem_t_final", "1"]


def rel_opts(base, steps=600):
    return REL + ["-init_cache_dir", os.path.join(base, "cache"), "-dem_max_steps", str(steps), "-out_every", "100"]


def snap_diff(fa, fb):
    """largest differences of two snapshots: position / d, velocity (m/s), pressure / range, solid fraction"""
    with h5py.File(fa, "r") as A, h5py.File(fb, "r") as B:
        assert A.attrs["step"] == B.attrs["step"], (fa, fb)
        dm = A.attrs["grain_diameter"]
        out = {"position/d": float(np.max(np.abs(A["grains/position"][()] - B["grains/position"][()]))) / dm,
               "velocity": float(np.max(np.abs(A["grains/velocity"][()] - B["grains/velocity"][()])))}
        if "fields" in A:
            Pa, Pb = A["fields/pressure"][()], B["fields/pressure"][()]
            out["pressure/range"] = float(np.max(np.abs(Pa - Pb))) / (float(np.ptp(Pa)) or 1.0)
            out["solid_fraction"] = float(np.max(np.abs(A["fields/solid_fraction"][()] - B["fields/solid_fraction"][()])))
        return out


def checksum_record(f):
    """the checksum record of a checkpoint as src/io/seal.c makes it: "name crc32 bytes" per root
    attribute, then per dataset and group in HDF5's name order (a dataset's bytes, then its
    attributes), each in the type it is stored in"""
    import zlib
    lines = []

    def attrs(obj, path):
        for name in sorted(obj.attrs.keys(), key=lambda n: n.encode()):
            if path == "/" and name in ("checksums", "checkpoint_complete"):
                continue
            aid = obj.attrs.get_id(name)
            t = aid.get_type()
            dt = np.dtype(f"S{t.get_size()}") if t.get_class() == h5py.h5t.STRING else aid.dtype
            buf = np.zeros(aid.shape, dtype=dt)
            aid.read(buf)
            b = buf.tobytes()
            lines.append(f"{path}@{name} {zlib.crc32(b):08x} {len(b)}")

    def visit(name, obj):
        path = "/" + name
        if isinstance(obj, h5py.Dataset):
            b = np.ascontiguousarray(obj[()]).tobytes()
            lines.append(f"{path} {zlib.crc32(b):08x} {len(b)}")
        attrs(obj, path)

    attrs(f, "/")
    names = []
    f.visit(names.append)
    for n in sorted(names, key=lambda n: n.encode()):
        visit(n, f[n])
    return "".join(line + "\n" for line in lines)


def reseal(path):
    """recompute the checksums of an edited checkpoint (a tool that writes checkpoints would)"""
    with h5py.File(path, "r+") as f:
        rec = checksum_record(f)
        old = f.attrs["checksums"]
        assert isinstance(old, (bytes, np.bytes_)), type(old)
        del f.attrs["checksums"]
        f.attrs.create("checksums", np.bytes_(rec.encode() + b"\0"), dtype=f"S{len(rec) + 1}")


def after(d, step):
    return [s for s in snaps(d) if h5py.File(s, "r").attrs["step"] > step]


def restart_diff(full, restarted, step):
    """largest differences between the snapshots after `step` of the uninterrupted run and
    those of the run restarted there (4 each)"""
    later_ref, later = after(full, step), snaps(restarted)
    assert len(later) == len(later_ref) == 4, (later, later_ref)
    worst = {}
    for fa, fb in zip(later_ref, later):
        for k, v in snap_diff(fa, fb).items():
            worst[k] = max(worst.get(k, 0), v)
    return worst


def case_restart(args):
    """Restart from a checkpoint. Same rank count (1 and 2): every later snapshot
    bit-identical to the uninterrupted run (tolerance 0: each module saves its whole state -
    the grains with their positions at the last list rebuild, from which the restart
    rebuilds the same lists; the pressure with the coefficient of its last preconditioner
    build, from which the restart rebuilds the same preconditioner), and the run with
    checkpoints bit-identical to one without (a checkpoint changes nothing). Other rank count (2 -> 1, 1 -> 2): the tolerance of fluid_parallel,
    whose derivation holds here (rtol 1e-10; 350 steps after the restart, fewer than
    its 400): position 1e-9 d, pressure 1e-8 of its range, solid fraction 1e-12.
    Incompatible checkpoints are refused naming what differs."""
    base = os.path.join(args.workdir, "restart")
    shutil.rmtree(base, ignore_errors=True)
    ck = ["-checkpoint_every", "250", "-checkpoint_keep", "3"]
    for n in (1, 2):
        run(args, n, rel_opts(base) + ck + ["-out_dir", f"{base}/full{n}"])
    run(args, 2, rel_opts(base) + ["-out_dir", f"{base}/nockpt2"])
    for fa, fb in zip(snaps(f"{base}/full2"), snaps(f"{base}/nockpt2")):
        d = snap_diff(fa, fb)
        assert all(v == 0 for v in d.values()), f"checkpoints changed the run: {fa} {d}"
    print(f"restart: a run with checkpoints every 250 steps equals one without, bit for bit ({len(snaps(f'{base}/nockpt2'))} snapshots)")
    for n in (1, 2):
        src = f"{base}/full{n}/checkpoints/ckpt_000000250.h5"
        for m in (1, 2):
            d = f"{base}/from{n}on{m}"
            p = run(args, m, rel_opts(base) + ck + ["-out_dir", d, "-grit_restart", src])
            assert f"written on {n} ranks, now {m}" in p.stdout, p.stdout
            worst = restart_diff(f"{base}/full{n}", d, 250)
            print(f"restart: checkpoint of {n} rank(s) continued on {m}: max differences " + ", ".join(f"{k} {v:.2e}" for k, v in worst.items()))
            if n == m:
                assert all(v == 0 for v in worst.values()), f"restart on the same rank count must be bit-identical: {worst}"
            else:
                assert worst["position/d"] < 1e-9 and worst["pressure/range"] < 1e-8 and worst["solid_fraction"] < 1e-12, worst
            # the XDMF index lists the snapshots of before and after the restart
            with open(f"{d}/snapshots.xmf") as f:
                assert f.read().count("<Grid Name=\"grains_") == 7
    # the checkpoint written after the restart equals the uninterrupted run's (all datasets)
    with h5py.File(f"{base}/full2/checkpoints/ckpt_000000500.h5") as A, h5py.File(f"{base}/from2on2/checkpoints/ckpt_000000500.h5") as B:
        for grp in ("grains", "fluid"):
            for k in A[grp]:
                assert np.array_equal(A[grp][k][()], B[grp][k][()]), f"checkpoint 500: {grp}/{k} differs"
    # refusals, each naming what differs
    src = f"{base}/full2/checkpoints/ckpt_000000500.h5"
    bad = [(["-grain_count", "1400"], "-grain_count"), (["-fluid_viscosity", "1e-3"], "-fluid_viscosity"),
           (["-fluid_model", "none"], "-fluid_model"), (["-cell_width", "0.006"], "-cell_width"),
           (["-plate_friction", "0"], "-plate_friction")]
    for extra, name in bad:
        p = run(args, 1, rel_opts(base) + extra + ["-out_dir", f"{base}/bad", "-grit_restart", src], expect_ok=False)
        assert p.returncode != 0 and "does not belong to this scene" in p.stdout and name in p.stdout, p.stdout[-3000:]
        print(f"restart: {' '.join(extra)} refused, naming {name}")
    p = run(args, 1, rel_opts(base) + ["-out_dir", f"{base}/bad", "-grit_restart", snaps(f"{base}/full2")[0]], expect_ok=False)
    assert p.returncode != 0 and "is not a grit checkpoint" in p.stdout, p.stdout[-2000:]
    with h5py.File(f"{base}/bad-version.h5", "w") as f:
        pass
    shutil.copy(src, f"{base}/bad-version.h5")
    with h5py.File(f"{base}/bad-version.h5", "r+") as f:
        f.attrs["grit_version"] = np.bytes_("0.0.9")
    reseal(f"{base}/bad-version.h5")  # as that grit version would have written it
    p = run(args, 1, rel_opts(base) + ["-out_dir", f"{base}/bad", "-grit_restart", f"{base}/bad-version.h5"], expect_ok=False)
    assert p.returncode != 0 and "grit version" in p.stdout, p.stdout[-2000:]
    print("restart: a snapshot and a checkpoint of another grit version are refused")
    # the implicit coupling (mu = 1 Pa s: every solve implicit) with the sub-grid drag (its per-grain
    # factors and means the next half kick reads are in the checkpoint), the preconditioner of the coupled
    # operator reused over 10 solves and the checkpoint between two builds: the restart rebuilds it
    # from the saved coefficient and coupling, bit for bit
    imp = ["-fluid_viscosity", "1", "-pressure_reuse_pc", "10", "-checkpoint_every", "105", "-checkpoint_keep", "10", "-fluid_subgrid_drag", "on"]
    run(args, 2, rel_opts(base, 500) + imp + ["-out_dir", f"{base}/imp"])
    p = run(args, 2, rel_opts(base, 500) + imp + ["-out_dir", f"{base}/imp_r", "-grit_restart", f"{base}/imp/checkpoints/ckpt_000000105.h5"])
    with h5py.File(f"{base}/imp/checkpoints/ckpt_000000105.h5") as f:
        assert f["fluid"].attrs["pressure_pc_coupled"] == 1 and f["fluid"].attrs["implicit"] == 1, dict(f["fluid"].attrs)
        assert f["grains"].attrs["subgrid"] == 1 and "subgrid_mean_vx" in f["grains"], "the sub-grid drag's per-grain state is saved"
    worst = restart_diff(f"{base}/imp", f"{base}/imp_r", 105)
    assert all(v == 0 for v in worst.values()), f"implicit coupling: restart must be bit-identical: {worst}"
    print(f"restart: implicit coupling with the sub-grid drag (mu = 1 Pa s, coupled preconditioner reused over 10 solves), checkpoint at step 105 continued bit for bit")
    # the fluid forces held between solves (-fluid_hold_forces): a checkpoint between two solves
    # (step 105 of an interval of 5 or 10) saves the held forces, and the restart adds them
    hold = ["-fluid_hold_forces", "-checkpoint_every", "105", "-checkpoint_keep", "10"]
    run(args, 2, rel_opts(base, 500) + hold + ["-out_dir", f"{base}/hold"])
    run(args, 2, rel_opts(base, 500) + hold + ["-out_dir", f"{base}/hold_r", "-grit_restart", f"{base}/hold/checkpoints/ckpt_000000105.h5"])
    with h5py.File(f"{base}/hold/checkpoints/ckpt_000000105.h5") as f:
        assert f["grains"].attrs["held_fluid_forces"] == 1 and "held_fluid_force_x" in f["grains"], "the held fluid forces are saved"
    worst = restart_diff(f"{base}/hold", f"{base}/hold_r", 105)
    assert all(v == 0 for v in worst.values()), f"held fluid forces: restart must be bit-identical: {worst}"
    print("restart: fluid forces held between solves, checkpoint at step 105 (between two solves) continued bit for bit")


def case_restart_compressible(args):
    """Restart with the compressible pressure (K_T = 1 atm, grit's BDF2): a checkpoint saves the
    time stepper's history, the preconditioner lag count and the Jacobian rows the preconditioner
    in use was built from, so a run with checkpoints (every 250 steps, or by the wall clock)
    equals one without, and a restart on the same rank count the uninterrupted run, bit for bit.
    PETSc's own BDF (history private) is refused for checkpoints, naming -compress_ts_type; a
    compressible checkpoint is refused by an incompressible scene, naming -fluid_bulk_modulus."""
    base = os.path.join(args.workdir, "restart_compressible")
    shutil.rmtree(base, ignore_errors=True)
    ck = ["-checkpoint_every", "250", "-checkpoint_keep", "3"]
    comp = ["-fluid_bulk_modulus", "101325"]
    run(args, 2, rel_opts(base) + comp + ["-out_dir", f"{base}/nockpt2"])
    run(args, 1, rel_opts(base) + comp + ck + ["-out_dir", f"{base}/full1"])
    # on 2 ranks both kinds of checkpoint: every 250 steps and by the wall clock (checked every 50 steps)
    p = run(args, 2, rel_opts(base) + comp + ["-checkpoint_every", "250", "-checkpoint_keep", "20", "-checkpoint_minutes", "1e-4", "-checkpoint_check_every", "50",
                                              "-out_dir", f"{base}/full2"])
    nwall = p.stdout.count("(wall clock)")
    assert nwall >= 5 and p.stdout.count("(every)") == 2, p.stdout[-2000:]
    for fa, fb in zip(snaps(f"{base}/nockpt2"), snaps(f"{base}/full2")):
        d = snap_diff(fa, fb)
        assert all(v == 0 for v in d.values()), f"checkpoints changed the compressible run: {fb} {d}"
    print(f"restart (compressible): a run with -checkpoint_every 250 and -checkpoint_minutes ({nwall} wall-clock checkpoints) equals one without, bit for bit ({len(snaps(f'{base}/full2'))} snapshots)")
    for n in (1, 2):
        d = f"{base}/from{n}"
        run(args, n, rel_opts(base) + comp + ck + ["-out_dir", d, "-grit_restart", f"{base}/full{n}/checkpoints/ckpt_000000250.h5"])
        worst = restart_diff(f"{base}/full{n}", d, 250)
        print(f"restart (compressible): {n} rank(s): max differences " + ", ".join(f"{k} {v:.2e}" for k, v in worst.items()))
        assert all(v == 0 for v in worst.values()), f"compressible restart on the same rank count must be bit-identical: {worst}"
        with h5py.File(f"{base}/full{n}/checkpoints/ckpt_000000500.h5") as A, h5py.File(f"{d}/checkpoints/ckpt_000000500.h5") as B:
            for k in A["fluid"]:
                assert np.array_equal(A["fluid"][k][()], B["fluid"][k][()]), f"checkpoint 500: fluid/{k} differs"
            for k in ("compress_state", "compress_history_0", "compress_history_1", "compress_pc_rows_first", "compress_pc_rows_last"):
                assert k in A["fluid"], (k, list(A["fluid"]))
    p = run(args, 1, rel_opts(base) + comp + ck + ["-compress_ts_type", "bdf", "-out_dir", f"{base}/petscbdf"], expect_ok=False)
    assert p.returncode != 0 and "-compress_ts_type bdf" in p.stdout and "-checkpoint_every" in p.stdout, p.stdout[-3000:]
    assert not os.path.exists(f"{base}/petscbdf/snap_00000.h5"), "refused before compute"
    print("restart (compressible): PETSc's bdf with checkpoints refused, naming -compress_ts_type")
    p = run(args, 1, rel_opts(base) + ["-out_dir", f"{base}/bad", "-grit_restart", f"{base}/full1/checkpoints/ckpt_000000500.h5"], expect_ok=False)
    assert p.returncode != 0 and "-fluid_bulk_modulus" in p.stdout, p.stdout[-3000:]
    print("restart (compressible): refused by the incompressible scene, naming -fluid_bulk_modulus")


def children(pid):
    """pids whose parent is pid (the ranks under mpiexec)"""
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as f:
                    if int(f.read().rsplit(")", 1)[1].split()[1]) == pid:
                        out.append(int(d))
            except (OSError, IndexError, ValueError):
                pass
    return out


def start(args, n, opts):
    cmd = ([args.mpiexec, "-n", str(n)] if n > 1 else []) + [args.grit] + opts
    return subprocess.Popen(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def wait_for(p, text, timeout=300):
    """read p's output until a line contains text; returns the output so far"""
    import time
    seen, t0 = [], time.time()
    for line in p.stdout:
        seen.append(line)
        if text in line:
            return "".join(seen)
        assert time.time() - t0 < timeout, "timeout waiting for " + text
    raise SystemExit("FAILED: the run ended before printing " + repr(text) + ":\n" + "".join(seen)[-3000:])


def case_crash(args):
    """SIGKILL while a checkpoint is being written (the hidden -checkpoint_test_sleep makes
    the write stop with its temporary file open): the previous checkpoint stays intact, the
    partial one is never under a checkpoint name, and a restart from the directory picks
    the previous one and reproduces the uninterrupted run bit for bit."""
    import signal
    base = os.path.join(args.workdir, "crash")
    shutil.rmtree(base, ignore_errors=True)
    ck = ["-checkpoint_every", "200"]
    run(args, 2, rel_opts(base) + ck + ["-out_dir", f"{base}/full"])
    p = start(args, 2, rel_opts(base) + ck + ["-out_dir", f"{base}/killed", "-checkpoint_test_sleep", "120", "-checkpoint_test_sleep_at", "2"])
    wait_for(p, "sleeping")
    ranks = children(p.pid)
    assert len(ranks) == 2, ranks
    for r in ranks:
        os.kill(r, signal.SIGKILL)
    p.wait(timeout=60)
    cdir = f"{base}/killed/checkpoints"
    names = sorted(os.listdir(cdir))
    print(f"crash: after SIGKILL of both ranks: {names}")
    # the lock file stays (unlocked: the kernel released the lock with the process)
    assert names == [".grit-lock", "ckpt_000000200.h5", "ckpt_000000400.h5.tmp"], names
    with h5py.File(f"{cdir}/ckpt_000000200.h5", "r") as f:
        assert f.attrs["checkpoint_complete"] == 1 and f["grains/x"].shape == (1500,)
    q = run(args, 2, rel_opts(base) + ck + ["-out_dir", f"{base}/killed", "-grit_restart", cdir])
    assert "ckpt_000000200.h5 at step 200" in q.stdout, q.stdout
    for fa, fb in zip(after(f"{base}/full", 200), after(f"{base}/killed", 200)):
        d = snap_diff(fa, fb)
        assert all(v == 0 for v in d.values()), (fa, d)
    print("crash: the previous checkpoint restarted and reproduced the uninterrupted run bit for bit")


def case_signals(args):
    """SIGTERM to one rank of a 2-rank run and SIGINT to a 1-rank run: the flag is read
    collectively, a checkpoint is written, the run stops with exit status 128 + signal,
    and the checkpoint restarts to the end of the run with every grain present once."""
    import re
    import signal
    base = os.path.join(args.workdir, "signals")
    shutil.rmtree(base, ignore_errors=True)
    for n, sig, name in ((2, signal.SIGTERM, "SIGTERM"), (1, signal.SIGINT, "SIGINT")):
        d = f"{base}/{name}"
        opts = rel_opts(base, 1000) + ["-out_dir", d, "-grit_monitor", "-grit_monitor_every", "100"]
        p = start(args, n, opts)
        wait_for(p, "Time step")  # set-up done (settling prints monitor lines too)
        wait_for(p, "grit: step      200")
        target = children(p.pid)[-1] if n > 1 else p.pid
        os.kill(target, sig)
        out = p.communicate(timeout=300)[0]
        print(f"signals: {name} -> exit {p.returncode}: " + " | ".join(l for l in out.splitlines() if "caught" in l or "stopped" in l))
        assert p.returncode == 128 + sig, (p.returncode, out[-3000:])
        assert f"caught {name}" in out and "continue with -grit_restart" in out, out[-3000:]
        assert int(re.search(f"caught {name} at step (\\d+)", out).group(1)) >= 200, out[-3000:]
        q = run(args, n, opts + ["-grit_restart", f"{d}/checkpoints"])
        assert "grit: done: 1000 steps" in q.stdout, q.stdout[-2000:]
        last, _ = load(snaps(d)[-1])
        assert np.array_equal(np.sort(last["id"].ravel()), np.arange(1500)), "grains lost or duplicated"


def guard_run(args, base, n, extra):
    """a run expected to stop; stdout (grit's messages) apart from stderr (PETSc's traceback)"""
    shutil.rmtree(f"{base}/out", ignore_errors=True)
    cmd = ([args.mpiexec, "-n", str(n)] if n > 1 else []) + [args.grit] + rel_opts(base, 400) + ["-out_dir", f"{base}/out"] + extra
    return subprocess.run(cmd, env=ENV, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, timeout=600)


def case_guards(args):
    """Each guard cause stops the run with exit != 0, a message naming the cause, the
    step, the time and the grain or node, and a readable diagnostic snapshot diag_<step>.h5."""
    import re
    base = os.path.join(args.workdir, "guards")
    shutil.rmtree(base, ignore_errors=True)
    cases = [
        (2, ["-guard_test_inject", "nan_position", "-guard_test_step", "150", "-guard_test_id", "7"], "NaN or Inf in a grain", "grain 7:", 149),
        (1, ["-guard_test_inject", "nan_velocity", "-guard_test_step", "120", "-guard_test_id", "11"], "NaN or Inf in a grain", "grain 11:", 120),
        (2, ["-guard_test_inject", "outside", "-guard_test_step", "90", "-guard_test_id", "1200"], "grain outside the cell", "grain 1200:", 90),
        (2, ["-guard_test_inject", "drop_grain", "-guard_test_step", "60"], "grain count changed", "is lost", 59),
        (2, ["-guard_test_inject", "nan_field", "-guard_test_step", "70"], "NaN or Inf in a fluid field", "field 'pressure' at node", 70),
        (2, ["-guard_max_overlap", "0.0003"], "overlap beyond -guard_max_overlap", "overlap by", None),
        (2, ["-pressure_ksp_max_it", "2", "-pressure_ksp_rtol", "1e-12"], "solver diverged", "Pressure solve did not converge", None),
        (2, ["-fluid_bulk_modulus", "101325", "-compress_snes_max_it", "1", "-compress_snes_rtol", "1e-14", "-compress_mass_rtol", "1e-16"],
         "solver diverged", "Compressible pressure step", None),
    ]
    for n, extra, cause, who, step in cases:
        p = guard_run(args, base, n, extra)
        line = next((l for l in p.stdout.splitlines() if l.startswith("grit: GUARD:")), None)
        assert p.returncode != 0 and line, (extra, p.returncode, p.stdout[-3000:], p.stderr[-3000:])
        assert "Run stopped by a guard" in p.stderr, p.stderr[-3000:]
        m = re.search(r"at step (\d+), t = (\S+) s", line)
        assert cause in line and who in line and m, (cause, who, line)
        if step is not None:
            assert int(m.group(1)) == step, (step, line)
        diag = f"{base}/out/diag_{int(m.group(1)):05d}.h5"
        assert f"diagnostic snapshot {diag}" in line, line
        with h5py.File(diag, "r") as f:
            assert f.attrs["step"] == int(m.group(1)) and f["grains/position"].shape[0] == 1500
        print(f"guards: {' '.join(extra)} ({n} ranks) -> exit {p.returncode}: {line[:230]}")


def mount_tmpfs(d, opts):
    """a small tmpfs at d (root only); False if it cannot be mounted"""
    os.makedirs(d, exist_ok=True)
    if os.geteuid() != 0:
        return False
    return subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", d], stdout=subprocess.PIPE, stderr=subprocess.STDOUT).returncode == 0


def case_diskfull(args):
    """An unwritable output directory and a disk too small for one snapshot are refused
    before any compute (no settling); a disk that fills during the run stops it at the
    failed write with a message naming the file, and the earlier snapshots and
    snapshots.xmf stay intact (bit-identical to a run with room). Small tmpfs file
    systems when root can mount them, otherwise chmod and an injected write failure."""
    base = os.path.join(args.workdir, "diskfull")
    for d in ("ro", "tiny", "small"):
        subprocess.run(["umount", os.path.join(base, d)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    shutil.rmtree(base, ignore_errors=True)
    os.makedirs(base)
    opts = rel_opts(base, 400)
    run(args, 2, opts + ["-out_dir", f"{base}/ref"])  # also settles the cached packing
    mounted = []
    try:
        # read-only
        ro = f"{base}/ro"
        if mount_tmpfs(ro, "ro,size=1m"):
            mounted.append(ro)
        else:
            os.chmod(ro, 0o555)
        for n in (1, 2):
            p = run(args, n, opts + ["-out_dir", f"{ro}/out", "-init_cache", "0"], expect_ok=False)
            assert p.returncode != 0 and "is not writable" in p.stdout and "settled" not in p.stdout, p.stdout[-2000:]
        print(f"diskfull: read-only output directory ({'tmpfs ro' if mounted else 'chmod 555'}) refused before settling")
        # too small for one snapshot
        tiny = f"{base}/tiny"
        if mount_tmpfs(tiny, "size=64k"):
            mounted.append(tiny)
            p = run(args, 2, opts + ["-out_dir", tiny, "-init_cache", "0"], expect_ok=False)
            assert p.returncode != 0 and "less than one snapshot" in p.stdout and "settled" not in p.stdout, p.stdout[-2000:]
            print("diskfull: 64 kB file system refused before settling: " + next(l for l in p.stdout.splitlines() if "less than one" in l)[:200])
        # fills during the run: room for two snapshots (about 145 kB each)
        small = f"{base}/small"
        if mount_tmpfs(small, "size=400k"):
            mounted.append(small)
            extra, how = [], "tmpfs of 400 kB"
        else:
            extra, how = ["-out_test_fail_at", "2"], "injected failure"
        p = run(args, 2, opts + ["-out_dir", small] + extra, expect_ok=False)
        assert p.returncode != 0 and "Could not write snapshot" in p.stdout and "snap_00002.h5" in p.stdout, p.stdout[-3000:]
        left = sorted(n for n in os.listdir(small) if not n.startswith("."))  # and the owner record, the lock file
        assert left == ["snap_00000.h5", "snap_00001.h5", "snapshots.xmf"], left
        for k in (0, 1):
            a, _ = load(f"{base}/ref/snap_{k:05d}.h5")
            b, _ = load(f"{small}/snap_{k:05d}.h5")
            assert all(np.array_equal(a[f], b[f]) for f in a), f"snapshot {k} corrupted"
        with open(f"{small}/snapshots.xmf") as f:
            assert f.read().count("<Grid Name=\"grains_") == 2
        msg = next(l for l in (p.stdout).splitlines() if "Could not write snapshot" in l)
        print(f"diskfull: {how}: stopped at the third snapshot, earlier output intact: {msg[:260]}")
    finally:
        for d in mounted:
            subprocess.run(["umount", d])


# ---------------------------------------------------------------- issue 14: owned output, verified checkpoints, validation
# the scene of the issue's reproductions: 500 grains on a hex lattice, no settling
T = ["-cell_width", "0.005", "-cell_height", "0.008", "-grain_count", "500", "-grain_impact_velocity", "0.3", "-init_type", "hex",
     "-init_hex_spacing", "1.05", "-init_cache", "0", "-fluid_model", "darcy", "-options_left", "-out_every", "100"]


def digest(d):
    """every file under d (but the lock file, which a live run holds) and its content hash"""
    out = {}
    for root, _, files in os.walk(d):
        for n in files:
            if n != ".grit-lock":
                q = os.path.join(root, n)
                with open(q, "rb") as f:
                    out[os.path.relpath(q, d)] = hashlib.sha256(f.read()).hexdigest()
    return out


def refused(p, *texts):
    """exit != 0, grit's message contains each text, and no list of unused options follows"""
    assert p.returncode != 0, p.stdout[-3000:]
    for t in texts:
        assert t in p.stdout, (t, p.stdout[-3000:])
    assert "Option left" not in p.stdout, p.stdout[-3000:]
    return next((l.split("ERROR: ", 1)[1] for l in p.stdout.splitlines() if "ERROR: " in l and any(t in l for t in texts)), "")


def record_of(d):
    with open(os.path.join(d, ".grit-run")) as f:
        return dict(l.split(" ", 1) for l in f.read().splitlines())


def case_ownership(args):
    """An output directory belongs to one run (the issue's reproductions 1 and 2): a second run
    into it is refused, naming the owner (run id, seed, start), and changes nothing; a restart
    continues only the run the checkpoint belongs to (the seed is in the fingerprint, the run id
    in every checkpoint, snapshot and the owner record); -out_overwrite replaces the old run's
    output and checkpoints entirely; a lock refuses a second live run naming pid, host and start
    time, and a SIGKILL of the holder releases it."""
    import signal
    import time
    base = os.path.join(args.workdir, "ownership")
    shutil.rmtree(base, ignore_errors=True)
    X, Y, L = f"{base}/X", f"{base}/Y", f"{base}/L"
    run(args, 1, T + ["-init_seed", "1", "-out_dir", X, "-dem_max_steps", "400", "-checkpoint_every", "200"])
    owner = record_of(X)
    assert owner["seed"] == "1" and len(owner["run_id"]) == 32, owner
    for sn in snaps(X) + glob.glob(f"{X}/checkpoints/ckpt_*.h5"):
        with h5py.File(sn) as f:
            assert f.attrs["run_id"].decode() == owner["run_id"] and f.attrs["init_seed"] == 1, sn
    before = digest(X)
    p = run(args, 1, T + ["-init_seed", "2", "-out_dir", X, "-dem_max_steps", "300", "-checkpoint_every", "100"], expect_ok=False)
    msg = refused(p, "holds the output of another run", owner["run_id"], "-out_overwrite")
    assert digest(X) == before, "a refused run changed the directory"
    print(f"ownership: a second run into the directory: exit {p.returncode}: {msg[:200]}")
    p = run(args, 1, T + ["-init_seed", "2", "-out_dir", X, "-dem_max_steps", "600", "-checkpoint_every", "200", "-grit_restart", f"{X}/checkpoints"], expect_ok=False)
    refused(p, "does not belong to this scene", "-init_seed")
    assert digest(X) == before
    print("ownership: a restart with another -init_seed is refused, naming -init_seed")
    run(args, 1, T + ["-init_seed", "2", "-out_dir", Y, "-dem_max_steps", "200", "-checkpoint_every", "100"])
    p = run(args, 1, T + ["-init_seed", "1", "-out_dir", Y, "-dem_max_steps", "600", "-checkpoint_every", "200", "-grit_restart", f"{X}/checkpoints"], expect_ok=False)
    refused(p, "not of run " + owner["run_id"])
    p = run(args, 1, T + ["-init_seed", "1", "-out_dir", f"{base}/Z", "-checkpoint_dir", f"{Y}/checkpoints", "-dem_max_steps", "200", "-checkpoint_every", "100"], expect_ok=False)
    refused(p, "-checkpoint_dir", "of another run")
    assert digest(X) == before and not os.path.exists(f"{base}/Z/snap_00000.h5")
    print("ownership: a restart into another run's output, and a checkpoint directory of another run, are refused")
    q = run(args, 1, T + ["-init_seed", "1", "-out_dir", X, "-dem_max_steps", "600", "-checkpoint_every", "200", "-grit_restart", f"{X}/checkpoints"])
    assert "run " + owner["run_id"] in q.stdout and "grit: done: 600 steps" in q.stdout, q.stdout[-2000:]
    assert record_of(X)["run_id"] == owner["run_id"] and len(snaps(X)) == 7
    print("ownership: the restart of the same run continues it in its directory")
    q = run(args, 1, T + ["-init_seed", "2", "-out_dir", X, "-dem_max_steps", "300", "-checkpoint_every", "100", "-out_overwrite"])
    new = record_of(X)
    assert new["run_id"] != owner["run_id"] and new["seed"] == "2", new
    assert len(snaps(X)) == 4 and sorted(os.listdir(f"{X}/checkpoints")) == ["ckpt_000000200.h5", "ckpt_000000300.h5"], (snaps(X), os.listdir(f"{X}/checkpoints"))
    for sn in snaps(X) + glob.glob(f"{X}/checkpoints/ckpt_*.h5"):
        with h5py.File(sn) as f:
            assert f.attrs["run_id"].decode() == new["run_id"], sn
    print("ownership: -out_overwrite: the old run's snapshots and checkpoints removed, none left beside the new ones")
    # two live runs in one directory
    holder = start(args, 1, T + ["-out_dir", L, "-dem_max_steps", "1000000", "-dem_t_final", "10", "-out_every", "100000", "-grit_monitor", "-grit_monitor_every", "100000"])
    try:
        wait_for(holder, "grit: step")  # the run has started: its first snapshot and index are written
        t0 = time.time()
        while not (os.path.exists(f"{L}/.grit-lock") and os.path.exists(f"{L}/snapshots.xmf")) and time.time() - t0 < 60:
            time.sleep(0.1)
        before = digest(L)
        for extra in ([], ["-out_overwrite"], ["-grit_check"]):
            p = run(args, 1, T + ["-out_dir", L, "-dem_max_steps", "100"] + extra, expect_ok=False)
            msg = refused(p, "is in use by another grit run", f"pid {holder.pid} on host", "started")
            assert digest(L) == before
        print(f"ownership: a second live run refused (also with -out_overwrite, and by -grit_check): {msg[:220]}")
    finally:
        os.kill(holder.pid, signal.SIGKILL)  # a crash of the holder
        holder.wait(timeout=60)
    assert os.path.exists(f"{L}/.grit-lock")
    q = run(args, 1, T + ["-out_dir", L, "-dem_max_steps", "100", "-out_overwrite"])
    assert "grit: done: 100 steps" in q.stdout and not os.path.exists(f"{L}/.grit-lock"), q.stdout[-2000:]
    print("ownership: after SIGKILL of the holder the lock is free; a clean exit removes the lock file")


def flip_byte(path, ds, entry):
    with h5py.File(path, "r+") as f:
        a = f[ds][()]
        b = a.view(np.uint8).copy()
        b[8 * entry + 3] ^= 0x10
        f[ds][...] = b.view(a.dtype)


def case_damage(args):
    """A damaged checkpoint is never used (reproduction 4): flipped bytes in /grains/x and
    /grains/vy, an edited attribute (checksums of every dataset and attribute); a duplicated id
    and a NaN time written with valid checksums (by an editor that reseals, and planted by the
    hidden -checkpoint_test_corrupt) are refused by the checks of the content; each names what
    is wrong, exits != 0 and changes no file. A truncated newest checkpoint in a directory is
    reported by name and the newest intact one is used, reproducing the uninterrupted run."""
    base = os.path.join(args.workdir, "damage")
    shutil.rmtree(base, ignore_errors=True)
    D, ck = f"{base}/D", ["-checkpoint_every", "200", "-checkpoint_keep", "3"]
    run(args, 1, T + ["-out_dir", f"{base}/full", "-dem_max_steps", "800"])
    run(args, 1, T + ck + ["-out_dir", D, "-dem_max_steps", "600"])
    src = f"{D}/checkpoints/ckpt_000000600.h5"
    bad = {}
    for name, how in (("x", "flip"), ("vy", "flip"), ("time", "attr"), ("dup", "reseal"), ("nan", "reseal")):
        q = f"{base}/bad_{name}.h5"
        shutil.copy(src, q)
        if how == "flip":
            flip_byte(q, f"grains/{name}", 17)
        elif how == "attr":
            with h5py.File(q, "r+") as f:
                f.attrs["time"] = 1.0
        else:
            with h5py.File(q, "r+") as f:
                if name == "dup":
                    d = f["grains/id"][()]
                    d[5] = 4
                    f["grains/id"][...] = d
                else:
                    f.attrs["time"] = np.nan
            reseal(q)
        bad[name] = q
    expect = {"x": "/grains/x: its checksum does not match", "vy": "/grains/vy: its checksum does not match", "time": "/@time: its checksum does not match",
              "dup": "the grain ids are not 0 .. 499, each once: row 5 holds id 4", "nan": "its time nan is not a finite number"}
    before = digest(base)
    for name, q in bad.items():
        p = run(args, 1, T + ck + ["-out_dir", f"{base}/r_{name}", "-dem_max_steps", "800", "-grit_restart", q], expect_ok=False)
        msg = refused(p, "is damaged or not usable", expect[name])
        assert not os.path.exists(f"{base}/r_{name}/snap_00006.h5")
        print(f"damage: {name}: exit {p.returncode}: {msg[:180]}")
    for fault, text in (("dup_id", "row 1 holds id 0"), ("nan_time", "its time nan")):
        d = f"{base}/planted_{fault}"
        run(args, 1, T + ["-out_dir", d, "-dem_max_steps", "200", "-checkpoint_every", "200", "-checkpoint_test_corrupt", fault, "-checkpoint_test_sleep_at", "1"])
        p = run(args, 1, T + ["-out_dir", d, "-dem_max_steps", "400", "-grit_restart", f"{d}/checkpoints"], expect_ok=False)
        refused(p, "none of its 1 checkpoints is intact", text)
        print(f"damage: planted {fault} (checksums valid): refused: {text}")
    now = digest(base)
    assert all(now.get(k) == v for k, v in before.items()), "a refused restart changed a file"
    with open(src, "rb") as f:
        data = f.read()
    with open(src, "wb") as f:
        f.write(data[: len(data) // 2])
    q = run(args, 1, T + ck + ["-out_dir", D, "-dem_max_steps", "800", "-grit_restart", f"{D}/checkpoints"])
    assert f"checkpoint {src} is damaged" in q.stdout and "the newest intact checkpoint" in q.stdout and "ckpt_000000400.h5 at step 400" in q.stdout, q.stdout[-3000:]
    for fa in snaps(f"{base}/full"):
        assert all(v == 0 for v in snap_diff(fa, os.path.join(D, os.path.basename(fa))).values()), fa
    print("damage: a truncated newest checkpoint is named and passed over; the newest intact one reproduces the uninterrupted run")
    for k in (200, 400, 600, 800):
        q = f"{D}/checkpoints/ckpt_{k:09d}.h5"
        if os.path.exists(q):
            flip_byte(q, "grains/x", 3)
    p = run(args, 1, T + ck + ["-out_dir", D, "-dem_max_steps", "1000", "-grit_restart", f"{D}/checkpoints"], expect_ok=False)
    refused(p, "is intact")


def case_largegrains(args):
    """Grains read from a file are checked against the radii the neighbour search and the time
    step are built for (reproduction 8): a head-on collision of two grains of the largest radius
    a_max = d (1 + spread) / 2 rebounds with the restitution coefficient (bound: the O(dt) error
    of the discrete dashpot, (1 + e) 2 zeta omega0 dt, as in test_collision); grains 7 % above
    a_max are refused, naming the grain and its radius."""
    import math
    base = os.path.join(args.workdir, "largegrains")
    shutil.rmtree(base, ignore_errors=True)
    sc = ["-cell_width", "0.005", "-cell_height", "0.005", "-grain_count", "2", "-grain_gravity", "0", "-grain_impact_velocity", "0.3", "-init_cache", "0"]
    run(args, 1, sc + ["-init_type", "hex", "-out_dir", f"{base}/tpl", "-dem_max_steps", "0", "-out_every", "1"])
    tpl = snaps(f"{base}/tpl")[0]
    d, spread, e, rho, skin = 140e-6, 0.1, 0.55, 2500.0, 0.25 * 140e-6
    amax = 0.5 * d * (1 + spread)
    v = 0.2
    # the worst case of the search: the cells are rc = 2 a_max + skin wide (at least); centres in
    # cells i and i + 2, 1.015 cell widths apart - not searched at the first list build, yet
    # within r_i + r_j + skin of each other when r = 1.07 a_max, so that such grains would meet
    # before the lists are rebuilt (the old behaviour: they overlapped deeply at once)
    rc = 2 * amax + skin
    cw = 0.005 / math.floor(0.005 / rc)
    x1 = 12.99 * cw
    for tag, r in (("amax", amax), ("over", 1.07 * amax)):
        q = f"{base}/two_{tag}.h5"
        shutil.copy(tpl, q)
        with h5py.File(q, "r+") as f:
            f["grains/position"][...] = np.array([[x1, 0.0025], [x1 + 1.015 * cw, 0.0025]])
            f["grains/velocity"][...] = np.array([[v, 0.0], [-v, 0.0]])
            f["grains/radius"][...] = np.array([r, r]).reshape(f["grains/radius"].shape)
        p = run(args, 1, sc + ["-init_type", "file", "-init_file", q, "-out_dir", f"{base}/run_{tag}", "-dem_max_steps", "600", "-out_every", "600"], expect_ok=(tag == "amax"))
        if tag == "over":
            msg = refused(p, "Grain 0 of", f"has radius {r:.6g} m", "-grain_diameter")
            print(f"largegrains: 1.07 a_max refused: {msg[:230]}")
            continue
        with h5py.File(snaps(f"{base}/run_{tag}")[-1]) as f:
            vel, k, dt, h = f["grains/velocity"][()], f.attrs["stiffness"], f.attrs["time_step"], f.attrs["plate_gap"]
        ratio = (vel[1, 0] - vel[0, 0]) / (2 * v)
        m = rho * math.pi * r * r * h
        zeta = -math.log(e) / math.sqrt(math.pi ** 2 + math.log(e) ** 2)
        bound = (1 + e) * 2 * zeta * math.sqrt(k / (0.5 * m)) * dt
        print(f"largegrains: head-on at a_max = {r:.4g} m: rebound ratio {ratio:.5f}, e = {e} (|difference| {abs(ratio - e):.2e}, bound {bound:.2e})")
        assert abs(ratio - e) <= bound, (ratio, e, bound)


def case_validation(args):
    """Bad values and typos stop before any compute with a message naming the option, exit != 0,
    no "Option left" list and nothing written (reproductions 5, 6, 7, 9); the strictness of the
    unused-option check follows -options_left; a signal during settling stops at once."""
    import signal
    import time
    base = os.path.join(args.workdir, "validation")
    shutil.rmtree(base, ignore_errors=True)
    os.makedirs(base)
    out = f"{base}/out"
    top = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    small = os.path.join(top, "runs", "small.opts")
    with open(f"{base}/a_file", "w") as f:
        f.write("not a directory\n")
    run(args, 1, T + ["-out_dir", f"{base}/ck", "-dem_max_steps", "10", "-checkpoint_at_end"])
    ckpt = glob.glob(f"{base}/ck/checkpoints/ckpt_*.h5")[0]
    settle = ["-cell_width", "0.005", "-cell_height", "0.008", "-grain_count", "500", "-grain_impact_velocity", "0.3", "-init_cache", "0", "-out_every", "100"]
    cases = [
        (T + ["-out_interval", "1e-30"], ["-out_interval = 1e-30", "at least the time step"]),
        (T + ["-dem_steps_per_contact", "inf"], ["-dem_steps_per_contact = inf", "a finite number"]),
        (T + ["-grain_stiffness", "inf"], ["-grain_stiffness = inf", "a finite number"]),
        (T + ["-grain_density", "inf"], ["-grain_density = inf", "a finite number"]),
        (T + ["-grain_count", "3e9"], ["-grain_count = 3e9", "largest PetscInt"]),
        (T + ["-grain_count", "1200000000"], ["-grain_count = 1200000000", "snapshot"]),
        (T + ["-dem_t_final", "1e5"], ["-dem_t_final = 100000", "largest step count"]),
        (T + ["-grain_count", "5000"], ["-grain_count 5000 does not fit in the cell", "holds 2046 grains"]),
        (settle + ["-init_cache", "1", "-init_cache_dir", f"{base}/a_file"], ["-init_cache_dir", "is not a directory"]),
        (["-grain_count", "100000000", "-cell_width", "2", "-cell_height", "2"], ["needs about", "GB of memory", "100000000 grains"]),
        (["-grain_count", "100000000", "-cell_width", "2", "-cell_height", "2", "-grit_check"], ["needs about", "GB of memory"]),
        (settle + ["-grain_gravity", "0"], ["-grain_gravity = 0", "-init_type settle"]),
        (settle + ["-init_pack", "relax", "-init_pack_fraction", "0.95"], ["-init_pack_fraction = 0.95", "allowed [0.5, 0.9]"]),
        (settle + ["-init_pack", "fast"], ["-init_pack = fast", "allowed settle, relax"]),
        (settle + ["-init_pack", "relax", "-init_pack_steps_per_contact", "4"], ["-init_pack_steps_per_contact = 4", "allowed >= 5"]),
        (settle + ["-init_pack", "relax", "-grain_count", "3000"], ["-grain_count 3000 does not fit in the cell", "raise -init_pack_fraction"]),
        (["-grain_diamter", "1e-4", "-grain_count", "10", "-grit_check"], ["-grain_diamter", "did you mean -grain_diameter"]),
        (settle + ["-grain_diamter", "1e-4"], ["-grain_diamter", "did you mean -grain_diameter"]),
        (settle + ["-fluid_model", "darcy", "-pressure_ksp_rtoll", "1e-3"], ["-pressure_ksp_rtoll"]),
        (settle + ["-fluid_model", "darcy", "-fluid_bulk_modulus", "1e5", "-compress_snes_rtoll", "1e-3"], ["-compress_snes_rtoll"]),
        (T + ["-fluid_bulk_modulus", "1e5", "-compress_ts_type", "arkimex", "-compress_ts_arkimex_type", "3"], ["-compress_ts_arkimex_type 3", "explicit first stage"]),
        (T + ["-init_type", "file", "-init_file", ckpt], ["is a grit checkpoint, not a snapshot", "-grit_restart"]),
        (T + ["-grit_restart", f"{base}/nothing.h5"], ["Cannot read checkpoint", "-grit_restart"]),
    ]
    os.makedirs(out)
    with open(f"{out}/keep.txt", "w") as f:
        f.write("earlier output\n")
    before = digest(out)
    for extra, texts in cases:
        t0 = time.time()
        p = run(args, 1, ["-out_dir", out] + extra, expect_ok=False, timeout=120)
        msg = refused(p, *texts)
        assert "settled" not in p.stdout and digest(out) == before, (extra, p.stdout[-2000:])
        print(f"validation: {' '.join(extra[-2:])}: exit {p.returncode} in {time.time() - t0:.1f} s: {msg[:150]}")
    # strictness: -options_left no turns the unused-option check off (grit's own names stay checked)
    p = run(args, 1, T + ["-out_dir", f"{base}/s1", "-dem_max_steps", "10", "-pressure_ksp_rtoll", "1e-3", "-options_left", "no"])
    assert "grit: done" in p.stdout and "Option left" not in p.stdout
    p = run(args, 1, T + ["-out_dir", f"{base}/s2", "-dem_max_steps", "10", "-grain_diamter", "1", "-options_left", "no"], expect_ok=False)
    refused(p, "-grain_diamter")
    p = run(args, 1, ["-options_file", small, "-fluid_model", "none", "-grit_check"])
    assert "the scene is valid" in p.stdout and "note: options for a solver this run does not use" in p.stdout and "Option left" not in p.stdout, p.stdout[-2000:]
    p = run(args, 1, ["-options_file", small, "-grit_check", "-out_dir", f"{base}/chk"])
    assert "grit: memory: about" in p.stdout and "Option left" not in p.stdout and not os.path.exists(f"{base}/chk"), p.stdout[-2000:]
    print("validation: -options_left no honoured; a switched-off solver's options are a note; -grit_check estimates the memory and creates nothing")
    # a signal during settling stops at once
    g = start(args, 1, settle + ["-grain_count", "1500", "-out_dir", f"{base}/sig", "-grit_monitor", "-grit_monitor_every", "200"])
    try:
        wait_for(g, "grit: settling:")
        t0 = time.time()
        os.kill(g.pid, signal.SIGINT)
        rest = g.communicate(timeout=60)[0]
    finally:
        if g.poll() is None:
            g.kill()
    assert g.returncode == 130 and "stopping at once" in rest and time.time() - t0 < 5, (g.returncode, rest[-2000:])
    print(f"validation: SIGINT while settling: exit {g.returncode} after {time.time() - t0:.2f} s")


def lowest_bottom(path):
    d, a = load(path)
    return float(np.min(d["position"][:, 1] - d["radius"].ravel())), a


def case_stop(args):
    """Stop criteria. -stop_floor_distance D: a dry flipped packing falls freely; the run ends
    at the first check (every -stop_every steps) after the lowest grain's bottom passed D d: at
    the end it is at most D d above the floor and more than D d - v k dt, v = g t the free-fall
    speed, k dt the time between checks. -stop_settled E: the packing falls, lands and comes to
    rest; the run ends with the kinetic energy below E N m g d (recomputed from the last
    snapshot) and the lowest grain on the floor; a restart from a checkpoint taken during the
    fall stops at the same step with the same grains (the criterion's state is checkpointed).
    A criterion met at the start is refused."""
    base = os.path.join(args.workdir, "stop")
    shutil.rmtree(base, ignore_errors=True)
    cell = ["-cell_width", "0.005", "-cell_height", "0.008", "-grain_count", "500", "-grain_impact_velocity", "0.3", "-init_cache", "0",
            "-fluid_model", "none", "-dem_t_final", "1", "-out_interval", "0.01"]
    D, k = 5.0, 100
    p = run(args, 2, cell + ["-out_dir", f"{base}/floor", "-stop_floor_distance", str(D), "-stop_every", str(k)])
    assert "grit: stop: the lowest grain" in p.stdout, p.stdout[-3000:]
    y0, _ = lowest_bottom(snaps(f"{base}/floor")[0])
    y1, a = lowest_bottom(snaps(f"{base}/floor")[-1])
    dm, t, g = a["grain_diameter"], a["time"], 9.81
    dt = a["time_step"]
    lo = D * dm - g * t * k * dt * 1.01
    print(f"stop: floor distance {D} d: fell from {y0 / dm:.2f} d, stopped at t = {t:.5f} s with the lowest grain {y1 / dm:.3f} d up (window [{lo / dm:.3f}, {D}] d); "
          f"free fall predicts t = {np.sqrt(2 * (y0 - D * dm) / g):.5f} s")
    assert lo < y1 <= D * dm, (y1 / dm, lo / dm)
    E = 1e-3
    ck = ["-stop_settled", str(E), "-checkpoint_every", "60000", "-checkpoint_keep", "5"]
    p = run(args, 2, cell + ck + ["-out_dir", f"{base}/settled"])
    assert "grit: stop: the grains have come to rest" in p.stdout, p.stdout[-3000:]
    last = snaps(f"{base}/settled")[-1]
    d, a = load(last)
    m = np.pi * d["radius"].ravel() ** 2 * a["plate_gap"]  # the ratio below does not depend on the density
    ke = 0.5 * np.sum(m * np.sum(d["velocity"] ** 2, axis=1))
    unit = len(m) * np.pi * 0.25 * a["grain_diameter"] ** 2 * a["plate_gap"] * g * a["grain_diameter"]
    yb, _ = lowest_bottom(last)
    print(f"stop: settled at t = {a['time']:.4f} s, kinetic energy {ke / unit:.2e} N m g d (threshold {E}), lowest grain {yb / dm:.3f} d up")
    assert ke / unit < E and yb < 0.1 * dm, (ke / unit, yb / dm)
    cks = sorted(glob.glob(f"{base}/settled/checkpoints/ckpt_*.h5"))
    assert cks, "no checkpoint"
    q = run(args, 2, cell + ck + ["-out_dir", f"{base}/settled", "-grit_restart", cks[0]])
    step = lambda out: [l for l in out.splitlines() if l.startswith("grit: stop:")][-1]
    assert step(q.stdout) == step(p.stdout), (step(q.stdout), step(p.stdout))
    d2 = snap_diff(last, snaps(f"{base}/settled")[-1])
    assert all(v == 0 for v in d2.values()), d2
    print(f"stop: restarted from {os.path.basename(cks[0])}: the same stop ({step(q.stdout)[12:]}), final snapshot bit-identical")
    r = run(args, 1, cell + ["-init_flip", "0", "-out_dir", f"{base}/atonce", "-stop_floor_distance", str(D)], expect_ok=False)
    assert r.returncode != 0 and "-stop_floor_distance" in r.stdout and "at once" in r.stdout, r.stdout[-2000:]


def case_assembly(args):
    """The pressure operator written straight into its AIJ arrays (-pressure_direct_assembly, the
    default) is the matrix MatSetValuesStencil assembles, bit for bit: the coupled run (REL) with
    the 5-point operator (mu = 2.26e-3 Pa s, explicit coupling) and with the coupled 9-point one
    (mu = 1 Pa s, every solve implicit), each on 1 rank and on 2 ranks (2x1: rows with entries in
    the off-diagonal block), direct against MatSetValuesStencil on the same ranks: tolerance 0."""
    base = os.path.join(args.workdir, "assembly")
    shutil.rmtree(base, ignore_errors=True)
    for tag, extra in (("five", []), ("coupled", ["-fluid_viscosity", "1", "-fluid_coupling", "implicit"])):
        for n in (1, 2):
            d = {}
            for mode in ("true", "false"):
                d[mode] = f"{base}/{tag}-r{n}-{mode}"
                p = run(args, n, rel_opts(base, 400) + extra + ["-pressure_direct_assembly", mode, "-out_dir", d[mode],
                                                                "-da_processors_x", str(n), "-da_processors_y", "1"])
                op = "coupled operator mapped" if tag == "coupled" else "5-point operator mapped"
                want = "assembly: MatSetValuesStencil" if mode == "false" else "assembly: direct into the AIJ arrays"
                line = next((l for l in p.stdout.splitlines() if "assembly:" in l), "")
                assert want in line and (mode == "false" or op in line), f"{tag}, {n} rank(s), -pressure_direct_assembly {mode}: the view says '{line.strip()}', not '{want}' ({op})"
                if tag == "coupled":
                    assert "implicit coupling" in p.stdout, p.stdout[-3000:]
            a, b = snaps(d["true"]), snaps(d["false"])
            assert len(a) == len(b) > 2, (a, b)
            for fa, fb in zip(a, b):
                w = snap_diff(fa, fb)
                assert all(v == 0 for v in w.values()), f"{tag}, {n} rank(s): {os.path.basename(fa)} differs: {w}"
            print(f"assembly: {tag} operator, {n} rank(s): direct and MatSetValuesStencil give {len(a)} bit-identical snapshots")


def case_viscous_friction(args):
    """A packing held by plate friction in a very viscous fluid (runs/glycerol-small.opts at
    mu = 100 and 1000 Pa s, every solve implicit, drag time 1e-4 ... 1e-5 dt) barely moves:
    its centre of mass over [T/2, T] must fall at most at the Darcy plug speed of its
    permeability (the friction may hold it back, so from 0), with the stress test's allowance
    for the contacts' unloading, which is itself capped by the plug speed (the verdict of
    runs/bench/stability/viscosity.py, without the noise allowance). The plug falls at
    2.4e-9 and 2.4e-10 m/s there; before the friction entered the sub-grid drag and the
    stopped grains' pressure response (docs/model.md) the packing rose at 1.8-2.2e-7 m/s.
    1 rank at 1000 Pa s, 2 ranks at 100 Pa s. Then the idealised scene without friction: its
    fall speed must scale as 1/mu between 100 and 1000 Pa s (below)."""
    sys.path.insert(0, os.path.join(TOP, "runs", "bench", "stability"))
    import viscosity as vs
    scene = os.path.join(TOP, "runs", "glycerol-small.opts")
    o = vs.opts_of(scene)
    T = 0.005

    def fall(scene, tag, mu, n):
        """the scene at viscosity mu on n ranks to T: the stress test's fall speed and first snapshot"""
        d = os.path.join(args.workdir, "viscous_friction", f"{tag}mu{mu:g}")
        shutil.rmtree(d, ignore_errors=True)
        run(args, n, ["-options_file", scene, "-fluid_viscosity", repr(mu), "-dem_t_final", repr(T), "-out_interval", repr(T / 2),
                      "-out_dir", d, "-init_cache_dir", os.path.join(args.workdir, "viscous_friction", "cache")])
        v, _, snap0 = vs.fall_speed(d)
        return v, snap0

    for mu, n in ((1000.0, 1), (100.0, 2)):
        v, snap0 = fall(scene, "", mu, n)
        lo, hi, _, _ = vs.bounds(snap0, o, mu, T)
        allow = min(vs.unloading(snap0) / T, hi)
        print(f"viscous_friction mu = {mu:g} Pa s, {n} rank(s): fall speed {v:.3e} m/s, Darcy plug [{lo:.3e}, {hi:.3e}], allowance {allow:.1e}")
        assert -allow <= v <= hi + allow, f"mu = {mu:g} Pa s: the friction-held packing moves at {v:.3e} m/s, outside [{-allow:.2e}, {hi + allow:.2e}]"
    # Without friction (runs/small.opts, the idealised scene) the dynamics at tau << dt are Darcy's:
    # the grains' inertia (tau/dt ~ 1e-4) and the contact damping are negligible, so the fall speed
    # scales as 1/mu. Measured (2026-12-24): v mu = 3.79e-7 and 3.85e-7 m Pa (1000 and 100 Pa s,
    # 1.6 % apart); before the implicit coupling followed the sub-grid drag, -2.9e-5 and -2.4e-6
    # (the packing rose at a speed ~ dt, not ~ 1/mu: 12x apart). Bound: 10 %, and a fall.
    scene = os.path.join(TOP, "runs", "small.opts")
    vmu = {}
    for mu, n in ((1000.0, 1), (100.0, 2)):
        v, _ = fall(scene, "small-", mu, n)
        vmu[mu] = v * mu
        print(f"viscous_friction small scene, mu = {mu:g} Pa s, {n} rank(s): fall speed {v:.3e} m/s, v mu = {v * mu:.3e} m Pa")
    a, b = vmu[1000.0], vmu[100.0]
    assert a > 0 and b > 0 and abs(a - b) <= 0.1 * max(a, b), f"small scene: v mu = {a:.3e} (1000 Pa s) and {b:.3e} m Pa (100 Pa s): not the Darcy scaling (10 %) of a falling packing"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("case", choices=["parallel", "migration", "roundtrip", "packing", "pack", "badoptions", "fluid_parallel", "compressible", "scenes", "cache",
                                     "restart", "restart_compressible", "crash", "signals", "guards", "diskfull",
                                     "ownership", "damage", "largegrains", "validation", "stop", "viscous_friction", "assembly"])
    ap.add_argument("--grit", required=True)
    ap.add_argument("--mpiexec", default="mpiexec")
    ap.add_argument("--workdir", default="test-work")
    args = ap.parse_args()
    os.makedirs(args.workdir, exist_ok=True)
    globals()["case_" + args.case](args)
    print("PASSED")


if __name__ == "__main__":
    sys.exit(main())
