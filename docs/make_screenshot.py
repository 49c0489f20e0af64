"""The "Looking at a run" picture of docs/visualisation.md, made with ParaView's own Python.

    dembond run configs/three_point_bending.yaml
    pvpython docs/make_screenshot.py runs/three-point-bending docs/images/looking_at_a_run.png

(on a machine without a display: `xvfb-run -a pvpython ...`; the Debian ParaView has no offscreen build).

Two views, one above the other: the last frame's particles as spheres (Glyph, scaled by radius)
coloured by damage, with the walls; the intact bonds as tubes coloured by utilisation at the frame
where a bond came closest to breaking, with the crack points up to then: the pipeline that
docs/visualisation.md describes, as a script.
"""

import sys
from pathlib import Path

from paraview.simple import (AssignViewToLayout, ColorBy, CreateLayout, CreateView, GetColorTransferFunction,
                             GetScalarBar, Glyph, OpenDataFile, SaveScreenshot, Show, Tube)


def open_kind(run, kind):
    source = OpenDataFile(str(Path(run) / "paraview" / f"{kind}.pvd"))
    source.UpdatePipeline()
    return source


def camera(view, time):
    view.ViewTime = time
    view.ResetCamera()
    view.CameraPosition = [0.0, -0.09, 0.004]
    view.CameraFocalPoint = [0.0, 0.0025, 0.003]
    view.CameraViewUp = [0.0, 0.0, 1.0]
    view.CameraParallelProjection = 1
    view.CameraParallelScale = 0.0125
    view.OrientationAxesVisibility = 0
    view.Background = [1.0, 1.0, 1.0]
    view.UseColorPaletteForBackground = 0


def colour_bar(display, view, array, title, preset, lo, hi):
    ColorBy(display, ("POINTS" if array in display.Input.PointData.keys() else "CELLS", array))
    lut = GetColorTransferFunction(array)
    lut.ApplyPreset(preset, True)
    lut.RescaleTransferFunction(lo, hi)
    lut.AutomaticRescaleRangeMode = "Never"
    display.SetScalarBarVisibility(view, True)
    bar = GetScalarBar(lut, view)
    bar.Title = title
    bar.ComponentTitle = ""
    bar.TitleColor = bar.LabelColor = [0.1, 0.1, 0.1]
    bar.TitleFontSize = bar.LabelFontSize = 14
    bar.WindowLocation = "Any Location"
    bar.Orientation = "Horizontal"
    bar.Position = [0.3, 0.04]
    bar.ScalarBarLength = 0.4
    bar.AutomaticLabelFormat = 0
    bar.LabelFormat = bar.RangeLabelFormat = "%-#.1f"


def most_loaded_time(bonds):
    """The frame whose most loaded bond is closest to breaking (the picture of the load before the crack)."""
    best, when = -1.0, bonds.TimestepValues[-1]
    for t in bonds.TimestepValues:
        bonds.UpdatePipeline(t)
        top = bonds.CellData["utilisation"].GetRange()[1] if bonds.GetDataInformation().GetNumberOfCells() else 0.0
        if top > best:
            best, when = top, t
    return when


def main(run, out):
    particles, bonds, cracks, walls = (open_kind(run, k) for k in ("particles", "bonds", "cracks", "walls"))
    last = particles.TimestepValues[-1]
    spheres = Glyph(Input=particles, GlyphType="Sphere")
    spheres.ScaleArray = ["POINTS", "radius"]
    spheres.ScaleFactor = 2.0  # the sphere glyph has diameter 1
    spheres.GlyphMode = "All Points"
    spheres.GlyphType.ThetaResolution = spheres.GlyphType.PhiResolution = 12
    tubes = Tube(Input=bonds)
    tubes.Radius = 1.2e-4
    tubes.NumberofSides = 8

    left, right = CreateView("RenderView"), CreateView("RenderView")
    for view in (left, right):
        view.ViewSize = [900, 420]
        wall = Show(walls, view)
        wall.DiffuseColor = wall.AmbientColor = [0.55, 0.55, 0.6]
        wall.ColorArrayName = ["POINTS", ""]  # one solid colour
    colour_bar(Show(spheres, left), left, "damage", "damage (fraction of bonds broken)", "Cool to Warm", 0.0, 1.0)
    colour_bar(Show(tubes, right), right, "utilisation", "bond utilisation max(sigma/sigma_max, tau/tau_max)",
               "Viridis (matplotlib)", 0.0, 1.0)
    crack = Show(cracks, right)
    crack.ColorArrayName = ["POINTS", ""]
    crack.SetRepresentationType("Points")
    crack.PointSize = 5.0
    crack.RenderPointsAsSpheres = 1
    crack.DiffuseColor = crack.AmbientColor = [0.85, 0.1, 0.1]
    camera(left, last)
    camera(right, most_loaded_time(bonds))
    layout = CreateLayout("run")
    layout.SplitVertical(0, 0.5)
    AssignViewToLayout(view=left, layout=layout, hint=1)
    AssignViewToLayout(view=right, layout=layout, hint=2)
    SaveScreenshot(out, layout, ImageResolution=[900, 840], TransparentBackground=0)


if __name__ == "__main__":
    main(*sys.argv[1:3])
