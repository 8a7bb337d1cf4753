// SPDX-License-Identifier: MIT
#pragma once
// Small mesh files the tests write themselves: the unit cube cut into six tetrahedra around
// its diagonal 0-7, in every supported format, with the same points and tets in the same order.

#include <array>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <unistd.h>

#include "stab/core/types.hpp"

namespace stab::test {

/// Corner i of the unit cube has x = bit 0, y = bit 1, z = bit 2 of i.
inline std::array<double, 3> cube_point(int i) {
    return {double(i & 1), double((i >> 1) & 1), double((i >> 2) & 1)};
}

/// The six tets of the cube (0-based corner indices), one per monotone path from 0 to 7.
inline const std::vector<std::array<std::int32_t, 4>>& cube_tets() {
    static const std::vector<std::array<std::int32_t, 4>> tets = {{0, 1, 3, 7}, {0, 1, 5, 7}, {0, 2, 3, 7},
                                                                  {0, 2, 6, 7}, {0, 4, 5, 7}, {0, 4, 6, 7}};
    return tets;
}

inline TetMesh cube_mesh() {
    TetMesh mesh;
    for (int i = 0; i < 8; ++i)
        mesh.points.push_back(cube_point(i));
    mesh.tets = cube_tets();
    return mesh;
}

/// Corners 0..3 (the bottom face z = 0) are marked fixed in the files that can say so.
inline std::vector<std::uint8_t> cube_fixed() { return {1, 1, 1, 1, 0, 0, 0, 0}; }

/// A fresh directory for one test, removed by the destructor.
class TempDir {
public:
    TempDir() {
        const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
        m_path =
            std::filesystem::temp_directory_path() / ("stab_test_mesh_" + std::to_string(::getpid()) + "_" +
                                                      info->test_suite_name() + "_" + info->name());
        std::filesystem::remove_all(m_path);
        std::filesystem::create_directories(m_path);
    }
    ~TempDir() {
        std::error_code ec;
        std::filesystem::remove_all(m_path, ec);
    }
    const std::filesystem::path& path() const { return m_path; }
    std::filesystem::path operator/(const std::string& name) const { return m_path / name; }

private:
    std::filesystem::path m_path;
};

/// Replace `file` by `text`. Removed first: ext4 flushes a file truncated and rewritten in
/// place (auto_da_alloc), which makes the thousands of rewrites of the fuzz tests slow.
inline void write_text(const std::filesystem::path& file, const std::string& text) {
    std::error_code ec;
    std::filesystem::remove(file, ec);
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out << text;
}

inline std::string read_text(const std::filesystem::path& file) {
    std::ifstream in(file, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// s += " " + n, spelled so that GCC 12 raises no false -Wrestrict warning.
inline void append_number(std::string& s, const std::string& n) {
    s.push_back(' ');
    s.append(n);
}

inline std::string coords(int i) {
    const auto p = cube_point(i);
    return std::to_string(p[0]) + " " + std::to_string(p[1]) + " " + std::to_string(p[2]);
}

/// Gmsh 2.2 node tag of corner i: sparse and not sorted with the index.
inline int msh_tag(int i) { return 1000 - 37 * i; }

inline std::string msh22_text() {
    std::string s =
        "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n"
        "$PhysicalNames\n1\n3 1 \"body\"\n$EndPhysicalNames\n$Nodes\n8\n";
    for (int i = 0; i < 8; ++i)
        s += std::to_string(msh_tag(i)) + " " + coords(i) + "\n";
    s += "$EndNodes\n$Elements\n9\n";
    s += "3 15 2 0 1 " + std::to_string(msh_tag(0)) + "\n";
    s += "5 1 2 0 1 " + std::to_string(msh_tag(0)) + " " + std::to_string(msh_tag(1)) + "\n";
    s += "8 2 2 0 1 " + std::to_string(msh_tag(0)) + " " + std::to_string(msh_tag(1)) + " " +
         std::to_string(msh_tag(3)) + "\n";
    int id = 20;
    for (const auto& t : cube_tets()) {
        s += std::to_string(id) + " 4 2 1 1";
        for (const auto v : t)
            append_number(s, std::to_string(msh_tag(v)));
        s += "\n";
        id += 3;
    }
    s += "$EndElements\n";
    return s;
}

/// Gmsh 4.1 node tag of corner i: sparse, in two entity blocks.
inline int msh4_tag(int i) { return i < 3 ? 5 + 2 * i : 100 + 7 * i; }

inline std::string msh41_text() {
    std::string s =
        "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n"
        "$Entities\n1 0 0 1\n1 0 0 0 0\n1 0 0 0 1 1 1 1 0 0\n$EndEntities\n"
        "$Nodes\n2 8 5 149\n0 1 0 3\n";
    for (int i = 0; i < 3; ++i)
        s += std::to_string(msh4_tag(i)) + "\n";
    for (int i = 0; i < 3; ++i)
        s += coords(i) + "\n";
    s += "3 1 1 5\n";
    for (int i = 3; i < 8; ++i)
        s += std::to_string(msh4_tag(i)) + "\n";
    for (int i = 3; i < 8; ++i)
        s += coords(i) + " 0.5 0.5 0.5\n";
    s += "$EndNodes\n$Elements\n3 8 1 60\n";
    s += "0 1 15 1\n1 " + std::to_string(msh4_tag(0)) + "\n";
    s += "2 1 2 1\n2 " + std::to_string(msh4_tag(0)) + " " + std::to_string(msh4_tag(1)) + " " +
         std::to_string(msh4_tag(3)) + "\n";
    s += "3 1 4 6\n";
    int id = 10;
    for (const auto& t : cube_tets()) {
        s += std::to_string(id);
        for (const auto v : t)
            append_number(s, std::to_string(msh4_tag(v)));
        s += "\n";
        id += 10;
    }
    s += "$EndElements\n";
    return s;
}

/// TetGen .node with `base` (0 or 1) numbering, one attribute and boundary markers.
inline std::string tetgen_node_text(int base) {
    std::string s = "# cube\n8 3 1 1\n";
    for (int i = 0; i < 8; ++i)
        s += std::to_string(i + base) + "  " + coords(i) + "  0.25  " + std::to_string(i % 2) + "\n";
    s += "# Generated by hand\n";
    return s;
}

inline std::string tetgen_ele_text(int base) {
    std::string s = "6 4 1  # tets, corners, attributes\n";
    int id = base;
    for (const auto& t : cube_tets()) {
        s += std::to_string(id++);
        for (const auto v : t)
            append_number(s, std::to_string(v + base));
        s += " 7\n";
    }
    return s;
}

inline std::string medit_text() {
    std::string s = "MeshVersionFormatted 2\n# a comment\nDimension\n3\nVertices\n8\n";
    for (int i = 0; i < 8; ++i)
        s += coords(i) + " 0\n";
    s += "Triangles\n1\n1 2 4 3\nTetrahedra\n6\n";
    for (const auto& t : cube_tets()) {
        for (const auto v : t)
            s += std::to_string(v + 1) + " ";
        s += "1\n";
    }
    s += "End\n";
    return s;
}

/// VTK XML (ASCII) with a `fixed` point array; `cell_type` 10 is VTK_TETRA.
inline std::string vtu_text(int last_cell_type = 10) {
    std::string s =
        "<?xml version=\"1.0\"?>\n"
        "<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\">\n"
        "<UnstructuredGrid>\n<Piece NumberOfPoints=\"8\" NumberOfCells=\"6\">\n"
        "<PointData>\n<DataArray type=\"UInt8\" Name=\"fixed\" format=\"ascii\">\n";
    for (const auto f : cube_fixed())
        s += std::to_string(int(f)) + " ";
    s += "\n</DataArray>\n</PointData>\n<Points>\n"
         "<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n";
    for (int i = 0; i < 8; ++i)
        s += coords(i) + "\n";
    s += "</DataArray>\n</Points>\n<Cells>\n"
         "<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n";
    for (const auto& t : cube_tets())
        s += std::to_string(t[0]) + " " + std::to_string(t[1]) + " " + std::to_string(t[2]) + " " +
             std::to_string(t[3]) + "\n";
    s += "</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n"
         "4 8 12 16 20 24\n</DataArray>\n"
         "<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n"
         "10 10 10 10 10 " +
         std::to_string(last_cell_type) +
         "\n</DataArray>\n"
         "</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n";
    return s;
}

/// Legacy VTK (ASCII) with a `fixed` point array.
inline std::string legacy_vtk_text(int last_cell_type = 10) {
    std::string s = "# vtk DataFile Version 3.0\ncube\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 8 double\n";
    for (int i = 0; i < 8; ++i)
        s += coords(i) + "\n";
    s += "CELLS 6 30\n";
    for (const auto& t : cube_tets())
        s += "4 " + std::to_string(t[0]) + " " + std::to_string(t[1]) + " " + std::to_string(t[2]) + " " +
             std::to_string(t[3]) + "\n";
    s += "CELL_TYPES 6\n10\n10\n10\n10\n10\n" + std::to_string(last_cell_type) + "\n";
    s += "POINT_DATA 8\nSCALARS fixed unsigned_char 1\nLOOKUP_TABLE default\n";
    for (const auto f : cube_fixed())
        s += std::to_string(int(f)) + "\n";
    return s;
}

}  // namespace stab::test
