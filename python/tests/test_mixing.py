"""Mixing measures: excess path length (eq 6.2), pair separation, power-law fits,
grain counts, frame intervals, time origins, seeds."""

import numpy as np
import pytest

from gritpy.io import read_series
from gritpy.mixing import (bootstrap_exponent, excess_path_length, excess_path_vs_interval, fit_broken_power_law,
                           interface_heights, interface_roughness, layer_mixing_entropy, layer_thickness,
                           fit_power_law, intermediate_exponent, local_slope, lowest, pair_separation, resolve_frame_interval,
                           scaled_count, seed_spread, subsample_frames, time_origin, viscosity_from_options,
                           THESIS_FRAME_INTERVAL)
from gritpy.synthetic import (LAW_EXPONENTS, dimers, expected_excess_path, expected_pair_separation,
                              gaussian_displacements, layered_packing, packing, random_walk_drift, rice_mean,
                              write_run)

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
    # every 2nd frame: the zig-zag disappears (steps (0, -2b)), excess 0
    r2 = excess_path_length(t, pos, n=n, frame_interval=2 * (t[1] - t[0]))
    assert list(r2["frames"]) == list(range(0, T, 2))
    np.testing.assert_allclose(r2["excess"], 0.0, atol=1e-15)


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


def test_subsample_frames():
    t = np.arange(0, 21) * 5e-4  # output every 0.5 ms
    assert list(subsample_frames(t, None)) == list(range(21))
    assert list(subsample_frames(t, 1e-3)) == list(range(0, 21, 2))
    assert list(subsample_frames(t, 2.5e-3)) == [0, 5, 10, 15, 20]
    # uneven output: nearest frame to each multiple
    tu = np.array([0.0, 0.9e-3, 2.1e-3, 2.9e-3, 4.2e-3])
    assert list(subsample_frames(tu, 2e-3)) == [0, 2, 4]
    with pytest.raises(ValueError, match="finer than the output interval"):
        subsample_frames(t, 1e-4)


def test_excess_path_against_interval_random_walk():
    """Grains fall at V with a Brownian motion of diffusivity D on top.
    Sampled every tau, a step is (0, -V tau) + N(0, 2 D tau) per component,
    so E|step| is the Rice mean and the expected excess path is analytic
    for every tau (synthetic.expected_excess_path): ~ tau^(-1/2) for fine
    sampling, ~ 1/tau for coarse.  The measured path is a mean of
    n * (t / tau) independent step lengths: its standard error is
    sqrt(t / tau) std|step| / sqrt(n) with std|step|^2 = E|step|^2 -
    E|step|^2 = (V tau)^2 + 4 D tau - rice^2 (the centre-of-mass drop has a
    much smaller error, sqrt(2 D t / n)).  Tolerance 4 standard errors plus
    the drop's.  Intervals 1, 2, 5, 20 dt; the excess must fall with tau
    (predicted ratios 1 : 0.63 : 0.34 : 0.11 here)."""
    V, Dif, dt, n_steps, n = 0.1, 2e-7, 2e-4, 200, 400
    t, pos = random_walk_drift(n, n_steps, dt, V, Dif, seed=3, origin=(0.005, 0.02))
    taus = [k * dt for k in (1, 2, 5, 20)]
    res = excess_path_vs_interval(t, taus, positions=pos, n=n, weighted=False)
    tf = t[-1]
    finals = []
    for tau, r in zip(taus, res):
        assert r["t"][-1] == pytest.approx(tf) and r["interval"] == pytest.approx(tau)
        exp = float(expected_excess_path(tf, tau, V, Dif, n=n))
        m1 = float(rice_mean(V * tau, np.sqrt(2 * Dif * tau)))
        var_step = (V * tau) ** 2 + 4 * Dif * tau - m1 ** 2
        se = np.sqrt(tf / tau * var_step / n) + np.sqrt(2 * 2 * Dif * tf / n)
        assert abs(r["excess"][-1] - exp) < 4 * se, (tau, r["excess"][-1], exp, se)
        finals.append(r["excess"][-1])
    assert all(a > b for a, b in zip(finals, finals[1:]))


def _circling(n, dt, n_steps, R, omega, seed=0):
    """n grains that all run round circles of radius R at angular speed
    omega, from rest positions p_i: r_i(t) = p_i + R (cos wt - 1, sin wt)."""
    rng = np.random.default_rng(seed)
    p0 = np.column_stack([rng.uniform(0, 0.01, n), rng.uniform(0.01, 0.02, n)])
    t = np.arange(n_steps + 1) * dt
    loop = R * np.column_stack([np.cos(omega * t) - 1.0, np.sin(omega * t)])
    return t, p0[None] + loop[:, None, :]


