"""CIV (thesis eqs 3.1-3.7): integer shifts, sub-pixel shifts, rotation,
running weighted average, and the check against a synthetic simulation."""

import os
import subprocess
import sys

import numpy as np
import pytest

from gritpy.civ import _fit3, box_sum, civ, civ_vs_simulation
from gritpy.io import write_image
from gritpy.synthetic import Texture, cellular_displacement, write_pair

PYDIR = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MU, AMP = 128.0, 40.0  # grey mean and amplitude of the synthetic textures


def test_box_sum_matches_loops():
    rng = np.random.default_rng(0)
    a = rng.random((23, 19))
    for n in (1, 2, 7, 13):
        ref = np.array([[a[r:r + n, c:c + n].sum() for c in range(19 - n + 1)] for r in range(23 - n + 1)])
        np.testing.assert_allclose(box_sum(a, n), ref, rtol=1e-13, atol=1e-13)


@pytest.mark.parametrize("shift", [(3, -5), (-6, 6), (0, 0), (1, 2)])
@pytest.mark.parametrize("kw", [dict(), dict(stride=3), dict(subtract_mean=True)])
def test_integer_shift_exact(shift, kw):
    """White-noise picture moved by (columns, rows) = shift: every zone whose
    whole search area lies in the picture finds the shift exactly."""
    rng = np.random.default_rng(1)
    big = rng.integers(0, 256, (120 + 20, 90 + 20)).astype(np.uint8)
    dc, dr = shift
    a = big[10:-10, 10:-10]
    b = big[10 - dr:big.shape[0] - 10 - dr, 10 - dc:big.shape[1] - 10 - dc]  # b[r, c] = a[r - dr, c - dc]
    res = civ(a, b, **kw)
    i, L = 3, 6
    inner_r = (res.rows >= i + L) & (res.rows < a.shape[0] - i - L)
    inner_c = (res.cols >= i + L) & (res.cols < a.shape[1] - i - L)
    m = np.ix_(inner_r, inner_c)
    assert np.all(res.dx[m] == dc) and np.all(res.dy[m] == -dr)  # dy is "up"
    # the weighted average of a constant field is that constant (windows
    # that reach no zone outside the interior)
    h = 3 // res.params["stride"]
    mi = np.ix_(np.flatnonzero(inner_r)[h:len(np.flatnonzero(inner_r)) - h],
                np.flatnonzero(inner_c)[h:len(np.flatnonzero(inner_c)) - h])
    np.testing.assert_allclose(res.dx_fa[mi], dc, atol=1e-12)
    np.testing.assert_allclose(res.dy_fa[mi], -dr, atol=1e-12)
    if kw.get("norm", "zone") == "zone" and not kw.get("subtract_mean"):
        # Cauchy-Schwarz: C <= 1, so w = 1/(3 - 2C) in [1/3, 1]
        assert np.nanmax(res.cmax) <= 1 + 1e-12
        w = res.weight[res.valid]
        assert w.min() >= 1 / 3 - 1e-12 and w.max() <= 1 + 1e-12
        np.testing.assert_allclose(res.cmax[m], 1.0, atol=1e-12)  # identical zones


def _direct_c(a, b, r, c, dr, dc, norm, i=3):
    """C of eqs. 3.1-3.4 for one centre and one shift, by explicit sums."""
    za = a[r - i:r + i + 1, c - i:c + i + 1]
    zb = b[r + dr - i:r + dr + i + 1, c + dc - i:c + dc + i + 1]
    if norm == "zone":
        return np.sum(za * zb) / np.sqrt(np.sum(za ** 2) * np.sum(zb ** 2))

    def local(img, y, x):  # sqrt of the zone sum of squares centred at (y, x), truncated at edges
        z = img[max(0, y - i):y + i + 1, max(0, x - i):x + i + 1]
        return np.sqrt(np.sum(z ** 2))

    tot = 0.0
    for m in range(-i, i + 1):
        for n in range(-i, i + 1):
            y, x = r + m, c + n
            tot += a[y, x] / local(a, y, x) * b[y + dr, x + dc] / local(b, y + dr, x + dc)
    return tot


