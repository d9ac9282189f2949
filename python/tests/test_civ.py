"""CIV.  The thesis' method (eqs 3.1-3.7): integer shifts, sub-pixel
shifts, rotation, running weighted average.  The multipass default: its
correlations against direct sums, the normalised median test, known fields
(uniform shift, rotation, shear) on alias-free textures with the bias
predicted by the B-spline interpolation theory and on particle images,
masking, the frame-spacing warnings, the check against a synthetic
simulation, the command line, and (when installed) OpenPIV."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from gritpy.civ import (_fft_pass, _fit3, _same_window_pass, box_sum, civ, civ_thesis, civ_vs_simulation,
                        normalized_median_test, spacing_advice)
from gritpy.io import write_image
from gritpy.synthetic import Texture, affine_mapping, cellular_displacement, particle_images, write_pair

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
    res = civ_thesis(a, b, **kw)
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
    res = civ_thesis(a, b, norm=norm)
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
        res = civ_thesis(a, b, window=window)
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
    res = civ_thesis(a, a)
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
    res = civ_thesis(a, b, subpixel=method)
    res_int = civ_thesis(a, b)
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
    res = civ_thesis(a, b, subpixel="parabolic", stride=2)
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
    the mean of that bound over the compared points, for both methods (the
    thesis' integer peaks are within that box by construction; the
    multipass estimate is sub-pixel), and the multipass alpha below the
    thesis' on the same pictures."""
    d = 140e-6
    pa, pb = write_pair(str(tmp_path), cellular_displacement(1.0 * d, 2.0 * d, 0.005),
                        cell_width=0.0125, cell_height=0.02, bottom=0.0)
    alpha = {}
    for method in ("thesis", "multipass"):
        r = civ_vs_simulation(pa, pb, width=128, height=256, supersample=4, method=method)
        sel = r["selected"]
        assert r["n_points"] > 10_000
        sx, sy = r["pixel_size"]
        umag = np.hypot(r["sim_dx"] * sx, r["sim_dy"] * sy)[sel]
        assert np.all(umag >= 0.9 * d - 1e-12) and np.all(umag <= 3.2 * d + 1e-12)
        bound = np.degrees(np.arcsin(np.minimum(1.0, 0.5 * np.hypot(sx, sy) / umag))).mean()
        assert r["alpha_deg"] < bound, (method, r["alpha_deg"], bound)
        assert r["alpha_interior_deg"] < bound, (method, r["alpha_interior_deg"], bound)
        # magnitudes: median ratio within the same relative error box
        assert abs(r["magnitude_ratio_median"] - 1) < 0.5 * np.hypot(sx, sy) / np.median(umag)
        alpha[method] = r["alpha_deg"]
        if method == "multipass":  # 1-3 d, <= 4.3 px: well inside its 10 px search
            assert r["spacing"]["warnings"] == []
    assert alpha["multipass"] < alpha["thesis"], alpha