def test_excess_path_of_a_circle_at_every_interval():
    """Issue 16.5: eq. 6.2 on a known curve sampled at different intervals.
    On a circle of radius R run at angular speed w, frames tau apart give
    chords of 2 R sin(w tau / 2), so the path after t is (t / tau) 2 R
    sin(w tau / 2), below the arc R w t by R w t (w tau)^2 / 24 + ...; the
    centre of mass runs the same circle, so its drop is the chord
    2 R sin(w t / 2) whatever tau is.  Exact (to round-off) for every
    interval; the excess falls as the interval grows."""
    R, w, dt, ns = 2e-4, 2 * np.pi / 0.02, 1e-4, 100  # half a turn of 20 ms in 10 ms
    t, pos = _circling(300, dt, ns, R, w)
    tf = t[-1]
    finals = []
    for k in (1, 2, 5, 10, 25):
        tau = k * dt
        r = excess_path_length(t, pos, n=300, frame_interval=tau)
        assert list(r["frames"]) == list(range(0, ns + 1, k)) and r["interval"] == pytest.approx(tau)
        s = np.arange(r["frames"].size)
        np.testing.assert_allclose(r["path"], s * 2 * R * np.sin(w * tau / 2), rtol=1e-12, atol=1e-18)
        np.testing.assert_allclose(r["drop"], 2 * R * np.sin(w * r["t"] / 2), rtol=1e-9, atol=1e-17)
        exact = tf / tau * 2 * R * np.sin(w * tau / 2) - 2 * R * np.sin(w * tf / 2)
        assert r["excess"][-1] == pytest.approx(exact, rel=1e-9)
        # against the arc: the chord deficit R w t (w tau)^2 / 24 to leading order
        arc = R * w * tf - 2 * R * np.sin(w * tf / 2)
        assert arc - r["excess"][-1] == pytest.approx(R * w * tf * (w * tau) ** 2 / 24, rel=(w * tau) ** 2 / 20 + 1e-6)
        finals.append(r["excess"][-1])
    assert all(a > b for a, b in zip(finals, finals[1:]))
    # a straight fall has no excess at any interval (the corners eq. 6.2 cuts are the circle's)
    straight = pos[:1] + t[:, None, None] * np.array([0.0, -0.1])
    for k in (1, 7, 25):
        assert np.max(np.abs(excess_path_length(t, straight, n=300, frame_interval=k * dt)["excess"])) < 1e-15


def test_excess_path_default_is_the_thesis_camera_interval():
    """Issue 16.5: by default eq. 6.2 sums over frames 1 ms apart (the
    thesis' 1000 fps camera): on output every 0.25 ms that is every 4th
    frame and the circle's 1 ms answer; on output coarser than 1 ms every
    frame is used and a note says why."""
    assert THESIS_FRAME_INTERVAL == 1e-3
    R, w = 2e-4, 2 * np.pi / 0.02
    t, pos = _circling(50, 2.5e-4, 40, R, w)
    r = excess_path_length(t, pos, n=50)
    assert list(r["frames"]) == list(range(0, 41, 4)) and r["interval_note"] is None
    assert r["excess"][-1] == pytest.approx(10 * 2 * R * np.sin(w * 1e-3 / 2) - 2 * R * np.sin(w * 0.01 / 2),
                                            rel=1e-9)
    every = excess_path_length(t, pos, n=50, frame_interval="all")
    assert every["frames"].size == 41 and every["excess"][-1] > r["excess"][-1]
    assert excess_path_length(t, pos, n=50, frame_interval=None)["frames"].size == 41
    tc, pc = _circling(50, 2e-3, 10, R, w)
    rc = excess_path_length(tc, pc, n=50)
    assert rc["frames"].size == 11 and "coarser than the thesis' camera interval" in rc["interval_note"]
    assert resolve_frame_interval("glycerol", np.arange(30) * 1e-3) == (0.02, None)
    assert resolve_frame_interval("0.004", t) == (0.004, None)
    iv, note = resolve_frame_interval("camera", np.arange(10) * 3e-4)
    assert iv == 1e-3 and "nearest frames" in note
    with pytest.raises(ValueError, match="bad frame interval"):
        resolve_frame_interval("often", t)


# --------------------------------------------------------------------------
# pair separation
# --------------------------------------------------------------------------
def _slope_bound(t, eps_max):
    """Largest change of a least-squares log-log slope caused by log errors
    |eps| <= eps_max at the points: |sum (x - xm) eps| / sxx."""
    x = np.log(t)
    xm = x.mean()
    return eps_max * np.sum(np.abs(x - xm)) / np.sum((x - xm) ** 2)


@pytest.fixture(scope="module")
def packing600():
    pos0, _, _, _ = packing(0.01, 0.02, D, bottom=0.01, seed=1)
    return pos0[lowest(pos0, 600)]


