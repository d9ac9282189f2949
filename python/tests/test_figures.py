"""The thesis figures (figures.py) and their subcommands on synthetic grit-format runs."""

import json
import os
import subprocess
import sys

import h5py
import numpy as np
import pytest

from gritpy.figures import (cy_line_wavenumber, density_picture, equal_time_entries, make_figures, moving_rows,
                            pair_exponents, velocity_grid)
from gritpy.io import read_snapshot, scan_snapshots
from gritpy.stats import autocorrelation_2d
from gritpy.synthetic import gaussian_displacements, velocity_stripes, write_run

PYDIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
D = 140e-6


def _set_options(run, options):
    for _, _, p in scan_snapshots(str(run)):
        with h5py.File(p, "r+") as h5:
            h5.attrs["options"] = options


def _finger_run(path, seed=0, times=None):
    """A layered packing (layers of 10 d) in a 0.75 x 1.5 cm cell, 1 cm of
    grains above a 0.5 cm gap, falling from rest with an x-dependent
    acceleration (fingers of wavelength 2.5 mm) plus Brownian jitter."""
    times = np.linspace(0.0, 0.02, 11) if times is None else times
    lam = 2.5e-3

    def traj(p0, tt):
        acc = 9.81 * (1 + 0.3 * np.cos(2 * np.pi * p0[:, 0] / lam))
        p = p0[None] + gaussian_displacements(p0.shape[0], tt, "diffusive", 2e-4, seed=seed)
        p[..., 1] -= 0.5 * acc[None] * tt[:, None] ** 2
        p[..., 0] = np.clip(p[..., 0], 0.0, 0.0075)
        return p

    write_run(str(path), traj, times, cell_width=0.0075, cell_height=0.015, bottom=0.005, seed=seed,
              with_fields=True, layer_thickness=10 * D)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("runs")
    _finger_run(base / "fingers", seed=1)
    return base


def test_equal_time_entries():
    entries = [(10 * k, 0.001 * k + (1e-5 if k % 3 == 0 else 0.0), f"s{k}") for k in range(21)]
    chosen, targets, dev = equal_time_entries(entries, 5)
    assert [c[2] for c in chosen] == ["s0", "s5", "s10", "s15", "s20"]
    np.testing.assert_allclose(targets, np.linspace(1e-5, 0.020, 5), rtol=1e-12)  # first to last snapshot
    assert dev == pytest.approx(max(abs(0.001 * k + (1e-5 if k % 3 == 0 else 0) - tg)
                                    for k, tg in zip((0, 5, 10, 15, 20), targets)))
    chosen, targets, _ = equal_time_entries(entries, 3, t_start=0.004, t_end=0.008)
    assert [c[2] for c in chosen] == ["s4", "s6", "s8"]


def test_density_picture_stripes(runs):
    """Grey for even layer tags, black for odd, white where no grain
    (supersample 1: only the three levels), at the thesis' pixel size."""
    snap = read_snapshot(str(runs / "fingers" / "snap_00000.h5"), velocity=False)
    img = density_picture(snap, supersample=1)
    assert img.shape == (round(0.015 / (0.08 / 1024)), round(0.0075 / (0.05 / 512)))
    assert set(np.unique(img).tolist()) == {0, 150, 255}
    # the empty gap below 5 mm is white; a grain centre has its layer's level
    assert np.all(img[-int(0.004 / (0.08 / 1024)):] == 255)
    from gritpy.render import Camera

    cam = Camera.for_snapshot(snap, img.shape[1], img.shape[0])
    col, row = cam.to_pixel(snap.position[:, 0], snap.position[:, 1])
    c, r = col.astype(int), row.astype(int)
    lev = img[np.clip(r, 0, img.shape[0] - 1), np.clip(c, 0, img.shape[1] - 1)]
    expect = np.where(snap.layer % 2 == 1, 0, 150)
    assert np.mean(lev == expect) > 0.9  # the rest: neighbours drawn over the centre pixel
    assert set(np.unique(density_picture(snap, supersample=1, stripes=False)).tolist()) == {0, 255}


