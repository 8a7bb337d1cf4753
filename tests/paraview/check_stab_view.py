# SPDX-License-Identifier: MIT
"""pvpython check_stab_view.py STAB_VIEW_PY VTU PVD END_TIME VTU_PNG PVD_PNG

Loads stab_view.py as a module, runs its show() on the classified .vtu and on the .pvd's last
frame, and compares what it set up in ParaView with the files read by VTK alone: the lookup
table's annotations are the codes present with the names of the field data shape_class_names,
the threshold has as many cells as filtered_modes > 0, the series ends at END_TIME. The two
screenshots must be PNG images that show the opaque filtered elements (the wedge colour).
"""

import importlib.util
import os
import sys
import xml.etree.ElementTree as ElementTree

from paraview import simple
from vtkmodules.vtkIOImage import vtkPNGReader
from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader

failures = []


def check(condition, message):
    print(("ok      " if condition else "FAILED  ") + message)
    if not condition:
        failures.append(message)


def expected(vtu):
    """(codes present, names of every code, number of filtered cells), read with VTK alone."""
    reader = vtkXMLUnstructuredGridReader()
    reader.SetFileName(vtu)
    reader.Update()
    grid = reader.GetOutput()
    classes = grid.GetCellData().GetArray("shape_class")
    modes = grid.GetCellData().GetArray("filtered_modes")
    names = grid.GetFieldData().GetAbstractArray("shape_class_names")
    assert classes is not None and modes is not None and names is not None, vtu + ": arrays missing"
    codes = sorted({int(classes.GetTuple1(i)) for i in range(classes.GetNumberOfTuples())})
    filtered = sum(1 for i in range(modes.GetNumberOfTuples()) if modes.GetTuple1(i) > 0)
    return codes, [names.GetValue(i) for i in range(names.GetNumberOfValues())], filtered, grid.GetNumberOfCells()


def check_show(stab_view, label, path, vtu, time=None):
    codes, names, filtered, cells = expected(vtu)
    source = stab_view.open_file(path, time)
    result = stab_view.show(source)
    annotations = list(result["lut"].Annotations)
    want = [str(v) for code in codes for v in (code, names[code])]
    check(annotations == want, "%s: annotations %s == %s (codes present, names from shape_class_names)"
          % (label, annotations, want))
    check(result["lut"].InterpretValuesAsCategories == 1, label + ": the lookup table interprets values as categories")
    check(0 < filtered < cells, "%s: the file has %d filtered of %d cells" % (label, filtered, cells))
    threshold = result["threshold"]
    got = threshold.GetDataInformation().GetNumberOfCells() if threshold is not None else -1
    check(got == filtered, "%s: the threshold has %d cells, filtered_modes > 0 in %d" % (label, got, filtered))
    check(result["filtered"] == filtered, "%s: show() reports %d filtered" % (label, result["filtered"]))
    times = list(getattr(source, "TimestepValues", None) or [])
    shown = simple.GetAnimationScene().AnimationTime
    for proxy in (threshold, source):
        if proxy is not None:
            simple.Delete(proxy)
    return times, shown


def check_png(label, path):
    check(os.path.isfile(path) and os.path.getsize(path) > 0, "%s: %s exists" % (label, path))
    if not os.path.isfile(path):
        return
    with open(path, "rb") as f:
        check(f.read(8) == b"\x89PNG\r\n\x1a\n", label + ": the screenshot is a PNG")
    reader = vtkPNGReader()
    reader.SetFileName(path)
    reader.Update()
    image = reader.GetOutput()
    width, height, _ = image.GetDimensions()
    scalars = image.GetPointData().GetScalars()
    colours, orange = set(), 0
    # The middle of the image, left of the legend (bottom right): the mesh. The opaque filtered
    # elements are wedges, orange however lit (red well above blue, green in between); the
    # translucent body over the background is grey-blue.
    for y in range(height // 5, 4 * height // 5, 3):
        for x in range(width // 5, 3 * width // 4, 3):
            r, g, b = (int(scalars.GetComponent(y * width + x, k)) for k in range(3))
            colours.add((r, g, b))
            if r > b + 80 and b < g < r:
                orange += 1
    check(len(colours) > 10, "%s: the screenshot is not blank (%d colours sampled)" % (label, len(colours)))
    check(orange > 200, "%s: the opaque filtered elements show in the wedge colour (%d sampled pixels)" % (label, orange))


def main(argv):
    script, vtu, pvd, end_time, vtu_png, pvd_png = argv
    spec = importlib.util.spec_from_file_location("stab_view", script)
    stab_view = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(stab_view)

    check_show(stab_view, "classified .vtu", vtu, vtu)

    frames = [(float(d.get("timestep")), d.get("file")) for d in ElementTree.parse(pvd).getroot().iter("DataSet")]
    check(len(frames) == 5, "series: %d frames (steps 0, 4, 8, 12 and the final 15)" % len(frames))
    check(frames[-1][0] == float(end_time), "series: the last frame is at %r s, the run's end %s s"
          % (frames[-1][0], end_time))
    last = os.path.join(os.path.dirname(pvd), frames[-1][1])
    times, shown = check_show(stab_view, "series, last frame", pvd, last, "last")
    check(times and times[-1] == float(end_time), "series: ParaView's last time step %r" % (times[-1:],))
    check(shown == float(end_time), "series: stab_view.py --time last shows t = %r" % shown)

    check_png("classified .vtu", vtu_png)
    check_png("series", pvd_png)
    # Close the render view while the offscreen context is still current: left to the
    # interpreter's teardown, Debian's ParaView 5.11 under Xvfb fails there with GLXBadContext.
    simple.Delete(simple.GetActiveView())
    if failures:
        print("%d checks failed" % len(failures))
        return 1
    print("all checks passed")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
