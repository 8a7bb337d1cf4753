// .vtu and legacy .vtk readers through VTK, with VTK's messages captured (vtk_quiet.hpp).
//
// VTK readers report a truncated or corrupt file on the output window and still return a
// (partial) grid, so any error message during the read makes the read fail. The grid is then
// checked: every cell must be a VTK_TETRA (nothing is skipped silently) with point ids in range.
// VTK allocates its arrays from the counts in the file's header, so those counts are checked
// against the file size first (and an allocation failure is reported, not thrown on).

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <initializer_list>
#include <iomanip>
#include <limits>
#include <new>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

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
    std::error_code ec;
    const auto size = std::filesystem::file_size(file, ec);
    // No more than the file holds: a zeroed 16 MiB buffer per read made each small file cost
    // milliseconds (and the VTK fuzz targets 50 times slower).
    std::string head(ec ? max_bytes : std::min<std::uintmax_t>(max_bytes, size), '\0');
    in.read(head.data(), static_cast<std::streamsize>(head.size()));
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
            // VTK reads an array without a format as it guesses (fuzz_vtu: an appended one, past
            // every check here, read as zlib from an LZ4 file, 4 GB asked).
            if (!attribute(tag, "format"))
                fail(file, bracketed(name) + (attribute(tag, "Name") ? " " + printable(*attribute(tag, "Name")) : std::string()) +
                               " without a format attribute, which VTK cannot read (corrupt file?)");
            const auto components = number_after(tag, "NumberOfComponents=\"");
            if (components && (*components < 1 || *components > 1000000))
                fail(file, bracketed(name) + " has NumberOfComponents " + std::to_string(*components) +
                               " (corrupt file?)");
            const auto tuples = number_after(tag, "NumberOfTuples=\"");
            if (tuples && *tuples < 0) fail(file, bracketed(name) + " has a negative NumberOfTuples");
            const auto offset = number_after(tag, " offset=\"");
            if (offset && *offset < 0) fail(file, bracketed(name) + " has a negative offset");
            // VTK reads an appended array without its offset from wherever it is (fuzz_vtu: a
            // block count from there made it ask for 2 GB).
            if (attribute(tag, "format") == std::optional<std::string_view>("appended") && !offset)
                fail(file, bracketed(name) + (attribute(tag, "Name") ? " " + printable(*attribute(tag, "Name")) : std::string()) +
                               " has format=\"appended\" but no offset (corrupt file?)");
        }
    }
}

/// The attributes of a tag (what follows its name), as XML reads them: name, '=', a value in
/// single or double quotes, with blanks between; nothing if that is not what is there or a name
/// repeats (the parser refuses both). Values are returned as written, entities not decoded (a
/// type spelled with one is refused by the caller).
std::optional<std::vector<std::pair<std::string_view, std::string_view>>> xml_attributes(std::string_view text) {
    std::vector<std::pair<std::string_view, std::string_view>> out;
    std::size_t i = 0;
    const auto blanks = [&] {
        while (i < text.size() && (text[i] == ' ' || text[i] == '\t' || text[i] == '\n' || text[i] == '\r')) ++i;
    };
    while (true) {
        const std::size_t before = i;
        blanks();
        if (i == text.size()) return out;
        if (i == before && !out.empty()) return std::nullopt;  // two attributes need a blank between
        const std::size_t key_begin = i;
        while (i < text.size() && text[i] != '=' && text[i] != ' ' && text[i] != '\t' && text[i] != '\n' && text[i] != '\r') ++i;
        const std::string_view key = text.substr(key_begin, i - key_begin);
        blanks();
        if (key.empty() || i == text.size() || text[i] != '=') return std::nullopt;
        ++i;
        blanks();
        if (i == text.size() || (text[i] != '"' && text[i] != '\'')) return std::nullopt;
        const char quote = text[i++];
        const std::size_t end = text.find(quote, i);
        if (end == std::string_view::npos) return std::nullopt;
        for (const auto& kv : out)
            if (kv.first == key) return std::nullopt;
        out.emplace_back(key, text.substr(i, end - i));
        i = end + 1;
    }
}

/// An attribute value as the XML parser hands it to VTK: the five named entities and numeric
/// character references decoded (to compare names; an unknown entity is kept as written).
std::string xml_unescaped(std::string_view v) {
    std::string out;
    for (std::size_t i = 0; i < v.size(); ++i) {
        const std::size_t semi = v[i] == '&' ? v.find(';', i) : std::string_view::npos;
        if (semi == std::string_view::npos) {
            out += v[i];
            continue;
        }
        const std::string_view entity = v.substr(i + 1, semi - i - 1);
        std::uint32_t code = 0;
        bool known = true;
        if (entity == "amp") code = '&';
        else if (entity == "lt") code = '<';
        else if (entity == "gt") code = '>';
        else if (entity == "quot") code = '"';
        else if (entity == "apos") code = '\'';
        else if (entity.size() > 1 && entity[0] == '#') {
            const bool hex = entity[1] == 'x' || entity[1] == 'X';
            const std::string_view digits = entity.substr(hex ? 2 : 1);
            const auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), code, hex ? 16 : 10);
            known = ec == std::errc() && ptr == digits.data() + digits.size() && !digits.empty();
        } else {
            known = false;
        }
        if (!known) {
            out += v[i];
            continue;
        }
        if (code < 0x80) {
            out += static_cast<char>(code);
        } else {  // UTF-8, as expat reports it
            std::string u;
            if (code < 0x800) u = {static_cast<char>(0xC0 | (code >> 6)), static_cast<char>(0x80 | (code & 63))};
            else if (code < 0x10000)
                u = {static_cast<char>(0xE0 | (code >> 12)), static_cast<char>(0x80 | ((code >> 6) & 63)), static_cast<char>(0x80 | (code & 63))};
            else
                u = {static_cast<char>(0xF0 | (code >> 18)), static_cast<char>(0x80 | ((code >> 12) & 63)),
                     static_cast<char>(0x80 | ((code >> 6) & 63)), static_cast<char>(0x80 | (code & 63))};
            out += u;
        }
        i = semi;
    }
    return out;
}