def test_cli_civ_png_and_h5(tmp_path):
    tex = Texture(sigma=1.0, seed=9)
    a = np.clip(tex.picture((80, 60), MU, AMP), 0, 255).astype(np.uint8)
    b = np.clip(tex.picture((80, 60), MU, AMP, shift=(2, -3)), 0, 255).astype(np.uint8)
    write_image(tmp_path / "a.png", a)
    write_image(tmp_path / "b.png", b)
    env = dict(os.environ, PYTHONPATH=PYDIR)
    run = lambda *args: subprocess.run([sys.executable, "-m", "gritpy", *map(str, args)], capture_output=True,
                                       text=True, env=env)
    r = run("civ", tmp_path / "a.png", tmp_path / "b.png", "-o", tmp_path / "t.npz", "--method", "thesis")
    assert r.returncode == 0, r.stderr
    f = np.load(tmp_path / "t.npz")
    inner = (slice(6, -6), slice(6, -6))
    assert np.median(f["dx"][inner]) == 2 and np.median(f["dy"][inner]) == 3  # integer peaks
    r = run("civ", tmp_path / "a.png", tmp_path / "b.png", "-o", tmp_path / "f.npz", "--plot", tmp_path / "q.png")
    assert r.returncode == 0, r.stderr
    assert "warning" not in r.stderr
    f = np.load(tmp_path / "f.npz")
    # masked only at the rim: windows (8 px) plus the last search (2 + 1 px)
    # plus half the displacement (samples of the deformed pictures leave them)
    rim = 8 + 3 + 2
    rr, cc = np.meshgrid(f["rows"], f["cols"], indexing="ij")
    inside = (rr >= rim) & (rr < 80 - rim) & (cc >= rim) & (cc < 60 - rim)
    assert np.all(f["status"][inside] == 0)
    # within the required 0.1 px accuracy of the known shift
    assert abs(np.nanmedian(f["dx_fa"]) - 2) < 0.1 and abs(np.nanmedian(f["dy_fa"]) - 3) < 0.1
    assert os.path.getsize(tmp_path / "q.png") > 1000
    r = run("civ", tmp_path / "a.png", tmp_path / "b.png", "-o", tmp_path / "x.npz", "--zone-half", "2")
    assert r.returncode == 2 and "do not apply" in r.stderr  # a thesis option with the multipass method
    d = 140e-6
    pa, pb = write_pair(str(tmp_path / "pair"), cellular_displacement(0.0, 2.0 * d, 0.005),
                        cell_width=0.005, cell_height=0.008, bottom=0.0)
    r = run("civ", pa, pb, "-o", tmp_path / "g.npz", "--stride", "2")
    assert r.returncode == 0, r.stderr
    assert "51 x 102 px picture" in r.stdout  # the thesis' pixel size by default
    r = run("civ-check", pa, pb, "--method", "both", "--json", tmp_path / "c.json")
    assert r.returncode == 0, r.stderr
    out = json.loads((tmp_path / "c.json").read_text())
    assert set(out) == {"multipass", "thesis"} and '"alpha_deg"' in r.stdout
    for m in out.values():
        assert m["warnings"] == [] and m["picture_size"] == [51, 102]


