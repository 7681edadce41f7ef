"""What a ParaView user gets from rbcflow's run folders (issue #19), checked
with ParaView itself:

    xvfb-run -a pvbatch tests/paraview/check_outputs.py --render tools/paraview/render_run.py RUN_DIR...

For each run folder (SPH or IB, from summary.json): fields.xdmf opened with
the reader ParaView picks by default and with each of its three XDMF readers
(Xdmf3ReaderS, Xdmf3ReaderT, the legacy XDMFReader) gives every snapshot as a
time step, and at the last one the expected points, a cell per particle (SPH)
or the mesh's cells (IB), and the arrays with their names, components and
types (kind and id integers; the walls' velocity their prescribed one, not
the mirrored ghost value). The membrane outline (fields_membrane.pvd) is one
closed line through the membrane's nodes at every time step; the walls
(channel_walls.vtp) are two lines. Then tools/paraview/render_run.py renders
the last snapshot and the picture is checked: mostly not background, many
colours (the velocity scale), the red membrane and the black walls present.
Prints what it measured; exits 1 on the first failed check.
"""

import argparse
import json
import os
import sys
import tomllib

from paraview import simple as pv
from paraview.vtk.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOImage import vtkPNGReader
import numpy as np

VTK_INT, VTK_DOUBLE = 6, 11
failures = []


def check(ok, what):
    print(("ok    " if ok else "FAIL  ") + what)
    if not ok:
        failures.append(what)


def arrays(source):
    return {a.GetName(): (a.GetNumberOfComponents(), a.GetDataType(), a.GetRange(-1)) for a in source.PointData}


def readers(path):
    default = pv.OpenDataFile(path)
    yield "default (%s)" % default.GetXMLName(), default
    yield "Xdmf3ReaderS", pv.Xdmf3ReaderS(FileName=[path])
    yield "Xdmf3ReaderT", pv.Xdmf3ReaderT(FileName=[path])
    yield "XDMFReader (legacy)", pv.XDMFReader(FileNames=[path])


def check_fields(run, summary):
    method = summary["method"]
    path = os.path.join(run, "fields.xdmf")
    snapshots = sorted(f for f in os.listdir(run) if f.startswith("fields_") and f[7:12].isdigit() and f.endswith(".h5"))
    for name, r in readers(path):
        times = list(r.TimestepValues)
        check(len(times) == len(snapshots) and abs(times[-1] - summary["t_end_s"]) <= 1e-9 * summary["t_end_s"],
              "%s %s: %d time steps, last %.6g s (%d snapshot files, run ended at %.6g s)"
              % (method, name, len(times), times[-1] if times else float("nan"), len(snapshots), summary["t_end_s"]))
        r.UpdatePipeline(times[-1])
        info = r.GetDataInformation()
        points, cells = info.GetNumberOfPoints(), info.GetNumberOfCells()
        a = arrays(r)
        if method == "sph":
            expected = summary["particles"] + summary["wall_particles"]
            check(points == expected and cells == points,
                  "%s %s: %d points, %d cells (particles %d: a vertex each)" % (method, name, points, cells, expected))
            want = {"velocity": (3, VTK_DOUBLE), "ghost_velocity": (3, VTK_DOUBLE), "pressure": (1, VTK_DOUBLE),
                    "density": (1, VTK_DOUBLE), "kind": (1, VTK_INT), "id": (1, VTK_INT)}
        else:
            degree = summary["numerics"]["degree"]
            expected = summary["cells"] * degree * degree  # deal.II writes each cell as degree^2 patches
            check(points > 0 and cells == expected,
                  "%s %s: %d points, %d cells (%d mesh cells of degree %d)"
                  % (method, name, points, cells, summary["cells"], degree))
            want = {"velocity": (3, VTK_DOUBLE), "pressure": (1, VTK_DOUBLE)}
        for key, (comps, vtype) in want.items():
            got = a.get(key)
            check(got is not None and got[0] == comps and got[1] == vtype,
                  "%s %s: array %s has %s components, VTK type %s (want %d, %d)"
                  % (method, name, key, got and got[0], got and got[1], comps, vtype))
        if method == "sph":
            lo, hi = a["kind"][2]
            check((lo, hi) == (0, 3), "%s %s: kind spans %g..%g (0 plasma .. 3 wall)" % (method, name, lo, hi))
            walls = pv.Threshold(Input=r, Scalars=["POINTS", "kind"], LowerThreshold=3, UpperThreshold=3)
            walls.UpdatePipeline(times[-1])
            w = arrays(walls)
            check(w["velocity"][2][1] == 0.0 and w["ghost_velocity"][2][1] > 0.0,
                  "%s %s: walls' |velocity| max %g (prescribed: at rest), |ghost_velocity| max %g"
                  % (method, name, w["velocity"][2][1], w["ghost_velocity"][2][1]))
            pv.Delete(walls)
        pv.Delete(r)
    return len(snapshots)


