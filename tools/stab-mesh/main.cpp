// SPDX-License-Identifier: MIT
// stab-mesh: makes tetrahedral meshes, for samples, tests and benchmarks.
//
//   stab-mesh wedges wedge_stack.msh [--edge-ratio 19] [--edge 1]   # the paper's stack of wedges
//   stab-mesh cube cube.msh [--n 10] [--size 1]                      # 6 n³ congruent Kuhn tets
//   stab-mesh cut-cube cut_cube.msh [--n 6] [--size 1] [--plane "nx ny nz d"]  # a cube split by a plane
//   stab-mesh box box.msh --cells 20 4 4 --cell 0.05                 # a beam of Kuhn tets
// With CGAL (STAB_WITH_CGAL), Mesh_3 meshes of a domain (docs/stab-mesh.md):
//   stab-mesh image liver.inr.gz liver.msh --cell-size 0.012         # every non-zero label is inside
//   stab-mesh implicit sphere sphere.msh --size 0.1 --cell-size 0.02 # sphere, ellipsoid, torus
//   stab-mesh surface closed.off body.msh --cell-size 0.05 --slivers off
//
// Writes Gmsh ASCII 2.2 (.msh), which every stab tool reads, atomically.

#include <boost/program_options.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <numbers>
#include <sstream>

#include "../common/terminal.hpp"
#include "stab/bake/generate.hpp"
#include "stab/config.hpp"
#include "stab/core/error.hpp"
#include "stab/element/element.hpp"
#if STAB_MESH_WITH_CGAL
#include "cgal_mesh.hpp"
#endif

namespace po = boost::program_options;
#if STAB_MESH_WITH_CGAL
namespace cgal = stab::tools::cgal;
#endif
namespace fs = std::filesystem;
using namespace stab;