def test_cli_warns_when_frames_are_too_far_apart(tmp_path):
    """A 9 d drift between the frames is 16 px at the thesis' pixel size:
    beyond both searches.  civ-check must warn, for both methods, and name
    a frame spacing: the grains' own displacement gives the exact one,
    dt * min(0.7 F / p90_axis, 3.2 d / p90_d)."""
    d = 140e-6
    pa, pb = write_pair(str(tmp_path), cellular_displacement(0.0, 9.0 * d, 0.005),
                        cell_width=0.005, cell_height=0.008, bottom=0.0)
    env = dict(os.environ, PYTHONPATH=PYDIR)
    r = subprocess.run([sys.executable, "-m", "gritpy", "civ-check", pa, pb, "--method", "both", "--json",
                        str(tmp_path / "c.json")], capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr
    out = json.loads((tmp_path / "c.json").read_text())
    dy_px = 9.0 * d / (0.008 / 102)  # the drift in px
    for method, F in (("multipass", 10), ("thesis", 6)):
        m = out[method]
        assert m["warnings"], method
        assert f"gritpy: warning: {method}:" in r.stderr and "use frames at most" in r.stderr
        sim = m["sim_spacing"]
        assert sim["p90_px"] == pytest.approx(dy_px, rel=1e-6)
        expect = 1e-3 * min(0.7 * F / dy_px, 3.2 / 9.0)
        assert sim["suggested_dt_max"] == pytest.approx(expect, rel=1e-6)
        assert m["spacing"]["suggested_dt_max"] < 1e-3  # the measured advice: closer frames too


# --------------------------------------------------------------------------
# the multipass method (the default)
# --------------------------------------------------------------------------
def _zncc(wa, wb):
    a = wa - wa.mean()
    b = wb - wb.mean()
    return np.sum(a * b) / np.sqrt(np.sum(a * a) * np.sum(b * b))


def test_multipass_correlations_match_direct_sums():
    """First pass (FFT): the zero-mean normalised correlation of the A
    window with each B sub-window (ZNCC), NaN where the sub-window is less
    than 3/4 inside the picture (B padded with its mean, here zero).
    Refining passes (box sums): the same window in both pictures, minus its
    means, correlated over the overlap at each lag and divided by the two
    windows' norms; NaN for a window with a pixel flagged as sampled
    outside the picture.  Both against explicit sums (the FFTs are in
    single precision: 1e-5)."""
    rng = np.random.default_rng(11)
    A = rng.random((48, 44)) * 200
    B = np.roll(A, (2, -3), axis=(0, 1)) + rng.random((48, 44)) * 50
    A -= A.mean()
    B -= B.mean()
    N, m = 9, 3
    h = N // 2
    rows = np.array([4, 17, 30, 43])  # regular grids, to the edges
    cols = np.array([4, 21, 38])
    valid = np.ones(A.shape, dtype=bool)
    valid_b = valid.copy()
    valid_b[45, 40] = False  # in the last window
    C_fft, _ = _fft_pass(A, B, rows, cols, N, m, 1e-12)
    C_same, _ = _same_window_pass(A, B, valid, valid_b, rows, cols, N, m, 1e-12)
    Bp = np.pad(B, m)
    inside = np.pad(np.ones(B.shape), m)
    for k, (r, c) in enumerate((r, c) for r in rows for c in cols):
        wa = A[r - h:r + h + 1, c - h:c + h + 1]
        wb = B[r - h:r + h + 1, c - h:c + h + 1]
        a0, b0 = wa - wa.mean(), wb - wb.mean()
        norm = np.sqrt(np.sum(a0 * a0) * np.sum(b0 * b0))
        for i, dr in enumerate(range(-m, m + 1)):
            for j, dc in enumerate(range(-m, m + 1)):
                sub = (slice(r + dr - h + m, r + dr + h + 1 + m), slice(c + dc - h + m, c + dc + h + 1 + m))
                if inside[sub].mean() > 0.75 - 1e-12:  # single-precision FFTs: ~1e-7 x a few
                    assert C_fft[i, j, k] == pytest.approx(_zncc(wa, Bp[sub]), abs=1e-5)
                else:
                    assert np.isnan(C_fft[i, j, k])
                ra, rb = slice(max(0, -dr), N - max(0, dr)), slice(max(0, dr), N - max(0, -dr))
                ca, cb = slice(max(0, -dc), N - max(0, dc)), slice(max(0, dc), N - max(0, -dc))
                expect = np.sum(a0[ra, ca] * b0[rb, cb]) / norm
                if (r, c) == (43, 38):
                    assert np.isnan(C_same[i, j, k])
                else:
                    assert C_same[i, j, k] == pytest.approx(expect, abs=1e-10)
    assert np.nanmax(C_fft) <= 1 + 1e-5 and np.nanmax(C_same) <= 1 + 1e-12


def test_normalized_median_test():
    """Definition (Westerweel & Scarano 2005) checked by explicit loops on
    a random field with holes; a linear field passes everywhere, edges
    included (one-sided neighbourhoods are completed by linear
    extrapolation); isolated outliers in it are all found."""
    rng = np.random.default_rng(12)
    u = rng.normal(0, 1, (9, 8))
    v = rng.normal(0, 1, (9, 8))
    u[2, 3] = v[5, 5] = np.nan
    v[2, 3] = u[5, 5] = np.nan
    out = normalized_median_test(u, v, k=1, eps=0.1, threshold=2.0)
    ny, nx = u.shape
    for y in range(ny):
        for x in range(nx):
            if not np.isfinite(u[y, x]):
                assert not out[y, x]
                continue
            r2 = 0.0
            for f in (u, v):
                nb = []
                def at(yy, xx):
                    ok = 0 <= yy < ny and 0 <= xx < nx and np.isfinite(f[yy, xx])
                    return f[yy, xx] if ok else np.nan

                for dy, dx in ((-1, -1), (-1, 0), (-1, 1), (0, -1)):  # opposite pairs
                    vals = [at(y + dy, x + dx), at(y - dy, x - dx)]
                    if np.isnan(vals[0]) and not np.isnan(vals[1]):  # extrapolated from the other side
                        vals[0] = 3 * vals[1] - 2 * at(y - 2 * dy, x - 2 * dx)
                    elif np.isnan(vals[1]) and not np.isnan(vals[0]):
                        vals[1] = 3 * vals[0] - 2 * at(y + 2 * dy, x + 2 * dx)
                    nb += vals
                nb = np.array(nb)
                nb = nb[np.isfinite(nb)]
                med = np.median(nb)
                r2 += (abs(f[y, x] - med) / (np.median(np.abs(nb - med)) + 0.1)) ** 2
            assert out[y, x] == (np.sqrt(r2) > 2.0), (y, x)
    yy, xx = np.mgrid[0:20, 0:30].astype(float)
    u, v = 0.3 * yy - 0.2 * xx + 1.0, 0.05 * xx
    assert not normalized_median_test(u, v).any()
    u[[0, 7, 19], [4, 15, 29]] += 1.5  # edge, interior, corner
    out = normalized_median_test(u, v)
    assert out.sum() == 3 and out[0, 4] and out[7, 15] and out[19, 29]


def _beta3(x):
    x = np.abs(x)
    return np.where(x < 1, 2 / 3 - x ** 2 + x ** 3 / 2, np.where(x < 2, (2 - x) ** 3 / 6, 0.0))


def _spline_response(tau, k):
    """Cubic B-spline interpolation (with its exact prefilter) of a sampled
    exp(i k n) evaluated at n + tau gives exp(i k n) H_tau(k): the
    kernel summed over the integer offsets, divided by the prefilter's
    symbol (4 + 2 cos k)/6; H_{tau+1} = exp(i k) H_tau.  tau: (P,), k: (M,).
    The kernel is symmetric, so H has no phase error at integer and
    half-integer tau."""
    q = np.floor(tau)
    f = tau - q
    j = np.arange(-2, 3)
    w = _beta3(f[:, None, None] + j[None, :, None])  # (P, 5, 1)
    h = np.sum(w * np.exp(-1j * k[None, None, :] * j[None, :, None]), axis=1) / ((4 + 2 * np.cos(k)) / 6)
    return np.exp(1j * k[None, :] * q[:, None]) * h


def _deformation_bias(tex, d, subpixel="gaussian", iterations=8):
    """Mean error of the multipass estimate of a uniform shift d = (dcol,
    drow) (P, 2) of a Texture: the fixed point of est <- est + r(est), r
    the 3-point peak fit of the expected correlation of the two pictures
    deformed by est (A sampled at x - est/2, B at x + est/2 with the cubic
    B-spline).  A mode cos(k.x + p) of A becomes H_{-est/2}(k) times
    itself; of B(x) = A(x - d), H_{+est/2}(k) times exp(-i k.d) times it;
    the expected correlation at lag s is sum_k |H_A||H_B| cos(k.s + psi_k),
    psi_k the phase difference (0 for exact interpolation).  Returns the
    bias est - d (P, 2)."""
    kx, ky = tex.k[:, 0], tex.k[:, 1]
    d = np.atleast_2d(np.asarray(d, dtype=np.float64))
    est = d.copy()
    for _ in range(iterations):
        ha = _spline_response(-est[:, 0] / 2, kx) * _spline_response(-est[:, 1] / 2, ky)
        hb = _spline_response(est[:, 0] / 2, kx) * _spline_response(est[:, 1] / 2, ky)
        amp = np.abs(ha) * np.abs(hb)
        psi = np.angle(hb) - np.angle(ha) - (d[:, :1] * kx + d[:, 1:] * ky)
        step = []
        for ex, ey in ((1, 0), (0, 1)):
            c = [np.sum(amp * np.cos(j * (ex * kx + ey * ky) + psi), axis=1) for j in (-1, 0, 1)]
            step.append(_fit3(c[0], c[1], c[2], subpixel))
        est = est + np.stack(step, axis=1)
    return est - d


def test_multipass_uniform_shift_bias_is_the_interpolation_bias():
    """Shifts of an alias-free texture evaluated exactly at the moved
    coordinates.  What is left after the deformation iterations is the
    bias of the cubic B-spline interpolation of the two pictures at -+d/2
    (:func:`_deformation_bias`).  For integer shifts (d/2 integer or half
    integer) the symmetric kernel has no phase error: the mean error must
    be zero within 4 standard errors (errors correlated over the 17 px
    window + 6 sigma = 23 px blocks), also for a shift beyond the thesis'
    6 px search.  For a sub-pixel shift it must be within the largest
    predicted bias over all shifts plus 4 standard errors (the prediction
    itself agrees with the measured mean to about 10 %: docs/analysis.md).
    RMS error below the required 0.1 px."""
    tex = Texture(sigma=1.0, seed=5)
    shape = (160, 160)
    a = tex.picture(shape, MU, AMP)
    fr = np.linspace(0, 2, 9)[:-1]  # the bias has period 2 px (samples at +-d/2)
    B = np.abs(_deformation_bias(tex, np.array([(x, y) for x in fr for y in fr]))).max()
    assert B < 0.02
    for shift, bound in (((3.0, -5.0), 0.0), ((-7.0, 6.0), 0.0), ((2.3, -1.7), B)):
        b = tex.picture(shape, MU, AMP, shift=shift)
        res = civ(a, b)
        ex = res.dx_fa - shift[0]
        er = -res.dy_fa - shift[1]
        ok = np.isfinite(ex)
        assert ok.mean() > 0.5
        pred = _deformation_bias(tex, shift)[0]
        rms = np.sqrt(np.mean(ex[ok] ** 2 + er[ok] ** 2))
        print(f"shift {shift}: mean error ({ex[ok].mean():+.5f}, {er[ok].mean():+.5f}) px, predicted bias "
              f"({pred[0]:+.5f}, {pred[1]:+.5f}), bound {bound:.5f} + 4 SE ({4 * _block_se(ex[ok], 23):.5f}, "
              f"{4 * _block_se(er[ok], 23):.5f}), RMS {rms:.4f} px")
        for err in (ex[ok], er[ok]):
            se = _block_se(err, 23)
            assert abs(err.mean()) < bound + 4 * se, (shift, err.mean(), bound, se)
        assert rms < 0.1


def _affine_texture(tex, shape, F):
    """Pictures of the texture before and after x_B = c + F (x_A - c) about
    the picture centre c (exact evaluation, pixel-index coordinates), and
    the midpoint displacement matrix M: d(x_m) = M (x_m - c), M =
    2 (F - I)(F + I)^-1 (the multipass vectors sit at the midpoint)."""
    r, c = np.mgrid[0:shape[0], 0:shape[1]].astype(float)
    c0, r0 = (shape[1] - 1) / 2, (shape[0] - 1) / 2
    Fi = np.linalg.inv(F)
    X, Y = c - c0, r - r0
    xs = Fi[0, 0] * X + Fi[0, 1] * Y + c0  # the content at x in B came from F^-1 x in A
    ys = Fi[1, 0] * X + Fi[1, 1] * Y + r0
    M = 2 * (F - np.eye(2)) @ np.linalg.inv(F + np.eye(2))
    return MU + AMP * tex(c, r), MU + AMP * tex(xs, ys), M, (c0, r0)


@pytest.mark.parametrize("field", ["rotation", "shear"])
def test_multipass_affine_fields(field):
    """Rotation by 0.02 rad and simple shear of 0.03 of a texture about the
    picture centre.  The displacement gradient M (and the offset) is
    recovered by least squares over the vectors; a bias |e| <= B at every
    point, B the largest interpolation bias over all displacements
    (:func:`_deformation_bias` over a period), moves M_ij by at most
    B sum_k |P_jk|, P the least-squares pseudo-inverse; the tolerance adds
    4 block standard errors of the estimate.  RMS error below 0.1 px."""
    tex = Texture(sigma=1.0, seed=7)
    shape = (176, 176)
    th, g = 0.02, 0.03
    F = (np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]]) if field == "rotation"
         else np.array([[1.0, g], [0.0, 1.0]]))
    a, b, M, (c0, r0) = _affine_texture(tex, shape, F)
    res = civ(a, b, stride=2)
    R, Cc = np.meshgrid(res.rows - r0, res.cols - c0, indexing="ij")
    ux, uy = res.dx_fa, -res.dy_fa  # (column, row) components
    ok = np.isfinite(ux)
    tx, ty = M[0, 0] * Cc + M[0, 1] * R, M[1, 0] * Cc + M[1, 1] * R
    err = np.hypot(ux - tx, uy - ty)[ok]
    assert ok.mean() > 0.7 and np.sqrt(np.mean(err ** 2)) < 0.1
    design = np.column_stack([np.ones(ok.sum()), Cc[ok], R[ok]])
    P = np.linalg.pinv(design)  # (3, n)
    fr = np.linspace(0, 2, 9)[:-1]  # the bias has period 2 px (samples at +-d/2)
    grid = np.array([(x, y) for x in fr for y in fr])
    B = np.abs(_deformation_bias(tex, grid)).max()
    blk = 23 // 2 + 1  # 23 px blocks on the stride-2 grid
    ii, jj = np.nonzero(ok)
    block = (ii // blk) * 1000 + jj // blk
    for comp, (u, t) in enumerate(((ux, tx), (uy, ty))):
        coef = P @ u[ok]
        e = (u - t)[ok]
        contrib = P * (e - e.mean())[None, :]  # per-point contributions to the coefficients
        for jcoef in (1, 2):
            sums = np.bincount(np.unique(block, return_inverse=True)[1], contrib[jcoef])
            se = np.sqrt(np.sum(sums ** 2))
            tol = B * np.abs(P[jcoef]).sum() + 4 * se
            print(f"{field}: M[{comp},{jcoef - 1}] = {coef[jcoef]:+.6f}, true {M[comp, jcoef - 1]:+.6f}, "
                  f"tolerance {tol:.6f} (B = {B:.5f} px); RMS {np.sqrt(np.mean(err ** 2)):.4f} px")
            assert abs(coef[jcoef] - M[comp, jcoef - 1]) < tol, (field, comp, jcoef, coef[jcoef], tol)
            assert tol < 0.1 * max(abs(th), g)  # the test is sharp: better than 10 % of the gradient


@pytest.mark.parametrize("field", ["uniform", "rotation", "shear"])
def test_multipass_particle_images(field):
    """Synthetic PIV particle images (0.05 particles per px, 2.5 px
    diameter, exact pixel integration): uniform shift of (5.3, -3.6) px,
    rotation by 0.03 rad, shear of 0.04 about the centre.  Requirement: RMS
    error of the final field below 0.1 px over all its vectors; the
    thesis' integer method, for comparison, is far above."""
    shape = (192, 192)
    c = ((shape[1]) / 2, (shape[0]) / 2)
    th, g = 0.03, 0.04
    F = {"uniform": np.eye(2), "rotation": np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]]),
         "shear": np.array([[1.0, g], [0.0, 1.0]])}[field]
    shift = (5.3, -3.6) if field == "uniform" else (0.0, 0.0)
    a, b = particle_images(shape, affine_mapping(F, shift, c), seed=3)
    res = civ(a, b, stride=2)
    M = 2 * (F - np.eye(2)) @ np.linalg.inv(F + np.eye(2))
    R, Cc = np.meshgrid(res.rows + 0.5 - c[1], res.cols + 0.5 - c[0], indexing="ij")  # pixel centres
    tx = M[0, 0] * Cc + M[0, 1] * R + shift[0]
    ty = M[1, 0] * Cc + M[1, 1] * R + shift[1]
    ok = np.isfinite(res.dx_fa)
    rms = np.sqrt(np.mean((res.dx_fa - tx)[ok] ** 2 + (-res.dy_fa - ty)[ok] ** 2))
    assert ok.mean() > 0.7 and rms < 0.1, rms
    th_res = civ_thesis(a, b, stride=2)
    Rt, Ct = np.meshgrid(th_res.rows + 0.5 - c[1], th_res.cols + 0.5 - c[0], indexing="ij")
    ttx = (F[0, 0] - 1) * Ct + F[0, 1] * Rt + shift[0]  # the thesis' vectors sit at frame A
    tty = F[1, 0] * Ct + (F[1, 1] - 1) * Rt + shift[1]
    rms_th = np.sqrt(np.nanmean((th_res.dx_fa - ttx) ** 2 + (-th_res.dy_fa - tty) ** 2))
    print(f"particle images, {field}: RMS error multipass {rms:.4f} px, thesis {rms_th:.3f} px")
    assert rms_th > 2 * rms