@pytest.mark.parametrize("norm", ["zone", "pixel"])
def test_cmax_and_shift_match_direct_sums(norm):
    """Cmax and the arg-max shift at some centres equal a brute-force
    evaluation of eqs 3.1-3.5 (both readings of eq 3.3)."""
    rng = np.random.default_rng(4)
    a = rng.random((40, 36)) * 255
    b = np.roll(a, (2, -1), axis=(0, 1)) + rng.random((40, 36)) * 60  # shifted and noisy
    res = civ(a, b, norm=norm)
    for r, c in ((9, 9), (20, 17), (30, 26), (3, 3), (36, 32)):
        best, arg = -np.inf, None
        for dr in range(-6, 7):
            for dc in range(-6, 7):
                if not (3 <= r + dr < 40 - 3 and 3 <= c + dc < 36 - 3):
                    continue  # zone of B would leave the picture
                v = _direct_c(a, b, r, c, dr, dc, norm)
                if v > best + 1e-12 or (abs(v - best) <= 1e-12 and dr * dr + dc * dc < arg[0] ** 2 + arg[1] ** 2):
                    best, arg = v, (dr, dc)
        k, l = r - 3, c - 3  # index in the result (stride 1, centres start at i)
        assert res.cmax[k, l] == pytest.approx(best, rel=1e-12)
        assert (-res.dy[k, l], res.dx[k, l]) == arg


def test_weighted_running_average_is_eq_3_6():
    """dx_fa at a point = sum(w dx)/sum(w) over the window around it."""
    rng = np.random.default_rng(2)
    a = rng.random((60, 50)) * 255
    b = rng.random((60, 50)) * 255  # unrelated pictures: a noisy field
    for window in (7, 13):
        res = civ(a, b, window=window)
        h = window // 2
        for (r, c) in ((20, 20), (30, 15), (0, 0), (res.dx.shape[0] - 1, 5)):
            r0, r1 = max(0, r - h), min(res.dx.shape[0], r + h + 1)
            c0, c1 = max(0, c - h), min(res.dx.shape[1], c + h + 1)
            w = res.weight[r0:r1, c0:c1]
            for raw, fa in ((res.dx, res.dx_fa), (res.dy, res.dy_fa)):
                v = raw[r0:r1, c0:c1]
                expect = np.nansum(w * np.nan_to_num(v)) / w.sum()
                assert fa[r, c] == pytest.approx(expect, rel=1e-12, abs=1e-12)


def test_flat_zones_are_invalid():
    a = np.full((40, 40), 200.0)
    a[:, 20:] = np.random.default_rng(3).random((40, 20)) * 255
    res = civ(a, a)
    flat = res.cols + 3 < 20  # zones entirely in the uniform half
    assert np.all(np.isnan(res.dx[:, flat])) and np.all(res.weight[:, flat] == 0)
    tex = res.cols - 3 >= 20
    assert np.all(res.dx[:, tex] == 0)


def _model_bias(tex, dc, dr, method):
    """Error of the 3-point fit applied to the *expected* correlation of the
    texture, C(s) = (MU^2 + AMP^2 R(s)) / (MU^2 + AMP^2) with R the exact
    autocorrelation, at the integer peak: the deterministic part of the
    sub-pixel error (peak locking).  Returns (bias_col, bias_row)."""
    kc, kr = round(dc), round(dr)

    def C(sx, sy):
        return (MU ** 2 + AMP ** 2 * tex.autocorrelation(sx, sy)) / (MU ** 2 + AMP ** 2)

    cx = [C(kc + j - dc, kr - dr) for j in (-1, 0, 1)]
    cy = [C(kc - dc, kr + j - dr) for j in (-1, 0, 1)]
    return (kc + float(_fit3(*map(np.asarray, cx), method)) - dc,
            kr + float(_fit3(*map(np.asarray, cy), method)) - dr)


