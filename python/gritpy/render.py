"""Camera-like pictures of grit snapshots.

The picture frames the whole cell: image row 0 is the top of the cell
(y = H), column 0 its left wall (x = 0).  Pixel (row r, column c) covers
x in [c sx, (c+1) sx), y in (H - (r+1) sy, H - r sy] with sx = W / width,
sy = H / height (``aspect='stretch'``, the default: the 512 x 1024 camera
frame is mapped onto the 5 x 8 cm cell, so pixels are not square) or
sx = sy = max(W/width, H/height) with the cell centred in the frame
(``aspect='square'``).

Grains are rasterised as disks of their own radius (ellipses in pixel units
when sx != sy): a pixel belongs to a grain when its centre is inside the
disk.  With ``supersample = s`` the picture is drawn s x s times finer and
block-averaged, which anti-aliases the edges.  Everything is vectorised
over grains; the only Python loop runs over the (2k+1)^2 pixel offsets of a
disk's bounding box (k ~ 2 at the default resolution).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from .io import GritFormatError, Snapshot, read_snapshot, scan_snapshots, write_image

__all__ = [
    "Camera",
    "rasterise_labels",
    "render_grey",
    "render_layers",
    "render_snapshot",
    "panel",
    "animate",
    "PALETTE",
]

#: layer colours (RGB, 0-255), cycled by layer tag
PALETTE = np.array(
    [
        (31, 119, 180),
        (255, 127, 14),
        (44, 160, 44),
        (214, 39, 40),
        (148, 103, 189),
        (140, 86, 75),
        (227, 119, 194),
        (127, 127, 127),
        (188, 189, 34),
        (23, 190, 207),
    ],
    dtype=np.uint8,
)

# default grey levels (8-bit): bright background, dark grains, mid-grey tracers
BACKGROUND = 230
GRAIN = 40
TRACER = 150


@dataclass
class Camera:
    """Mapping between cell coordinates [m] and image pixels."""

    width: int
    height: int
    cell_width: float
    cell_height: float
    aspect: str = "stretch"

    def __post_init__(self):
        if self.width < 1 or self.height < 1:
            raise ValueError("image width and height must be positive")
        if self.aspect == "stretch":
            self.sx = self.cell_width / self.width
            self.sy = self.cell_height / self.height
            self.ox = 0.0
            self.oy = 0.0
        elif self.aspect == "square":
            s = max(self.cell_width / self.width, self.cell_height / self.height)
            self.sx = self.sy = s
            # pixel offsets of the cell's top-left corner (cell centred)
            self.ox = 0.5 * (self.width - self.cell_width / s)
            self.oy = 0.5 * (self.height - self.cell_height / s)
        else:
            raise ValueError("aspect must be 'stretch' or 'square'")

    @classmethod
    def for_snapshot(cls, snap: Snapshot, width=512, height=1024, aspect="stretch"):
        return cls(width, height, snap.cell_width, snap.cell_height, aspect)

    def to_pixel(self, x, y):
        """Continuous pixel coordinates (col, row); pixel centres at k + 0.5."""
        col = self.ox + np.asarray(x) / self.sx
        row = self.oy + (self.cell_height - np.asarray(y)) / self.sy
        return col, row

    def to_cell(self, col, row):
        """Inverse of :meth:`to_pixel`."""
        x = (np.asarray(col) - self.ox) * self.sx
        y = self.cell_height - (np.asarray(row) - self.oy) * self.sy
        return x, y

    def displacement_to_pixels(self, d):
        """Physical displacement (dx, dy) [m] -> pixel displacement
        (dcol, -drow), i.e. (right, up) in pixels."""
        d = np.asarray(d, dtype=np.float64)
        return np.stack([d[..., 0] / self.sx, d[..., 1] / self.sy], axis=-1)

    def pixels_to_displacement(self, dcol, dup):
        """Pixel displacement (right, up) -> physical (dx, dy) [m]."""
        return np.asarray(dcol) * self.sx, np.asarray(dup) * self.sy


def rasterise_labels(cam: Camera, position, radius, supersample: int = 1, order=None):
    """Label picture of the grains: index of the grain covering each pixel.

    Returns an int32 array (height*s, width*s), -1 where no grain is.
    Pixels covered by two (overlapping) grains get the one drawn last;
    ``order`` (an index array) sets the drawing order, default: by index.
    """
    s = int(supersample)
    if s < 1:
        raise ValueError("supersample must be >= 1")
    position = np.asarray(position, dtype=np.float64)
    radius = np.asarray(radius, dtype=np.float64)
    ny, nx = cam.height * s, cam.width * s
    labels = np.full((ny, nx), -1, dtype=np.int32)
    if position.shape[0] == 0:
        return labels
    idx = np.arange(position.shape[0], dtype=np.int32) if order is None else np.asarray(order, dtype=np.int32)
    col, row = cam.to_pixel(position[idx, 0], position[idx, 1])
    col = col * s
    row = row * s
    rx = radius[idx] / cam.sx * s
    ry = radius[idx] / cam.sy * s
    c0 = np.floor(col).astype(np.int64)
    r0 = np.floor(row).astype(np.int64)
    fx = col - c0 - 0.5  # grain centre relative to the centre of its pixel
    fy = row - r0 - 0.5
    inv_rx2 = 1.0 / (rx * rx)
    inv_ry2 = 1.0 / (ry * ry)
    kx = int(np.ceil(rx.max())) + 1
    ky = int(np.ceil(ry.max())) + 1
    for dr in range(-ky, ky + 1):
        ey = (dr - fy) ** 2 * inv_ry2
        rr = r0 + dr
        okr = (rr >= 0) & (rr < ny) & (ey <= 1.0)
        if not okr.any():
            continue
        for dc in range(-kx, kx + 1):
            inside = okr & ((dc - fx) ** 2 * inv_rx2 + ey <= 1.0)
            cc = c0 + dc
            inside &= (cc >= 0) & (cc < nx)
            if inside.any():
                labels[rr[inside], cc[inside]] = idx[inside]
    return labels


def _downsample(img: np.ndarray, s: int) -> np.ndarray:
    """Block-average an (ny*s, nx*s[, ch]) float picture by s in each direction."""
    if s == 1:
        return img
    ny, nx = img.shape[0] // s, img.shape[1] // s
    shp = (ny, s, nx, s) + img.shape[2:]
    return img.reshape(shp).mean(axis=(1, 3))


def _to_uint8(img: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def _draw_order(tracer: Optional[np.ndarray], n: int):
    """Tracers drawn last, so that they stay visible where disks overlap."""
    if tracer is None:
        return None
    tracer = np.asarray(tracer)
    return np.concatenate([np.flatnonzero(tracer == 0), np.flatnonzero(tracer != 0)]).astype(np.int32)


def render_grey(
    cam: Camera,
    position,
    radius,
    tracer=None,
    supersample: int = 1,
    grain: float = GRAIN,
    tracer_grey: float = TRACER,
    background: float = BACKGROUND,
    invert: bool = False,
) -> np.ndarray:
    """8-bit grey picture: dark grains on a bright background.

    With ``tracer`` given (array of 0/1), tracer grains get ``tracer_grey``.
    ``invert`` gives bright grains on a dark background (255 - value).
    """
    n = np.asarray(position).shape[0]
    labels = rasterise_labels(cam, position, radius, supersample, _draw_order(tracer, n))
    lut = np.full(n + 1, float(grain))
    if tracer is not None:
        lut[:-1][np.asarray(tracer) != 0] = float(tracer_grey)
    lut[-1] = float(background)  # label -1 indexes the last entry
    img = _downsample(lut[labels], int(supersample))
    if invert:
        img = 255.0 - img
    return _to_uint8(img)


def render_layers(
    cam: Camera,
    position,
    radius,
    layer,
    supersample: int = 1,
    palette: np.ndarray = PALETTE,
    background=(255, 255, 255),
    layers_per_colour: int = 1,
) -> np.ndarray:
    """RGB picture (rows, cols, 3) with grains coloured by ``layer`` tag,
    cycling through ``palette`` (``layers_per_colour`` consecutive tags share
    a colour)."""
    n = np.asarray(position).shape[0]
    labels = rasterise_labels(cam, position, radius, supersample)
    pal = np.asarray(palette, dtype=np.float64)
    key = (np.asarray(layer, dtype=np.int64) // max(1, int(layers_per_colour))) % len(pal)
    lut = np.empty((n + 1, 3))
    lut[:-1] = pal[key]
    lut[-1] = np.asarray(background, dtype=np.float64)
    img = _downsample(lut[labels], int(supersample))
    return _to_uint8(img)


def render_snapshot(
    snap: Snapshot,
    width: int = 512,
    height: int = 1024,
    mode: str = "grey",
    supersample: int = 1,
    invert: bool = False,
    aspect: str = "stretch",
) -> np.ndarray:
    """Render a snapshot.  ``mode``: 'grey' (all grains dark), 'tracers'
    (tracer grains in a lighter grey, texture for CIV) or 'layers' (RGB)."""
    cam = Camera.for_snapshot(snap, width, height, aspect)
    if mode == "grey":
        return render_grey(cam, snap.position, snap.radius, None, supersample, invert=invert)
    if mode == "tracers":
        return render_grey(cam, snap.position, snap.radius, snap.tracer, supersample, invert=invert)
    if mode == "layers":
        return render_layers(cam, snap.position, snap.radius, snap.layer, supersample)
    raise ValueError(f"unknown render mode '{mode}' (grey, tracers, layers)")


def _pick(entries, n):
    """n entries evenly spaced in the list (first and last included)."""
    if n < 1:
        raise ValueError("need at least one snapshot")
    k = np.unique(np.rint(np.linspace(0, len(entries) - 1, min(n, len(entries)))).astype(int))
    return [entries[i] for i in k]


def panel(
    directory: str,
    out: str,
    n: int = 6,
    mode: str = "layers",
    width: int = 256,
    height: int = 512,
    supersample: int = 2,
    times: Optional[Sequence[float]] = None,
    dpi: int = 150,
):
    """Time sequence of snapshots side by side (cf. thesis figs 5.1, 5.2).

    ``n`` snapshots evenly spaced over the run (or the ones nearest to the
    given ``times``), axes in cm.  Returns the list of snapshot paths used.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    entries = scan_snapshots(directory)
    if times is not None:
        tt = np.array([e[1] for e in entries])
        chosen = [entries[int(np.argmin(np.abs(tt - t)))] for t in times]
    else:
        chosen = _pick(entries, n)
    k = len(chosen)
    first = read_snapshot(chosen[0][2], velocity=False)
    wcm, hcm = first.cell_width * 100, first.cell_height * 100
    fig, axes = plt.subplots(1, k, figsize=(1.6 * k * wcm / hcm * 2 + 0.6, 4.2), squeeze=False, sharey=True)
    for ax, (_, t, p) in zip(axes[0], chosen):
        snap = read_snapshot(p, velocity=False)
        img = render_snapshot(snap, width, height, mode, supersample)
        ax.imshow(img, cmap="gray", vmin=0, vmax=255, extent=(0, wcm, 0, hcm), origin="upper",
                  interpolation="nearest", aspect="equal")
        ax.set_title(f"t = {t:.3f} s", fontsize=8)
        ax.set_xlabel("x [cm]", fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0][0].set_ylabel("y [cm]", fontsize=8)
    fig.tight_layout()
    fig.savefig(str(out), dpi=dpi)
    plt.close(fig)
    return [p for _, _, p in chosen]


