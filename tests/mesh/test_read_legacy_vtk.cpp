// SPDX-License-Identifier: MIT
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
/// and a cell array, written by VTK in binary or ASCII (format 5.1: OFFSETS / CONNECTIVITY; 4.2:
/// one "n id..." list).
std::string vtk_written_cube(const fs::path& file, bool binary,
                             int version = vtkDataWriter::VTK_LEGACY_READER_VERSION_5_1) {
    const auto grid = vtk_cube_grid();
    vtkNew<vtkStringArray> names;
    names->SetName("names");
    for (const char* s : {"well_shaped", "needle", "sliver"})
        names->InsertNextValue(s);
    vtkNew<vtkDoubleArray> dt;
    dt->SetName("dt");
    dt->InsertNextValue(1e-3);
    grid->GetFieldData()->AddArray(names);
    grid->GetFieldData()->AddArray(dt);
    vtkNew<vtkUnsignedCharArray> fixed;
    fixed->SetName("fixed");
    for (const auto f : cube_fixed())
        fixed->InsertNextValue(f);
    grid->GetPointData()->AddArray(fixed);
    vtkNew<vtkDoubleArray> quality;
    quality->SetName("quality");
    for (int i = 0; i < 6; ++i)
        quality->InsertNextValue(0.1 * i);
    grid->GetCellData()->AddArray(quality);
    vtkNew<vtkUnstructuredGridWriter> writer;
    writer->SetFileName(file.c_str());
    writer->SetInputData(grid);
    writer->SetFileVersion(version);
    if (binary)
        writer->SetFileTypeToBinary();
    else
        writer->SetFileTypeToASCII();
    EXPECT_EQ(writer->Write(), 1);
    return read_text(file);
}

/// 1-based line of byte `at` of `text`.
std::size_t line_at(const std::string& text, std::size_t at) {
    return 1 + static_cast<std::size_t>(
                   std::count(text.begin(), text.begin() + static_cast<std::ptrdiff_t>(at), '\n'));
}

/// `text` with the first `from` replaced by `to` (which must be there).
std::string replaced(const std::string& text, const std::string& from, const std::string& to) {
    const auto at = text.find(from);
    EXPECT_NE(at, std::string::npos) << "no '" << from << "' in the file";
    if (at == std::string::npos)
        return text;
    return text.substr(0, at) + to + text.substr(at + from.size());
}

