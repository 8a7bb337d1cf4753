// SPDX-License-Identifier: MIT
// The guard of .vtu input: what vtkXMLUnstructuredGridReader 9.1 relies on without checking,
// checked before it reads the file (vtk_guards.hpp says why there is a guard at all).
//
// Three passes over the XML, cheapest first: the attribute values VTK dereferences
// (check_xml_attributes), the element tree and its String arrays (scan_xml), and the block
// headers of compressed arrays (check_compressed_blocks); then the counts of each <Piece>
// against the file's size (guard_vtu).

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <ios>
#include <initializer_list>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "text_reader.hpp"
#include "vtk_guards.hpp"

namespace stab::mesh::detail {

namespace {

/// The value of `name="..."` in `tag`, if present.
std::optional<std::string_view> attribute(std::string_view tag, std::string_view name) {
    std::string key(1, ' ');
    key += name;
    key += "=\"";
    const auto at = tag.find(key);
    if (at == std::string_view::npos)
        return std::nullopt;
    const auto begin = at + key.size();
    const auto end = tag.find('"', begin);
    if (end == std::string_view::npos)
        return std::string_view{};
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
        if (!value)
            return;
        for (const auto a : allowed)
            if (*value == a)
                return;
        fail(file, bracketed(element) + " has " + std::string(name) + "=" + printable(*value) +
                       ", which VTK cannot read (corrupt file?)");
    };
    if (const auto at = head.find("<VTKFile"); at != std::string_view::npos) {
        const std::string_view tag = head.substr(at, head.find('>', at) - at);
        check(tag, "VTKFile", "compressor",
              {"vtkZLibDataCompressor", "vtkLZ4DataCompressor", "vtkLZMADataCompressor"});
        check(tag, "VTKFile", "header_type", {"UInt32", "UInt64"});
        check(tag, "VTKFile", "byte_order", {"LittleEndian", "BigEndian"});
    }
    for (const std::string_view element : {"<DataArray", "<Array"}) {
        for (auto at = head.find(element); at != std::string_view::npos; at = head.find(element, at + 1)) {
            const std::string_view tag = head.substr(at, head.find('>', at) - at);
            const std::string_view name = element.substr(1);
            if (!attribute(tag, "type"))
                fail(file,
                     bracketed(name) + " without a type attribute, which VTK cannot read (corrupt file?)");
            check(tag, name, "type",
                  {"Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64", "Float32",
                   "Float64", "String", "Bit"});
            check(tag, name, "format", {"ascii", "binary", "appended"});
            // VTK reads an array without a format as it guesses (fuzz_vtu: an appended one, past
            // every check here, read as zlib from an LZ4 file, 4 GB asked).
            if (!attribute(tag, "format"))
                fail(file,
                     bracketed(name) +
                         (attribute(tag, "Name") ? " " + printable(*attribute(tag, "Name")) : std::string()) +
                         " without a format attribute, which VTK cannot read (corrupt file?)");
            const auto components = number_after(tag, "NumberOfComponents=\"");
            if (components && (*components < 1 || *components > 1000000))
                fail(file, bracketed(name) + " has NumberOfComponents " + std::to_string(*components) +
                               " (corrupt file?)");
            const auto tuples = number_after(tag, "NumberOfTuples=\"");
            if (tuples && *tuples < 0)
                fail(file, bracketed(name) + " has a negative NumberOfTuples");
            const auto offset = number_after(tag, " offset=\"");
            if (offset && *offset < 0)
                fail(file, bracketed(name) + " has a negative offset");
            // VTK reads an appended array without its offset from wherever it is (fuzz_vtu: a
            // block count from there made it ask for 2 GB).
            if (attribute(tag, "format") == std::optional<std::string_view>("appended") && !offset)
                fail(file,
                     bracketed(name) +
                         (attribute(tag, "Name") ? " " + printable(*attribute(tag, "Name")) : std::string()) +
                         " has format=\"appended\" but no offset (corrupt file?)");
        }
    }
}

/// The attributes of a tag (what follows its name), as XML reads them: name, '=', a value in
/// single or double quotes, with blanks between; nothing if that is not what is there or a name
/// repeats (the parser refuses both). Values are returned as written, entities not decoded (a
/// type spelled with one is refused by the caller).
std::optional<std::vector<std::pair<std::string_view, std::string_view>>> xml_attributes(
    std::string_view text) {
    std::vector<std::pair<std::string_view, std::string_view>> out;
    std::size_t i = 0;
    const auto blanks = [&] {
        while (i < text.size() && (text[i] == ' ' || text[i] == '\t' || text[i] == '\n' || text[i] == '\r'))
            ++i;
    };
    while (true) {
        const std::size_t before = i;
        blanks();
        if (i == text.size())
            return out;
        if (i == before && !out.empty())
            return std::nullopt;  // two attributes need a blank between
        const std::size_t key_begin = i;
        while (i < text.size() && text[i] != '=' && text[i] != ' ' && text[i] != '\t' && text[i] != '\n' &&
               text[i] != '\r')
            ++i;
        const std::string_view key = text.substr(key_begin, i - key_begin);
        blanks();
        if (key.empty() || i == text.size() || text[i] != '=')
            return std::nullopt;
        ++i;
        blanks();
        if (i == text.size() || (text[i] != '"' && text[i] != '\''))
            return std::nullopt;
        const char quote = text[i++];
        const std::size_t end = text.find(quote, i);
        if (end == std::string_view::npos)
            return std::nullopt;
        for (const auto& kv : out)
            if (kv.first == key)
                return std::nullopt;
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
        if (entity == "amp")
            code = '&';
        else if (entity == "lt")
            code = '<';
        else if (entity == "gt")
            code = '>';
        else if (entity == "quot")
            code = '"';
        else if (entity == "apos")
            code = '\'';
        else if (entity.size() > 1 && entity[0] == '#') {
            const bool hex = entity[1] == 'x' || entity[1] == 'X';
            const std::string_view digits = entity.substr(hex ? 2 : 1);
            const auto [ptr, ec] =
                std::from_chars(digits.data(), digits.data() + digits.size(), code, hex ? 16 : 10);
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
            if (code < 0x800)
                u = {static_cast<char>(0xC0 | (code >> 6)), static_cast<char>(0x80 | (code & 63))};
            else if (code < 0x10000)
                u = {static_cast<char>(0xE0 | (code >> 12)), static_cast<char>(0x80 | ((code >> 6) & 63)),
                     static_cast<char>(0x80 | (code & 63))};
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
std::vector<std::pair<std::size_t, std::size_t>> scan_xml(const std::filesystem::path& file,
                                                          std::string_view xml) {
    std::vector<std::pair<std::size_t, std::size_t>> spans;
    std::vector<std::string_view> open;      // the elements open at this point, outermost first
    std::vector<std::string> section_names;  // the array names of the section open now, decoded
    const auto parent_may_hold = [](std::string_view parent, std::string_view child) {
        if (child == "VTKFile")
            return parent.empty();
        if (child == "UnstructuredGrid" || child == "AppendedData")
            return parent == "VTKFile";
        if (child == "Piece")
            return parent == "UnstructuredGrid";
        if (child == "FieldData")
            return parent == "UnstructuredGrid" || parent == "Piece";
        if (child == "PointData" || child == "CellData" || child == "Points" || child == "Cells")
            return parent == "Piece";
        if (child == "DataArray" || child == "Array")
            return parent == "FieldData" || parent == "PointData" || parent == "CellData" ||
                   parent == "Points" || parent == "Cells";
        return false;
    };
    for (std::size_t at = xml.find('<'); at != std::string_view::npos; at = xml.find('<', at + 1)) {
        if (xml.substr(at, 4) == "<!--") {  // a comment
            const std::size_t end = xml.find("-->", at + 4);
            if (end == std::string_view::npos)
                return spans;  // the parser refuses it
            at = end + 2;
            continue;
        }
        if (xml.substr(at, 2) == "<?")
            continue;  // the XML declaration
        if (xml.substr(at, 2) == "<!")
            fail(file, "a <!...> declaration or CDATA section, which a VTK file does not hold");
        const bool closing_tag = xml.substr(at, 2) == "</";
        const std::size_t name_begin = at + (closing_tag ? 2 : 1);
        std::size_t name_end = name_begin;
        while (name_end < xml.size() && !std::isspace(static_cast<unsigned char>(xml[name_end])) &&
               xml[name_end] != '>' && xml[name_end] != '/')
            ++name_end;
        const std::string_view name = xml.substr(name_begin, name_end - name_begin);
        if (closing_tag) {
            if (open.empty() || open.back() != name)
                return spans;  // mismatched: the parser refuses it
            open.pop_back();
            continue;
        }
        std::size_t tag_end = name_end;  // the '>' that ends the tag, outside quoted values
        for (char quote = 0; tag_end < xml.size() && (quote || xml[tag_end] != '>'); ++tag_end)
            if (xml[tag_end] == '"' || xml[tag_end] == '\'')
                quote = quote == 0 ? xml[tag_end] : quote == xml[tag_end] ? 0 : quote;
        if (tag_end >= xml.size())
            return spans;  // the parser refuses it
        const std::string_view tag = xml.substr(at, tag_end - at);
        const bool self_closing = tag.back() == '/';
        const std::string_view parent = open.empty() ? std::string_view() : open.back();
        if (!parent_may_hold(parent, name))
            fail(file,
                 bracketed(name) +
                     (parent.empty() ? std::string(" as the root element") : " inside " + bracketed(parent)) +
                     ", which a VTK UnstructuredGrid file does not hold (corrupt file?)");
        if (name == "AppendedData")
            return spans;  // raw data from here on
        if (name != "DataArray" && name != "Array") {
            section_names.clear();  // a new element: a new section, or none
            if (!self_closing)
                open.push_back(name);
            at = tag_end;
            continue;
        }
        std::size_t end = tag_end + 1;  // past the whole array: its data are not XML elements
        if (!self_closing) {
            const std::string closing = "</" + std::string(name) + ">";
            const std::size_t close = xml.find(closing, end);
            if (close == std::string_view::npos)
                return spans;  // the parser refuses it
            end = close + closing.size();
        }
        const auto attributes =
            xml_attributes(tag.substr(name_end - at, tag.size() - (name_end - at) - (self_closing ? 1 : 0)));
        if (!attributes)
            fail(file,
                 bracketed(name) + " inside " + bracketed(parent) + ": malformed attributes (corrupt file?)");
        const auto value_of = [&](std::string_view key) -> std::optional<std::string_view> {
            for (const auto& [k, v] : *attributes)
                if (k == key)
                    return v;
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
                fail(file, "two arrays named " + printable(decoded) + " in one " + bracketed(parent) +
                               " (corrupt file?)");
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
    if (compressor == "vtkZLibDataCompressor")
        return 1040;
    if (compressor == "vtkLZ4DataCompressor")
        return 260;
    return 16384;
}

/// Bytes of one element's value in a VTK array, 0 when unknown (String, Bit or missing).
std::uint64_t type_bytes(std::optional<std::string_view> type) {
    if (!type)
        return 0;
    for (const auto& [name, bytes] : {std::pair<std::string_view, std::uint64_t>{"Int8", 1},
                                      {"UInt8", 1},
                                      {"Int16", 2},
                                      {"UInt16", 2},
                                      {"Int32", 4},
                                      {"UInt32", 4},
                                      {"Int64", 8},
                                      {"UInt64", 8},
                                      {"Float32", 4},
                                      {"Float64", 8}})
        if (*type == name)
            return bytes;
    return 0;
}

/// Decoded bytes of a base64 text, read lazily from `text` (whitespace before it is skipped;
/// the first byte that is not base64 ends it).
class Base64Bytes {
public:
    explicit Base64Bytes(std::string_view text) {
        std::size_t i = 0;
        while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i])))
            ++i;
        std::size_t j = i;
        while (j < text.size() && value(text[j]) != -1)
            ++j;
        m_text = text.substr(i, j - i);
    }
    /// Decoded bytes available (padding excluded).
    std::uint64_t size() const {
        std::uint64_t n = m_text.size() / 4 * 3;
        if (m_text.size() >= 4 && m_text[m_text.size() - 1] == '=')
            --n;
        if (m_text.size() >= 4 && m_text[m_text.size() - 2] == '=')
            --n;
        return n;
    }
    /// `n` bytes from byte `at`; false when the text is shorter.
    bool read(std::uint64_t at, unsigned char* out, std::size_t n) const {
        if (at + n > size())
            return false;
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
        if (c == '=')
            return -2;  // padding: part of the text, no value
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
void check_compression_header(const std::filesystem::path& file, const CompressedArray& array,
                              std::size_t word, bool big_endian, std::uint64_t expansion, std::uint64_t room,
                              const Read& read) {
    const auto corrupt = [&](const std::string& what) {
        fail(file, array.where + ": " + what + " (truncated or corrupt file?)");
    };
    const auto word_at = [&](std::uint64_t index) -> std::uint64_t {
        unsigned char b[8] = {};
        if (!read(index * word, b, word))
            corrupt("compression header past the end of the data");
        std::uint64_t v = 0;
        for (std::size_t i = 0; i < word; ++i)
            v |= std::uint64_t(b[big_endian ? word - 1 - i : i]) << (8 * i);
        return v;
    };
    if (room < 3 * word)
        corrupt("compression header past the end of the data");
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
        if (array.expected)
            corrupt("no compressed blocks for " + std::to_string(array.expected) + " declared bytes");
        return;
    }
    if (block_size == 0)
        corrupt("zero compression block size");
    if (last_size > block_size)
        corrupt("last block larger than the block size");
    if (blocks > room / word - 3)
        corrupt("more compressed blocks (" + std::to_string(blocks) + ") than the data holds");
    std::uint64_t left = room - (3 + blocks) * word;
    std::uint64_t total = 0;  // uncompressed bytes
    for (std::uint64_t b = 0; b < blocks; ++b) {
        const std::uint64_t compressed = word_at(3 + b);
        if (compressed == 0)
            corrupt("block " + std::to_string(b) + " is empty");
        if (compressed > left)
            corrupt("compressed blocks longer than the data");
        left -= compressed;
        const std::uint64_t uncompressed = (b + 1 == blocks && last_size != 0) ? last_size : block_size;
        if (uncompressed > expansion * compressed + 64)
            corrupt("block " + std::to_string(b) + " claims " + std::to_string(uncompressed) +
                    " bytes from " + std::to_string(compressed) +
                    " compressed ones, more than the compressor can produce");
        total += uncompressed;
        if (array.expected && total > array.expected + block_size)
            corrupt("the compressed blocks hold more than the " + std::to_string(array.expected) +
                    " bytes declared");
    }
    if (array.expected && total != array.expected)
        corrupt("the compressed blocks hold " + std::to_string(total) + " bytes, the array declares " +
                std::to_string(array.expected));
}

/// Where the appended section's data start (0: no appended section), and whether they are raw
/// bytes rather than base64 text.
struct AppendedData {
    std::uint64_t start = 0;
    bool raw = false;
};
AppendedData appended_data(const std::filesystem::path& file, std::string_view head,
                           std::size_t appended_at) {
    if (appended_at == std::string_view::npos)
        return {};
    const std::string_view appended = head.substr(appended_at, head.find('>', appended_at) - appended_at);
    // vtkXMLDataParser::FindAppendedDataPosition: from the element's start to the first '>',
    // past the blanks after it; the data start after the next character if it is '_', else at
    // it (with a warning). A file with another character there made VTK read its block counts
    // out of step (it asked for 4 and 10 GB: fuzz_vtu) while this check, looking for the '_'
    // itself, read them from elsewhere. Only the '_' VTK writes is accepted.
    std::size_t mark = head.find('>', appended_at);
    if (mark != std::string_view::npos)
        ++mark;
    while (mark < head.size() && std::isspace(static_cast<unsigned char>(head[mark])))
        ++mark;
    if (mark >= head.size() || head[mark] != '_')
        fail(file,
             "the data of <AppendedData> do not start with the '_' that marks them (truncated or corrupt "
             "file?)");
    return {mark + 1, attribute(appended, "encoding") == std::optional<std::string_view>("raw")};
}

/// The file-wide facts the block check needs: the compressor's bound on expansion, the header
/// word (4 or 8 bytes) and byte order, the file's size and where its appended data start.
struct BlockLayout {
    std::uint64_t expansion = 0;
    std::size_t word = 4;
    bool big_endian = false;
    std::uint64_t size = 0;
    AppendedData appended;
};

/// Whether a tag (its text from '<' to before '>') opens the element `name`, with attributes
/// or none ("exact").
bool opens(std::string_view tag, std::string_view name) {
    return tag.size() > name.size() && tag.compare(0, name.size(), name) == 0 &&
           (tag[name.size()] == ' ' || tag[name.size()] == '/' || tag[name.size()] == '\n' ||
            tag[name.size()] == '\t' || tag[name.size()] == '\r');
}
bool opens_exact(std::string_view tag, std::string_view name) { return tag == name || opens(tag, name); }

/// A compressed array's name and declared size in bytes, when the XML gives it (the tuple count
/// falls back to the piece's point or cell count by the enclosing section); refuses a size that
/// no file of this size could hold.
CompressedArray declared_array(const std::filesystem::path& file, std::string_view tag,
                               std::string_view section, std::int64_t points, std::int64_t cells,
                               const BlockLayout& l) {
    const auto name = attribute(tag, "Name");
    CompressedArray array;
    array.where = name ? "array '" + std::string(*name) + "'" : std::string("an array");
    std::int64_t tuples = number_after(tag, "NumberOfTuples=\"").value_or(-1);
    if (tuples < 0) {
        if (section == "<Points" || section == "<PointData")
            tuples = points;
        else if (section == "<CellData" ||
                 (section == "<Cells" && name == std::optional<std::string_view>("types")))
            tuples = cells;
    }
    const std::int64_t components = number_after(tag, "NumberOfComponents=\"").value_or(1);
    const std::uint64_t value_bytes = type_bytes(attribute(tag, "type"));
    if (tuples >= 0 && components >= 1 && value_bytes) {
        const long double declared = static_cast<long double>(tuples) * components * value_bytes;
        if (declared > static_cast<long double>(l.size) * l.expansion)
            fail(file, array.where + " declares " + std::to_string(tuples) + " tuples, more than a file of " +
                           std::to_string(l.size) + " bytes can hold (corrupt header?)");
        array.expected = static_cast<std::uint64_t>(declared);
    }
    return array;
}

/// An inline binary array: its data is the element's text, before its child elements (VTK
/// writes an InformationKey after the data of Points) or, if there is none there, after them.
void check_inline_blocks(const std::filesystem::path& file, std::string_view xml, std::string_view tag,
                         std::size_t close, const CompressedArray& array, const BlockLayout& l) {
    const std::size_t end_tag = xml.find(opens(tag, "<DataArray") ? "</DataArray" : "</Array", close);
    if (end_tag == std::string_view::npos)
        return;  // past the scanned head, or unterminated: VTK's to report
    std::size_t start = close + 1, end = xml.find('<', start);
    if (xml.substr(start, end - start).find_first_not_of(" \t\r\n") == std::string_view::npos) {
        start = xml.rfind('>', end_tag) + 1;
        end = end_tag;
    }
    const Base64Bytes text(xml.substr(start, end - start));
    check_compression_header(
        file, array, l.word, l.big_endian, l.expansion, text.size(),
        [&](std::uint64_t pos, unsigned char* out, std::size_t n) { return text.read(pos, out, n); });
}

/// An appended array at its offset: raw bytes read from the file, or base64 text within the
/// scanned head.
void check_appended_blocks(const std::filesystem::path& file, std::string_view head, std::string_view tag,
                           CompressedArray array, const BlockLayout& l, std::ifstream& in) {
    const auto offset = number_after(tag, " offset=\"");
    if (!offset || *offset < 0)
        return;
    array.where = "appended " + array.where + " at offset " + std::to_string(*offset);
    const std::uint64_t pos = l.appended.start + static_cast<std::uint64_t>(*offset);
    if (pos > l.size)
        fail(file, array.where + ": the offset is past the end of the file (truncated or corrupt file?)");
    if (l.appended.raw) {
        check_compression_header(file, array, l.word, l.big_endian, l.expansion, l.size - pos,
                                 [&](std::uint64_t from, unsigned char* out, std::size_t n) {
                                     in.clear();
                                     in.seekg(static_cast<std::streamoff>(pos + from));
                                     in.read(reinterpret_cast<char*>(out), static_cast<std::streamsize>(n));
                                     return in.gcount() == static_cast<std::streamsize>(n);
                                 });
    } else if (pos < head.size()) {
        const Base64Bytes text(head.substr(pos));
        check_compression_header(
            file, array, l.word, l.big_endian, l.expansion, text.size(),
            [&](std::uint64_t p, unsigned char* out, std::size_t n) { return text.read(p, out, n); });
    }
}

/// The compressed arrays' block headers (zlib, LZ4 or LZMA; inline binary, appended raw or
/// appended base64), checked before VTK relies on them: a zero block size makes VTK 9.1 die
/// of SIGFPE, and absurd block sizes or counts make it allocate exabytes. Header words are
/// UInt32 unless header_type says UInt64, in the file's byte order. Inline arrays past the
/// first header_scan_bytes of the file are left to VTK.
void check_compressed_blocks(const std::filesystem::path& file, std::string_view head) {
    const auto root_at = head.find("<VTKFile");
    if (root_at == std::string_view::npos)
        return;
    const std::string_view root = head.substr(root_at, head.find('>', root_at) - root_at);
    const auto compressor = attribute(root, "compressor");
    if (!compressor)
        return;
    BlockLayout l;
    l.expansion = max_expansion(*compressor);
    l.word = attribute(root, "header_type") == std::optional<std::string_view>("UInt64") ? 8 : 4;
    l.big_endian = attribute(root, "byte_order") == std::optional<std::string_view>("BigEndian");
    l.size = std::filesystem::file_size(file);
    const auto appended_at = head.find("<AppendedData");
    l.appended = appended_data(file, head, appended_at);
    std::ifstream in(file, std::ios::binary);
    const std::string_view xml = head.substr(0, appended_at);

    std::int64_t points = -1, cells = -1;
    std::string_view section;  // the enclosing <Points>, <PointData>, <CellData>, <Cells> or <FieldData>
    for (std::size_t at = xml.find('<'); at != std::string_view::npos; at = xml.find('<', at + 1)) {
        const std::size_t close = xml.find('>', at);
        if (close == std::string_view::npos)
            break;
        const std::string_view tag = xml.substr(at, close - at);
        if (opens(tag, "<Piece")) {
            points = number_after(tag, "NumberOfPoints=\"").value_or(-1);
            cells = number_after(tag, "NumberOfCells=\"").value_or(-1);
            continue;
        }
        bool entered = false;
        for (const std::string_view s : {"<Points", "<PointData", "<CellData", "<Cells", "<FieldData"})
            if (opens_exact(tag, s)) {
                section = s;
                entered = true;
            }
        if (entered)
            continue;
        if (tag.size() > 1 && tag[1] == '/' && !section.empty() && tag.substr(2) == section.substr(1)) {
            section = {};
            continue;
        }
        if (!opens(tag, "<DataArray") && !opens(tag, "<Array"))
            continue;
        const auto format = attribute(tag, "format");
        const bool binary = format == std::optional<std::string_view>("binary");
        const bool appended = format == std::optional<std::string_view>("appended") && l.appended.start != 0;
        if (!binary && !appended)
            continue;
        const CompressedArray array = declared_array(file, tag, section, points, cells, l);
        if (binary)
            check_inline_blocks(file, xml, tag, close, array, l);
        else
            check_appended_blocks(file, head, tag, array, l, in);
    }
}

/// Refuse NumberOfPoints / NumberOfCells that no file of this size could hold. Compressed
/// arrays can be small, so the bound is loose (10⁵ : 1 on 12 bytes a point, 6 a cell): it stops
/// absurd counts from a corrupt header, not merely large ones.
/// Returns the String arrays to blank (scan_xml).
}  // namespace

std::vector<std::pair<std::size_t, std::size_t>> guard_vtu(const std::filesystem::path& file) {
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

}  // namespace stab::mesh::detail