@pytest.mark.parametrize("law", ["ballistic", "diffusive", "richardson"])
def test_pair_separation_readings_on_known_laws(law):
    """2000 isolated pairs (synthetic.dimers: r0 uniform in 1-1.9 d, no
    grain in two pairs) move by independent Gaussian displacements with
    per-component std sigma t^b (ballistic: constant velocity, b = 1;
    diffusive: Brownian, b = 0.5; Richardson: clock t^3, b = 1.5).  Every
    reading has a closed-form expectation (synthetic.expected_pair_separation,
    through the Rice mean).

    Pointwise tolerance: each pair's value is a 1-Lipschitz function of the
    pair's Gaussian relative displacement (per-component std s), so its
    variance is <= s^2 (Gaussian Poincare inequality); the pairs are
    independent, so se <= s / sqrt(P).  All points within 4 se.

    Slopes: log errors |eps| <= 4 se / y shift a least-squares slope by at
    most sum |x - xm| |eps| / sxx (_slope_bound).
    * vector: b within that bound over 5 decades of s;
    * mean, late window (s >= 10 r0_max): b within the bound plus the
      offset bias b <r0^2> / (2 s_min^2) (the slope is b (1 - r0^2/(2 s^2)));
    * mean, early window (s <= 0.1 r0_min): slope ~ 0: below
      2 b (s_max / r0_min)^2 plus the bound;
    * mean-change, early, on the expected curve: 2b within 1 %.
    """
    b = LAW_EXPONENTS[law]
    P = 2000
    pos0 = dimers(P, D, seed=7)
    sigma = D / np.sqrt(2.0)  # s(t = 1 s) = D
    s_grid = np.geomspace(0.01 * D, 1000 * D, 61)
    t = (s_grid / D) ** (1.0 / b)
    s = np.sqrt(2.0) * sigma * t ** b
    tt = np.concatenate([[0.0], t])
    u = gaussian_displacements(pos0.shape[0], tt, law, sigma, seed=int(10 * b))
    pos = pos0[None] + u
    r = {k: pair_separation(tt, pos, m=pos0.shape[0], diameter=D, kind=k, stop=-np.inf)  # no floor here
         for k in ("mean", "vector", "mean-change")}
    ps = r["mean"]
    assert ps["n_pairs"] == P and ps["n_frames_used"] == tt.size
    pr = np.sort(ps["pairs"], axis=1)
    np.testing.assert_array_equal(pr[np.argsort(pr[:, 0])], np.arange(2 * P).reshape(P, 2))
    np.testing.assert_array_equal(ps["dd"], ps["dd_mean"])
    np.testing.assert_array_equal(r["vector"]["dd"], ps["dd_vector"])
    np.testing.assert_array_equal(r["mean-change"]["dd"], ps["dd_change"])
    r0 = np.linalg.norm(pos0[0::2] - pos0[1::2], axis=1)
    assert ps["r0_mean"] == pytest.approx(r0.mean())
    se = s / np.sqrt(P)
    exp = {k: expected_pair_separation(r0, s, k) for k in ("mean", "vector", "mean-change")}
    for kind, key in (("mean", "dd_mean"), ("vector", "dd_vector"), ("mean-change", "dd_change")):
        got = ps[key][1:]
        assert np.all(np.abs(got - exp[kind]) < 4 * se), (kind, np.max(np.abs(got - exp[kind]) / se))
    # vector: exponent b over 5 decades of s
    fv = fit_power_law(tt, ps["dd_vector"])
    assert abs(fv.b - b) < _slope_bound(t, np.max(4 * se / exp["vector"])), fv.b
    # mean, late: s >= 10 r0_max
    late = s >= 10 * 1.9 * D
    fm = fit_power_law(t[late], ps["dd_mean"][1:][late])
    bias = b * np.mean(r0 ** 2) / (2 * s[late].min() ** 2)
    tol = bias + _slope_bound(t[late], np.max(4 * se[late] / exp["mean"][late]))
    assert abs(fm.b - b) < tol, (fm.b, tol)
    # mean, early: s <= 0.1 r0_min: the offset hides the law
    early = s <= 0.1 * r0.min()
    fe = fit_power_law(t[early], ps["dd_mean"][1:][early])
    tol = 2 * b * (s[early].max() / r0.min()) ** 2 + _slope_bound(t[early], np.max(4 * se[early] / exp["mean"][early]))
    assert abs(fe.b) < tol, (fe.b, tol)
    # mean-change, early, on the expected curve: 2b
    assert fit_power_law(t[early], exp["mean-change"][early]).b == pytest.approx(2 * b, rel=0.01)


