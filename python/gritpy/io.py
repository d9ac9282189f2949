"""Readers (and a writer for synthetic data) of grit output.

Grain snapshots
    ``snap_NNNNN.h5`` files as written by the C code (layout in
    ``docs/analysis.md``).  :func:`read_snapshot` returns a :class:`Snapshot`
    with the grain arrays sorted by permanent id.
Grid fields
    the optional ``/fields`` group; :func:`read_fields` (h5py) or
    :func:`read_field_petsc` (PETSc HDF5 viewer + ``Vec.load``).
Series
    :func:`read_series` stacks all snapshots of an output directory in step
    order.
Images
    :func:`read_image` / :func:`read_image_sequence` load 8-bit grey PNG/TIFF
    pictures (camera frames or :mod:`gritpy.render` output) as ``uint8``.

Every malformed input raises :class:`GritFormatError` with a message naming
the file and the problem.
"""

from __future__ import annotations

import glob
import os
from dataclasses import dataclass, field
from typing import Dict, Iterable, List, Optional, Sequence

import numpy as np

__all__ = [
    "GritFormatError",
    "Snapshot",
    "Fields",
    "Series",
    "read_snapshot",
    "read_fields",
    "read_field_petsc",
    "read_series",
    "list_snapshots",
    "scan_snapshots",
    "read_image",
    "read_image_sequence",
    "write_snapshot",
    "write_image",
]

#: root attributes a grit snapshot must carry (name -> kind)
REQUIRED_ATTRS = {
    "time": "float",
    "step": "int",
    "n_grains": "int",
    "cell_width": "float",
    "cell_height": "float",
    "grain_diameter": "float",
}
#: root attributes that are read when present
OPTIONAL_ATTRS = {
    "grit_version": "str",
    "nranks": "int",
    "plate_gap": "float",
    "options": "str",
}
GRAIN_VECTORS = ("position", "velocity")
GRAIN_SCALARS = ("radius",)
GRAIN_INTEGERS = ("id", "layer", "tracer")


class GritFormatError(ValueError):
    """Input that is not (valid) grit output: missing file, not HDF5,
    missing groups/attributes/datasets, wrong shapes or types."""


# --------------------------------------------------------------------------
# data containers
# --------------------------------------------------------------------------
@dataclass
class Fields:
    """Node-centred grid fields of one snapshot (``/fields`` group).

    ``data[name]`` has shape (My, Mx) or (My, Mx, 2); row index = y node,
    column index = x node; node (j, i) sits at ``origin + (i*hx, j*hy)``.
    """

    data: Dict[str, np.ndarray]
    spacing: np.ndarray  # (hx, hy) [m]
    origin: np.ndarray  # (x0, y0) [m]

    @property
    def shape(self):
        """(My, Mx) of the grid."""
        first = next(iter(self.data.values()))
        return first.shape[:2]

    def node_coordinates(self):
        """1-D arrays x (Mx,), y (My,) of the node positions [m]."""
        my, mx = self.shape
        x = self.origin[0] + self.spacing[0] * np.arange(mx)
        y = self.origin[1] + self.spacing[1] * np.arange(my)
        return x, y


@dataclass
class Snapshot:
    """One grit grain snapshot; grain arrays sorted by permanent id."""

    path: str
    time: float
    step: int
    n_grains: int
    cell_width: float
    cell_height: float
    grain_diameter: float
    position: np.ndarray  # (N, 2) [m]
    velocity: np.ndarray  # (N, 2) [m/s]
    radius: np.ndarray  # (N,) [m]
    id: np.ndarray  # (N,) int64
    layer: np.ndarray  # (N,) int64
    tracer: np.ndarray  # (N,) int64 (0/1)
    plate_gap: Optional[float] = None
    nranks: Optional[int] = None
    grit_version: Optional[str] = None
    options: Optional[str] = None
    fields: Optional[Fields] = None

    @property
    def n(self) -> int:
        return int(self.position.shape[0])


