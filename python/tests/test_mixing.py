"""Mixing measures: excess path length (eq 6.2), pair separation, power-law fits."""

import numpy as np
import pytest

from gritpy.io import read_series
from gritpy.mixing import excess_path_length, fit_power_law, lowest, pair_separation
from gritpy.synthetic import packing, write_run

D = 140e-6


def test_excess_path_straight_fall_is_zero_and_zigzag_known():
    rng = np.random.default_rng(0)
    n, T = 500, 21
    p0 = np.column_stack([rng.uniform(0, 0.01, n), rng.uniform(0.01, 0.02, n)])
    t = np.linspace(0, 0.1, T)
    # all grains fall straight at the same speed: path = drop, excess = 0
    pos = p0[None] + t[:, None, None] * np.array([0.0, -0.05])
    r = excess_path_length(t, pos, n=200)
    np.testing.assert_allclose(r["excess"], 0.0, atol=1e-15)
    np.testing.assert_allclose(r["drop"], 0.05 * t, rtol=1e-12)
    # zig-zag: each step moves (+-a, -b): path per step sqrt(a^2+b^2), drop b per step
    a, b = 3e-5, 4e-5
    sign = np.where(np.arange(T) % 2 == 0, 0.0, 1.0)
    pos = p0[None] + np.stack([a * sign, -b * np.arange(T)], axis=-1)[:, None, :]
    r = excess_path_length(t, pos, n=n)
    s = np.arange(T)
    np.testing.assert_allclose(r["path"], 5e-5 * s, rtol=1e-12)
    com_drop = np.hypot(a * sign, b * s)
    # round-off: positions ~ 0.02 m carry ~4e-18 m of error each
    np.testing.assert_allclose(r["excess"], 5e-5 * s - com_drop, rtol=1e-10, atol=1e-16)


def test_excess_path_uses_lowest_grains_and_mass_weights():
    p0 = np.array([[0.0, 0.03], [0.0, 0.01], [0.0, 0.02]])
    assert list(lowest(p0, 2)) == [1, 2]
    t = np.array([0.0, 1.0])
    pos = np.stack([p0, p0 + np.array([[0, 0], [0, -1e-3], [0, -3e-3]])])
    rad = np.array([1.0, 1.0, 2.0])
    r = excess_path_length(t, pos, n=2, radius=rad)
    # centre of mass of grains 1 (weight 1) and 2 (weight 4) drops (1e-3 + 4*3e-3)/5
    assert r["drop"][1] == pytest.approx(13e-3 / 5)
    assert r["path"][1] == pytest.approx(2e-3)


def _fit_tolerance(t, sigma):
    """4 standard errors of b for independent log-normal noise sigma: the
    least-squares slope has se = sigma / sqrt(sum (log t - <log t>)^2)."""
    x = np.log(t)
    return 4 * sigma / np.sqrt(np.sum((x - x.mean()) ** 2))


@pytest.mark.parametrize("b", [0.5, 1.0, 1.5])
def test_pair_separation_recovers_exponent(b):
    """Grains start on a packing and move by c_i t^b (1 + eps(t)): every
    pair vector changes by (c_i - c_j) t^b (1 + eps), so Delta d = a t^b (1 +
    eps) with eps ~ N(0, sigma) shared by all pairs at time t.  The fitted b
    must be within 4 standard errors (derived from sigma) of the truth, and
    the standard error reported from the residuals must agree with the
    derived one (chi distribution with n - 2 dof: within a factor 2)."""
    rng = np.random.default_rng(int(10 * b))
    pos0, rad, _, _ = packing(0.01, 0.02, D, bottom=0.01, seed=1)
    t = np.geomspace(1e-3, 1e-1, 30)
    tt = np.concatenate([[0.0], t])
    sigma = 0.03
    eps = np.concatenate([[0.0], rng.normal(0, sigma, t.size)])
    c = rng.normal(0, 1e-3, pos0.shape)  # m / s^b
    pos = pos0[None] + (tt ** b * (1 + eps))[:, None, None] * c[None]
    r = pair_separation(tt, pos, m=600, diameter=D)
    assert r["n_pairs"] > 600 and r["n_frames_used"] == tt.size
    fit = fit_power_law(r["t"], r["dd"])
    assert fit.n == t.size
    se_true = _fit_tolerance(t, sigma) / 4
    assert abs(fit.b - b) < 4 * se_true
    assert 0.5 < fit.se_b / se_true < 2.0
    # pair selection: all pairs closer than 2 d at t = 0, none farther
    p = pos[0]
    d0 = np.linalg.norm(p[r["pairs"][:, 0]] - p[r["pairs"][:, 1]], axis=1)
    assert np.all(d0 < 2 * D)
    sel = lowest(p, 600)
    dd = np.linalg.norm(p[sel][:, None] - p[sel][None], axis=2)
    assert r["n_pairs"] == np.sum(np.triu(dd < 2 * D, 1))


def test_fit_window_and_crossover():
    """Delta d = t^0.5 below t = 0.01, continuous t^1.5 above: fits over each
    window recover each exponent (no noise: round-off only)."""
    t = np.geomspace(1e-4, 1, 41)
    tc = 1e-2
    y = np.where(t < tc, t ** 0.5, tc ** 0.5 * (t / tc) ** 1.5)
    lo = fit_power_law(t, y, tmax=tc)
    hi = fit_power_law(t, y, tmin=tc)
    assert lo.b == pytest.approx(0.5, abs=1e-10) and hi.b == pytest.approx(1.5, abs=1e-10)
    assert lo.se_b < 1e-8
    with pytest.raises(ValueError):
        fit_power_law(t, y, tmin=0.5, tmax=0.6)


def test_pair_separation_stops_near_bottom(tmp_path):
    """Grains fall at 0.1 m/s from 1 cm: the analysis stops before the first
    frame in which a grain of the set is within 10 d of the bottom; also
    read through the grit-format files."""
    times = np.linspace(0, 0.1, 21)
    fall = lambda p0, tt: p0[None] + tt[:, None, None] * np.array([0.0, -0.1])
    write_run(str(tmp_path), fall, times, bottom=0.01)
    ser = read_series(str(tmp_path))
    r = pair_separation(ser, m=600)
    ymin = ser.position[:, lowest(ser.position[0], 600), 1].min(axis=1)
    first_bad = int(np.argmax(ymin < 10 * D))
    assert r["n_frames_used"] == first_bad and r["stop_time"] == pytest.approx(times[first_bad])
    assert np.all(ymin[:first_bad] >= 10 * D)
    np.testing.assert_allclose(r["dd"], 0.0, atol=1e-15)  # rigid fall: no separation
    ex = excess_path_length(ser, n=1000)
    np.testing.assert_allclose(ex["excess"], 0.0, atol=1e-12)
