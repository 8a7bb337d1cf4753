// SPDX-License-Identifier: MIT
#pragma once
// The cube of mesh_files.hpp as a VTK grid (8 points, 6 tets), for the tests that have VTK
// write it in one of its formats.
#include <vtkNew.h>
#include <vtkPoints.h>
#include <vtkSmartPointer.h>
#include <vtkUnstructuredGrid.h>

#include "mesh_files.hpp"

namespace stab::test {

inline vtkSmartPointer<vtkUnstructuredGrid> vtk_cube_grid() {
    vtkNew<vtkPoints> points;
    points->SetDataTypeToDouble();
    for (int i = 0; i < 8; ++i) {
        const auto p = cube_point(i);
        points->InsertNextPoint(p[0], p[1], p[2]);
    }
    auto grid = vtkSmartPointer<vtkUnstructuredGrid>::New();
    grid->SetPoints(points);
    for (const auto& t : cube_tets()) {
        const vtkIdType ids[4] = {t[0], t[1], t[2], t[3]};
        grid->InsertNextCell(VTK_TETRA, 4, ids);
    }
    return grid;
}

}  // namespace stab::test