@dataclass
class Series:
    """A time series of snapshots of one run (same grains in every frame)."""

    directory: str
    paths: List[str]
    times: np.ndarray  # (T,) [s]
    steps: np.ndarray  # (T,)
    position: np.ndarray  # (T, N, 2) [m]
    velocity: Optional[np.ndarray]  # (T, N, 2) [m/s] or None
    radius: np.ndarray  # (N,)
    id: np.ndarray  # (N,)
    layer: np.ndarray  # (N,)
    tracer: np.ndarray  # (N,)
    cell_width: float
    cell_height: float
    grain_diameter: float
    plate_gap: Optional[float] = None
    options: Optional[str] = None
    meta: dict = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return int(self.times.shape[0])

    @property
    def n_grains(self) -> int:
        return int(self.position.shape[1])


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------
def _h5py():
    try:
        import h5py  # noqa: WPS433 (import inside: clearer error if absent)
    except ImportError as exc:  # pragma: no cover - h5py is a dependency
        raise GritFormatError("h5py is required to read grit snapshots") from exc
    return h5py


def _open_h5(path: str):
    """Open an HDF5 file read-only, turning every failure into GritFormatError."""
    h5py = _h5py()
    if not os.path.exists(path):
        raise GritFormatError(f"{path}: no such file")
    if os.path.isdir(path):
        raise GritFormatError(f"{path}: is a directory, expected an HDF5 snapshot file")
    if not h5py.is_hdf5(path):
        raise GritFormatError(f"{path}: not an HDF5 file")
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        raise GritFormatError(f"{path}: cannot open HDF5 file ({exc})") from exc


def _attr(h5, path: str, name: str, kind: str):
    value = h5.attrs[name]
    try:
        if kind == "str":
            if isinstance(value, bytes):
                return value.decode("utf-8", "replace")
            if isinstance(value, np.ndarray):
                value = value.ravel()
                if value.size == 0:
                    return ""
                value = value[0]
                if isinstance(value, bytes):
                    return value.decode("utf-8", "replace")
            return str(value)
        arr = np.asarray(value).ravel()
        if arr.size != 1:
            raise GritFormatError(
                f"{path}: attribute '{name}' should be a scalar, has {arr.size} values"
            )
        if kind == "int":
            v = arr[0]
            if not np.issubdtype(arr.dtype, np.integer):
                if not np.isfinite(v) or float(v) != int(v):
                    raise GritFormatError(f"{path}: attribute '{name}' = {v} is not an integer")
            return int(v)
        v = float(arr[0])
        return v
    except (TypeError, ValueError) as exc:
        raise GritFormatError(f"{path}: attribute '{name}' has an unusable value ({exc})") from exc


def _as_column(arr: np.ndarray, n: int, what: str) -> np.ndarray:
    """Accept (n,) or (n, 1); return (n,)."""
    if arr.ndim == 2 and arr.shape[1] == 1:
        arr = arr[:, 0]
    if arr.ndim != 1 or arr.shape[0] != n:
        raise GritFormatError(f"{what}: shape {arr.shape}, expected ({n},) or ({n}, 1)")
    return arr


def _as_integer(arr: np.ndarray, what: str) -> np.ndarray:
    """Any integer dtype is accepted; floats only if all values are integral."""
    if np.issubdtype(arr.dtype, np.integer) or arr.dtype == np.bool_:
        return arr.astype(np.int64)
    if np.issubdtype(arr.dtype, np.floating):
        if arr.size and (not np.all(np.isfinite(arr)) or np.any(arr != np.round(arr))):
            raise GritFormatError(f"{what}: expected integers, found non-integral values")
        return arr.astype(np.int64)
    raise GritFormatError(f"{what}: expected an integer dataset, found dtype {arr.dtype}")


def _dataset(group, path: str, name: str) -> np.ndarray:
    if name not in group:
        raise GritFormatError(f"{path}: dataset /grains/{name} is missing")
    obj = group[name]
    if not hasattr(obj, "dtype"):
        raise GritFormatError(f"{path}: /grains/{name} is not a dataset")
    return np.asarray(obj[()])