def test_multipass_masks_flat_areas_and_edges():
    """Half of picture A without texture: no vector there (masked,
    status 2) and none within half a window of the picture edges; the
    textured half is measured."""
    tex = Texture(sigma=1.0, seed=3)
    a = tex.picture((96, 96), MU, AMP)
    b = tex.picture((96, 96), MU, AMP, shift=(1.5, 0.5))
    a[:, :48] = MU
    b[:, :48] = MU
    res = civ(a, b)
    assert res.rows.min() >= 8 and res.cols.min() >= 8 and res.rows.max() <= 87 and res.cols.max() <= 87
    flat = res.cols + 8 < 48  # windows entirely in the flat half
    assert np.all(res.status[:, flat] == 2) and np.all(np.isnan(res.dx_fa[:, flat]))
    tex_ = (res.cols - 8 >= 48 + 3) & (res.cols + 8 + 3 < 96)
    rows_in = (res.rows - 8 >= 3) & (res.rows + 8 + 3 < 96)
    assert np.all(res.status[np.ix_(rows_in, tex_)] == 0)


def test_spacing_advice_formula():
    """p90 of max(|dx|, |dy|) against 0.7 of the followable displacement;
    the suggested spacing keeps p90 at 0.7 F (or 3.2 d)."""
    dx = np.linspace(0, 8, 101)
    dy = np.zeros_like(dx)
    adv = spacing_advice(dx, dy, followable=10, dt=2e-3)
    assert adv["p90_px"] == pytest.approx(7.2) and adv["warnings"]
    assert adv["suggested_dt_max"] == pytest.approx(2e-3 * 7.0 / 7.2)
    assert spacing_advice(dx / 2, dy, followable=10, dt=2e-3)["warnings"] == []
    # in diameters: 1 px = 0.5 d, p90 = 3.6 px = 1.8 d < 3.2 d, no warning; at 2 d per px it warns
    assert spacing_advice(dx / 2, dy, 10, 2e-3, (1e-4, 1e-4), 2e-4)["warnings"] == []
    adv = spacing_advice(dx / 2, dy, 10, 2e-3, (4e-4, 4e-4), 2e-4)
    assert adv["p90_diameters"] == pytest.approx(7.2) and adv["warnings"]
    assert adv["suggested_dt_max"] == pytest.approx(2e-3 * 3.2 / 7.2)
    assert adv["suggested_dt"][0] == pytest.approx(2e-3 * 0.9 / 7.2)
    # an incoherent field: at most half the spacing, whatever its displacement
    adv = spacing_advice(dx / 4, dy, 10, 2e-3, bad=dict(last_pass=0.4))
    assert adv["warnings"] and adv["suggested_dt_max"] == pytest.approx(1e-3)


