"""Open a grit run's snapshots.xmf in ParaView (headless) and save a picture of the last
time step: the pressure field (with a fluid) under the grains.
  xvfb-run -a pvbatch scripts/paraview_snapshot.py out/small/snapshots.xmf out/small/paraview.png
(Debian packages paraview, python3-paraview, xvfb: scripts/setup.sh --paraview)"""
import sys

from paraview.simple import ColorBy, GetActiveViewOrCreate, GetAnimationScene, Render, SaveScreenshot, Show, XDMFReader

xmf, png = sys.argv[1], sys.argv[2]
reader = XDMFReader(FileNames=[xmf])
scene = GetAnimationScene()
scene.UpdateAnimationUsingDataTimeSteps()
if reader.TimestepValues:
    scene.AnimationTime = reader.TimestepValues[-1]
names = [reader.PointData.GetArray(i).GetName() for i in range(reader.PointData.GetNumberOfArrays())]
print(f"{xmf}: {len(reader.TimestepValues)} time steps, point arrays {names}")
view = GetActiveViewOrCreate("RenderView")
view.ViewSize = [600, 900]
disp = Show(reader, view)
disp.SetRepresentationType("Surface")
ColorBy(disp, ("POINTS", "pressure" if "pressure" in names else "layer"))
view.ResetCamera()
Render(view)
SaveScreenshot(png, view)
print("saved", png)