/// Reading `file` fails with "<file>:<line>: " and every one of `parts`.
void expect_refused(const fs::path& file, std::size_t line, const std::vector<std::string>& parts) {
    std::string message;
    try {
        mesh::read_mesh(file);
        ADD_FAILURE() << file << ": read without an error";
        return;
    } catch (const Exception& e) {
        message = e.what();
    } catch (const std::exception& e) {
        ADD_FAILURE() << file << ": not a stab::Exception: " << e.what();
        return;
    }
    const std::string prefix = file.string() + ":" + std::to_string(line) + ": ";
    EXPECT_EQ(message.rfind(prefix, 0), 0u) << "expected prefix " << prefix << "\n  got: " << message;
    for (const auto& part : parts)
        EXPECT_NE(message.find(part), std::string::npos) << part << "\n  in: " << message;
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
    const std::string damaged =
        text.substr(0, second) + std::string("\x00\x00\x10\x00\x00\x00\x00\x00", 8) + text.substr(second + 1);
    write_text(file, damaged);
    expect_refused(
        file, line_at(damaged, at),
        {"FIELD 'FieldData' array 'names'", "string 2 of 3 x 1 string values declares 17592186044416 bytes",
         "bytes left in the file"});
    // A 1-byte prefix longer than what is left: the last string cut short.
    const std::size_t third = second + 1 + 6;
    const std::string cut = text.substr(0, third + 3);
    write_text(file, cut);
    expect_refused(file, line_at(cut, at),
                   {"string 3 of 3 x 1 string values declares 6 bytes, more than the 2 bytes left"});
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
        {"FIELD FieldData 2",
         "FIELD FieldData 900000000",
         {"FIELD 'FieldData': 900000000 arrays need 9900000000 bytes"}},
        {"FIELD FieldData 2", "FIELD FieldData -3", {"FIELD 'FieldData': negative number of arrays -3"}},
        {"dt 1 1 double",
         "dt 1 4000000000 double",
         {"FIELD 'FieldData' array 'dt': 4000000000 x 1 double values need 32000000000 bytes"}},
        {"dt 1 1 double", "dt 1 -1 double", {"array 'dt': negative size (-1 tuples of 1 components)"}},
        {"dt 1 1 double", "dt 0 1 double", {"array 'dt': 1 tuples of no components"}},
        // VTK 9.1 dereferences the null field data its reader returns for these (fuzz_vtk).
        {"dt 1 1 double",
         "dt 1 \f\x01 double",
         {"array 'dt': malformed header (expected <name> <components>"}},
        {"dt 1 1 double", "dt 1 1 quaternion", {"array 'dt': unsupported data type 'quaternion'"}},
        {"FIELD FieldData 2", "FIELD FieldData two", {"FIELD 'FieldData': malformed header"}},
        {"names 1 3 string",
         "names 1 3000000000000 string",
         {"array 'names': 3000000000000 x 1 string values need 3000000000000 bytes"}},
        {"CELLS 7 24",
         "CELLS 7000000000 24",
         {"CELLS offsets: 7000000000 x 1 vtktypeint64 values need 56000000000 bytes"}},
        {"CELL_TYPES 6",
         "CELL_TYPES 3000000000",
         {"CELL_TYPES: 3000000000 x 1 int values need 12000000000 bytes"}},
        {"quality 1 6 double",
         "quality 1 6000000000 double",
         {"array 'quality': 6000000000 x 1 double values need 48000000000 bytes"}},
    };
    for (const auto& c : cases) {
        SCOPED_TRACE(c.to);
        const std::string damaged = replaced(text, c.from, c.to);
        write_text(file, damaged);
        expect_refused(file, line_at(damaged, damaged.find(c.to)), c.parts);
    }
}

// VTK 9.1 reads a legacy (before 5.0) CELLS list by its per-cell counts into a buffer of the
// declared size and writes or reads past it when the counts disagree with that size (fuzz_vtk
// found it through a lower-case keyword and a version line without a minor number).
TEST(ReadLegacyVtk, InconsistentCellListsAreRefused) {
    TempDir dir;
    const fs::path file = dir / "c.vtk";
    const std::string text = legacy_vtk_text();
    const std::string last = "4 0 4 6 7\n";  // cube_tets()[5]
    ASSERT_NE(text.find(last), std::string::npos);
    struct Case {
        std::string from, to;  // a replacement in the text
        std::vector<std::string> parts;
    };
    const std::vector<Case> cases = {
        {last,
         "9 0 4 6 7\n",
         {"CELLS 6 30: cell 5 declares 9 points, more than the 4 values left in the list"}},
        {"CELLS 6 30\n4", "CELLS 6 30\n-4", {"CELLS 6 30: cell 0 has a negative point count -4"}},
        {"CELLS 6 30", "CELLS 5 30", {"CELLS 5 30: the 5 cells use 25 of the 30 list values"}},
        {last, "2 0 4 6 7\n", {"CELLS 6 30: the 6 cells use 28 of the 30 list values"}},
        {"CELLS 6 30", "CELLS 7 30", {"CELLS 7 30: the list ends after 6 of the 7 cells"}},
        {last,
         "4000000000 0 4 6 7\n",
         {"CELLS: value 26 of 30 x 1 int values, '4000000000', is not a 32-bit integer"}},
    };
    for (const auto& c : cases) {
        for (const std::string keyword : {"CELLS", "cells", "CeLlS"}) {
            SCOPED_TRACE(c.to + " / " + keyword);
            std::string damaged = replaced(text, c.from, c.to);
            damaged = replaced(damaged, "CELLS", keyword);
            write_text(file, damaged);
            expect_refused(file, line_at(damaged, damaged.find(keyword + " ")), c.parts);
        }
    }
    // The keyword after the last coordinate on its line, as VTK's token reader allows.
    {
        std::string damaged = replaced(replaced(text, last, "9 0 4 6 7\n"), "\nCELLS", " cells");
        write_text(file, damaged);
        expect_refused(file, line_at(damaged, damaged.find(" cells")), {"cell 5 declares 9 points"});
    }
    // "Version 5" without a minor number is version 0 to VTK: the old layout, checked as such.
    {
        std::string damaged = replaced(replaced(text, last, "9 0 4 6 7\n"), "Version 3.0", "Version 5");
        write_text(file, damaged);
        expect_refused(file, line_at(damaged, damaged.find("CELLS")), {"cell 5 declares 9 points"});
        write_text(file, replaced(text, "Version 3.0", "Version 5"));
        expect_cube(file);
    }
    // Binary, format 4.2: the first count of the list damaged into 2^31 - 1 and into -1.
    const std::string binary = vtk_written_cube(file, true, vtkDataWriter::VTK_LEGACY_READER_VERSION_4_2);
    const std::string header = "CELLS 6 30\n";
    const std::size_t at = binary.find(header);
    ASSERT_NE(at, std::string::npos) << "VTK wrote no 4.2 cell list";
    ASSERT_EQ(binary.substr(at + header.size(), 4), std::string("\0\0\0\x04", 4));
    for (const auto& [count, part] :
         {std::pair{std::string("\x7f\xff\xff\xff", 4), std::string("cell 0 declares 2147483647 points")},
          std::pair{std::string("\xff\xff\xff\xff", 4),
                    std::string("cell 0 has a negative point count -1")}}) {
        SCOPED_TRACE(part);
        const std::string damaged =
            binary.substr(0, at + header.size()) + count + binary.substr(at + header.size() + 4);
        write_text(file, damaged);
        expect_refused(file, line_at(damaged, at), {part});
    }
    write_text(file, binary);
    expect_cube(file);
}