def test_openpiv_cross_check():
    """Optional: OpenPIV's multipass window-deformation PIV on the same
    particle images (rotation by 0.03 rad).  gritpy's default must be at
    least as accurate as OpenPIV at OpenPIV's vector positions, and the two
    fields must agree: mean difference within 4 standard errors."""
    windef = pytest.importorskip("openpiv.windef")
    shape = (192, 192)
    c = (shape[1] / 2, shape[0] / 2)
    th = 0.03
    F = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    a, b = particle_images(shape, affine_mapping(F, (0.0, 0.0), c), seed=4)
    s = windef.PIVSettings()
    s.windowsizes, s.overlap, s.num_iterations = (32, 16, 16), (16, 8, 8), 3
    s.show_plot = s.show_all_plots = False
    x, y, u, v, flags = windef.simple_multipass(a, b, s)
    # x: column index of the vectors (OpenPIV's deformation field sits
    # there); y and v are flipped to point up (transform_coordinates): back
    # to row indices, and to continuous coordinates (pixel k centred at k + 0.5)
    rows_o = y.max() + y.min() - y
    M = 2 * (F - np.eye(2)) @ np.linalg.inv(F + np.eye(2))
    X, Y = x + 0.5 - c[0], rows_o + 0.5 - c[1]
    tx, ty = M[0, 0] * X + M[0, 1] * Y, M[1, 0] * X + M[1, 1] * Y
    inner = (X > -c[0] + 24) & (X < c[0] - 24) & (Y > -c[1] + 24) & (Y < c[1] - 24)
    err_o = np.sqrt(np.mean((u - tx)[inner] ** 2 + (-v - ty)[inner] ** 2))
    res = civ(a, b)
    from scipy.ndimage import map_coordinates

    ri = rows_o[inner] - res.rows[0]
    ci = x[inner] - res.cols[0]
    gx = map_coordinates(res.dx_fa, [ri, ci], order=1)
    gy = map_coordinates(-res.dy_fa, [ri, ci], order=1)
    err_g = np.sqrt(np.mean((gx - tx[inner]) ** 2 + (gy - ty[inner]) ** 2))
    print(f"RMS error at OpenPIV's vectors: gritpy {err_g:.4f} px, OpenPIV {err_o:.4f} px")
    assert err_o < 0.1  # OpenPIV itself meets the requirement (the comparison is meaningful)
    assert err_g <= err_o, (err_g, err_o)
    for diff in (gx - u[inner], gy - (-v[inner])):
        n_ind = diff.size / 4  # vectors 8 px apart, 16 px windows: ~4 per independent window
        assert abs(diff.mean()) < 4 * diff.std() / np.sqrt(n_ind), (diff.mean(), diff.std())