# --------------------------------------------------------------------------
# snapshots
# --------------------------------------------------------------------------
def read_snapshot(path: str, fields: bool = False, velocity: bool = True) -> Snapshot:
    """Read one grit snapshot.

    Parameters
    ----------
    path : str
        ``snap_NNNNN.h5`` file.
    fields : bool
        also read the ``/fields`` group (``None`` when it is absent).
    velocity : bool
        read ``/grains/velocity`` (``False`` skips it to save memory; the
        attribute is then ``None``).
    """
    path = str(path)
    with _open_h5(path) as h5:
        missing = [a for a in REQUIRED_ATTRS if a not in h5.attrs]
        if missing:
            raise GritFormatError(
                f"{path}: not a grit snapshot (root attribute(s) {', '.join(missing)} missing)"
            )
        meta = {name: _attr(h5, path, name, kind) for name, kind in REQUIRED_ATTRS.items()}
        for name, kind in OPTIONAL_ATTRS.items():
            meta[name] = _attr(h5, path, name, kind) if name in h5.attrs else None
        if "grains" not in h5 or not hasattr(h5["grains"], "keys"):
            raise GritFormatError(f"{path}: not a grit snapshot (group /grains missing)")
        g = h5["grains"]
        pos = _dataset(g, path, "position")
        if pos.ndim != 2 or pos.shape[1] != 2:
            raise GritFormatError(f"{path}: /grains/position has shape {pos.shape}, expected (N, 2)")
        n = pos.shape[0]
        if n != meta["n_grains"]:
            raise GritFormatError(
                f"{path}: /grains/position has {n} rows but attribute n_grains = {meta['n_grains']}"
            )
        vel = None
        if velocity:
            vel = _dataset(g, path, "velocity")
            if vel.shape != (n, 2):
                raise GritFormatError(
                    f"{path}: /grains/velocity has shape {vel.shape}, expected ({n}, 2)"
                )
        if not (np.issubdtype(pos.dtype, np.floating) and (vel is None or np.issubdtype(vel.dtype, np.floating))):
            raise GritFormatError(f"{path}: /grains/position and velocity must be floating point")
        rad = _as_column(_dataset(g, path, "radius"), n, f"{path}: /grains/radius")
        if not np.issubdtype(rad.dtype, np.floating):
            raise GritFormatError(f"{path}: /grains/radius must be floating point")
        ints = {}
        for name in GRAIN_INTEGERS:
            what = f"{path}: /grains/{name}"
            ints[name] = _as_integer(_as_column(_dataset(g, path, name), n, what), what)
        flds = _read_fields_group(h5, path) if fields else None

    ids = ints["id"]
    order = np.argsort(ids, kind="stable")
    ids_sorted = ids[order]
    if n > 1 and np.any(ids_sorted[1:] == ids_sorted[:-1]):
        raise GritFormatError(f"{path}: /grains/id contains duplicate ids")
    if meta["cell_width"] <= 0 or meta["cell_height"] <= 0 or meta["grain_diameter"] <= 0:
        raise GritFormatError(f"{path}: cell_width, cell_height and grain_diameter must be positive")
    return Snapshot(
        path=path,
        time=meta["time"],
        step=meta["step"],
        n_grains=n,
        cell_width=meta["cell_width"],
        cell_height=meta["cell_height"],
        grain_diameter=meta["grain_diameter"],
        position=np.ascontiguousarray(pos[order], dtype=np.float64),
        velocity=None if vel is None else np.ascontiguousarray(vel[order], dtype=np.float64),
        radius=np.ascontiguousarray(rad[order], dtype=np.float64),
        id=ids_sorted,
        layer=ints["layer"][order],
        tracer=ints["tracer"][order],
        plate_gap=meta["plate_gap"],
        nranks=meta["nranks"],
        grit_version=meta["grit_version"],
        options=meta["options"],
        fields=flds,
    )


def _read_fields_group(h5, path: str) -> Optional[Fields]:
    if "fields" not in h5:
        return None
    grp = h5["fields"]
    if not hasattr(grp, "keys"):
        raise GritFormatError(f"{path}: /fields is not a group")
    data = {}
    shape2 = None
    # grit writes the list of its fields (one table in the C code) as /fields/field_names;
    # files without it (other writers) are read by their datasets
    names = list(grp.keys())
    if "field_names" in grp.attrs:
        listed = grp.attrs["field_names"]
        listed = listed.decode() if isinstance(listed, bytes) else str(listed)
        names = [n for n in listed.split(",") if n]
        missing = [n for n in names if n not in grp]
        if missing:
            raise GritFormatError(f"{path}: /fields lists {missing} in field_names but has no such dataset")
    for name in names:
        obj = grp[name]
        if not hasattr(obj, "dtype"):
            continue
        arr = np.asarray(obj[()], dtype=np.float64)
        if arr.ndim == 3 and arr.shape[2] == 1:
            arr = arr[:, :, 0]
        if not (arr.ndim == 2 or (arr.ndim == 3 and arr.shape[2] == 2)):
            raise GritFormatError(
                f"{path}: /fields/{name} has shape {arr.shape}, expected (My, Mx) or (My, Mx, 2)"
            )
        if shape2 is None:
            shape2 = arr.shape[:2]
        elif arr.shape[:2] != shape2:
            raise GritFormatError(
                f"{path}: /fields/{name} grid {arr.shape[:2]} differs from the other fields' {shape2}"
            )
        data[name] = arr
    if not data:
        return None

    def vec2(attr, default):
        if attr not in grp.attrs:
            return np.asarray(default, dtype=np.float64)
        v = np.asarray(grp.attrs[attr], dtype=np.float64).ravel()
        if v.size != 2:
            raise GritFormatError(f"{path}: /fields attribute '{attr}' must have 2 values, has {v.size}")
        return v

    spacing = vec2("spacing", [np.nan, np.nan])
    origin = vec2("origin", [0.0, 0.0])
    return Fields(data=data, spacing=spacing, origin=origin)