/// Walk the XML of a .vtu as vtkXMLUnstructuredGridReader sees it and return the String arrays,
/// as byte ranges (each whole element) to blank before VTK reads the file.
/// - Each element must be one VTK reads where it stands (VTKFile > UnstructuredGrid > FieldData,
///   Piece > PointData, CellData, Points, Cells > DataArray or Array): vtkXMLReader 9.1
///   dereferenced a null pointer on another element inside FieldData (found by fuzz_vtu). What
///   an array holds (its data, InformationKey elements) is not looked into.
/// - vtkXMLReader 9.1 writes past a String array whose data hold more strings than it declares
///   (a heap overflow, found by fuzz_vtu); counting them would mean decoding every encoding and
///   compressor. stab reads no string array, so none reaches VTK: those of FieldData, PointData
///   and CellData are blanked (spaces, so every offset stays), and one where a mesh needs numbers
///   (Points, Cells, the point array 'fixed') is refused.
std::vector<std::pair<std::size_t, std::size_t>> scan_xml(const std::filesystem::path& file, std::string_view xml) {
    std::vector<std::pair<std::size_t, std::size_t>> spans;
    std::vector<std::string_view> open;  // the elements open at this point, outermost first
    std::vector<std::string> section_names;  // the array names of the section open now, decoded
    const auto parent_may_hold = [](std::string_view parent, std::string_view child) {
        if (child == "VTKFile") return parent.empty();
        if (child == "UnstructuredGrid" || child == "AppendedData") return parent == "VTKFile";
        if (child == "Piece") return parent == "UnstructuredGrid";
        if (child == "FieldData") return parent == "UnstructuredGrid" || parent == "Piece";
        if (child == "PointData" || child == "CellData" || child == "Points" || child == "Cells") return parent == "Piece";
        if (child == "DataArray" || child == "Array")
            return parent == "FieldData" || parent == "PointData" || parent == "CellData" || parent == "Points" || parent == "Cells";
        return false;
    };
    for (std::size_t at = xml.find('<'); at != std::string_view::npos; at = xml.find('<', at + 1)) {
        if (xml.substr(at, 4) == "<!--") {  // a comment
            const std::size_t end = xml.find("-->", at + 4);
            if (end == std::string_view::npos) return spans;  // the parser refuses it
            at = end + 2;
            continue;
        }
        if (xml.substr(at, 2) == "<?") continue;  // the XML declaration
        if (xml.substr(at, 2) == "<!") fail(file, "a <!...> declaration or CDATA section, which a VTK file does not hold");
        const bool closing_tag = xml.substr(at, 2) == "</";
        const std::size_t name_begin = at + (closing_tag ? 2 : 1);
        std::size_t name_end = name_begin;
        while (name_end < xml.size() && !std::isspace(static_cast<unsigned char>(xml[name_end])) && xml[name_end] != '>' &&
               xml[name_end] != '/')
            ++name_end;
        const std::string_view name = xml.substr(name_begin, name_end - name_begin);
        if (closing_tag) {
            if (open.empty() || open.back() != name) return spans;  // mismatched: the parser refuses it
            open.pop_back();
            continue;
        }
        std::size_t tag_end = name_end;  // the '>' that ends the tag, outside quoted values
        for (char quote = 0; tag_end < xml.size() && (quote || xml[tag_end] != '>'); ++tag_end)
            if (xml[tag_end] == '"' || xml[tag_end] == '\'') quote = quote == 0 ? xml[tag_end] : quote == xml[tag_end] ? 0 : quote;
        if (tag_end >= xml.size()) return spans;  // the parser refuses it
        const std::string_view tag = xml.substr(at, tag_end - at);
        const bool self_closing = tag.back() == '/';
        const std::string_view parent = open.empty() ? std::string_view() : open.back();
        if (!parent_may_hold(parent, name))
            fail(file, bracketed(name) + (parent.empty() ? std::string(" as the root element") : " inside " + bracketed(parent)) +
                           ", which a VTK UnstructuredGrid file does not hold (corrupt file?)");
        if (name == "AppendedData") return spans;  // raw data from here on
        if (name != "DataArray" && name != "Array") {
            section_names.clear();  // a new element: a new section, or none
            if (!self_closing) open.push_back(name);
            at = tag_end;
            continue;
        }
        std::size_t end = tag_end + 1;  // past the whole array: its data are not XML elements
        if (!self_closing) {
            const std::string closing = "</" + std::string(name) + ">";
            const std::size_t close = xml.find(closing, end);
            if (close == std::string_view::npos) return spans;  // the parser refuses it
            end = close + closing.size();
        }
        const auto attributes = xml_attributes(tag.substr(name_end - at, tag.size() - (name_end - at) - (self_closing ? 1 : 0)));
        if (!attributes) fail(file, bracketed(name) + " inside " + bracketed(parent) + ": malformed attributes (corrupt file?)");
        const auto value_of = [&](std::string_view key) -> std::optional<std::string_view> {
            for (const auto& [k, v] : *attributes)
                if (k == key) return v;
            return std::nullopt;
        };
        // vtkXMLReader keeps one output array per name: a second array of the same name in a
        // PointData, CellData or FieldData section is read into none (fuzz_vtu: a null
        // dereference in ReadArrayForCells). Each must be named, once.
        if (parent == "PointData" || parent == "CellData" || parent == "FieldData") {
            const auto array_name = value_of("Name");
            if (!array_name || array_name->empty())
                fail(file, bracketed(name) + " without a Name in " + bracketed(parent) + " (corrupt file?)");
            const std::string decoded = xml_unescaped(*array_name);
            if (std::find(section_names.begin(), section_names.end(), decoded) != section_names.end())
                fail(file, "two arrays named " + printable(decoded) + " in one " + bracketed(parent) + " (corrupt file?)");
            section_names.push_back(decoded);
        }
        if (const auto type = value_of("type"); type && type->find('&') != std::string_view::npos)
            fail(file, bracketed(name) + " inside " + bracketed(parent) + ": its type " + printable(*type) +
                           " is spelled with an XML entity (corrupt file?)");
        if (value_of("type") == std::optional<std::string_view>("String")) {
            const std::string where = "a String " + bracketed(name) + " in " + bracketed(parent);
            if (parent == "Points" || parent == "Cells")
                fail(file, where + ": VTK reads a mesh's points and cells as numbers (corrupt file?)");
            if (parent == "PointData" && value_of("Name") == std::optional<std::string_view>("fixed"))
                fail(file, where + " named 'fixed': it must hold integers 0 or 1");
            spans.emplace_back(at, end);
        }
        at = end - 1;
    }
    return spans;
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
    // vtkXMLDataParser allocates a whole block for its buffer, even with no blocks or one short
    // one (fuzz_vtu: 6.9·10¹⁸ bytes asked with a block count of 0): no block may be larger than
    // all the data left could decompress to, give or take a MiB (a writer's nominal block size,
    // 32 KiB by default, exceeds the data of a small array).
    const long double most = static_cast<long double>(expansion) * static_cast<long double>(room) + (1 << 20);
    if (static_cast<long double>(block_size) > most || static_cast<long double>(last_size) > most)
        corrupt("a compression block of " + std::to_string(std::max(block_size, last_size)) +
                " bytes, more than the data left can hold");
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
        // vtkXMLDataParser::FindAppendedDataPosition: from the element's start to the first '>',
        // past the blanks after it; the data start after the next character if it is '_', else at
        // it (with a warning). A file with another character there made VTK read its block counts
        // out of step (it asked for 4 and 10 GB: fuzz_vtu) while this check, looking for the '_'
        // itself, read them from elsewhere. Only the '_' VTK writes is accepted.
        std::size_t mark = head.find('>', appended_at);
        if (mark != std::string_view::npos) ++mark;
        while (mark < head.size() && std::isspace(static_cast<unsigned char>(head[mark]))) ++mark;
        if (mark >= head.size() || head[mark] != '_')
            fail(file, "the data of <AppendedData> do not start with the '_' that marks them (truncated or corrupt file?)");
        data_start = mark + 1;
        appended_raw = attribute(appended, "encoding") == std::optional<std::string_view>("raw");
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
/// Returns the String arrays to blank (scan_xml).
std::vector<std::pair<std::size_t, std::size_t>> check_xml_counts(const std::filesystem::path& file) {
    const std::string head = head_of(file, header_scan_bytes);
    std::string_view xml = head;
    xml = xml.substr(0, xml.find("<AppendedData"));  // the binary data after it is not XML
    check_xml_attributes(file, xml);
    std::vector<std::pair<std::size_t, std::size_t>> strings;
    if (head.size() == std::filesystem::file_size(file) || head.find("<AppendedData") != std::string::npos) {
        strings = scan_xml(file, xml);
    } else {  // XML longer than the head (large inline arrays): all of it
        const std::string text = read_file(file);
        strings = scan_xml(file, std::string_view(text).substr(0, text.find("<AppendedData")));
    }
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
    return strings;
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

/// Walk a legacy file as vtkDataReader 9.1 reads it and bound, before VTK sees them, every count
/// it allocates or loops from: FIELD array counts, each array's tuples x components, the
/// length prefix of each binary string, CELLS / CELL_TYPES / LOOKUP_TABLE sizes, the lengths of
/// vector INFORMATION keys. Each is checked against the bytes left in the file from where its
/// data starts (binary: the exact byte count; ASCII: a value takes at least 2 bytes, a string a
/// line), and ASCII arrays must hold as many values as they declare. It refuses whatever it does
/// not read as VTK would, rather than leave it to VTK: an unknown keyword or type, a malformed
/// count or value, a read that would fail (each such failure has made VTK 9.1 read the rest of
/// the file out of step, and dereference a null FIELD or walk past a buffer: fuzz_vtk). Where VTK
/// compares what it read as a C string, so does the walk (a NUL byte ends a keyword or a line).
/// The only parts it reads leniently, as VTK does, are unknown lines and keys in METADATA blocks.
class LegacyWalk {
public:
    LegacyWalk(const std::filesystem::path& file, std::string_view text) : m_file(file), m_text(text) {}

    void run() {
        // vtkDataReader::ReadHeader: two lines (version, title), then the file type, a word.
        std::string_view first;
        if (!line(first) || !skip_line()) return;
        const std::string format = lower(token());
        // vtkDataReader::ReadHeader: "%d.%d" after the 22-byte prefix, both or the version is
        // 0 (so "Version 5" without a minor number reads the old CELLS layout, found by fuzz_vtk).
        const std::string_view prefix = "# vtk DataFile Version";
        if (first.rfind(prefix, 0) == 0) {
            const std::string rest(first.substr(prefix.size(), 255 - prefix.size()));
            int major = 0, minor = 0;
            if (std::sscanf(rest.c_str(), "%d.%d", &major, &minor) != 2) major = 0;
            m_new_cells = major >= 5;
        }
        m_binary = format.rfind("binary", 0) == 0;
        if (!m_binary && format.rfind("ascii", 0) != 0) return;  // VTK: "Unrecognized file type"
        if (lower(token()).rfind("dataset", 0) != 0) return;     // checked by the caller, as
        token();                                                  // UNSTRUCTURED_GRID is
        while (true) {
            const std::size_t at = skip_space();
            const std::string_view key_text = token();
            const std::string key = lower(key_text);
            if (key.empty()) {
                if (m_pos < m_text.size()) fail_here(at, "a keyword that begins with a NUL byte (corrupt file?)");
                return;
            }
            if (key.rfind("field", 0) == 0) {
                field(at);
            } else if (key.rfind("points", 0) == 0) {
                const std::int64_t n = count(at, "POINTS");
                array(at, "POINTS", std::string(token()), n, 3);
            } else if (key.rfind("cells", 0) == 0) {
                cells(at);
            } else if (key.rfind("cell_types", 0) == 0) {
                const std::int64_t n = count(at, "CELL_TYPES");
                array(at, "CELL_TYPES", "int", n, 1, false);
                check_types(at, last_values());
                types_read(at, n);
            } else if (key.rfind("cell_data", 0) == 0 || key.rfind("point_data", 0) == 0) {
                attributes(at, key.rfind("cell_data", 0) == 0);
                return;
            } else {
                fail_here(at, "unknown keyword " + printable(key_text) +
                                  " (an UNSTRUCTURED_GRID has FIELD, POINTS, CELLS, CELL_TYPES, POINT_DATA, CELL_DATA)");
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
    /// istream >> char[256]: up to 255 non-space bytes, all of them.
    std::string_view raw_token() {
        skip_space();
        const std::size_t begin = m_pos;
        while (m_pos < m_text.size() && m_pos - begin < 255 && !std::isspace(static_cast<unsigned char>(m_text[m_pos])))
            ++m_pos;
        return m_text.substr(begin, m_pos - begin);
    }
    /// istream >> std::string: a whole word.
    std::string_view word() {
        skip_space();
        const std::size_t begin = m_pos;
        while (m_pos < m_text.size() && !std::isspace(static_cast<unsigned char>(m_text[m_pos]))) ++m_pos;
        return m_text.substr(begin, m_pos - begin);
    }
    /// raw_token() as VTK then compares it: as a C string, up to the first NUL byte.
    std::string_view token() {
        const std::string_view t = raw_token();
        return t.substr(0, t.find('\0'));
    }
    /// A count VTK reads with operator>> (a number, then anything): refused where that read fails.
    std::int64_t count(std::size_t at, const std::string& where) {
        std::int64_t n = 0;
        if (!integer(n)) fail_here(at, where + ": malformed count " + printable(raw_token()) + " (corrupt file?)");
        return n;
    }
    [[noreturn]] void unsupported(std::size_t at, const std::string& where, const std::string& type) const {
        fail_here(at, where + ": unsupported data type " + printable(type));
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
        out = out.substr(0, 255);                // VTK: getline into a char[256]; the rest of a
        out = out.substr(0, out.find('\0'));    // longer line is ignored; strlen ends at a NUL
        if (!out.empty() && out.back() == '\r') out.remove_suffix(1);
        m_pos = std::min(eol + 1, m_text.size());
        return true;
    }
    bool skip_line() {
        std::string_view ignored;
        return line(ignored);
    }

    /// How VTK reads one ASCII value of an array type: the C++ type its operator>> reads into.
    enum class Value { int8, int16, uint16, int32, uint32, int64, uint64, float32, float64 };
    static Value value_kind(const std::string& type) {
        if (type.rfind("float", 0) == 0) return Value::float32;
        if (type.rfind("double", 0) == 0) return Value::float64;
        if (type.rfind("unsigned_short", 0) == 0) return Value::uint16;
        if (type.rfind("short", 0) == 0) return Value::int16;
        if (type.rfind("unsigned_int", 0) == 0) return Value::uint32;
        if (type.rfind("unsigned_long", 0) == 0 || type.rfind("vtktypeuint64", 0) == 0) return Value::uint64;
        if (type.rfind("long", 0) == 0 || type.rfind("vtktypeint64", 0) == 0 || type.rfind("vtkidtype", 0) == 0) return Value::int64;
        if (type.rfind("int", 0) == 0) return Value::int32;
        return Value::int8;  // bit, char, signed_char, unsigned_char: read as an int
    }
    /// Whether `digits` (the magnitude, sign removed) is a whole number in the range of T.
    template <typename T>
    static bool whole(std::string_view digits, bool negative) {
        std::uint64_t u = 0;
        const auto [ptr, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), u);
        if (ec != std::errc() || ptr != digits.data() + digits.size()) return false;
        const auto max = static_cast<std::uint64_t>(std::numeric_limits<T>::max());
        if constexpr (std::is_unsigned_v<T>) return !negative && u <= max;  // operator>> wraps "-1"
        else return u <= max + (negative ? 1 : 0);
    }
    /// Whether all of `text` is a value that VTK's operator>> reads, whole and without failing,
    /// as `kind` (out of range fails it; so do inf, nan and hexadecimal).
    static bool is_number(std::string_view text, Value kind) {
        std::size_t i = 0;
        const bool negative = !text.empty() && text[0] == '-';
        if (i < text.size() && (text[i] == '+' || text[i] == '-')) ++i;
        const std::string_view rest = text.substr(i);
        if (rest.empty()) return false;
        if (kind == Value::float32 || kind == Value::float64) {
            if (!(std::isdigit(static_cast<unsigned char>(rest[0])) || rest[0] == '.')) return false;  // no inf, nan
            if (kind == Value::float32) {
                float f = 0;
                const auto [ptr, ec] = std::from_chars(rest.data(), rest.data() + rest.size(), f);
                return ec == std::errc() && ptr == rest.data() + rest.size();
            }
            double d = 0;
            const auto [ptr, ec] = std::from_chars(rest.data(), rest.data() + rest.size(), d);
            return ec == std::errc() && ptr == rest.data() + rest.size();
        }
        if (!std::isdigit(static_cast<unsigned char>(rest[0]))) return false;
        switch (kind) {
            case Value::int8:
            case Value::int32: return whole<std::int32_t>(rest, negative);
            case Value::int16: return whole<std::int16_t>(rest, negative);
            case Value::uint16: return whole<std::uint16_t>(rest, negative);
            case Value::uint32: return whole<std::uint32_t>(rest, negative);
            case Value::int64: return whole<std::int64_t>(rest, negative);
            case Value::uint64: return whole<std::uint64_t>(rest, negative);
            default: return false;
        }
    }
    static const char* kind_name(Value kind) {
        switch (kind) {
            case Value::float32: return "a float";
            case Value::float64: return "a double";
            case Value::uint16: return "an unsigned 16-bit integer";
            case Value::int16: return "a 16-bit integer";
            case Value::uint32: return "an unsigned 32-bit integer";
            case Value::uint64: return "an unsigned 64-bit integer";
            case Value::int64: return "a 64-bit integer";
            default: return "a 32-bit integer";
        }
    }

    /// vtkDataReader::DecodeString turns "%XX" into a byte and, on a '%' in a string shorter than
    /// 3 bytes, reads and writes past it (its "cc <= len - 3" wraps: fuzz_vtk). VTK writes '%'
    /// only as the start of such an escape, so every '%' must be followed by two hex digits.
    void decodable(std::size_t at, const std::string& where, std::string_view text) const {
        text = text.substr(0, text.find('\0'));
        for (std::size_t i = text.find('%'); i != std::string_view::npos; i = text.find('%', i + 1))
            if (i + 2 >= text.size() || !std::isxdigit(static_cast<unsigned char>(text[i + 1])) ||
                !std::isxdigit(static_cast<unsigned char>(text[i + 2])))
                fail_here(at, where + ": " + printable(text) + " has a '%' that does not start a %XX escape (corrupt file?)");
    }

    [[noreturn]] void too_big(std::size_t at, const std::string& where, const std::string& what, long double need) const {
        std::ostringstream s;
        s << where << ": " << what << " need" << (need == 1 ? "s " : " ") << std::setprecision(20) << need
          << " bytes, more than the " << left() << " bytes left in the file (truncated or corrupt file?)";
        fail_here(at, s.str());
    }

    /// vtkDataReader::ReadArray(type, tuples, components), then the METADATA block after it.
    void array(std::size_t at, const std::string& where, const std::string& type_text, std::int64_t tuples,
               std::int64_t components, bool with_metadata = true) {
        const std::string type = lower(type_text);
        if (tuples < 0 || components < 0)
            fail_here(at, where + ": negative size (" + std::to_string(tuples) + " tuples of " +
                              std::to_string(components) + " components)");
        if (components == 0 && tuples > 0) fail_here(at, where + ": " + std::to_string(tuples) + " tuples of no components");
        const long double values = static_cast<long double>(tuples) * static_cast<long double>(components);
        const bool plain = std::all_of(type.begin(), type.end(), [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '_'; });
        const std::string count = std::to_string(tuples) + " x " + std::to_string(components) + " " +
                                  (plain ? type : printable(type_text)) + " values";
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
        else unsupported(at, where, type_text);  // VTK: "Unsupported data type"

        m_data = {};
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
            for (std::int64_t k = 0; k < static_cast<std::int64_t>(values); ++k) {
                const std::size_t line_at = m_pos;
                const std::size_t eol = std::min(m_text.find('\n', m_pos), m_text.size());
                decodable(line_at, where + ": string " + std::to_string(k + 1) + " of " + count, m_text.substr(m_pos, eol - m_pos));
                skip_line();
            }
        } else if (m_binary && !variants) {
            if (values > 0) {
                skip_line();
                const long double need = bits ? std::ceil(values / 8) : values * static_cast<long double>(bytes);
                if (need > static_cast<long double>(left())) too_big(at, where, count, need);
                if (!bits) m_data = {m_pos, static_cast<std::int64_t>(values), bytes, type.find("unsigned") == 0 || type.find("vtktypeuint") == 0};
                m_pos += static_cast<std::size_t>(need);
            }
        } else {
            const long double tokens = variants ? 2 * values : values;
            if (tokens > static_cast<long double>(left() + 1) / 2) too_big(at, where, count, 2 * tokens - 1);
            m_data = {m_pos, static_cast<std::int64_t>(variants ? 0 : values), 0, false};
            // Each value must be a whole number of its type: VTK's stream would read a prefix
            // ("1field00" as 1), and its Peek then clears the failure, so that the rest of the
            // token is read as the next keyword (a "field..." there made VTK 9.1 dereference a
            // null FIELD: fuzz_vtk).
            // A variant is "type value": an int, then a std::string (a whole word, any length).
            const Value kind = variants ? Value::int32 : value_kind(type);
            for (std::int64_t k = 0; k < static_cast<std::int64_t>(tokens); ++k) {
                const bool variant_text = variants && k % 2 == 1;
                const std::string_view value = variant_text ? word() : raw_token();
                if (variant_text) decodable(at, where + ": value " + std::to_string(k / 2 + 1) + " of " + count, value);
                if (value.empty())
                    fail_here(at, where + ": the file ends after " + std::to_string(k) + " of the " +
                                      std::to_string(static_cast<std::int64_t>(tokens)) + " values of " + count +
                                      " (truncated file or wrong count)");
                if (!variant_text && !is_number(value, kind))
                    fail_here(at, where + ": value " + std::to_string(k + 1) + " of " + count + ", " +
                                      printable(value) + ", is not " + kind_name(kind) + " (corrupt file?)");
            }
        }
        if (with_metadata) metadata(at, where, components);
    }

    /// The blank lines and the optional METADATA block after an array (ReadArray's tail).
    void metadata(std::size_t at, const std::string& where, std::int64_t components) {
        // VTK peeks 256 bytes and pops the line at each '\n' among leading ' ' and '\r'; 256 of
        // them with no line end make its loop peek the same bytes forever.
        while (true) {
            std::size_t p = m_pos;
            while (p < m_text.size() && (m_text[p] == ' ' || m_text[p] == '\r')) ++p;
            if (p - m_pos >= 256)
                fail_here(m_pos, where + ": 256 or more blanks without a line end after the values "
                                         "(VTK 9.1's reader loops forever on them; corrupt file?)");
            if (p < m_text.size() && m_text[p] == '\n') {
                m_pos = p + 1;
                continue;
            }
            break;
        }
        if (left() < 8 || lower(m_text.substr(m_pos, 8)) != "metadata") return;
        skip_line();
        std::string_view l;
        while (line(l)) {
            const std::string low = lower(l);
            if (low.empty()) break;  // a blank line (or one that starts with NUL) ends the block
            if (low.rfind("component_names", 0) == 0) {
                for (std::int64_t i = 0; i < components; ++i) {
                    const std::size_t name_at = m_pos;
                    std::string_view component;
                    if (!line(component))
                        fail_here(at, where + ": METADATA: the file ends after " + std::to_string(i) + " of the " +
                                          std::to_string(components) + " COMPONENT_NAMES (truncated file?)");
                    decodable(name_at, where + ": METADATA: component name " + std::to_string(i + 1), component);
                }
                continue;
            }
            int keys = 0;
            if (low.rfind("information", 0) == 0 && std::sscanf(low.c_str(), "information %d", &keys) == 1)
                information(at, where, keys);
        }
    }

    /// One value that VTK reads with operator>> into `kind`: refused unless the whole word is one
    /// (a failed read leaves VTK's stream failing, and the rest of the file read out of step).
    void value(std::size_t at, const std::string& where, Value kind) {
        const std::string_view v = raw_token();
        if (!is_number(v, kind))
            fail_here(at, where + ": " + (v.empty() ? std::string("the file ends") : printable(v) + " is not " + kind_name(kind)) +
                              " where VTK reads " + kind_name(kind) + " (corrupt file?)");
    }

    /// vtkDataReader::ReadInformation: the key classes say how each DATA block is laid out. A
    /// line or key VTK does not know it skips with a warning, and so does this walk; a read that
    /// would fail is refused.
    void information(std::size_t block_at, const std::string& where, int keys) {
        for (int k = 0; k < keys; ++k) {
            std::string_view l;
            std::size_t at = m_pos;
            do {
                at = m_pos;
                if (!line(l))
                    fail_here(block_at, where + ": METADATA: the file ends after " + std::to_string(k) + " of the " +
                                            std::to_string(keys) + " INFORMATION keys (truncated file?)");
            } while (l.empty());
            if (l.rfind("NAME ", 0) != 0) continue;
            char name[256] = {}, location[256] = {};
            const std::string text(l);
            if (std::sscanf(text.c_str(), "NAME %255s LOCATION %255s", name, location) != 2) continue;
            vtkInformationKey* key = vtkInformationKeyLookup::Find(name, location);
            if (!key) continue;
            const std::string key_where = where + ": INFORMATION key " + name;
            if (vtkInformationStringKey::SafeDownCast(key)) {
                std::string_view data;  // "DATA value"
                if (line(data)) {
                    char value[256] = {};
                    const std::string data_line(data);
                    if (std::sscanf(data_line.c_str(), "DATA %255s", value) == 1) decodable(at, key_where, value);
                }
                continue;
            }
            const bool doubles = vtkInformationDoubleVectorKey::SafeDownCast(key) != nullptr;
            const bool ints = vtkInformationIntegerVectorKey::SafeDownCast(key) != nullptr;
            const bool strings = vtkInformationStringVectorKey::SafeDownCast(key) != nullptr;
            Value scalar = Value::int32;
            if (vtkInformationDoubleKey::SafeDownCast(key)) scalar = Value::float64;
            else if (vtkInformationIdTypeKey::SafeDownCast(key)) scalar = Value::int64;
            else if (vtkInformationUnsignedLongKey::SafeDownCast(key)) scalar = Value::uint64;
            else if (!vtkInformationIntegerKey::SafeDownCast(key) && !doubles && !ints && !strings) continue;
            if (token().rfind("DATA", 0) != 0) continue;  // VTK: "Malformed data block", key skipped
            if (!doubles && !ints && !strings) {
                value(at, key_where, scalar);
                skip_line();
                continue;
            }
            std::int64_t length = 0;
            if (!integer(length) || length > std::numeric_limits<int>::max())
                fail_here(at, key_where + ": malformed length (corrupt file?)");
            if (length < 0) fail_here(at, key_where + ": negative length " + std::to_string(length));
            if (strings) {
                skip_line();
                for (std::int64_t i = 0; i < length; ++i) {
                    std::string_view entry;
                    if (!line(entry))
                        fail_here(at, key_where + ": the file ends after " + std::to_string(i) + " of its " +
                                          std::to_string(length) + " strings (truncated file?)");
                    decodable(at, key_where, entry);
                }
                continue;
            }
            if (length == 0) continue;
            if (static_cast<long double>(length) > static_cast<long double>(left() + 1) / 2)
                too_big(at, key_where, std::to_string(length) + " values", 2.0L * length - 1);
            for (std::int64_t i = 0; i < length; ++i) value(at, key_where, doubles ? Value::float64 : Value::int32);
            skip_line();
        }
    }

    /// FIELD name numArrays, then each array: name components tuples type data (or NULL_ARRAY).
    /// Anything VTK cannot read here is refused, not left to VTK: vtkUnstructuredGridReader 9.1
    /// dereferences the null field data that ReadFieldData then returns (found by fuzz_vtk).
    void field(std::size_t at) {
        const std::string name(token());
        std::int64_t arrays = 0;
        const std::string where = "FIELD " + printable(name);
        if (name.empty() || !integer(arrays))
            fail_here(at, where + ": malformed header (expected FIELD <name> <number of arrays>)");
        if (arrays < 0) fail_here(at, where + ": negative number of arrays " + std::to_string(arrays));
        // Each array takes at least a NULL_ARRAY line; VTK allocates a table of them first.
        if (static_cast<long double>(arrays) * 11 > static_cast<long double>(left()) + 11)
            too_big(at, where, std::to_string(arrays) + " arrays", 11.0L * arrays);
        for (std::int64_t i = 0; i < arrays; ++i) {
            const std::size_t array_at = skip_space();
            const std::string_view array_name = token();
            if (array_name.empty())
                fail_here(array_at, where + ": " + (m_pos < m_text.size() ? "array " + std::to_string(i + 1) + " has no name" : "the file ends after " + std::to_string(i) + " of its " + std::to_string(arrays) + " arrays") + " (truncated or corrupt file, or wrong count)");
            if (array_name == "NULL_ARRAY") continue;
            const std::string array_where = where + " array " + printable(array_name);
            decodable(array_at, array_where + ": the name", array_name);
            std::int64_t components = 0, tuples = 0;
            if (!integer(components) || !integer(tuples) || components > std::numeric_limits<int>::max())
                fail_here(array_at, array_where + ": malformed header (expected <name> <components> <tuples> <type>)");
            const std::string type(token());
            array(array_at, array_where, type, tuples, components);
        }
    }

    void cells(std::size_t at) {
        const std::int64_t first = count(at, "CELLS");
        const std::int64_t second = count(at, "CELLS");
        if (m_new_cells) {  // CELLS offsets connectivity, OFFSETS type data, CONNECTIVITY type data
            if (first < 1) {  // VTK: an empty cell array, and nothing more read
                cells_read(at, 0);
                return;
            }
            const std::size_t offsets_at = skip_space();
            if (lower(token()) != "offsets") fail_here(offsets_at, "CELLS: expected OFFSETS (corrupt file?)");
            array(at, "CELLS offsets", std::string(token()), first, 1);
            const std::vector<std::int64_t> offsets = last_values();
            const std::size_t connectivity_at = skip_space();
            if (lower(token()) != "connectivity") fail_here(connectivity_at, "CELLS: expected CONNECTIVITY (corrupt file?)");
            array(connectivity_at, "CELLS connectivity", std::string(token()), second, 1);
            check_offsets(at, offsets, second);
            cells_read(at, first - 1);
            return;
        }
        if (first < 0 || second < 0) fail_here(at, "CELLS: negative counts");
        if (first > second)
            fail_here(at, "CELLS " + std::to_string(first) + " " + std::to_string(second) +
                              ": more cells than list values (corrupt file?)");
        array(at, "CELLS", "int", second, 1, false);
        cell_list(at, first, second);
        cells_read(at, first);
    }

    /// The integer values of the array just walked (binary: big-endian words; ASCII: the words,
    /// already checked to be whole numbers). A value beyond int64 reads as int64's maximum.
    std::vector<std::int64_t> last_values() const {
        std::vector<std::int64_t> out;
        out.reserve(static_cast<std::size_t>(m_data.count));
        std::size_t pos = m_data.begin;
        for (std::int64_t k = 0; k < m_data.count; ++k) {
            if (m_data.bytes > 0) {
                std::uint64_t u = 0;
                for (std::uint64_t b = 0; b < m_data.bytes; ++b) u = u << 8 | static_cast<unsigned char>(m_text[pos + b]);
                pos += m_data.bytes;
                std::int64_t v = 0;
                if (m_data.is_unsigned || m_data.bytes == 8) {
                    v = m_data.is_unsigned && u > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max())
                            ? std::numeric_limits<std::int64_t>::max()
                            : static_cast<std::int64_t>(u);
                } else {  // sign-extend
                    const unsigned shift = static_cast<unsigned>(64 - 8 * m_data.bytes);
                    v = static_cast<std::int64_t>(u << shift) >> shift;
                }
                out.push_back(v);
            } else {
                while (pos < m_text.size() && std::isspace(static_cast<unsigned char>(m_text[pos]))) ++pos;
                std::size_t p = pos;
                if (p < m_text.size() && m_text[p] == '+') ++p;
                std::int64_t v = 0;
                const auto [ptr, ec] = std::from_chars(m_text.data() + p, m_text.data() + m_text.size(), v);
                out.push_back(ec == std::errc() ? v : std::numeric_limits<std::int64_t>::max());
                pos = static_cast<std::size_t>(ptr - m_text.data());
                while (pos < m_text.size() && !std::isspace(static_cast<unsigned char>(m_text[pos]))) ++pos;
            }
        }
        return out;
    }

    /// vtkUnstructuredGrid::SetCells, called once both CELLS and CELL_TYPES are read, walks the
    /// cells by their offsets where a type says polyhedron: the 5.1 offsets must start at 0, never
    /// decrease and end at the connectivity's size (fuzz_vtk: VTK read far out of bounds).
    void check_offsets(std::size_t at, const std::vector<std::int64_t>& offsets, std::int64_t connectivity) const {
        if (offsets.empty()) return;
        if (offsets.front() != 0) fail_here(at, "CELLS offsets: the first offset is " + std::to_string(offsets.front()) + ", not 0 (corrupt file?)");
        for (std::size_t k = 1; k < offsets.size(); ++k)
            if (offsets[k] < offsets[k - 1])
                fail_here(at, "CELLS offsets: offset " + std::to_string(k) + " (" + std::to_string(offsets[k]) +
                                  ") is less than the one before (" + std::to_string(offsets[k - 1]) + ") (corrupt file?)");
        if (offsets.back() != connectivity)
            fail_here(at, "CELLS offsets: the last offset is " + std::to_string(offsets.back()) + ", but the connectivity holds " +
                              std::to_string(connectivity) + " values (corrupt file?)");
    }
    /// The types VTK keeps as unsigned char; a polyhedron (42) makes SetCells walk its faces out
    /// of the connectivity, which a tetrahedral mesh has no use for.
    void check_types(std::size_t at, const std::vector<std::int64_t>& types) const {
        for (std::size_t k = 0; k < types.size(); ++k) {
            if (types[k] < 0 || types[k] > 255)
                fail_here(at, "CELL_TYPES: cell " + std::to_string(k) + " has type " + std::to_string(types[k]) +
                                  ", which is no VTK cell type (corrupt file?)");
            if (types[k] == 42)
                fail_here(at, "CELL_TYPES: cell " + std::to_string(k) + " is a polyhedron (VTK cell type 42), not a tetrahedron");
        }
    }

    /// vtkUnstructuredGrid::SetCells(types, cells), called once both are read, reads one type per
    /// cell from the CELL_TYPES buffer: the counts must agree.
    void cells_read(std::size_t at, std::int64_t n) {
        m_cells = n;
        if (m_types >= 0 && m_types != n)
            fail_here(at, "CELLS: " + std::to_string(n) + " cells, but CELL_TYPES gave " + std::to_string(m_types) +
                              " types (corrupt file?)");
    }
    void types_read(std::size_t at, std::int64_t n) {
        m_types = n;
        if (m_cells >= 0 && m_cells != n)
            fail_here(at, "CELL_TYPES: " + std::to_string(n) + " types, but CELLS gave " + std::to_string(m_cells) +
                              " cells (corrupt file?)");
    }

    /// The legacy CELLS list just walked, "n id...", ncells times in `size` values (its bounds
    /// and, in ASCII, that each value is an integer are checked already). VTK 9.1 trusts it: in
    /// ASCII it reads cell by cell into a buffer of `size` values (a count that overruns it writes
    /// past the buffer), then vtkCellArray::AppendLegacyFormat walks the buffer by the counts
    /// (found by fuzz_vtk: a lower-case "cells" keyword that an earlier, line-based check did not
    /// see). So the counts must be non-negative and use exactly `size` values.
    void cell_list(std::size_t at, std::int64_t ncells, std::int64_t size) const {
        const std::string where = "CELLS " + std::to_string(ncells) + " " + std::to_string(size);
        const std::vector<std::int64_t> values = last_values();
        std::int64_t used = 0;
        for (std::int64_t c = 0; c < ncells; ++c) {
            if (used >= size)
                fail_here(at, where + ": the list ends after " + std::to_string(c) + " of the " + std::to_string(ncells) +
                                  " cells (corrupt file?)");
            const std::int64_t n = values[static_cast<std::size_t>(used)];
            if (n < 0) fail_here(at, where + ": cell " + std::to_string(c) + " has a negative point count " + std::to_string(n) + " (corrupt file?)");
            if (n > size - used - 1)
                fail_here(at, where + ": cell " + std::to_string(c) + " declares " + std::to_string(n) +
                                  " points, more than the " + std::to_string(size - used - 1) +
                                  " values left in the list (corrupt file?)");
            used += 1 + n;
        }
        if (used != size)
            fail_here(at, where + ": the " + std::to_string(ncells) + " cells use " + std::to_string(used) + " of the " +
                              std::to_string(size) + " list values (corrupt file?)");
    }

    /// POINT_DATA / CELL_DATA n, then attributes of n tuples until the end of the file.
    void attributes(std::size_t at, bool cell_data) {
        std::string section = cell_data ? "CELL_DATA" : "POINT_DATA";
        std::int64_t n = count(at, section);
        if (n < 0) fail_here(at, section + ": negative count " + std::to_string(n));
        while (true) {
            const std::size_t key_at = skip_space();
            const std::string_view key_text = token();
            const std::string key = lower(key_text);
            if (key.empty()) {
                if (m_pos < m_text.size()) fail_here(key_at, section + ": an attribute keyword that begins with a NUL byte (corrupt file?)");
                return;
            }
            const auto named = [&](const std::string& what) {
                const std::string_view name = token();
                const std::string where = section + " " + what + " " + printable(name);
                decodable(key_at, where + ": the name", name);
                return where;
            };
            if (key.rfind("scalars", 0) == 0) {
                const std::string where = named("SCALARS");
                const std::string type(token());
                std::string word = lower(token());
                std::int64_t components = 1;
                if (word != "lookup_table") {
                    components = std::atoi(word.c_str());
                    if (components < 1) fail_here(key_at, where + ": malformed number of components " + printable(word));
                    word = lower(token());
                    if (word != "lookup_table") fail_here(key_at, where + ": expected LOOKUP_TABLE <name>, not " + printable(word));
                }
                if (token().empty() && m_pos >= m_text.size()) fail_here(key_at, where + ": the file ends before the LOOKUP_TABLE name");
                array(key_at, where, type, n, components);
            } else if (key.rfind("vectors", 0) == 0 || key.rfind("normals", 0) == 0) {
                const std::string where = named(key.rfind("vectors", 0) == 0 ? "VECTORS" : "NORMALS");
                array(key_at, where, std::string(token()), n, 3);
            } else if (key.rfind("tensors6", 0) == 0) {
                const std::string where = named("TENSORS6");
                array(key_at, where, std::string(token()), n, 6);
            } else if (key.rfind("tensors", 0) == 0) {
                const std::string where = named("TENSORS");
                array(key_at, where, std::string(token()), n, 9);
            } else if (key.rfind("texture_coordinates", 0) == 0) {
                const std::string where = named("TEXTURE_COORDINATES");
                const std::int64_t dim = count(key_at, where);
                if (dim < 1 || dim > 3) fail_here(key_at, where + ": dimension " + std::to_string(dim) + ", not 1, 2 or 3");
                array(key_at, where, std::string(token()), n, dim);
            } else if (key.rfind("global_ids", 0) == 0 || key.rfind("pedigree_ids", 0) == 0 ||
                       key.rfind("edge_flags", 0) == 0) {
                const std::string where = named(key.rfind("global_ids", 0) == 0 ? "GLOBAL_IDS" : key.rfind("pedigree_ids", 0) == 0 ? "PEDIGREE_IDS" : "EDGE_FLAGS");
                array(key_at, where, std::string(token()), n, 1);
            } else if (key.rfind("color_scalars", 0) == 0) {
                const std::string where = named("COLOR_SCALARS");
                const std::int64_t components = count(key_at, where);
                array(key_at, where, m_binary ? "unsigned_char" : "float", n, components);
            } else if (key.rfind("lookup_table", 0) == 0) {
                const std::string where = section + " LOOKUP_TABLE " + printable(token());  // a name VTK does not decode
                const std::int64_t size = count(key_at, where);
                if (size < 0) fail_here(key_at, where + ": negative size " + std::to_string(size));
                array(key_at, where, m_binary ? "unsigned_char" : "float", size, 4, false);
            } else if (key.rfind("field", 0) == 0) {
                field(key_at);
            } else if (key.rfind("cell_data", 0) == 0 || key.rfind("point_data", 0) == 0) {
                section = key.rfind("cell_data", 0) == 0 ? "CELL_DATA" : "POINT_DATA";
                n = count(key_at, section);
                if (n < 0) fail_here(key_at, section + ": negative count " + std::to_string(n));
            } else {
                fail_here(key_at, section + ": unknown attribute " + printable(key_text) +
                                      " (SCALARS, COLOR_SCALARS, LOOKUP_TABLE, VECTORS, NORMALS, TEXTURE_COORDINATES, "
                                      "TENSORS, TENSORS6, GLOBAL_IDS, PEDIGREE_IDS, EDGE_FLAGS, FIELD)");
            }
        }
    }

    const std::filesystem::path& m_file;
    std::string_view m_text;
    std::size_t m_pos = 0;
    bool m_binary = false;
    bool m_new_cells = false;
    struct Data {
        std::size_t begin = 0;    ///< where the values start
        std::int64_t count = 0;   ///< how many (0 for strings, bits, variants)
        std::uint64_t bytes = 0;  ///< binary: bytes per value; 0: ASCII words
        bool is_unsigned = false;
    } m_data;                     ///< the values of the last array walked
    std::int64_t m_cells = -1;  ///< the cells of the last CELLS, -1 before one
    std::int64_t m_types = -1;  ///< the types of the last CELL_TYPES, -1 before one
};

/// reader->Update(), with VTK's errors and the exceptions it lets through (a failed allocation,
/// std::length_error from corrupt compressed blocks) turned into stab::Exception.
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
    const auto strings = check_xml_counts(file);
    if (strings.empty()) {
        reader->SetFileName(name.c_str());
    } else {  // the same bytes with each String array blanked, read from memory
        std::string text = read_file(file);
        for (const auto& [begin, end] : strings) std::fill(text.begin() + static_cast<std::ptrdiff_t>(begin), text.begin() + static_cast<std::ptrdiff_t>(end), ' ');
        reader->ReadFromInputStringOn();
        reader->SetInputString(text);
    }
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
    const std::string text = read_file(file);
    LegacyWalk(file, text).run();
    reader->ReadAllScalarsOn();
    reader->ReadAllFieldsOn();
    update(reader, capture, file);
    return from_grid(file, reader->GetOutput());
}

}  // namespace stab::mesh::detail
