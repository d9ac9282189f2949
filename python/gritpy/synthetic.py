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

__all__ = ["packing", "cellular_displacement", "write_pair", "write_run", "Texture",
           "LAW_EXPONENTS", "gaussian_displacements", "rice_mean", "expected_pair_separation",
           "random_walk_drift", "expected_excess_path", "dimers", "layered_packing", "CUSP_STD",
           "velocity_stripes", "particle_images", "affine_mapping"]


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
# trajectories with known pair-separation exponents (thesis fig. 6.5)
# --------------------------------------------------------------------------
#: exponent b of |Delta r| ~ t^b of each law of :func:`gaussian_displacements`
LAW_EXPONENTS = {"ballistic": 1.0, "diffusive": 0.5, "richardson": 1.5}


def gaussian_displacements(n: int, times, law: str, sigma: float, seed: int = 0) -> np.ndarray:
    """Independent 2-D displacements u_i(t) of n grains, (T, n, 2).

    Every component of u_i(t) is Gaussian with mean 0 and standard deviation
    sigma * t^b, b = LAW_EXPONENTS[law]:

    * 'ballistic': u_i = v_i t with a constant velocity v_i ~ N(0, sigma^2)
      per component (a pair's relative velocity is constant);
    * 'diffusive': Brownian motion of diffusivity sigma^2 / 2;
    * 'richardson': a Brownian motion run on the clock t^3, i.e. increments
      of variance sigma^2 (t_k^3 - t_(k-1)^3): the relative diffusivity grows
      as t^2, which is Richardson's K ~ r^(4/3) along r ~ t^(3/2).

    A pair's relative displacement u_i - u_j then has per-component standard
    deviation s(t) = sqrt(2) sigma t^b, so every reading of Delta d has a
    closed form (:func:`expected_pair_separation`).  ``times`` must be
    increasing and >= 0.
    """
    t = np.asarray(times, dtype=np.float64)
    if np.any(np.diff(t) <= 0) or t[0] < 0:
        raise ValueError("times must be increasing and >= 0")
    rng = np.random.default_rng(seed)
    if law == "ballistic":
        v = rng.normal(0.0, sigma, (n, 2))
        return t[:, None, None] * v[None]
    if law not in LAW_EXPONENTS:
        raise ValueError(f"law must be one of {', '.join(LAW_EXPONENTS)}")
    clock = t ** (2.0 * LAW_EXPONENTS[law])
    dc = np.diff(np.concatenate([[0.0], clock]))
    steps = rng.normal(0.0, 1.0, (t.size, n, 2)) * (sigma * np.sqrt(dc))[:, None, None]
    return np.cumsum(steps, axis=0)


