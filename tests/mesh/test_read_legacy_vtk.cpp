// Legacy .vtk files: VTK 9.1's reader allocates (or loops) from every count in the file: FIELD
// array counts, each array's tuples x components, the length prefix of each binary string,
// CELLS / CELL_TYPES / LOOKUP_TABLE sizes, the lengths of vector INFORMATION keys. A damaged
// count made it ask for 2.5e18 bytes, and a malformed dataset FIELD array header made it
// dereference a null pointer (both found by fuzz_vtk; tests/fuzz/regressions/vtk/). The
// reader now walks the file first: these cases are refused with the file, the line and what
// is wrong, and files that VTK writes (binary and ASCII, with FIELD data, string arrays,
// METADATA and INFORMATION blocks) still read.

#include <cstdint>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <vtkCellData.h>
#include <vtkDoubleArray.h>
#include <vtkFieldData.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkStringArray.h>
#include <vtkUnsignedCharArray.h>
#include <vtkUnstructuredGrid.h>
#include <vtkUnstructuredGridWriter.h>

#include "mesh_files.hpp"
#include "vtk_cube.hpp"
#include "stab/core/error.hpp"
#include "stab/mesh/read.hpp"

namespace {

using namespace stab;
using namespace stab::test;
namespace fs = std::filesystem;

/// The cube with dataset FIELD data (a string array, a double array), the point array 'fixed'
/// and a cell array, written by VTK (format 5.1) in binary or ASCII.
std::string vtk_written_cube(const fs::path& file, bool binary) {
    const auto grid = vtk_cube_grid();
    vtkNew<vtkStringArray> names;
    names->SetName("names");
    for (const char* s : {"well_shaped", "needle", "sliver"}) names->InsertNextValue(s);
    vtkNew<vtkDoubleArray> dt;
    dt->SetName("dt");
    dt->InsertNextValue(1e-3);
    grid->GetFieldData()->AddArray(names);
    grid->GetFieldData()->AddArray(dt);
    vtkNew<vtkUnsignedCharArray> fixed;
    fixed->SetName("fixed");
    for (const auto f : cube_fixed()) fixed->InsertNextValue(f);
    grid->GetPointData()->AddArray(fixed);
    vtkNew<vtkDoubleArray> quality;
    quality->SetName("quality");
    for (int i = 0; i < 6; ++i) quality->InsertNextValue(0.1 * i);
    grid->GetCellData()->AddArray(quality);
    vtkNew<vtkUnstructuredGridWriter> writer;
    writer->SetFileName(file.c_str());
    writer->SetInputData(grid);
    if (binary) writer->SetFileTypeToBinary();
    else writer->SetFileTypeToASCII();
    EXPECT_EQ(writer->Write(), 1);
    return read_text(file);
}

/// 1-based line of byte `at` of `text`.
std::size_t line_at(const std::string& text, std::size_t at) {
    return 1 + static_cast<std::size_t>(std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(at), '\n'));
}

/// `text` with the first `from` replaced by `to` (which must be there).
std::string replaced(const std::string& text, const std::string& from, const std::string& to) {
    const auto at = text.find(from);
    EXPECT_NE(at, std::string::npos) << "no '" << from << "' in the file";
    if (at == std::string::npos) return text;
    return text.substr(0, at) + to + text.substr(at + from.size());
}

/// Reading `file` fails with "<file>:<line>: " and every one of `parts`.
void expect_refused(const fs::path& file, std::size_t line, const std::vector<std::string>& parts) {
    std::string message;
    try {
        mesh::read_mesh(file);
        ADD_FAILURE() << file << ": read without an error";
        return;
    } catch (const Error& e) {
        message = e.what();
    } catch (const std::exception& e) {
        ADD_FAILURE() << file << ": not a stab::Error: " << e.what();
        return;
    }
    const std::string prefix = file.string() + ":" + std::to_string(line) + ": ";
    EXPECT_EQ(message.rfind(prefix, 0), 0u) << "expected prefix " << prefix << "\n  got: " << message;
    for (const auto& part : parts) EXPECT_NE(message.find(part), std::string::npos) << part << "\n  in: " << message;
}

