"""Figures and the analysis subcommands on synthetic grit-format runs."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from gritpy.figures import make_figures, velocity_grid
from gritpy.io import read_snapshot
from gritpy.synthetic import write_run

PYDIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
D = 140e-6


def _power_run(path, b, seed):
    """Grains move by c_i t^b from a packing 1 cm above the bottom: pair
    separation exactly proportional to t^b."""
    rng = np.random.default_rng(seed)
    times = np.concatenate([[0.0], np.geomspace(1e-3, 2e-2, 12)])

    def traj(p0, tt):
        c = rng.normal(0.0, 2e-3, p0.shape) + np.array([0.0, -5e-3])
        return p0[None] + (tt ** b)[:, None, None] * c[None]

    write_run(str(path), traj, times, bottom=0.01, with_fields=True, seed=seed)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    base = tmp_path_factory.mktemp("runs")
    _power_run(base / "ballistic", 1.0, 1)
    _power_run(base / "diffusive", 0.5, 2)
    return base


def test_make_figures(runs, tmp_path):
    out = tmp_path / "figs"
    s = make_figures([str(runs / "ballistic"), str(runs / "diffusive")], str(out), n_lowest=2000, n_times=3)
    for name in ("autocorr_ballistic.png", "autocorr_diffusive.png", "excess_path.png", "pair_separation.png",
                 "figures.json"):
        assert os.path.getsize(out / name) > 1000, name
    fits = {r["label"]: r["fit"] for r in s["runs"]}
    # exact power laws: exponents to round-off
    assert fits["ballistic"]["b"] == pytest.approx(1.0, abs=1e-9)
    assert fits["diffusive"]["b"] == pytest.approx(0.5, abs=1e-9)
    with open(out / "figures.json") as fh:
        assert json.load(fh)["runs"][0]["n_pairs"] == s["runs"][0]["n_pairs"]


def test_velocity_grid_bins_grain_velocities(runs):
    snap = read_snapshot(str(runs / "ballistic" / "snap_00003.h5"))
    ux, uy, (hx, hy) = velocity_grid(snap, 2.5)
    assert hx == pytest.approx(snap.cell_width / round(snap.cell_width / (2.5 * D)))
    # mean of the binned field (weighted by counts) = mean grain velocity
    from gritpy.stats import bin_grains
    _, cnt = bin_grains(snap.position, None, snap.cell_width, snap.cell_height, ux.shape[1], ux.shape[0])
    ok = cnt > 0
    assert np.sum(ux[ok] * cnt[ok]) / cnt.sum() == pytest.approx(snap.velocity[:, 0].mean(), rel=1e-9)


def _cli(*args):
    env = dict(os.environ, PYTHONPATH=PYDIR)
    return subprocess.run([sys.executable, "-m", "gritpy", *map(str, args)], capture_output=True, text=True,
                          env=env)


def test_cli_figures_mixing_stats_info(runs, tmp_path):
    r = _cli("figures", runs / "ballistic", runs / "diffusive", "-o", tmp_path / "f", "--n", "1500",
             "--times", "2", "--fit-tmin", "2e-3")
    assert r.returncode == 0, r.stderr
    assert "b = 1.000" in r.stdout and "b = 0.500" in r.stdout
    r = _cli("mixing", runs / "diffusive", "--n", "1500", "--json", tmp_path / "m.json")
    assert r.returncode == 0, r.stderr
    m = json.loads((tmp_path / "m.json").read_text())
    assert m["fit"]["b"] == pytest.approx(0.5, abs=1e-9) and m["n_lowest"] == 1500
    r = _cli("stats", runs / "ballistic" / "snap_00005.h5", "--plot", tmp_path / "s.png", "--json",
             tmp_path / "s.json")
    assert r.returncode == 0, r.stderr
    st = json.loads((tmp_path / "s.json").read_text())
    assert "fields_solid_fraction" in st  # the run carries /fields
    assert st["n_grains"] > 1000
    for name in ("solid_fraction", "vx", "vy"):
        assert np.isfinite(st[name]["k_dominant_x"]) and np.isfinite(st[name]["k_dominant_radial"]), name
    r = _cli("info", runs / "ballistic")
    assert r.returncode == 0 and "13 snapshots" in r.stdout and "fields" in r.stdout
    r = _cli("animate", runs / "ballistic", "-o", tmp_path / "a.gif", "--every", "4", "--width", "32",
             "--height", "64")
    assert r.returncode == 0, r.stderr
    r = _cli("synth", tmp_path / "syn", "--kind", "pair", "--width-cm", "0.5", "--height-cm", "0.8",
             "--bottom-cm", "0.2")
    assert r.returncode == 0 and os.path.exists(tmp_path / "syn" / "snap_00001.h5")