namespace {

void write_msh(const fs::path& out, const TetMesh& m) {
    if (out.extension() != ".msh")
        throw Exception(out.string() + ": stab-mesh writes Gmsh .msh files; name the output *.msh");
    const fs::path tmp = out.string() + ".tmp";
    {
        std::ofstream os(tmp);
        if (!os)
            throw Exception(out.string() + ": cannot write (is the folder there and writable?)");
        os.precision(17);
        os << "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n" << m.points.size() << '\n';
        for (std::size_t i = 0; i < m.points.size(); ++i)
            os << i + 1 << ' ' << m.points[i][0] << ' ' << m.points[i][1] << ' ' << m.points[i][2] << '\n';
        os << "$EndNodes\n$Elements\n" << m.tets.size() << '\n';
        for (std::size_t t = 0; t < m.tets.size(); ++t)
            os << t + 1 << " 4 2 1 1 " << m.tets[t][0] + 1 << ' ' << m.tets[t][1] + 1 << ' '
               << m.tets[t][2] + 1 << ' ' << m.tets[t][3] + 1 << '\n';
        os << "$EndElements\n";
        if (!os) {
            std::error_code ec;
            fs::remove(tmp, ec);
            throw Exception(out.string() + ": write failed");
        }
    }
    std::error_code ec;
    fs::rename(tmp, out, ec);
    if (ec) {
        fs::remove(tmp, ec);
        throw Exception(out.string() + ": cannot replace the file: " + ec.message());
    }
}

bool is_cgal_kind(const std::string& kind) {
    return kind == "image" || kind == "implicit" || kind == "surface";
}

#if STAB_MESH_WITH_CGAL
double positive(const po::variables_map& vm, const char* name) {
    if (!vm.count(name))
        return 0;
    const double v = vm[name].as<double>();
    if (!std::isfinite(v) || !(v > 0))
        throw tools::UsageError("--" + std::string(name) + " must be a positive number of metres");
    return v;
}

cgal::MeshOptions mesh_options(const po::variables_map& vm, const std::string& kind) {
    cgal::MeshOptions o;
    o.cell_size = positive(vm, "cell-size");
    o.facet_size = positive(vm, "facet-size");
    o.facet_distance = positive(vm, "facet-distance");
    o.facet_angle = vm["facet-angle"].as<double>();
    if (!(o.facet_angle > 0 && o.facet_angle <= 30))
        throw tools::UsageError("--facet-angle must be in (0, 30] degrees (Mesh_3 terminates only up to 30)");
    o.cell_radius_edge_ratio = vm["cell-radius-edge-ratio"].as<double>();
    if (!(o.cell_radius_edge_ratio >= 2) || !std::isfinite(o.cell_radius_edge_ratio))
        throw tools::UsageError(
            "--cell-radius-edge-ratio must be at least 2 (Mesh_3 terminates only from 2 on)");
    const std::string slivers = vm["slivers"].as<std::string>();
    if (slivers != "on" && slivers != "off")
        throw tools::UsageError("--slivers takes on or off, not '" + slivers + "'");
    o.slivers = slivers == "on";
    o.sliver_bound = vm["sliver-bound"].as<double>();
    if (!(o.sliver_bound > 0 && o.sliver_bound < 90))
        throw tools::UsageError("--sliver-bound must be in (0, 90) degrees");
    const long long seed = vm["seed"].as<long long>();
    if (seed < 0 || seed > 0xffffffffLL)
        throw tools::UsageError("--seed must be in 0 .. 4294967295");
    o.seed = static_cast<unsigned>(seed);
    if (vm.count("scale")) {
        if (kind == "implicit")
            throw tools::UsageError(
                "--scale applies to image and surface inputs; give an implicit shape's --size in metres");
        o.scale = vm["scale"].as<double>();
        if (!(o.scale > 0) || !std::isfinite(o.scale))
            throw tools::UsageError("--scale must be a positive factor (metres per input unit)");
    }
    return o;
}

std::string format_number(double v) {
    std::ostringstream os;
    os << v;
    return os.str();
}

void report_cgal(const std::string& what, const cgal::MeshOptions& o, const cgal::MeshReport& r,
                 const TetMesh& m) {
    double lo = 180, hi = 0;
    for (const auto& t : m.tets) {
        element::Corners x;
        for (int c = 0; c < 4; ++c)
            for (int a = 0; a < 3; ++a)
                x(a, c) = m.points[static_cast<std::size_t>(t[static_cast<std::size_t>(c)])]
                                  [static_cast<std::size_t>(a)];
        const element::Geometry g = element::measure(x);
        lo = std::min(lo, g.min_dihedral * 180 / std::numbers::pi);
        hi = std::max(hi, g.max_dihedral * 180 / std::numbers::pi);
    }
    std::cout << "stab-mesh: " << what << ": cell size " << r.cell_size << " m, facet size " << r.facet_size
              << " m, facet distance " << r.facet_distance << " m, facet angle " << o.facet_angle
              << " deg, radius-edge ratio " << o.cell_radius_edge_ratio << ", slivers "
              << (o.slivers ? "on (perturb to " + format_number(o.sliver_bound) + " deg, exude)"
                            : std::string("off"))
              << ", seed " << o.seed << ", scale " << r.scale << " m/unit\n"
              << "stab-mesh: meshed in " << r.seconds << " s: " << m.tets.size() << " tets, "
              << m.points.size() << " nodes, " << r.surface_facets << " surface facets; dihedral angles "
              << lo << " .. " << hi << " deg\n";
    if (r.reoriented)
        std::cout << "stab-mesh: " << r.reoriented << " tets reoriented to positive\n";
    if (r.flat)
        std::cerr << "stab-mesh: warning: " << r.flat
                  << " tets have exactly coplanar corners; stab-prep will refuse them\n";
}
#endif

/// stab-mesh's options: its own, Mesh_3's, and the positional kind and files.
struct Options {
    po::options_description opts{"Options"};
    po::options_description cgal_opts{"Mesh_3 options (image, implicit, surface)"};
    po::options_description all;
    po::positional_options_description pos;
};

void describe_options(Options& o) {
    auto& opts = o.opts;
    auto& cgal_opts = o.cgal_opts;
    opts.add_options()("help,h", "show this help")("version", "show the version")(
        "edge-ratio", po::value<double>()->default_value(19.0), "wedges: longest / short edge")(
        "edge", po::value<double>()->default_value(1.0), "wedges: long edge length, m")(
        "n", po::value<int>(), "cube, cut-cube: cells per axis (default: 10 for cube, 6 for cut-cube)")(
        "size", po::value<double>()->default_value(1.0),
        "cube, cut-cube: side length; implicit: sphere radius, ellipsoid's longest semi-axis, torus major "
        "radius; m")("cells", po::value<std::vector<int>>()->multitoken(), "box: cells along x y z")(
        "cell", po::value<double>()->default_value(0.1, "0.1"), "box: cell edge, m")(
        "plane", po::value<std::string>(),
        "cut-cube: the plane nx*x + ny*y + nz*z = d as \"nx ny nz d\" (default: \"0.061 0.037 1 0.5607\" "
        "times the size for d)");
    cgal_opts.add_options()("cell-size", po::value<double>(),
                            "upper bound on tet circumradius, m (default: bbox diagonal / 20)")(
        "facet-size", po::value<double>(), "upper bound on surface facet radius, m (default: cell size)")(
        "facet-distance", po::value<double>(), "surface approximation bound, m (default: cell size / 8)")(
        "facet-angle", po::value<double>()->default_value(25.0),
        "lower bound on surface facet angles, degrees")(
        "cell-radius-edge-ratio", po::value<double>()->default_value(3.0),
        "bound on circumradius / shortest edge")("slivers", po::value<std::string>()->default_value("on"),
                                                 "on: perturb and exude slivers; off: keep them")(
        "sliver-bound", po::value<double>()->default_value(10.0),
        "slivers on: dihedral angle the perturber aims for, degrees")(
        "seed", po::value<long long>()->default_value(0),
        "seed of Mesh_3's random generators (same seed, same file)")(
        "scale", po::value<double>(),
        "metres per input length unit (default: 0.001 for images, in mm; 1 for surfaces)");
    po::options_description hidden;
    hidden.add_options()("kind", po::value<std::string>())("args", po::value<std::vector<std::string>>());
    o.pos.add("kind", 1).add("args", -1);
    o.all.add(opts).add(cgal_opts).add(hidden);
}

/// cut-cube's plane: --plane "nx ny nz d", or the default plane with d scaled by the size.
std::array<double, 4> cut_cube_plane(const po::variables_map& vm, double size) {
    std::array<double, 4> plane = bake::default_cut_plane;
    plane[3] *= size;
    if (!vm.count("plane"))
        return plane;
    std::istringstream is(vm["plane"].as<std::string>());
    std::string extra;
    for (double& c : plane)
        if (!(is >> c) || !std::isfinite(c))
            throw tools::UsageError("--plane takes four numbers \"nx ny nz d\", not '" +
                                    vm["plane"].as<std::string>() + "'");
    if (is >> extra)
        throw tools::UsageError("--plane takes four numbers \"nx ny nz d\", not '" +
                                vm["plane"].as<std::string>() + "'");
    if (plane[0] == 0 && plane[1] == 0 && plane[2] == 0)
        throw tools::UsageError("--plane needs a non-zero normal");
    return plane;
}

int run(int argc, char** argv) {
    Options o;
    describe_options(o);
    const auto& opts = o.opts;
    const auto& cgal_opts = o.cgal_opts;
    po::variables_map vm;
    try {
        po::store(po::command_line_parser(argc, argv).options(o.all).positional(o.pos).run(), vm);
        po::notify(vm);
    } catch (const po::error& e) {
        std::cerr << "stab-mesh: " << e.what() << " (see stab-mesh --help)\n";
        return tools::exit_usage;
    }
    if (vm.count("help")) {
        std::cout << "usage: stab-mesh (wedges | cube | cut-cube | box) output.msh [options]\n"
                     "       stab-mesh image input.inr[.gz] output.msh [options]\n"
                     "       stab-mesh implicit (sphere | ellipsoid | torus) output.msh [options]\n"
                     "       stab-mesh surface input.off output.msh [options]\n"
                     "Makes tetrahedral meshes (Gmsh ASCII 2.2, metres); image, implicit and surface use "
                     "CGAL Mesh_3"
#if !STAB_MESH_WITH_CGAL
                     " (not in this build)"
#endif
                     ".\n\n"
                  << opts << '\n'
                  << cgal_opts << '\n';
        return tools::exit_ok;
    }
    if (vm.count("version")) {
        std::cout << "stab-mesh " << STAB_VERSION << '\n';
        return tools::exit_ok;
    }
    const std::vector<std::string> args =
        vm.count("args") ? vm["args"].as<std::vector<std::string>>() : std::vector<std::string>{};
    if (!vm.count("kind") || args.empty()) {
        std::cerr << "stab-mesh: need a kind (wedges, cube, cut-cube, box, image, implicit, surface) and an "
                     "output file (see stab-mesh --help)\n";
        return tools::exit_usage;
    }
    const std::string kind = vm["kind"].as<std::string>();
    const std::size_t want = is_cgal_kind(kind) ? 2 : 1;
    if (args.size() != want) {
        std::cerr << "stab-mesh: " << kind << " takes "
                  << (want == 2 ? "an input and an output file" : "one output file") << ", got "
                  << args.size() << " (see stab-mesh --help)\n";
        return tools::exit_usage;
    }
    const fs::path out = args.back();
    TetMesh mesh;
    if (kind == "wedges") {
        mesh = bake::wedge_stack(vm["edge-ratio"].as<double>(), vm["edge"].as<double>());
    } else if (kind == "cube") {
        mesh = bake::cube_mesh(vm.count("n") ? vm["n"].as<int>() : 10, vm["size"].as<double>());
    } else if (kind == "cut-cube") {
        const double size = vm["size"].as<double>();
        const auto plane = cut_cube_plane(vm, size);
        mesh = bake::cut_cube_mesh(vm.count("n") ? vm["n"].as<int>() : 6, size, plane);
    } else if (kind == "box") {
        if (!vm.count("cells") || vm["cells"].as<std::vector<int>>().size() != 3) {
            std::cerr << "stab-mesh: box needs --cells nx ny nz\n";
            return tools::exit_usage;
        }
        const auto c = vm["cells"].as<std::vector<int>>();
        mesh = bake::box_mesh(c[0], c[1], c[2], vm["cell"].as<double>());
    } else if (is_cgal_kind(kind)) {
#if STAB_MESH_WITH_CGAL
        if (out.extension() != ".msh")
            throw tools::UsageError(out.string() +
                                    ": stab-mesh writes Gmsh .msh files; name the output *.msh");
        const cgal::MeshOptions mo = mesh_options(vm, kind);
        cgal::MeshReport r;
        std::string what = kind + " " + args[0];
        if (kind == "image") {
            mesh = cgal::mesh_image(args[0], mo, r);
        } else if (kind == "implicit") {
            if (!cgal::is_implicit_shape(args[0]))
                throw tools::UsageError("unknown implicit shape '" + args[0] + "' (" +
                                        cgal::implicit_shape_names() + ")");
            std::ostringstream size;
            size << " (size " << vm["size"].as<double>() << " m)";
            what += size.str();
            mesh = cgal::mesh_implicit(args[0], vm["size"].as<double>(), mo, r);
        } else {
            mesh = cgal::mesh_surface(args[0], mo, r);
        }
        report_cgal(what, mo, r, mesh);
#else
        std::cerr << "stab-mesh: the kind '" << kind
                  << "' needs CGAL Mesh_3; this build has STAB_WITH_CGAL=OFF\n";
        return tools::exit_usage;
#endif
    } else {
        std::cerr << "stab-mesh: unknown kind '" << kind
                  << "' (wedges, cube, cut-cube, box, image, implicit, surface)\n";
        return tools::exit_usage;
    }
    write_msh(out, mesh);
    std::cout << "stab-mesh: wrote " << out.string() << " (" << mesh.tets.size() << " tets, "
              << mesh.points.size() << " nodes)\n";
    return tools::exit_ok;
}

}  // namespace

int main(int argc, char** argv) { return stab::tools::guarded_main("stab-mesh", run, argc, argv); }
