# SPDX-License-Identifier: MIT
"""Show a stab result in ParaView: shape classes as named categories, filtered elements on top.

    pvpython stab_view.py mesh.classified.vtu [--screenshot out.png]
    pvpython stab_view.py run/wedge_stack.pvd --screenshot last.png [--time last]
    paraview --script=stab_view.py      (or as a macro: on the active source)

Opens a classified mesh written by stab-prep (.vtu) or a series written by stab-run (.pvd),
colours it by `shape_class` as categories named after its field data `shape_class_names`, with
a legend, draws the body translucent and the filtered elements (a Threshold of
`filtered_modes` > 0) opaque over it. Prints the categories it set ("0: well_shaped") and the
number of filtered elements. Without a file (inside the ParaView GUI) it does the same on the
active source. Installed as share/stab/paraview/stab_view.py; docs/mesh-formats.md describes
the arrays.
"""

import argparse
import sys

from paraview import servermanager
from paraview import simple

# The codes of stab/core/types.hpp, used when a file carries no shape_class_names.
DEFAULT_CLASS_NAMES = ["well_shaped", "small", "needle", "wedge", "spindle", "sliver", "cap"]
# One colour per code (RGB in [0, 1]), the same in every file.
CLASS_COLOURS = [
    (0.75, 0.75, 0.75),  # well_shaped: grey
    (0.30, 0.69, 0.29),  # small: green
    (0.89, 0.10, 0.11),  # needle: red
    (1.00, 0.50, 0.00),  # wedge: orange
    (0.60, 0.31, 0.64),  # spindle: purple
    (0.22, 0.49, 0.72),  # sliver: blue
    (0.65, 0.34, 0.16),  # cap: brown
]
BODY_OPACITY = 0.25


def _first_block(data):
    """The dataset itself, or the first leaf of a composite one."""
    if data is not None and data.IsA("vtkCompositeDataSet"):
        it = data.NewIterator()
        it.InitTraversal()
        return None if it.IsDoneWithTraversal() else it.GetCurrentDataObject()
    return data


def class_codes_and_names(source):
    """The shape_class codes present in the source's current data, and the names of every code."""
    data = _first_block(servermanager.Fetch(source))
    if data is None or data.GetCellData().GetArray("shape_class") is None:
        raise RuntimeError("the data has no cell array 'shape_class': not a stab classified mesh or series")
    codes = data.GetCellData().GetArray("shape_class")
    present = sorted({int(codes.GetTuple1(i)) for i in range(codes.GetNumberOfTuples())})
    names = list(DEFAULT_CLASS_NAMES)
    field = data.GetFieldData().GetAbstractArray("shape_class_names")
    if field is not None:
        names = [field.GetValue(i) for i in range(field.GetNumberOfValues())]
    return present, names