// Each of these made VTK 9.1 hang, read out of step or out of bounds; found by fuzz_vtk or by
// reading vtkDataReader after it, each checked against VTK itself before the fix.
TEST(ReadLegacyVtk, WhatVtkWouldMisreadIsRefused) {
    TempDir dir;
    const fs::path file = dir / "m.vtk";
    const std::string text = legacy_vtk_text();
    const std::string points = "POINTS 8 double";
    struct Case {
        std::string from, to;  // a replacement in the text
        std::string at;        // the text on the line the message names
        std::vector<std::string> parts;
    };
    const std::vector<Case> cases = {
        // ReadArray's tail peeks 256 bytes at a time for a line end: VTK loops forever.
        {points,
         "FIELD f 1\ndt 1 1 double\n0.5" + std::string(300, ' ') + "\n" + points,
         "0.5",
         {"FIELD 'f' array 'dt': 256 or more blanks without a line end after the values"}},
        // vtkUnstructuredGrid::SetCells reads one type per cell: VTK read past the 2 types.
        {"CELL_TYPES 6\n10\n10\n10\n10\n10\n10\n",
         "CELL_TYPES 2\n10\n10\n",
         "CELL_TYPES 2",
         {"CELL_TYPES: 2 types, but CELLS gave 6 cells"}},
        // A line that begins with NUL is blank to VTK (strlen): it ends the METADATA block, the
        // next line is the second array, whose type VTK cannot read; it then dereferenced the
        // null FIELD (fuzz_vtk).
        {points,
         "FIELD f 2\na 1 1 double\n0.5\nMETADATA\n" + std::string(1, '\0') + "x\nb 1 1 quaternion\n\n" +
             points,
         "b 1 1",
         {"FIELD 'f' array 'b': unsupported data type 'quaternion'"}},
        {points, "POINTZ 8 double", "POINTZ", {"unknown keyword 'POINTZ'"}},
        {"SCALARS fixed", "SCALERS fixed", "SCALERS", {"POINT_DATA: unknown attribute 'SCALERS'"}},
        {"POINT_DATA 8", "POINT_DATA eight", "POINT_DATA", {"POINT_DATA: malformed count 'eight'"}},
        // Values out of the range of the type VTK's operator>> reads fail that read.
        {points, "FIELD f 1\nv 1 1 short\n70000\n" + points, "v 1 1", {"'70000', is not a 16-bit integer"}},
        {points,
         "FIELD f 1\nv 1 1 unsigned_int\n-1\n" + points,
         "v 1 1",
         {"'-1', is not an unsigned 32-bit integer"}},
        {points, "FIELD f 1\nv 1 1 float\n1e39\n" + points, "v 1 1", {"'1e39', is not a float"}},
        {points, "FIELD f 1\nv 1 1 double\n1e999\n" + points, "v 1 1", {"'1e999', is not a double"}},
        {points,
         "FIELD f 1\nv 1 1 double\n0.5\nMETADATA\nINFORMATION 1\nNAME L2_NORM_RANGE LOCATION vtkDataArray\n"
         "DATA 2 0 x1\n\n" +
             points,
         "NAME L2_NORM_RANGE",
         {"FIELD 'f' array 'v': INFORMATION key L2_NORM_RANGE: 'x1' is not a double"}},
        // vtkDataReader::DecodeString reads and writes past a short string with a '%' in it.
        {points,
         "FIELD f 1\ns 1 2 string\n%\nab\n" + points,
         "%\nab",
         {"string 1 of 2 x 1 string values: '%' has a '%' that does not start a %XX escape"}},
        {points,
         "FIELD f 1\n%4 1 1 double\n0.5\n" + points,
         "%4 1 1",
         {"FIELD 'f' array '%4': the name: '%4' has a '%'"}},
        {"SCALARS fixed", "SCALARS x%", "SCALARS", {"POINT_DATA SCALARS 'x%': the name: 'x%' has a '%'"}},
        // (no `from`: the file cut before POINTS, `to` appended)
        {"",
         "FIELD f 1\nv 1 1 double\n0.5\nMETADATA\nINFORMATION 2\nNAME L2_NORM_RANGE LOCATION vtkDataArray\n"
         "DATA 2 0 1\n",
         "v 1 1",
         {"METADATA: the file ends after 1 of the 2 INFORMATION keys"}},
    };
    for (const auto& c : cases) {
        SCOPED_TRACE(c.to);
        const std::string damaged =
            c.from.empty() ? text.substr(0, text.find(points)) + c.to : replaced(text, c.from, c.to);
        write_text(file, damaged);
        const std::size_t at = damaged.find(c.at);
        ASSERT_NE(at, std::string::npos);
        expect_refused(file, line_at(damaged, at), c.parts);
    }
    // What VTK reads as it should still reads: 255 blanks, a METADATA block ended by a line
    // that begins with NUL, an INFORMATION key whose block does not start with "DATA" (VTK
    // skips the key), names and strings with %XX escapes.
    for (const std::string& extra :
         {"FIELD f 1\ndt 1 1 double\n0.5" + std::string(255, ' ') + "\n",
          "FIELD f 2\na 1 1 double\n0.5\nMETADATA\n" + std::string(1, '\0') + "x\nb 1 1 double\n0.25\n",
          std::string("FIELD f 1\nv 1 1 double\n0.5\nMETADATA\nINFORMATION 1\n"
                      "NAME L2_NORM_RANGE LOCATION vtkDataArray\ndata 2 0 1\n\n"),
          std::string("FIELD f 1\na%20b 1 2 string\n%25\nx%41y\n")}) {
        SCOPED_TRACE(extra);
        write_text(file, replaced(text, points, extra + points));
        expect_cube(file);
    }
}

