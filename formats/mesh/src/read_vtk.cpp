// .vtu and legacy .vtk readers through VTK, with VTK's messages captured (vtk_quiet.hpp).
//
// VTK readers report a truncated or corrupt file on the output window and still return a
// (partial) grid, so any error message during the read makes the read fail. The grid is then
// checked: every cell must be a VTK_TETRA (nothing is skipped silently) with point ids in range.
// VTK allocates its arrays from the counts in the file's header, so those counts are checked
// against the file size first (and an allocation failure is reported, not thrown on).

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <cstdlib>
#include <iomanip>
#include <sstream>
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
#include <vtkInformationDoubleKey.h>
#include <vtkInformationDoubleVectorKey.h>
#include <vtkInformationIdTypeKey.h>
#include <vtkInformationIntegerKey.h>
#include <vtkInformationIntegerVectorKey.h>
#include <vtkInformationKeyLookup.h>
#include <vtkInformationStringKey.h>
#include <vtkInformationStringVectorKey.h>
#include <vtkInformationUnsignedLongKey.h>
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

/// Walk a legacy file as vtkDataReader 9.1 reads it and bound, before VTK sees them, every count
/// it allocates or loops from: FIELD array counts, each array's tuples x components, the
/// length prefix of each binary string, CELLS / CELL_TYPES / LOOKUP_TABLE sizes, the lengths of
/// vector INFORMATION keys. Each is checked against the bytes left in the file from where its
/// data starts (binary: the exact byte count; ASCII: a value takes at least 2 bytes, a string a
/// line), and ASCII arrays must hold as many values as they declare. The walk stops, leaving the
/// message to VTK, at anything VTK itself refuses without allocating (an unknown keyword or
/// type, a malformed number).
class LegacyWalk {
public:
    LegacyWalk(const std::filesystem::path& file, std::string_view text) : m_file(file), m_text(text) {}

    void run() {
        std::string_view first;
        if (!line(first) || !skip_line() || !line(m_format)) return;
        const auto version = first.find("Version");
        if (version != std::string_view::npos) {
            std::int64_t major = 0;
            std::string_view v = first.substr(version + 7);
            while (!v.empty() && v.front() == ' ') v.remove_prefix(1);
            std::from_chars(v.data(), v.data() + v.size(), major);
            m_new_cells = major >= 5;
        }
        m_binary = lower(m_format).rfind("binary", 0) == 0;
        if (lower(token()).rfind("dataset", 0) != 0) return;
        token();  // UNSTRUCTURED_GRID (checked by the caller)
        while (!m_stop) {
            const std::size_t at = skip_space();
            const std::string key = lower(token());
            if (key.empty()) return;
            if (key.rfind("field", 0) == 0) {
                if (!field(at)) return;
            } else if (key.rfind("points", 0) == 0) {
                std::int64_t n = 0;
                if (!integer(n)) return;
                if (!array(at, "POINTS", std::string(token()), n, 3)) return;
            } else if (key.rfind("cells", 0) == 0) {
                if (!cells(at)) return;
            } else if (key.rfind("cell_types", 0) == 0) {
                std::int64_t n = 0;
                if (!integer(n)) return;
                if (!array(at, "CELL_TYPES", "int", n, 1, false)) return;
            } else if (key.rfind("cell_data", 0) == 0 || key.rfind("point_data", 0) == 0) {
                attributes(at, key.rfind("cell_data", 0) == 0);
                return;
            } else {
                return;  // VTK: "Unrecognized keyword"
            }
        }
    }

private:
    static std::string lower(std::string_view s) {
        std::string out(s);
        for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
        return out;
    }
    std::size_t left() const { return m_text.size() - m_pos; }
    std::size_t line_of(std::size_t at) const {
        return 1 + static_cast<std::size_t>(std::count(m_text.begin(), m_text.begin() + static_cast<std::ptrdiff_t>(std::min(at, m_text.size())), '\n'));
    }
    [[noreturn]] void fail_here(std::size_t at, const std::string& what) const { fail_at(m_file, line_of(at), what); }

