"""Issue 16.7: the CIV frame pair picked from the grains' own velocities.

Snapshots as camera frames: for each analysed time the partner snapshot is
the one for which the fastest 10 % of the grains move 0.9-3.2 d (about
2 d) within the CIV search; a warning says which -out_interval to use when
no snapshot reaches that window."""

import contextlib
import io
import json

import numpy as np
import pytest

from gritpy.civ import (MULTIPASS_SEARCH, NEAR_SEARCH, THESIS_DMAX, THESIS_DMIN, THESIS_PIXEL,
                        grain_speed_percentiles, pick_frame_pair)
from gritpy.figures import velocity_field
from gritpy.io import scan_snapshots
from gritpy.synthetic import write_run

D = 140e-6
V = 0.05  # m/s downwards: 2 d in 5.6 ms, the window 0.9-3.2 d is 2.5-9.0 ms


def _uniform_run(path, times, v=V):
    """A 0.5 x 0.8 cm cell whose grains all fall at speed ``v``."""
    def traj(p0, tt):
        return p0[None] + np.array([0.0, -v])[None, None] * tt[:, None, None]

    write_run(str(path), traj, times, cell_width=0.005, cell_height=0.008, bottom=0.003, top=0.006)
    return scan_snapshots(str(path))


def _cli(*args):
    from gritpy.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


