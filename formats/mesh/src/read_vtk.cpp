// SPDX-License-Identifier: MIT
// .vtu and legacy .vtk readers through VTK, with VTK's messages captured (vtk_quiet.hpp).
//
// VTK readers report a truncated or corrupt file on the output window and still return a
// (partial) grid, so any error message during the read makes the read fail. The grid is then
// checked: every cell must be a VTK_TETRA (nothing is skipped silently) with point ids in range.
// VTK allocates its arrays from the counts in the file's header, and some of VTK 9.1's readers
// crash on input they do not check, so every file passes its guard first (vtk_guards.hpp:
// vtu_guard.cpp for .vtu, legacy_vtk_guard.cpp for .vtk) and an allocation failure during the
// read is reported, not thrown on.

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <filesystem>
#include <new>
#include <string>
#include <vector>

#include <vtkAlgorithm.h>
#include <vtkCellArray.h>
#include <vtkCellTypes.h>
#include <vtkDataArray.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkSmartPointer.h>
#include <vtkUnstructuredGrid.h>
#include <vtkUnstructuredGridReader.h>
#include <vtkXMLUnstructuredGridReader.h>

#include "text_reader.hpp"
#include "vtk_guards.hpp"
#include "vtk_quiet.hpp"

namespace stab::mesh::detail {

namespace {

std::string at_point(vtkIdType i) { return "point " + std::to_string(i) + ": "; }
std::string at_cell(vtkIdType i) { return "cell " + std::to_string(i) + ": "; }

TetMesh from_grid(const std::filesystem::path& file, vtkUnstructuredGrid* grid) {
    if (!grid)
        fail(file, "the reader produced no unstructured grid");
    TetMesh mesh;
    mesh.source = file.string();
    const vtkIdType np = grid->GetNumberOfPoints();
    const vtkIdType nc = grid->GetNumberOfCells();
    if (np <= 0 || !grid->GetPoints())
        fail(file, "no points");
    if (nc <= 0)
        fail(file, "no cells");
    check_point_count(file, 0, static_cast<std::size_t>(np));

    vtkDataArray* coords = grid->GetPoints()->GetData();
    mesh.points.resize(static_cast<std::size_t>(np));
    for (vtkIdType i = 0; i < np; ++i) {
        auto& p = mesh.points[static_cast<std::size_t>(i)];
        for (int c = 0; c < 3; ++c) {
            p[static_cast<std::size_t>(c)] = coords->GetComponent(i, c);
            if (!std::isfinite(p[static_cast<std::size_t>(c)]))
                fail(file, at_point(i) + "non-finite coordinate");
        }
    }

    vtkCellArray* cells = grid->GetCells();
    if (!cells || cells->GetNumberOfCells() != nc)
        fail(file, "the cell array does not match the cell count");
    {
        // A reader may pass inconsistent offsets through; GetCellAtId trusts them.
        vtkDataArray* offsets = cells->GetOffsetsArray();
        const vtkIdType connectivity = cells->GetNumberOfConnectivityIds();
        if (!offsets || offsets->GetNumberOfTuples() != nc + 1)
            fail(file, "the cell offsets do not match the cell count");
        vtkIdType previous = 0;
        for (vtkIdType i = 0; i <= nc; ++i) {
            const auto o = static_cast<vtkIdType>(offsets->GetComponent(i, 0));
            if ((i == 0 && o != 0) || o < previous || o > connectivity)
                fail(file, at_cell(i < nc ? i : nc - 1) + "corrupt cell offsets");
            previous = o;
        }
        if (previous != connectivity)
            fail(file, "the cell offsets do not cover the connectivity");
    }
    if (!grid->GetCellTypesArray() || grid->GetCellTypesArray()->GetNumberOfTuples() != nc)
        fail(file, "the cell types do not match the cell count");
    mesh.tets.resize(static_cast<std::size_t>(nc));
    vtkIdType size = 0;
    const vtkIdType* ids = nullptr;
    for (vtkIdType i = 0; i < nc; ++i) {
        const int type = grid->GetCellType(i);
        if (type != VTK_TETRA) {
            const char* name = vtkCellTypes::GetClassNameFromTypeId(type);
            fail(file, at_cell(i) + "is a " + (name ? name : "unknown cell") + " (VTK cell type " +
                           std::to_string(type) + "), not a VTK_TETRA (10): stab reads linear " +
                           "tetrahedra only");
        }
        cells->GetCellAtId(i, size, ids);
        if (size != 4)
            fail(file, at_cell(i) + "a VTK_TETRA with " + std::to_string(size) + " points");
        for (int k = 0; k < 4; ++k) {
            if (ids[k] < 0 || ids[k] >= np)
                fail(file, at_cell(i) + "point id " + std::to_string(ids[k]) + " is out of range [0, " +
                               std::to_string(np) + ")");
            mesh.tets[static_cast<std::size_t>(i)][static_cast<std::size_t>(k)] =
                static_cast<std::int32_t>(ids[k]);
        }
    }

    if (vtkAbstractArray* any = grid->GetPointData()->GetAbstractArray("fixed")) {
        vtkDataArray* fixed = vtkDataArray::SafeDownCast(any);
        if (!fixed)
            fail(file, "point array 'fixed' is not numeric");
        if (fixed->GetNumberOfComponents() != 1)
            fail(file, "point array 'fixed' has " + std::to_string(fixed->GetNumberOfComponents()) +
                           " components, expected 1");
        if (fixed->GetNumberOfTuples() != np)
            fail(file, "point array 'fixed' has " + std::to_string(fixed->GetNumberOfTuples()) +
                           " values for " + std::to_string(np) + " points");
        mesh.fixed.resize(static_cast<std::size_t>(np));
        for (vtkIdType i = 0; i < np; ++i) {
            const double v = fixed->GetComponent(i, 0);
            if (v != 0 && v != 1)
                fail(file, at_point(i) + "'fixed' is " + std::to_string(v) + ", expected 0 or 1");
            mesh.fixed[static_cast<std::size_t>(i)] = v != 0 ? 1 : 0;
        }
    }
    return mesh;
}
/// reader->Update(), with VTK's errors and the exceptions it lets through (a failed allocation,
/// std::length_error from corrupt compressed blocks) turned into stab::Exception.
void update(vtkAlgorithm* reader, const VtkMessageCapture& capture, const std::filesystem::path& file) {
    try {
        reader->Update();
    } catch (const std::bad_alloc&) {
        fail(file, "out of memory while reading (does the header declare absurd counts?)");
    } catch (const std::exception& e) {  // VTK throws std::length_error on some corrupt data
        fail(file, std::string("cannot read (corrupt file?): VTK failed with ") + e.what());
    }
    if (capture.has_error())
        fail(file, "cannot read (truncated or corrupt file?): " + capture.first_error());
}

}  // namespace

TetMesh read_vtk_xml(const std::filesystem::path& file) {
    check_input_file(file);
    auto reader = vtkSmartPointer<vtkXMLUnstructuredGridReader>::New();
    VtkMessageCapture capture(reader);
    const std::string name = file.string();
    if (!reader->CanReadFile(name.c_str()))
        fail(file, "not a VTK XML UnstructuredGrid file (.vtu)");
    const auto strings = guard_vtu(file);
    if (strings.empty()) {
        reader->SetFileName(name.c_str());
    } else {  // the same bytes with each String array blanked, read from memory
        std::string text = read_file(file);
        for (const auto& [begin, end] : strings)
            std::fill(text.begin() + static_cast<std::ptrdiff_t>(begin),
                      text.begin() + static_cast<std::ptrdiff_t>(end), ' ');
        reader->ReadFromInputStringOn();
        reader->SetInputString(text);
    }
    update(reader, capture, file);
    return from_grid(file, reader->GetOutput());
}

TetMesh read_vtk_legacy(const std::filesystem::path& file) {
    check_input_file(file);
    auto reader = vtkSmartPointer<vtkUnstructuredGridReader>::New();
    VtkMessageCapture capture(reader);
    const std::string name = file.string();
    reader->SetFileName(name.c_str());
    if (!reader->IsFileUnstructuredGrid())
        fail(file, "not a legacy VTK UNSTRUCTURED_GRID file (.vtk)" +
                       (capture.has_error() ? ": " + capture.first_error() : std::string()));
    guard_legacy_vtk(file);
    reader->ReadAllScalarsOn();
    reader->ReadAllFieldsOn();
    update(reader, capture, file);
    return from_grid(file, reader->GetOutput());
}

}  // namespace stab::mesh::detail
