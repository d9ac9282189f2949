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
    p = run(args, 1, rel_opts(base) + ["-out_dir", f"{base}/bad", "-grit_restart", f"{base}/bad-version.h5"], expect_ok=False)
    assert p.returncode != 0 and "grit version" in p.stdout, p.stdout[-2000:]
    print("restart: a snapshot and a checkpoint of another grit version are refused")
    # the implicit coupling (mu = 1 Pa s: every solve implicit), the preconditioner of the coupled
    # operator reused over 10 solves and the checkpoint between two builds: the restart rebuilds it
    # from the saved coefficient and coupling, bit for bit
    imp = ["-fluid_viscosity", "1", "-pressure_reuse_pc", "10", "-checkpoint_every", "105", "-checkpoint_keep", "10"]
    run(args, 2, rel_opts(base, 500) + imp + ["-out_dir", f"{base}/imp"])
    p = run(args, 2, rel_opts(base, 500) + imp + ["-out_dir", f"{base}/imp_r", "-grit_restart", f"{base}/imp/checkpoints/ckpt_000000105.h5"])
    with h5py.File(f"{base}/imp/checkpoints/ckpt_000000105.h5") as f:
        assert f["fluid"].attrs["pressure_pc_coupled"] == 1 and f["fluid"].attrs["implicit"] == 1, dict(f["fluid"].attrs)
    worst = restart_diff(f"{base}/imp", f"{base}/imp_r", 105)
    assert all(v == 0 for v in worst.values()), f"implicit coupling: restart must be bit-identical: {worst}"
    print(f"restart: implicit coupling (mu = 1 Pa s, coupled preconditioner reused over 10 solves), checkpoint at step 105 continued bit for bit")


def case_restart_compressible(args):
    """Restart with the compressible pressure (K_T = 1 atm, BDF2): on the same rank count
    bit-identical (the writing run takes a fresh TS after each checkpoint, as the restarted
    run starts: BDF history, Newton and preconditioner lag counters); a checkpoint of a
    compressible run is refused by an incompressible scene, naming -fluid_bulk_modulus."""
    base = os.path.join(args.workdir, "restart_compressible")
    shutil.rmtree(base, ignore_errors=True)
    ck = ["-checkpoint_every", "250", "-checkpoint_keep", "3"]
    comp = ["-fluid_bulk_modulus", "101325"]
    for n in (1, 2):
        run(args, n, rel_opts(base) + comp + ck + ["-out_dir", f"{base}/full{n}"])
        d = f"{base}/from{n}"
        run(args, n, rel_opts(base) + comp + ck + ["-out_dir", d, "-grit_restart", f"{base}/full{n}/checkpoints/ckpt_000000250.h5"])
        worst = restart_diff(f"{base}/full{n}", d, 250)
        print(f"restart (compressible): {n} rank(s): max differences " + ", ".join(f"{k} {v:.2e}" for k, v in worst.items()))
        assert all(v == 0 for v in worst.values()), f"compressible restart on the same rank count must be bit-identical: {worst}"
        with h5py.File(f"{base}/full{n}/checkpoints/ckpt_000000500.h5") as A, h5py.File(f"{d}/checkpoints/ckpt_000000500.h5") as B:
            for k in A["fluid"]:
                assert np.array_equal(A["fluid"][k][()], B["fluid"][k][()]), f"checkpoint 500: fluid/{k} differs"
            assert "compress_state" in A["fluid"], list(A["fluid"])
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
    assert names == ["ckpt_000000200.h5", "ckpt_000000400.h5.tmp"], names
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
        left = sorted(os.listdir(small))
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


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("case", choices=["parallel", "migration", "roundtrip", "packing", "badoptions", "fluid_parallel", "compressible", "scenes", "cache",
                                     "restart", "restart_compressible", "crash", "signals", "guards", "diskfull"])
    ap.add_argument("--grit", required=True)
    ap.add_argument("--mpiexec", default="mpiexec")
    ap.add_argument("--workdir", default="test-work")
    args = ap.parse_args()
    os.makedirs(args.workdir, exist_ok=True)
    globals()["case_" + args.case](args)
    print("PASSED")


if __name__ == "__main__":
    sys.exit(main())