@pytest.mark.parametrize("interval", [0.25e-3, 1e-3, 2e-3, 4e-3])
def test_auto_spacing_puts_p90_in_window(interval):
    """Snapshots every 0.25-4 ms: the partner gives p90 |v| dt in 0.9-3.2 d,
    within the search, closest to 2 d, and no warning."""
    times = np.arange(0.0, 0.03 + 1e-12, interval)
    px_speed = V / THESIS_PIXEL[1]
    for k in (0, 3, len(times) // 2):
        r = pick_frame_pair(times, k, V, D, px_speed, MULTIPASS_SEARCH)
        d = V * r["dt"] / D
        assert r["a"] == k and r["b"] > k and r["in_window"] and not r["warnings"]
        assert THESIS_DMIN <= d <= THESIS_DMAX and r["p90_diameters"] == pytest.approx(d)
        assert px_speed * r["dt"] <= NEAR_SEARCH * MULTIPASS_SEARCH
        assert abs(d - 2.0) <= 0.5 * V * interval / D + 1e-9  # the best available spacing around 2 d
    assert r["window_dt"] == pytest.approx([THESIS_DMIN * D / V, THESIS_DMAX * D / V])


def test_search_limit_caps_the_spacing():
    """A search of 3 px (0.7 x 3 = 2.1 px = 1.47 d at these pixels) caps the
    displacement below 3.2 d and below the 2 d aim."""
    times = np.arange(0.0, 0.03 + 1e-12, 0.25e-3)
    px_speed = V / THESIS_PIXEL[1]
    r = pick_frame_pair(times, 0, V, D, px_speed, followable=3)
    assert r["in_window"] and px_speed * r["dt"] <= NEAR_SEARCH * 3
    assert r["aim_dt"] == pytest.approx(NEAR_SEARCH * 3 / px_speed)


def test_warning_when_snapshots_too_far_apart():
    """Snapshots 20 ms apart (the camera interval of the water/glycerol
    scenes) with grains at 5 cm/s: 7 d between neighbours; the nearest is
    used, and the warning names a usable -out_interval."""
    times = np.arange(0.0, 0.2 + 1e-12, 0.02)
    r = pick_frame_pair(times, 2, V, D, V / THESIS_PIXEL[1])
    assert r["b"] == 3 and not r["in_window"] and len(r["warnings"]) == 1
    w = r["warnings"][0]
    assert "too coarse" in w and "-out_interval" in w
    aim = float(w.split("-out_interval ")[1].split()[0])
    assert THESIS_DMIN <= V * aim / D <= THESIS_DMAX


def test_warning_when_run_ends_too_soon_and_fixed_spacing():
    times = np.arange(0.0, 0.004 + 1e-12, 0.5e-3)
    r = pick_frame_pair(times, 6, V, D, V / THESIS_PIXEL[1])
    assert r["b"] == 8 and not r["in_window"] and "end too soon" in r["warnings"][0]
    r = pick_frame_pair(times, 6, 0.0, D, 0.0)
    assert "at rest" in r["warnings"][0]
    # a given spacing takes the nearest available one
    times = np.arange(0.0, 0.03 + 1e-12, 1e-3)
    r = pick_frame_pair(times, 2, V, D, V / THESIS_PIXEL[1], spacing=4.4e-3)
    assert r["dt"] == pytest.approx(4e-3) and r["in_window"]
    r = pick_frame_pair(times, 2, V, D, V / THESIS_PIXEL[1], spacing=0.02)
    assert not r["in_window"] and "--frame-spacing auto" in r["warnings"][0]
    # the last snapshot pairs with an earlier one
    r = pick_frame_pair(times, len(times) - 1, V, D, V / THESIS_PIXEL[1])
    assert r["b"] == len(times) - 1 and r["a"] < r["b"] and r["in_window"]


def test_speed_percentiles():
    v = np.zeros((100, 2))
    v[90:, 1] = -1.0  # 10 grains at 1 m/s, p90 between 0 and 1
    v[95:, 1] = -2.0
    s, px = grain_speed_percentiles(v, (1e-4, 2e-4))
    assert s == pytest.approx(np.percentile(np.hypot(v[:, 0], v[:, 1]), 90))
    assert px == pytest.approx(s / 2e-4)


def test_velocity_field_civ_uses_picked_pair(tmp_path):
    """On a synthetic run with snapshots every 1 ms, CIV runs on the picked
    pair (6 ms: 2.1 d) and measures the fall speed."""
    e = _uniform_run(tmp_path / "u", np.arange(0.0, 0.02 + 1e-12, 1e-3))
    info = {}
    ux, uy, _, t = velocity_field(e, 2, "civ", info=info)
    assert info["dt"] == pytest.approx(6e-3) and info["in_window"] and info["frame_times"] == pytest.approx([2e-3, 8e-3])
    assert THESIS_DMIN <= info["p90_diameters"] <= THESIS_DMAX
    assert np.nanmedian(uy) == pytest.approx(-V, rel=0.1)


def test_cli_autocorr_reports_pairs_and_warns(tmp_path):
    run = tmp_path / "u"
    _uniform_run(run, np.arange(0.0, 0.02 + 1e-12, 1e-3))
    code, out, err = _cli("autocorr", run, "-o", tmp_path / "a.png", "--times", "2", "--source", "civ",
                          "--t-end", "0.01", "--json", tmp_path / "a.json")
    assert code == 0, err
    a = json.loads((tmp_path / "a.json").read_text())
    assert a["frame_spacing"] == "auto" and len(a["frame_pairs"]) == 2
    assert all(THESIS_DMIN <= fp["p90_diameters"] <= THESIS_DMAX for fp in a["frame_pairs"])
    assert out.count("ms apart") == 2 and "warning" not in err
    # too coarse: snapshots 20 ms apart
    coarse = tmp_path / "c"
    _uniform_run(coarse, np.arange(0.0, 0.1 + 1e-12, 0.02))
    code, out, err = _cli("autocorr", coarse, "-o", tmp_path / "c.png", "--times", "2", "--source", "civ")
    assert code == 0 and "-out_interval" in err and "too coarse" in err
    with pytest.raises(SystemExit) as ex:
        _cli("autocorr", run, "-o", tmp_path / "f.png", "--source", "civ", "--frame-spacing", "x")
    assert ex.value.code == 2


def test_cli_figures_civ_writes_pairs(tmp_path):
    run = tmp_path / "u"
    _uniform_run(run, np.arange(0.0, 0.012 + 1e-12, 1e-3))
    code, out, err = _cli("figures", run, "-o", tmp_path / "f", "--source", "civ", "--times", "2")
    assert code == 0, err
    pairs = json.loads((tmp_path / "f" / "figures.json").read_text())["autocorrelation"][0]["frame_pairs"]
    assert [fp["dt"] for fp in pairs] == pytest.approx([6e-3, 6e-3])
    assert "velocity autocorrelation from CIV" in out and out.count("6 ms apart") == 2