void expect_cube(const fs::path& file) {
    const TetMesh mesh = mesh::read_mesh(file);
    EXPECT_EQ(mesh.points.size(), 8u);
    EXPECT_EQ(mesh.tets.size(), 6u);
    ASSERT_EQ(mesh.fixed.size(), 8u);
    EXPECT_EQ(mesh.fixed, cube_fixed());
}

TEST(ReadLegacyVtk, FilesVtkWritesReadBack) {
    TempDir dir;
    for (const bool binary : {true, false}) {
        const fs::path file = dir / (binary ? "b.vtk" : "a.vtk");
        const std::string text = vtk_written_cube(file, binary);
        ASSERT_NE(text.find("FIELD FieldData 2"), std::string::npos);
        ASSERT_NE(text.find("names 1 3 string"), std::string::npos);
        SCOPED_TRACE(file.string());
        expect_cube(file);
    }
    // An INFORMATION block with a vector key (VTK writes one for a points array whose norm range
    // it has computed) is walked through as VTK reads it.
    const std::string ascii = legacy_vtk_text();
    const std::string info = replaced(ascii, "CELLS 6 30",
                                      "METADATA\nINFORMATION 1\nNAME L2_NORM_RANGE LOCATION vtkDataArray\n"
                                      "DATA 2 0 1.73205 \n\nCELLS 6 30");
    write_text(dir / "info.vtk", info);
    expect_cube(dir / "info.vtk");
}

// The fuzzer's case, made by hand: the length prefix of the second string of a binary FIELD
// string array damaged into an 8-byte length (VTK allocated that many bytes).
TEST(ReadLegacyVtk, DamagedBinaryStringLengthIsRefused) {
    TempDir dir;
    const fs::path file = dir / "s.vtk";
    const std::string text = vtk_written_cube(file, true);
    const std::string header = "names 1 3 string\n";
    const std::size_t at = text.find(header);
    ASSERT_NE(at, std::string::npos);
    const std::size_t first = at + header.size();  // 1-byte prefix 0xC0 | 11, then "well_shaped"
    ASSERT_EQ(static_cast<unsigned char>(text[first]), 0xC0u | 11u);
    const std::size_t second = first + 1 + 11;
    ASSERT_EQ(static_cast<unsigned char>(text[second]), 0xC0u | 6u);
    // Top two bits 00: an 8-byte big-endian length, 2^44 here.
    const std::string damaged = text.substr(0, second) + std::string("\x00\x00\x10\x00\x00\x00\x00\x00", 8) +
                                text.substr(second + 1);
    write_text(file, damaged);
    expect_refused(file, line_at(damaged, at),
                   {"FIELD 'FieldData' array 'names'", "string 2 of 3 x 1 string values declares 17592186044416 bytes",
                    "bytes left in the file"});
    // A 1-byte prefix longer than what is left: the last string cut short.
    const std::size_t third = second + 1 + 6;
    const std::string cut = text.substr(0, third + 3);
    write_text(file, cut);
    expect_refused(file, line_at(cut, at), {"string 3 of 3 x 1 string values declares 6 bytes, more than the 2 bytes left"});
}

TEST(ReadLegacyVtk, AbsurdCountsInBinaryFilesAreRefused) {
    TempDir dir;
    const fs::path file = dir / "c.vtk";
    const std::string text = vtk_written_cube(file, true);
    struct Case {
        std::string from, to;
        std::vector<std::string> parts;
    };
    const std::vector<Case> cases = {
        {"FIELD FieldData 2", "FIELD FieldData 900000000", {"FIELD 'FieldData': 900000000 arrays need 9900000000 bytes"}},
        {"FIELD FieldData 2", "FIELD FieldData -3", {"FIELD 'FieldData': negative number of arrays -3"}},
        {"dt 1 1 double", "dt 1 4000000000 double",
         {"FIELD 'FieldData' array 'dt': 4000000000 x 1 double values need 32000000000 bytes"}},
        {"dt 1 1 double", "dt 1 -1 double", {"array 'dt': negative size (-1 tuples of 1 components)"}},
        {"dt 1 1 double", "dt 0 1 double", {"array 'dt': 1 tuples of no components"}},
        // VTK 9.1 dereferences the null field data its reader returns for these (fuzz_vtk).
        {"dt 1 1 double", "dt 1 \f\x01 double", {"array 'dt': malformed header (expected <name> <components>"}},
        {"dt 1 1 double", "dt 1 1 quaternion", {"array 'dt': unsupported data type 'quaternion'"}},
        {"FIELD FieldData 2", "FIELD FieldData two", {"FIELD 'FieldData': malformed header"}},
        {"names 1 3 string", "names 1 3000000000000 string",
         {"array 'names': 3000000000000 x 1 string values need 3000000000000 bytes"}},
        {"CELLS 7 24", "CELLS 7000000000 24", {"CELLS offsets: 7000000000 x 1 vtktypeint64 values need 56000000000 bytes"}},
        {"CELL_TYPES 6", "CELL_TYPES 3000000000", {"CELL_TYPES: 3000000000 x 1 int values need 12000000000 bytes"}},
        {"quality 1 6 double", "quality 1 6000000000 double",
         {"array 'quality': 6000000000 x 1 double values need 48000000000 bytes"}},
    };
    for (const auto& c : cases) {
        SCOPED_TRACE(c.to);
        const std::string damaged = replaced(text, c.from, c.to);
        write_text(file, damaged);
        expect_refused(file, line_at(damaged, damaged.find(c.to)), c.parts);
    }
}