def test_cy_line_wavenumber_and_coarsening():
    """u_y = cos(2 pi x / lam) (+ noise) on a 96 x 64 grid of unit spacing.
    Eq. 6.1's (1 - d/L) taper moves the peak by -lam^2 / (4 pi^2 (L - lam))
    and the finite sum adds an edge term whose slope moves it by at most
    (1 + k / |sin k|) / ((L - lam) k^2); noise-free estimates must lie
    within the sum of the two.  With noise of the amplitude's size the
    line must still be found within one grid spacing.  A coarsening
    sequence lam = 8, 12, 16, 24 gives decreasing k."""
    nx, ny = 96, 64
    ks = []
    for lam in (8.0, 12.0, 16.0, 24.0):
        k = 2 * np.pi / lam
        for phase in (0.0, 1.0):
            _, uy = velocity_stripes(nx, ny, lam, 1.0, phase=phase)
            r = cy_line_wavenumber(autocorrelation_2d(uy), 1.0, 1.0)
            tol = lam ** 2 / (4 * np.pi ** 2 * (nx - lam)) + (1 + k / abs(np.sin(k))) / ((nx - lam) * k ** 2)
            assert abs(r["wavelength"] - lam) <= tol, (lam, phase, r["wavelength"], tol)
            assert r["contrast"] > 1.0  # from about -1 to about +1
        _, uy = velocity_stripes(nx, ny, lam, 1.0, noise=1.0, seed=int(lam))
        r = cy_line_wavenumber(autocorrelation_2d(uy), 1.0, 1.0)
        assert abs(r["wavelength"] - lam) <= 1.0, (lam, r["wavelength"])
        ks.append(r["k"])
    assert all(a > b for a, b in zip(ks, ks[1:]))
    # the central line's half width: on a map C = exp(-d_x^2 / (4 s^2)) (the C_y of a Gaussian
    # ridge of width s) the half height is at 2 s sqrt(ln 2); linear interpolation between grid
    # points of spacing h errs by at most h^2 max|C''| / (8 |C'|) there, < 0.05 h for s = 3 h
    s = 3.0
    dx = np.arange(-(nx - 1), nx) * 0.5  # h = 0.5
    C = np.tile(np.exp(-dx ** 2 / (4 * s ** 2)), (2 * ny - 1, 1))
    r = cy_line_wavenumber(C, 0.5, 1.0)
    assert abs(r["half_width"] - 2 * s * np.sqrt(np.log(2))) < 0.05 * 0.5, r["half_width"]
    assert np.isnan(cy_line_wavenumber(np.ones_like(C), 0.5, 1.0)["half_width"])  # never falls to half
    # white noise: no lines above the noise, or a meaningless short one; a constant row band gives none
    _, uy = velocity_stripes(nx, ny, 1e9, 0.0, noise=1.0, seed=3)
    r = cy_line_wavenumber(autocorrelation_2d(uy), 1.0, 1.0)
    assert not np.isfinite(r["k"]) or r["contrast"] < 0.2


def test_moving_rows():
    uy = np.zeros((10, 4))
    uy[2:5] = -1.0
    uy[3, 1] = np.nan
    rows = moving_rows(np.zeros_like(uy), uy)
    assert rows.tolist() == [False, False, True, True, True, False, False, False, False, False]


def test_velocity_grid_bins_grain_velocities(runs):
    snap = read_snapshot(str(runs / "fingers" / "snap_00003.h5"))
    ux, uy, (hx, hy) = velocity_grid(snap, 2.5)
    assert hx == pytest.approx(snap.cell_width / round(snap.cell_width / (2.5 * D)))
    from gritpy.stats import bin_grains
    _, cnt = bin_grains(snap.position, None, snap.cell_width, snap.cell_height, ux.shape[1], ux.shape[0])
    ok = cnt > 0
    assert np.sum(uy[ok] * cnt[ok]) / cnt.sum() == pytest.approx(snap.velocity[:, 1].mean(), rel=1e-9)


