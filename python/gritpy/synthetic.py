"""Synthetic grit-format data (for tests, demonstrations and validation).

Nothing here is physics: grains are placed on a jittered triangular
lattice and moved by prescribed displacement fields, so that analysis
results can be compared with known answers.
"""

from __future__ import annotations

import os
from typing import Callable, Optional

import numpy as np

from .io import write_snapshot

__all__ = ["packing", "cellular_displacement", "write_pair", "write_run", "Texture", "particle_images",
           "affine_mapping"]


def packing(
    cell_width: float = 0.05,
    cell_height: float = 0.08,
    diameter: float = 140e-6,
    bottom: float = 0.015,
    top: Optional[float] = None,
    spread: float = 0.10,
    spacing: float = 1.02,
    jitter: float = 0.25,
    tracer_fraction: float = 0.10,
    layer_thickness: Optional[float] = None,
    seed: int = 0,
):
    """Grains on a jittered triangular lattice between ``bottom`` and ``top``.

    Returns (position (N,2), radius (N,), layer (N,), tracer (N,)); radii
    uniform in d/2 (1 +- spread); lattice constant ``spacing`` x d; layers of
    ``layer_thickness`` (default 10 d) numbered from the bottom of the
    packing; ``tracer_fraction`` of the grains drawn at random as tracers.
    """
    rng = np.random.default_rng(seed)
    top = cell_height - 0.5 * diameter if top is None else top
    a = spacing * diameter
    dy = a * np.sqrt(3.0) / 2.0
    ys = np.arange(bottom + 0.5 * diameter, top, dy)
    if ys.size == 0 or cell_width < diameter:
        raise ValueError("packing: no room for grains between bottom and top")
    rows = []
    for k, y in enumerate(ys):
        x0 = 0.5 * diameter + (0.5 * a if k % 2 else 0.0)
        xs = np.arange(x0, cell_width - 0.5 * diameter, a)
        rows.append(np.column_stack([xs, np.full(xs.size, y)]))
    pos = np.concatenate(rows)
    pos += rng.uniform(-jitter, jitter, pos.shape) * diameter
    pos[:, 0] = np.clip(pos[:, 0], 0.5 * diameter, cell_width - 0.5 * diameter)
    pos[:, 1] = np.clip(pos[:, 1], 0.5 * diameter, cell_height - 0.5 * diameter)
    n = pos.shape[0]
    radius = 0.5 * diameter * rng.uniform(1.0 - spread, 1.0 + spread, n)
    lt = 10 * diameter if layer_thickness is None else layer_thickness
    layer = np.floor((pos[:, 1] - bottom) / lt).astype(np.int64)
    tracer = (rng.random(n) < tracer_fraction).astype(np.int64)
    return pos, radius, layer, tracer


def cellular_displacement(
    amplitude: float, drift: float, wavelength: float
) -> Callable[[np.ndarray], np.ndarray]:
    """Smooth, divergence-free displacement field (cells of size
    wavelength/2) plus a uniform downward drift: returns f(pos) -> (N, 2)."""
    k = 2.0 * np.pi / wavelength

    def f(pos):
        x, y = pos[:, 0], pos[:, 1]
        ux = amplitude * np.sin(k * x) * np.cos(k * y)
        uy = -drift - amplitude * np.cos(k * x) * np.sin(k * y)
        return np.column_stack([ux, uy])

    return f


def _attrs(cell_width, cell_height, diameter):
    return dict(cell_width=cell_width, cell_height=cell_height, grain_diameter=diameter)


def write_pair(
    directory: str,
    displacement: Callable[[np.ndarray], np.ndarray],
    dt: float = 1e-3,
    cell_width: float = 0.05,
    cell_height: float = 0.08,
    diameter: float = 140e-6,
    seed: int = 0,
    **packing_kw,
):
    """Two snapshots (snap_00000.h5, snap_00001.h5) of a packing moved by
    ``displacement(pos)`` between them; velocity = displacement / dt.
    Returns the two paths."""
    os.makedirs(directory, exist_ok=True)
    pos, rad, layer, tracer = packing(cell_width, cell_height, diameter, seed=seed, **packing_kw)
    d = displacement(pos)
    v = d / dt
    paths = []
    for k, p in enumerate((pos, pos + d)):
        path = os.path.join(directory, f"snap_{k:05d}.h5")
        write_snapshot(path, p, v, rad, time=k * dt, step=k * 100, layer=layer, tracer=tracer,
                       options="-synthetic pair", **_attrs(cell_width, cell_height, diameter))
        paths.append(path)
    return paths