def read_fields(path: str) -> Optional[Fields]:
    """Read the ``/fields`` group of a snapshot with h5py (``None`` if absent)."""
    path = str(path)
    with _open_h5(path) as h5:
        return _read_fields_group(h5, path)


def _petsc_hdf5_group_calls():
    """PetscViewerHDF5PushGroup/PopGroup through ctypes.

    petsc4py 3.18 does not wrap them; they are needed to address a Vec that
    lives in a sub-group such as ``/fields``.
    """
    import ctypes
    import ctypes.util

    names = [ctypes.util.find_library(n) for n in ("petsc_real", "petsc")]
    for lib_name in [n for n in names if n]:
        try:
            lib = ctypes.CDLL(lib_name)
            push = lib.PetscViewerHDF5PushGroup
            pop = lib.PetscViewerHDF5PopGroup
        except (OSError, AttributeError):
            continue
        push.argtypes = [ctypes.c_void_p, ctypes.c_char_p]
        push.restype = ctypes.c_int
        pop.argtypes = [ctypes.c_void_p]
        pop.restype = ctypes.c_int
        return push, pop
    return None


def petsc_available() -> bool:
    """True when :func:`read_field_petsc` can work in this interpreter."""
    try:
        import petsc4py  # noqa: F401
        from petsc4py import PETSc  # noqa: F401
    except ImportError:
        return False
    return _petsc_hdf5_group_calls() is not None


def read_field_petsc(path: str, name: str, group: str = "/fields") -> np.ndarray:
    """Load one grid field with PETSc's HDF5 viewer and ``Vec.load``.

    The grid size and number of components are taken from the dataset (read
    with h5py), a sequential DMDA of that size is created on COMM_SELF and the
    vector is loaded into it, so PETSc does the reading exactly as the C code
    would.  Returns an array (My, Mx) or (My, Mx, dof).
    """
    path = str(path)
    with _open_h5(path) as h5:
        full = f"{group.rstrip('/')}/{name}"
        if full not in h5 or not hasattr(h5[full], "shape"):
            raise GritFormatError(f"{path}: dataset {full} is missing")
        shape = h5[full].shape
    if len(shape) == 2:
        my, mx, dof = shape[0], shape[1], 1
    elif len(shape) == 3:
        my, mx, dof = shape
    else:
        raise GritFormatError(f"{path}: {full} has shape {shape}, expected (My, Mx) or (My, Mx, dof)")
    try:
        from petsc4py import PETSc
    except ImportError as exc:
        raise GritFormatError("read_field_petsc needs petsc4py, which is not importable") from exc
    calls = _petsc_hdf5_group_calls()
    if calls is None:
        raise GritFormatError("read_field_petsc: PetscViewerHDF5PushGroup not found in libpetsc")
    push, pop = calls
    da = PETSc.DMDA().create(dim=2, sizes=(mx, my), dof=dof, stencil_width=0, comm=PETSc.COMM_SELF)
    vec = da.createGlobalVec()
    vec.setName(name)
    viewer = PETSc.Viewer().createHDF5(path, "r", comm=PETSc.COMM_SELF)
    try:
        if group not in ("", "/"):
            ierr = push(viewer.handle, group.encode())
            if ierr:
                raise GritFormatError(f"{path}: PETSc could not open group {group} (error {ierr})")
        try:
            vec.load(viewer)
        finally:
            if group not in ("", "/"):
                pop(viewer.handle)
        arr = vec.getArray().copy()
    finally:
        viewer.destroy()
        vec.destroy()
        da.destroy()
    return arr.reshape((my, mx)) if dof == 1 else arr.reshape((my, mx, dof))


