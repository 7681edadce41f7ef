"""Pictures of an rbcflow run folder, one per field snapshot, by ParaView.

    xvfb-run -a pvbatch tools/paraview/render_run.py RUN_DIR [--out DIR]
        [--width PIXELS] [--every K] [--last] [--vmax M_PER_S]

Opens RUN_DIR/fields.xdmf with ParaView's default reader (SPH particles or
the IB mesh), colours the flow by velocity magnitude on one scale for the
whole run (0 to the largest u_max of timeseries.csv), draws the channel walls
(channel_walls.vtp) and the membrane outline (fields_membrane.pvd), and saves
DIR/frame_NNNNN.png (DIR defaults to RUN_DIR/frames). The frames make the
animation for a talk, e.g. ffmpeg -framerate 10 -i frame_%05d.png run.mp4.
Prints one line per picture and exits non-zero, naming the file, when the
run folder lacks what it needs. Run with pvbatch (ParaView's Python; Debian
packages paraview, python3-paraview), under xvfb-run where there is no display.
"""

import argparse
import csv
import json
import os
import sys

from paraview import simple as pv

KIND_WALL = 3  # fields' `kind`: 0 plasma, 1 cytoplasm, 2 membrane, 3 wall


def fail(message):
    print("render_run: " + message, file=sys.stderr)
    sys.exit(2)


def largest_speed(run_dir):
    """The run's largest u_max (m/s) from timeseries.csv, for a fixed colour scale."""
    path = os.path.join(run_dir, "timeseries.csv")
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as e:
        fail("%s: %s" % (path, e.strerror))
    if not rows or "u_max_mps" not in rows[0]:
        fail("%s: expected a column u_max_mps" % path)
    return max(float(r["u_max_mps"]) for r in rows)


def framing(bounds, width):
    """Pixels (width, height), the centre and the world half-height shown,
    for the bounds of what is drawn: 5 % of the height above it, 25 % below
    it for the colour legend and the clock, 2 % of the length either side."""
    x0, x1, y0, y1 = bounds[0], bounds[1], bounds[2], bounds[3]
    length, height = x1 - x0, y1 - y0
    shown_half = 0.5 * height * 1.3
    centre = (0.5 * (x0 + x1), 0.5 * (y0 + y1) - 0.1 * height)
    h = int(round(width * 2 * shown_half / (length * 1.04)))
    return width, max(h + h % 2, 64), centre, shown_half