def test_pair_separation_exact_power_law_and_selection(packing600):
    """Grains move by c_i t^b (1 + eps(t)) with eps ~ N(0, 0.03) shared by
    all grains: the vector reading is a t^b (1 + eps) exactly, so the fitted
    b must be within 4 standard errors derived from the noise,
    se = 0.03 / sqrt(sum (log t - <log t>)^2), and the residual standard
    error must agree with that one within a factor 2 (chi with n-2 dof)."""
    rng = np.random.default_rng(5)
    pos0 = packing600
    t = np.geomspace(1e-3, 1e-1, 30)
    tt = np.concatenate([[0.0], t])
    sigma = 0.03
    eps = np.concatenate([[0.0], rng.normal(0, sigma, t.size)])
    c = rng.normal(0, 1e-3, pos0.shape)
    for b in (0.5, 1.5):
        pos = pos0[None] + (tt ** b * (1 + eps))[:, None, None] * c[None]
        r = pair_separation(tt, pos, m=600, diameter=D, kind="vector")
        fit = fit_power_law(r["t"], r["dd"])
        se_true = sigma / np.sqrt(np.sum((np.log(t) - np.log(t).mean()) ** 2))
        assert fit.n == t.size and abs(fit.b - b) < 4 * se_true
        assert 0.5 < fit.se_b / se_true < 2.0
    # pair selection: all pairs closer than 2 d at t = 0, none farther
    dd = np.linalg.norm(pos0[:, None] - pos0[None], axis=2)
    assert r["n_pairs"] == np.sum(np.triu(dd < 2 * D, 1))
    # the old names are aliases
    assert pair_separation(tt, pos, m=600, diameter=D, kind="absolute")["kind"] == "mean"
    assert pair_separation(tt, pos, m=600, diameter=D, kind="distance")["kind"] == "mean-change"
    with pytest.raises(ValueError):
        pair_separation(tt, pos, m=600, diameter=D, kind="squared")


def test_fit_window_and_crossover():
    """Delta d = t^0.5 below t = 0.01, continuous t^1.5 above: fits over each
    window recover each exponent, and the two-segment fit finds both and the
    break (no noise: round-off; the break within one step of the trial grid)."""
    t = np.geomspace(1e-4, 1, 41)
    tc = 1e-2
    y = np.where(t < tc, t ** 0.5, tc ** 0.5 * (t / tc) ** 1.5)
    lo = fit_power_law(t, y, tmax=tc)
    hi = fit_power_law(t, y, tmin=tc)
    assert lo.b == pytest.approx(0.5, abs=1e-10) and hi.b == pytest.approx(1.5, abs=1e-10)
    assert lo.se_b < 1e-8
    with pytest.raises(ValueError):
        fit_power_law(t, y, tmin=0.5, tmax=0.6)
    bk = fit_broken_power_law(t, y, n_grid=400)
    dx = (np.log(t[-3]) - np.log(t[2])) / 399
    assert abs(np.log(bk.t_c / tc)) <= dx
    # a break off the grid leaves one segment of mixed points: b within 2 %
    assert bk.b1 == pytest.approx(0.5, rel=0.02) and bk.b2 == pytest.approx(1.5, rel=0.02)
    np.testing.assert_allclose(bk(t), y, rtol=0.02)
    ls = local_slope(t, y)
    assert np.all(np.abs(ls[t < tc * 0.7] - 0.5) < 1e-9) and np.all(np.abs(ls[t > tc * 1.5] - 1.5) < 1e-9)


def test_bootstrap_spread_matches_seed_spread(packing600):
    """Diffusive grains: the block-bootstrap standard error of b on one run
    should estimate the spread of b over independent seeds.  With 8 seeds
    the sample std has a chi distribution with 7 dof (99 % between 0.39 and
    1.7 of the truth) and the bootstrap its own noise: within a factor 3."""
    t = np.geomspace(1e-3, 1e-1, 20)
    tt = np.concatenate([[0.0], t])
    bs, ses = [], []
    for seed in range(8):
        u = gaussian_displacements(600, tt, "diffusive", 2 * D, seed=100 + seed)
        ps = pair_separation(tt, packing600[None] + u, m=600, diameter=D, kind="vector")
        bt = bootstrap_exponent(ps, tt, n_boot=100, seed=seed)
        bs.append(bt["b"])
        ses.append(bt["se"])
    sp = seed_spread(bs)
    assert sp["n"] == 8 and sp["sem"] == pytest.approx(sp["std"] / np.sqrt(8))
    assert abs(sp["mean"] - 0.5) < 4 * sp["sem"]
    assert 1 / 3 < np.mean(ses) / sp["std"] < 3, (np.mean(ses), sp["std"])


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
    np.testing.assert_allclose(r["dd_vector"], 0.0, atol=1e-15)  # rigid fall: no separation
    np.testing.assert_allclose(r["dd_mean"], r["r0_mean"], rtol=1e-12)
    ex = excess_path_length(ser, n=1000)
    np.testing.assert_allclose(ex["excess"], 0.0, atol=1e-12)


def test_time_origin():
    t = np.linspace(0.01, 0.05, 5)
    assert time_origin(t) == 0.0 and time_origin(t, mode="first-frame") == 0.01
    assert time_origin(t, mode=0.004) == 0.004
    # grains start moving at t = 0.02 at 1 d / 10 ms: 0.1 d reached at 0.021
    p = np.zeros((5, 3, 2))
    p[:, :, 1] = -np.maximum(0.0, t - 0.02)[:, None] * D / 0.01
    assert time_origin(t, p, "motion", diameter=D) == pytest.approx(0.021)
    with pytest.raises(ValueError):
        time_origin(t, p, "sometime", diameter=D)