def write_run(
    directory: str,
    trajectory: Callable[[np.ndarray, np.ndarray], np.ndarray],
    times,
    cell_width: float = 0.0125,
    cell_height: float = 0.02,
    diameter: float = 140e-6,
    seed: int = 0,
    with_fields: bool = False,
    **packing_kw,
):
    """A run directory: grains start on a packing; ``trajectory(pos0, times)``
    returns their positions (T, N, 2) at all times; velocities are the time
    derivative by finite differences (numpy.gradient).  Returns the paths."""
    os.makedirs(directory, exist_ok=True)
    pos0, rad, layer, tracer = packing(cell_width, cell_height, diameter, seed=seed, **packing_kw)
    times = np.asarray(times, dtype=np.float64)
    traj = np.asarray(trajectory(pos0, times), dtype=np.float64)
    if traj.shape != (times.size,) + pos0.shape:
        raise ValueError(f"trajectory returned shape {traj.shape}, expected {(times.size,) + pos0.shape}")
    vel = np.gradient(traj, times, axis=0) if times.size > 1 else np.zeros_like(traj)
    kw = {}
    if with_fields:
        mx, my = 9, 13
        hx, hy = cell_width / (mx - 1), cell_height / (my - 1)
        kw = dict(fields={
            "solid_fraction": np.full((my, mx), 0.5),
            "pressure": np.zeros((my, mx)),
            "grain_velocity": np.zeros((my, mx, 2)),
        }, spacing=(hx, hy), origin=(0.0, 0.0))
    paths = []
    for k, t in enumerate(times):
        path = os.path.join(directory, f"snap_{k:05d}.h5")
        write_snapshot(path, traj[k], vel[k], rad, time=t, step=10 * k, layer=layer, tracer=tracer,
                       options="-synthetic run", **_attrs(cell_width, cell_height, diameter), **kw)
        paths.append(path)
    return paths


# --------------------------------------------------------------------------
# continuous random textures (exact shifts / rotations, no interpolation)
# --------------------------------------------------------------------------
class Texture:
    """Random grey-level texture T(x, y) = sqrt(2/M) sum_m cos(k_m . x + p_m).

    Wave vectors drawn from a Gaussian spectrum (that of white noise
    smoothed with a Gaussian of ``sigma`` pixels) and kept only for
    |k| < ``kmax`` (default 0.8 pi < pi, the Nyquist limit), so the sampled
    picture is alias-free and a shifted or rotated picture is obtained by
    evaluating T at moved coordinates: no interpolation error at all.
    T has unit variance; its autocorrelation is known exactly
    (:meth:`autocorrelation`).  Coordinates are in pixels (x = column,
    y = row)."""

    def __init__(self, sigma: float = 1.0, n_modes: int = 400, kmax: float = 0.8 * np.pi, seed: int = 0):
        rng = np.random.default_rng(seed)
        k = np.empty((0, 2))
        while k.shape[0] < n_modes:
            cand = rng.normal(0.0, 1.0 / (np.sqrt(2.0) * sigma), (4 * n_modes, 2))
            k = np.concatenate([k, cand[np.hypot(cand[:, 0], cand[:, 1]) < kmax]])
        self.k = k[:n_modes]
        self.phase = rng.uniform(0.0, 2.0 * np.pi, n_modes)

    def __call__(self, x, y) -> np.ndarray:
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        out = np.zeros(np.broadcast(x, y).shape)
        for (kx, ky), p in zip(self.k, self.phase):
            out += np.cos(kx * x + ky * y + p)
        return out * np.sqrt(2.0 / self.phase.size)

    def autocorrelation(self, sx, sy):
        """<T(x) T(x + s)> over the plane, for lag s = (sx, sy) pixels."""
        sx = np.asarray(sx, dtype=np.float64)[..., None]
        sy = np.asarray(sy, dtype=np.float64)[..., None]
        return np.mean(np.cos(self.k[:, 0] * sx + self.k[:, 1] * sy), axis=-1)

    def picture(self, shape, mean: float = 128.0, amplitude: float = 40.0, shift=(0.0, 0.0)):
        """mean + amplitude T(col - shift_col, row - shift_row): the content
        moved by ``shift`` = (columns, rows) pixels."""
        r, c = np.mgrid[0:shape[0], 0:shape[1]].astype(np.float64)
        return mean + amplitude * self(c - shift[0], r - shift[1])