    std::size_t skip_space() {
        while (m_pos < m_text.size() && std::isspace(static_cast<unsigned char>(m_text[m_pos]))) ++m_pos;
        return m_pos;
    }
    /// istream >> char[256]: up to 255 non-space bytes.
    std::string_view token() {
        skip_space();
        const std::size_t begin = m_pos;
        while (m_pos < m_text.size() && m_pos - begin < 255 && !std::isspace(static_cast<unsigned char>(m_text[m_pos])))
            ++m_pos;
        return m_text.substr(begin, m_pos - begin);
    }
    /// istream >> integer; false where VTK's read fails.
    bool integer(std::int64_t& value) {
        skip_space();
        std::size_t p = m_pos;
        if (p < m_text.size() && m_text[p] == '+') ++p;
        const auto [ptr, ec] = std::from_chars(m_text.data() + p, m_text.data() + m_text.size(), value);
        if (ec != std::errc()) return false;
        m_pos = static_cast<std::size_t>(ptr - m_text.data());
        return true;
    }
    /// getline: the rest of the current line, '\r' dropped; false at the end of the file.
    bool line(std::string_view& out) {
        if (m_pos >= m_text.size()) return false;
        const std::size_t eol = std::min(m_text.find('\n', m_pos), m_text.size());
        out = m_text.substr(m_pos, eol - m_pos);
        if (!out.empty() && out.back() == '\r') out.remove_suffix(1);
        m_pos = std::min(eol + 1, m_text.size());
        return true;
    }
    bool skip_line() {
        std::string_view ignored;
        return line(ignored);
    }

    /// Whether all of `text` is what istream >> reads as an integer, or a floating-point value.
    static bool is_number(std::string_view text, bool integral) {
        std::size_t i = 0;
        if (i < text.size() && (text[i] == '+' || text[i] == '-')) ++i;
        const std::string_view rest = text.substr(i);
        if (rest.empty()) return false;
        if (integral) {
            std::uint64_t v = 0;
            const auto [ptr, ec] = std::from_chars(rest.data(), rest.data() + rest.size(), v);
            return ec == std::errc() && ptr == rest.data() + rest.size();
        }
        if (!(std::isdigit(static_cast<unsigned char>(rest[0])) || rest[0] == '.')) return false;  // no inf, nan
        double v = 0;
        const auto [ptr, ec] = std::from_chars(rest.data(), rest.data() + rest.size(), v);
        return (ec == std::errc() || ec == std::errc::result_out_of_range) && ptr == rest.data() + rest.size();
    }

    [[noreturn]] void too_big(std::size_t at, const std::string& where, const std::string& what, long double need) const {
        std::ostringstream s;
        s << where << ": " << what << " need" << (need == 1 ? "s " : " ") << std::setprecision(20) << need
          << " bytes, more than the " << left() << " bytes left in the file (truncated or corrupt file?)";
        fail_here(at, s.str());
    }