def animate(
    directory: str,
    out: str,
    mode: str = "layers",
    width: int = 128,
    height: int = 256,
    supersample: int = 2,
    fps: int = 10,
    every: int = 1,
):
    """GIF of a run (matplotlib animation written with PillowWriter).

    Returns the number of frames written.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib import animation

    if not hasattr(animation, "PillowWriter"):
        raise GritFormatError("matplotlib has no PillowWriter: cannot write a GIF")
    entries = scan_snapshots(directory)[:: max(1, int(every))]
    first = read_snapshot(entries[0][2], velocity=False)
    wcm, hcm = first.cell_width * 100, first.cell_height * 100
    fig, ax = plt.subplots(figsize=(3, 3 * hcm / wcm * 0.9))
    img = ax.imshow(render_snapshot(first, width, height, mode, supersample), cmap="gray", vmin=0,
                    vmax=255, extent=(0, wcm, 0, hcm), origin="upper", interpolation="nearest")
    title = ax.set_title(f"t = {entries[0][1]:.3f} s", fontsize=8)
    ax.set_xlabel("x [cm]")
    ax.set_ylabel("y [cm]")

    def update(k):
        step, t, p = entries[k]
        img.set_data(render_snapshot(read_snapshot(p, velocity=False), width, height, mode, supersample))
        title.set_text(f"t = {t:.3f} s")
        return img, title

    anim = animation.FuncAnimation(fig, update, frames=len(entries), blit=False)
    anim.save(str(out), writer=animation.PillowWriter(fps=fps))
    plt.close(fig)
    return len(entries)


def save_render(snap_path: str, out: str, **kw) -> np.ndarray:
    """Render a snapshot file and write the picture (PNG/TIFF by extension)."""
    snap = read_snapshot(snap_path, velocity=False)
    img = render_snapshot(snap, **kw)
    write_image(out, img)
    return img