# --------------------------------------------------------------------------
# particle images (the standard synthetic PIV test pictures)
# --------------------------------------------------------------------------
def particle_images(
    shape,
    mapping: Callable[[np.ndarray, np.ndarray], tuple],
    density: float = 0.05,
    diameter: float = 2.5,
    seed: int = 0,
    margin: float = 12.0,
    peak: float = 200.0,
    background: float = 10.0,
):
    """Two pictures of the same particles, before and after a known motion.

    Particles are placed uniformly at random, ``density`` per pixel (also
    ``margin`` px around the picture, so that particles can move in); in
    picture B each one sits at ``mapping(x, y)`` of its position (x, y) in
    A.  Coordinates are continuous pixels: x along columns, y along rows,
    pixel (r, c) covers [c, c+1) x [r, r+1), so its centre is (c + 0.5,
    r + 0.5).  A particle is a Gaussian spot of e^-2 diameter ``diameter``
    px (standard deviation diameter/4) with peak intensity drawn in
    [0.7, 1] ``peak``, integrated exactly over each pixel's area (erf), so
    the pictures carry no interpolation error; ``background`` is added.
    Returns (A, B) as float arrays.
    """
    from scipy.special import erf

    rng = np.random.default_rng(seed)
    H, W = int(shape[0]), int(shape[1])
    n = rng.poisson(density * (H + 2 * margin) * (W + 2 * margin))
    x = rng.uniform(-margin, W + margin, n)
    y = rng.uniform(-margin, H + margin, n)
    xb, yb = mapping(x, y)
    s = diameter / 4.0
    k = int(np.ceil(3.0 * s)) + 1
    amp = peak * rng.uniform(0.7, 1.0, n) * 2.0 * np.pi * s * s  # so that the continuous peak is `peak`
    root2s = np.sqrt(2.0) * s

    def draw(px, py):
        img = np.zeros(H * W)
        c0 = np.floor(px).astype(np.int64)
        r0 = np.floor(py).astype(np.int64)
        for dr in range(-k, k + 1):
            r = r0 + dr
            ey = 0.5 * (erf((r + 1 - py) / root2s) - erf((r - py) / root2s))
            for dc in range(-k, k + 1):
                c = c0 + dc
                ex = 0.5 * (erf((c + 1 - px) / root2s) - erf((c - px) / root2s))
                ok = (r >= 0) & (r < H) & (c >= 0) & (c < W)
                img += np.bincount(r[ok] * W + c[ok], (amp * ex * ey)[ok], minlength=H * W)
        return img.reshape(H, W) + background

    return draw(x, y), draw(np.asarray(xb, dtype=np.float64), np.asarray(yb, dtype=np.float64))


def affine_mapping(F, shift=(0.0, 0.0), centre=(0.0, 0.0)):
    """x_B = centre + F (x_A - centre) + shift, for :func:`particle_images`
    (F a 2 x 2 matrix acting on (x, y) = (column, row) coordinates)."""
    F = np.asarray(F, dtype=np.float64)

    def mapping(x, y):
        X, Y = x - centre[0], y - centre[1]
        return (centre[0] + F[0, 0] * X + F[0, 1] * Y + shift[0],
                centre[1] + F[1, 0] * X + F[1, 1] * Y + shift[1])

    return mapping
