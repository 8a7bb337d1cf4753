// SPDX-License-Identifier: MIT
// stab-mesh's Mesh_3 kinds end to end: the written mesh reads back, validates (every tet
// positive, none flat), has the domain's volume; sliver removal raises the smallest dihedral
// angle; the same seed gives the same bytes; bad input exits 1 naming the file, bad options 2.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>

#include "run_tool.hpp"
#include "stab/bake/validate.hpp"
#include "stab/element/element.hpp"
#include "stab/mesh/read.hpp"

namespace fs = std::filesystem;

namespace {

constexpr double radius = 0.1;  // m
// Coarse but with a tight surface bound, so that the inscribed polyhedron's volume is close.
const std::string sphere_args = "--size 0.1 --cell-size 0.03 --facet-distance 0.0015";

stab::test::ToolRun mesh_tool(const std::string& args) { return stab::test::run_tool(STAB_MESH_EXE, args); }

std::string slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

struct Measures {
    double volume = 0;        ///< m³
    double min_dihedral = 0;  ///< degrees
};

Measures measure_mesh(const stab::TetMesh& m) {
    Measures r;
    r.min_dihedral = 180;
    for (const auto& t : m.tets) {
        stab::element::Corners x;
        for (int c = 0; c < 4; ++c)
            for (int a = 0; a < 3; ++a)
                x(a, c) = m.points[static_cast<std::size_t>(t[static_cast<std::size_t>(c)])]
                                  [static_cast<std::size_t>(a)];
        const auto g = stab::element::measure(x);
        r.volume += g.volume;
        r.min_dihedral = std::min(r.min_dihedral, g.min_dihedral * 180 / std::numbers::pi);
    }
    return r;
}

/// Reads `file` and validates it as stab-prep does (throws on any inverted or flat tet).
stab::TetMesh read_valid(const fs::path& file) {
    stab::TetMesh m = stab::mesh::read_mesh(file);
    const auto report = stab::bake::validate(m);
    EXPECT_EQ(report.reoriented, 0u);
    EXPECT_TRUE(report.warnings.empty()) << report.warnings.front();  // compact: no unused node
    return m;
}

/// A 3D INRIMAGE of n³ unsigned-char voxels of size `voxel`; `label(i, j, k)` gives each value.
template <class F>
void write_inr(const fs::path& file, int n, double voxel, F label) {
    std::ostringstream h;
    h << "#INRIMAGE-4#{\nXDIM=" << n << "\nYDIM=" << n << "\nZDIM=" << n
      << "\nVDIM=1\nTYPE=unsigned fixed\nPIXSIZE=8 bits\nSCALE=2**0\nCPU=decm\nVX=" << voxel
      << "\nVY=" << voxel << "\nVZ=" << voxel << "\n";
    std::string header = h.str();
    header.append(256 - 4 - header.size(), '\n');
    header += "##}\n";
    std::ofstream os(file, std::ios::binary);
    os << header;
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i)
                os.put(static_cast<char>(label(i, j, k)));
}

class StabMesh : public stab::test::TempDirTest {};

TEST_F(StabMesh, ImplicitSphereIsValidAndHasTheSphereVolume) {
    const fs::path out = dir() / "sphere.msh";
    const auto r = mesh_tool("implicit sphere '" + out.string() + "' " + sphere_args);
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.out.find("tets"), std::string::npos) << r.out;
    ASSERT_TRUE(fs::exists(out));
    EXPECT_FALSE(fs::exists(out.string() + ".tmp"));
    const stab::TetMesh m = read_valid(out);
    EXPECT_GT(m.tets.size(), 50u);
    const double exact = 4.0 / 3.0 * std::numbers::pi * radius * radius * radius;
    const Measures g = measure_mesh(m);
    EXPECT_NEAR(g.volume / exact, 1.0, 0.04) << "volume " << g.volume << " m³";
    for (const auto& p : m.points)
        EXPECT_LE(std::hypot(p[0], p[1], p[2]), radius * 1.001);
}

TEST_F(StabMesh, SliverRemovalRaisesTheSmallestDihedralAngle) {
    const fs::path on = dir() / "on.msh", off = dir() / "off.msh";
    ASSERT_EQ(mesh_tool("implicit sphere '" + on.string() + "' " + sphere_args + " --slivers on").status, 0);
    ASSERT_EQ(mesh_tool("implicit sphere '" + off.string() + "' " + sphere_args + " --slivers off").status,
              0);
    const double with_removal = measure_mesh(read_valid(on)).min_dihedral;
    const double without = measure_mesh(read_valid(off)).min_dihedral;
    EXPECT_GE(with_removal, without);
    EXPECT_GT(with_removal, 5.0);  // exudation leaves no near-flat sliver
}

TEST_F(StabMesh, SameSeedGivesTheSameBytes) {
    const fs::path a = dir() / "a.msh", b = dir() / "b.msh";
    ASSERT_EQ(mesh_tool("implicit torus '" + a.string() + "' --size 0.1 --cell-size 0.03 --seed 7").status,
              0);
    ASSERT_EQ(mesh_tool("implicit torus '" + b.string() + "' --size 0.1 --cell-size 0.03 --seed 7").status,
              0);
    const std::string ta = slurp(a), tb = slurp(b);
    EXPECT_FALSE(ta.empty());
    EXPECT_TRUE(ta == tb) << "two runs with seed 7 wrote different files";
}

