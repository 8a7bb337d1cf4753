// SPDX-License-Identifier: MIT
// CGAL Mesh_3 for stab-mesh: the only translation unit of the project that includes Mesh_3.
//
// Every domain goes through mesh_domain<Domain>(): criteria from MeshOptions (metres, divided
// by the scale into the input's units), make_mesh_3 with or without sliver exudation and
// perturbation, then the cells of the complex out as a compact, positively oriented TetMesh.
// Determinism: sequential meshing, CGAL's default random generator and the domain's own
// generator seeded from MeshOptions::seed, no time limits on the optimisers.

#include "cgal_mesh.hpp"

#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Image_3.h>
#include <CGAL/Labeled_mesh_domain_3.h>
#include <CGAL/Mesh_complex_3_in_triangulation_3.h>
#include <CGAL/Mesh_criteria_3.h>
#include <CGAL/Mesh_triangulation_3.h>
#include <CGAL/Polyhedral_mesh_domain_3.h>
#include <CGAL/Random.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/boost/graph/IO/polygon_mesh_io.h>
#include <CGAL/boost/graph/helpers.h>
#include <CGAL/make_mesh_3.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <sstream>
#include <unordered_map>

#include "stab/core/error.hpp"

namespace stab::tools::cgal {
namespace {

namespace fs = std::filesystem;
using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = K::Point_3;
using LabeledDomain = CGAL::Labeled_mesh_domain_3<K>;
using SurfaceMesh = CGAL::Surface_mesh<Point>;
using SurfaceDomain = CGAL::Polyhedral_mesh_domain_3<SurfaceMesh, K>;

/// Axis-aligned box of the domain in input units, for the default sizes.
struct Box {
    std::array<double, 3> lo{}, hi{};
    double diagonal() const {
        return std::sqrt((hi[0] - lo[0]) * (hi[0] - lo[0]) + (hi[1] - lo[1]) * (hi[1] - lo[1]) +
                         (hi[2] - lo[2]) * (hi[2] - lo[2]));
    }
};

/// A bound on how many mesh sizes fit across the domain before the mesher would run for hours.
constexpr double max_sizes_across = 2000;

void require_file(const fs::path& file) {
    std::error_code ec;
    if (!fs::exists(file, ec))
        throw Exception(file.string() + ": no such file");
    if (!fs::is_regular_file(file, ec))
        throw Exception(file.string() + ": not a regular file");
}

template <class Domain>
TetMesh mesh_domain(const Domain& domain, const Box& box, const std::string& source, const MeshOptions& o,
                    double scale, MeshReport& report) {
    using Tr = typename CGAL::Mesh_triangulation_3<Domain, CGAL::Default, CGAL::Sequential_tag>::type;
    using C3t3 = CGAL::Mesh_complex_3_in_triangulation_3<Tr>;
    using Criteria = CGAL::Mesh_criteria_3<Tr>;
    using FacetCriteria = typename Criteria::Facet_criteria;
    using CellCriteria = typename Criteria::Cell_criteria;

    // Effective sizes in metres, then in input units.
    report.scale = scale;
    report.cell_size = o.cell_size > 0 ? o.cell_size : box.diagonal() * scale / 20;
    report.facet_size = o.facet_size > 0 ? o.facet_size : report.cell_size;
    report.facet_distance = o.facet_distance > 0 ? o.facet_distance : report.cell_size / 8;
    const double diag_m = box.diagonal() * scale;
    if (!(diag_m > 0))
        throw Exception(source + ": the domain is empty (a zero-size bounding box)");
    if (diag_m / std::min(report.cell_size, report.facet_size) > max_sizes_across) {
        std::ostringstream msg;
        msg << source << ": a cell or facet size of " << std::min(report.cell_size, report.facet_size)
            << " m is too small for a domain of diagonal " << diag_m << " m (more than " << max_sizes_across
            << " sizes across); give a larger --cell-size / --facet-size";
        throw Exception(msg.str());
    }

    const FacetCriteria facet(o.facet_angle, report.facet_size / scale, report.facet_distance / scale);
    const CellCriteria cell(o.cell_radius_edge_ratio, report.cell_size / scale);
    const Criteria criteria(facet, cell);

    // Mesh_3's initial points and the perturber draw from CGAL's default generator. Without an
    // explicit time limit, make_mesh_3 limits perturbation and exudation to the refinement's wall
    // time, which makes the result depend on the machine's load: 0 means no limit. The
    // perturber's target angle bounds its work instead (CGAL's own target is 12 degrees).
    CGAL::get_default_random() = CGAL::Random(o.seed);
    namespace p = CGAL::parameters;
    const auto t0 = std::chrono::steady_clock::now();
    const C3t3 c3t3 = CGAL::make_mesh_3<C3t3>(
        domain, criteria,
        o.slivers ? p::perturb(p::time_limit = 0.0, p::sliver_bound = o.sliver_bound) : p::no_perturb(),
        o.slivers ? p::exude(p::time_limit = 0.0) : p::no_exude(), p::no_lloyd(), p::no_odt());
    report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    report.triangulation_vertices = c3t3.triangulation().number_of_vertices();
    report.surface_facets = c3t3.number_of_facets_in_complex();

    TetMesh mesh;
    mesh.source = source;
    std::unordered_map<const void*, std::int32_t> index;
    index.reserve(2 * c3t3.number_of_cells_in_complex());
    mesh.tets.reserve(c3t3.number_of_cells_in_complex());
    for (auto c = c3t3.cells_in_complex_begin(); c != c3t3.cells_in_complex_end(); ++c) {
        std::array<std::int32_t, 4> tet{};
        for (int i = 0; i < 4; ++i) {
            const auto v = c->vertex(i);
            const auto [it, added] = index.try_emplace(&*v, static_cast<std::int32_t>(mesh.points.size()));
            if (added) {
                const auto& p = v->point().point();
                mesh.points.push_back({p.x() * scale, p.y() * scale, p.z() * scale});
            }
            tet[static_cast<std::size_t>(i)] = it->second;
        }
        // Orientation of the coordinates as written (scaling rounds them), decided exactly.
        const auto pt = [&](int i) {
            const auto& q = mesh.points[static_cast<std::size_t>(tet[static_cast<std::size_t>(i)])];
            return Point(q[0], q[1], q[2]);
        };
        const auto orient = CGAL::orientation(pt(0), pt(1), pt(2), pt(3));
        if (orient == CGAL::NEGATIVE) {
            std::swap(tet[2], tet[3]);
            ++report.reoriented;
        } else if (orient == CGAL::COPLANAR) {
            ++report.flat;
        }
        mesh.tets.push_back(tet);
    }
    if (mesh.tets.empty())
        throw Exception(
            source + ": the mesh has no tetrahedra (is the domain empty, or far smaller than --cell-size?)");
    return mesh;
}

double effective_scale(const MeshOptions& o, double default_scale) {
    return o.scale > 0 ? o.scale : default_scale;
}

// Implicit shapes: negative inside, in metres.
double sphere_fn(const Point& p, double r) {
    return (p.x() * p.x() + p.y() * p.y() + p.z() * p.z()) / (r * r) - 1;
}
double ellipsoid_fn(const Point& p, double a) {
    const double x = p.x() / a, y = p.y() / (0.75 * a), z = p.z() / (0.5 * a);
    return x * x + y * y + z * z - 1;
}
double torus_fn(const Point& p, double big) {
    const double small = big / 3;
    const double rho = std::sqrt(p.x() * p.x() + p.y() * p.y()) - big;
    return (rho * rho + p.z() * p.z()) / (small * small) - 1;
}

}  // namespace

std::string implicit_shape_names() { return "sphere, ellipsoid, torus"; }

bool is_implicit_shape(const std::string& shape) {
    return shape == "sphere" || shape == "ellipsoid" || shape == "torus";
}

TetMesh mesh_image(const fs::path& file, const MeshOptions& options, MeshReport& report) {
    require_file(file);
    CGAL::Image_3 image;
    if (!image.read(file.string()) || !image.is_valid() || image.image()->data == nullptr)
        throw Exception(file.string() + ": not an image CGAL can read (.inr, .inr.gz, .hdr/.img, .pgm ...)");
    const _image* im = image.image();
    if (im->vdim != 1)
        throw Exception(file.string() + ": a vector image (" + std::to_string(im->vdim) +
                        " values per voxel); need one label per voxel");
    if (image.xdim() == 0 || image.ydim() == 0 || image.zdim() == 0)
        throw Exception(file.string() + ": the image has no voxels");

    // The box of the non-zero voxels (a voxel is non-zero when any of its bytes is).
    const std::size_t wdim = im->wdim;
    const auto* bytes = static_cast<const unsigned char*>(im->data);
    std::array<std::size_t, 3> lo{std::numeric_limits<std::size_t>::max(),
                                  std::numeric_limits<std::size_t>::max(),
                                  std::numeric_limits<std::size_t>::max()};
    std::array<std::size_t, 3> hi{0, 0, 0};
    std::size_t inside = 0;
    for (std::size_t k = 0, n = 0; k < image.zdim(); ++k)
        for (std::size_t j = 0; j < image.ydim(); ++j)
            for (std::size_t i = 0; i < image.xdim(); ++i, ++n) {
                const unsigned char* v = bytes + n * wdim;
                if (std::none_of(v, v + wdim, [](unsigned char b) { return b != 0; }))
                    continue;
                ++inside;
                const std::array<std::size_t, 3> ijk{i, j, k};
                for (int a = 0; a < 3; ++a) {
                    lo[static_cast<std::size_t>(a)] =
                        std::min(lo[static_cast<std::size_t>(a)], ijk[static_cast<std::size_t>(a)]);
                    hi[static_cast<std::size_t>(a)] =
                        std::max(hi[static_cast<std::size_t>(a)], ijk[static_cast<std::size_t>(a)]);
                }
            }
    if (inside == 0)
        throw Exception(file.string() + ": every voxel is 0: the image labels nothing to mesh");
    const std::array<double, 3> vox{image.vx(), image.vy(), image.vz()};
    const std::array<double, 3> origin{image.tx(), image.ty(), image.tz()};
    Box box;
    for (std::size_t a = 0; a < 3; ++a) {
        box.lo[a] = origin[a] + static_cast<double>(lo[a]) * vox[a];
        box.hi[a] = origin[a] + static_cast<double>(hi[a] + 1) * vox[a];
    }

    CGAL::Random rng(options.seed);
    namespace p = CGAL::parameters;
    const LabeledDomain domain = LabeledDomain::create_labeled_image_mesh_domain(
        image, p::relative_error_bound = 1e-6, p::p_rng = &rng,
        p::image_values_to_subdomain_indices = [](int label) { return label != 0 ? 1 : 0; });
    return mesh_domain(domain, box, file.string(), options, effective_scale(options, 1e-3), report);
}

TetMesh mesh_implicit(const std::string& shape, double size, const MeshOptions& options, MeshReport& report) {
    if (!(size > 0) || !std::isfinite(size))
        throw Exception("implicit " + shape + ": the size must be positive");
    std::function<double(const Point&)> fn;
    Box box;
    double bound = 0;  // radius of a sphere that holds the shape with room to spare
    if (shape == "sphere") {
        fn = [size](const Point& q) { return sphere_fn(q, size); };
        box = {{-size, -size, -size}, {size, size, size}};
        bound = 1.2 * size;
    } else if (shape == "ellipsoid") {
        fn = [size](const Point& q) { return ellipsoid_fn(q, size); };
        box = {{-size, -0.75 * size, -0.5 * size}, {size, 0.75 * size, 0.5 * size}};
        bound = 1.2 * size;
    } else if (shape == "torus") {
        fn = [size](const Point& q) { return torus_fn(q, size); };
        const double outer = size * 4 / 3;
        box = {{-outer, -outer, -size / 3}, {outer, outer, size / 3}};
        bound = 1.5 * size;
    } else {
        throw Exception("unknown implicit shape '" + shape + "' (" + implicit_shape_names() + ")");
    }
    CGAL::Random rng(options.seed);
    namespace p = CGAL::parameters;
    const LabeledDomain domain = LabeledDomain::create_implicit_mesh_domain(
        fn, K::Sphere_3(CGAL::ORIGIN, bound * bound), p::relative_error_bound = 1e-6, p::p_rng = &rng);
    return mesh_domain(domain, box, "implicit " + shape, options, 1.0, report);
}

TetMesh mesh_surface(const fs::path& file, const MeshOptions& options, MeshReport& report) {
    require_file(file);
    SurfaceMesh surface;
    if (!CGAL::IO::read_polygon_mesh(file.string(), surface) || surface.is_empty())
        throw Exception(file.string() +
                        ": not a surface mesh CGAL can read (.off, .obj, .ply, .stl; a polygon soup "
                        "or a non-manifold surface is refused)");
    if (!CGAL::is_triangle_mesh(surface))
        throw Exception(file.string() + ": the surface has non-triangular faces; triangulate it first");
    if (!CGAL::is_closed(surface))
        throw Exception(file.string() + ": the surface has holes (border edges); it must be closed");
    Box box{{std::numeric_limits<double>::max(), std::numeric_limits<double>::max(),
             std::numeric_limits<double>::max()},
            {std::numeric_limits<double>::lowest(), std::numeric_limits<double>::lowest(),
             std::numeric_limits<double>::lowest()}};
    for (const auto v : surface.vertices()) {
        const Point& q = surface.point(v);
        for (std::size_t a = 0; a < 3; ++a) {
            box.lo[a] = std::min(box.lo[a], q[static_cast<int>(a)]);
            box.hi[a] = std::max(box.hi[a], q[static_cast<int>(a)]);
        }
    }
    CGAL::Random rng(options.seed);
    const SurfaceDomain domain(surface, &rng);
    return mesh_domain(domain, box, file.string(), options, effective_scale(options, 1.0), report);
}

}  // namespace stab::tools::cgal
