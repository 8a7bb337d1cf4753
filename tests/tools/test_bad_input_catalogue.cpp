// SPDX-License-Identifier: MIT
// The bad-input catalogue (docs/robustness.md): every case goes through stab-prep, the tool a
// user runs, and must give a non-zero exit (1 bad input, 2 bad option), a message on stderr
// that names the file and, where there is one, the line, element or point, no crash, and no
// output file created or changed (an earlier run's outputs stay byte-identical).
//
// STAB_CATALOGUE_TABLE=<file> makes the test also write the Markdown table of docs/robustness.md
// from the cases and the messages stab-prep printed; the test checks that every case is in the
// document.

#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cstdlib>
#include <fstream>
#include <functional>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "run_tool.hpp"
#include "stab/config.hpp"

namespace fs = std::filesystem;

namespace {

std::string slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

void spit(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

// --- well-formed files the cases damage -------------------------------------------------------

const std::string msh_head = "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n";

/// A unit tet in Gmsh 2.2 with the given node lines and element lines (line 6 is node 1).
std::string msh(const std::string& nodes, const std::string& elements, int node_count = 4,
                int element_count = 1) {
    return msh_head + "$Nodes\n" + std::to_string(node_count) + "\n" + nodes + "$EndNodes\n$Elements\n" +
           std::to_string(element_count) + "\n" + elements + "$EndElements\n";
}
const std::string tet_nodes = "1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n";
const std::string tet_element = "1 4 0 1 2 3 4\n";

std::string two_tets(const std::string& z) {  // two tets sharing the face 1 2 3; node 5 at height z
    return msh("1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n5 0.3 0.3 " + z + "\n", "1 4 0 1 2 3 4\n2 4 0 1 3 2 5\n",
               5, 2);
}

std::string medit(const std::string& tets, int count = 1) {
    return "MeshVersionFormatted 2\nDimension\n3\nVertices\n4\n0 0 0 0\n1 0 0 0\n0 1 0 0\n0 0 1 0\n"
           "Tetrahedra\n" +
           std::to_string(count) + "\n" + tets + "End\n";
}

std::string tetgen_node() { return "4 3 0 0\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n"; }

std::string vtu(const std::string& points, const std::string& connectivity, const std::string& types = "10",
                int npoints = 4) {
    return "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" "
           "byte_order=\"LittleEndian\">\n"
           "<UnstructuredGrid>\n<Piece NumberOfPoints=\"" +
           std::to_string(npoints) +
           "\" NumberOfCells=\"1\">\n"
           "<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n" +
           points +
           "\n</DataArray>\n</Points>\n<Cells>\n<DataArray type=\"Int64\" Name=\"connectivity\" "
           "format=\"ascii\">\n" +
           connectivity +
           "\n</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n4\n"
           "</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n" +
           types + "\n</DataArray>\n</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n";
}
const std::string unit_points = "0 0 0 1 0 0 0 1 0 0 0 1";

std::string legacy(const std::string& cells, const std::string& types = "10",
                   const std::string& cells_line = "CELLS 1 5") {
    return "# vtk DataFile Version 3.0\ntet\nASCII\nDATASET UNSTRUCTURED_GRID\nPOINTS 4 double\n"
           "0 0 0\n1 0 0\n0 1 0\n0 0 1\n" +
           cells_line + "\n" + cells + "\nCELL_TYPES 1\n" + types + "\n";
}

std::string garbage(std::size_t n) {
    std::string s(n, '\0');
    unsigned x = 12345;
    for (auto& c : s)
        c = static_cast<char>((x = x * 1103515245u + 12345u) >> 16);
    return s;
}

// --- the catalogue -----------------------------------------------------------------------------

struct Case {
    std::string id;                   ///< short name, the row of the table
    std::string what;                 ///< what is wrong, for the table
    std::string file;                 ///< the input's name in the case folder ("" when `setup` makes it)
    std::string text;                 ///< the input's bytes
    std::vector<std::string> expect;  ///< fragments stderr must contain (besides the file name)
    int status = 1;                   ///< expected exit status
    std::string args;                 ///< extra arguments before the mesh
    std::function<void(const fs::path& dir)> setup;  ///< extra preparation (companions, folders)
    bool needs_unprivileged = false;  ///< run as nobody: root reads and writes past permissions

    Case(std::string id_, std::string what_, std::string file_, std::string text_,
         std::vector<std::string> expect_, int status_ = 1, std::string args_ = {},
         std::function<void(const fs::path&)> setup_ = {}, bool unprivileged = false)
        : id(std::move(id_)),
          what(std::move(what_)),
          file(std::move(file_)),
          text(std::move(text_)),
          expect(std::move(expect_)),
          status(status_),
          args(std::move(args_)),
          setup(std::move(setup_)),
          needs_unprivileged(unprivileged) {}
};

std::vector<Case> catalogue() {
    const std::string truncated = msh(tet_nodes, tet_element);
    std::vector<Case> c = {
        // Gmsh
        {"msh-nan",
         "NaN coordinate",
         "m.msh",
         msh("1 0 0 0\n2 1 0 0\n3 0 1 0\n4 nan 0 1\n", tet_element),
         {"m.msh:9:", "finite"}},
        {"msh-inf",
         "infinite coordinate",
         "m.msh",
         msh("1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 -inf 1\n", tet_element),
         {"m.msh:9:", "finite"}},
        {"msh-overflow",
         "number too large for a double (1e999)",
         "m.msh",
         msh("1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1e999\n", tet_element),
         {"m.msh:9:"}},
        {"msh-huge",
         "huge coordinates (1e200): the volume overflows",
         "m.msh",
         msh("1 0 0 0\n2 1e200 0 0\n3 0 1e200 0\n4 0 0 1e200\n", tet_element),
         {"m.msh", "tet 0", "too large or too small"}},
        {"msh-tiny",
         "tiny coordinates (1e-120): the volume underflows",
         "m.msh",
         msh("1 0 0 0\n2 1e-120 0 0\n3 0 1e-120 0\n4 0 0 1e-120\n", tet_element),
         {"m.msh", "tet 0", "too large or too small"}},
        {"msh-index-range",
         "node tag not defined",
         "m.msh",
         msh(tet_nodes, "1 4 0 1 2 3 9\n"),
         {"m.msh:13:", "node tag 9"}},
        {"msh-index-negative",
         "negative node tag",
         "m.msh",
         msh(tet_nodes, "1 4 0 1 2 3 -4\n"),
         {"m.msh:13:", "-4"}},
        {"msh-repeated-vertex",
         "a tet repeats a vertex",
         "m.msh",
         msh(tet_nodes, "1 4 0 1 2 2 4\n"),
         {"m.msh", "tet 0", "repeat"}},
        {"msh-duplicate-tag",
         "two nodes with the same tag",
         "m.msh",
         msh("1 0 0 0\n2 1 0 0\n2 0 1 0\n4 0 0 1\n", tet_element),
         {"m.msh", "2"}},
        {"msh-zero-volume", "flat tet (zero volume)", "m.msh", two_tets("0"), {"m.msh", "tet 1"}},
        {"msh-near-zero-volume",
         "volume 6e-16 of the longest edge cubed",
         "m.msh",
         two_tets("-1e-14"),
         {"m.msh", "tet 1", "V / longest edge³ = 5.89"}},
        {"msh-inverted",
         "inverted tet (negative volume)",
         "m.msh",
         msh(tet_nodes, "1 4 0 1 3 2 4\n"),
         {"m.msh", "tet 0", "inverted"}},
        {"msh-fold",
         "two tets on the same side of the face they share (a fold: they overlap)",
         "m.msh",
         msh(tet_nodes + "5 0.3 0.3 0.5\n", tet_element + "2 4 0 1 2 3 5\n", 5, 2),
         {"m.msh", "same side", "face (nodes 0 1 2)", "tet 0 (nodes 0 1 2 3) and tet 1 (nodes 0 1 2 4)"}},
        {"msh-face-of-three-tets",
         "a face shared by three tets (an overlap)",
         "m.msh",
         msh(tet_nodes + "5 0.3 0.3 -0.5\n6 0.2 0.2 0.4\n", tet_element + "2 4 0 1 3 2 5\n3 4 0 1 2 3 6\n", 6,
             3),
         {"m.msh", "more than two", "face (nodes 0 1 2)",
          "tet 0 (nodes 0 1 2 3), tet 1 (nodes 0 2 1 4) and tet 2 (nodes 0 1 2 5)"}},
        {"msh-hexahedron",
         "a hexahedron among the tets (mixed cell types)",
         "m.msh",
         msh(tet_nodes + "5 1 1 0\n6 1 1 1\n7 0 1 1\n8 1 0 1\n", tet_element + "2 5 0 1 2 5 3 4 8 6 7\n", 8,
             2),
         {"m.msh:18:", "hexahedron"}},
        {"msh-no-tets",
         "only triangles: no tetrahedra",
         "m.msh",
         msh(tet_nodes, "1 2 0 1 2 3\n"),
         {"m.msh", "tetrahedr"}},
        {"msh-empty", "no nodes, no elements", "m.msh", msh("", "", 0, 0), {"m.msh"}},
        {"msh-truncated-header",
         "truncated inside $MeshFormat (20 bytes)",
         "m.msh",
         truncated.substr(0, 20),
         {"m.msh:"}},
        {"msh-truncated-nodes",
         "truncated inside $Nodes (70 bytes)",
         "m.msh",
         truncated.substr(0, 70),
         {"m.msh:"}},
        {"msh-truncated-elements",
         "truncated inside $Elements (last 20 bytes cut)",
         "m.msh",
         truncated.substr(0, truncated.size() - 20),
         {"m.msh:"}},
        {"msh-version",
         "unsupported format version 3.0",
         "m.msh",
         "$MeshFormat\n3.0 0 8\n$EndMeshFormat\n",
         {"m.msh:2:", "3.0"}},
        {"msh-binary",
         "binary Gmsh file",
         "m.msh",
         "$MeshFormat\n2.2 1 8\n$EndMeshFormat\n",
         {"m.msh:2:", "binary"}},
        {"msh-garbage", "random bytes", "m.msh", garbage(600), {"m.msh"}},
        {"msh-empty-file", "an empty file", "m.msh", "", {"m.msh"}},
        // Medit
        {"medit-index-range",
         "vertex index past the vertices",
         "m.mesh",
         medit("1 2 3 5 0\n"),
         {"m.mesh:12:", "vertex 5"}},
        {"medit-index-zero",
         "vertex index 0 (Medit counts from 1)",
         "m.mesh",
         medit("0 1 2 3 0\n"),
         {"m.mesh:12:", "vertex 0"}},
        {"medit-dimension",
         "Dimension 2",
         "m.mesh",
         "MeshVersionFormatted 2\nDimension\n2\nVertices\n0\nEnd\n",
         {"m.mesh:3:", "2"}},
        {"medit-count",
         "tet count larger than the file",
         "m.mesh",
         medit("1 2 3 4 0\n", 1000000),
         {"m.mesh:11:", "more than"}},
        // TetGen
        {"tetgen-no-ele", "a .node file without its .ele", "m.node", tetgen_node(), {"m.ele"}},
        {"tetgen-index-range",
         "a corner index past the nodes",
         "m.ele",
         "1 4 0\n1 1 2 3 7\n",
         {"m.ele:2:", "7"},
         1,
         "",
         [](const fs::path& d) { spit(d / "m.node", tetgen_node()); }},
        {"tetgen-truncated",
         "a .node file cut in a coordinate line",
         "m.ele",
         "1 4 0\n1 1 2 3 4\n",
         {"m.node:"},
         1,
         "",
         [](const fs::path& d) { spit(d / "m.node", tetgen_node().substr(0, 30)); }},
        // VTK XML
        {"vtu-nan",
         "NaN coordinate",
         "m.vtu",
         vtu("0 0 0 1 0 0 0 1 0 nan 0 1", "0 1 2 3"),
         {"m.vtu", "point 3", "finite"}},
        {"vtu-index-range",
         "connectivity past the points",
         "m.vtu",
         vtu(unit_points, "0 1 2 4"),
         {"m.vtu", "cell 0", "point id 4"}},
        {"vtu-index-negative",
         "negative connectivity",
         "m.vtu",
         vtu(unit_points, "0 1 -2 3"),
         {"m.vtu", "cell 0", "-2"}},
        {"vtu-wedge",
         "a wedge cell (mixed cell types)",
         "m.vtu",
         vtu(unit_points, "0 1 2 3", "13"),
         {"m.vtu", "cell 0", "vtkWedge"}},
        {"vtu-points-count",
         "NumberOfPoints past the file size",
         "m.vtu",
         vtu(unit_points, "0 1 2 3", "10", 2000000000),
         {"m.vtu", "2000000000"}},
        {"vtu-truncated",
         "cut in the middle of the XML",
         "m.vtu",
         vtu(unit_points, "0 1 2 3").substr(0, 300),
         {"m.vtu"}},
        {"vtu-garbage", "random bytes", "m.vtu", garbage(600), {"m.vtu", "not a VTK XML"}},
        {"vtu-wrong-type",
         "a PolyData file named .vtu",
         "m.vtu",
         std::regex_replace(vtu(unit_points, "0 1 2 3"), std::regex("UnstructuredGrid"), "PolyData"),
         {"m.vtu", "not a VTK XML"}},
        // legacy VTK
        {"vtk-cells-overrun",
         "a cell list longer than CELLS declares",
         "m.vtk",
         legacy("9 0 1 2 3"),
         {"m.vtk", "cell 0"}},
        {"vtk-index-range",
         "a point id past the points",
         "m.vtk",
         legacy("4 0 1 2 8"),
         {"m.vtk", "cell 0", "point id 8"}},
        {"vtk-wedge", "a wedge cell", "m.vtk", legacy("4 0 1 2 3", "13"), {"m.vtk", "cell 0", "vtkWedge"}},
        {"vtk-header",
         "not a VTK header",
         "m.vtk",
         "# vtk DataFile Version 3.0\nx\nASCII\nDATASET POLYDATA\n",
         {"m.vtk", "not a legacy VTK"}},
        // file system
        {"missing-file", "the mesh file does not exist", "", "", {"none.msh", "no such file"}, 1, "none.msh"},
        {"directory",
         "the mesh is a directory",
         "",
         "",
         {"folder.msh", "directory"},
         1,
         "folder.msh",
         [](const fs::path& d) { fs::create_directories(d / "folder.msh"); }},
        {"unknown-extension",
         "an extension no reader knows",
         "m.txt",
         "hello\n",
         {"m.txt", "unsupported mesh extension"}},
        {"unreadable",
         "a mesh without read permission (run as nobody)",
         "m.msh",
         msh(tet_nodes, tet_element),
         {"m.msh", "ermission denied"},
         1,
         "",
         [](const fs::path& d) { fs::permissions(d / "m.msh", fs::perms::none); },
         true},
        {"output-not-writable",
         "an output folder without write permission (run as nobody)",
         "m.msh",
         msh(tet_nodes, tet_element),
         {"locked", "not writable"},
         1,
         "--output-dir locked",
         [](const fs::path& d) {
             fs::create_directories(d / "locked");
             fs::permissions(d / "locked", fs::perms::owner_read | fs::perms::owner_exec |
                                               fs::perms::others_read | fs::perms::others_exec);
         },
         true},
        {"output-is-a-file",
         "--output-dir names a file",
         "m.msh",
         msh(tet_nodes, tet_element),
         {"plain", "not a folder"},
         1,
         "--output-dir plain",
         [](const fs::path& d) { spit(d / "plain", "x"); }},
        {"output-target-is-a-folder",
         "the cache's path is a folder",
         "m.msh",
         msh(tet_nodes, tet_element),
         {"m.stab"},
         1,
         "--output-dir out",
         [](const fs::path& d) { fs::create_directories(d / "out" / "m.stab"); }},
        // options
        {"option-dt", "a negative --dt", "m.msh", msh(tet_nodes, tet_element), {"dt"}, 2, "--dt -1"},
        {"option-poisson",
         "--poisson-ratio 0.5",
         "m.msh",
         msh(tet_nodes, tet_element),
         {"poisson"},
         2,
         "--poisson-ratio 0.5"},
        {"option-dt-overflow",
         "--dt 1e-300: the filter limit overflows",
         "m.msh",
         msh(tet_nodes, tet_element),
         {"--dt", "overflow", "must lie in"},
         2,
         "--dt 1e-300"},
        {"option-vector-count",
         "--gravity with two numbers",
         "m.msh",
         msh(tet_nodes, tet_element),
         {"--gravity", "expected 3 finite numbers, got 2"},
         2,
         "--gravity 0 -9.81"},
    };
    return c;
}

/// Run one case in a fresh folder `dir` (cwd for the tool, so that messages name relative paths):
/// earlier outputs of the same name are in place and must survive.
struct Outcome {
    stab::test::ToolRun run;
    bool skipped = false;
    std::string skip_reason;
};

const char* old_cache = "an earlier cache\n";
const char* old_vtu = "an earlier classified mesh\n";

Outcome run_case(const Case& c, const fs::path& dir) {
    fs::create_directories(dir);
    if (!c.file.empty())
        spit(dir / c.file, c.text);
    // The earlier run's outputs, beside the mesh and in --output-dir out.
    const std::string stem =
        c.file.empty() ? fs::path(c.args).stem().string() : fs::path(c.file).stem().string();
    spit(dir / (stem + ".stab"), old_cache);
    spit(dir / (stem + ".classified.vtu"), old_vtu);
    if (c.setup)
        c.setup(dir);
    Outcome o;
    std::string prefix = "cd '" + dir.string() + "' && ";
    std::string exe = STAB_PREP_EXE;
    if (c.needs_unprivileged) {
        if (::geteuid() != 0) {
            // not root: the permissions apply as they are
        } else if (std::system("command -v setpriv >/dev/null 2>&1") != 0) {
            o.skipped = true;
            o.skip_reason =
                "running as root without setpriv: cannot drop the privileges that ignore permissions";
            return o;
        } else {
            fs::permissions(dir, fs::perms::all);  // nobody may enter the folder and read the files
            for (const auto& e : fs::directory_iterator(dir))
                if (e.path().filename() != c.file && e.path().filename() != "locked")
                    fs::permissions(e.path(),
                                    fs::perms::owner_all | fs::perms::others_read | fs::perms::others_exec);
            o.run = stab::test::run_tool(
                "/bin/sh", "-c \"" + prefix + "setpriv --reuid=65534 --regid=65534 --clear-groups '" +
                               std::string(STAB_PREP_EXE) + "' " + c.args + " " + c.file + "\"");
            return o;
        }
    }
    o.run =
        stab::test::run_tool("/bin/sh", "-c \"" + prefix + "'" + exe + "' " + c.args + " " + c.file + "\"");
    return o;
}

std::vector<fs::path> listing(const fs::path& dir) {
    std::vector<fs::path> v;
    for (const auto& e : fs::recursive_directory_iterator(dir))
        v.push_back(fs::relative(e.path(), dir));
    std::sort(v.begin(), v.end());
    return v;
}

/// The first line of a message, with the case folder cut out, for the table.
std::string table_message(std::string err) {
    // the first line, and the first listed element of a validation message ("\n  tet 0 ...")
    const auto first = err.find('\n');
    if (first != std::string::npos && err.compare(first + 1, 2, "  ") == 0)
        err = err.substr(0, first) + ":" + err.substr(first + 2, err.find('\n', first + 1) - first - 2);
    else
        err = err.substr(0, first);
    std::string out;
    for (const char ch : err) {
        if (ch == '|')
            out += "\\|";
        else
            out += ch;
    }
    return out;
}

class BadInputCatalogue : public stab::test::TempDirTest {};

TEST_F(BadInputCatalogue, EveryCaseFailsCleanlyAndWritesNothing) {
    const auto cases = catalogue();
    ASSERT_GE(cases.size(), 25u);
    std::ostringstream table;
    table << "| case | what is wrong | exit | stab-prep says |\n|---|---|---|---|\n";
    for (const auto& c : cases) {
        SCOPED_TRACE(c.id);
        const fs::path d = dir() / c.id;
        const Outcome o = run_case(c, d);
        if (o.skipped) {
            std::cout << "[ SKIPPED  ] " << c.id << ": " << o.skip_reason << '\n';
            table << "| `" << c.id << "` | " << c.what << " | | skipped: " << o.skip_reason << " |\n";
            continue;
        }
        // The listing before the run, and every file's bytes, to compare after.
        const auto& r = o.run;
        EXPECT_EQ(r.status, c.status) << r.err;
        EXPECT_EQ(r.err.find("Sanitizer"), std::string::npos) << r.err;
        EXPECT_EQ(r.err.find("terminate"), std::string::npos) << r.err;
        EXPECT_TRUE(r.out.empty()) << r.out;
        EXPECT_NE(r.err.find("stab-prep"), std::string::npos) << r.err;
        for (const auto& part : c.expect)
            EXPECT_NE(r.err.find(part), std::string::npos) << part << "\n  in: " << r.err;
        const std::string stem =
            c.file.empty() ? fs::path(c.args).stem().string() : fs::path(c.file).stem().string();
        EXPECT_EQ(slurp(d / (stem + ".stab")), old_cache);
        EXPECT_EQ(slurp(d / (stem + ".classified.vtu")), old_vtu);
        for (const auto& f : listing(d)) {
            const std::string s = f.string();
            const bool expected =
                s == c.file || s == stem + ".stab" || s == stem + ".classified.vtu" ||
                (c.file.size() >= 4 && c.file.substr(c.file.size() - 4) == ".ele" && s == stem + ".node") ||
                s == "folder.msh" || s == "locked" || s == "plain" || s == "out" || s == "out/m.stab";
            EXPECT_TRUE(expected) << "unexpected file " << s;
        }
        fs::permissions(d, fs::perms::all);
        if (fs::exists(d / "locked"))
            fs::permissions(d / "locked", fs::perms::all);
        table << "| `" << c.id << "` | " << c.what << " | " << r.status << " | `" << table_message(r.err)
              << "` |\n";
    }
    if (const char* out = std::getenv("STAB_CATALOGUE_TABLE"))
        spit(out, table.str());
    // Every case is in the document.
    const std::string doc = slurp(fs::path(STAB_SOURCE_DIR) / "docs/robustness.md");
    for (const auto& c : cases)
        EXPECT_NE(doc.find("`" + c.id + "`"), std::string::npos)
            << c.id << " missing from docs/robustness.md";
}

}  // namespace
