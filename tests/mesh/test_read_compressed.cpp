// SPDX-License-Identifier: MIT
// Compressed .vtu files: every layout VTK writes (inline binary, appended raw, appended base64;
// zlib, LZ4, LZMA; UInt32 and UInt64 headers) reads back, and a damaged compression header
// (block count, block sizes, compressed sizes) is refused before VTK allocates from it: VTK 9.1
// otherwise allocates what the header says (exabytes: a crash under AddressSanitizer, a
// bad_alloc in Release) or divides by a zero block size. String arrays never reach VTK, which
// writes past one that holds more strings than it declares.

#include <cstdint>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <vtkCellArray.h>
#include <vtkFieldData.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkStringArray.h>
#include <vtkUnsignedCharArray.h>
#include <vtkUnstructuredGrid.h>
#include <vtkXMLUnstructuredGridWriter.h>

#include "mesh_files.hpp"
#include "vtk_cube.hpp"
#include "sanitizers.hpp"
#include "stab/core/error.hpp"
#include "stab/mesh/read.hpp"

namespace {

using namespace stab;
using namespace stab::test;
namespace fs = std::filesystem;

enum class Layout { inline_binary, appended_raw, appended_base64 };
enum class Compressor { zlib, lz4, lzma };

struct Variant {
    Layout layout;
    Compressor compressor;
    bool header64;
};

std::string name(const Variant& v) {
    const char* l[] = {"inline", "raw", "base64"};
    const char* c[] = {"zlib", "lz4", "lzma"};
    return std::string(l[int(v.layout)]) + "-" + c[int(v.compressor)] + (v.header64 ? "-u64" : "-u32");
}

/// The cube, written by VTK in `v`'s layout with 64-byte blocks (so that arrays span blocks).
void write_cube(const fs::path& file, const Variant& v) {
    const auto grid = vtk_cube_grid();
    vtkNew<vtkXMLUnstructuredGridWriter> writer;
    writer->SetFileName(file.c_str());
    writer->SetInputData(grid);
    if (v.layout == Layout::inline_binary) {
        writer->SetDataModeToBinary();
    } else {
        writer->SetDataModeToAppended();
        writer->SetEncodeAppendedData(v.layout == Layout::appended_base64);
    }
    if (v.compressor == Compressor::zlib)
        writer->SetCompressorTypeToZLib();
    if (v.compressor == Compressor::lz4)
        writer->SetCompressorTypeToLZ4();
    if (v.compressor == Compressor::lzma)
        writer->SetCompressorTypeToLZMA();
    if (v.header64)
        writer->SetHeaderTypeToUInt64();
    else
        writer->SetHeaderTypeToUInt32();
    writer->SetBlockSize(64);
    ASSERT_EQ(writer->Write(), 1);
}

/// Every layout; under the sanitizers (slow VTK reads) each layout with one compressor and
/// header size, so that every compressor and both header sizes still appear.
std::vector<Variant> variants() {
    std::vector<Variant> all;
    int n = 0;
    for (const auto l : {Layout::inline_binary, Layout::appended_raw, Layout::appended_base64})
        for (const auto c : {Compressor::zlib, Compressor::lz4, Compressor::lzma})
            for (const bool h : {false, true})
                if (!test::sanitized || n++ % 5 == 0)
                    all.push_back({l, c, h});
    return all;
}

// --- base64, to edit the headers of inline and encoded arrays -------------------------------

int b64_value(char c) {
    if (c >= 'A' && c <= 'Z')
        return c - 'A';
    if (c >= 'a' && c <= 'z')
        return c - 'a' + 26;
    if (c >= '0' && c <= '9')
        return c - '0' + 52;
    if (c == '+')
        return 62;
    if (c == '/')
        return 63;
    return -1;
}

std::vector<unsigned char> b64_decode(const std::string& s) {
    std::vector<unsigned char> out;
    for (std::size_t i = 0; i + 3 < s.size(); i += 4) {
        const int v[4] = {b64_value(s[i]), b64_value(s[i + 1]), b64_value(s[i + 2]), b64_value(s[i + 3])};
        const std::uint32_t bits = std::uint32_t(v[0]) << 18 | std::uint32_t(v[1]) << 12 |
                                   std::uint32_t(v[2] < 0 ? 0 : v[2]) << 6 |
                                   std::uint32_t(v[3] < 0 ? 0 : v[3]);
        out.push_back(static_cast<unsigned char>(bits >> 16));
        if (v[2] >= 0)
            out.push_back(static_cast<unsigned char>(bits >> 8));
        if (v[3] >= 0)
            out.push_back(static_cast<unsigned char>(bits));
    }
    return out;
}

std::string b64_encode(const std::vector<unsigned char>& b) {
    static const char* table = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    std::string s;
    for (std::size_t i = 0; i < b.size(); i += 3) {
        const std::uint32_t n = std::uint32_t(b[i]) << 16 |
                                (i + 1 < b.size() ? std::uint32_t(b[i + 1]) << 8 : 0) |
                                (i + 2 < b.size() ? std::uint32_t(b[i + 2]) : 0);
        s += table[(n >> 18) & 63];
        s += table[(n >> 12) & 63];
        s += i + 1 < b.size() ? table[(n >> 6) & 63] : '=';
        s += i + 2 < b.size() ? table[n & 63] : '=';
    }
    return s;
}

/// The compression header of the Points array of a file written by write_cube(): where it
/// starts in the file text, and how to read and rewrite its words.
class PointsHeader {
public:
    PointsHeader(std::string text, const Variant& v)
        : m_text(std::move(text)), m_v(v), m_word(v.header64 ? 8 : 4) {
        const auto points = m_text.find("<Points>");
        const auto array = m_text.find("<DataArray", points);
        const auto close = m_text.find('>', array);
        if (v.layout == Layout::inline_binary) {
            m_at = close + 1;  // (VTK 9.1 writes an InformationKey after the data of Points)
            while (std::isspace(static_cast<unsigned char>(m_text[m_at])))
                ++m_at;
        } else {
            const auto off = m_text.find("offset=\"", array);
            const std::size_t offset = std::stoul(m_text.substr(off + 8));
            m_at = m_text.find('_', m_text.find("<AppendedData")) + 1 + offset;
        }
    }
    std::uint64_t blocks() const { return get(0); }
    std::uint64_t get(std::size_t i) const {
        const auto h = header();
        std::uint64_t v = 0;
        for (std::size_t k = 0; k < m_word; ++k)
            v |= std::uint64_t(h[i * m_word + k]) << (8 * k);
        return v;
    }
    /// The file text with word `i` of the header set to `value` (truncated to the word size).
    std::string with(std::size_t i, std::uint64_t value) const {
        auto h = header();
        for (std::size_t k = 0; k < m_word; ++k)
            h[i * m_word + k] = static_cast<unsigned char>(value >> (8 * k));
        std::string t = m_text;
        if (m_v.layout == Layout::appended_raw) {
            t.replace(m_at, h.size(), std::string(h.begin(), h.end()));
        } else {
            const std::string enc = b64_encode(h);
            t.replace(m_at, enc.size(), enc);
        }
        return t;
    }

private:
    /// The whole header: 3 + #blocks words (a base64 header is one encoded unit).
    std::vector<unsigned char> header() const {
        const auto words = [&](std::size_t n) {
            if (m_v.layout == Layout::appended_raw)
                return std::vector<unsigned char>(
                    m_text.begin() + static_cast<std::ptrdiff_t>(m_at),
                    m_text.begin() + static_cast<std::ptrdiff_t>(m_at + n * m_word));
            return b64_decode(m_text.substr(m_at, (n * m_word + 2) / 3 * 4));
        };
        const auto first = words(3);
        std::uint64_t blocks = 0;
        for (std::size_t k = 0; k < m_word; ++k)
            blocks |= std::uint64_t(first[k]) << (8 * k);
        return words(3 + blocks);
    }
    std::string m_text;
    Variant m_v;
    std::size_t m_word;
    std::size_t m_at = 0;
};

std::string error_of(const fs::path& file) {
    try {
        mesh::read_mesh(file);
    } catch (const Exception& e) {
        return e.what();
    }
    return {};
}

TEST(ReadCompressedVtu, EveryLayoutReadsBack) {
    TempDir dir;
    for (const auto& v : variants()) {
        SCOPED_TRACE(name(v));
        const fs::path file = dir / (name(v) + ".vtu");
        write_cube(file, v);
        const TetMesh mesh = mesh::read_mesh(file);
        ASSERT_EQ(mesh.points.size(), 8u);
        ASSERT_EQ(mesh.tets.size(), 6u);
        for (int i = 0; i < 8; ++i)
            EXPECT_EQ(mesh.points[std::size_t(i)], cube_point(i));
        EXPECT_EQ(mesh.tets, cube_tets());
        // 8 points × 3 Float64 = 192 bytes in 64-byte blocks: three blocks
        const PointsHeader h(read_text(file), v);
        EXPECT_EQ(h.blocks(), 3u);
        EXPECT_EQ(h.get(1), 64u);
    }
}

TEST(ReadCompressedVtu, DamagedHeadersAreRefusedBeforeVtkAllocates) {
    TempDir dir;
    struct Damage {
        std::size_t word;
        std::uint64_t value;
        std::string expect;
    };
    for (const auto& v : variants()) {
        SCOPED_TRACE(name(v));
        const fs::path good = dir / "good.vtu";
        write_cube(good, v);
        const PointsHeader h(read_text(good), v);
        const std::uint64_t huge = v.header64 ? std::uint64_t(3) << 60 : 0xfffffff0u;
        const std::vector<Damage> damages = {
            {1, huge, "more than the data left can hold"},  // block size: VTK allocates it for its buffer
            {1, 0, "zero compression block size"},
            {2, 65, "last block larger than the block size"},
            {0, huge, "more compressed blocks"},  // VTK allocates a table of this many sizes
            {0, 0, "no compressed blocks for 192 declared bytes"},
            {3, huge, "compressed blocks longer than the data"},
            {3, 0, "block 0 is empty"},
            {1, 60, "the array declares 192"},  // three blocks of 60 bytes
        };
        for (const auto& d : damages) {
            SCOPED_TRACE("word " + std::to_string(d.word) + " = " + std::to_string(d.value));
            const fs::path bad = dir / "bad.vtu";
            write_text(bad, h.with(d.word, d.value));
            const std::string message = error_of(bad);
            EXPECT_EQ(message.rfind(bad.string() + ": ", 0), 0u) << message;
            EXPECT_NE(message.find("array"), std::string::npos) << message;
            EXPECT_NE(message.find(d.expect), std::string::npos) << message;
        }
    }
}

// vtkXMLDataParser takes the appended data to start one character past the blanks after the
// <AppendedData> tag if that character is '_', else at it (fuzz_vtu: with another character
// there VTK read block counts out of step and allocated 4 and 10 GB, while the check, looking
// for the '_' itself, checked elsewhere); and each appended array from its offset (one without
// made VTK ask for 2 GB).
TEST(ReadCompressedVtu, AppendedDataWithoutItsMarkOrAnOffsetIsRefused) {
    TempDir dir;
    for (const auto& v : variants()) {
        if (v.layout == Layout::inline_binary)
            continue;
        SCOPED_TRACE(name(v));
        const fs::path file = dir / "a.vtu";
        write_cube(file, v);
        const std::string text = read_text(file);
        const auto tag = text.find("<AppendedData");
        ASSERT_NE(tag, std::string::npos);
        const auto mark = text.find('_', tag);
        ASSERT_NE(mark, std::string::npos);
        ASSERT_EQ(text.find_first_not_of(" \t\r\n", text.find('>', tag) + 1), mark);
        const std::string refused = "the data of <AppendedData> do not start with the '_' that marks them";
        std::string without = text;  // the mark gone: VTK reads from the first byte of the data
        write_text(file, without.erase(mark, 1));
        EXPECT_NE(error_of(file).find(refused), std::string::npos) << error_of(file);
        std::string other = text;  // another character before it: VTK reads from there
        write_text(file, other.insert(mark, "("));
        EXPECT_NE(error_of(file).find(refused), std::string::npos) << error_of(file);
        std::string attribute = text;  // an attribute with a '_' in the tag changes nothing
        write_text(file, attribute.insert(tag + 13, " a_b=\"1\""));
        EXPECT_EQ(mesh::read_mesh(file).tets, cube_tets());
        // An appended array without its offset: VTK reads it from wherever it is.
        const auto offset = text.find(" offset=\"");
        ASSERT_NE(offset, std::string::npos);
        std::string no_offset = text;
        no_offset.replace(offset, 8, " offzet=");
        write_text(file, no_offset);
        EXPECT_NE(error_of(file).find("has format=\"appended\" but no offset"), std::string::npos)
            << error_of(file);
    }
}

// vtkXMLReader keeps one output array per name, and reads a second array of that name in the
// same section into none (fuzz_vtu: a null dereference in ReadArrayForCells).
TEST(ReadCompressedVtu, ArraysAreNamedOncePerSection) {
    TempDir dir;
    const auto grid = vtk_cube_grid();
    for (const char* n : {"fixed", "other"}) {
        vtkNew<vtkUnsignedCharArray> a;
        a->SetName(n);
        for (const auto f : cube_fixed())
            a->InsertNextValue(f);
        grid->GetPointData()->AddArray(a);
    }
    const fs::path file = dir / "n.vtu";
    vtkNew<vtkXMLUnstructuredGridWriter> writer;
    writer->SetFileName(file.c_str());
    writer->SetInputData(grid);
    writer->SetDataModeToAscii();
    ASSERT_EQ(writer->Write(), 1);
    const std::string text = read_text(file);
    const auto other = text.find("Name=\"other\"");
    ASSERT_NE(other, std::string::npos);
    for (const std::string& renamed : {std::string("Name=\"fixed\""), std::string("Name=\"&#102;ixed\"")}) {
        std::string twice = text;
        write_text(file, twice.replace(other, 12, renamed));
        EXPECT_NE(error_of(file).find("two arrays named 'fixed' in one <PointData>"), std::string::npos)
            << error_of(file);
    }
    std::string unnamed = text;
    write_text(file, unnamed.replace(other, 12, ""));
    EXPECT_NE(error_of(file).find("<DataArray> without a Name in <PointData>"), std::string::npos)
        << error_of(file);
    write_text(file, text);
    EXPECT_EQ(mesh::read_mesh(file).fixed, cube_fixed());
}

// vtkXMLReader 9.1 writes past a String array whose data hold more strings than it declares
// (fuzz_vtu). stab needs none, so each is blanked before VTK reads the file; one where numbers
// are needed is refused.
TEST(ReadCompressedVtu, StringArraysNeverReachVtk) {
    TempDir dir;
    enum class Mode { ascii, binary, appended };
    for (const Mode mode : {Mode::ascii, Mode::binary, Mode::appended}) {
        SCOPED_TRACE(int(mode));
        const auto grid = vtk_cube_grid();
        vtkNew<vtkStringArray> names;  // FieldData, as stab-prep's classified output has
        names->SetName("names");
        for (const char* n : {"well_shaped", "needle", "sliver"})
            names->InsertNextValue(n);
        grid->GetFieldData()->AddArray(names);
        vtkNew<vtkStringArray> labels;  // a point array
        labels->SetName("labels");
        for (const char* l : {"p0", "p1", "p2", "p3", "p4", "p5", "p6", "p7"})
            labels->InsertNextValue(l);
        grid->GetPointData()->AddArray(labels);
        vtkNew<vtkUnsignedCharArray> fixed;
        fixed->SetName("fixed");
        for (const auto f : cube_fixed())
            fixed->InsertNextValue(f);
        grid->GetPointData()->AddArray(fixed);
        const fs::path file = dir / "s.vtu";
        vtkNew<vtkXMLUnstructuredGridWriter> writer;
        writer->SetFileName(file.c_str());
        writer->SetInputData(grid);
        if (mode == Mode::ascii)
            writer->SetDataModeToAscii();
        if (mode == Mode::binary)
            writer->SetDataModeToBinary();
        if (mode == Mode::appended)
            writer->SetDataModeToAppended();
        ASSERT_EQ(writer->Write(), 1);
        const std::string text = read_text(file);
        // Fewer strings declared than the data hold: read, all else intact.
        const std::string declared = "NumberOfTuples=\"3\"";
        const auto at = text.find(declared);
        ASSERT_NE(at, std::string::npos);
        std::string damaged = text;
        damaged.replace(at, declared.size(), "NumberOfTuples=\"1\"");
        for (const std::string& t : {text, damaged}) {
            write_text(file, t);
            const TetMesh mesh = mesh::read_mesh(file);
            EXPECT_EQ(mesh.points.size(), 8u);
            EXPECT_EQ(mesh.tets, cube_tets());
            EXPECT_EQ(mesh.fixed, cube_fixed());
        }
        // A String array where VTK needs numbers: the points, or 'fixed'.
        const auto points = text.find("<Points>");
        ASSERT_NE(points, std::string::npos);
        const auto type = text.find("type=\"Float64\"", points);
        ASSERT_NE(type, std::string::npos);
        std::string bad_points = text;
        write_text(file, bad_points.replace(type, 14, "type=\"String\""));
        EXPECT_NE(error_of(file).find(
                      "a String <DataArray> in <Points>: VTK reads a mesh's points and cells as numbers"),
                  std::string::npos)
            << error_of(file);
        const auto fixed_at = text.find("Name=\"fixed\"");
        ASSERT_NE(fixed_at, std::string::npos);
        const auto fixed_type = text.rfind("type=\"UInt8\"", fixed_at);
        ASSERT_NE(fixed_type, std::string::npos);
        std::string bad_fixed = text;
        write_text(file, bad_fixed.replace(fixed_type, 12, "type=\"String\""));
        EXPECT_NE(error_of(file).find(
                      "a String <DataArray> in <PointData> named 'fixed': it must hold integers 0 or 1"),
                  std::string::npos)
            << error_of(file);
    }
}

}  // namespace