def _block_se(err, block):
    """Standard error of the mean of a field whose errors are correlated
    over ``block`` x ``block`` points: std / sqrt(number of blocks)."""
    n_blocks = err.size / block ** 2
    return err.std() / np.sqrt(n_blocks)


@pytest.mark.parametrize("method", ["parabolic", "gaussian"])
@pytest.mark.parametrize("shift", [(2.3, -1.7), (-0.8, 3.25)])
def test_subpixel_shift(method, shift):
    """Sub-pixel shift of an alias-free texture evaluated exactly at the
    moved coordinates, so the pictures carry no interpolation error.  The
    mean error must equal the fit's peak-locking bias computed from the
    texture's exact autocorrelation (a few 0.01 px) within 4 standard errors
    (zone errors correlated over 2i+1 + 6 sigma = 13 px blocks), and the
    sub-pixel estimate must beat the integer one."""
    tex = Texture(sigma=1.0, seed=5)
    dc, dr = shift
    shape = (160, 160)
    a = tex.picture(shape, MU, AMP)
    b = tex.picture(shape, MU, AMP, shift=(dc, dr))
    res = civ(a, b, subpixel=method)
    res_int = civ(a, b)
    m = (slice(6, -6), slice(6, -6))  # search area inside the picture
    ex = res.dx[m] - dc
    er = -res.dy[m] - dr
    bias_c, bias_r = _model_bias(tex, dc, dr, method)
    assert max(abs(bias_c), abs(bias_r)) < 0.1  # the model itself: well below 0.5 px
    for err, bias in ((ex, bias_c), (er, bias_r)):
        se = _block_se(err, 13)
        assert abs(err.mean() - bias) < 4 * se, (err.mean(), bias, se)
    rms_sub = np.sqrt(np.mean(ex ** 2 + er ** 2))
    rms_int = np.sqrt(np.mean((res_int.dx[m] - dc) ** 2 + (-res_int.dy[m] - dr) ** 2))
    assert rms_sub < rms_int


def test_solid_body_rotation():
    """Texture rotated by theta about the picture centre (exact evaluation).
    sin(theta) from least squares, sum(X dy - Y dx) / sum(X^2 + Y^2), is exact
    for a rigid rotation; the tolerance is the largest peak-locking bias B of
    the fit (from the texture's autocorrelation, over all fractional
    displacements) propagated through that formula, B sum(|X|+|Y|)/sum(r^2),
    plus 4 block standard errors of the estimate."""
    theta = 0.015
    tex = Texture(sigma=1.0, seed=7)
    shape = (200, 200)
    r, c = np.mgrid[0:shape[0], 0:shape[1]].astype(float)
    c0, r0 = (shape[1] - 1) / 2, (shape[0] - 1) / 2
    X, Y = c - c0, -(r - r0)
    ct, st = np.cos(theta), np.sin(theta)
    Xs, Ys = ct * X + st * Y, -st * X + ct * Y  # R^-1 x: content at x came from there
    a = MU + AMP * tex(c, r)
    b = MU + AMP * tex(Xs + c0, r0 - Ys)
    res = civ(a, b, subpixel="parabolic", stride=2)
    keep_r = (res.rows >= 9) & (res.rows < shape[0] - 9)
    keep_c = (res.cols >= 9) & (res.cols < shape[1] - 9)
    Xc, Yc = np.meshgrid(res.cols[keep_c] - c0, -(res.rows[keep_r] - r0))
    dx = res.dx[np.ix_(keep_r, keep_c)]
    dy = res.dy[np.ix_(keep_r, keep_c)]
    assert np.all(np.isfinite(dx))
    r2 = np.sum(Xc ** 2 + Yc ** 2)
    sin_est = np.sum(Xc * dy - Yc * dx) / r2
    # truth and errors
    ux, uy = (ct - 1) * Xc - st * Yc, st * Xc + (ct - 1) * Yc
    q = Xc * (dy - uy) - Yc * (dx - ux)
    blk = 13 // 2 + 1  # 13 px blocks on the stride-2 grid
    nb0, nb1 = q.shape[0] // blk, q.shape[1] // blk
    sums = q[:nb0 * blk, :nb1 * blk].reshape(nb0, blk, nb1, blk).sum(axis=(1, 3))
    se = np.sqrt(np.sum((sums - sums.mean()) ** 2)) / r2
    fr = np.linspace(-0.5, 0.5, 21)[1:-1]  # open interval: at +-0.5 the integer peak is a tie
    B = max(max(abs(v) for v in _model_bias(tex, fx, fy, "parabolic")) for fx in fr for fy in fr)
    tol = B * np.sum(np.abs(Xc) + np.abs(Yc)) / r2 + 4 * se
    assert abs(sin_est - st) < tol, (np.arcsin(sin_est), theta, tol)
    assert tol < 0.1 * st  # the test is sharp: better than 10 % of the angle