def dimers(n_pairs: int, diameter: float = 140e-6, r0_range=(1.0, 1.9), spacing: float = 5.0,
           width: float = 0.01, bottom: float = 0.005, seed: int = 0) -> np.ndarray:
    """Isolated pairs of grains: pair centres on a square lattice of
    ``spacing`` diameters (rows of as many as fit in ``width``, from
    ``bottom`` up), the two grains of a pair at a distance drawn uniformly
    in ``r0_range`` diameters along a random direction.  With spacing -
    r0_max > 2 every grain has exactly one neighbour closer than 2
    diameters, so the pairs of :func:`gritpy.mixing.pair_separation` share
    no grain and are independent under independent grain motions.
    Returns positions (2 n_pairs, 2); grains 2k and 2k+1 form pair k."""
    if spacing - r0_range[1] <= 2.0:
        raise ValueError("dimers: spacing - r0_max must exceed 2 diameters")
    rng = np.random.default_rng(seed)
    a = spacing * diameter
    per_row = max(1, int(width // a))
    k = np.arange(n_pairs)
    centre = np.column_stack([(k % per_row + 0.5) * a, bottom + (k // per_row + 0.5) * a])
    r0 = rng.uniform(r0_range[0], r0_range[1], n_pairs) * diameter
    th = rng.uniform(0.0, 2.0 * np.pi, n_pairs)
    half = 0.5 * r0[:, None] * np.column_stack([np.cos(th), np.sin(th)])
    out = np.empty((2 * n_pairs, 2))
    out[0::2] = centre - half
    out[1::2] = centre + half
    return out


def rice_mean(nu, s):
    """E|nu e + s xi| for a fixed vector of length ``nu``, xi a standard 2-D
    normal vector: the mean of the Rice distribution,

        s sqrt(pi/2) L_{1/2}(-q),  q = nu^2 / (2 s^2),
        L_{1/2}(-q) = exp(-q/2) [(1 + q) I_0(q/2) + q I_1(q/2)].

    Broadcasts over nu and s; s = 0 gives nu."""
    from scipy.special import i0e, i1e

    nu = np.asarray(nu, dtype=np.float64)
    s = np.asarray(s, dtype=np.float64)
    nu, s = np.broadcast_arrays(nu, s)
    out = np.array(nu, dtype=np.float64, copy=True)
    ok = s > 0
    q = nu[ok] ** 2 / (2.0 * s[ok] ** 2)
    # exp(-q/2) I_k(q/2) = i_ke(q/2)
    out[ok] = s[ok] * np.sqrt(np.pi / 2.0) * ((1.0 + q) * i0e(q / 2.0) + q * i1e(q / 2.0))
    return out


def expected_pair_separation(r0, s, kind: str):
    """The expectation of Delta d for pairs of initial distances ``r0`` (P,)
    whose relative displacement is isotropic Gaussian with per-component
    standard deviation ``s`` (T,) (as from :func:`gaussian_displacements`,
    s = sqrt(2) sigma t^b):

    * 'vector': E|u| = s sqrt(pi/2), exactly proportional to t^b;
    * 'mean': <rice_mean(r0, s)>_pairs, which starts at <r0> and tends to
      s sqrt(pi/2) (1 + <r0^2>/(4 s^2) + ...), so its log-log slope is
      b (1 - r0^2 / (2 s^2) + ...) at late times and ~0 early;
    * 'mean-change': 'mean' - <r0>, which grows as <1/r0> s^2 / 2 ~ t^(2b)
      early and tends to the 'vector' law late.
    """
    r0 = np.asarray(r0, dtype=np.float64)
    s = np.asarray(s, dtype=np.float64)
    if kind == "vector":
        return s * np.sqrt(np.pi / 2.0)
    mean = rice_mean(r0[None, :], s[:, None]).mean(axis=1)
    if kind in ("mean", "absolute"):
        return mean
    if kind in ("mean-change", "distance"):
        return mean - r0.mean()
    raise ValueError(f"unknown kind {kind!r}")


# --------------------------------------------------------------------------
# random walk plus drift: excess path length against the frame interval
# --------------------------------------------------------------------------
def random_walk_drift(n: int, n_steps: int, dt: float, drift: float, diffusivity: float,
                      seed: int = 0, origin=None):
    """Grains falling at ``drift`` [m/s] (downwards) with a Brownian motion of
    ``diffusivity`` D [m^2/s] on top, sampled every ``dt``.

    Returns (times (n_steps + 1,), positions (T, n, 2)).  Sampled every
    tau = k dt, each step is (0, -drift tau) plus a 2-D normal vector of
    per-component variance 2 D tau, whatever k: the expected excess path
    length is known for every interval (:func:`expected_excess_path`)."""
    rng = np.random.default_rng(seed)
    t = dt * np.arange(n_steps + 1)
    steps = rng.normal(0.0, np.sqrt(2.0 * diffusivity * dt), (n_steps, n, 2))
    steps[..., 1] -= drift * dt
    p0 = np.zeros((n, 2)) if origin is None else np.broadcast_to(np.asarray(origin, dtype=np.float64), (n, 2))
    pos = np.concatenate([p0[None], p0[None] + np.cumsum(steps, axis=0)])
    return t, pos


def expected_excess_path(t, interval: float, drift: float, diffusivity: float, n: Optional[int] = None):
    """Expected eq. 6.2 excess path at times t (multiples of ``interval``)
    for :func:`random_walk_drift` sampled every ``interval`` = tau:

        r(t) = (t / tau) E|step| - E|r_c(t) - r_c(0)|,
        E|step| = rice_mean(drift tau, sqrt(2 D tau)),
        E|r_c(t) - r_c(0)| = rice_mean(drift t, sqrt(2 D t / n))   (n grains; drift t if n is None).

    Fine sampling (drift tau << sqrt(D tau)): E|step| / tau -> sqrt(pi D / tau),
    the excess grows as tau^(-1/2) (a Brownian path has no length);
    coarse sampling: E|step| ~ drift tau + D / drift, r ~ t D / (drift tau)."""
    t = np.asarray(t, dtype=np.float64)
    step = rice_mean(drift * interval, np.sqrt(2.0 * diffusivity * interval))
    com = drift * t if n is None else rice_mean(drift * t, np.sqrt(2.0 * diffusivity * t / n))
    return t / interval * step - com


#: standard deviation of the cusp profile of :func:`layered_packing` per unit amplitude
CUSP_STD = float(np.sqrt(0.5 - 4.0 / np.pi ** 2))


# --------------------------------------------------------------------------
# settled patterns (thesis fig. 5.2) and velocity fields with fingers (fig. 6.1)
# --------------------------------------------------------------------------
def layered_packing(pattern: str, n_layers: int = 8, cell_width: float = 0.0125, cell_height: float = 0.02,
                    diameter: float = 140e-6, amplitude: float = 0.0, wavelength: Optional[float] = None,
                    seed: int = 0, **packing_kw):
    """A packing with layer tags in one of three patterns:

    * 'flat': horizontal layers of equal thickness;
    * 'cusped': the layer boundaries displaced by the cusp profile
      h(x) = amplitude (|sin(pi x / wavelength)| - 2/pi) (cusps pointing
      down at x = 0, wavelength, ...; default wavelength cell_width / 2):
      zero mean over whole periods, standard deviation
      amplitude sqrt(1/2 - 4/pi^2) = 0.3078 amplitude (CUSP_STD);
    * 'mixed': the same number of grains per layer, tags shuffled.

    Returns (position, radius, layer, tracer, info) with info the layer
    thickness and the boundary heights of the flat pattern."""
    pos, rad, _, tracer = packing(cell_width, cell_height, diameter, bottom=0.0, seed=seed, **packing_kw)
    y0, y1 = pos[:, 1].min(), pos[:, 1].max()
    thick = (y1 - y0) / n_layers
    if pattern not in ("flat", "cusped", "mixed"):
        raise ValueError("pattern must be flat, cusped or mixed")
    lam = 0.5 * cell_width if wavelength is None else wavelength
    h = np.zeros(pos.shape[0])
    if pattern == "cusped":
        h = amplitude * (np.abs(np.sin(np.pi * pos[:, 0] / lam)) - 2.0 / np.pi)
    layer = np.clip(np.floor((pos[:, 1] - h - y0) / thick), 0, n_layers - 1).astype(np.int64)
    if pattern == "mixed":
        layer = np.clip(np.floor((pos[:, 1] - y0) / thick), 0, n_layers - 1).astype(np.int64)
        layer = np.random.default_rng(seed + 1).permutation(layer)
    info = dict(thickness=thick, bottom=y0, top=y1, boundaries=y0 + thick * np.arange(1, n_layers),
                wavelength=lam, amplitude=amplitude if pattern == "cusped" else 0.0)
    return pos, rad, layer, tracer, info


def velocity_stripes(nx: int, ny: int, wavelength: float, h: float, amplitude: float = 1.0,
                     noise: float = 0.0, phase: float = 0.0, seed: int = 0):
    """A grid velocity field of falling fingers between rising bubbles:
    u_y(x, y) = amplitude cos(2 pi x / wavelength + phase) + noise,
    u_x = noise, on an (ny, nx) grid of spacing h.  C_y of eq. 6.1 then
    shows vertical lines of spacing ``wavelength``.  Returns (ux, uy)."""
    rng = np.random.default_rng(seed)
    x = (np.arange(nx) + 0.5) * h
    uy = amplitude * np.cos(2.0 * np.pi * x / wavelength + phase)[None, :] * np.ones((ny, 1))
    uy = uy + noise * rng.normal(size=(ny, nx))
    ux = noise * rng.normal(size=(ny, nx))
    return ux, uy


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