# --------------------------------------------------------------------------
# series
# --------------------------------------------------------------------------
def list_snapshots(directory: str, pattern: str = "snap_*.h5") -> List[str]:
    """Snapshot files of an output directory, sorted by file name."""
    directory = str(directory)
    if not os.path.isdir(directory):
        raise GritFormatError(f"{directory}: not a directory")
    paths = sorted(glob.glob(os.path.join(directory, pattern)))
    if not paths:
        raise GritFormatError(f"{directory}: no {pattern} files")
    return paths


def scan_snapshots(directory: str, pattern: str = "snap_*.h5"):
    """(step, time, path) of every snapshot in a directory, sorted by step.

    Only the root attributes are read, so this is cheap for long runs.
    """
    out = []
    for p in list_snapshots(directory, pattern):
        with _open_h5(p) as h5:
            for a in ("time", "step"):
                if a not in h5.attrs:
                    raise GritFormatError(f"{p}: not a grit snapshot (root attribute {a} missing)")
            out.append((_attr(h5, p, "step", "int"), _attr(h5, p, "time", "float"), p))
    out.sort()
    return out


def read_series(
    directory: str,
    pattern: str = "snap_*.h5",
    every: int = 1,
    velocity: bool = True,
    tmax: Optional[float] = None,
    grains: Optional[np.ndarray] = None,
) -> Series:
    """Read all snapshots of a run, sorted by their ``step`` attribute.

    Parameters
    ----------
    directory : output directory of a grit run.
    every : keep every ``every``-th snapshot (after sorting by step).
    velocity : also stack the grain velocities.
    tmax : drop snapshots with time > tmax.
    grains : keep only these rows (indices into the id-sorted arrays), to
        follow a subset of a large run without holding every grain of every
        frame in memory.

    All snapshots must hold the same set of grain ids.
    """
    entries = scan_snapshots(directory, pattern)
    steps = [e[0] for e in entries]
    if len(set(steps)) != len(steps):
        raise GritFormatError(f"{directory}: two snapshots carry the same step")
    if tmax is not None:
        entries = [e for e in entries if e[1] <= tmax]
    entries = entries[:: max(1, int(every))]
    if not entries:
        raise GritFormatError(f"{directory}: no snapshot left after selection")
    snaps = []
    for _, _, p in entries:
        s = read_snapshot(p, velocity=velocity)
        if grains is not None:
            g = np.asarray(grains)
            if g.size and (g.max() >= s.n or g.min() < -s.n):
                raise GritFormatError(f"{p}: grain selection out of range (file has {s.n} grains)")
            for name in ("position", "radius", "id", "layer", "tracer"):
                setattr(s, name, getattr(s, name)[g])
            if s.velocity is not None:
                s.velocity = s.velocity[g]
        snaps.append(s)
    first = snaps[0]
    for s in snaps[1:]:
        if s.n != first.n or not np.array_equal(s.id, first.id):
            raise GritFormatError(
                f"{s.path}: grain ids differ from those of {first.path}; a series needs the same grains"
            )
    return Series(
        directory=str(directory),
        paths=[s.path for s in snaps],
        times=np.array([s.time for s in snaps], dtype=np.float64),
        steps=np.array([s.step for s in snaps], dtype=np.int64),
        position=np.stack([s.position for s in snaps]),
        velocity=np.stack([s.velocity for s in snaps]) if velocity else None,
        radius=first.radius,
        id=first.id,
        layer=first.layer,
        tracer=first.tracer,
        cell_width=first.cell_width,
        cell_height=first.cell_height,
        grain_diameter=first.grain_diameter,
        plate_gap=first.plate_gap,
        options=first.options,
        meta={"grit_version": first.grit_version, "nranks": first.nranks},
    )


# --------------------------------------------------------------------------
# images
# --------------------------------------------------------------------------
_GREY_CONVERTIBLE = {"1", "L", "P", "LA", "RGB", "RGBA"}


def read_image(path: str) -> np.ndarray:
    """Read an 8-bit picture (PNG, TIFF, ...) as a (rows, cols) uint8 array.

    Grey ('L') images are returned as they are; palette/RGB(A) images are
    converted to grey with PIL's ITU-R 601 luma.  16-bit or float images are
    rejected (the analysis expects 8-bit camera frames).
    """
    from PIL import Image, UnidentifiedImageError

    path = str(path)
    if not os.path.exists(path):
        raise GritFormatError(f"{path}: no such file")
    try:
        with Image.open(path) as im:
            mode = im.mode
            if mode not in _GREY_CONVERTIBLE:
                raise GritFormatError(
                    f"{path}: image mode '{mode}' is not 8-bit (expected 8-bit grey)"
                )
            arr = np.asarray(im.convert("L") if mode != "L" else im, dtype=np.uint8).copy()
    except UnidentifiedImageError as exc:
        raise GritFormatError(f"{path}: not an image file PIL can read") from exc
    except OSError as exc:
        raise GritFormatError(f"{path}: cannot read image ({exc})") from exc
    return arr


