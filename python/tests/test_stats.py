"""Statistics: eq 6.1 autocorrelation (FFT vs direct sums), spectra, histograms, binning."""

import numpy as np
import pytest

from gritpy.stats import (area_fraction, autocorrelation_2d, autocorrelation_2d_direct, bin_grains,
                          dominant_wavenumber, mean_wavenumber, power_spectrum_radial, power_spectrum_x,
                          velocity_histogram)


@pytest.mark.parametrize("shape", [(7, 5), (12, 16), (9, 1)])
def test_autocorrelation_fft_equals_direct(shape):
    rng = np.random.default_rng(sum(shape))
    u = rng.normal(size=shape) + np.linspace(0, 3, shape[1])[None, :]
    fft = autocorrelation_2d(u)
    ref = autocorrelation_2d_direct(u)
    assert fft.shape == (2 * shape[0] - 1, 2 * shape[1] - 1)
    # round-off only: relative to the largest value (C(0) = 1)
    assert np.max(np.abs(fft - ref)) < 1e-12
    assert fft[shape[0] - 1, shape[1] - 1] == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(fft, fft[::-1, ::-1], atol=1e-13)  # C(d) = C(-d)


def test_autocorrelation_with_missing_points():
    rng = np.random.default_rng(1)
    u = rng.normal(size=(10, 8))
    u[2:4, 3:6] = np.nan  # empty bins
    fft = autocorrelation_2d(u)
    ref = autocorrelation_2d_direct(u)
    assert np.max(np.abs(fft - ref)) < 1e-12
    # explicit formula at one lag, skipping absent points
    m = np.nanmean(u)
    f = np.where(np.isfinite(u), u - m, 0.0)
    di, dj = 2, -3
    num = sum(f[j, i] * f[j + dj, i + di] for j in range(10) for i in range(8)
              if 0 <= j + dj < 10 and 0 <= i + di < 8)
    assert fft[9 + dj, 7 + di] == pytest.approx(num / np.sum(f * f), rel=1e-12)


def test_autocorrelation_not_periodic():
    """A field periodic across the cell width must not correlate with
    itself across the boundary (zero padding): C at lag nx-1 uses one
    column pair only."""
    nx = 16
    u = np.tile(np.cos(2 * np.pi * np.arange(nx) / nx), (4, 1))
    C = autocorrelation_2d(u)
    f = u - u.mean()
    expect = np.sum(f[:, :1] * f[:, nx - 1:]) / np.sum(f * f)  # only column 0 with column nx-1
    assert C[3, nx - 1 + nx - 1] == pytest.approx(expect, abs=1e-13)


def test_dominant_wavenumber_of_fingers():
    """Solid fraction with 6 fingers across a 5 cm cell: k = 2 pi 6 / W."""
    W, nx, ny = 0.05, 200, 50
    x = (np.arange(nx) + 0.5) * W / nx
    field = 0.5 + 0.3 * np.cos(2 * np.pi * 6 * x / W)[None, :] + 0.01 * np.random.default_rng(0).normal(size=(ny, nx))
    k, P = power_spectrum_x(field, W / nx)
    kd, lam = dominant_wavenumber(k, P)
    assert kd == pytest.approx(2 * np.pi * 6 / W, rel=1e-12)
    assert lam == pytest.approx(W / 6, rel=1e-12)
    # Parseval: mean power over k of the row spectrum = row variance
    f = field - field.mean(axis=1, keepdims=True)
    full = np.mean(np.abs(np.fft.fft(f, axis=1)) ** 2, axis=0) / nx
    assert np.sum(full) / nx == pytest.approx(np.mean(f ** 2), rel=1e-12)
    # empty rows (NaN, e.g. bins without grains) are left out
    k2, P2 = power_spectrum_x(np.vstack([field, np.full((3, nx), np.nan)]), W / nx)
    np.testing.assert_allclose(P2, P, rtol=1e-12)
    kr, Pr = power_spectrum_radial(field, W / nx, W / nx)
    kdr, _ = dominant_wavenumber(kr, Pr)
    dk = kr[1] - kr[0]
    assert abs(kdr - 2 * np.pi * 6 / W) <= dk  # within one radial bin


def test_velocity_histogram_and_binning():
    rng = np.random.default_rng(2)
    v = rng.normal(0.0, 0.1, (20000, 2)) + [0.0, -0.3]
    h = velocity_histogram(v, bins=80, vrange=(-1, 1))
    e = h["edges"]
    assert np.sum(h["vx"] * np.diff(e)) == pytest.approx(1.0)
    np.testing.assert_allclose(h["mean"], v.mean(axis=0))
    centres = 0.5 * (e[1:] + e[:-1])
    assert centres[np.argmax(h["vy"])] == pytest.approx(-0.3, abs=2 * (e[1] - e[0]))
    pos = np.array([[0.1, 0.1], [0.15, 0.12], [0.9, 0.9]])
    vals = np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]])
    mean, cnt = bin_grains(pos, vals, 1.0, 1.0, 2, 2)
    np.testing.assert_array_equal(cnt, [[2, 0], [0, 1]])  # row 0 = bottom
    np.testing.assert_allclose(mean[0, 0], [2.0, 3.0])
    np.testing.assert_allclose(mean[1, 1], [5.0, 6.0])
    assert np.all(np.isnan(mean[0, 1]))
    phi = area_fraction(pos, np.full(3, 0.1), 1.0, 1.0, 2, 2)
    assert phi[0, 0] == pytest.approx(2 * np.pi * 0.01 / 0.25)


def test_mean_wavenumber():
    """Spectral centroid: one cosine of m periods across the row puts all
    the power (k > 0) in bin m, so k_mean = 2 pi m / W exactly; two
    cosines of equal amplitude give the mean of their wave numbers; no
    power gives NaN."""
    W, nx = 0.01, 128
    x = (np.arange(nx) + 0.5) * W / nx
    k, P = power_spectrum_x(np.cos(2 * np.pi * 5 * x / W)[None, :], W / nx)
    assert mean_wavenumber(k, P) == pytest.approx(2 * np.pi * 5 / W, rel=1e-9)
    f = np.cos(2 * np.pi * 3 * x / W) + np.cos(2 * np.pi * 9 * x / W)
    k, P = power_spectrum_x(f[None, :], W / nx)
    assert mean_wavenumber(k, P) == pytest.approx(2 * np.pi * 6 / W, rel=1e-9)
    assert np.isnan(mean_wavenumber(k, np.zeros_like(P)))
