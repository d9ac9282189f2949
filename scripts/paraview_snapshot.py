"""Picture of one time step of a grit run's snapshots.xmf, rendered with ParaView (headless).

The grains are coloured by a grain array (default 'layer') and drawn as disks of their
radius; the fluid fields are coloured by a field array (default 'solid_fraction') and
drawn behind them. Both blocks are found by name ('grains', 'fields'), so this works with
the XDMF that grit writes today, where ParaView's XDMF reader names the blocks of step k
'grains[k]' and 'fields[k]', and with a layout whose names are the same at every step.

  xvfb-run -a -s '-screen 0 1280x1024x24 -noreset' pvbatch scripts/paraview_snapshot.py \
      out/small/snapshots.xmf out/small/paraview.png
  ... pvbatch scripts/paraview_snapshot.py RUN/snapshots.xmf p.png --grain-array velocity --field-array pressure

(-noreset: pvbatch connects to the X server twice, and a server that resets when the
first connection closes can refuse the second: "bad X server connection", SIGABRT. Plain
'xvfb-run -a pvbatch' aborted so in 4 of 20 runs on the loaded 2-core machine, 0 of 20
with -noreset.)

Options: --grain-array NAME, --field-array NAME, --time T (default: last step),
--size W H, --grain-cmap/--field-cmap PRESET, --hide grains|fields. Run with --help.
Errors (no grains block, unknown array) print 'paraview_snapshot.py: error: ...' and exit 2.
(Debian packages paraview, python3-paraview, xvfb: scripts/setup.sh --paraview)"""
import argparse
import os
import re
import sys

PROG = "paraview_snapshot.py"


def parse_args(argv):
    ap = argparse.ArgumentParser(prog=PROG, description=__doc__.split("\n\n")[0])
    ap.add_argument("xmf", help="snapshots.xmf of a grit run")
    ap.add_argument("png", help="picture to write")
    ap.add_argument("--grain-array", default="layer",
                    help="grain array to colour by: layer, tracer, id, radius, velocity (default layer)")
    ap.add_argument("--field-array", default="solid_fraction",
                    help="field array to colour by: solid_fraction, solid_fraction_2d, pressure, "
                         "permeability_over_mu, grain_velocity_x, grain_velocity_y (default solid_fraction)")
    ap.add_argument("--time", type=float, default=None, help="time [s] to show (default: the last step)")
    ap.add_argument("--size", type=int, nargs=2, default=(600, 900), metavar=("W", "H"),
                    help="picture size in pixels (default 600 900)")
    ap.add_argument("--grain-cmap", default="Rainbow Uniform", help="colour map preset of the grains")
    ap.add_argument("--field-cmap", default="Grayscale", help="colour map preset of the fields")
    ap.add_argument("--hide", choices=("grains", "fields"), action="append", default=[],
                    help="do not draw this block (repeatable)")
    return ap.parse_args(argv)


class SnapshotError(Exception):
    pass


def base_name(label):
    """'grains[16]' -> 'grains': the XDMF readers append [k] to the k-th repeat of a grid name."""
    return re.sub(r"\[\d+\]$", "", label)


def find_blocks(reader):
    """{base name: (label, selector path)} of the reader's blocks at the current time."""
    hier = reader.GetDataInformation().DataInformation.GetHierarchy()
    found = {}
    if hier is None:
        return found
    todo = list(hier.GetChildNodes(0, False))
    while todo:
        node = todo.pop(0)
        label = hier.GetAttributeOrDefault(node, "label", hier.GetNodeName(node))
        found.setdefault(base_name(label), (label, hier.GetNodePath(node)))
        todo.extend(hier.GetChildNodes(node, False))
    return found


def point_arrays(source):
    pd = source.PointData
    return {pd.GetArray(i).GetName(): pd.GetArray(i) for i in range(pd.GetNumberOfArrays())}


def colour(ps, disp, source, array, preset, what):
    arrays = point_arrays(source)
    if array not in arrays:
        raise SnapshotError(f"no {what} array '{array}'; {what} arrays: {', '.join(sorted(arrays))}")
    info = arrays[array]
    if info.GetNumberOfComponents() > 1:
        ps.ColorBy(disp, ("POINTS", array, "Magnitude"))
    else:
        ps.ColorBy(disp, ("POINTS", array))
    lut = ps.GetColorTransferFunction(array)
    lut.ApplyPreset(preset, True)
    disp.RescaleTransferFunctionToDataRange(True, False)
    disp.SetScalarBarVisibility(ps.GetActiveView(), False)
    lo, hi = lut.RGBPoints[0], lut.RGBPoints[-4]
    return lo, hi


