// .vtu and legacy .vtk readers through VTK, with VTK's messages captured (vtk_quiet.hpp).
//
// VTK readers report a truncated or corrupt file on the output window and still return a
// (partial) grid, so any error message during the read makes the read fail. The grid is then
// checked: every cell must be a VTK_TETRA (nothing is skipped silently) with point ids in range.
// VTK allocates its arrays from the counts in the file's header, so those counts are checked
// against the file size first (and an allocation failure is reported, not thrown on).

#include <charconv>
#include <cctype>
#include <cmath>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <new>
#include <optional>
#include <stdexcept>
#include <string>

#include <vtkAlgorithm.h>
#include <vtkCellArray.h>
#include <vtkCellTypes.h>
#include <vtkDataArray.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkSmartPointer.h>
#include <vtkUnstructuredGrid.h>
#include <vtkUnstructuredGridReader.h>
#include <vtkXMLUnstructuredGridReader.h>

#include "text_reader.hpp"
#include "vtk_quiet.hpp"

namespace stab::mesh::detail {

namespace {

std::string at_point(vtkIdType i) { return "point " + std::to_string(i) + ": "; }
std::string at_cell(vtkIdType i) { return "cell " + std::to_string(i) + ": "; }

TetMesh from_grid(const std::filesystem::path& file, vtkUnstructuredGrid* grid) {
    if (!grid) fail(file, "the reader produced no unstructured grid");
    TetMesh mesh;
    mesh.source = file.string();
    const vtkIdType np = grid->GetNumberOfPoints();
    const vtkIdType nc = grid->GetNumberOfCells();
    if (np <= 0 || !grid->GetPoints()) fail(file, "no points");
    if (nc <= 0) fail(file, "no cells");
    check_point_count(file, 0, static_cast<std::size_t>(np));

    vtkDataArray* coords = grid->GetPoints()->GetData();
    mesh.points.resize(static_cast<std::size_t>(np));
    for (vtkIdType i = 0; i < np; ++i) {
        auto& p = mesh.points[static_cast<std::size_t>(i)];
        for (int c = 0; c < 3; ++c) {
            p[static_cast<std::size_t>(c)] = coords->GetComponent(i, c);
            if (!std::isfinite(p[static_cast<std::size_t>(c)]))
                fail(file, at_point(i) + "non-finite coordinate");
        }
    }

    vtkCellArray* cells = grid->GetCells();
    if (!cells || cells->GetNumberOfCells() != nc) fail(file, "the cell array does not match the cell count");
    {
        // A reader may pass inconsistent offsets through; GetCellAtId trusts them.
        vtkDataArray* offsets = cells->GetOffsetsArray();
        const vtkIdType connectivity = cells->GetNumberOfConnectivityIds();
        if (!offsets || offsets->GetNumberOfTuples() != nc + 1) fail(file, "the cell offsets do not match the cell count");
        vtkIdType previous = 0;
        for (vtkIdType i = 0; i <= nc; ++i) {
            const auto o = static_cast<vtkIdType>(offsets->GetComponent(i, 0));
            if ((i == 0 && o != 0) || o < previous || o > connectivity)
                fail(file, at_cell(i < nc ? i : nc - 1) + "corrupt cell offsets");
            previous = o;
        }
        if (previous != connectivity) fail(file, "the cell offsets do not cover the connectivity");
    }
    if (!grid->GetCellTypesArray() || grid->GetCellTypesArray()->GetNumberOfTuples() != nc)
        fail(file, "the cell types do not match the cell count");
    mesh.tets.resize(static_cast<std::size_t>(nc));
    vtkIdType size = 0;
    const vtkIdType* ids = nullptr;
    for (vtkIdType i = 0; i < nc; ++i) {
        const int type = grid->GetCellType(i);
        if (type != VTK_TETRA) {
            const char* name = vtkCellTypes::GetClassNameFromTypeId(type);
            fail(file, at_cell(i) + "is a " + (name ? name : "unknown cell") + " (VTK cell type " +
                           std::to_string(type) + "), not a VTK_TETRA (10): stab reads linear " +
                           "tetrahedra only");
        }
        cells->GetCellAtId(i, size, ids);
        if (size != 4) fail(file, at_cell(i) + "a VTK_TETRA with " + std::to_string(size) + " points");
        for (int k = 0; k < 4; ++k) {
            if (ids[k] < 0 || ids[k] >= np)
                fail(file, at_cell(i) + "point id " + std::to_string(ids[k]) + " is out of range [0, " +
                               std::to_string(np) + ")");
            mesh.tets[static_cast<std::size_t>(i)][static_cast<std::size_t>(k)] =
                static_cast<std::int32_t>(ids[k]);
        }
    }

    if (vtkAbstractArray* any = grid->GetPointData()->GetAbstractArray("fixed")) {
        vtkDataArray* fixed = vtkDataArray::SafeDownCast(any);
        if (!fixed) fail(file, "point array 'fixed' is not numeric");
        if (fixed->GetNumberOfComponents() != 1)
            fail(file, "point array 'fixed' has " + std::to_string(fixed->GetNumberOfComponents()) +
                           " components, expected 1");
        if (fixed->GetNumberOfTuples() != np)
            fail(file, "point array 'fixed' has " + std::to_string(fixed->GetNumberOfTuples()) +
                           " values for " + std::to_string(np) + " points");
        mesh.fixed.resize(static_cast<std::size_t>(np));
        for (vtkIdType i = 0; i < np; ++i) {
            const double v = fixed->GetComponent(i, 0);
            if (v != 0 && v != 1)
                fail(file, at_point(i) + "'fixed' is " + std::to_string(v) + ", expected 0 or 1");
            mesh.fixed[static_cast<std::size_t>(i)] = v != 0 ? 1 : 0;
        }
    }
    return mesh;
}

/// The first `max_bytes` of `file`.
std::string head_of(const std::filesystem::path& file, std::size_t max_bytes) {
    std::ifstream in(file, std::ios::binary);
    std::string head(max_bytes, '\0');
    in.read(head.data(), static_cast<std::streamsize>(max_bytes));
    head.resize(static_cast<std::size_t>(in.gcount()));
    return head;
}

/// The integer after the first `key` in `text`, if there is a `key`: -1 when it is malformed.
std::optional<std::int64_t> number_after(std::string_view text, std::string_view key) {
    const auto at = text.find(key);
    if (at == std::string_view::npos) return std::nullopt;
    std::size_t i = at + key.size();
    while (i < text.size() && (text[i] == ' ' || text[i] == '\t')) ++i;
    std::int64_t value = -1;
    const auto [ptr, ec] = std::from_chars(text.data() + i, text.data() + text.size(), value);
    if (ec != std::errc() || ptr == text.data() + i) return -1;
    return value;
}

/// How much of a file the pre-checks read: all of the XML of an appended file, and the start
/// of a large inline (ASCII or base64) one, whose later arrays are left to VTK.
constexpr std::size_t header_scan_bytes = std::size_t{16} << 20;

/// The value of `name="..."` in `tag`, if present.
std::optional<std::string_view> attribute(std::string_view tag, std::string_view name) {
    std::string key(1, ' ');
    key += name;
    key += "=\"";
    const auto at = tag.find(key);
    if (at == std::string_view::npos) return std::nullopt;
    const auto begin = at + key.size();
    const auto end = tag.find('"', begin);
    if (end == std::string_view::npos) return std::string_view{};
    return tag.substr(begin, end - begin);
}

/// "<name>", spelled so that GCC 12 raises no false -Wrestrict warning.
std::string bracketed(std::string_view name) {
    std::string s(1, '<');
    s += name;
    s += '>';
    return s;
}

/// Refuse attribute values that vtkXMLReader does not check before it relies on them: VTK 9.1
/// dereferences a null pointer on an unknown compressor class or array type.
void check_xml_attributes(const std::filesystem::path& file, std::string_view head) {
    const auto check = [&](std::string_view tag, std::string_view element, std::string_view name,
                           std::initializer_list<std::string_view> allowed) {
        const auto value = attribute(tag, name);
        if (!value) return;
        for (const auto a : allowed)
            if (*value == a) return;
        fail(file, bracketed(element) + " has " + std::string(name) + "=" + printable(*value) +
                       ", which VTK cannot read (corrupt file?)");
    };
    if (const auto at = head.find("<VTKFile"); at != std::string_view::npos) {
        const std::string_view tag = head.substr(at, head.find('>', at) - at);
        check(tag, "VTKFile", "compressor", {"vtkZLibDataCompressor", "vtkLZ4DataCompressor", "vtkLZMADataCompressor"});
        check(tag, "VTKFile", "header_type", {"UInt32", "UInt64"});
        check(tag, "VTKFile", "byte_order", {"LittleEndian", "BigEndian"});
    }
    for (const std::string_view element : {"<DataArray", "<Array"}) {
        for (auto at = head.find(element); at != std::string_view::npos; at = head.find(element, at + 1)) {
            const std::string_view tag = head.substr(at, head.find('>', at) - at);
            const std::string_view name = element.substr(1);
            if (!attribute(tag, "type"))
                fail(file, bracketed(name) + " without a type attribute, which VTK cannot read (corrupt file?)");
            check(tag, name, "type", {"Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64",
                                      "Float32", "Float64", "String", "Bit"});
            check(tag, name, "format", {"ascii", "binary", "appended"});
            const auto components = number_after(tag, "NumberOfComponents=\"");
            if (components && (*components < 1 || *components > 1000000))
                fail(file, bracketed(name) + " has NumberOfComponents " + std::to_string(*components) +
                               " (corrupt file?)");
            const auto tuples = number_after(tag, "NumberOfTuples=\"");
            if (tuples && *tuples < 0) fail(file, bracketed(name) + " has a negative NumberOfTuples");
            const auto offset = number_after(tag, " offset=\"");
            if (offset && *offset < 0) fail(file, bracketed(name) + " has a negative offset");
        }
    }
}

/// Check the block headers of zlib/LZ4/LZMA-compressed raw appended arrays before VTK divides
/// by their block size (a zero block size makes VTK 9.1 die of SIGFPE). Header words are
/// UInt32 unless header_type says UInt64, in the file's byte order.
void check_compressed_blocks(const std::filesystem::path& file, std::string_view head) {
    const auto root_at = head.find("<VTKFile");
    if (root_at == std::string_view::npos) return;
    const std::string_view root = head.substr(root_at, head.find('>', root_at) - root_at);
    if (!attribute(root, "compressor")) return;
    const std::size_t word = attribute(root, "header_type") == std::optional<std::string_view>("UInt64") ? 8 : 4;
    const bool big_endian = attribute(root, "byte_order") == std::optional<std::string_view>("BigEndian");
    const auto appended_at = head.find("<AppendedData");
    if (appended_at == std::string_view::npos) return;
    const std::string_view appended = head.substr(appended_at, head.find('>', appended_at) - appended_at);
    if (attribute(appended, "encoding") != std::optional<std::string_view>("raw")) return;
    const auto underscore = head.find('_', appended_at + appended.size());
    if (underscore == std::string_view::npos) return;
    const std::uint64_t data_start = underscore + 1;
    const std::uint64_t size = std::filesystem::file_size(file);
    std::ifstream in(file, std::ios::binary);
    const auto read_word = [&](std::uint64_t pos) -> std::uint64_t {
        unsigned char b[8] = {};
        in.seekg(static_cast<std::streamoff>(pos));
        in.read(reinterpret_cast<char*>(b), static_cast<std::streamsize>(word));
        std::uint64_t v = 0;
        for (std::size_t i = 0; i < word; ++i) v |= std::uint64_t(b[big_endian ? word - 1 - i : i]) << (8 * i);
        return v;
    };
    const std::string_view xml = head.substr(0, appended_at);
    for (const std::string_view element : {"<DataArray", "<Array"}) {
        for (auto at = xml.find(element); at != std::string_view::npos; at = xml.find(element, at + 1)) {
            const std::string_view tag = xml.substr(at, xml.find('>', at) - at);
            if (attribute(tag, "format") != std::optional<std::string_view>("appended")) continue;
            const auto offset = number_after(tag, " offset=\"");
            if (!offset || *offset < 0) continue;
            const std::uint64_t pos = data_start + static_cast<std::uint64_t>(*offset);
            const auto corrupt = [&](const char* what) {
                fail(file, "appended array at offset " + std::to_string(*offset) + ": " + what +
                               " (truncated or corrupt file?)");
            };
            if (pos > size || size - pos < 3 * word) corrupt("compression header past the end of the file");
            const std::uint64_t blocks = read_word(pos);
            const std::uint64_t block_size = read_word(pos + word);
            const std::uint64_t last_size = read_word(pos + 2 * word);
            if (blocks == 0) continue;
            if (block_size == 0) corrupt("zero compression block size");
            if (last_size > block_size) corrupt("last block larger than the block size");
            if (blocks > (size - pos) / word - 3) corrupt("more compressed blocks than the file holds");
            const std::uint64_t room = size - pos - (3 + blocks) * word;
            std::uint64_t total = 0;
            for (std::uint64_t b = 0; b < blocks; ++b) {
                const std::uint64_t compressed = read_word(pos + (3 + b) * word);
                if (compressed == 0) corrupt("an empty compressed block");
                total += compressed;
                if (total > room) corrupt("compressed blocks longer than the file");
            }
        }
    }
}

/// Refuse NumberOfPoints / NumberOfCells that no file of this size could hold. Compressed
/// arrays can be small, so the bound is loose (10⁵ : 1 on 12 bytes a point, 6 a cell): it stops
/// absurd counts from a corrupt header, not merely large ones.
void check_xml_counts(const std::filesystem::path& file) {
    const std::string head = head_of(file, header_scan_bytes);
    std::string_view xml = head;
    xml = xml.substr(0, xml.find("<AppendedData"));  // the binary data after it is not XML
    check_xml_attributes(file, xml);
    check_compressed_blocks(file, head);
    const auto size = static_cast<double>(std::filesystem::file_size(file));
    for (std::size_t at = head.find("<Piece"); at != std::string::npos; at = head.find("<Piece", at + 1)) {
        const std::string_view tag = std::string_view(head).substr(at, head.find('>', at) - at);
        const auto points = number_after(tag, "NumberOfPoints=\"");
        const auto cells = number_after(tag, "NumberOfCells=\"");
        if ((points && *points < 0) || (cells && *cells < 0))
            fail(file, "a <Piece> declares a negative or malformed NumberOfPoints or NumberOfCells");
        const double raw = 12.0 * double(points.value_or(0)) + 6.0 * double(cells.value_or(0));
        if (raw > 1e5 * size)
            fail(file, "a <Piece> declares " + std::to_string(points.value_or(0)) + " points and " +
                           std::to_string(cells.value_or(0)) + " cells, more than a file of " +
                           std::to_string(std::int64_t(size)) + " bytes can hold (corrupt header?)");
    }
}

/// Refuse POINTS / CELLS counts of a legacy file that its size cannot hold (no compression
/// there: a point takes at least 6 bytes as text, a cell list entry at least 2).
void check_legacy_counts(const std::filesystem::path& file) {
    const std::string head = head_of(file, header_scan_bytes);
    const auto size = static_cast<double>(std::filesystem::file_size(file));
    if (const auto points = number_after(head, "\nPOINTS ")) {
        if (*points < 0) fail(file, "malformed or negative POINTS count");
        if (6.0 * double(*points) > size)
            fail(file, "POINTS " + std::to_string(*points) + " is more than a file of " +
                           std::to_string(std::int64_t(size)) + " bytes can hold (truncated or corrupt?)");
    }
    if (const auto at = head.find("\nCELLS "); at != std::string::npos) {
        std::string_view rest = std::string_view(head).substr(at + 7);
        const auto cells = number_after(rest, "");
        rest = rest.substr(std::min(rest.size(), rest.find_first_of(" \t", rest.find_first_not_of(" \t"))));
        const auto ids = number_after(rest, "");
        if (!cells || !ids || *cells < 0 || *ids < 0) fail(file, "malformed or negative CELLS counts");
        if (2.0 * double(*ids) > size)
            fail(file, "CELLS " + std::to_string(*cells) + " " + std::to_string(*ids) +
                           " is more than a file of " + std::to_string(std::int64_t(size)) +
                           " bytes can hold (truncated or corrupt?)");
    }
}

/// Check that the legacy (version 2-4) CELLS list is consistent before VTK reads it: VTK's
/// reader trusts the per-cell counts and writes past its buffer when they overrun the declared
/// list size. Files in the 5.1 layout (OFFSETS / CONNECTIVITY) are checked after the read.
void check_legacy_cells(const std::filesystem::path& file) {
    const std::string text = read_file(file);
    std::size_t third_line = 0;  // "ASCII" or "BINARY"
    for (int l = 0; l < 2 && third_line != std::string::npos; ++l) {
        third_line = text.find('\n', third_line);
        if (third_line != std::string::npos) ++third_line;
    }
    const bool binary = third_line != std::string::npos && text.compare(third_line, 6, "BINARY") == 0;
    const std::size_t at = text.find("\nCELLS ");
    if (at == std::string::npos) return;
    const std::size_t eol = text.find('\n', at + 1);
    if (eol == std::string::npos) fail(file, "truncated after CELLS");
    const std::string_view header = std::string_view(text).substr(at + 7, eol - at - 7);
    std::int64_t cells = -1;
    std::int64_t size = -1;
    {
        const char* p = header.data();
        const char* end = header.data() + header.size();
        while (p < end && *p == ' ') ++p;
        p = std::from_chars(p, end, cells).ptr;
        while (p < end && *p == ' ') ++p;
        std::from_chars(p, end, size);
    }
    if (cells < 0 || size < 0) fail(file, "malformed CELLS line");
    std::size_t pos = eol + 1;
    if (text.compare(pos, 7, "OFFSETS") == 0) return;
    const auto bad = [&](std::int64_t cell) {
        fail(file, "cell " + std::to_string(cell) + ": the CELLS list (" + std::to_string(cells) + " cells, " +
                       std::to_string(size) + " values) is inconsistent: truncated or corrupt file");
    };
    std::int64_t used = 0;
    for (std::int64_t c = 0; c < cells; ++c) {
        std::int64_t k = 0;
        if (binary) {
            if (pos + 4 > text.size()) bad(c);
            const auto* b = reinterpret_cast<const unsigned char*>(text.data() + pos);
            k = static_cast<std::int32_t>(std::uint32_t(b[0]) << 24 | std::uint32_t(b[1]) << 16 |
                                          std::uint32_t(b[2]) << 8 | std::uint32_t(b[3]));
            if (k < 0 || static_cast<std::uint64_t>(k) > (text.size() - pos) / 4) bad(c);
            pos += 4 * static_cast<std::size_t>(k + 1);
        } else {
            for (std::int64_t j = 0; j <= k; ++j) {
                while (pos < text.size() && std::isspace(static_cast<unsigned char>(text[pos]))) ++pos;
                std::int64_t value = 0;
                const auto [ptr, ec] = std::from_chars(text.data() + pos, text.data() + text.size(), value);
                if (ec != std::errc()) bad(c);
                pos = static_cast<std::size_t>(ptr - text.data());
                if (j == 0) {
                    if (value < 0) bad(c);
                    k = value;
                }
            }
        }
        used += 1 + k;
        if (used > size) bad(c);
    }
    if (used != size) bad(cells - 1);
}

/// reader->Update(), with VTK's errors and the exceptions it lets through (a failed allocation,
/// std::length_error from corrupt compressed blocks) turned into stab::Error.
void update(vtkAlgorithm* reader, const VtkMessageCapture& capture, const std::filesystem::path& file) {
    try {
        reader->Update();
    } catch (const std::bad_alloc&) {
        fail(file, "out of memory while reading (does the header declare absurd counts?)");
    } catch (const std::exception& e) {  // VTK throws std::length_error on some corrupt data
        fail(file, std::string("cannot read (corrupt file?): VTK failed with ") + e.what());
    }
    if (capture.has_error())
        fail(file, "cannot read (truncated or corrupt file?): " + capture.first_error());
}

}  // namespace

TetMesh read_vtk_xml(const std::filesystem::path& file) {
    check_input_file(file);
    auto reader = vtkSmartPointer<vtkXMLUnstructuredGridReader>::New();
    VtkMessageCapture capture(reader);
    const std::string name = file.string();
    if (!reader->CanReadFile(name.c_str()))
        fail(file, "not a VTK XML UnstructuredGrid file (.vtu)");
    check_xml_counts(file);
    reader->SetFileName(name.c_str());
    update(reader, capture, file);
    return from_grid(file, reader->GetOutput());
}

TetMesh read_vtk_legacy(const std::filesystem::path& file) {
    check_input_file(file);
    auto reader = vtkSmartPointer<vtkUnstructuredGridReader>::New();
    VtkMessageCapture capture(reader);
    const std::string name = file.string();
    reader->SetFileName(name.c_str());
    if (!reader->IsFileUnstructuredGrid())
        fail(file, "not a legacy VTK UNSTRUCTURED_GRID file (.vtk)" +
                       (capture.has_error() ? ": " + capture.first_error() : std::string()));
    check_legacy_counts(file);
    check_legacy_cells(file);
    reader->ReadAllScalarsOn();
    reader->ReadAllFieldsOn();
    update(reader, capture, file);
    return from_grid(file, reader->GetOutput());
}

}  // namespace stab::mesh::detail
