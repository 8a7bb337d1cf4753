// SPDX-License-Identifier: MIT
#pragma once
/// stab-mesh's CGAL Mesh_3 kinds: a labelled image, a built-in implicit function, a closed
/// triangle surface. All of CGAL lives in cgal_mesh.cpp (one slow translation unit); this header
/// is light so that main.cpp compiles fast.
///
/// Why the result is a plain TetMesh: the cells of the complex are all the tool writes. Nodes
/// are compacted (only vertices of cells in the complex, numbered by first use), every tet is
/// positively oriented (docs/shape-classes.md, decided with exact predicates on the written
/// coordinates) and coordinates are in metres. The meshing is sequential and every random
/// generator CGAL uses is seeded from `seed`, with no time limits on the optimisers, so the same
/// input and options give the same file on the same build.

#include <cstddef>
#include <filesystem>
#include <string>

#include "stab/core/types.hpp"

namespace stab::tools::cgal {

/// Mesh_3 criteria and switches. Lengths are in metres (the output's units); 0 for a size means
/// "choose from the domain's bounding box" (see docs/stab-mesh.md).
struct MeshOptions {
    double cell_size = 0;       ///< m, upper bound on a tet's circumradius; 0: bbox diagonal / 20
    double facet_size = 0;      ///< m, upper bound on a surface facet's Delaunay ball radius; 0: cell_size
    double facet_distance = 0;  ///< m, surface facet to surface distance bound; 0: cell_size / 8
    double facet_angle = 25;    ///< degrees, lower bound on surface facet angles (CGAL allows ≤ 30)
    double cell_radius_edge_ratio = 3;  ///< circumradius / shortest edge bound (≥ 2 is guaranteed to end)
    bool slivers = true;  ///< true: perturb and exude slivers; false: leave them (no_perturb, no_exude)
    double sliver_bound =
        10;             ///< degrees, the dihedral angle the perturber aims for (its work grows fast with it)
    unsigned seed = 0;  ///< seed of every random generator Mesh_3 uses
    double scale = 0;   ///< metres per input length unit; 0: 1e-3 for images (mm), 1 otherwise
};

/// What the mesher did, for the tool's report.
struct MeshReport {
    std::size_t triangulation_vertices = 0;  ///< vertices of the whole Delaunay triangulation
    std::size_t surface_facets = 0;          ///< boundary facets of the complex
    std::size_t reoriented = 0;              ///< tets written with two corners swapped to be positive
    std::size_t flat = 0;                    ///< tets whose written corners are exactly coplanar
    double scale = 1;                        ///< metres per input unit that was applied
    double cell_size = 0, facet_size = 0, facet_distance = 0;  ///< m, effective criteria
    double seconds = 0;                                        ///< wall time of make_mesh_3
};

/// Mesh the inside (every non-zero label, merged into one subdomain) of the 3D image `file`
/// (.inr, .inr.gz and the other formats CGAL's ImageIO reads). Throws stab::Exception naming the
/// file when it is missing, not an image, or has no non-zero voxel, and when the mesh is empty.
TetMesh mesh_image(const std::filesystem::path& file, const MeshOptions& options, MeshReport& report);

/// Built-in implicit shapes, with `size` in metres: sphere (radius), ellipsoid (semi-axes size,
/// 0.75 size, 0.5 size), torus (major radius size, minor radius size / 3), all centred at the
/// origin. Throws stab::Exception for an unknown name (implicit_shape_names() lists them).
TetMesh mesh_implicit(const std::string& shape, double size, const MeshOptions& options, MeshReport& report);

/// The names mesh_implicit() knows, comma-separated, for messages and --help.
std::string implicit_shape_names();

/// True when mesh_implicit() knows `shape`.
bool is_implicit_shape(const std::string& shape);

/// Mesh the inside of the closed triangle surface in `file` (.off, also .obj, .ply, .stl as
/// CGAL reads them). Throws stab::Exception naming the file when it is missing, unreadable, not
/// made of triangles, or not closed, and when the mesh is empty.
TetMesh mesh_surface(const std::filesystem::path& file, const MeshOptions& options, MeshReport& report);

}  // namespace stab::tools::cgal
