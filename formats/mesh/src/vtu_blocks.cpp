// SPDX-License-Identifier: MIT
// The .vtu guard's check of compressed arrays: each array's block header (zlib, LZ4 or LZMA;
// inline binary, appended raw or appended base64) is read as VTK will read it and refused where
// VTK 9.1 would not survive it (docs/robustness.md).
#include <cctype>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <ios>
#include <limits>
#include <optional>
#include <string>
#include <string_view>

#include "text_reader.hpp"
#include "vtk_guards.hpp"

namespace stab::mesh::detail {

namespace {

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

}  // namespace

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

}  // namespace stab::mesh::detail