class Scene:
    """The pipeline of one run folder: the flow, the walls, the membrane and a clock."""

    def __init__(self, run_dir, width, vmax=None):
        self.run_dir = run_dir
        fields = os.path.join(run_dir, "fields.xdmf")
        if not os.path.exists(fields):
            fail("%s: no such file (run with output.fields = true)" % fields)
        with open(os.path.join(run_dir, "summary.json")) as f:
            self.summary = json.load(f)
        self.method = self.summary.get("method", "sph")
        self.view = pv.CreateView("RenderView")
        self.view.OrientationAxesVisibility = 0
        self.view.UseColorPaletteForBackground = 0
        self.view.Background = [1.0, 1.0, 1.0]
        self.view.CameraParallelProjection = 1

        self.flow = pv.OpenDataFile(fields)  # ParaView's default reader for .xdmf
        self.times = list(self.flow.TimestepValues) or [0.0]
        self.flow.UpdatePipeline(self.times[0])
        point_arrays = [a.GetName() for a in self.flow.PointData]
        if "velocity" not in point_arrays:
            fail("%s: no point array 'velocity' (found %s)" % (fields, point_arrays))

        lut = pv.GetColorTransferFunction("velocity")
        lut.AutomaticRescaleRangeMode = "Never"
        lut.ApplyPreset("Viridis (matplotlib)", True)
        lut.VectorMode = "Magnitude"

        if "kind" in point_arrays:  # SPH: the moving particles coloured, the walls grey
            moving = pv.Threshold(Input=self.flow, Scalars=["POINTS", "kind"])
            moving.LowerThreshold, moving.UpperThreshold = 0, KIND_WALL - 1
            walls = pv.Threshold(Input=self.flow, Scalars=["POINTS", "kind"])
            walls.LowerThreshold, walls.UpperThreshold = KIND_WALL, KIND_WALL
            radius = 0.5 * self.summary["numerics"]["spacing_m"]
            d = pv.Show(moving, self.view)
            d.SetRepresentationType("Point Gaussian")
            d.GaussianRadius = radius
            pv.ColorBy(d, ("POINTS", "velocity", "Magnitude"))
            d.LookupTable = lut
            w = pv.Show(walls, self.view)
            w.SetRepresentationType("Point Gaussian")
            w.GaussianRadius = radius
            w.ColorArrayName = ["POINTS", ""]
            w.AmbientColor = w.DiffuseColor = [0.72, 0.72, 0.72]
            self.flow_display = d
        else:  # IB: the finite-element mesh
            d = pv.Show(self.flow, self.view)
            d.SetRepresentationType("Surface")
            pv.ColorBy(d, ("POINTS", "velocity", "Magnitude"))
            d.LookupTable = lut
            self.flow_display = d
        vmax = vmax or largest_speed(run_dir) or 1.0
        lut.RescaleTransferFunction(0.0, vmax)
        pv.GetOpacityTransferFunction("velocity").RescaleTransferFunction(0.0, vmax)
        bar = pv.GetScalarBar(lut, self.view)
        bar.Title = "velocity magnitude (m/s)"
        bar.ComponentTitle = ""
        bar.Orientation = "Horizontal"
        bar.WindowLocation = "Lower Center"
        bar.TitleColor = bar.LabelColor = [0.0, 0.0, 0.0]
        bar.ScalarBarLength = 0.4
        bar.RangeLabelFormat = "%-#6.3g"
        bar.Visibility = 1

        walls_file = os.path.join(run_dir, "channel_walls.vtp")
        if not os.path.exists(walls_file):
            fail("%s: no such file" % walls_file)
        self.walls = pv.OpenDataFile(walls_file)
        wd = pv.Show(self.walls, self.view)
        wd.ColorArrayName = ["POINTS", ""]
        wd.AmbientColor = wd.DiffuseColor = [0.0, 0.0, 0.0]
        wd.LineWidth = 2.0

        self.membrane = None
        membrane_file = os.path.join(run_dir, "fields_membrane.pvd")
        if os.path.exists(membrane_file):
            self.membrane = pv.OpenDataFile(membrane_file)
            md = pv.Show(self.membrane, self.view)
            md.ColorArrayName = ["POINTS", ""]
            md.AmbientColor = md.DiffuseColor = [0.85, 0.1, 0.1]
            md.LineWidth = 3.0

        self.clock = pv.Text()
        cd = pv.Show(self.clock, self.view)
        cd.Color = [0.0, 0.0, 0.0]
        cd.WindowLocation = "Lower Left Corner"
        cd.FontSize = 14

        self.walls.UpdatePipeline()
        b = list(self.walls.GetDataInformation().GetBounds())
        f = self.flow.GetDataInformation().GetBounds()  # SPH: the wall particles beyond the walls
        self.bounds = [min(b[0], f[0]), max(b[1], f[1]), min(b[2], f[2]), max(b[3], f[3])]
        self.width = width
        pv.Render(self.view)  # the first render resets the camera; frame() sets it after

    def frame(self, t, path):
        """Renders the state nearest to time t into the PNG file path."""
        self.view.ViewTime = t
        self.clock.Text = "%s   t = %.4f ms" % (self.method.upper(), t * 1e3)
        w, h, (cx, cy), shown_half = framing(self.bounds, self.width)
        self.view.ViewSize = [w, h]
        self.view.CameraPosition = [cx, cy, 1.0]
        self.view.CameraFocalPoint = [cx, cy, 0.0]
        self.view.CameraViewUp = [0.0, 1.0, 0.0]
        self.view.CameraParallelScale = shown_half
        pv.Render(self.view)
        pv.SaveScreenshot(path, self.view, ImageResolution=[w, h])
        return w, h


def main(argv):
    ap = argparse.ArgumentParser(description="One PNG per field snapshot of an rbcflow run folder.")
    ap.add_argument("run_dir")
    ap.add_argument("--out", help="folder for frame_NNNNN.png (default RUN_DIR/frames)")
    ap.add_argument("--width", type=int, default=1600, help="picture width in pixels (default 1600)")
    ap.add_argument("--every", type=int, default=1, help="every K-th snapshot (default 1)")
    ap.add_argument("--last", action="store_true", help="only the last snapshot")
    ap.add_argument("--vmax", type=float, help="top of the colour scale in m/s (default: the run's largest u_max;"
                    " give the same to two runs to compare their pictures)")
    a = ap.parse_args(argv)
    if a.every < 1 or a.width < 64 or (a.vmax is not None and not a.vmax > 0):
        fail("--every must be >= 1, --width >= 64 and --vmax > 0")
    scene = Scene(a.run_dir, a.width, a.vmax)
    out = a.out or os.path.join(a.run_dir, "frames")
    os.makedirs(out, exist_ok=True)
    picks = list(enumerate(scene.times))
    picks = picks[-1:] if a.last else picks[:: a.every]
    for k, t in picks:
        path = os.path.join(out, "frame_%05d.png" % k)
        w, h = scene.frame(t, path)
        print("%s  t = %.6g s  %dx%d" % (path, t, w, h))
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    main(sys.argv[1:])  # no sys.exit on success: pvbatch 5.11 crashes on exit after SystemExit