def test_civ_vs_simulation_synthetic(tmp_path):
    """Synthetic snapshot pair in the grit format: a disordered packing
    moved by a smooth cellular field (1 d amplitude) plus a 2 d drift.
    Bound: an estimate whose error is within the +-0.5 px box of the
    integer grid (no false peaks) errs in direction by at most
    asin(e_max/|u|), e_max = half the pixel diagonal; alpha must stay below
    the mean of that bound over the compared points."""
    d = 140e-6
    pa, pb = write_pair(str(tmp_path), cellular_displacement(1.0 * d, 2.0 * d, 0.005),
                        cell_width=0.0125, cell_height=0.02, bottom=0.0)
    r = civ_vs_simulation(pa, pb, width=128, height=256, supersample=4, stride=1)
    sel = r["selected"]
    assert r["n_points"] > 10_000
    sx, sy = r["pixel_size"]
    umag = np.hypot(r["sim_dx"] * sx, r["sim_dy"] * sy)[sel]
    assert np.all(umag >= 0.9 * d - 1e-12) and np.all(umag <= 3.2 * d + 1e-12)
    bound = np.degrees(np.arcsin(np.minimum(1.0, 0.5 * np.hypot(sx, sy) / umag))).mean()
    assert r["alpha_deg"] < bound, (r["alpha_deg"], bound)
    # magnitudes: median ratio within the same relative error box
    assert abs(r["magnitude_ratio_median"] - 1) < 0.5 * np.hypot(sx, sy) / np.median(umag)


def test_cli_civ_png_and_h5(tmp_path):
    tex = Texture(sigma=1.0, seed=9)
    a = np.clip(tex.picture((80, 60), MU, AMP), 0, 255).astype(np.uint8)
    b = np.clip(tex.picture((80, 60), MU, AMP, shift=(2, -3)), 0, 255).astype(np.uint8)
    write_image(tmp_path / "a.png", a)
    write_image(tmp_path / "b.png", b)
    env = dict(os.environ, PYTHONPATH=PYDIR)
    run = lambda *args: subprocess.run([sys.executable, "-m", "gritpy", *map(str, args)], capture_output=True,
                                       text=True, env=env)
    r = run("civ", tmp_path / "a.png", tmp_path / "b.png", "-o", tmp_path / "f.npz", "--plot", tmp_path / "q.png")
    assert r.returncode == 0, r.stderr
    f = np.load(tmp_path / "f.npz")
    inner = (slice(6, -6), slice(6, -6))
    assert np.median(f["dx"][inner]) == 2 and np.median(f["dy"][inner]) == 3
    assert os.path.getsize(tmp_path / "q.png") > 1000
    d = 140e-6
    pa, pb = write_pair(str(tmp_path / "pair"), cellular_displacement(0.0, 2.0 * d, 0.005),
                        cell_width=0.005, cell_height=0.008, bottom=0.0)
    r = run("civ", pa, pb, "-o", tmp_path / "g.npz", "--width", "51", "--height", "102", "--stride", "2")
    assert r.returncode == 0, r.stderr
    r = run("civ-check", pa, pb, "--width", "51", "--height", "102", "--json", tmp_path / "c.json")
    assert r.returncode == 0, r.stderr
    assert '"alpha_deg"' in r.stdout