TEST(ReadLegacyVtk, AbsurdCountsInAsciiFilesAreRefused) {
    TempDir dir;
    const fs::path file = dir / "a.vtk";
    const std::string text = legacy_vtk_text();
    struct Case {
        std::string extra;  // appended to the point data
        std::string at;     // the line the message names
        std::vector<std::string> parts;
    };
    const std::vector<Case> cases = {
        {"LOOKUP_TABLE my 2000000000\n0 0 0 1\n", "LOOKUP_TABLE my",
         {"POINT_DATA LOOKUP_TABLE 'my': 2000000000 x 4 float values need 15999999999 bytes"}},
        {"LOOKUP_TABLE my -2\n", "LOOKUP_TABLE my", {"POINT_DATA LOOKUP_TABLE 'my': negative size -2"}},
        {"FIELD extra 1\nv 1 5 double\n1 2 3            \n", "v 1 5",
         {"FIELD 'extra' array 'v': the file ends after 3 of the 5 values of 5 x 1 double values"}},
        {"FIELD extra 1\ns 1 1000000 string\na\nb\n", "s 1 1000000",
         {"FIELD 'extra' array 's': 1000000 x 1 string values need a line each, more than the"}},
        {"FIELD extra 1\nv 1 3 double\n1 2field00 3\n", "v 1 3",
         {"FIELD 'extra' array 'v': value 2 of 3 x 1 double values, '2field00', is not a number"}},
        {"FIELD extra 1\nv 1 2 int\n1 2.5\n", "v 1 2", {"value 2 of 2 x 1 int values, '2.5', is not an integer"}},
        {"VECTORS v double\n1 2 3\n", "VECTORS v", {"POINT_DATA VECTORS 'v': 8 x 3 double values need 47 bytes"}},
        {"FIELD extra 1\nv 3 1 double\n1 2 3\nMETADATA\nINFORMATION 1\nNAME L2_NORM_RANGE LOCATION vtkDataArray\n"
         "DATA 2000000000 0 1\n\n",
         "NAME L2_NORM_RANGE", {"INFORMATION key L2_NORM_RANGE: 2000000000 values need 3999999999 bytes"}},
    };
    // A FIELD that declares more arrays than the file holds.
    {
        const std::string damaged = text + "FIELD extra 3\nv 1 3 double\n1 2 3" + std::string(40, ' ') + "\n";
        write_text(file, damaged);
        expect_refused(file, line_at(damaged, damaged.size()),
                       {"FIELD 'extra': the file ends after 1 of its 3 arrays"});
    }
    for (const auto& c : cases) {
        SCOPED_TRACE(c.extra);
        const std::string damaged = text + c.extra;
        write_text(file, damaged);
        expect_refused(file, line_at(damaged, damaged.find(c.at, text.size())), c.parts);
    }
    // The same additions with consistent counts read.
    for (const std::string extra : {"FIELD extra 1\nv 1 3 double\n1 2 3\n", "FIELD extra 1\ns 1 2 string\na\nb\n",
                                    "LOOKUP_TABLE my 1\n0 0 0 1\n"}) {
        SCOPED_TRACE(extra);
        write_text(file, text + extra);
        expect_cube(file);
    }
}

}  // namespace
