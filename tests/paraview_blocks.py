"""Block names that ParaView's XDMF readers give an XDMF file at each of its time steps.

  xvfb-run -a pvbatch tests/paraview_blocks.py RUN/snapshots.xmf [more.xmf ...]

Prints one JSON object per file: for the 'XDMF Reader' (XDMFReader, VTK IO/Xdmf2) and the
'Xdmf3 Reader (T)' (Xdmf3ReaderT, VTK IO/Xdmf3), the top-level block names at every time
step (None: an unnamed block), and for XDMFReader the number of points that a fixed
ExtractBlock selector '/Root/grains' (what a saved ParaView state holds) finds at each step.
Used by tests/test_paraview.py."""
import json
import os
import sys

import paraview.simple as ps
from vtkmodules.vtkCommonDataModel import vtkCompositeDataSet


def top_level_names(source, t):
    source.UpdatePipeline(t)
    data = ps.servermanager.Fetch(source)
    if not data.IsA("vtkMultiBlockDataSet"):
        return [data.GetClassName()]
    names = []
    for i in range(data.GetNumberOfBlocks()):
        md = data.GetMetaData(i) if data.HasMetaData(i) else None
        names.append(md.Get(vtkCompositeDataSet.NAME()) if md is not None and md.Has(vtkCompositeDataSet.NAME())
                     else None)
    return names


def probe(xmf):
    out = {"file": xmf}
    r = ps.XDMFReader(FileNames=[xmf])
    times = list(r.TimestepValues)
    fixed = ps.ExtractBlock(Input=r, Selectors=["/Root/grains"])
    out["XDMFReader"] = {
        "times": times,
        "names": [top_level_names(r, t) for t in times],
        "grid_selection": list(r.GridStatus),
        "fixed_selector_points": [(fixed.UpdatePipeline(t), fixed.GetDataInformation().GetNumberOfPoints())[1]
                                  for t in times],
    }
    ps.Delete(fixed)
    ps.Delete(r)
    r = ps.Xdmf3ReaderT(FileName=[xmf])
    times = list(r.TimestepValues)
    out["Xdmf3ReaderT"] = {"times": times, "names": [top_level_names(r, t) for t in times]}
    ps.Delete(r)
    return out


if __name__ == "__main__":
    for path in sys.argv[1:]:
        print(json.dumps(probe(path)))
    sys.stdout.flush()
    # pvbatch 5.11 may crash in its own clean-up at exit; the results are out
    os._exit(0)
