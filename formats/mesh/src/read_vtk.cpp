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
#include <utility>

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

/// Largest uncompressed : compressed ratio each of VTK's compressors can reach, with room to
/// spare (deflate stops at 1032 : 1, LZ4 near 255 : 1; LZMA on constant data near 7000 : 1).
std::uint64_t max_expansion(std::string_view compressor) {
    if (compressor == "vtkZLibDataCompressor") return 1040;
    if (compressor == "vtkLZ4DataCompressor") return 260;
    return 16384;
}

/// Bytes of one element's value in a VTK array, 0 when unknown (String, Bit or missing).
std::uint64_t type_bytes(std::optional<std::string_view> type) {
    if (!type) return 0;
    for (const auto& [name, bytes] : {std::pair<std::string_view, std::uint64_t>{"Int8", 1}, {"UInt8", 1},
                                      {"Int16", 2}, {"UInt16", 2}, {"Int32", 4}, {"UInt32", 4}, {"Int64", 8},
                                      {"UInt64", 8}, {"Float32", 4}, {"Float64", 8}})
        if (*type == name) return bytes;
    return 0;
}

/// Decoded bytes of a base64 text, read lazily from `text` (whitespace before it is skipped;
/// the first byte that is not base64 ends it).
class Base64Bytes {
public:
    explicit Base64Bytes(std::string_view text) {
        std::size_t i = 0;
        while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i]))) ++i;
        std::size_t j = i;
        while (j < text.size() && value(text[j]) != -1) ++j;
        m_text = text.substr(i, j - i);
    }
    /// Decoded bytes available (padding excluded).
    std::uint64_t size() const {
        std::uint64_t n = m_text.size() / 4 * 3;
        if (m_text.size() >= 4 && m_text[m_text.size() - 1] == '=') --n;
        if (m_text.size() >= 4 && m_text[m_text.size() - 2] == '=') --n;
        return n;
    }
    /// `n` bytes from byte `at`; false when the text is shorter.
    bool read(std::uint64_t at, unsigned char* out, std::size_t n) const {
        if (at + n > size()) return false;
        for (std::size_t k = 0; k < n; ++k) {
            const std::uint64_t b = at + k, group = b / 3;
            const int v0 = value(m_text[4 * group]), v1 = value(m_text[4 * group + 1]);
            const int v2 = value(m_text[4 * group + 2]), v3 = value(m_text[4 * group + 3]);
            const std::uint32_t bits = std::uint32_t(v0) << 18 | std::uint32_t(v1) << 12 |
                                       std::uint32_t(v2 < 0 ? 0 : v2) << 6 | std::uint32_t(v3 < 0 ? 0 : v3);
            out[k] = static_cast<unsigned char>(bits >> (16 - 8 * (b % 3)));
        }
        return true;
    }

private:
    static int value(char c) {
        if (c >= 'A' && c <= 'Z') return c - 'A';
        if (c >= 'a' && c <= 'z') return c - 'a' + 26;
        if (c >= '0' && c <= '9') return c - '0' + 52;
        if (c == '+') return 62;
        if (c == '/') return 63;
        if (c == '=') return -2;  // padding: part of the text, no value
        return -1;
    }
    std::string_view m_text;
};

/// What the XML says about one compressed array: where it is, and how many bytes it holds
/// when the file says so (0: unknown).
struct CompressedArray {
    std::string where;           ///< "appended array at offset 96", "array 'types'", ...
    std::uint64_t expected = 0;  ///< uncompressed bytes the XML declares, 0 when unknown
};