    /// vtkDataReader::ReadArray(type, tuples, components), then the METADATA block after it.
    bool array(std::size_t at, const std::string& where, const std::string& type_text, std::int64_t tuples,
               std::int64_t components, bool with_metadata = true) {
        const std::string type = lower(type_text);
        if (tuples < 0 || components < 0)
            fail_here(at, where + ": negative size (" + std::to_string(tuples) + " tuples of " +
                              std::to_string(components) + " components)");
        if (components == 0 && tuples > 0) fail_here(at, where + ": " + std::to_string(tuples) + " tuples of no components");
        const long double values = static_cast<long double>(tuples) * static_cast<long double>(components);
        const std::string count = std::to_string(tuples) + " x " + std::to_string(components) + " " + type + " values";
        std::uint64_t bytes = 0;  // binary: bytes per value; 0: bits, strings, variants
        bool bits = false, strings = false, variants = false;
        if (type.rfind("bit", 0) == 0) bits = true;
        else if (type == "char" || type == "signed_char" || type.rfind("unsigned_char", 0) == 0) bytes = 1;
        else if (type.rfind("short", 0) == 0 || type.rfind("unsigned_short", 0) == 0) bytes = 2;
        else if (type.rfind("vtkidtype", 0) == 0 || type.rfind("int", 0) == 0 || type.rfind("unsigned_int", 0) == 0) bytes = 4;
        else if (type.rfind("long", 0) == 0 || type.rfind("unsigned_long", 0) == 0 || type.rfind("vtktypeint64", 0) == 0 ||
                 type.rfind("vtktypeuint64", 0) == 0) bytes = 8;
        else if (type.rfind("float", 0) == 0) bytes = 4;
        else if (type.rfind("double", 0) == 0) bytes = 8;
        else if (type.rfind("string", 0) == 0 || type.rfind("utf8_string", 0) == 0) strings = true;
        else if (type.rfind("variant", 0) == 0) variants = true;
        else return false;  // VTK: "Unsupported data type"

        if (strings && m_binary) {
            skip_line();
            if (values > static_cast<long double>(left())) too_big(at, where, count, values);
            for (std::int64_t k = 0; k < static_cast<std::int64_t>(values); ++k) {
                if (left() < 1) too_big(at, where, "string " + std::to_string(k + 1) + " of " + count, 1);
                const auto first = static_cast<unsigned char>(m_text[m_pos]);
                const std::size_t header = (first >> 6) == 3 ? 1 : (first >> 6) == 2 ? 2 : (first >> 6) == 1 ? 4 : 8;
                if (left() < header)
                    too_big(at, where, "the length of string " + std::to_string(k + 1) + " of " + count, header);
                std::uint64_t length = 0;
                for (std::size_t b = 0; b < header; ++b)
                    length = length << 8 | static_cast<unsigned char>(m_text[m_pos + b]);
                if (header < 8) length &= (std::uint64_t{1} << (8 * header - 2)) - 1;
                m_pos += header;
                if (length > left())
                    fail_here(at, where + ": string " + std::to_string(k + 1) + " of " + count + " declares " +
                                      std::to_string(length) + " bytes, more than the " + std::to_string(left()) +
                                      " bytes left in the file (truncated or corrupt file?)");
                m_pos += static_cast<std::size_t>(length);
            }
        } else if (strings) {
            skip_line();
            const auto lines = static_cast<long double>(std::count(m_text.begin() + static_cast<std::ptrdiff_t>(m_pos), m_text.end(), '\n') + 1);
            if (values > lines)
                fail_here(at, where + ": " + count + " need a line each, more than the " +
                                  std::to_string(static_cast<std::int64_t>(lines)) +
                                  " lines left in the file (truncated or corrupt file?)");
            for (std::int64_t k = 0; k < static_cast<std::int64_t>(values); ++k) skip_line();
        } else if (m_binary && !variants) {
            if (values > 0) {
                skip_line();
                const long double need = bits ? std::ceil(values / 8) : values * static_cast<long double>(bytes);
                if (need > static_cast<long double>(left())) too_big(at, where, count, need);
                m_pos += static_cast<std::size_t>(need);
            }
        } else {
            const long double tokens = variants ? 2 * values : values;
            if (tokens > static_cast<long double>(left() + 1) / 2) too_big(at, where, count, 2 * tokens - 1);
            // Each value must be a whole number of its type: VTK's stream would read a prefix
            // ("1field00" as 1), and its Peek then clears the failure, so that the rest of the
            // token is read as the next keyword (a "field..." there made VTK 9.1 dereference a
            // null FIELD: fuzz_vtk).
            const bool integral = type.rfind("float", 0) != 0 && type.rfind("double", 0) != 0;
            for (std::int64_t k = 0; k < static_cast<std::int64_t>(tokens); ++k) {
                const std::string_view value = token();
                if (value.empty())
                    fail_here(at, where + ": the file ends after " + std::to_string(k) + " of the " +
                                      std::to_string(static_cast<std::int64_t>(tokens)) + " values of " + count +
                                      " (truncated file or wrong count)");
                if (!variants && !is_number(value, integral))
                    fail_here(at, where + ": value " + std::to_string(k + 1) + " of " + count + ", " +
                                      printable(value) + ", is not " + (integral ? "an integer" : "a number") +
                                      " (corrupt file?)");
            }
        }
        if (with_metadata && !metadata(components)) m_stop = true;
        return true;
    }

    /// The blank lines and the optional METADATA block after an array (ReadArray's tail).
    bool metadata(std::int64_t components) {
        while (true) {
            std::size_t p = m_pos;
            while (p < m_text.size() && (m_text[p] == ' ' || m_text[p] == '\r')) ++p;
            if (p < m_text.size() && m_text[p] == '\n') {
                m_pos = p + 1;
                continue;
            }
            break;
        }
        if (left() < 8 || lower(m_text.substr(m_pos, 8)) != "metadata") return true;
        skip_line();
        std::string_view l;
        while (line(l)) {
            const std::string low = lower(l);
            if (low.empty()) break;
            if (low.rfind("component_names", 0) == 0) {
                for (std::int64_t i = 0; i < components && skip_line(); ++i) {
                }
                continue;
            }
            int keys = 0;
            if (low.rfind("information", 0) == 0 && std::sscanf(low.c_str(), "information %d", &keys) == 1)
                if (!information(keys)) return false;
        }
        return true;
    }