def test_scaled_count():
    """The thesis' counts are fractions of its 180 000 grains."""
    assert scaled_count(None, 180000, 8000).count == 8000
    assert scaled_count("auto", 180000, 600).count == 600
    c = scaled_count(None, 6000, 8000)
    assert c.count == 267 and c.rule == "fraction" and "267 of 6000" in c.describe("excess path")
    assert scaled_count(None, 6000, 600).count == 20
    assert scaled_count("10%", 6000, 8000).count == 600
    c = scaled_count(8000, 6000, 8000)
    assert c.count == 6000 and c.rule == "capped" and "only 6000" in c.describe("excess path")
    assert scaled_count("1500", 6000, 8000).count == 1500
    for bad in ("many", "0%", "150%", 1, 2.5):
        with pytest.raises(ValueError):
            scaled_count(bad, 6000, 8000)


def test_viscosity_from_options():
    assert viscosity_from_options("-cell_width 0.01 -fluid_viscosity 1.82e-05 -x 1") == pytest.approx(1.82e-5)
    assert viscosity_from_options("-cell_width 0.01") is None and viscosity_from_options(None) is None


# --------------------------------------------------------------------------
# settled patterns (fig. 5.2): layer mixing index, sorting index, roughness
# --------------------------------------------------------------------------
W_SET, H_SET = 0.0125, 0.02


def _straddle_bound(pos, lay, info, c, h_of_x):
    """Upper bound of M for tags assigned by y - h(x) against the boundary
    heights b_k: only boxes whose y-range meets a boundary curve
    y = b_k + h(x) (over the box's x-range) hold more than one layer, and a
    box meeting j curves holds at most j + 1 layers, entropy <= ln(j + 1)."""
    y0 = pos[:, 1].min()
    ix = (pos[:, 0] / c).astype(int)
    iy = ((pos[:, 1] - y0) / c).astype(int)
    total = 0.0
    for (bx, by) in set(zip(ix.tolist(), iy.tolist())):
        xs = np.linspace(bx * c, min((bx + 1) * c, W_SET), 200)
        hx = h_of_x(xs)
        lo, hi = y0 + by * c, y0 + (by + 1) * c
        j = sum(1 for b in info["boundaries"] if (b + hx.min() <= hi) and (b + hx.max() >= lo))
        if j:
            total += np.sum((ix == bx) & (iy == by)) * np.log(j + 1)
    return total / pos.shape[0]


@pytest.fixture(scope="module")
def patterns():
    A = 0.002  # cusp amplitude 2 mm = 14 d
    out = {}
    for name, amp in (("flat", 0.0), ("cusped", A), ("mixed", 0.0)):
        out[name] = layered_packing(name, amplitude=amp, cell_width=W_SET, cell_height=H_SET, diameter=D, seed=3)
    return out


def test_layer_mixing_index_tells_layers_cusps_and_mixing_apart(patterns):
    """Boxes of 0.3 layer thickness (not aligned with the boundaries).
    flat and cusped: M below the straddling-box bound (_straddle_bound /
    <S>_shuffled); mixed: M = 1 within 4 standard errors (the tags are a
    random permutation, like the shuffled reference).  Ordering
    flat < cusped << mixed."""
    Ms = {}
    for name, (pos, rad, lay, tr, info) in patterns.items():
        c = 0.3 * info["thickness"]
        r = layer_mixing_entropy(pos, lay, W_SET, cell_size=c, offsets=1)
        assert r["n_layers"] == 8 and r["cell_size"] == pytest.approx(c)
        Ms[name] = r
        if name != "mixed":
            lam, A = info["wavelength"], info["amplitude"]
            hfun = (lambda x: A * (np.abs(np.sin(np.pi * x / lam)) - 2 / np.pi)) if A else (lambda x: 0 * x)
            bound = _straddle_bound(pos, lay, info, c, hfun) / r["S_shuffled"]
            assert 0 < r["M"] <= bound, (name, r["M"], bound)
        else:
            assert abs(r["M"] - 1.0) < 4 * r["se_M"], (r["M"], r["se_M"])
    assert Ms["flat"]["M"] < Ms["cusped"]["M"] < 0.2 < 0.9 < Ms["mixed"]["M"]
    # default: boxes of a quarter layer, M averaged over 4 x 4 shifted grids
    pos, _, lay, _, info = patterns["flat"]
    r = layer_mixing_entropy(pos, lay, W_SET)
    assert r["cell_size"] == pytest.approx(0.25 * layer_thickness(pos, lay))
    assert len(r["M_grid"]) == 16 and r["M"] == pytest.approx(np.mean(r["M_grid"]))
    assert r["M_grid"][0] == layer_mixing_entropy(pos, lay, W_SET, offsets=1)["M"]
    assert max(r["M_grid"]) < 0.2  # every grid: unmixed