/// Check one compression header: NumberOfBlocks, BlockUncompressedSize,
/// PartialLastBlockUncompressedSize, then one compressed size per block (words of `word`
/// bytes). `read(pos, out, n)` reads the header; `room` is the number of bytes of the header
/// and the blocks that the file holds from its start. VTK 9.1 allocates each block's
/// uncompressed size and the block table as they stand, so every size is bounded here by what
/// its compressed bytes can expand to and by the array's declared size.
template <class Read>
void check_compression_header(const std::filesystem::path& file, const CompressedArray& array, std::size_t word,
                              bool big_endian, std::uint64_t expansion, std::uint64_t room, const Read& read) {
    const auto corrupt = [&](const std::string& what) {
        fail(file, array.where + ": " + what + " (truncated or corrupt file?)");
    };
    const auto word_at = [&](std::uint64_t index) -> std::uint64_t {
        unsigned char b[8] = {};
        if (!read(index * word, b, word)) corrupt("compression header past the end of the data");
        std::uint64_t v = 0;
        for (std::size_t i = 0; i < word; ++i) v |= std::uint64_t(b[big_endian ? word - 1 - i : i]) << (8 * i);
        return v;
    };
    if (room < 3 * word) corrupt("compression header past the end of the data");
    const std::uint64_t blocks = word_at(0);
    const std::uint64_t block_size = word_at(1);
    const std::uint64_t last_size = word_at(2);
    if (blocks == 0) {
        if (array.expected) corrupt("no compressed blocks for " + std::to_string(array.expected) + " declared bytes");
        return;
    }
    if (block_size == 0) corrupt("zero compression block size");
    if (last_size > block_size) corrupt("last block larger than the block size");
    if (blocks > room / word - 3) corrupt("more compressed blocks (" + std::to_string(blocks) + ") than the data holds");
    std::uint64_t left = room - (3 + blocks) * word;
    std::uint64_t total = 0;  // uncompressed bytes
    for (std::uint64_t b = 0; b < blocks; ++b) {
        const std::uint64_t compressed = word_at(3 + b);
        if (compressed == 0) corrupt("block " + std::to_string(b) + " is empty");
        if (compressed > left) corrupt("compressed blocks longer than the data");
        left -= compressed;
        const std::uint64_t uncompressed = (b + 1 == blocks && last_size != 0) ? last_size : block_size;
        if (uncompressed > expansion * compressed + 64)
            corrupt("block " + std::to_string(b) + " claims " + std::to_string(uncompressed) + " bytes from " +
                    std::to_string(compressed) + " compressed ones, more than the compressor can produce");
        total += uncompressed;
        if (array.expected && total > array.expected + block_size)
            corrupt("the compressed blocks hold more than the " + std::to_string(array.expected) + " bytes declared");
    }
    if (array.expected && total != array.expected)
        corrupt("the compressed blocks hold " + std::to_string(total) + " bytes, the array declares " +
                std::to_string(array.expected));
}