    /// vtkDataReader::ReadInformation: the key classes say how each DATA block is laid out.
    bool information(int keys) {
        for (int k = 0; k < keys; ++k) {
            std::string_view l;
            std::size_t at = m_pos;
            do {
                at = m_pos;
                if (!line(l)) return false;
            } while (l.empty());
            if (l.rfind("NAME ", 0) != 0) continue;
            char name[256] = {}, location[256] = {};
            const std::string text(l.substr(0, 255));
            if (std::sscanf(text.c_str(), "NAME %255s LOCATION %255s", name, location) != 2) continue;
            vtkInformationKey* key = vtkInformationKeyLookup::Find(name, location);
            if (!key) continue;
            const bool numbers = vtkInformationDoubleVectorKey::SafeDownCast(key) || vtkInformationIntegerVectorKey::SafeDownCast(key);
            const bool lines = vtkInformationStringVectorKey::SafeDownCast(key) != nullptr;
            if (vtkInformationStringKey::SafeDownCast(key)) {
                skip_line();
            } else if (numbers || lines) {
                std::int64_t length = 0;
                if (lower(token()) != "data" || !integer(length)) return false;
                const std::string where = std::string("INFORMATION key ") + name;
                if (length < 0) fail_here(at, where + ": negative length " + std::to_string(length));
                if (numbers) {
                    if (static_cast<long double>(length) > static_cast<long double>(left() + 1) / 2)
                        too_big(at, where, std::to_string(length) + " values", 2.0L * length - 1);
                    for (std::int64_t i = 0; i < length; ++i) token();
                    skip_line();
                } else {
                    skip_line();
                    for (std::int64_t i = 0; i < length && skip_line(); ++i) {
                    }
                }
            } else if (vtkInformationDoubleKey::SafeDownCast(key) || vtkInformationIdTypeKey::SafeDownCast(key) ||
                       vtkInformationIntegerKey::SafeDownCast(key) || vtkInformationUnsignedLongKey::SafeDownCast(key)) {
                token();
                token();
                skip_line();
            }
        }
        return true;
    }

    /// FIELD name numArrays, then each array: name components tuples type data (or NULL_ARRAY).
    /// Anything VTK cannot read here is refused, not left to VTK: vtkUnstructuredGridReader 9.1
    /// dereferences the null field data that ReadFieldData then returns (found by fuzz_vtk).
    bool field(std::size_t at) {
        const std::string name(token());
        std::int64_t arrays = 0;
        const std::string where = "FIELD " + printable(name);
        if (name.empty() || !integer(arrays))
            fail_here(at, where + ": malformed header (expected FIELD <name> <number of arrays>)");
        if (arrays < 0) fail_here(at, where + ": negative number of arrays " + std::to_string(arrays));
        // Each array takes at least a NULL_ARRAY line; VTK allocates a table of them first.
        if (static_cast<long double>(arrays) * 11 > static_cast<long double>(left()) + 11)
            too_big(at, where, std::to_string(arrays) + " arrays", 11.0L * arrays);
        for (std::int64_t i = 0; i < arrays && !m_stop; ++i) {
            const std::size_t array_at = skip_space();
            const std::string_view array_name = token();
            if (array_name.empty())
                fail_here(array_at, where + ": the file ends after " + std::to_string(i) + " of its " +
                                        std::to_string(arrays) + " arrays (truncated file or wrong count)");
            if (array_name == "NULL_ARRAY") continue;
            const std::string array_where = where + " array " + printable(array_name);
            std::int64_t components = 0, tuples = 0;
            if (!integer(components) || !integer(tuples))
                fail_here(array_at, array_where + ": malformed header (expected <name> <components> <tuples> <type>)");
            const std::string type(token());
            if (!array(array_at, array_where, type, tuples, components))
                fail_here(array_at, array_where + ": unsupported data type " + printable(type));
        }
        return true;
    }

    bool cells(std::size_t at) {
        std::int64_t first = 0, second = 0;
        if (!integer(first) || !integer(second)) return false;
        if (m_new_cells) {  // CELLS offsets connectivity, OFFSETS type data, CONNECTIVITY type data
            if (first < 1) return true;
            if (lower(token()) != "offsets") return false;
            if (!array(at, "CELLS offsets", std::string(token()), first, 1)) return false;
            const std::size_t connectivity_at = skip_space();
            if (lower(token()) != "connectivity") return false;
            return array(connectivity_at, "CELLS connectivity", std::string(token()), second, 1);
        }
        if (first < 0 || second < 0) fail_here(at, "CELLS: negative counts");
        if (first > second)
            fail_here(at, "CELLS " + std::to_string(first) + " " + std::to_string(second) +
                              ": more cells than list values (corrupt file?)");
        return array(at, "CELLS", "int", second, 1, false);
    }