def main(argv=None):
    a = parse_args(sys.argv[1:] if argv is None else argv)
    import paraview.simple as ps

    reader = ps.XDMFReader(FileNames=[a.xmf])
    times = list(reader.TimestepValues)
    if not times and reader.GetDataInformation().GetNumberOfPoints() == 0:
        raise SnapshotError(f"{a.xmf}: no data (not a grit snapshots.xmf?)")
    t = a.time if a.time is not None else (times[-1] if times else 0.0)
    scene = ps.GetAnimationScene()
    scene.UpdateAnimationUsingDataTimeSteps()
    scene.AnimationTime = t
    reader.UpdatePipeline(t)
    blocks = find_blocks(reader)
    if "grains" not in blocks:
        raise SnapshotError(f"{a.xmf}: no block named 'grains' at t = {t:g} s (blocks: "
                            f"{', '.join(l for l, _ in blocks.values()) or 'none'})")
    print(f"{a.xmf}: {len(times)} time steps, showing t = {t:g} s; blocks "
          f"{', '.join(l for l, _ in blocks.values())}")

    view = ps.GetActiveViewOrCreate("RenderView")
    view.ViewSize = list(a.size)
    view.OrientationAxesVisibility = 0
    view.InteractionMode = "2D"
    ps.SetActiveView(view)

    shown = []
    g_label, g_path = blocks["grains"]
    grains = ps.ExtractBlock(Input=reader, Selectors=[g_path])
    grains.UpdatePipeline(t)
    if "grains" not in a.hide:
        gd = ps.Show(grains, view)
        arrays = point_arrays(grains)
        if "radius" in arrays:
            # disks of each grain's own radius (in metres: the scale function is off)
            gd.SetRepresentationType("Point Gaussian")
            gd.ShaderPreset = "Plain circle"
            gd.ScaleByArray = 1
            gd.SetScaleArray = ["POINTS", "radius"]
            gd.UseScaleFunction = 0
            gd.GaussianRadius = 1.0
        else:
            gd.SetRepresentationType("Points")
            gd.PointSize = 3
        lo, hi = colour(ps, gd, grains, a.grain_array, a.grain_cmap, "grain")
        shown.append(f"{g_label} coloured by {a.grain_array} [{lo:g}, {hi:g}]")

    if "fields" in blocks and "fields" not in a.hide:
        f_label, f_path = blocks["fields"]
        fields = ps.ExtractBlock(Input=reader, Selectors=[f_path])
        fields.UpdatePipeline(t)
        fd = ps.Show(fields, view)
        fd.SetRepresentationType("Surface")
        # the grains and the field node plane are both at z = 0: push the field back
        bounds = fields.GetDataInformation().GetBounds()
        fd.Position = [0.0, 0.0, -0.01 * max(bounds[1] - bounds[0], bounds[3] - bounds[2], 1e-12)]
        lo, hi = colour(ps, fd, fields, a.field_array, a.field_cmap, "field")
        shown.append(f"{f_label} coloured by {a.field_array} [{lo:g}, {hi:g}]")
    elif "fields" not in blocks:
        print("no 'fields' block (a run without fluid): grains only")

    ps.ResetCamera(view)
    view.CameraPosition = [view.CameraFocalPoint[0], view.CameraFocalPoint[1], 1.0]
    view.CameraViewUp = [0.0, 1.0, 0.0]
    ps.ResetCamera(view)
    ps.Render(view)
    ps.SaveScreenshot(a.png, view, ImageResolution=list(a.size))
    for s in shown:
        print("  " + s)
    print("saved", a.png)
    return 0


if __name__ == "__main__":
    try:
        main()
    except SnapshotError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        sys.stdout.flush()
        sys.stderr.flush()
        # not sys.exit(): pvbatch 5.11 crashes in its own clean-up after a render view exists
        # (SIGSEGV or an X error); os._exit skips that clean-up and keeps the status
        os._exit(2)
