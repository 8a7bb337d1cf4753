// SPDX-License-Identifier: MIT
// Every format read from files the test writes: the same cube, the same points and tets.

#include <algorithm>
#include <cmath>
#include <cstring>

#include <gtest/gtest.h>

#include "mesh_files.hpp"
#include "shared_data.hpp"
#include "stab/config.hpp"
#include "stab/core/error.hpp"
#include "stab/mesh/read.hpp"

namespace {

using namespace stab;
using namespace stab::test;

void expect_cube(const TetMesh& mesh, bool with_fixed) {
    const TetMesh cube = cube_mesh();
    ASSERT_EQ(mesh.points.size(), cube.points.size());
    ASSERT_EQ(mesh.tets.size(), cube.tets.size());
    for (std::size_t i = 0; i < cube.points.size(); ++i)
        for (int c = 0; c < 3; ++c)
            EXPECT_DOUBLE_EQ(mesh.points[i][c], cube.points[i][c]) << "point " << i;
    for (std::size_t e = 0; e < cube.tets.size(); ++e)
        EXPECT_EQ(mesh.tets[e], cube.tets[e]) << "tet " << e;
    if (with_fixed)
        EXPECT_EQ(mesh.fixed, cube_fixed());
    else
        EXPECT_TRUE(mesh.fixed.empty());
}

TEST(ReadMesh, Gmsh22SparseTagsAndLowerDimensionalElements) {
    TempDir dir;
    write_text(dir / "cube.msh", msh22_text());
    const TetMesh mesh = mesh::read_mesh(dir / "cube.msh");
    expect_cube(mesh, false);
    EXPECT_EQ(mesh.source, (dir / "cube.msh").string());
}

TEST(ReadMesh, Gmsh41EntityBlocksSparseTagsParametricNodes) {
    TempDir dir;
    write_text(dir / "cube.msh", msh41_text());
    expect_cube(mesh::read_mesh(dir / "cube.msh"), false);
}

TEST(ReadMesh, GmshCrlfLineEndings) {
    TempDir dir;
    std::string text;
    for (const char c : msh41_text()) {
        if (c == '\n')
            text += '\r';
        text += c;
    }
    write_text(dir / "cube.msh", text);
    expect_cube(mesh::read_mesh(dir / "cube.msh"), false);
}

TEST(ReadMesh, TetGenOneBasedFromEitherFile) {
    TempDir dir;
    write_text(dir / "cube.node", tetgen_node_text(1));
    write_text(dir / "cube.ele", tetgen_ele_text(1));
    expect_cube(mesh::read_mesh(dir / "cube.node"), false);
    expect_cube(mesh::read_mesh(dir / "cube.ele"), false);
}

TEST(ReadMesh, TetGenZeroBased) {
    TempDir dir;
    write_text(dir / "cube.1.node", tetgen_node_text(0));
    write_text(dir / "cube.1.ele", tetgen_ele_text(0));
    expect_cube(mesh::read_mesh(dir / "cube.1.ele"), false);
}

TEST(ReadMesh, Medit) {
    TempDir dir;
    write_text(dir / "cube.mesh", medit_text());
    expect_cube(mesh::read_mesh(dir / "cube.mesh"), false);
}

TEST(ReadMesh, ExtensionIsCaseInsensitive) {
    TempDir dir;
    write_text(dir / "CUBE.MSH", msh22_text());
    expect_cube(mesh::read_mesh(dir / "CUBE.MSH"), false);
}

#if STAB_WITH_VTK
TEST(ReadMesh, VtkXmlWithFixedArray) {
    TempDir dir;
    write_text(dir / "cube.vtu", vtu_text());
    expect_cube(mesh::read_mesh(dir / "cube.vtu"), true);
}

TEST(ReadMesh, LegacyVtkWithFixedArray) {
    TempDir dir;
    write_text(dir / "cube.vtk", legacy_vtk_text());
    expect_cube(mesh::read_mesh(dir / "cube.vtk"), true);
}

TEST(ReadMesh, LegacyVtkBinary) {
    TempDir dir;
    std::string s = "# vtk DataFile Version 3.0\ncube\nBINARY\nDATASET UNSTRUCTURED_GRID\nPOINTS 8 double\n";
    const auto put = [&s](auto value) {  // big-endian, as legacy VTK files are
        unsigned char bytes[sizeof value];
        std::memcpy(bytes, &value, sizeof value);
        for (std::size_t i = sizeof value; i-- > 0;)
            s.push_back(static_cast<char>(bytes[i]));
    };
    for (int i = 0; i < 8; ++i)
        for (const double x : cube_point(i))
            put(x);
    s += "\nCELLS 6 30\n";
    for (const auto& t : cube_tets()) {
        put(std::int32_t{4});
        for (const auto v : t)
            put(v);
    }
    s += "\nCELL_TYPES 6\n";
    for (int i = 0; i < 6; ++i)
        put(std::int32_t{10});
    s += "\n";
    write_text(dir / "cube.vtk", s);
    expect_cube(mesh::read_mesh(dir / "cube.vtk"), false);
}

TEST(ReadMesh, SharedLiver) {
    STAB_REQUIRE_SHARED_DATA("liver_sofa.vtu");
    const TetMesh mesh = mesh::read_mesh(shared_data("liver_sofa.vtu"));
    EXPECT_EQ(mesh.points.size(), 181u);
    EXPECT_EQ(mesh.tets.size(), 596u);
    for (const auto& p : mesh.points)
        for (const double x : p)
            EXPECT_TRUE(std::isfinite(x));
    std::vector<int> used(mesh.points.size(), 0);
    for (const auto& t : mesh.tets)
        for (const auto v : t) {
            ASSERT_GE(v, 0);
            ASSERT_LT(v, static_cast<std::int32_t>(mesh.points.size()));
            used[static_cast<std::size_t>(v)] = 1;
        }
    EXPECT_EQ(std::count(used.begin(), used.end(), 1), static_cast<long>(mesh.points.size()));
}
#endif

TEST(ReadMesh, SupportedExtensions) {
    const auto exts = mesh::supported_mesh_extensions();
    for (const char* e : {".msh", ".node", ".ele", ".mesh"})
        EXPECT_NE(std::find(exts.begin(), exts.end(), e), exts.end()) << e;
    const bool has_vtu = std::find(exts.begin(), exts.end(), ".vtu") != exts.end();
    EXPECT_EQ(has_vtu, STAB_WITH_VTK == 1);
}

}  // namespace