def test_make_figures(runs, tmp_path):
    out = tmp_path / "figs"
    s = make_figures([str(runs / "fingers")], str(out), n_times=3)
    for name in ("sequence.png", "settled.png", "autocorr_fingers.png", "spectra.png", "excess_path.png",
                 "pair_separation.png", "figures.json"):
        assert os.path.getsize(out / name) > 1000, name
    with open(out / "figures.json") as fh:
        js = json.load(fh)
    pr = js["pairs"]["runs"][0]
    n_total = read_snapshot(str(runs / "fingers" / "snap_00000.h5"), velocity=False).n
    # counts scaled to the cell: 600/180000 and 8000/180000 of its grains
    assert pr["count"]["count"] == round(600 / 180000 * n_total) and pr["count"]["rule"] == "fraction"
    assert js["excess"]["runs"][0]["count"]["count"] == round(8000 / 180000 * n_total)
    assert pr["kind"] == "mean" and set(pr["fits"]) == {"mean", "vector", "mean-change"}
    # the settled pattern of a layered packing that falls without mixing: small M, sorted columns
    st = js["settled"]["runs"][0]
    assert st["initial"]["M"] < 0.1 and st["initial"]["sorting_index"] < 0.05
    assert len(js["sequence"]["targets"]) == 3


class _Result:
    def __init__(self, code, out, err):
        self.returncode, self.stdout, self.stderr = code, out, err


def _cli(*args):
    """Run the command line in this process (the imports of a subprocess
    would cost seconds per call); stdout and stderr captured."""
    import contextlib
    import io

    from gritpy.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return _Result(code, out.getvalue(), err.getvalue())


def test_cli_subprocess_exit_status(tmp_path):
    """The installed entry point: an error is one line and status 2."""
    env = dict(os.environ, PYTHONPATH=PYDIR)
    r = subprocess.run([sys.executable, "-m", "gritpy", "pairs", str(tmp_path), "-o", str(tmp_path / "p.png")],
                       capture_output=True, text=True, env=env)
    assert r.returncode == 2 and r.stderr.startswith("gritpy: error:") and "Traceback" not in r.stderr


def test_cli_counts_are_printed_and_scaled(runs, tmp_path):
    """Issue 16.4: --n 8000 on a smaller cell says it is capped; the default
    scales the thesis' counts to the cell; every count used is printed."""
    run = runs / "fingers"
    n_total = read_snapshot(str(run / "snap_00000.h5"), velocity=False).n
    r = _cli("excess", run, "-o", tmp_path / "e.png", "--n", "8000")
    assert r.returncode == 0, r.stderr
    assert f"8000 requested but the cell holds only {n_total} grains" in r.stdout
    r = _cli("excess", run, "-o", tmp_path / "e.png", "--json", tmp_path / "e.json")
    assert r.returncode == 0, r.stderr
    n_exp = round(8000 / 180000 * n_total)
    assert f"excess path: {n_exp} of {n_total} grains" in r.stdout and "interval" in r.stdout
    e = json.loads((tmp_path / "e.json").read_text())
    assert e["runs"][0]["interval_study"][0]["frames"] == 11
    r = _cli("pairs", run, "-o", tmp_path / "p.png", "--m", "2layers", "--json", tmp_path / "p.json")
    assert r.returncode == 0, r.stderr
    assert f"pair separation: {round(600 / 2 / 0.05 * 2 * 0.0075)} of {n_total} grains" in r.stdout
    assert "<- default" in r.stdout and "bootstrap" in r.stdout
    r = _cli("mixing", run, "--m", "300", "--frame-interval", "0.004", "--json", tmp_path / "m.json")
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "m.json").read_text())
    assert m["n_lowest"] == n_exp and m["pairs"]["count"]["count"] == 300 and m["excess_frames"] == 6
    assert "pair separation: 300 of" in r.stderr
    r = _cli("pairs", run, "-o", tmp_path / "p.png", "--m", "lots")
    assert r.returncode == 2 and "bad grain count" in r.stderr


