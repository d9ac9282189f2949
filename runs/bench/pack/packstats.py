#!/usr/bin/env python3
"""Packing statistics of a grit snapshot or cached packing (HDF5): 2-D solid fraction (bulk and
its vertical profile), height, overlaps. Usage: packstats.py FILE [--bins N] [--json OUT]

  height     the mean height of the free surface: the top of the highest grain in each
             column of width 2 d (the packing is turned over: measured from the top wall)
  phi bulk   area of the disks whose centres lie in the window 3 d from the walls and the
             free surface, over the window area (exact enough for windows >> d)
  profile    the same in N horizontal slabs of the packing height
  overlaps   grain pairs in contact (a + b - r > 0): max and mean, in % of d
"""
import argparse
import json
import sys

import h5py
import numpy as np
from scipy.spatial import cKDTree


def stats(path, bins=10):
    with h5py.File(path, "r") as f:
        g = f["grains"]
        p = np.asarray(g["position"][()]).reshape(-1, 2)
        r = np.asarray(g["radius"][()]).ravel()
        W, H, d = float(f.attrs["cell_width"]), float(f.attrs["cell_height"]), float(f.attrs["grain_diameter"])
    y = p[:, 1].copy()
    flipped = np.mean(y) > 0.5 * H
    if flipped:  # measure from the wall the packing rests on
        y = H - y
    x = p[:, 0]
    cols = np.minimum((x / (2 * d)).astype(int), int(W / (2 * d)) - 1)
    tops = np.full(cols.max() + 1, 0.0)
    np.maximum.at(tops, cols, y + r)
    height = float(np.mean(tops[tops > 0]))
    area = np.pi * r * r

    def frac(y0, y1, x0=3 * d, x1=W - 3 * d):
        m = (y >= y0) & (y < y1) & (x >= x0) & (x < x1)
        return float(area[m].sum() / ((y1 - y0) * (x1 - x0)))

    phi = frac(3 * d, height - 3 * d)
    edges = np.linspace(0, height, bins + 1)
    prof = [frac(max(a, 0.0), b) for a, b in zip(edges[:-1], edges[1:])]
    tree = cKDTree(p)
    pairs = tree.query_pairs(2.2 * r.max(), output_type="ndarray")
    dist = np.linalg.norm(p[pairs[:, 0]] - p[pairs[:, 1]], axis=1)
    ov = r[pairs[:, 0]] + r[pairs[:, 1]] - dist
    ov = ov[ov > 0]
    return {"file": path, "n": int(len(r)), "height_m": height, "gap_below_m": H - height if flipped else None,
            "phi_bulk": phi, "profile_edges_m": edges.tolist(), "phi_profile": prof,
            "contacts_per_grain": 2 * len(ov) / len(r), "overlap_max_pct_d": 100 * float(ov.max(initial=0)) / d,
            "overlap_mean_pct_d": 100 * float(ov.mean()) / d if len(ov) else 0.0}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("file")
    ap.add_argument("--bins", type=int, default=10)
    ap.add_argument("--json")
    a = ap.parse_args()
    s = stats(a.file, a.bins)
    print(f"{s['n']} grains: height {1e3 * s['height_m']:.2f} mm, bulk phi {s['phi_bulk']:.4f}, contacts/grain {s['contacts_per_grain']:.2f}, "
          f"overlap max {s['overlap_max_pct_d']:.3f} % d, mean {s['overlap_mean_pct_d']:.4f} % d")
    print("phi profile (bottom to top): " + " ".join(f"{v:.3f}" for v in s["phi_profile"]))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(s, f, indent=1)


if __name__ == "__main__":
    sys.exit(main())
