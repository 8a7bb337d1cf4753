// SPDX-License-Identifier: MIT
// Every bad input gives a stab::Exception that names the file and the line (text formats) or the
// cell / point index (VTK files), and what is wrong. Nothing crashes, nothing is printed.

#include <cctype>
#include <random>
#include <regex>
#include <string>
#include <sys/stat.h>
#include <vector>

#include <gtest/gtest.h>

#include "mesh_files.hpp"
#include "stab/config.hpp"
#include "stab/core/error.hpp"
#include "stab/mesh/read.hpp"

namespace {

using namespace stab;
using namespace stab::test;
namespace fs = std::filesystem;

/// The message of the stab::Exception that reading `file` throws ("" and a failure if none).
std::string error_of(const fs::path& file) {
    try {
        mesh::read_mesh(file);
    } catch (const Exception& e) {
        return e.what();
    } catch (const std::exception& e) {
        ADD_FAILURE() << file << ": not a stab::Exception: " << e.what();
        return e.what();
    }
    ADD_FAILURE() << file << ": read without an error";
    return {};
}

/// The message starts with "<file>:<line>:" and contains every one of `parts`.
void expect_line_error(const fs::path& file, std::size_t line, const std::vector<std::string>& parts) {
    const std::string message = error_of(file);
    const std::string prefix = file.string() + ":" + std::to_string(line) + ": ";
    EXPECT_EQ(message.rfind(prefix, 0), 0u) << "expected prefix " << prefix << "\n  got: " << message;
    for (const auto& part : parts)
        EXPECT_NE(message.find(part), std::string::npos) << part << "\n  in: " << message;
}

/// The message names `file` (and a line, when `with_line`) and contains every one of `parts`.
void expect_error(const fs::path& file, const std::vector<std::string>& parts, bool with_line = false) {
    const std::string message = error_of(file);
    EXPECT_EQ(message.rfind(file.string(), 0), 0u) << "does not start with the file name: " << message;
    if (with_line) {
        std::size_t i = file.string().size();
        bool ok = message.size() > i && message[i] == ':';
        std::size_t digits = 0;
        for (++i; i < message.size() && std::isdigit(static_cast<unsigned char>(message[i])); ++i)
            ++digits;
        ok = ok && digits > 0 && message.compare(i, 2, ": ") == 0;
        EXPECT_TRUE(ok) << "no line number: " << message;
    }
    for (const auto& part : parts)
        EXPECT_NE(message.find(part), std::string::npos) << part << "\n  in: " << message;
}

/// `text` with its 1-based line `line` replaced by `replacement`.
std::string replace_line(const std::string& text, std::size_t line, const std::string& replacement) {
    std::size_t begin = 0;
    for (std::size_t l = 1; l < line; ++l)
        begin = text.find('\n', begin) + 1;
    const std::size_t end = text.find('\n', begin);
    return text.substr(0, begin) + replacement + text.substr(end);
}

std::string garbage(std::size_t size, unsigned seed) {
    std::mt19937 rng(seed);
    std::string s(size, '\0');
    for (auto& c : s)
        c = static_cast<char>(rng() & 0xff);
    return s;
}

/// Every truncation of `text` before `limit` bytes fails with the file and a line.
void expect_every_truncation_fails(const fs::path& file, const std::string& text, std::size_t limit,
                                   const fs::path& read_as = {}) {
    for (std::size_t size = 0; size < limit; ++size) {
        write_text(file, text.substr(0, size));
        SCOPED_TRACE("truncated to " + std::to_string(size) + " bytes");
        expect_error(file, {}, true);
        (void)read_as;
    }
}

// Line numbers in msh22_text(): 9 node count, 10..17 nodes, 20 element count, 24..29 tets.
constexpr std::size_t msh22_first_node_line = 10;
constexpr std::size_t msh22_first_tet_line = 24;
// Line numbers in medit_text(): 6 vertex count, 7..14 vertices, 15 Triangles, 20..25 tets.
constexpr std::size_t medit_triangles_line = 15;
constexpr std::size_t medit_first_tet_line = 20;

TEST(ReadMeshErrors, GmshTruncatedAnywhere) {
    TempDir dir;
    for (const std::string& text : {msh22_text(), msh41_text()}) {
        expect_every_truncation_fails(dir / "cube.msh", text, text.rfind("$EndElements") + 4);
    }
}

TEST(ReadMeshErrors, TetGenTruncatedAnywhere) {
    TempDir dir;
    write_text(dir / "cube.ele", tetgen_ele_text(1));
    const std::string node = tetgen_node_text(1);
    expect_every_truncation_fails(dir / "cube.node", node, node.find("# Generated") - 1);
    write_text(dir / "cube.node", node);
    const std::string ele = tetgen_ele_text(1);
    expect_every_truncation_fails(dir / "cube.ele", ele, ele.size() - 1);
}

TEST(ReadMeshErrors, MeditTruncatedAnywhere) {
    TempDir dir;
    const std::string text = medit_text();
    expect_every_truncation_fails(dir / "cube.mesh", text, text.rfind("1\nEnd"));
}

TEST(ReadMeshErrors, GmshWrongHeaders) {
    TempDir dir;
    const fs::path f = dir / "bad.msh";
    write_text(f, "hello world\n");
    expect_line_error(f, 1, {"not a Gmsh .msh file", "'hello'"});
    write_text(f, replace_line(msh22_text(), 2, "3.0 0 8"));
    expect_line_error(f, 2, {"version '3.0'", "2.2 and 4.1"});
    write_text(f, replace_line(msh41_text(), 2, "4 0 8"));
    expect_line_error(f, 2, {"4.0 is not supported"});
    write_text(f, replace_line(msh22_text(), 3, "$EndFormat"));
    expect_line_error(f, 3, {"expected $EndMeshFormat", "'$EndFormat'"});
    write_text(f, "$MeshFormat\n4.1 1 8\n" + std::string("\x01\x00\x00\x00", 4) + garbage(64, 1));
    expect_line_error(f, 2, {"binary .msh not supported, save as ASCII"});
    write_text(f, "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n");
    expect_line_error(f, 4, {"without a $Nodes section"});
}

TEST(ReadMeshErrors, GarbageBytes) {
    TempDir dir;
    unsigned seed = 7;
    for (const char* name : {"g.msh", "g.mesh"}) {
        write_text(dir / name, garbage(300, seed++));
        expect_error(dir / name, {}, true);
    }
    write_text(dir / "g.node", garbage(300, seed++));
    write_text(dir / "g.ele", tetgen_ele_text(1));
    expect_error(dir / "g.node", {}, true);
    write_text(dir / "g.node", tetgen_node_text(1));
    write_text(dir / "g.ele", garbage(300, seed++));
    expect_error(dir / "g.ele", {}, true);
    EXPECT_EQ(error_of(dir / "g.node").rfind((dir / "g.ele").string(), 0), 0u);
    // a text file that turns binary halfway: reported at the line where it does
    const std::string text =
        replace_line(msh22_text(), msh22_first_node_line + 2, std::to_string(msh_tag(2)) + " 0 1\x01\xfe 0");
    write_text(dir / "half.msh", text);
    expect_line_error(dir / "half.msh", msh22_first_node_line + 2, {"binary data", "\\x01\\xfe"});
}

TEST(ReadMeshErrors, NonNumericTokens) {
    TempDir dir;
    const fs::path f = dir / "bad.msh";
    write_text(
        f, replace_line(msh22_text(), msh22_first_node_line + 1, std::to_string(msh_tag(1)) + " 1 abc 0"));
    expect_line_error(f, msh22_first_node_line + 1, {"node y coordinate", "'abc'"});
    write_text(f, replace_line(msh22_text(), msh22_first_node_line, std::to_string(msh_tag(0)) + " nan 0 0"));
    expect_line_error(f, msh22_first_node_line, {"finite"});
    write_text(f, replace_line(msh22_text(), msh22_first_tet_line, "20 4 2 1 1 1000 963 889.5 741"));
    expect_line_error(f, msh22_first_tet_line, {"node tag", "'889.5'"});
    write_text(dir / "bad.mesh", replace_line(medit_text(), 7, "0 0 zero 0"));
    expect_line_error(dir / "bad.mesh", 7, {"z coordinate", "'zero'"});
}

TEST(ReadMeshErrors, NegativeAndHugeCounts) {
    TempDir dir;
    const fs::path f = dir / "bad.msh";
    write_text(f, replace_line(msh22_text(), 9, "-8"));
    expect_line_error(f, 9, {"number of nodes is negative"});
    write_text(f, replace_line(msh22_text(), 9, "4000000000000"));
    expect_line_error(f, 9, {"number of nodes 4000000000000 is more than the remaining"});
    write_text(f, replace_line(msh22_text(), 9, "99999999999999999999999"));
    expect_line_error(f, 9, {"out of range"});
    write_text(f, replace_line(msh22_text(), 20, "900000000"));
    expect_line_error(f, 20, {"number of elements 900000000"});
    write_text(f, replace_line(msh22_text(), 20, "12"));
    expect_line_error(f, 30, {"element tag", "'$EndElements'"});
    write_text(f, replace_line(msh41_text(), 10, "2 80000000000 5 149"));
    expect_line_error(f, 10, {"number of nodes 80000000000"});

    write_text(dir / "bad.ele", tetgen_ele_text(1));
    write_text(dir / "bad.node", replace_line(tetgen_node_text(1), 2, "-8 3 1 1"));
    expect_line_error(dir / "bad.node", 2, {"number of points is negative"});
    write_text(dir / "bad.node", tetgen_node_text(1));
    write_text(dir / "bad.ele", replace_line(tetgen_ele_text(1), 1, "2147483647 4 0"));
    expect_line_error(dir / "bad.ele", 1, {"number of tetrahedra 2147483647"});

    write_text(dir / "bad.mesh", replace_line(medit_text(), 6, "123456789012"));
    expect_line_error(dir / "bad.mesh", 6, {"number of vertices 123456789012"});
    write_text(dir / "bad.mesh", replace_line(medit_text(), 6, "-1"));
    expect_line_error(dir / "bad.mesh", 6, {"negative"});
}

TEST(ReadMeshErrors, UnknownNodeTag) {
    TempDir dir;
    const fs::path f = dir / "bad.msh";
    write_text(f, replace_line(msh22_text(), msh22_first_tet_line + 2, "26 4 2 1 1 1000 4242 889 741"));
    expect_line_error(f, msh22_first_tet_line + 2,
                      {"element 26 refers to node tag 4242", "$Nodes does not define"});
    // 4.1: the second tet (element 20) is on the line after the first
    std::string text = msh41_text();
    const std::string second = "20 " + std::to_string(msh4_tag(0));
    const std::size_t at = text.find("\n" + second) + 1;
    const std::size_t line =
        static_cast<std::size_t>(std::count(text.begin(), text.begin() + static_cast<long>(at), '\n')) + 1;
    text = replace_line(text, line, "20 5 7 777 149");
    write_text(f, text);
    expect_line_error(f, line, {"element 20 refers to node tag 777"});

    write_text(dir / "t.node", tetgen_node_text(1));
    write_text(dir / "t.ele", replace_line(tetgen_ele_text(1), 3, "2 1 2 6 9 7"));
    expect_line_error(dir / "t.ele", 3, {"tetrahedron 2 refers to point 9", "1..8"});
    write_text(dir / "t.ele", replace_line(tetgen_ele_text(1), 3, "2 0 2 6 8 7"));
    expect_line_error(dir / "t.ele", 3, {"refers to point 0"});

    write_text(dir / "bad.mesh", replace_line(medit_text(), medit_first_tet_line, "1 2 0 8 1"));
    expect_line_error(dir / "bad.mesh", medit_first_tet_line, {"tetrahedron 1 refers to vertex 0", "1..8"});
}

TEST(ReadMeshErrors, DuplicateNodeTag) {
    TempDir dir;
    write_text(dir / "dup.msh",
               replace_line(msh22_text(), msh22_first_node_line + 1, std::to_string(msh_tag(0)) + " 1 0 0"));
    expect_error(dir / "dup.msh", {"node tag " + std::to_string(msh_tag(0)) + " more than once"}, true);
}

TEST(ReadMeshErrors, NonTetElements) {
    TempDir dir;
    const fs::path f = dir / "bad.msh";
    write_text(f, replace_line(msh22_text(), msh22_first_tet_line + 1,
                               "99 5 2 1 1 1000 963 926 889 852 815 778 741"));
    expect_line_error(f, msh22_first_tet_line + 1,
                      {"element 99 is a 8-node hexahedron (type 5)", "linear tetrahedra"});
    write_text(f, replace_line(msh22_text(), msh22_first_tet_line,
                               "20 11 2 1 1 1000 963 926 889 852 815 778 741 1000 963"));
    expect_line_error(f, msh22_first_tet_line, {"element 20 is a 10-node tetrahedron (type 11)"});
    write_text(f, replace_line(msh22_text(), msh22_first_tet_line, "20 77 2 1 1 1000"));
    expect_line_error(f, msh22_first_tet_line, {"element 20 has unknown element type 77"});

    write_text(dir / "t.node", tetgen_node_text(1));
    write_text(dir / "t.ele", replace_line(tetgen_ele_text(1), 1, "6 10 0"));
    expect_line_error(dir / "t.ele", 1, {"10 nodes per tetrahedron"});

    write_text(dir / "h.mesh", replace_line(medit_text(), medit_triangles_line,
                                            "Hexahedra\n1\n1 2 3 4 5 6 7 8 0\nTriangles"));
    expect_line_error(dir / "h.mesh", medit_triangles_line + 1, {"hexahedra", "linear tetrahedra only"});
}

TEST(ReadMeshErrors, OtherHeaders) {
    TempDir dir;
    write_text(dir / "a.mesh", "MeshVersion 2\n");
    expect_line_error(dir / "a.mesh", 1, {"not a Medit .mesh file"});
    write_text(dir / "a.mesh", replace_line(medit_text(), 4, "2"));
    expect_line_error(dir / "a.mesh", 4, {"dimension 2, expected 3"});
    write_text(dir / "a.mesh", replace_line(medit_text(), medit_triangles_line, "Foo"));
    expect_line_error(dir / "a.mesh", medit_triangles_line, {"unknown Medit keyword 'foo'"});
    write_text(dir / "a.ele", tetgen_ele_text(1));
    write_text(dir / "a.node", replace_line(tetgen_node_text(1), 2, "8 2 1 1"));
    expect_line_error(dir / "a.node", 2, {"dimension 2, expected 3"});
    write_text(dir / "a.node", replace_line(tetgen_node_text(1), 5, "4 0 1 0 0.25 1"));
    expect_line_error(dir / "a.node", 5, {"point number 4, expected 3"});
}

TEST(ReadMeshErrors, FilesystemProblems) {
    TempDir dir;
    expect_error(dir / "missing.msh", {"no such file"});
    fs::create_directories(dir / "folder.msh");
    expect_error(dir / "folder.msh", {"is a directory"});
    write_text(dir / "cube.txt", msh22_text());
    expect_error(dir / "cube.txt", {"unsupported mesh extension '.txt'", ".msh"});
    write_text(dir / "lonely.node", tetgen_node_text(1));
    expect_error(dir / "lonely.node", {"lonely.ele not found"});
    write_text(dir / "lonely2.ele", tetgen_ele_text(1));
    expect_error(dir / "lonely2.ele", {"lonely2.node not found"});
    write_text(dir / "x.meshb", "");
    expect_error(dir / "x.meshb", {"binary Medit"});
#if STAB_WITH_VTK
    expect_error(dir / "missing.vtu", {"no such file"});
    fs::create_directories(dir / "folder.vtk");
    expect_error(dir / "folder.vtk", {"is a directory"});
#endif
}

TEST(ReadMeshErrors, UnreadableFile) {
    if (::geteuid() == 0)
        GTEST_SKIP() << "skipped: running as root, which can read a file without read permission";
    TempDir dir;
    for (const char* name : {"locked.msh", "locked.vtu"}) {
        write_text(dir / name, msh22_text());
        fs::permissions(dir / name, fs::perms::none);
        if (std::string(name).ends_with(".vtu") && !STAB_WITH_VTK)
            continue;
        expect_error(dir / name, {"cannot open for reading"});
    }
}

#if STAB_WITH_VTK
TEST(ReadMeshErrors, VtkTruncatedAndGarbage) {
    TempDir dir;
    const std::string vtu = vtu_text();
    for (std::size_t size = 0; size < vtu.size() - 12; size += 37) {
        write_text(dir / "t.vtu", vtu.substr(0, size));
        SCOPED_TRACE("truncated to " + std::to_string(size) + " bytes");
        expect_error(dir / "t.vtu", {});
    }
    const std::string vtk = legacy_vtk_text();
    for (std::size_t size = 0; size < vtk.rfind("0\n0\n0\n"); size += 23) {
        write_text(dir / "t.vtk", vtk.substr(0, size));
        SCOPED_TRACE("truncated to " + std::to_string(size) + " bytes");
        expect_error(dir / "t.vtk", {});
    }
    write_text(dir / "g.vtu", garbage(500, 3));
    expect_error(dir / "g.vtu", {"not a VTK XML UnstructuredGrid file"});
    write_text(dir / "g.vtk", garbage(500, 4));
    expect_error(dir / "g.vtk", {"not a legacy VTK UNSTRUCTURED_GRID file"});
    write_text(dir / "poly.vtu", std::regex_replace(vtu, std::regex("UnstructuredGrid"), "PolyData"));
    expect_error(dir / "poly.vtu", {"not a VTK XML UnstructuredGrid file"});
}

TEST(ReadMeshErrors, VtkAbsurdHeaderCounts) {
    TempDir dir;
    const std::string vtu = vtu_text();
    write_text(dir / "p.vtu",
               std::regex_replace(vtu, std::regex("NumberOfPoints=\"8\""), "NumberOfPoints=\"4000000000\""));
    expect_error(dir / "p.vtu", {"declares 4000000000 points", "corrupt header"});
    write_text(dir / "c.vtu",
               std::regex_replace(vtu, std::regex("NumberOfCells=\"6\""), "NumberOfCells=\"-6\""));
    expect_error(dir / "c.vtu", {"negative or malformed"});
    write_text(dir / "m.vtu",
               std::regex_replace(vtu, std::regex("NumberOfPoints=\"8\""), "NumberOfPoints=\"80000\""));
    expect_error(dir / "m.vtu", {"cannot read"});
    const std::string vtk = legacy_vtk_text();
    write_text(dir / "p.vtk", std::regex_replace(vtk, std::regex("POINTS 8"), "POINTS 4000000000"));
    expect_error(dir / "p.vtk", {"POINTS 4000000000 is more than"});
    write_text(dir / "c.vtk", std::regex_replace(vtk, std::regex("CELLS 6 30"), "CELLS 6 30000000000"));
    expect_error(dir / "c.vtk", {"CELLS 6 30000000000 is more than"});
}

TEST(ReadMeshErrors, VtkNonTetCellNamesIndexAndType) {
    TempDir dir;
    write_text(dir / "q.vtu", vtu_text(9));
    expect_error(dir / "q.vtu", {"cell 5: is a vtkQuad (VTK cell type 9), not a VTK_TETRA"});
    write_text(dir / "q.vtk", legacy_vtk_text(9));
    expect_error(dir / "q.vtk", {"cell 5: is a vtkQuad (VTK cell type 9)"});
}

TEST(ReadMeshErrors, VtkBadFixedArray) {
    TempDir dir;
    std::string text = vtu_text();
    text.replace(text.find("1 1 1 1 0"), 9, "1 1 1 2 0");
    write_text(dir / "f.vtu", text);
    expect_error(dir / "f.vtu", {"point 3: 'fixed' is 2", "0 or 1"});
}
#endif

}  // namespace