def show(source, view=None):
    """Colour `source` by named shape classes and show its filtered elements opaque over it.

    Returns a dict: lut (the shape_class lookup table), categories [(code, name)], threshold
    (the Threshold of filtered_modes > 0, or None when the data has no filtered_modes), and
    filtered (its number of cells)."""
    view = view or simple.GetActiveViewOrCreate("RenderView")
    source.UpdatePipeline(simple.GetAnimationScene().AnimationTime)
    present, names = class_codes_and_names(source)
    categories = [(code, names[code] if code < len(names) else "class %d" % code) for code in present]

    body = simple.Show(source, view)
    simple.ColorBy(body, ("CELLS", "shape_class"))
    lut = simple.GetColorTransferFunction("shape_class")
    lut.InterpretValuesAsCategories = 1
    lut.AnnotationsInitialized = 1
    lut.Annotations = [str(v) for code, name in categories for v in (code, name)]
    colours = []
    for code, _ in categories:
        colours.extend(CLASS_COLOURS[code % len(CLASS_COLOURS)])
    lut.IndexedColors = colours
    body.SetScalarBarVisibility(view, True)
    bar = simple.GetScalarBar(lut, view)
    bar.Title = "shape_class"
    bar.ComponentTitle = ""
    body.Opacity = BODY_OPACITY

    threshold, filtered = None, 0
    info = source.GetDataInformation().GetCellDataInformation()
    if info.GetArrayInformation("filtered_modes") is not None:
        threshold = simple.Threshold(registrationName="filtered elements", Input=source)
        threshold.Scalars = ["CELLS", "filtered_modes"]
        if hasattr(threshold, "ThresholdMethod"):  # ParaView 5.10 and later
            threshold.ThresholdMethod = "Above Upper Threshold"
            threshold.UpperThreshold = 0.5  # counts are integers: filtered_modes > 0
        else:
            threshold.ThresholdRange = [0.5, 255]
        threshold.UpdatePipeline(simple.GetAnimationScene().AnimationTime)
        filtered = threshold.GetDataInformation().GetNumberOfCells()
        top = simple.Show(threshold, view)
        simple.ColorBy(top, ("CELLS", "shape_class"))
        top.LookupTable = lut
        top.Opacity = 1.0
        # Both share the lookup table: the legend is the table's, shown once (for the body).
        top.SetScalarBarVisibility(view, False)
        body.SetScalarBarVisibility(view, True)
    simple.SetActiveSource(source)
    view.ResetCamera()
    camera = view.GetActiveCamera()  # oblique, so that flat elements do not face the viewer edge-on
    camera.Elevation(-55)
    camera.Azimuth(20)
    camera.OrthogonalizeViewUp()
    view.ResetCamera()
    simple.Render(view)
    return {"lut": lut, "categories": categories, "threshold": threshold, "filtered": filtered}


def open_file(path, time=None):
    """Open a classified .vtu or a .pvd series; `time` "last" goes to the series' last frame."""
    source = simple.OpenDataFile(path)
    if source is None:
        raise RuntimeError("%s: ParaView cannot open this file" % path)
    scene = simple.GetAnimationScene()
    scene.UpdateAnimationUsingDataTimeSteps()
    if time == "last":
        scene.AnimationTime = scene.EndTime
    elif time is not None:
        scene.AnimationTime = float(time)
    return source


def main(argv):
    parser = argparse.ArgumentParser(
        prog="stab_view.py", description="Show a stab classified mesh (.vtu) or stab-run series (.pvd) in ParaView.")
    parser.add_argument("file", nargs="?", help="a <name>.classified.vtu or a stab-run .pvd (default: the active source)")
    parser.add_argument("--screenshot", metavar="OUT.png", help="save the view as this image")
    parser.add_argument("--time", help="series: the time to show, or 'last' (default: the first frame)")
    parser.add_argument("--size", default="1200x900", help="screenshot size WxH (default 1200x900)")
    args, _ = parser.parse_known_args(argv)  # the GUI may pass its own arguments

    if args.file:
        source = open_file(args.file, args.time)
        what = args.file
    else:
        source = simple.GetActiveSource()
        if source is None:
            print("stab_view.py: no file given and no active source (open a .classified.vtu or a .pvd first)",
                  file=sys.stderr)
            return 2
        what = "the active source"
    result = show(source)
    print("stab_view.py: %s" % what)
    print("shape_class categories:")
    for code, name in result["categories"]:
        print("  %d: %s" % (code, name))
    if result["threshold"] is None:
        print("filtered elements: no filtered_modes array")
    else:
        print("filtered elements: %d (filtered_modes > 0, opaque)" % result["filtered"])
    if args.screenshot:
        width, height = (int(v) for v in args.size.lower().split("x"))
        simple.SaveScreenshot(args.screenshot, simple.GetActiveView(), ImageResolution=[width, height])
        print("wrote %s" % args.screenshot)
    return 0


if __name__ == "__main__":
    # pvpython passes the script's arguments in sys.argv; the GUI (--script, a macro) may pass
    # none, or its own. Only a run on a file exits with the status: sys.exit inside the GUI would
    # end more than the script.
    arguments = list(getattr(sys, "argv", [])[1:])
    try:
        status = main(arguments)
    except (RuntimeError, ValueError) as e:
        print("stab_view.py: error: %s" % e, file=sys.stderr)
        status = 1
    if status and any(not a.startswith("-") for a in arguments):
        sys.exit(status)