def test_sorting_index_and_roughness(patterns):
    """Columns of w = 4 d.  The count-based boundary height of a column is
    within g of the column mean of the boundary curve, g = half the largest
    vertical gap between consecutive grains (row spacing 0.883 d plus twice
    the 0.25 d jitter: g = 0.69 d), and the column mean of
    h(x) = A (|sin(pi x / lam)| - 2/pi) is within w^2 A pi^2 / (24 lam^2) of
    h at the column centre where h is smooth and within w A pi / (4 lam) in
    a column holding a kink.  |std(a) - std(b)| <= rms(a - b), so the
    roughness R is within the rms of those per-column bounds of the std of h
    at the column centres.  Flat layers: R <= g.  Sorting index: 0 for flat
    layers exactly (tags by height); for cusps at most the grains inside
    each column's band of boundary heights over the random expectation;
    for mixed tags 1 within 4 standard errors (hypergeometric variances,
    boundaries added as if fully correlated)."""
    w = 4 * D
    g = 0.5 * (0.883 + 0.5) * D
    pos, _, lay, _, info = patterns["flat"]
    r = interface_roughness(pos, lay, W_SET, w, D)
    assert r["n_boundaries"] == 7 and r["sorting_index"] == 0.0
    assert r["roughness"] <= g / D
    pos, _, lay, _, info = patterns["cusped"]
    A, lam = info["amplitude"], info["wavelength"]
    r = interface_roughness(pos, lay, W_SET, w, D)
    xc = r["x"]
    wcol = r["column_width"]
    h = A * (np.abs(np.sin(np.pi * xc / lam)) - 2 / np.pi)
    kinks = np.arange(0, W_SET + lam / 2, lam)
    has_kink = np.array([np.any(np.abs(kinks - x) <= wcol / 2) for x in xc])
    e = g + np.where(has_kink, wcol * A * np.pi / (4 * lam), wcol ** 2 * A * np.pi ** 2 / (24 * lam ** 2))
    tol = np.sqrt(np.mean(e ** 2)) / D
    assert abs(r["roughness"] - np.std(h) / D) <= tol, (r["roughness"], np.std(h) / D, tol)
    assert r["roughness"] > 10 * interface_roughness(*patterns["flat"][0:1], patterns["flat"][2], W_SET, w, D)[
        "roughness"]
    # sorting index of the cusps: bounded by the grains in the boundary bands
    ih = interface_heights(pos, lay, W_SET, w)
    col = np.clip((pos[:, 0] / wcol).astype(int), 0, xc.size - 1)
    band, expected = 0, 0.0
    for j in range(xc.size):
        xs = np.linspace(j * wcol, (j + 1) * wcol, 100)
        hx = A * (np.abs(np.sin(np.pi * xs / lam)) - 2 / np.pi)
        yj = pos[col == j, 1]
        for b in info["boundaries"]:
            band += np.sum((yj >= b + hx.min()) & (yj <= b + hx.max()))
        for k in range(7):
            nk = np.sum(np.isin(lay[col == j], ih["order"][:k + 1]))
            expected += nk * (yj.size - nk) / yj.size
    assert 0 < ih["sorting_index"] <= band / expected
    # mixed: 1 within 4 standard errors
    pos, _, lay, _, info = patterns["mixed"]
    ih = interface_heights(pos, lay, W_SET, w)
    col = np.clip((pos[:, 0] / wcol).astype(int), 0, xc.size - 1)
    mean, sd = 0.0, 0.0
    for k in range(7):
        var_k = 0.0
        for j in range(xc.size):
            sel = col == j
            n = sel.sum()
            nk = np.sum(np.isin(lay[sel], ih["order"][:k + 1]))
            mean += nk * (n - nk) / n
            var_k += nk * ((n - nk) / n) * (nk / n) * (n - nk) / (n - 1)
        sd += np.sqrt(var_k)
    assert abs(ih["sorting_index"] - 1.0) < 4 * sd / mean, (ih["sorting_index"], sd / mean)