TEST_F(StabMesh, LabelledImageInMillimetresBecomesMetres) {
    // A 12 mm cube of label 3 inside a 20³ image of 1 mm voxels: every non-zero label is inside.
    const fs::path img = dir() / "cube.inr", out = dir() / "cube.msh";
    write_inr(img, 20, 1.0, [](int i, int j, int k) {
        return (i >= 4 && i < 16 && j >= 4 && j < 16 && k >= 4 && k < 16) ? 3 : 0;
    });
    const auto r = mesh_tool("image '" + img.string() + "' '" + out.string() + "' --cell-size 0.004");
    ASSERT_EQ(r.status, 0) << r.err;
    const stab::TetMesh m = read_valid(out);
    const double v = measure_mesh(m).volume;
    EXPECT_GT(v, 0.6 * 0.012 * 0.012 * 0.012);  // Mesh_3 rounds the cube's edges: a little less
    EXPECT_LT(v, 1.3 * 0.012 * 0.012 * 0.012);
}

TEST_F(StabMesh, ClosedSurfaceIsMeshed) {
    // An octahedron |x| + |y| + |z| <= 1 (volume 4/3), outward triangles.
    const fs::path off = dir() / "octahedron.off", out = dir() / "octahedron.msh";
    std::ofstream(off) << "OFF\n6 8 0\n1 0 0\n-1 0 0\n0 1 0\n0 -1 0\n0 0 1\n0 0 -1\n"
                          "3 0 2 4\n3 2 1 4\n3 1 3 4\n3 3 0 4\n3 2 0 5\n3 1 2 5\n3 3 1 5\n3 0 3 5\n";
    const auto r = mesh_tool("surface '" + off.string() + "' '" + out.string() + "' --cell-size 0.25");
    ASSERT_EQ(r.status, 0) << r.err;
    const double v = measure_mesh(read_valid(out)).volume;
    EXPECT_GT(v, 0.8 * 4.0 / 3.0);
    EXPECT_LT(v, 1.01 * 4.0 / 3.0);
}

TEST_F(StabMesh, BadInputExitsOneNamingTheFile) {
    const fs::path out = dir() / "out.msh";
    const fs::path missing = dir() / "no_such_liver.inr.gz";
    auto r = mesh_tool("image '" + missing.string() + "' '" + out.string() + "'");
    EXPECT_EQ(r.status, 1) << r.err;
    EXPECT_NE(r.err.find("no_such_liver.inr.gz"), std::string::npos) << r.err;

    const fs::path garbage = dir() / "garbage.off";
    std::ofstream(garbage) << "this is not an OFF file\n1 2 3\n";
    r = mesh_tool("surface '" + garbage.string() + "' '" + out.string() + "'");
    EXPECT_EQ(r.status, 1) << r.err;
    EXPECT_NE(r.err.find("garbage.off"), std::string::npos) << r.err;

    const fs::path not_image = dir() / "text.inr";
    std::ofstream(not_image) << "hello\n";
    r = mesh_tool("image '" + not_image.string() + "' '" + out.string() + "'");
    EXPECT_EQ(r.status, 1) << r.err;
    EXPECT_NE(r.err.find("text.inr"), std::string::npos) << r.err;

    const fs::path empty = dir() / "empty.inr";
    write_inr(empty, 8, 1.0, [](int, int, int) { return 0; });
    r = mesh_tool("image '" + empty.string() + "' '" + out.string() + "'");
    EXPECT_EQ(r.status, 1) << r.err;
    EXPECT_NE(r.err.find("empty.inr"), std::string::npos) << r.err;

    const fs::path open_box = dir() / "open.off";  // a tetrahedron's surface with one face missing
    std::ofstream(open_box) << "OFF\n4 3 0\n0 0 0\n1 0 0\n0 1 0\n0 0 1\n3 0 2 1\n3 0 1 3\n3 0 3 2\n";
    r = mesh_tool("surface '" + open_box.string() + "' '" + out.string() + "'");
    EXPECT_EQ(r.status, 1) << r.err;
    EXPECT_NE(r.err.find("open.off"), std::string::npos) << r.err;

    EXPECT_FALSE(fs::exists(out));
}

TEST_F(StabMesh, BadOptionsExitTwo) {
    const std::string out = "'" + (dir() / "out.msh").string() + "'";
    EXPECT_EQ(mesh_tool("implicit cylinder " + out).status, 2);
    EXPECT_EQ(mesh_tool("implicit sphere " + out + " --slivers maybe").status, 2);
    EXPECT_EQ(mesh_tool("implicit sphere " + out + " --cell-size -1").status, 2);
    EXPECT_EQ(mesh_tool("implicit sphere " + out + " --cell-radius-edge-ratio 1").status, 2);
    EXPECT_EQ(mesh_tool("implicit sphere " + out + " --seed -3").status, 2);
    EXPECT_EQ(mesh_tool("implicit sphere " + out + " --scale 2").status, 2);
    EXPECT_EQ(mesh_tool("implicit sphere " + out + " --sliver-bound 0").status, 2);
    EXPECT_EQ(mesh_tool("implicit sphere " + out + " --facet-angle 40").status, 2);
    EXPECT_EQ(mesh_tool("implicit sphere out.vtu").status, 2);
    EXPECT_EQ(mesh_tool("implicit sphere").status, 2);
    EXPECT_EQ(mesh_tool("image only_one_file.msh").status, 2);
    EXPECT_FALSE(fs::exists(dir() / "out.msh"));
}

}  // namespace
