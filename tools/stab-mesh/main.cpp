// stab-mesh: makes tetrahedral meshes with known shapes, for samples, tests and benchmarks.
//
//   stab-mesh wedges wedge_stack.msh [--edge-ratio 19] [--edge 1]   # the paper's stack of wedges
//   stab-mesh cube cube.msh [--n 10] [--size 1]                      # 6 n³ congruent Kuhn tets
//   stab-mesh box box.msh --cells 20 4 4 --cell 0.05                 # a beam of Kuhn tets
//
// Writes Gmsh ASCII 2.2 (.msh), which every stab tool reads, atomically.

#include <boost/program_options.hpp>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "../common/terminal.hpp"
#include "stab/bake/generate.hpp"
#include "stab/config.hpp"
#include "stab/core/error.hpp"

namespace po = boost::program_options;
namespace fs = std::filesystem;
using namespace stab;

namespace {

void write_msh(const fs::path& out, const TetMesh& m) {
    if (out.extension() != ".msh") throw Error(out.string() + ": stab-mesh writes Gmsh .msh files; name the output *.msh");
    const fs::path tmp = out.string() + ".tmp";
    {
        std::ofstream os(tmp);
        if (!os) throw Error(out.string() + ": cannot write (is the folder there and writable?)");
        os.precision(17);
        os << "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n" << m.points.size() << '\n';
        for (std::size_t i = 0; i < m.points.size(); ++i)
            os << i + 1 << ' ' << m.points[i][0] << ' ' << m.points[i][1] << ' ' << m.points[i][2] << '\n';
        os << "$EndNodes\n$Elements\n" << m.tets.size() << '\n';
        for (std::size_t t = 0; t < m.tets.size(); ++t)
            os << t + 1 << " 4 2 1 1 " << m.tets[t][0] + 1 << ' ' << m.tets[t][1] + 1 << ' ' << m.tets[t][2] + 1 << ' '
               << m.tets[t][3] + 1 << '\n';
        os << "$EndElements\n";
        if (!os) {
            std::error_code ec;
            fs::remove(tmp, ec);
            throw Error(out.string() + ": write failed");
        }
    }
    std::error_code ec;
    fs::rename(tmp, out, ec);
    if (ec) {
        fs::remove(tmp, ec);
        throw Error(out.string() + ": cannot replace the file: " + ec.message());
    }
}

int run(int argc, char** argv) {
    po::options_description opts("Options");
    opts.add_options()("help,h", "show this help")("version", "show the version")(
        "edge-ratio", po::value<double>()->default_value(19.0), "wedges: longest / short edge")(
        "edge", po::value<double>()->default_value(1.0), "wedges: long edge length, m")(
        "n", po::value<int>()->default_value(10), "cube: cells per axis")(
        "size", po::value<double>()->default_value(1.0), "cube: side length, m")(
        "cells", po::value<std::vector<int>>()->multitoken(), "box: cells along x y z")(
        "cell", po::value<double>()->default_value(0.1), "box: cell edge, m");
    po::options_description hidden;
    hidden.add_options()("kind", po::value<std::string>())("output", po::value<std::string>());
    po::positional_options_description pos;
    pos.add("kind", 1).add("output", 1);
    po::options_description all;
    all.add(opts).add(hidden);
    po::variables_map vm;
    try {
        po::store(po::command_line_parser(argc, argv).options(all).positional(pos).run(), vm);
        po::notify(vm);
    } catch (const po::error& e) {
        std::cerr << "stab-mesh: " << e.what() << " (see stab-mesh --help)\n";
        return tools::exit_usage;
    }
    if (vm.count("help")) {
        std::cout << "usage: stab-mesh (wedges | cube | box) output.msh [options]\n"
                     "Makes tetrahedral meshes of known shape (Gmsh ASCII 2.2).\n\n"
                  << opts << '\n';
        return tools::exit_ok;
    }
    if (vm.count("version")) {
        std::cout << "stab-mesh " << STAB_VERSION << '\n';
        return tools::exit_ok;
    }
    if (!vm.count("kind") || !vm.count("output")) {
        std::cerr << "stab-mesh: need a kind (wedges, cube, box) and an output file (see stab-mesh --help)\n";
        return tools::exit_usage;
    }
    const std::string kind = vm["kind"].as<std::string>();
    TetMesh mesh;
    if (kind == "wedges") {
        mesh = bake::wedge_stack(vm["edge-ratio"].as<double>(), vm["edge"].as<double>());
    } else if (kind == "cube") {
        mesh = bake::cube_mesh(vm["n"].as<int>(), vm["size"].as<double>());
    } else if (kind == "box") {
        if (!vm.count("cells") || vm["cells"].as<std::vector<int>>().size() != 3) {
            std::cerr << "stab-mesh: box needs --cells nx ny nz\n";
            return tools::exit_usage;
        }
        const auto c = vm["cells"].as<std::vector<int>>();
        mesh = bake::box_mesh(c[0], c[1], c[2], vm["cell"].as<double>());
    } else {
        std::cerr << "stab-mesh: unknown kind '" << kind << "' (wedges, cube, box)\n";
        return tools::exit_usage;
    }
    const fs::path out = vm["output"].as<std::string>();
    write_msh(out, mesh);
    std::cout << "stab-mesh: wrote " << out.string() << " (" << mesh.tets.size() << " tets, " << mesh.points.size()
              << " nodes)\n";
    return tools::exit_ok;
}

}  // namespace

int main(int argc, char** argv) {
    try {
        return run(argc, argv);
    } catch (const std::exception& e) {
        std::cerr << "stab-mesh: error: " << e.what() << '\n';
        return tools::exit_failure;
    }
}