def test_intermediate_exponent_finds_the_regime_between_release_and_growth():
    """A separation that accelerates from rest (y ~ t^2 for t << t1), then
    grows as t^0.5, and is overtaken by an exponential (the instability):
    the intermediate exponent is the fitted b over a window at the slope's
    minimum between the two; it must lie within the range of the exact local
    slope d ln y / d ln t over the window it reports (that range is the
    curvature of the joins, the derived tolerance), and that window must be
    in the t^0.5 regime (exact slope below 0.7, after 3 t1). A pure power
    law has no slope maximum after its start: no intermediate regime."""
    t1, tau, c = 0.002, 0.01, 0.0019

    def law(t):
        return (t / t1) ** 2 / (1 + (t / t1) ** 1.5) + c * np.exp(t / tau)

    t = np.arange(0.0, 0.1, 0.002)
    r = intermediate_exponent(t, law(t))
    fine = np.geomspace(r["tmin"], r["tmax"], 400)
    exact = np.gradient(np.log(law(fine)), np.log(fine))
    assert exact.min() - 1e-3 <= r["b"] <= exact.max() + 1e-3, (r, exact.min(), exact.max())
    assert r["tmin"] > 3 * t1 and exact.max() < 0.7 and abs(r["b"] - 0.5) < 0.2, r
    assert r["slope_max"] > 3 and r["t_slope_max"] > r["tmax"]
    with pytest.raises(ValueError):
        intermediate_exponent(t, 1e-4 * t ** 1.5 * (1 + 0.1 * t))


def _block_snapshot(pos, r, t, W, H):
    from gritpy.io import Snapshot
    n = pos.shape[0]
    return Snapshot(path="", time=t, step=0, n_grains=n, cell_width=W, cell_height=H, grain_diameter=2 * r,
                    position=pos, velocity=np.zeros_like(pos), radius=np.full(n, r), id=np.arange(n),
                    layer=np.zeros(n, dtype=np.int64), tracer=np.zeros(n, dtype=np.int64))


def test_packing_compaction_translation_and_stretched_top():
    """fig. 6.2's measures on a lattice block: a translation moves the surfaces and the
    centre of mass by its length and leaves the upper zone's density; stretching the upper
    part by 1.25 leaves 1/1.25 = 0.8 of the density in the zone"""
    from gritpy.mixing import packing_compaction

    r, W, H = 7e-5, 0.0098, 0.028  # bins of 5 d (14 x 40): 5 lattice rows and columns each, 4 rows once stretched
    xs = r + 2 * r * np.arange(70)
    ys = 0.0077 + r + 2 * r * np.arange(70)  # the block fills bin rows 11 ... 24
    X, Y = np.meshgrid(xs, ys)
    p0 = np.column_stack([X.ravel(), Y.ravel()])
    H0 = ys[-1] - ys[0]
    b = 5 * 2 * r  # bin_diameters 5
    p1 = p0 - np.array([0, 2 * b])  # down by two bins: the binned densities stay exact
    yc = ys[-1] - 0.3 * H0  # the stretch starts below the zone (0.25 H0 from the top)
    p2 = p0.copy()
    up = p2[:, 1] > yc
    p2[up, 1] = yc + (p2[up, 1] - yc) * 1.25
    c = packing_compaction([_block_snapshot(p, r, t, W, H) for p, t in ((p0, 0), (p1, 1), (p2, 2))],
                           zone=0.25, bin_diameters=5, low=0.9)
    assert c["zone_depth"] == pytest.approx(0.25 * H0 * (1 - 0.04), rel=0.05)  # surfaces at the 2 % quantiles
    np.testing.assert_allclose([c["bottom_drop"][1], c["top_drop"][1], c["com_drop"][1]], 2 * b, rtol=1e-9)
    assert c["dilation"][1] == pytest.approx(1.0, abs=1e-9)
    assert c["low_area"][0] == 0 and c["low_area"][1] == 0
    assert c["bottom_drop"][2] == pytest.approx(0, abs=1e-12)
    assert c["top_drop"][2] == pytest.approx(-0.25 * (ys[-1] - yc), rel=0.1)  # the top rose
    assert c["dilation"][2] == pytest.approx(0.8, abs=0.03)
    assert c["low_area"][2] > 0.7