def test_cli_sequence_settled_autocorr_spectra(runs, tmp_path):
    run = runs / "fingers"
    r = _cli("sequence", run, run, "-o", tmp_path / "q.png", "--times", "3", "--labels", "a", "b")
    assert r.returncode == 0, r.stderr
    assert r.stdout.count("t = 0, 0.01, 0.02 s") == 2
    r = _cli("settled", run, "-o", tmp_path / "s.png", "--json", tmp_path / "s.json", "--history", "3")
    assert r.returncode == 0 and "M = " in r.stdout, r.stderr
    assert [ln.split(":")[0] for ln in r.stdout.splitlines() if ln.startswith("  t = ")] == \
        ["  t = 0 s", "  t = 0.01 s", "  t = 0.02 s"]
    assert len(json.loads((tmp_path / "s.json").read_text())["runs"][0]["history"]) == 3
    r = _cli("autocorr", run, "-o", tmp_path / "a.png", "--times", "3", "--json", tmp_path / "a.json")
    assert r.returncode == 0, r.stderr
    a = json.loads((tmp_path / "a.json").read_text())
    # the fingers' acceleration varies with x at wavelength 2.5 mm: C_y lines at 2.5 mm within one 2.5 d bin
    assert len(a["times"]) == 3 and all(abs(ln["wavelength"] - 2.5e-3) < 2.5 * D for ln in a["lines"])
    r = _cli("autocorr", run, "-o", tmp_path / "a2.png", "--times", "2", "--source", "grid", "--zone", "moving")
    assert r.returncode == 0, r.stderr
    r = _cli("autocorr", run, "-o", tmp_path / "a3.png", "--times", "2", "--source", "civ", "--t-start", "0.01")
    assert r.returncode == 0, r.stderr
    r = _cli("spectra", run, "-o", tmp_path / "sp.png", "--times", "3", "--json", tmp_path / "sp.json")
    assert r.returncode == 0, r.stderr
    sp = json.loads((tmp_path / "sp.json").read_text())
    assert np.isfinite(sp["runs"][0]["k"]["density"]["mean"][1])


def _brownian_seeds(tmp_path):
    """Three seeds at each of two viscosities (0.0182, 0.678 mPa s) of Brownian grains (b = 0.5)."""
    times = np.concatenate([[0.0], np.geomspace(1e-3, 2e-2, 10)])
    dirs = []
    for mu in (1.82e-5, 6.78e-4):
        for seed in range(3):
            d = tmp_path / f"mu{mu}_s{seed}"
            write_run(str(d), lambda p0, tt, s=seed: p0[None] + gaussian_displacements(p0.shape[0], tt, "diffusive",
                                                                                     1e-3, seed=s),
                      times, cell_width=0.005, cell_height=0.01, bottom=0.005, seed=seed)
            _set_options(d, f"-cell_width 0.005 -fluid_viscosity {mu} -init_seed {seed}")
            dirs.append(str(d))
    return dirs


def test_exponent_over_seeds(tmp_path):
    """Three seeds at each of two viscosities of Brownian grains (b = 0.5):
    runs are grouped by -fluid_viscosity, and each group's mean b is within
    4 standard errors (from the seed spread) of 0.5; the spread is the
    sample standard deviation of the per-run b."""
    dirs = _brownian_seeds(tmp_path)
    r = pair_exponents(dirs, kind="vector", m="1200", fit_tmin=1e-3)
    assert [g["viscosity"] for g in r["groups"]] == [1.82e-5, 6.78e-4]
    for g in r["groups"]:
        b = g["b"]
        assert b["n"] == 3 and abs(b["mean"] - 0.5) < 4 * b["sem"]
        per = [x["b"] for x in r["runs"] if x["viscosity"] == g["viscosity"]]
        assert b["std"] == pytest.approx(np.std(per, ddof=1))
    png = tmp_path / "b_mu.png"
    res = _cli("exponent", *dirs, "--kind", "vector", "--m", "1200", "--fit-tmin", "1e-3", "-o", str(png))
    assert res.returncode == 0, res.stderr
    assert "mu = 1.82e-05: b = " in res.stdout and "over 3 runs" in res.stdout
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"  # b against mu, both groups


