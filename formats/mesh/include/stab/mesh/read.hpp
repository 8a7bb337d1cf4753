// SPDX-License-Identifier: MIT
#pragma once
/// Mesh readers: every supported file format to one TetMesh.
///
/// Why one entry point: the tools take whatever mesh a user has, so read_mesh() dispatches on
/// the extension and every reader reports failures the same way: a stab::Exception whose message
/// starts with the file name, then the line (text formats) or the cell / point index (VTK
/// files), then what is wrong, e.g. `liver.msh:1207: element 88 refers to node tag 9001, which
/// $Nodes does not define`. The readers check the syntax and the index ranges only; geometric
/// validation (volumes, orientation, duplicates) belongs to the bake (libstab/bake/validate).
///
/// Formats (docs/mesh-formats.md has the details):
///  - `.vtu` VTK XML unstructured grid, `.vtk` legacy VTK unstructured grid (only when built
///    with STAB_WITH_VTK); a point array `fixed` becomes TetMesh::fixed;
///  - `.msh` Gmsh ASCII 2.2 and 4.1 (binary files are refused);
///  - `.node` / `.ele` TetGen (either file names the pair);
///  - `.mesh` Medit ASCII.
/// Only linear tetrahedra are accepted; lower-dimensional elements (points, lines, triangles,
/// quadrilaterals) are skipped with an info message through stab::log.

#include <filesystem>
#include <string>
#include <vector>

#include "stab/core/types.hpp"

namespace stab::mesh {

/// Read the tetrahedral mesh in `file`, choosing the reader by the (case-insensitive)
/// extension. The result has 0-based indices, `source` set to `file`, and `fixed` either
/// empty or #points long. Throws stab::Exception (file, line or index, what is wrong) on a missing,
/// unreadable or malformed file, on an unsupported extension and on non-tetrahedral cells.
TetMesh read_mesh(const std::filesystem::path& file);

/// Extensions read_mesh() accepts in this build, lower case with the dot (".msh", ...).
std::vector<std::string> supported_mesh_extensions();

}  // namespace stab::mesh