// vtkUnstructuredGrid::SetCells walks a polyhedron's faces out of the connectivity by the
// offsets (fuzz_vtk: damaged 5.1 offsets made it read far out of bounds): the offsets must start
// at 0, never decrease and end at the connectivity's size, and no cell may be a polyhedron.
TEST(ReadLegacyVtk, DamagedOffsetsAndCellTypesAreRefused) {
    TempDir dir;
    const fs::path file = dir / "o.vtk";
    const std::string text = vtk_written_cube(file, false);  // 5.1, ASCII
    const std::string offsets = "OFFSETS vtktypeint64\n0 4 8 12 16 20 24 \n";
    const std::string types = "CELL_TYPES 6\n10\n10\n10\n10\n10\n10\n";
    struct Case {
        std::string from, to, at;
        std::string part;
    };
    const std::vector<Case> cases = {
        {offsets, "OFFSETS vtktypeint64\n1 4 8 12 16 20 24 \n", "CELLS",
         "CELLS offsets: the first offset is 1, not 0"},
        {offsets, "OFFSETS vtktypeint64\n0 8 4 12 16 20 24 \n", "CELLS",
         "CELLS offsets: offset 2 (4) is less than the one before (8)"},
        {offsets, "OFFSETS vtktypeint64\n0 4 8 12 16 20 23 \n", "CELLS",
         "CELLS offsets: the last offset is 23, but the connectivity holds 24 values"},
        {types, "CELL_TYPES 6\n10\n10\n10\n10\n10\n42\n", "CELL_TYPES",
         "CELL_TYPES: cell 5 is a polyhedron (VTK cell type 42)"},
        {types, "CELL_TYPES 6\n10\n10\n10\n10\n10\n298\n", "CELL_TYPES",
         "CELL_TYPES: cell 5 has type 298, which is no VTK cell type"},
    };
    for (const auto& c : cases) {
        SCOPED_TRACE(c.to);
        const std::string damaged = replaced(text, c.from, c.to);
        write_text(file, damaged);
        expect_refused(file, line_at(damaged, damaged.find(c.at + " ")), {c.part});
    }
    // The binary file's offsets (big-endian 64-bit words) read as written.
    write_text(file, vtk_written_cube(file, true));
    expect_cube(file);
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
        {"LOOKUP_TABLE my 2000000000\n0 0 0 1\n",
         "LOOKUP_TABLE my",
         {"POINT_DATA LOOKUP_TABLE 'my': 2000000000 x 4 float values need 15999999999 bytes"}},
        {"LOOKUP_TABLE my -2\n", "LOOKUP_TABLE my", {"POINT_DATA LOOKUP_TABLE 'my': negative size -2"}},
        {"FIELD extra 1\nv 1 5 double\n1 2 3            \n",
         "v 1 5",
         {"FIELD 'extra' array 'v': the file ends after 3 of the 5 values of 5 x 1 double values"}},
        {"FIELD extra 1\ns 1 1000000 string\na\nb\n",
         "s 1 1000000",
         {"FIELD 'extra' array 's': 1000000 x 1 string values need a line each, more than the"}},
        {"FIELD extra 1\nv 1 3 double\n1 2field00 3\n",
         "v 1 3",
         {"FIELD 'extra' array 'v': value 2 of 3 x 1 double values, '2field00', is not a double"}},
        {"FIELD extra 1\nv 1 2 int\n1 2.5\n",
         "v 1 2",
         {"value 2 of 2 x 1 int values, '2.5', is not a 32-bit integer"}},
        {"VECTORS v double\n1 2 3\n",
         "VECTORS v",
         {"POINT_DATA VECTORS 'v': 8 x 3 double values need 47 bytes"}},
        {"FIELD extra 1\nv 3 1 double\n1 2 3\nMETADATA\nINFORMATION 1\nNAME L2_NORM_RANGE LOCATION "
         "vtkDataArray\n"
         "DATA 2000000000 0 1\n\n",
         "NAME L2_NORM_RANGE",
         {"INFORMATION key L2_NORM_RANGE: 2000000000 values need 3999999999 bytes"}},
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
    for (const std::string extra : {"FIELD extra 1\nv 1 3 double\n1 2 3\n",
                                    "FIELD extra 1\ns 1 2 string\na\nb\n", "LOOKUP_TABLE my 1\n0 0 0 1\n"}) {
        SCOPED_TRACE(extra);
        write_text(file, text + extra);
        expect_cube(file);
    }
}

}  // namespace