def test_exponent_merges_earlier_results(tmp_path):
    """Issue 13.4: a sweep measured over several sessions is summarised from
    the JSON of the earlier ones (--merge): the groups of the first
    viscosity's seeds analysed afresh plus the second's merged from their
    JSON equal the groups of all six analysed at once; a run analysed afresh
    replaces its merged entry; a JSON of another reading, count or fit window
    is refused, one of the same count spelled otherwise is not."""
    dirs = _brownian_seeds(tmp_path)
    kw = dict(kind="vector", m="1200", fit_tmin=1e-3, bootstrap=0)
    whole = pair_exponents(dirs, **kw)
    earlier = tmp_path / "earlier.json"
    res = _cli("exponent", *dirs[3:], "--kind", "vector", "--m", "1200", "--fit-tmin", "1e-3", "--json", str(earlier))
    assert res.returncode == 0, res.stderr
    merged = pair_exponents(dirs[:3], merge=[str(earlier)], **kw)
    assert [g["viscosity"] for g in merged["groups"]] == [1.82e-5, 6.78e-4]
    for g, h in zip(merged["groups"], whole["groups"]):
        assert g["b"]["values"] == pytest.approx(h["b"]["values"])
        assert g["b_intermediate"]["n"] == h["b_intermediate"]["n"]
    assert sum("merged_from" in r for r in merged["runs"]) == 3
    again = pair_exponents(dirs[3:4], merge=[str(earlier)], **kw)  # seed 0 of mu 2 afresh, 1 and 2 merged
    assert len(again["runs"]) == 3 and "merged_from" not in again["runs"][0]
    res = _cli("exponent", "--merge", str(earlier), "--kind", "vector", "--m", "1200", "--fit-tmin", "1e-3")
    assert res.returncode == 0 and "(from " in res.stdout and "over 3 runs" in res.stdout, res.stderr
    with pytest.raises(ValueError, match="--kind"):
        pair_exponents(dirs[:1], merge=[str(earlier)], **dict(kw, kind="mean"))
    with pytest.raises(ValueError, match="pass the same --m"):
        pair_exponents(dirs[:1], merge=[str(earlier)], **dict(kw, m="600"))
    # the count as resolved, not as spelled: 1200 given as a number merges with "1200"
    assert len(pair_exponents(dirs[:1], merge=[str(earlier)], **dict(kw, m=1200))["runs"]) == 4
    with pytest.raises(ValueError, match="fit_tmin"):
        pair_exponents(dirs[:1], merge=[str(earlier)], **dict(kw, fit_tmin=2e-3))
    res = _cli("exponent")
    assert res.returncode == 2 and "--merge" in res.stderr


def test_exponent_crossings_interpolate_in_log_mu():
    """The viscosity where the seed-mean exponent crosses 1 and 0.5, by linear interpolation
    in log mu between the bracketing groups: exact on a line in log mu (1.6, 0.8, 0.4 at
    1e-5, 1e-4, 1e-3 Pa s: 10^-4.25 and 10^-3.25); with tiny standard errors the 16-84 % band
    closes on it, with larger ones it holds it; one-seed groups and unbracketed levels give none."""
    from gritpy.mixing import exponent_crossings

    def groups(sem, n=3):
        return [dict(viscosity=mu, b_intermediate=dict(n=n, mean=m, sem=sem))
                for mu, m in ((1e-5, 1.6), (1e-4, 0.8), (1e-3, 0.4))]

    c1, c05 = exponent_crossings(groups(1e-9))
    assert c1["mu"] == pytest.approx(10 ** -4.25, rel=1e-9) and c1["bracket"] == pytest.approx([1e-5, 1e-4])
    assert c05["mu"] == pytest.approx(10 ** -3.25, rel=1e-9)
    assert c1["mu_lo"] == pytest.approx(c1["mu"], rel=1e-6) and c1["in_range_share"] == 1
    w1, w05 = exponent_crossings(groups(0.1))
    assert w1["mu_lo"] < w1["mu"] < w1["mu_hi"] and w05["mu_lo"] < w05["mu"] < w05["mu_hi"]
    assert 0.5 < w05["in_range_share"] < 1  # 0.5 is 0.1 from 0.4: some draws of that point lie above it
    wide = exponent_crossings(groups(0.3), levels=(0.5,))[0]  # the last point is often above 0.5
    assert wide["mu"] == pytest.approx(10 ** -3.25, rel=1e-9) and wide["mu_hi"] is None
    assert exponent_crossings(groups(0.1, n=1))[0]["mu"] is None
    assert exponent_crossings(groups(0.1), levels=(2.0,))[0]["mu"] is None