def read_image_sequence(paths: Iterable[str] | str, pattern: str = "*.png") -> np.ndarray:
    """Stack images into a (frames, rows, cols) uint8 array.

    ``paths`` is a list of files, or a directory whose files matching
    ``pattern`` are taken in name order.
    """
    if isinstance(paths, (str, os.PathLike)):
        paths = list_snapshots(paths, pattern)
    frames = [read_image(p) for p in paths]
    if not frames:
        raise GritFormatError("empty image sequence")
    shape = frames[0].shape
    for p, f in zip(paths, frames):
        if f.shape != shape:
            raise GritFormatError(f"{p}: image shape {f.shape} differs from {shape}")
    return np.stack(frames)


def write_image(path: str, image: np.ndarray) -> None:
    """Write a uint8 grey (rows, cols) or RGB (rows, cols, 3) array."""
    from PIL import Image

    img = np.asarray(image)
    if img.dtype != np.uint8:
        raise ValueError("write_image expects uint8 data")
    Image.fromarray(img).save(str(path))


# --------------------------------------------------------------------------
# writer (synthetic data, tests, fixtures) -- the layout the C code writes
# --------------------------------------------------------------------------
def write_snapshot(
    path: str,
    position: np.ndarray,
    velocity: np.ndarray,
    radius: np.ndarray,
    *,
    time: float,
    step: int,
    cell_width: float,
    cell_height: float,
    grain_diameter: float,
    plate_gap: float = 1e-3,
    ids: Optional[np.ndarray] = None,
    layer: Optional[np.ndarray] = None,
    tracer: Optional[np.ndarray] = None,
    nranks: int = 1,
    options: str = "",
    grit_version: str = "gritpy-synthetic",
    fields: Optional[Dict[str, np.ndarray]] = None,
    spacing: Sequence[float] = (np.nan, np.nan),
    origin: Sequence[float] = (0.0, 0.0),
    int_dtype=np.int64,
    column_scalars: bool = False,
) -> None:
    """Write a snapshot in the grit layout (used for synthetic data and tests).

    ``int_dtype`` and ``column_scalars`` let tests produce the variants the C
    side may emit (int32 integers, (N, 1) scalar datasets).
    """
    import h5py

    position = np.asarray(position, dtype=np.float64)
    n = position.shape[0]
    ids = np.arange(n) if ids is None else np.asarray(ids)
    layer = np.zeros(n, dtype=np.int64) if layer is None else np.asarray(layer)
    tracer = np.zeros(n, dtype=np.int64) if tracer is None else np.asarray(tracer)

    def col(a):
        a = np.asarray(a)
        return a.reshape(n, 1) if column_scalars else a.reshape(n)

    with h5py.File(str(path), "w") as h5:
        h5.attrs["grit_version"] = grit_version
        h5.attrs["time"] = np.float64(time)
        h5.attrs["step"] = np.int64(step)
        h5.attrs["nranks"] = np.int64(nranks)
        h5.attrs["n_grains"] = np.int64(n)
        h5.attrs["cell_width"] = np.float64(cell_width)
        h5.attrs["cell_height"] = np.float64(cell_height)
        h5.attrs["plate_gap"] = np.float64(plate_gap)
        h5.attrs["grain_diameter"] = np.float64(grain_diameter)
        h5.attrs["options"] = options
        g = h5.create_group("grains")
        g.create_dataset("position", data=position)
        g.create_dataset("velocity", data=np.asarray(velocity, dtype=np.float64))
        g.create_dataset("radius", data=col(np.asarray(radius, dtype=np.float64)))
        g.create_dataset("id", data=col(ids.astype(int_dtype)))
        g.create_dataset("layer", data=col(layer.astype(int_dtype)))
        g.create_dataset("tracer", data=col(tracer.astype(int_dtype)))
        if fields:
            f = h5.create_group("fields")
            for name, arr in fields.items():
                f.create_dataset(name, data=np.asarray(arr, dtype=np.float64))
            f.attrs["spacing"] = np.asarray(spacing, dtype=np.float64)
            f.attrs["origin"] = np.asarray(origin, dtype=np.float64)