    /// POINT_DATA / CELL_DATA n, then attributes of n tuples until the end of the file.
    void attributes(std::size_t at, bool cell_data) {
        std::int64_t n = 0;
        if (!integer(n)) return;
        std::string section = cell_data ? "CELL_DATA" : "POINT_DATA";
        if (n < 0) fail_here(at, section + ": negative count " + std::to_string(n));
        while (!m_stop) {
            const std::size_t key_at = skip_space();
            const std::string key = lower(token());
            if (key.empty()) return;
            const auto named = [&](const std::string& what) { return section + " " + what + " " + printable(token()); };
            bool ok = true;
            if (key.rfind("scalars", 0) == 0) {
                const std::string where = named("SCALARS");
                const std::string type(token());
                std::string word = lower(token());
                std::int64_t components = 1;
                if (word != "lookup_table") {
                    components = std::atoi(word.c_str());
                    if (components < 1) return;
                    word = lower(token());
                    if (word != "lookup_table") return;
                }
                token();  // the table's name
                ok = array(key_at, where, type, n, components);
            } else if (key.rfind("vectors", 0) == 0 || key.rfind("normals", 0) == 0) {
                const std::string where = named(key.rfind("vectors", 0) == 0 ? "VECTORS" : "NORMALS");
                ok = array(key_at, where, std::string(token()), n, 3);
            } else if (key.rfind("tensors6", 0) == 0) {
                const std::string where = named("TENSORS6");
                ok = array(key_at, where, std::string(token()), n, 6);
            } else if (key.rfind("tensors", 0) == 0) {
                const std::string where = named("TENSORS");
                ok = array(key_at, where, std::string(token()), n, 9);
            } else if (key.rfind("texture_coordinates", 0) == 0) {
                const std::string where = named("TEXTURE_COORDINATES");
                std::int64_t dim = 0;
                if (!integer(dim) || dim < 1 || dim > 3) return;
                ok = array(key_at, where, std::string(token()), n, dim);
            } else if (key.rfind("global_ids", 0) == 0 || key.rfind("pedigree_ids", 0) == 0 ||
                       key.rfind("edge_flags", 0) == 0) {
                const std::string where = named(key.rfind("global_ids", 0) == 0 ? "GLOBAL_IDS" : key.rfind("pedigree_ids", 0) == 0 ? "PEDIGREE_IDS" : "EDGE_FLAGS");
                ok = array(key_at, where, std::string(token()), n, 1);
            } else if (key.rfind("color_scalars", 0) == 0) {
                const std::string where = named("COLOR_SCALARS");
                std::int64_t components = 0;
                if (!integer(components)) return;
                ok = array(key_at, where, m_binary ? "unsigned_char" : "float", n, components);
            } else if (key.rfind("lookup_table", 0) == 0) {
                const std::string where = named("LOOKUP_TABLE");
                std::int64_t size = 0;
                if (!integer(size)) return;
                if (size < 0) fail_here(key_at, where + ": negative size " + std::to_string(size));
                ok = array(key_at, where, m_binary ? "unsigned_char" : "float", size, 4, false);
            } else if (key.rfind("field", 0) == 0) {
                ok = field(key_at);
            } else if (key.rfind("cell_data", 0) == 0 || key.rfind("point_data", 0) == 0) {
                section = key.rfind("cell_data", 0) == 0 ? "CELL_DATA" : "POINT_DATA";
                if (!integer(n)) return;
                if (n < 0) fail_here(key_at, section + ": negative count " + std::to_string(n));
            } else {
                return;  // VTK: "Unsupported point attribute type"
            }
            if (!ok) return;
        }
    }

    const std::filesystem::path& m_file;
    std::string_view m_text;
    std::size_t m_pos = 0;
    std::string_view m_format;
    bool m_binary = false;
    bool m_new_cells = false;
    bool m_stop = false;  ///< the walk reached what VTK refuses by itself
};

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
    const std::string text = read_file(file);
    LegacyWalk(file, text).run();
    reader->ReadAllScalarsOn();
    reader->ReadAllFieldsOn();
    update(reader, capture, file);
    return from_grid(file, reader->GetOutput());
}

}  // namespace stab::mesh::detail