def test_cli_figures_says_which_counts_it_used(runs, tmp_path):
    """Issue 16.4: `figures --n 8000 --m 600` on a cell smaller than the
    thesis' says that 8000 is capped to the cell, that 600 is an absolute
    count, and what the thesis' fractions give instead; `figures` also says
    which frames eq. 6.2 summed (the run writes every 2 ms, coarser than
    the 1 ms camera)."""
    run = runs / "fingers"
    n_total = read_snapshot(str(run / "snap_00000.h5"), velocity=False).n
    assert 600 < n_total < 8000
    r = _cli("figures", run, "-o", tmp_path / "f", "--n", "8000", "--m", "600", "--times", "2")
    assert r.returncode == 0, r.stderr
    auto_n, auto_m = round(8000 / 180000 * n_total), round(600 / 180000 * n_total)
    assert (f"excess path: 8000 requested but the cell holds only {n_total} grains: using all {n_total}; "
            f"the thesis' 8000 are 4.44 % of its 180000 grains; the same fraction of this cell is {auto_n}") in r.stdout
    assert f"pair separation: 600 of {n_total} grains" in r.stdout
    assert f"the same fraction of this cell is {auto_m}" in r.stdout
    assert "coarser than the thesis' camera interval" in r.stdout and "every 2 ms" in r.stdout
    js = json.loads((tmp_path / "f" / "figures.json").read_text())
    assert js["excess"]["runs"][0]["count"] == dict(count=n_total, requested="8000", total=n_total, rule="capped")
    assert js["pairs"]["runs"][0]["count"]["count"] == 600
    # the default scales both counts to the cell and prints them
    r = _cli("figures", run, "-o", tmp_path / "g", "--times", "2")
    assert f"excess path: {auto_n} of {n_total} grains" in r.stdout
    assert f"pair separation: {auto_m} of {n_total} grains" in r.stdout


def test_default_pair_separation_is_the_mean_pair_distance(runs, tmp_path):
    """Issue 16.3: the thesis' Delta d, <|r_ij(t)|>, is the default of every
    entry point (library, figures, command line), and `pairs` reports the
    other readings beside it."""
    import inspect

    from gritpy import figures, mixing
    from gritpy.cli import build_parser

    for f in (mixing.pair_separation, figures.pair_analysis, figures.pair_exponents, figures.make_figures):
        assert inspect.signature(f).parameters["kind"].default == "mean", f.__name__
    ap = build_parser()
    for cmd in (["pairs", "r", "-o", "x"], ["mixing", "r"], ["figures", "r", "-o", "x"], ["exponent", "r"]):
        assert ap.parse_args(cmd).kind == "mean", cmd
    r = _cli("pairs", runs / "fingers", "-o", tmp_path / "p.png", "--json", tmp_path / "p.json")
    assert r.returncode == 0, r.stderr
    pr = json.loads((tmp_path / "p.json").read_text())["runs"][0]
    assert pr["kind"] == "mean" and {"b"} <= set(pr["fits"]["vector"]) and {"b"} <= set(pr["fits"]["mean"])
    line = [ln for ln in r.stdout.splitlines() if "<- default" in ln]
    assert len(line) == 1 and line[0].strip().startswith("mean ")


def test_cli_contrast(runs, tmp_path):
    """gritpy contrast: the packing falls as a whole (the fingers' fall of 1.5-3.2 mm in 20 ms
    takes it below its lowest grain at release), so grains leave it, the printed rows are those
    of the fallen fractions reached, and the fallen grains sit at about the packing's density"""
    run = runs / "fingers"
    r = _cli("contrast", run, "-o", tmp_path / "c.png", "--json", tmp_path / "c.json", "--at", "0.01", "0.1", "2")
    assert r.returncode == 0, r.stderr
    c = json.loads((tmp_path / "c.json").read_text())["runs"][0]
    assert c["fallen_fraction"][0] == 0 and c["fallen_fraction"][-1] > 0.1
    assert [w["fraction"] for w in c["rows"]] == [0.01, 0.1]  # 2 (all grains, and more) is never reached
    assert sum(1 for ln in r.stdout.splitlines() if ln.startswith("fingers | ")) == 2
    assert 0.5 < c["rows"][1]["finger_density"] < 1.5
    r = _cli("contrast", run, "-o", tmp_path / "c.png", "--every", "0")
    assert r.returncode != 0 and "--every must be >= 1" in r.stderr