/// The compressed arrays' block headers (zlib, LZ4 or LZMA; inline binary, appended raw or
/// appended base64), checked before VTK relies on them: a zero block size makes VTK 9.1 die
/// of SIGFPE, and absurd block sizes or counts make it allocate exabytes. Header words are
/// UInt32 unless header_type says UInt64, in the file's byte order. Inline arrays past the
/// first header_scan_bytes of the file are left to VTK.
void check_compressed_blocks(const std::filesystem::path& file, std::string_view head) {
    const auto root_at = head.find("<VTKFile");
    if (root_at == std::string_view::npos) return;
    const std::string_view root = head.substr(root_at, head.find('>', root_at) - root_at);
    const auto compressor = attribute(root, "compressor");
    if (!compressor) return;
    const std::uint64_t expansion = max_expansion(*compressor);
    const std::size_t word = attribute(root, "header_type") == std::optional<std::string_view>("UInt64") ? 8 : 4;
    const bool big_endian = attribute(root, "byte_order") == std::optional<std::string_view>("BigEndian");
    const std::uint64_t size = std::filesystem::file_size(file);

    // The appended section, if any: raw bytes or base64 text from just after its '_'.
    const auto appended_at = head.find("<AppendedData");
    bool appended_raw = false;
    std::uint64_t data_start = 0;
    if (appended_at != std::string_view::npos) {
        const std::string_view appended = head.substr(appended_at, head.find('>', appended_at) - appended_at);
        const auto underscore = head.find('_', appended_at + appended.size());
        if (underscore != std::string_view::npos) {
            data_start = underscore + 1;
            appended_raw = attribute(appended, "encoding") == std::optional<std::string_view>("raw");
        }
    }
    std::ifstream in(file, std::ios::binary);
    const std::string_view xml = head.substr(0, appended_at);

    std::int64_t points = -1, cells = -1;
    std::string_view section;  // the enclosing <Points>, <PointData>, <CellData>, <Cells> or <FieldData>
    for (std::size_t at = xml.find('<'); at != std::string_view::npos; at = xml.find('<', at + 1)) {
        const std::size_t close = xml.find('>', at);
        if (close == std::string_view::npos) break;
        const std::string_view tag = xml.substr(at, close - at);
        const auto is = [&](std::string_view name) {
            return tag.size() > name.size() && tag.compare(0, name.size(), name) == 0 &&
                   (tag[name.size()] == ' ' || tag[name.size()] == '/' || tag[name.size()] == '\n' ||
                    tag[name.size()] == '\t' || tag[name.size()] == '\r');
        };
        const auto is_exact = [&](std::string_view name) { return tag == name || is(name); };
        if (is("<Piece")) {
            points = number_after(tag, "NumberOfPoints=\"").value_or(-1);
            cells = number_after(tag, "NumberOfCells=\"").value_or(-1);
            continue;
        }
        bool entered = false;
        for (const std::string_view s : {"<Points", "<PointData", "<CellData", "<Cells", "<FieldData"})
            if (is_exact(s)) {
                section = s;
                entered = true;
            }
        if (entered) continue;
        if (tag.size() > 1 && tag[1] == '/' && !section.empty() && tag.substr(2) == section.substr(1)) {
            section = {};
            continue;
        }
        if (!is("<DataArray") && !is("<Array")) continue;
        const auto format = attribute(tag, "format");
        if (format != std::optional<std::string_view>("binary") && format != std::optional<std::string_view>("appended"))
            continue;
        if (format == std::optional<std::string_view>("appended") && data_start == 0) continue;

        // Declared size in bytes, when the XML gives it.
        const auto name = attribute(tag, "Name");
        CompressedArray array;
        array.where = name ? "array '" + std::string(*name) + "'" : std::string("an array");
        std::int64_t tuples = number_after(tag, "NumberOfTuples=\"").value_or(-1);
        if (tuples < 0) {
            if (section == "<Points" || section == "<PointData") tuples = points;
            else if (section == "<CellData" || (section == "<Cells" && name == std::optional<std::string_view>("types")))
                tuples = cells;
        }
        const std::int64_t components = number_after(tag, "NumberOfComponents=\"").value_or(1);
        const std::uint64_t value_bytes = type_bytes(attribute(tag, "type"));
        if (tuples >= 0 && components >= 1 && value_bytes) {
            const long double declared = static_cast<long double>(tuples) * components * value_bytes;
            if (declared > static_cast<long double>(size) * expansion)
                fail(file, array.where + " declares " + std::to_string(tuples) + " tuples, more than a file of " +
                               std::to_string(size) + " bytes can hold (corrupt header?)");
            array.expected = static_cast<std::uint64_t>(declared);
        }

        if (format == std::optional<std::string_view>("binary")) {
            // The data is the element's text: before its child elements (VTK writes an
            // InformationKey after the data of Points) or, if there is none there, after them.
            const std::size_t end_tag = xml.find(is("<DataArray") ? "</DataArray" : "</Array", close);
            if (end_tag == std::string_view::npos) continue;  // past the scanned head, or unterminated: VTK's to report
            std::size_t start = close + 1, end = xml.find('<', start);
            if (xml.substr(start, end - start).find_first_not_of(" \t\r\n") == std::string_view::npos) {
                start = xml.rfind('>', end_tag) + 1;
                end = end_tag;
            }
            const Base64Bytes text(xml.substr(start, end - start));
            check_compression_header(file, array, word, big_endian, expansion, text.size(),
                                     [&](std::uint64_t pos, unsigned char* out, std::size_t n) {
                                         return text.read(pos, out, n);
                                     });
            continue;
        }
        const auto offset = number_after(tag, " offset=\"");
        if (!offset || *offset < 0) continue;
        array.where = "appended " + array.where + " at offset " + std::to_string(*offset);
        const std::uint64_t pos = data_start + static_cast<std::uint64_t>(*offset);
        if (pos > size) fail(file, array.where + ": the offset is past the end of the file (truncated or corrupt file?)");
        if (appended_raw) {
            check_compression_header(file, array, word, big_endian, expansion, size - pos,
                                     [&](std::uint64_t from, unsigned char* out, std::size_t n) {
                                         in.clear();
                                         in.seekg(static_cast<std::streamoff>(pos + from));
                                         in.read(reinterpret_cast<char*>(out), static_cast<std::streamsize>(n));
                                         return in.gcount() == static_cast<std::streamsize>(n);
                                     });
        } else if (pos < head.size()) {
            const Base64Bytes text(head.substr(pos));
            check_compression_header(file, array, word, big_endian, expansion, text.size(),
                                     [&](std::uint64_t p, unsigned char* out, std::size_t n) {
                                         return text.read(p, out, n);
                                     });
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
