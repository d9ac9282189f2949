"""Numbers quoted in docs/thesis.md that come from synthetic data.

    cd python && /usr/bin/python3 benchmarks/thesis_definitions.py

Everything here is synthetic (gritpy.synthetic) or a closed form: no grit run.
"""

import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from gritpy.mixing import (fit_broken_power_law, fit_power_law, interface_roughness,  # noqa: E402
                           layer_mixing_entropy, local_slope)
from gritpy.synthetic import (CUSP_STD, LAW_EXPONENTS, expected_excess_path, expected_pair_separation,  # noqa: E402
                              layered_packing, rice_mean)

D = 140e-6


def section(title):
    print()
    print(f"## {title}")


def main():
    # initial pair distances: uniform in 1-1.9 d (as synthetic.dimers), mean 1.45 d
    r0 = np.linspace(1.0, 1.9, 200) * D

    section("1. local slope of each reading against s / <r0> (s: per-component std of the relative displacement)")
    print("law          s/<r0>:   0.1    0.3    1      3      10     30")
    rel = np.array([0.1, 0.3, 1.0, 3.0, 10.0, 30.0])
    for law, b in LAW_EXPONENTS.items():
        s = np.geomspace(1e-3, 1e3, 2001) * r0.mean()
        t = (s / r0.mean()) ** (1.0 / b)
        for kind in ("mean", "vector", "mean-change"):
            y = expected_pair_separation(r0, s, kind)
            ls = local_slope(t, y)
            vals = [ls[np.argmin(np.abs(s / r0.mean() - q))] for q in rel]
            print(f"{law:10s} {kind:11s}" + "".join(f" {v:6.3f}" for v in vals))

    section("2. accelerated separation (relative displacement ~ t^2, grains released from rest) seen through <|r_ij|>")
    s = np.geomspace(1e-2, 1e2, 801) * r0.mean()
    t = np.sqrt(s / r0.mean())  # s ~ t^2
    y = expected_pair_separation(r0, s, "mean")
    for lo, hi in ((0.3, 3.0), (1.0, 3.0), (0.5, 5.0), (1.0, 10.0), (3.0, 30.0)):
        ok = (s >= lo * r0.mean()) & (s <= hi * r0.mean())
        f = fit_power_law(t[ok], y[ok])
        print(f"  fit over s/<r0> in [{lo:g}, {hi:g}] (<|r|>/<r0> from {y[ok][0] / r0.mean():.2f} to "
              f"{y[ok][-1] / r0.mean():.2f}): b = {f.b:.3f}   (vector reading: exactly 2)")

    section("3. one Richardson law (b = 1.5) seen through <|r_ij|>: two-segment fit over s/<r0> in [0.1, 30]")
    s = np.geomspace(0.1, 30, 61) * r0.mean()
    t = (s / r0.mean()) ** (1 / 1.5)
    y = expected_pair_separation(r0, s, "mean")
    bk = fit_broken_power_law(t, y)
    print(f"  early b1 = {bk.b1:.3f}, late b2 = {bk.b2:.3f}, break at s/<r0> = "
          f"{(bk.t_c ** 1.5):.2f}")
    for lo, hi in ((0.3, 1.0), (0.5, 2.0), (3.0, 30.0)):
        ok = (s >= lo * r0.mean()) & (s <= hi * r0.mean())
        print(f"  fit over s/<r0> in [{lo:g}, {hi:g}]: b = {fit_power_law(t[ok], y[ok]).b:.3f}")

    section("4. time origin: ballistic vector reading y = c (t - t0), fitted against t from a wrong origin")
    t = np.arange(1, 61) * 1e-3  # frames every 1 ms up to 60 ms
    for t0 in (-1e-3, -0.5e-3, 0.5e-3):
        y = t - t0
        for lo in (1e-3, 6e-3):
            f = fit_power_law(t, y, tmin=lo)
            print(f"  true origin {t0 * 1e3:+.1f} ms, window [{lo * 1e3:g}, 60] ms: b = {f.b:.3f}")

    section("5. excess path length of a random walk plus drift against the frame interval (closed form)")
    V, Dif, T = 0.1, 2e-7, 0.04
    print(f"  V = {V} m/s, D = {Dif} m^2/s, t = {T} s; r(tau) [um]:")
    for tau in (1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 2e-2):
        r = float(expected_excess_path(T, tau, V, Dif))
        step = float(rice_mean(V * tau, np.sqrt(2 * Dif * tau)))
        print(f"  tau = {tau * 1e3:6.2f} ms: r = {r * 1e6:8.2f} um   (E|step|/tau = {step / tau:.4f} m/s; "
              f"fine limit sqrt(pi D / tau) = {np.sqrt(np.pi * Dif / tau):.4f}, coarse t D/(V tau) = "
              f"{T * Dif / (V * tau) * 1e6:.2f} um)")

    section("6. settled-pattern measures on synthetic packings (1.25 x 2 cm cell, 8 layers, columns 4 d; "
            "M with boxes of 1/4 layer (aligned with the flat boundaries here) and of 0.3 layer (not aligned))")
    for name, amp in (("flat", 0.0), ("cusped", 0.001), ("cusped", 0.002), ("cusped", 0.004), ("mixed", 0.0)):
        pos, _, lay, _, info = layered_packing(name, amplitude=amp, cell_width=0.0125, cell_height=0.02, seed=3)
        m = layer_mixing_entropy(pos, lay, 0.0125)
        m3 = layer_mixing_entropy(pos, lay, 0.0125, cell_fraction=0.3)
        r = interface_roughness(pos, lay, 0.0125, 4 * D, D)
        print(f"  {name:6s} A = {amp * 1e3:3.1f} mm: M = {m['M']:.3f} +- {m['se_M']:.3f} "
              f"(0.3 layer: {m3['M']:.3f} +- {m3['se_M']:.3f}), sorting index "
              f"{r['sorting_index']:.3f}, roughness {r['roughness']:.2f} d (A x {CUSP_STD:.4f} = "
              f"{amp * CUSP_STD / D:.2f} d), {pos.shape[0]} grains, layer {info['thickness'] / D:.1f} d, "
              f"{pos.shape[0] / m['n_boxes']:.1f} grains per 1/4-layer box")


if __name__ == "__main__":
    main()