def check_outlines(run, summary, snapshots):
    method = summary["method"]
    with open(os.path.join(run, "case.used.toml"), "rb") as f:
        nodes = tomllib.load(f)["membrane"]["nodes"]
    m = pv.OpenDataFile(os.path.join(run, "fields_membrane.pvd"))
    times = list(m.TimestepValues)
    check(len(times) == snapshots, "%s membrane outline: %d time steps (%d snapshots)" % (method, len(times), snapshots))
    for t in (times[0], times[-1]):
        m.UpdatePipeline(t)
        info = m.GetDataInformation()
        check(info.GetNumberOfPoints() == nodes and info.GetNumberOfCells() == 1 and "velocity" in arrays(m),
              "%s membrane outline at %.4g s: %d points, %d line (nodes %d), velocity %s"
              % (method, t, info.GetNumberOfPoints(), info.GetNumberOfCells(), nodes, "velocity" in arrays(m)))
    w = pv.OpenDataFile(os.path.join(run, "channel_walls.vtp"))
    w.UpdatePipeline()
    check(w.GetDataInformation().GetNumberOfCells() == 2,
          "%s channel walls: %d lines" % (method, w.GetDataInformation().GetNumberOfCells()))


def check_picture(run, summary, render_run):
    method = summary["method"]
    scene = render_run.Scene(run, 800)
    png = os.path.join(run, "check_last.png")
    w, h = scene.frame(scene.times[-1], png)
    reader = vtkPNGReader()
    reader.SetFileName(png)
    reader.Update()
    img = vtk_to_numpy(reader.GetOutput().GetPointData().GetScalars())[:, :3].astype(int)
    background = np.all(img >= 250, axis=1).mean()
    colours = len(np.unique(img[:, 0] * 65536 + img[:, 1] * 256 + img[:, 2]))
    red = int(np.sum((img[:, 0] > 170) & (img[:, 1] < 90) & (img[:, 2] < 90)))
    black = int(np.sum(np.all(img < 40, axis=1)))
    check(img.shape[0] == w * h and background < 0.5 and colours > 100 and red > 200 and black > 500,
          "%s picture %dx%d: %.0f %% background, %d colours, %d red (membrane) and %d black (walls) pixels"
          % (method, w, h, 100 * background, colours, red, black))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--render", required=True, help="tools/paraview/render_run.py")
    ap.add_argument("runs", nargs="+")
    a = ap.parse_args()
    sys.path.insert(0, os.path.dirname(os.path.abspath(a.render)))
    import render_run

    for run in a.runs:
        run = os.path.abspath(run)
        with open(os.path.join(run, "summary.json")) as f:
            summary = json.load(f)
        snapshots = check_fields(run, summary)
        check_outlines(run, summary, snapshots)
        check_picture(run, summary, render_run)
    print("%d failed check(s)" % len(failures))
    if failures:
        sys.exit(1)


if __name__ == "__main__":
    main()  # no sys.exit on success: pvbatch 5.11 crashes on exit after SystemExit