def test_gap_contrast_dense_finger_against_raining_grains():
    """fig. 5.1's contrast on a lattice block: 100 grains moved as one block of 2 x 2 bins into
    the gap sit at the packing's density (1) and leave 66 of the 70 bins of their rows empty;
    the same grains one per bin sit at 1/25 of it (a bin holds 25 lattice sites)"""
    from gritpy.mixing import at_arrival, at_fallen_fraction, gap_contrast

    r, W, H = 7e-5, 0.0098, 0.028  # bins of 5 d: 14 x 40, 5 lattice sites a side
    b = 10 * r
    xs = r + 2 * r * np.arange(70)
    ys = 0.0077 + r + 2 * r * np.arange(70)  # bin rows 11 ... 24
    X, Y = np.meshgrid(xs, ys)
    p0 = np.column_stack([X.ravel(), Y.ravel()])
    block = (p0[:, 0] < 2 * b) & (p0[:, 1] < 0.0077 + 2 * b)  # 10 x 10 grains, bins (11-12, 0-1)
    assert block.sum() == 100
    p1 = p0.copy()
    p1[block, 1] -= 6 * b  # to bin rows 5-6, lattice-aligned
    p2 = p0.copy()
    k = np.arange(100)
    p2[block] = np.column_stack([(k % 14 + 0.5) * b, (k // 14 + 0.5) * b])  # one grain in each of 100 gap bins
    c = gap_contrast([_block_snapshot(p, r, t, W, H) for p, t in ((p0, 0), (p1, 1), (p2, 2))],
                     bin_diameters=5, margin_diameters=2, empty=0.1)
    assert c["zone_top"] == pytest.approx(10 * b)  # the lowest centre 0.0077 + r, less 2 d, rounded down to a bin row
    assert c["fallen_fraction"] == pytest.approx([0, 100 / 4900, 100 / 4900])
    assert np.isnan(c["finger_density"][0])
    assert c["finger_density"][1] == pytest.approx(1.0, abs=1e-12)
    assert c["finger_density"][2] == pytest.approx(1 / 25, abs=1e-12)
    np.testing.assert_allclose(c["finger_density_q"][2], 1 / 25)
    assert c["empty_area"][1] == pytest.approx(66 / 70)
    assert c["empty_area"][2] == pytest.approx(1.0)  # single grains are below 0.1 x the packing's density
    assert c["lowest"][1] == pytest.approx(0.0077 + r - 6 * b)
    rows = at_fallen_fraction(c, (0.01, 0.5))
    assert len(rows) == 1 and rows[0]["time"] == 1
    # the floor rows: the block of snapshot 1 (bin rows 5-6) is a floor pile when the first
    # 7 rows (35 d) are left out: no fallen grain, all 100 on the floor rows
    cf = gap_contrast([_block_snapshot(p, r, t, W, H) for p, t in ((p0, 0), (p1, 1), (p2, 2))],
                      bin_diameters=5, margin_diameters=2, empty=0.1, floor_diameters=35)
    assert cf["zone_bottom"] == pytest.approx(7 * b)
    assert cf["fallen_fraction"][1] == 0 and cf["floor_fraction"][1] == pytest.approx(100 / 4900)
    assert cf["fallen_fraction"][2] == pytest.approx(2 / 4900)  # the single grains: 14 in each of rows 0-6, 2 in row 7
    assert cf["floor_fraction"][2] == pytest.approx(98 / 4900)
    assert cf["finger_density"][2] == pytest.approx(1 / 25, abs=1e-12)
    assert c["lowest_all"][1] == pytest.approx(0.0077 + r - 6 * b)
    # the first grain lands: the single grains' lowest row is at 0.5 bin = 2.5 d over the floor
    assert at_arrival(c, within=1) is None
    arr = at_arrival(c, within=3)
    assert arr["time"] == 2 and arr["floor_fraction"] == 0 and arr["finger_density"] == pytest.approx(1 / 25)
    # the density's wave number: the block's rows hold a box 2 of 14 bins wide, whose power
    # 4 cos^2(pi m / 14) peaks at the longest wave, m = 1; columns one bin apart are the grid's
    # shortest wave, k = pi / b, peak and mean alike
    assert np.isnan(c["k_mean"][0])
    assert c["k_dominant"][1] == pytest.approx(2 * np.pi / (14 * b), rel=1e-12)
    p3 = p0.copy()
    cols = np.flatnonzero(block)[:70]
    p3[cols] = np.column_stack([(2 * (np.arange(70) % 7) + 0.5) * b, (np.arange(70) // 7 + 0.5) * b])
    c3 = gap_contrast([_block_snapshot(p, r, t, W, H) for p, t in ((p0, 0), (p3, 1))], bin_diameters=5,
                      margin_diameters=2)
    assert c3["k_dominant"][1] == pytest.approx(np.pi / b, rel=1e-12)
    assert c3["k_mean"][1] == pytest.approx(np.pi / b, rel=1e-12)
    with pytest.raises(ValueError, match="no gap"):
        gap_contrast([_block_snapshot(p0, r, 0, W, H)], bin_diameters=5, floor_diameters=60)


def test_excess_at_drop_interpolates_the_first_crossing():
    """r at given drops: linear between the frames around the first crossing, so a layer that
    swings back is read on its way down; None where the drop never gets there."""
    from gritpy.mixing import excess_at_drop
    drop = np.array([0.0, 1.0, 2.0, 1.5, 3.0])      # down, back (the swing), down again
    excess = np.array([0.0, 0.1, 0.3, 0.8, 1.0])
    got = excess_at_drop(drop, excess, [0.5, 1.75, 2.5, 4.0])
    assert got[0]["excess"] == pytest.approx(0.05) and got[0]["frame"] == 1
    assert got[1]["excess"] == pytest.approx(0.25) and got[1]["frame"] == 2    # not the swing's 1.75 at frame 3
    assert got[2]["excess"] == pytest.approx(0.8 + 0.2 * 2 / 3) and got[2]["frame"] == 4     # between 1.5 (0.8) and 3.0 (1.0)
    assert got[3]["excess"] is None and got[3]["frame"] is None
